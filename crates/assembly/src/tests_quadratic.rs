//! Quadratic (10-node) tets: derivatives by finite differences, exactness of the discrete
//! field, loads, determinism.

use super::tests::{assembly_bits, deformed, irregular_mesh, materials, Lcg};
use super::*;
use nalgebra::Vector3;
use std::sync::Arc;
use tetfem_material::{Lame, LinearElastic, Material};
use tetfem_mesh::{box_mesh, BoxSplit, QuadraticNodes};

fn quadratic(mesh: &tetfem_mesh::TetMesh, material: Arc<dyn tetfem_material::Material>) -> Assembler {
    let q = QuadraticNodes::new(mesh);
    Assembler::quadratic(mesh, &q, vec![material], vec![0; mesh.num_tets()]).unwrap()
}

#[test]
fn quadratic_force_and_stiffness_are_the_energy_derivatives() {
    let mesh = irregular_mesh();
    for (name, material) in materials() {
        let asm = quadratic(&mesh, material);
        assert_eq!(asm.order(), ElementOrder::Tet10);
        assert_eq!(asm.nodes_per_element(), 10);
        let x = deformed(&asm, 1.0);
        let mut f = vec![0.0; asm.num_dofs()];
        asm.force(&x, &mut f).unwrap();
        let mut k = asm.new_stiffness();
        asm.stiffness(&x, &mut k).unwrap();
        let kd = super::tests::dense(&k);
        let h = 1e-7;
        let f_scale = f.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let k_scale = kd.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
        let (mut f_err, mut k_err, mut asym): (f64, f64, f64) = (0.0, 0.0, 0.0);
        // Every third DOF keeps the test quick; each touches a full column of K.
        for d in (0..asm.num_dofs()).step_by(3) {
            let (mut xp, mut xm) = (x.clone(), x.clone());
            xp[d] += h;
            xm[d] -= h;
            let fd = -(asm.energy(&xp) - asm.energy(&xm)) / (2.0 * h);
            f_err = f_err.max((fd - f[d]).abs() / f_scale);
            let (mut fp, mut fm) = (vec![0.0; f.len()], vec![0.0; f.len()]);
            asm.force(&xp, &mut fp).unwrap();
            asm.force(&xm, &mut fm).unwrap();
            for r in 0..asm.num_dofs() {
                let col = -(fp[r] - fm[r]) / (2.0 * h);
                k_err = k_err.max((col - kd[r][d]).abs() / k_scale);
                asym = asym.max((kd[r][d] - kd[d][r]).abs() / k_scale);
            }
        }
        // As for P1: central differences leave ~1e-8 of the scale; a wrong term is O(1).
        assert!(f_err < 1e-6, "{name}: f vs -dE/dx {f_err:e}");
        assert!(k_err < 1e-6, "{name}: K vs -df/dx {k_err:e}");
        assert!(asym < 1e-12, "{name}: K not symmetric {asym:e}");
    }
}

/// Any quadratic displacement field is represented exactly, so F and the energy of a
/// homogeneous deformation are exact, the rest state is free of force, and rigid motions
/// cost nothing.
#[test]
fn quadratic_elements_reproduce_fields_exactly() {
    let mesh = irregular_mesh();
    let lame = Lame::from_youngs_poisson(1e6, 0.3).unwrap();
    let asm = quadratic(&mesh, Arc::new(LinearElastic::new(lame)));
    let x0 = asm.rest_positions().to_vec();
    let mut f = vec![0.0; asm.num_dofs()];
    asm.force(&x0, &mut f).unwrap();
    assert!(f.iter().all(|v| v.abs() < 1e-9), "rest-state force");
    // Edge nodes at rounded midpoints leave F = I up to roundoff: energy ~1e-26 J.
    assert!(asm.energy(&x0).abs() < 1e-20, "{}", asm.energy(&x0));
    // Homogeneous stretch: F exact in every element, energy V·Ψ(F).
    let a = nalgebra::Matrix3::new(1.1, 0.05, 0.0, 0.02, 0.95, 0.01, 0.0, 0.03, 1.02);
    let x: Vec<f64> = x0.chunks(3).flat_map(|p| (a * Vector3::new(p[0], p[1], p[2])).data.0[0]).collect();
    for e in 0..asm.num_elements() {
        assert!((asm.deformation_gradient(&x, e) - a).norm() < 1e-13);
    }
    let psi = LinearElastic::new(lame).energy_density(&a);
    assert!((asm.energy(&x) - mesh.total_volume() * psi).abs() < 1e-12 * asm.energy(&x));
    let mut k = asm.new_stiffness();
    asm.stiffness(&x0, &mut k).unwrap();
    let km = k.as_csmat();
    for rigid in 0..6 {
        let u: Vec<f64> = x0
            .chunks(3)
            .flat_map(|p| {
                let p = Vector3::new(p[0], p[1], p[2]);
                let v = if rigid < 3 { Vector3::ith(rigid, 1.0) } else { Vector3::ith(rigid - 3, 1.0).cross(&p) };
                [v.x, v.y, v.z]
            })
            .collect();
        let ku: f64 = (0..km.rows())
            .map(|r| km.outer_view(r).unwrap().iter().map(|(c, v)| v * u[c]).sum::<f64>().abs())
            .fold(0.0, f64::max);
        assert!(ku < 1e-7, "rigid mode {rigid}: |K u| = {ku:e}");
    }
}

