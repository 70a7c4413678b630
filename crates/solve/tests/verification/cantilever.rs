//! A slender cantilever against Timoshenko's tip deflection, with 4- and 10-node tets.

use super::*;
use std::time::Instant;
use tetfem_assembly::{surface_area, surface_traction_load, Formulation};
use tetfem_material::LinearElastic;
use tetfem_mesh::{box_mesh, BoxSplit};
use tetfem_solve::{solve_linear, solve_newton, StaticOptions};

/// Boundary faces whose three vertices satisfy `select`.
fn faces_where(mesh: &TetMesh, select: impl Fn(&Vector3<f64>) -> bool) -> Vec<[usize; 3]> {
    mesh.boundary_faces().into_iter().filter(|f| f.iter().all(|&v| select(&mesh.vertices()[v]))).collect()
}

/// A cantilever [0, L] × [0, d] × [0, d] of `m` elements through the depth (box cubes of
/// side d/m), clamped at x = 0 and loaded by the total force `p` in −z as a uniform shear
/// traction on the end face x = L, with the given material. Returns the mesh and the solution.
pub(super) fn cantilever(
    length: f64,
    depth: f64,
    m: usize,
    material: Arc<dyn Material>,
    p: f64,
    newton: Option<&StaticOptions>,
) -> (TetMesh, Assembler, StaticSolution) {
    let h = depth / m as f64;
    let nx = (length / h).round() as usize;
    let mesh = box_mesh([nx + 1, m + 1, m + 1], h, BoxSplit::Conforming).unwrap();
    let asm = Assembler::new(&mesh, material);
    let eps = 1e-9 * length;
    let dofs = prescribe(&mesh, |_, p| p.x < eps, |_| Vector3::zeros());
    let end = faces_where(&mesh, |p| p.x > length - eps);
    let area = surface_area(asm.rest_positions(), &end);
    assert!((area - depth * depth).abs() < 1e-12 * area);
    let mut f = vec![0.0; asm.num_dofs()];
    surface_traction_load(asm.rest_positions(), &end, Vector3::new(0.0, 0.0, -p / area), &mut f);
    let sol = match newton {
        Some(options) => solve_newton(&asm, &dofs, &f, options).unwrap(),
        None => solve_linear(&asm, &dofs, &f, &StaticOptions::default()).unwrap(),
    };
    assert!(sol.status.is_converged(), "{:?}", sol.status);
    (mesh, asm, sol)
}

/// Reference problem: Timoshenko's cantilever with a tip shear load,
/// δ = PL³/(3EI) + PL/(κGA), κ = 10(1+ν)/(12+11ν), G = E/(2(1+ν)); L = 1, 0.1 × 0.1.
#[test]
fn cantilever_converges_to_beam_theory() {
    let start = Instant::now();
    let (length, depth, youngs, poisson, p): (f64, f64, f64, f64, f64) = (1.0, 0.1, 1e6, 0.3, 1e-2);
    let inertia = depth.powi(4) / 12.0;
    let area = depth * depth;
    let kappa = 10.0 * (1.0 + poisson) / (12.0 + 11.0 * poisson);
    let shear = youngs / (2.0 * (1.0 + poisson));
    let bending = p * length.powi(3) / (3.0 * youngs * inertia);
    let timoshenko = bending + p * length / (kappa * shear * area);
    eprintln!(
        "cantilever L = 1, 0.1 × 0.1, E = 1e6, ν = 0.3, P = {p}: Euler–Bernoulli {bending:.6e}, \
         Timoshenko {timoshenko:.6e}"
    );
    eprintln!("{:>6} {:>8} {:>14} {:>9}", "depth", "DOFs", "deflection", "error %");
    let material: Arc<dyn Material> = Arc::new(LinearElastic::new(lame(youngs, poisson)));
    let mut errors = Vec::new();
    for m in [1, 2, 4, 8] {
        let (mesh, asm, sol) = cantilever(length, depth, m, material.clone(), p, None);
        let end: Vec<usize> = (0..mesh.num_vertices()).filter(|&v| mesh.vertices()[v].x > length - 1e-9).collect();
        let deflection = -end.iter().map(|&v| displacement(&sol, &mesh, v).z).sum::<f64>() / end.len() as f64;
        let error = (deflection - timoshenko).abs() / timoshenko;
        eprintln!("{m:>6} {:>8} {deflection:>14.6e} {:>9.3}", asm.num_dofs(), 100.0 * error);
        errors.push(error);
    }
    // P1 tets lock in bending: the deflection is below Timoshenko's at every level and the
    // error shrinks slowly with the elements through the depth (the README's verification
    // paragraph lists the errors per level). 16 elements would be too slow for the suite;
    // extrapolated, the sequence ends slightly below Timoshenko, as a clamped 3D beam is a
    // little stiffer than the beam theory assumes.
    assert!(errors.windows(2).all(|w| w[1] < w[0]), "errors do not shrink: {errors:?}");
    // Within 5 % at the finest level: close enough to show the locking wears off with
    // refinement, with room left for the slow P1 convergence.
    assert!(*errors.last().unwrap() < 0.05, "finest error {:?}", errors.last());
    eprintln!("cantilever_converges_to_beam_theory: {:.2} s", start.elapsed().as_secs_f64());
}

