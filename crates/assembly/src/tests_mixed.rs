//! The mixed formulations' kernels: derivatives against differences, symmetry, the
//! patch test, rigid motions, determinism, and agreement with the displacement
//! formulation where the averaged volume change equals the pointwise one.

use super::*;
use crate::tests::{assembly_bits, deformed, dense, irregular_mesh};
use nalgebra::{Matrix3, Rotation3, Vector3};
use std::sync::Arc;
use tetfem_material::{
    Compressibility, Lame, LinearElastic, Material, MaterialError, Matrix9, MooneyRivlin, NeoHookean,
};
use tetfem_mesh::{box_mesh, BoxSplit, QuadraticNodes, TetMesh};

fn mixed_materials() -> Vec<(&'static str, Arc<dyn Material>)> {
    let lame = Lame::from_youngs_poisson(1e6, 0.49).unwrap();
    vec![
        ("linear", Arc::new(LinearElastic::new(lame))),
        ("neohookean", Arc::new(NeoHookean::new(lame))),
        ("mooney_rivlin", Arc::new(MooneyRivlin::new(1.2e5, 0.4e5, Compressibility::Poisson(0.49)).unwrap())),
    ]
}

/// A name, materials, and the material of each tet.
type MaterialSet = (String, Vec<Arc<dyn Material>>, Vec<usize>);

/// Every assembler pair the tests check, displacement and mixed: both orders, each
/// material alone, and two materials meeting inside the mesh (vertices on the interface
/// carry one volume each).
fn pairs(mesh: &TetMesh) -> Vec<(String, Assembler, Assembler)> {
    let nodes = QuadraticNodes::new(mesh);
    let centroid_x = |e: usize| mesh.tets()[e].iter().map(|&v| mesh.vertices()[v].x).sum::<f64>() / 4.0;
    let two: Vec<usize> = (0..mesh.num_tets()).map(|e| usize::from(centroid_x(e) > 0.15)).collect();
    let mut sets: Vec<MaterialSet> =
        mixed_materials().into_iter().map(|(name, m)| (name.to_string(), vec![m], vec![0; mesh.num_tets()])).collect();
    sets.push(("two materials".into(), mixed_materials().into_iter().skip(1).map(|(_, m)| m).collect(), two));
    let mut out = Vec::new();
    for (name, materials, of) in sets {
        let p1 = || Assembler::with_materials(mesh, materials.clone(), of.clone()).unwrap();
        let p2 = || Assembler::quadratic(mesh, &nodes, materials.clone(), of.clone()).unwrap();
        out.push((format!("{name}, 4-node"), p1(), p1().with_formulation(Formulation::Mixed).unwrap()));
        out.push((format!("{name}, 10-node"), p2(), p2().with_formulation(Formulation::Mixed).unwrap()));
        out.push((
            format!("{name}, 10-node linear pressure"),
            p2(),
            p2().with_formulation(Formulation::LinearPressure).unwrap(),
        ));
        out.push((
            format!("{name}, 10-node continuous pressure"),
            p2(),
            p2().with_formulation(Formulation::ContinuousPressure).unwrap(),
        ));
    }
    out
}

/// The mixed assemblers of [`pairs`].
fn assemblers(mesh: &TetMesh) -> Vec<(String, Assembler)> {
    pairs(mesh).into_iter().map(|(name, _, mixed)| (name, mixed)).collect()
}

