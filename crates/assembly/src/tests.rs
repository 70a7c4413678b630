use super::*;
use nalgebra::{Rotation3, Vector3};
use std::sync::Arc;
use tetfem_material::{Lame, LinearElastic, Material, NeoHookean};
use tetfem_mesh::{box_mesh, BoxSplit, TetMesh};

/// Deterministic pseudo-random numbers in [-1, 1) (a 64-bit LCG), so tests need no seed.
pub(crate) struct Lcg(pub(crate) u64);
impl Lcg {
    pub(crate) fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }
}

/// A 4×3×3 box with jittered vertices: irregular tets of several shapes.
pub(crate) fn irregular_mesh() -> TetMesh {
    let mesh = box_mesh([4, 3, 3], 0.1, BoxSplit::Conforming).unwrap();
    let mut rng = Lcg(7);
    let v = mesh.vertices().iter().map(|p| p + Vector3::new(rng.next(), rng.next(), rng.next()) * 0.02).collect();
    TetMesh::new(v, mesh.tets().to_vec()).unwrap().0
}

pub(crate) fn materials() -> Vec<(&'static str, Arc<dyn Material>)> {
    let lame = Lame::from_youngs_poisson(1e6, 0.45).unwrap();
    vec![("linear", Arc::new(LinearElastic::new(lame))), ("neohookean", Arc::new(NeoHookean::new(lame)))]
}

/// Rest positions plus a smooth, large deformation plus jitter.
pub(crate) fn deformed(asm: &Assembler, amount: f64) -> Vec<f64> {
    let mut rng = Lcg(11);
    let x0 = asm.rest_positions();
    (0..x0.len())
        .map(|d| {
            let p = Vector3::new(x0[d - d % 3], x0[d - d % 3 + 1], x0[d - d % 3 + 2]);
            let smooth = [0.3 * p.y * p.z, -0.2 * p.x * p.x, 0.25 * p.x * p.y][d % 3];
            x0[d] + amount * (smooth + 0.003 * rng.next())
        })
        .collect()
}

pub(crate) fn dense(k: &StiffnessMatrix) -> Vec<Vec<f64>> {
    let m = k.as_csmat();
    let mut out = vec![vec![0.0; m.cols()]; m.rows()];
    for (v, (r, c)) in m.iter() {
        out[r][c] = *v;
    }
    out
}

#[test]
fn force_is_minus_energy_gradient() {
    let mesh = irregular_mesh();
    for (name, material) in materials() {
        let asm = Assembler::new(&mesh, material);
        let x = deformed(&asm, 1.0);
        let mut f = vec![0.0; asm.num_dofs()];
        asm.force(&x, &mut f).unwrap();
        let h = 1e-7;
        let mut max_err: f64 = 0.0;
        let scale = f.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for d in 0..asm.num_dofs() {
            let mut xp = x.clone();
            let mut xm = x.clone();
            xp[d] += h;
            xm[d] -= h;
            let fd = -(asm.energy(&xp) - asm.energy(&xm)) / (2.0 * h);
            max_err = max_err.max((fd - f[d]).abs() / scale);
        }
        // Central differences with h = 1e-7 on positions of size 0.1: error about 1e-8 of
        // the force scale; a wrong term would be O(1).
        assert!(max_err < 1e-6, "{name}: f vs -dE/dx, max rel err {max_err:e}");
    }
}