#[test]
fn quadratic_assembly_is_bitwise_deterministic() {
    let mesh = irregular_mesh();
    let (_, material) = materials().pop().unwrap();
    let asm = quadratic(&mesh, material);
    let x = deformed(&asm, 0.5);
    assert_eq!(assembly_bits(&asm, &x, 1), assembly_bits(&asm, &x, 3));
}

/// Gravity's consistent loads sum to the weight; tractions and pressures on flat faces sum
/// to t·A and −p·n·A; a follower pressure on a closed, curved surface has no net force.
#[test]
fn quadratic_loads_sum_to_their_totals() {
    let mesh = box_mesh([3, 3, 2], 0.5, BoxSplit::Conforming).unwrap();
    let q = QuadraticNodes::new(&mesh);
    let lame = Lame::from_youngs_poisson(1e6, 0.3).unwrap();
    let asm =
        Assembler::quadratic(&mesh, &q, vec![Arc::new(LinearElastic::new(lame))], vec![0; mesh.num_tets()]).unwrap();
    let g = Vector3::new(0.0, 0.0, -9.81);
    let mut f = vec![0.0; asm.num_dofs()];
    body_force_load(&asm, &vec![1000.0; mesh.num_tets()], g, &mut f);
    let total = |f: &[f64]| (0..3).map(|c| f.iter().skip(c).step_by(3).sum::<f64>()).collect::<Vec<_>>();
    let weight = 1000.0 * mesh.total_volume() * 9.81;
    assert!((total(&f)[2] + weight).abs() < 1e-9 * weight);
    assert!(f[2] > 0.0, "a corner's consistent share of a downward load points up");

    let x0 = asm.rest_positions().to_vec();
    let faces: Vec<[usize; 6]> = mesh.boundary_faces().iter().map(|&t| q.face_nodes(t).unwrap()).collect();
    let top: Vec<[usize; 6]> =
        faces.iter().copied().filter(|f| f[..3].iter().all(|&v| mesh.vertices()[v].z == 0.5)).collect();
    let mut f = vec![0.0; asm.num_dofs()];
    quadratic_surface_traction_load(&x0, &top, Vector3::new(1.0, 2.0, 3.0), &mut f);
    let t = total(&f);
    assert!((t[0] - 1.0).abs() < 1e-12 && (t[1] - 2.0).abs() < 1e-12 && (t[2] - 3.0).abs() < 1e-12, "{t:?}");
    let mut p = vec![0.0; asm.num_dofs()];
    quadratic_pressure_load(&x0, &top, 10.0, &mut p);
    let tp = total(&p);
    assert!(tp[0].abs() < 1e-12 && tp[1].abs() < 1e-12 && (tp[2] + 10.0).abs() < 1e-12, "{tp:?}");
    // Corners carry nothing on a flat face, for traction and pressure alike.
    for face in &top {
        for &v in &face[..3] {
            assert!(f[3 * v..3 * v + 3].iter().chain(&p[3 * v..3 * v + 3]).all(|x| x.abs() < 1e-15));
        }
    }
    // Curve the whole surface: ∮ n dA = 0 still holds exactly for the quadratic faces.
    let mut rng = Lcg(3);
    let x: Vec<f64> = x0.iter().map(|v| v + 0.05 * rng.next()).collect();
    let mut p = vec![0.0; asm.num_dofs()];
    quadratic_pressure_load(&x, &faces, 1e3, &mut p);
    let net = total(&p);
    let scale = p.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(net.iter().all(|v| v.abs() < 1e-12 * scale * faces.len() as f64), "{net:?}");
}