#[test]
fn mixed_force_is_minus_energy_gradient_and_stiffness_its_jacobian() {
    let mesh = irregular_mesh();
    for (name, asm) in assemblers(&mesh) {
        assert_ne!(asm.formulation(), Formulation::Displacement);
        let x = deformed(&asm, 1.0);
        let n = asm.num_dofs();
        let mut f = vec![0.0; n];
        asm.force(&x, &mut f).unwrap();
        let mut k = asm.new_stiffness();
        asm.stiffness(&x, &mut k).unwrap();
        let kd = dense(&k);
        let f_scale = f.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let k_scale = kd.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
        let h = 1e-7;
        let (mut f_err, mut k_err) = (0.0f64, 0.0f64);
        for d in 0..n {
            let (mut xp, mut xm) = (x.clone(), x.clone());
            xp[d] += h;
            xm[d] -= h;
            let fd = -(asm.energy(&xp) - asm.energy(&xm)) / (2.0 * h);
            f_err = f_err.max((fd - f[d]).abs() / f_scale);
            let (mut fp, mut fm) = (vec![0.0; n], vec![0.0; n]);
            asm.force(&xp, &mut fp).unwrap();
            asm.force(&xm, &mut fm).unwrap();
            for r in 0..n {
                k_err = k_err.max((-(fp[r] - fm[r]) / (2.0 * h) - kd[r][d]).abs() / k_scale);
            }
        }
        // As for the displacement kernels: central differences with h = 1e-7 leave about
        // 1e-8 of the scale; a missing or wrong term is O(1) (the rank-one term alone is
        // most of K at ν = 0.49).
        assert!(f_err < 1e-6, "{name}: f vs -dE/dx, max rel err {f_err:e}");
        assert!(k_err < 1e-6, "{name}: K vs -df/dx, max rel err {k_err:e}");
        for r in 0..n {
            for c in 0..r {
                assert!((kd[r][c] - kd[c][r]).abs() <= 1e-12 * k_scale, "{name}: K not symmetric at ({r}, {c})");
            }
        }
    }
}

/// An affine motion has the same volume change everywhere, so the averages are the
/// pointwise values: the mixed energy and force equal the displacement ones, and every
/// vertex that is not on the boundary is in equilibrium (the patch test).
#[test]
fn mixed_equals_displacement_for_affine_motions_and_passes_the_patch_test() {
    let mesh = irregular_mesh();
    let a = Matrix3::new(1.08, 0.03, -0.02, 0.01, 0.95, 0.04, -0.03, 0.02, 1.04);
    let mut interior = vec![true; mesh.num_vertices()];
    for face in mesh.boundary_faces() {
        for v in face {
            interior[v] = false;
        }
    }
    assert!(interior.iter().any(|&i| i));
    for (name, plain, mixed) in pairs(&mesh) {
        let x: Vec<f64> = mixed
            .rest_positions()
            .chunks(3)
            .flat_map(|p| {
                let q = a * Vector3::new(p[0], p[1], p[2]);
                [q.x, q.y, q.z]
            })
            .collect();
        let (e_mixed, e_plain) = (mixed.energy(&x), plain.energy(&x));
        assert!((e_mixed - e_plain).abs() <= 1e-10 * e_plain.abs(), "{name}: E {e_mixed} vs {e_plain}");
        let n = mixed.num_dofs();
        let (mut fm, mut fp) = (vec![0.0; n], vec![0.0; n]);
        mixed.force(&x, &mut fm).unwrap();
        plain.force(&x, &mut fp).unwrap();
        let scale = fp.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for d in 0..n {
            assert!((fm[d] - fp[d]).abs() <= 1e-9 * scale, "{name}: force {d} {} vs {}", fm[d], fp[d]);
            // Edge nodes of 10-node tets are never on a vertex; only vertices are checked.
            // Two materials under one strain carry two stresses: no patch test there.
            if d / 3 < mesh.num_vertices() && interior[d / 3] && !name.starts_with("two") {
                assert!(fm[d].abs() <= 1e-9 * scale, "{name}: interior vertex {} out of balance: {}", d / 3, fm[d]);
            }
        }
    }
}