#[test]
fn stiffness_is_minus_force_jacobian_and_symmetric() {
    let mesh = irregular_mesh();
    for (name, material) in materials() {
        let asm = Assembler::new(&mesh, material);
        let x = deformed(&asm, 1.0);
        let mut k = asm.new_stiffness();
        asm.stiffness(&x, &mut k).unwrap();
        let kd = dense(&k);
        let n = asm.num_dofs();
        let scale = kd.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
        let h = 1e-7;
        let mut max_err: f64 = 0.0;
        for d in 0..n {
            let mut xp = x.clone();
            let mut xm = x.clone();
            xp[d] += h;
            xm[d] -= h;
            let mut fp = vec![0.0; n];
            let mut fm = vec![0.0; n];
            asm.force(&xp, &mut fp).unwrap();
            asm.force(&xm, &mut fm).unwrap();
            for r in 0..n {
                let fd = -(fp[r] - fm[r]) / (2.0 * h);
                max_err = max_err.max((fd - kd[r][d]).abs() / scale);
            }
        }
        assert!(max_err < 1e-6, "{name}: K vs -df/dx, max rel err {max_err:e}");
        for r in 0..n {
            for c in 0..n {
                assert!((kd[r][c] - kd[c][r]).abs() <= 1e-12 * scale, "{name}: K not symmetric at ({r}, {c})");
            }
        }
    }
}

#[test]
fn rigid_motions_give_zero_force() {
    let mesh = irregular_mesh();
    for (name, material) in materials() {
        let asm = Assembler::new(&mesh, material);
        let x0 = asm.rest_positions();
        let shift = Vector3::new(0.3, -1.7, 2.2);
        let translated: Vec<f64> = x0.iter().enumerate().map(|(d, x)| x + shift[d % 3]).collect();
        let mut f = vec![0.0; asm.num_dofs()];
        asm.force(&translated, &mut f).unwrap();
        let fmax = f.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        // Force scale of a unit strain on these elements: E·h² ≈ 1e6 · 0.01.
        assert!(fmax < 1e-6, "{name}: translation gives force {fmax:e}");
        assert!(asm.energy(&translated).abs() < 1e-9);
        if name == "neohookean" {
            let r = Rotation3::from_axis_angle(&Vector3::y_axis(), 1.1);
            let rotated: Vec<f64> = x0
                .chunks(3)
                .flat_map(|p| {
                    let q = r * Vector3::new(p[0], p[1], p[2]) + shift;
                    [q.x, q.y, q.z]
                })
                .collect();
            asm.force(&rotated, &mut f).unwrap();
            let fmax = f.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            assert!(fmax < 1e-6, "rotation gives Neo-Hookean force {fmax:e}");
        }
    }
}

/// The bits of K, f and E at `x`, assembled on a pool of `threads` threads.
pub(crate) fn assembly_bits(asm: &Assembler, x: &[f64], threads: usize) -> (Vec<u64>, Vec<u64>, u64) {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| {
        let mut k = asm.new_stiffness();
        asm.stiffness(x, &mut k).unwrap();
        let mut f = vec![0.0; asm.num_dofs()];
        asm.force(x, &mut f).unwrap();
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        (bits(k.as_csmat().data()), bits(&f), asm.energy(x).to_bits())
    })
}

#[test]
fn results_are_bitwise_identical_for_any_thread_count() {
    let mesh = box_mesh([9, 6, 5], 0.05, BoxSplit::Conforming).unwrap();
    let (_, material) = materials().pop().unwrap();
    let asm = Assembler::new(&mesh, material);
    let x = deformed(&asm, 0.5);
    let run = |threads| assembly_bits(&asm, &x, threads);
    let one = run(1);
    for threads in [2, 3, 7] {
        assert!(run(threads) == one, "{threads} threads differ from 1");
    }
}

#[test]
fn inverted_element_is_named() {
    let mesh = box_mesh([2, 2, 2], 1.0, BoxSplit::Conforming).unwrap();
    let lame = Lame::from_youngs_poisson(1e6, 0.3).unwrap();
    let asm = Assembler::new(&mesh, Arc::new(NeoHookean::new(lame)));
    let mut x = asm.rest_positions().to_vec();
    // Push corner (1, 1, 1), vertex 7, through the opposite corner.
    for c in 0..3 {
        x[21 + c] = -1.0;
    }
    assert_eq!(asm.energy(&x), f64::INFINITY);
    let mut f = vec![1.0; 24];
    let err = asm.force(&x, &mut f).unwrap_err();
    assert!(f.iter().all(|&v| v == 0.0), "force after a failure");
    let mut k = asm.new_stiffness();
    asm.stiffness(asm.rest_positions(), &mut k).unwrap();
    assert_eq!(asm.stiffness(&x, &mut k).unwrap_err(), err);
    assert!(k.as_csmat().data().iter().all(|&v| v == 0.0), "stiffness after a failure");
    let (j, e) = asm.min_jacobian(&x);
    assert!(j < 0.0);
    match err {
        AssemblyError::Inverted { element, .. } => {
            let first = (0..asm.num_elements()).find(|&e| asm.deformation_gradient(&x, e).determinant() <= 0.0);
            assert_eq!(Some(element), first);
            assert!(asm.deformation_gradient(&x, e).determinant() <= 0.0);
        }
        other => panic!("unexpected {other:?}"),
    }
}