/// Mean z displacement of the end face's vertices of the cantilever of `m` elements
/// through the depth (see [`cantilever`]), with elements of `order` and `formulation`,
/// under the total tip shear `p` (linear statics); with the number of DOFs.
pub(super) fn tip_deflection(
    order: ElementOrder,
    formulation: Formulation,
    (length, depth): (f64, f64),
    m: usize,
    material: Arc<dyn Material>,
    p: f64,
) -> (f64, usize) {
    let h = depth / m as f64;
    let nx = (length / h).round() as usize;
    let mesh = box_mesh([nx + 1, m + 1, m + 1], h, BoxSplit::Conforming).unwrap();
    let eps = 1e-9 * length;
    let end = faces_where(&mesh, |x| x.x > length - eps);
    let area = depth * depth;
    let traction = Vector3::new(0.0, 0.0, -p / area);
    let (asm, positions, quadratic) = match order {
        ElementOrder::Tet4 => (Assembler::new(&mesh, material), mesh.vertices().to_vec(), None),
        ElementOrder::Tet10 => {
            let (q, asm, positions) = quadratic_model(&mesh, material);
            (asm, positions, Some(q))
        }
    };
    let asm = asm.with_formulation(formulation).unwrap();
    let mut f = vec![0.0; asm.num_dofs()];
    match &quadratic {
        None => surface_traction_load(asm.rest_positions(), &end, traction, &mut f),
        Some(q) => {
            let faces: Vec<[usize; 6]> = end.iter().map(|&face| q.face_nodes(face).unwrap()).collect();
            tetfem_assembly::quadratic_surface_traction_load(asm.rest_positions(), &faces, traction, &mut f);
        }
    }
    let total: f64 = f.iter().skip(2).step_by(3).sum();
    assert!((total + p).abs() < 1e-12 * p, "load {total}");
    let dofs = prescribe_nodes(&positions, |n| positions[n].x < eps, |_| Vector3::zeros());
    let sol = solve_linear(&asm, &dofs, &f, &StaticOptions::default()).unwrap();
    assert!(sol.status.is_converged(), "{:?}", sol.status);
    // Mean z displacement of the end face's vertices (for 10-node tets too: the vertices
    // are the first nodes).
    let tip: Vec<usize> = (0..mesh.num_vertices()).filter(|&v| mesh.vertices()[v].x > length - eps).collect();
    let deflection = -tip.iter().map(|&v| sol.positions[3 * v + 2] - positions[v].z).sum::<f64>() / tip.len() as f64;
    (deflection, asm.num_dofs())
}

/// Timoshenko's tip deflection of a cantilever of square section `depth` × `depth` under
/// the tip shear `p`: δ = PL³/(3EI) + PL/(κGA), κ = 10(1+ν)/(12+11ν), G = E/(2(1+ν)).
pub(super) fn timoshenko(length: f64, depth: f64, youngs: f64, poisson: f64, p: f64) -> f64 {
    let inertia = depth.powi(4) / 12.0;
    let kappa = 10.0 * (1.0 + poisson) / (12.0 + 11.0 * poisson);
    let shear = youngs / (2.0 * (1.0 + poisson));
    p * length.powi(3) / (3.0 * youngs * inertia) + p * length / (kappa * shear * depth * depth)
}

/// Reference problem: the cantilever of [`cantilever_converges_to_beam_theory`] with
/// 10-node tets, which do not lock in bending: the tip deflection against Timoshenko's.
#[test]
fn cantilever_quadratic_elements() {
    let start = Instant::now();
    let (length, depth, youngs, poisson, p): (f64, f64, f64, f64, f64) = (1.0, 0.1, 1e6, 0.3, 1e-2);
    let timoshenko = timoshenko(length, depth, youngs, poisson, p);
    let material: Arc<dyn Material> = Arc::new(LinearElastic::new(lame(youngs, poisson)));
    eprintln!("{:>6} {:>8} {:>14} {:>9}", "depth", "DOFs", "deflection", "error %");
    let mut errors = Vec::new();
    for m in [1, 2, 4] {
        let (deflection, num_dofs) =
            tip_deflection(ElementOrder::Tet10, Formulation::Displacement, (length, depth), m, material.clone(), p);
        let error = (deflection - timoshenko).abs() / timoshenko;
        eprintln!("{m:>6} {num_dofs:>8} {deflection:>14.6e} {:>9.3}", 100.0 * error);
        errors.push(error);
    }
    // No locking: one element through the depth is already within a few percent, and the
    // errors approach the small amount by which the clamped 3D beam is stiffer than
    // Timoshenko's (the P1 sequence extrapolates to the same deflection), which the 1 % bound
    // at the finest level leaves room for.
    assert!(errors.windows(2).all(|w| w[1] < w[0]), "errors do not shrink: {errors:?}");
    assert!(errors[0] < 0.05, "one P2 element through the depth: {:?}", errors);
    assert!(*errors.last().unwrap() < 0.01, "{errors:?}");
    eprintln!("cantilever_quadratic_elements: {:.2} s", start.elapsed().as_secs_f64());
}