/// The face-smoothed shear of 4-node mixed tets, recomputed here by brute force from the
/// tets alone: every face shared by two tets of one material is a domain of volume
/// (V₁ + V₂)/4 whose F is the volume-weighted mean of the two; every other face keeps a
/// quarter of its tet's volume on the tet's own F. So the shares add up to the mesh's
/// volume, and with no bulk energy (λ = 0) the energy is Σ_f V_f Ψ(F̃_f) + Σ_e (b_e/4) V_e
/// Ψ(F_e), with Ψ = μ ε:ε.
#[test]
fn mixed_linear_tets_smooth_the_shear_over_face_pairs() {
    let mesh = irregular_mesh();
    let mu = 3.0e5;
    let shear = || -> Arc<dyn Material> { Arc::new(LinearElastic::new(Lame { mu, lambda: 0.0 })) };
    let centroid_x = |e: usize| mesh.tets()[e].iter().map(|&v| mesh.vertices()[v].x).sum::<f64>() / 4.0;
    let of: Vec<usize> = (0..mesh.num_tets()).map(|e| usize::from(centroid_x(e) > 0.15)).collect();
    let asm = Assembler::with_materials(&mesh, vec![shear(), shear()], of.clone())
        .unwrap()
        .with_formulation(Formulation::Mixed)
        .unwrap();
    let domains = asm.face_domains().expect("4-node mixed tets smooth their shear");
    let tets = mesh.tets();
    let faces_of = |e: usize| -> Vec<[usize; 3]> {
        (0..4)
            .map(|i| {
                let mut f = [tets[e][(i + 1) % 4], tets[e][(i + 2) % 4], tets[e][(i + 3) % 4]];
                f.sort_unstable();
                f
            })
            .collect()
    };
    // Every pair of tets of one material sharing a face, lower index first.
    let mut pairs = Vec::new();
    let mut kept = vec![0usize; mesh.num_tets()];
    for e in 0..mesh.num_tets() {
        for face in faces_of(e) {
            match (0..mesh.num_tets()).find(|&o| o != e && faces_of(o).contains(&face)) {
                Some(o) if of[o] == of[e] => {
                    if e < o {
                        pairs.push((e, o));
                    }
                }
                _ => kept[e] += 1,
            }
        }
    }
    assert!(kept.contains(&0) && kept.iter().any(|&k| k > 0));
    assert!(pairs.len() > mesh.num_tets(), "{} pairs of {} tets", pairs.len(), mesh.num_tets());
    assert_eq!(domains.len(), pairs.len());
    for (e, &k) in kept.iter().enumerate() {
        assert_eq!(domains.own_share(e), 0.25 * k as f64, "tet {e}");
    }
    let x = deformed(&asm, 0.2);
    let point = |v: usize| Vector3::new(x[3 * v], x[3 * v + 1], x[3 * v + 2]);
    let rest = |v: usize| mesh.vertices()[v];
    let f_and_volume = |e: usize| {
        let t = tets[e];
        let dm = Matrix3::from_columns(&[rest(t[1]) - rest(t[0]), rest(t[2]) - rest(t[0]), rest(t[3]) - rest(t[0])]);
        let ds =
            Matrix3::from_columns(&[point(t[1]) - point(t[0]), point(t[2]) - point(t[0]), point(t[3]) - point(t[0])]);
        (ds * dm.try_inverse().unwrap(), dm.determinant().abs() / 6.0)
    };
    let psi = |f: &Matrix3<f64>| {
        let eps = 0.5 * (f + f.transpose()) - Matrix3::identity();
        mu * eps.component_mul(&eps).sum()
    };
    let mut expected = 0.0;
    let mut volume = 0.0;
    let mut shared = 0.0;
    for e in 0..mesh.num_tets() {
        let (f, v) = f_and_volume(e);
        expected += 0.25 * kept[e] as f64 * v * psi(&f);
        volume += v;
        shared += 0.25 * kept[e] as f64 * v;
    }
    for &(a, b) in &pairs {
        let ((fa, va), (fb, vb)) = (f_and_volume(a), f_and_volume(b));
        expected += 0.25 * (va + vb) * psi(&((fa * va + fb * vb) / (va + vb)));
        shared += 0.25 * (va + vb);
    }
    assert!((shared - volume).abs() < 1e-14 * volume, "shares {shared} of volume {volume}");
    let energy = asm.energy(&x);
    assert!((energy - expected).abs() < 1e-12 * expected, "energy {energy} vs {expected}");
    // And it is not the tet-by-tet shear: smoothing changes the energy of this state.
    let unsmoothed: f64 = (0..mesh.num_tets()).map(f_and_volume).map(|(f, v)| v * psi(&f)).sum();
    assert!((energy - unsmoothed).abs() > 1e-3 * unsmoothed, "{energy} vs {unsmoothed}");
}