#[test]
fn reduced_matrix_removes_fixed_rows_and_columns() {
    let mesh = irregular_mesh();
    let (_, material) = materials().remove(0);
    let asm = Assembler::new(&mesh, material);
    let x = asm.rest_positions().to_vec();
    let mut k = asm.new_stiffness();
    asm.stiffness(&x, &mut k).unwrap();
    let fixed = [(0, 0.0), (1, 0.01), (5, 0.0), (17, -0.02), (40, 0.0)];
    let dofs = DofMap::new(asm.num_dofs(), fixed).unwrap();
    let reduced = ReducedMatrix::new(&k, &dofs);
    let kd = dense(&k);
    let r = reduced.as_csmat();
    assert_eq!(r.rows(), asm.num_dofs() - fixed.len());
    for (v, (i, j)) in r.iter() {
        assert_eq!(*v, kd[dofs.free_dofs()[i]][dofs.free_dofs()[j]]);
    }
    let nnz_expected = dofs
        .free_dofs()
        .iter()
        .map(|&i| dofs.free_dofs().iter().filter(|&&j| k.as_csmat().get(i, j).is_some()).count())
        .sum::<usize>();
    assert_eq!(r.nnz(), nnz_expected);
    assert_eq!(dofs.prescribed()[17], -0.02);
    assert!(dofs.is_fixed(40) && !dofs.is_fixed(41));
    assert!(matches!(DofMap::new(6, [(6, 0.0)]), Err(AssemblyError::DofOutOfRange { dof: 6, .. })));
    assert!(matches!(DofMap::new(6, [(2, f64::NAN)]), Err(AssemblyError::InvalidPrescribed { dof: 2, .. })));
}

#[test]
fn reduced_matrix_over_many_row_ranges_is_the_restriction_with_or_without_refill_map() {
    // 5,184 DOFs, some of them fixed: the reduction's parallel row ranges (2,048 free
    // rows each) meet inside the matrix, and both ways of building it agree entry for
    // entry with the full matrix's free–free entries.
    let mesh = box_mesh([12, 12, 12], 0.1, BoxSplit::Conforming).unwrap();
    let (_, material) = materials().remove(1); // Neo-Hookean: K changes with x
    let asm = Assembler::new(&mesh, material);
    let x = deformed(&asm, 0.2);
    let mut k = asm.new_stiffness();
    asm.stiffness(&x, &mut k).unwrap();
    let fixed: Vec<(usize, f64)> = (0..asm.num_dofs()).filter(|d| d % 7 == 3 || *d < 30).map(|d| (d, 0.0)).collect();
    let dofs = DofMap::new(asm.num_dofs(), fixed).unwrap();
    assert!(dofs.num_free() > 2 * 2048);
    let full = k.as_csmat();
    let expected: usize = dofs
        .free_dofs()
        .iter()
        .map(|&d| full.outer_view(d).unwrap().iter().filter(|&(c, _)| !dofs.is_fixed(c)).count())
        .sum();
    let mut mapped = ReducedMatrix::new(&k, &dofs);
    let once = ReducedMatrix::once(&k, &dofs);
    for r in [mapped.as_csmat(), once.as_csmat()] {
        assert_eq!((r.rows(), r.cols(), r.nnz()), (dofs.num_free(), dofs.num_free(), expected));
        for (v, (i, j)) in r.iter() {
            assert_eq!(Some(v), full.get(dofs.free_dofs()[i], dofs.free_dofs()[j]));
        }
    }
    assert_eq!(mapped.as_csmat(), once.as_csmat());
    // A refill through the map gives the new values.
    asm.stiffness(&deformed(&asm, 0.4), &mut k).unwrap();
    mapped.refill(&k);
    assert_eq!(mapped.as_csmat(), ReducedMatrix::once(&k, &dofs).as_csmat());
    assert_ne!(mapped.as_csmat(), once.as_csmat());
}

