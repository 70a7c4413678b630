//! The 20×8×8 reference beam of `data/scenes/beam.toml` with the non-conforming `Legacy5`
//! split and the conforming one, against a refined reference.

use super::*;
use std::time::Instant;
use tetfem_material::LinearElastic;
use tetfem_mesh::{box_mesh, BoxSplit};
use tetfem_solve::{solve_linear, StaticOptions};

/// The reference beam (E = 1e7, ν = 0.45, linear), box `dims` with spacing `h`: clamped at
/// x ≤ h/2, and the total force `total` (in −z) shared equally by the bottom (z = 0)
/// vertices with x ≥ 0.225, the region the `tetfem beam` rule x > (⌊20/2⌋ − 1)·h − h/2
/// selects on its 20 × 8 × 8 grid. Returns the largest displacement and the number of
/// loaded vertices.
fn course_beam(dims: [usize; 3], h: f64, split: BoxSplit, total: f64) -> (f64, usize) {
    let mesh = box_mesh(dims, h, split).unwrap();
    let asm = Assembler::new(&mesh, Arc::new(LinearElastic::new(lame(1e7, 0.45))));
    let dofs = prescribe(&mesh, |_, p| p.x <= h / 2.0, |_| Vector3::zeros());
    let loaded: Vec<usize> = (0..mesh.num_vertices())
        .filter(|&v| mesh.vertices()[v].x >= 0.225 - 1e-9 && mesh.vertices()[v].z < h / 2.0)
        .collect();
    let mut f = vec![0.0; asm.num_dofs()];
    for &v in &loaded {
        f[3 * v + 2] = -total / loaded.len() as f64;
    }
    let sol = solve_linear(&asm, &dofs, &f, &StaticOptions::default()).unwrap();
    assert!(sol.status.is_converged());
    (max_displacement(&sol, &mesh), loaded.len())
}

/// Reference problem: the reference beam (20 × 8 × 8 vertices, h = 0.025, −50 N on each of
/// the 88 loaded bottom vertices, 4400 N in all), solved with the non-conforming `Legacy5`
/// split of the original reference code and with the conforming split, against the same
/// beam at h/2 (39 × 15 × 15, conforming) with the same 4400 N shared equally by the 315
/// bottom vertices of the same region x ∈ [0.225, 0.475]. Both coarse and fine loads are
/// equal node forces on that region with the same total.
#[test]
fn legacy_split_error() {
    let start = Instant::now();
    let (dims, h) = ([20, 8, 8], 0.025);
    // The `tetfem beam` load rule selects exactly the region used here on the coarse grid.
    let course_rule = box_mesh(dims, h, BoxSplit::Conforming)
        .unwrap()
        .vertices()
        .iter()
        .filter(|p| p.x > (dims[0] / 2 - 1) as f64 * h - h / 2.0 && p.z < h / 2.0)
        .count();
    assert_eq!(course_rule, 88);
    let total = 50.0 * course_rule as f64;
    let (legacy, n_legacy) = course_beam(dims, h, BoxSplit::Legacy5, total);
    let (conforming, n_conforming) = course_beam(dims, h, BoxSplit::Conforming, total);
    let (reference, n_reference) = course_beam([39, 15, 15], h / 2.0, BoxSplit::Conforming, total);
    assert_eq!((n_legacy, n_conforming, n_reference), (88, 88, 315));
    let err_legacy = (legacy - reference).abs() / reference;
    let err_conforming = (conforming - reference).abs() / reference;
    eprintln!("course beam, max displacement (4400 N on the bottom face x ≥ 0.225):");
    eprintln!("  reference h/2 conforming (39×15×15): {reference:.6e} m");
    eprintln!("  Legacy5 (20×8×8):                    {legacy:.6e} m, error {:.3} %", 100.0 * err_legacy);
    eprintln!("  Conforming (20×8×8):                 {conforming:.6e} m, error {:.3} %", 100.0 * err_conforming);
    // Both splits are too stiff (the errors are in the README's verification paragraph), and
    // the non-conforming split is the stiffer of the two: its mismatched face diagonals do
    // not make it softer here, so its error is the larger.
    assert!(err_legacy > err_conforming, "legacy {err_legacy} vs conforming {err_conforming}");
    eprintln!("legacy_split_error: {:.2} s", start.elapsed().as_secs_f64());
}