/// The vertex volumes of 4-node mixed tets, recomputed here by brute force: each tet's
/// volume goes in equal parts to its corners inside the mesh (to all four where none is),
/// each such vertex holds the weighted mean volume change of its tets, and with no shear
/// (μ = 0) the energy is Σ_a m_a λ/2 δ̄_a² with m_a the vertex's share of the volume.
#[test]
fn mixed_linear_tets_hold_volumes_at_interior_vertices() {
    let mesh = box_mesh([5, 4, 4], 0.1, BoxSplit::Conforming).unwrap();
    let lambda = 2.0e6;
    let asm = Assembler::new(&mesh, Arc::new(LinearElastic::new(Lame { mu: 0.0, lambda })))
        .with_formulation(Formulation::Mixed)
        .unwrap();
    let mut boundary = vec![false; mesh.num_vertices()];
    for face in mesh.boundary_faces() {
        for v in face {
            boundary[v] = true;
        }
    }
    let x = deformed(&asm, 0.05);
    let (mut share, mut change) = (vec![0.0; mesh.num_vertices()], vec![0.0; mesh.num_vertices()]);
    let mut all_on_boundary = 0;
    for (e, t) in mesh.tets().iter().enumerate() {
        let inside: Vec<usize> = t.iter().copied().filter(|&v| !boundary[v]).collect();
        let holders = if inside.is_empty() {
            all_on_boundary += 1;
            t.to_vec()
        } else {
            inside
        };
        let rest = |v: usize| mesh.vertices()[v];
        let point = |v: usize| Vector3::new(x[3 * v], x[3 * v + 1], x[3 * v + 2]);
        let dm = Matrix3::from_columns(&[rest(t[1]) - rest(t[0]), rest(t[2]) - rest(t[0]), rest(t[3]) - rest(t[0])]);
        let ds =
            Matrix3::from_columns(&[point(t[1]) - point(t[0]), point(t[2]) - point(t[0]), point(t[3]) - point(t[0])]);
        let volume = mesh.tet_volume(e);
        let delta = (ds * dm.try_inverse().unwrap()).trace() - 3.0;
        for &v in &holders {
            share[v] += volume / holders.len() as f64;
            change[v] += volume / holders.len() as f64 * delta;
        }
    }
    // The box's edges have tets with all four corners on the boundary; those keep a
    // volume on boundary vertices.
    assert!(all_on_boundary > 0);
    let total: f64 = (0..mesh.num_tets()).map(|e| mesh.tet_volume(e)).sum();
    assert!((share.iter().sum::<f64>() - total).abs() < 1e-14 * total);
    let interior_held = (0..mesh.num_vertices()).filter(|&v| !boundary[v]).all(|v| share[v] > 0.0);
    let boundary_free = (0..mesh.num_vertices()).filter(|&v| boundary[v] && share[v] == 0.0).count();
    assert!(interior_held && boundary_free > 0, "{boundary_free} boundary vertices without a volume");
    let expected: f64 = share
        .iter()
        .zip(&change)
        .filter(|(m, _)| **m > 0.0)
        .map(|(m, c)| {
            let mean = c / m;
            m * 0.5 * lambda * mean * mean
        })
        .sum();
    let energy = asm.energy(&x);
    assert!((energy - expected).abs() < 1e-12 * expected, "energy {energy} vs {expected}");
}

#[test]
fn mixed_rigid_motions_give_zero_force() {
    let mesh = irregular_mesh();
    let r = Rotation3::from_axis_angle(&Vector3::y_axis(), 1.1);
    for (name, asm) in assemblers(&mesh).into_iter().filter(|(n, _)| !n.starts_with("linear")) {
        let x: Vec<f64> = asm
            .rest_positions()
            .chunks(3)
            .flat_map(|p| {
                let q = r * Vector3::new(p[0], p[1], p[2]) + Vector3::new(0.3, -1.7, 2.2);
                [q.x, q.y, q.z]
            })
            .collect();
        let mut f = vec![0.0; asm.num_dofs()];
        asm.force(&x, &mut f).unwrap();
        let fmax = f.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        // A unit strain gives forces of about E·h² = 1e4 here.
        assert!(fmax < 1e-6, "{name}: rotation gives force {fmax:e}");
        assert!(asm.energy(&x).abs() < 1e-9, "{name}: rotation stores energy");
        let pressures = asm.pressures(&x).unwrap().unwrap();
        assert!(pressures.iter().all(|(p, u)| p.abs() < 1e-6 && u.abs() < 1e-12), "{name}: rotation has pressure");
    }
}