#[test]
fn linear_force_is_minus_k_times_displacement() {
    // For the linear model f(x) = −K (x − X) exactly: what linear statics relies on.
    let mesh = irregular_mesh();
    let (_, material) = materials().remove(0);
    let asm = Assembler::new(&mesh, material);
    let x = deformed(&asm, 0.3);
    let mut k = asm.new_stiffness();
    asm.stiffness(&x, &mut k).unwrap();
    let mut f = vec![0.0; asm.num_dofs()];
    asm.force(&x, &mut f).unwrap();
    let u: Vec<f64> = x.iter().zip(asm.rest_positions()).map(|(a, b)| a - b).collect();
    let ku = k.as_csmat() * &sprs::CsVec::new(u.len(), (0..u.len()).collect(), u.clone());
    let scale = f.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    for d in 0..u.len() {
        let kud = ku.get(d).copied().unwrap_or(0.0);
        assert!((f[d] + kud).abs() <= 1e-10 * scale, "dof {d}");
    }
}

/// The coloured sums agree with plain serial sums over the elements in increasing order
/// (the order before colouring) to roundoff.
#[test]
fn coloured_sums_match_a_serial_sum() {
    let mesh = box_mesh([11, 3, 3], 0.1, BoxSplit::Conforming).unwrap();
    let (_, material) = materials().pop().unwrap();
    let asm = Assembler::new(&mesh, material.clone());
    let x = deformed(&asm, 0.5);
    let n = asm.num_dofs();
    let (mut f_ref, mut k_ref) = (vec![0.0; n], vec![vec![0.0; n]; n]);
    for e in 0..asm.num_elements() {
        let nodes = asm.element_nodes(e);
        let at = |y: &[f64], a: usize| Vector3::new(y[3 * nodes[a]], y[3 * nodes[a] + 1], y[3 * nodes[a] + 2]);
        let rest = crate::element::TetRest::new([0, 1, 2, 3].map(|a| at(asm.rest_positions(), a))).unwrap();
        let fm = crate::element::deformation_gradient(&rest, [0, 1, 2, 3].map(|a| at(&x, a)));
        let (mut fe, mut ke) = ([0.0; 12], [0.0; 144]);
        crate::element::element_force(&rest, material.as_ref(), &fm, &mut fe).unwrap();
        crate::element::element_stiffness(&rest, material.as_ref(), &fm, &mut ke).unwrap();
        let dof = |r: usize| 3 * nodes[r / 3] + r % 3;
        for r in 0..12 {
            f_ref[dof(r)] += fe[r];
            for c in 0..12 {
                k_ref[dof(r)][dof(c)] += ke[12 * r + c];
            }
        }
    }
    let max_diff = |a: &[f64], b: &[f64]| {
        let scale = b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        a.iter().zip(b).fold(0.0f64, |m, (p, q)| m.max((p - q).abs())) / scale
    };
    let mut f = vec![0.0; n];
    asm.force(&x, &mut f).unwrap();
    let mut k = asm.new_stiffness();
    asm.stiffness(&x, &mut k).unwrap();
    // A sum of at most 24 terms in another order: a few ulps of the largest entry.
    let f_err = max_diff(&f, &f_ref);
    assert!(f_err <= 1e-14, "force differs from the serial sum by {f_err:e}");
    let k_err = max_diff(&dense(&k).concat(), &k_ref.concat());
    assert!(k_err <= 1e-14, "stiffness differs from the serial sum by {k_err:e}");
}