#[test]
fn quadratic_nodes_of_another_mesh_are_refused() {
    let mesh = box_mesh([3, 2, 2], 0.5, BoxSplit::Conforming).unwrap();
    let other = box_mesh([2, 2, 2], 0.5, BoxSplit::Conforming).unwrap();
    let q = QuadraticNodes::new(&other);
    let lame = Lame::from_youngs_poisson(1e6, 0.3).unwrap();
    let r = Assembler::quadratic(&mesh, &q, vec![Arc::new(LinearElastic::new(lame))], vec![0; mesh.num_tets()]);
    assert!(matches!(r, Err(AssemblyError::MaterialAssignment { .. })));
}

/// The 6-node pressure Jacobian against central differences of the load (exact for a load
/// cubic in x up to roundoff and h² terms), on a curved, open surface; and adding it into
/// the stiffness pattern works, with entries outside refused.
#[test]
fn quadratic_pressure_jacobian_matches_central_differences() {
    let mesh = box_mesh([3, 3, 2], 0.5, BoxSplit::Conforming).unwrap();
    let q = QuadraticNodes::new(&mesh);
    let lame = Lame::from_youngs_poisson(1e6, 0.3).unwrap();
    let asm =
        Assembler::quadratic(&mesh, &q, vec![Arc::new(LinearElastic::new(lame))], vec![0; mesh.num_tets()]).unwrap();
    let mut rng = Lcg(5);
    let x: Vec<f64> = asm.rest_positions().iter().map(|v| v + 0.05 * rng.next()).collect();
    let faces: Vec<[usize; 6]> = mesh
        .boundary_faces()
        .iter()
        .filter(|f| f.iter().all(|&v| mesh.vertices()[v].z == 0.5))
        .map(|&f| q.face_nodes(f).unwrap())
        .collect();
    let n = x.len();
    let p = 3e3;
    let jac = quadratic_pressure_load_jacobian(&x, &faces, p);
    let mut dense = vec![vec![0.0; n]; n];
    for &(r, c, v) in &jac {
        dense[r][c] += v;
    }
    let scale = dense.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
    let h = 1e-6;
    let mut err: f64 = 0.0;
    for d in 0..n {
        let (mut xp, mut xm) = (x.clone(), x.clone());
        xp[d] += h;
        xm[d] -= h;
        let (mut fp, mut fm) = (vec![0.0; n], vec![0.0; n]);
        quadratic_pressure_load(&xp, &faces, p, &mut fp);
        quadratic_pressure_load(&xm, &faces, p, &mut fm);
        for r in 0..n {
            err = err.max(((fp[r] - fm[r]) / (2.0 * h) - dense[r][d]).abs() / scale);
        }
    }
    assert!(err < 1e-7, "jacobian vs FD {err:e}");
    let mut k = asm.new_stiffness();
    asm.stiffness(asm.rest_positions(), &mut k).unwrap();
    let before = k.as_csmat().data().to_vec();
    k.add_triplets(&jac, -0.5, true).unwrap();
    let d = super::tests::dense(&k);
    let b = {
        let mut k0 = asm.new_stiffness();
        asm.stiffness(asm.rest_positions(), &mut k0).unwrap();
        super::tests::dense(&k0)
    };
    for r in 0..n {
        for c in 0..n {
            let sym = -0.5 * (dense[r][c] + dense[c][r]);
            assert!((d[r][c] - b[r][c] - sym).abs() < 1e-12 * scale);
        }
    }
    // Vertex 0 and the last vertex share no element.
    let far = [(0, n - 1, 1.0)];
    assert!(matches!(k.add_triplets(&far, 1.0, false), Err(AssemblyError::OutsidePattern { .. })));
    assert_ne!(k.as_csmat().data(), &before[..]);
}