#[test]
fn mixed_results_are_bitwise_identical_for_any_thread_count() {
    let mesh = box_mesh([9, 6, 5], 0.05, BoxSplit::Conforming).unwrap();
    for (name, asm) in assemblers(&mesh).into_iter().filter(|(n, _)| n.starts_with("two")) {
        let x = deformed(&asm, 0.5);
        let one = assembly_bits(&asm, &x, 1);
        for threads in [2, 3, 7] {
            assert!(assembly_bits(&asm, &x, threads) == one, "{name}: {threads} threads differ from 1");
        }
    }
}

/// At ν = 0.4999 the mixed formulation's vertex volumes leave far fewer constraints than
/// the displacement one's one per tet: its stiffness is much softer on the same mesh, and
/// the 4-node pattern is the two-ring.
#[test]
fn mixed_is_softer_than_locked_displacement_elements() {
    let mesh = box_mesh([6, 3, 3], 0.1, BoxSplit::Conforming).unwrap();
    let material: Arc<dyn Material> = Arc::new(LinearElastic::new(Lame::from_youngs_poisson(1.0, 0.4999).unwrap()));
    let plain = Assembler::new(&mesh, material.clone());
    let mixed = Assembler::new(&mesh, material).with_formulation(Formulation::Mixed).unwrap();
    // Pure bending without volume change: u = (−xy, (x² + y²)/2, 0), div u = 0.
    let x: Vec<f64> = plain
        .rest_positions()
        .chunks(3)
        .flat_map(|p| [p[0] - p[0] * p[1], p[1] + 0.5 * (p[0] * p[0] + p[1] * p[1]), p[2]])
        .collect();
    let (e_plain, e_mixed) = (plain.energy(&x), mixed.energy(&x));
    // The field's exact energy is μ∫2y² = 1.8e-4; its interpolant's is higher for both, as
    // its pointwise volume change is O(h) times λ = 1666 μ. Measured: 4.4e-3 mixed,
    // 2.8e-2 displacement (6.4×); the bound asks for 2×.
    assert!(e_mixed < 0.5 * e_plain, "mixed energy {e_mixed} vs displacement {e_plain}");
    assert!(mixed.new_stiffness().as_csmat().nnz() > plain.new_stiffness().as_csmat().nnz());
    // And switching back restores the displacement formulation exactly.
    let back = mixed.with_formulation(Formulation::Displacement).unwrap();
    assert_eq!(back.energy(&x), e_plain);
    assert_eq!(back.new_stiffness().as_csmat().nnz(), plain.new_stiffness().as_csmat().nnz());
}

/// A model without a bulk/shear split.
struct Unsplit(LinearElastic);

impl Material for Unsplit {
    fn energy_density(&self, f: &Matrix3<f64>) -> f64 {
        self.0.energy_density(f)
    }
    fn first_piola(&self, f: &Matrix3<f64>) -> Result<Matrix3<f64>, MaterialError> {
        self.0.first_piola(f)
    }
    fn first_piola_derivative(&self, f: &Matrix3<f64>) -> Result<Matrix9, MaterialError> {
        self.0.first_piola_derivative(f)
    }
    fn linearized(&self) -> LinearElastic {
        self.0
    }
}

#[test]
fn mixed_refuses_a_material_without_a_split() {
    let mesh = irregular_mesh();
    let material: Arc<dyn Material> = Arc::new(Unsplit(LinearElastic::new(Lame { mu: 1.0, lambda: 1.0 })));
    let err = Assembler::new(&mesh, material).with_formulation(Formulation::Mixed).unwrap_err();
    assert!(err.to_string().contains("material 0"), "{err}");
}

/// The averaged volume of a vertex going through zero is an inverted state, reported
/// with a tet that shares the vertex, not a NaN.
#[test]
fn collapsed_vertex_volume_is_an_error_naming_a_tet() {
    let mesh = irregular_mesh();
    let material: Arc<dyn Material> = Arc::new(MooneyRivlin::new(1.0, 0.0, Compressibility::Bulk(100.0)).unwrap());
    let asm = Assembler::new(&mesh, material).with_formulation(Formulation::Mixed).unwrap();
    // Squash everything to a plane: every volume is zero.
    let x: Vec<f64> = asm.rest_positions().iter().enumerate().map(|(d, &v)| if d % 3 == 2 { 0.0 } else { v }).collect();
    let mut f = vec![1.0; asm.num_dofs()];
    assert!(matches!(asm.force(&x, &mut f), Err(AssemblyError::Inverted { .. })));
    assert!(f.iter().all(|&v| v == 0.0));
    assert_eq!(asm.energy(&x), f64::INFINITY);
}

/// Interior loads (the bubbles' share of a body force under 10-node mixed tets) enter the
/// condensed energy, force and tangent consistently at any load factor, and pass no net
/// force to the nodes: the bubble is not a partition of unity's member, so its load is
/// work-conjugate to β and what reaches the nodes is self-equilibrated.
#[test]
fn interior_loads_are_consistent_and_self_equilibrated() {
    let mesh = irregular_mesh();
    let nodes = QuadraticNodes::new(&mesh);
    let (_, material) = mixed_materials().swap_remove(1);
    let mut asm = Assembler::quadratic(&mesh, &nodes, vec![material], vec![0; mesh.num_tets()])
        .unwrap()
        .with_formulation(Formulation::LinearPressure)
        .unwrap();
    assert!(asm.has_interior_dofs());
    let mut loads = Vec::new();
    crate::interior_body_force_load(&asm, &vec![1e3; mesh.num_tets()], Vector3::new(3e4, -1e4, -9e4), &mut loads);
    assert!((loads[0].z + 9e7 * asm.rest_volume(0) * 32.0 / 105.0).abs() < 1e-9 * loads[0].norm());
    asm.set_interior_loads(loads);
    let n = asm.num_dofs();
    let t = 0.7;
    // At rest the interior loads alone push the nodes, with no resultant.
    let mut f = vec![0.0; n];
    asm.force_at(asm.rest_positions(), t, &mut f).unwrap();
    let scale = f.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(scale > 0.0, "interior loads reach the nodes");
    for c in 0..3 {
        let total: f64 = f.iter().skip(c).step_by(3).sum();
        assert!(total.abs() < 1e-10 * scale, "component {c}: net {total:e}");
    }
    let mut zero = vec![0.0; n];
    asm.force_at(asm.rest_positions(), 0.0, &mut zero).unwrap();
    assert!(zero.iter().all(|v| v.abs() < 1e-12 * scale), "t = 0 carries no interior load");
    // Derivatives at a deformed state, on every tenth DOF.
    let x = deformed(&asm, 1.0);
    asm.force_at(&x, t, &mut f).unwrap();
    let mut k = asm.new_stiffness();
    asm.stiffness_at(&x, t, &mut k).unwrap();
    let kd = dense(&k);
    let f_scale = f.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let k_scale = kd.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
    let h = 1e-7;
    for d in (0..n).step_by(10) {
        let (mut xp, mut xm) = (x.clone(), x.clone());
        xp[d] += h;
        xm[d] -= h;
        let fd = -(asm.energy_and_roundoff_at(&xp, t).0 - asm.energy_and_roundoff_at(&xm, t).0) / (2.0 * h);
        assert!((fd - f[d]).abs() < 1e-6 * f_scale, "f[{d}] {} vs -dE/dx {fd}", f[d]);
        let (mut fp, mut fm) = (vec![0.0; n], vec![0.0; n]);
        asm.force_at(&xp, t, &mut fp).unwrap();
        asm.force_at(&xm, t, &mut fm).unwrap();
        for r in 0..n {
            let fd = -(fp[r] - fm[r]) / (2.0 * h);
            assert!((fd - kd[r][d]).abs() < 1e-6 * k_scale, "K[{r}][{d}] {} vs -df/dx {fd}", kd[r][d]);
        }
    }
    // The bubbles move with the load.
    let (at_t, at_0) =
        (asm.interior_displacements(&x, t).unwrap().unwrap(), asm.interior_displacements(&x, 0.0).unwrap().unwrap());
    assert!(at_t.iter().zip(&at_0).any(|(a, b)| (a - b).norm() > 0.0));
}
