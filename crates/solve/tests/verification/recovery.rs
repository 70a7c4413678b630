//! Recovered stresses against closed forms: Lamé's thick-walled cylinder and sphere under
//! internal pressure (the hoop stress at the inner wall, the L2 error of the raw and the
//! recovered field with their rates, the effectivity of the Zienkiewicz–Zhu estimate),
//! Kirsch's plate with a hole and pure bending.

use super::*;
use std::f64::consts::FRAC_PI_2;
use tetfem_assembly::{pressure_load, quadratic_pressure_load, recover_stresses};
use tetfem_material::LinearElastic;
use tetfem_mesh::{box_mesh, BoxSplit};
use tetfem_solve::{solve_linear, StaticOptions};

/// Inner and outer radius, pressure, Young's modulus, Poisson's ratio.
const INNER: f64 = 1.0;
const OUTER: f64 = 2.0;
const PRESSURE: f64 = 1e5;
const YOUNGS: f64 = 1e7;
const POISSON: f64 = 0.3;

/// Lamé's plane-strain stress at `x`: σ_r = A − B/r², σ_θ = A + B/r², σ_z = ν(σ_r + σ_θ).
fn exact_stress(x: &Vector3<f64>) -> Matrix3<f64> {
    let (a2, b2) = (INNER * INNER, OUTER * OUTER);
    let (a, b) = (PRESSURE * a2 / (b2 - a2), PRESSURE * a2 * b2 / (b2 - a2));
    let r2 = x.x * x.x + x.y * x.y;
    let (radial, hoop) = (a - b / r2, a + b / r2);
    let er = Vector3::new(x.x, x.y, 0.0) / r2.sqrt();
    let et = Vector3::new(-er.y, er.x, 0.0);
    er * er.transpose() * radial
        + et * et.transpose() * hoop
        + Vector3::z() * Vector3::z().transpose() * 2.0 * POISSON * a
}

/// The hoop stress at the inner wall: p (a² + b²)/(b² − a²).
fn exact_inner_hoop() -> f64 {
    PRESSURE * (INNER * INNER + OUTER * OUTER) / (OUTER * OUTER - INNER * INNER)
}

/// A quarter of the wall, `n` cells through it, `around_factor` times as many cells
/// around as square cells would need (the straight-sided facets of the walls are the
/// geometry's error, which 10-node tets would otherwise see first), two layers of depth h
/// each: a box of cells mapped to (r, θ, z).
fn quarter_ring(n: usize, around_factor: usize) -> TetMesh {
    let around = 2 * around_factor * (1.2 * n as f64).ceil() as usize;
    let h = (OUTER - INNER) / n as f64;
    let cells = box_mesh([n + 1, around + 1, 3], 1.0, BoxSplit::Conforming).unwrap();
    let vertices = cells
        .vertices()
        .iter()
        .map(|p| {
            let (r, theta) = (INNER + (OUTER - INNER) * p.x / n as f64, FRAC_PI_2 * p.y / around as f64);
            Vector3::new(r * theta.cos(), r * theta.sin(), h * p.z)
        })
        .collect();
    TetMesh::new(vertices, cells.tets().to_vec()).unwrap().0
}

/// The element whose centroid is nearest `point`: the one whose own stress a user would
/// read there.
fn nearest_element(mesh: &TetMesh, point: &Vector3<f64>) -> usize {
    let centroid = |e: usize| mesh.tets()[e].iter().map(|&w| mesh.vertices()[w]).sum::<Vector3<f64>>() / 4.0;
    (0..mesh.num_tets())
        .min_by(|&a, &b| (centroid(a) - point).norm().total_cmp(&(centroid(b) - point).norm()))
        .expect("a mesh with elements")
}

/// Element `e`'s own (small-strain, linear material) stress at barycentric point `l`.
fn raw_stress(asm: &Assembler, positions: &[f64], e: usize, l: &[f64; 4]) -> Matrix3<f64> {
    asm.element_material(e).first_piola(&asm.deformation_gradient_at(positions, e, l)).unwrap()
}

/// s : C⁻¹ : s for isotropic linear elasticity with `lame`.
fn compliance(lame: Lame, s: &Matrix3<f64>) -> f64 {
    (s.norm_squared() - lame.lambda / (3.0 * lame.lambda + 2.0 * lame.mu) * s.trace().powi(2)) / (2.0 * lame.mu)
}

/// One level: the errors of the raw and the recovered stress.
struct Level {
    n: usize,
    dofs: usize,
    raw_hoop: f64,
    recovered_hoop: f64,
    raw_l2: f64,
    recovered_l2: f64,
    exact_energy: f64,
    estimate: f64,
}

fn solve_level(order: ElementOrder, n: usize) -> Level {
    let mesh = quarter_ring(n, if order == ElementOrder::Tet10 { 4 } else { 1 });
    let material: Arc<dyn Material> = Arc::new(LinearElastic::new(lame(YOUNGS, POISSON)));
    let (asm, quadratic) = match order {
        ElementOrder::Tet4 => (Assembler::new(&mesh, material), None),
        ElementOrder::Tet10 => {
            let (q, asm, _) = quadratic_model(&mesh, material);
            (asm, Some(q))
        }
    };
    let rest = asm.rest_positions().to_vec();
    let inner: Vec<[usize; 3]> = mesh
        .boundary_faces()
        .into_iter()
        .filter(|f| f.iter().all(|&v| (mesh.vertices()[v].xy().norm() - INNER).abs() < 1e-9))
        .collect();
    let mut f = vec![0.0; asm.num_dofs()];
    match &quadratic {
        None => pressure_load(&rest, &inner, PRESSURE, &mut f),
        Some(q) => {
            let faces: Vec<[usize; 6]> = inner.iter().map(|&face| q.face_nodes(face).unwrap()).collect();
            quadratic_pressure_load(&rest, &faces, PRESSURE, &mut f);
        }
    }
    // Symmetry on the planes x = 0 and y = 0, plane strain between z = 0 and the top.
    let top = 2.0 * (OUTER - INNER) / n as f64;
    let mut fixed = Vec::new();
    for node in 0..asm.num_nodes() {
        let x = vertex(&rest, node);
        for (c, on) in
            [x.x.abs() < 1e-9, x.y.abs() < 1e-9, x.z.abs() < 1e-9 || (x.z - top).abs() < 1e-9].into_iter().enumerate()
        {
            if on {
                fixed.push((3 * node + c, 0.0));
            }
        }
    }
    let dofs = DofMap::new(asm.num_dofs(), fixed).unwrap();
    let sol = solve_linear(&asm, &dofs, &f, &StaticOptions::default()).unwrap();
    assert!(sol.status.is_converged(), "{:?}", sol.status);
    let recovered = recover_stresses(&asm, &mesh, &sol.positions).unwrap();
    // The critical point: the inner wall at 45°, mid-depth (a vertex of every level).
    let critical = Vector3::new(INNER * (FRAC_PI_2 * 0.5).cos(), INNER * (FRAC_PI_2 * 0.5).sin(), top / 2.0);
    let v = (0..mesh.num_vertices()).find(|&v| (mesh.vertices()[v] - critical).norm() < 1e-9).expect("critical vertex");
    let hoop_dir = Vector3::new(-critical.y, critical.x, 0.0).normalize();
    let hoop = |s: &Matrix3<f64>| (hoop_dir.transpose() * s * hoop_dir)[(0, 0)];
    let raw_stress = |e: usize, l: &[f64; 4]| raw_stress(&asm, &sol.positions, e, l);
    let nearest = nearest_element(&mesh, &critical);
    let lame = lame(YOUNGS, POISSON);
    let compliance = |s: &Matrix3<f64>| compliance(lame, s);
    let (mut raw_l2, mut recovered_l2, mut exact_energy, mut scale) = (0.0, 0.0, 0.0, 0.0);
    for e in 0..mesh.num_tets() {
        let xs = mesh.tets()[e].map(|w| mesh.vertices()[w]);
        let volume = mesh.tet_volume(e);
        for (l, w) in keast11() {
            let x = xs[0] * l[0] + xs[1] * l[1] + xs[2] * l[2] + xs[3] * l[3];
            let (exact, raw, star) = (exact_stress(&x), raw_stress(e, &l), recovered.at(&asm, e, &l));
            raw_l2 += w * volume * (raw - exact).norm_squared();
            recovered_l2 += w * volume * (star - exact).norm_squared();
            exact_energy += w * volume * compliance(&(raw - exact));
            scale += w * volume * exact.norm_squared();
        }
    }
    Level {
        n,
        dofs: dofs.num_free(),
        raw_hoop: hoop(&raw_stress(nearest, &[0.25; 4])),
        recovered_hoop: hoop(&recovered.nodal[v]),
        raw_l2: (raw_l2 / scale).sqrt(),
        recovered_l2: (recovered_l2 / scale).sqrt(),
        exact_energy: exact_energy.sqrt(),
        estimate: recovered.estimate,
    }
}

/// Reference problem: Lamé's thick-walled cylinder (a = 1, b = 2, plane strain, E = 1e7,
/// ν = 0.3) under internal pressure 1e5 Pa, a quarter with symmetry planes, n cells
/// through the wall; straight-sided elements on the curved walls.
#[test]
fn thick_cylinder_recovered_stress() {
    let hoop = exact_inner_hoop();
    eprintln!("Lamé cylinder a = 1, b = 2, p = 1e5: hoop stress at the inner wall {hoop:.1} Pa");
    eprintln!(
        "{:>8} {:>3} {:>6} {:>12} {:>12} {:>10} {:>6} {:>10} {:>6} {:>11}",
        "order", "n", "free", "raw σθ err", "rec. σθ err", "raw L2", "rate", "rec. L2", "rate", "effectivity"
    );
    let mut results = Vec::new();
    for (order, sides) in [(ElementOrder::Tet4, [2usize, 4, 8]), (ElementOrder::Tet10, [1, 2, 4])] {
        let levels: Vec<Level> = sides.iter().map(|&n| solve_level(order, n)).collect();
        for (i, l) in levels.iter().enumerate() {
            let rates = (i > 0).then(|| {
                let p = &levels[i - 1];
                let hr = p.n as f64 / l.n as f64;
                ((p.raw_l2 / l.raw_l2).ln() / hr.recip().ln(), (p.recovered_l2 / l.recovered_l2).ln() / hr.recip().ln())
            });
            eprintln!(
                "{:>8} {:>3} {:>6} {:>12.4} {:>12.4} {:>10.3e} {:>6} {:>10.3e} {:>6} {:>11.3}",
                if order == ElementOrder::Tet4 { "4-node" } else { "10-node" },
                l.n,
                l.dofs,
                (l.raw_hoop - hoop) / hoop,
                (l.recovered_hoop - hoop) / hoop,
                l.raw_l2,
                rates.map_or("-".into(), |r| format!("{:.2}", r.0)),
                l.recovered_l2,
                rates.map_or("-".into(), |r| format!("{:.2}", r.1)),
                l.estimate / l.exact_energy
            );
        }
        results.push((order, levels));
    }
    // Measured (P1 n = 2, 4, 8; P2 n = 1, 2, 4): hoop stress at the critical point,
    // recovered −19.3, −5.2, +1.7 % and −0.16 % (n = 2), +0.19 % (n = 4) for P2, where the
    // raw stress of the element nearest it is +3.7 % (P1, n = 8), −13.6 % and −8.1 %
    // (P2: its centroid lies inside the wall, where σθ is lower); L2 rates of the recovered
    // field 1.58, 1.80 (P1; raw 0.92, 0.98) and 3.07, 2.04 (P2; raw 1.62, 1.85);
    // effectivity 1.13, 1.04, 1.00 (P1) and 1.08, 1.05, 1.06 (P2).
    let error = |value: f64| (value - hoop).abs() / hoop;
    let rate = |levels: &[Level], f: &dyn Fn(&Level) -> f64| {
        let (p, l) = (&levels[levels.len() - 2], &levels[levels.len() - 1]);
        (f(p) / f(l)).ln() / (l.n as f64 / p.n as f64).ln()
    };
    for (order, levels) in &results {
        let finest = levels.last().unwrap();
        assert!(error(finest.recovered_hoop) < error(finest.raw_hoop), "{order:?}: σθ recovered vs raw");
        // From two cells through the wall on (one 10-node cell has no interior vertex).
        assert!(levels.iter().skip(1).all(|l| l.recovered_l2 < l.raw_l2), "{order:?}: L2");
        for l in &levels[1..] {
            let effectivity = l.estimate / l.exact_energy;
            assert!((0.9..1.2).contains(&effectivity), "{order:?} n = {}: effectivity {effectivity}", l.n);
        }
        let (raw_rate, recovered_rate) = (rate(levels, &|l| l.raw_l2), rate(levels, &|l| l.recovered_l2));
        assert!(recovered_rate > raw_rate, "{order:?}: rates {recovered_rate} vs {raw_rate}");
    }
    let (p1, p2) = (&results[0].1, &results[1].1);
    // The target: within 2 % at the critical point with 10-node tets at a modest
    // mesh (two cells through the wall, 24 around the quarter, two layers: 480 tets).
    assert!(error(p2[1].recovered_hoop) < 0.02 && error(p2[2].recovered_hoop) < 0.02);
    assert!(error(p2[1].raw_hoop) > 0.05, "the nearest element's own stress is what misleads");
    assert!(error(p1[2].recovered_hoop) < 0.02);
    assert!(rate(p1, &|l| l.recovered_l2) > rate(p1, &|l| l.raw_l2) + 0.5, "P1 superconvergence");
}

/// Pure bending of a bar (L = 1, 0.1 × 0.1, E = 1e7, ν = 0.3, curvature κ about y, exact
/// displacement prescribed on both ends, lateral faces free): σ_xx = E κ ζ with ζ the
/// height above the mid-plane, every other component zero. 10-node tets hold the exact
/// (quadratic) displacement, so raw and recovered stresses are exact; 4-node tets do not,
/// and the recovered stress at the critical point (the top fibre at mid-span) is compared
/// with the raw stress of the element nearest it.
#[test]
fn pure_bending_recovered_stress() {
    let (length, depth, youngs, nu, kappa) = (1.0, 0.1, 1e7, 0.3, 0.1);
    let exact_u = |p: &Vector3<f64>| {
        let (eta, zeta) = (p.y - depth / 2.0, p.z - depth / 2.0);
        Vector3::new(
            kappa * p.x * zeta,
            -nu * kappa * eta * zeta,
            -kappa / 2.0 * (p.x * p.x + nu * (zeta * zeta - eta * eta)),
        )
    };
    let top = youngs * kappa * depth / 2.0;
    let critical = Vector3::new(length / 2.0, depth / 2.0, depth);
    eprintln!("pure bending, σ_xx at the top fibre {top:.1} Pa");
    eprintln!("{:>8} {:>3} {:>6} {:>14} {:>14}", "order", "m", "free", "raw (nearest)", "recovered");
    let material: Arc<dyn Material> = Arc::new(LinearElastic::new(lame(youngs, nu)));
    let mut p1 = Vec::new();
    for (order, ms) in [(ElementOrder::Tet4, vec![2usize, 4, 8]), (ElementOrder::Tet10, vec![2])] {
        for m in ms {
            let h = depth / m as f64;
            let mesh = box_mesh([(length / h).round() as usize + 1, m + 1, m + 1], h, BoxSplit::Conforming).unwrap();
            let (asm, positions) = match order {
                ElementOrder::Tet4 => (Assembler::new(&mesh, material.clone()), mesh.vertices().to_vec()),
                ElementOrder::Tet10 => {
                    let (_, asm, positions) = quadratic_model(&mesh, material.clone());
                    (asm, positions)
                }
            };
            let ends = |n: usize| positions[n].x < 1e-9 || positions[n].x > length - 1e-9;
            let dofs = prescribe_nodes(&positions, ends, exact_u);
            let f = vec![0.0; asm.num_dofs()];
            let sol = solve_linear(&asm, &dofs, &f, &StaticOptions::default()).unwrap();
            assert!(sol.status.is_converged());
            let recovered = recover_stresses(&asm, &mesh, &sol.positions).unwrap();
            let v = (0..mesh.num_vertices()).find(|&v| (mesh.vertices()[v] - critical).norm() < 1e-9).unwrap();
            let nearest = nearest_element(&mesh, &critical);
            let raw = raw_stress(&asm, &sol.positions, nearest, &[0.25; 4])[(0, 0)];
            let rec = recovered.nodal[v][(0, 0)];
            let averaged = tetfem_assembly::nodal_average_stresses(&asm, &sol.positions).unwrap()[v][(0, 0)];
            eprintln!(
                "{:>8} {m:>3} {:>6} {:>14.4} {:>14.4} {:>14.4}",
                if order == ElementOrder::Tet4 { "4-node" } else { "10-node" },
                dofs.num_free(),
                (raw - top) / top,
                (rec - top) / top,
                (averaged - top) / top
            );
            match order {
                // Exact: every stress component at every node.
                ElementOrder::Tet10 => {
                    let rest = asm.rest_positions();
                    for (n, s) in recovered.nodal.iter().enumerate() {
                        let zeta = rest[3 * n + 2] - depth / 2.0;
                        let mut exact = Matrix3::zeros();
                        exact[(0, 0)] = youngs * kappa * zeta;
                        assert!((s - exact).norm() < 1e-8 * top, "node {n}: {s}");
                    }
                    assert!(recovered.estimate < 1e-8 * recovered.stress_norm);
                }
                ElementOrder::Tet4 => p1.push(((rec - top) / top, (averaged - top) / top)),
            }
        }
    }
    // Measured (4-node, m = 2, 4, 8 through the depth), σ_xx at the critical vertex:
    // recovered +17.6, +8.3, +4.0 %; the raw stress averaged at the vertex +0.2, −18.4,
    // −9.3 %; the raw stress of the nearest element +0.2, +0.4, 0.0 % (with this split the
    // element at the top fibre has an edge along it, whose strain is the fibre's). A
    // boundary vertex's fit reaches past the samples below it, so 4-node tets recover the
    // top fibre only to first order; 10-node tets are exact. Asserted: the recovered error
    // halves with h and is below the averaged one from m = 4 on.
    assert!(p1.windows(2).all(|w| w[1].0.abs() < 0.6 * w[0].0.abs()), "4-node recovered: {p1:?}");
    assert!(p1[1..].iter().all(|(rec, avg)| rec.abs() < avg.abs()), "4-node: {p1:?}");
}

/// Kirsch's stress around a circular hole of radius a in an infinite plate under remote
/// uniaxial tension σ along x (plane strain: σ_zz = ν(σ_rr + σ_θθ)).
fn kirsch_stress(x: &Vector3<f64>, a: f64, sigma: f64, nu: f64) -> Matrix3<f64> {
    let r2 = x.x * x.x + x.y * x.y;
    let (q2, q4) = (a * a / r2, (a * a / r2).powi(2));
    let theta = x.y.atan2(x.x);
    let (c, s) = ((2.0 * theta).cos(), (2.0 * theta).sin());
    let rr = sigma / 2.0 * (1.0 - q2) + sigma / 2.0 * (1.0 - 4.0 * q2 + 3.0 * q4) * c;
    let tt = sigma / 2.0 * (1.0 + q2) - sigma / 2.0 * (1.0 + 3.0 * q4) * c;
    let rt = -sigma / 2.0 * (1.0 + 2.0 * q2 - 3.0 * q4) * s;
    let er = Vector3::new(x.x, x.y, 0.0) / r2.sqrt();
    let et = Vector3::new(-er.y, er.x, 0.0);
    er * er.transpose() * rr
        + et * et.transpose() * tt
        + (er * et.transpose() + et * er.transpose()) * rt
        + Vector3::z() * Vector3::z().transpose() * nu * (rr + tt)
}

/// Reference problem: Kirsch's plate, a quarter of a square plate (half-width W = 10 a)
/// with a hole of radius a = 1, symmetry planes x = 0 and y = 0, plane strain, the exact
/// infinite-plate traction σ·n on the outer edges (evaluated at each face's centroid), so
/// that the exact solution is Kirsch's in this finite domain: σ_xx = 3σ at the hole's edge
/// on the y axis. Meshed in (ρ, θ), ρ from the hole to the square, graded towards the
/// hole (ρ ∝ s^2.5, so the first cells are about square); straight-sided elements on
/// the hole.
#[test]
fn kirsch_plate_stress_concentration() {
    let (a, half_width, sigma, youngs, nu) = (1.0, 10.0, 1e5, 1e7, 0.3);
    let material: Arc<dyn Material> = Arc::new(LinearElastic::new(lame(youngs, nu)));
    eprintln!("Kirsch plate, W = 10 a: σ_xx at (0, a) = 3σ = {:.1} Pa", 3.0 * sigma);
    eprintln!("{:>8} {:>4} {:>5} {:>6} {:>14} {:>14}", "order", "out", "around", "free", "raw (nearest)", "recovered");
    let mut results = Vec::new();
    for (order, levels) in
        [(ElementOrder::Tet4, [(8usize, 16usize), (16, 32)]), (ElementOrder::Tet10, [(4, 16), (8, 32)])]
    {
        for (radial, around) in levels {
            let thickness = 0.25;
            let cells = box_mesh([radial + 1, around + 1, 3], 1.0, BoxSplit::Conforming).unwrap();
            let vertices = cells
                .vertices()
                .iter()
                .map(|p| {
                    let s = (p.x / radial as f64).powf(2.5);
                    let theta = FRAC_PI_2 * p.y / around as f64;
                    let inner = Vector3::new(a * theta.cos(), a * theta.sin(), 0.0);
                    let outer = if theta <= FRAC_PI_2 / 2.0 {
                        Vector3::new(half_width, half_width * theta.tan(), 0.0)
                    } else {
                        Vector3::new(half_width / theta.tan(), half_width, 0.0)
                    };
                    let q = inner * (1.0 - s) + outer * s;
                    Vector3::new(q.x.max(0.0), q.y.max(0.0), thickness / 2.0 * p.z)
                })
                .collect();
            let mesh = TetMesh::new(vertices, cells.tets().to_vec()).unwrap().0;
            let (asm, quadratic) = match order {
                ElementOrder::Tet4 => (Assembler::new(&mesh, material.clone()), None),
                ElementOrder::Tet10 => {
                    let (q, asm, _) = quadratic_model(&mesh, material.clone());
                    (asm, Some(q))
                }
            };
            let rest = asm.rest_positions().to_vec();
            let mut f = vec![0.0; asm.num_dofs()];
            let v = mesh.vertices();
            for face in mesh.boundary_faces() {
                let outer_x = face.iter().all(|&i| (v[i].x - half_width).abs() < 1e-9);
                let outer_y = face.iter().all(|&i| (v[i].y - half_width).abs() < 1e-9);
                if !(outer_x || outer_y) {
                    continue;
                }
                let centroid = face.iter().map(|&i| v[i]).sum::<Vector3<f64>>() / 3.0;
                let normal = if outer_x { Vector3::x() } else { Vector3::y() };
                let traction = kirsch_stress(&centroid, a, sigma, nu) * normal;
                match &quadratic {
                    None => tetfem_assembly::surface_traction_load(&rest, &[face], traction, &mut f),
                    Some(q) => tetfem_assembly::quadratic_surface_traction_load(
                        &rest,
                        &[q.face_nodes(face).unwrap()],
                        traction,
                        &mut f,
                    ),
                }
            }
            let mut fixed = Vec::new();
            for node in 0..asm.num_nodes() {
                let x = vertex(&rest, node);
                let on = [x.x.abs() < 1e-9, x.y.abs() < 1e-9, x.z.abs() < 1e-9 || (x.z - thickness).abs() < 1e-9];
                fixed.extend((0..3).filter(|&c| on[c]).map(|c| (3 * node + c, 0.0)));
            }
            let dofs = DofMap::new(asm.num_dofs(), fixed).unwrap();
            let sol = solve_linear(&asm, &dofs, &f, &StaticOptions::default()).unwrap();
            assert!(sol.status.is_converged());
            let recovered = recover_stresses(&asm, &mesh, &sol.positions).unwrap();
            let critical = Vector3::new(0.0, a, thickness / 2.0);
            let node = (0..mesh.num_vertices()).find(|&w| (v[w] - critical).norm() < 1e-9).expect("critical vertex");
            let nearest = nearest_element(&mesh, &critical);
            let raw = raw_stress(&asm, &sol.positions, nearest, &[0.25; 4])[(0, 0)];
            let (raw_error, recovered_error) =
                ((raw - 3.0 * sigma) / (3.0 * sigma), (recovered.nodal[node][(0, 0)] - 3.0 * sigma) / (3.0 * sigma));
            eprintln!(
                "{:>8} {radial:>4} {around:>5} {:>6} {raw_error:>14.4} {recovered_error:>14.4}",
                if order == ElementOrder::Tet4 { "4-node" } else { "10-node" },
                dofs.num_free()
            );
            results.push((order, raw_error, recovered_error));
        }
    }
    // Measured, σ_xx at (0, a) against 3σ (radial × around cells, two layers):
    // 4-node 8 × 16: raw (nearest element) −9.4 %, recovered −7.2 %; 16 × 32: −1.7 %,
    // −0.41 %; 10-node 4 × 16: −13.7 %, −9.1 %; 8 × 32 (2,560 tets): −2.8 %, −0.23 %.
    for (order, raw, recovered) in &results {
        assert!(recovered.abs() < raw.abs(), "{order:?}: recovered {recovered} vs raw {raw}");
    }
    // The 2 % with 10-node tets at a modest mesh, with room: within 1 %.
    assert!(results[3].2.abs() < 0.01 && results[1].2.abs() < 0.01, "{results:?}");
}

/// An octant of the spherical shell a ≤ r ≤ b, `n` cells through the wall and `m` along
/// each edge of the cube faces it is mapped from: the cells of the box [0, m + n]³ outside
/// the cube [0, m]³ (one box mesh, so conforming), each vertex p moved along p to radius
/// a + (b − a)(|p|∞ − m)/n (the cubed-sphere map).
fn shell_octant(n: usize, m: usize, a: f64, b: f64) -> TetMesh {
    let grid = box_mesh([m + n + 1; 3], 1.0, BoxSplit::Conforming).unwrap();
    let v = grid.vertices();
    let outside = |p: &Vector3<f64>| p.x.max(p.y).max(p.z) >= m as f64 - 1e-9;
    let tets: Vec<[usize; 4]> = grid.tets().iter().filter(|t| t.iter().all(|&i| outside(&v[i]))).copied().collect();
    let mut index = vec![usize::MAX; v.len()];
    let mut vertices = Vec::new();
    for t in &tets {
        for &i in t {
            if index[i] == usize::MAX {
                index[i] = vertices.len();
                let p = v[i];
                let r = a + (b - a) * (p.x.max(p.y).max(p.z) - m as f64) / n as f64;
                vertices.push(p / p.norm() * r);
            }
        }
    }
    let tets = tets.iter().map(|t| t.map(|i| index[i])).collect();
    TetMesh::new(vertices, tets).unwrap().0
}

/// Reference problem: Lamé's thick-walled sphere (a = 1, b = 2, E = 1e7, ν = 0.3) under
/// internal pressure 1e5 Pa, an octant with three symmetry planes: σ_θ at the inner wall
/// = p (2a³ + b³)/(2(b³ − a³)), compared at the inner wall in the direction (2, 1, 1),
/// away from the symmetry planes and the corners of the cubed-sphere map.
#[test]
fn thick_sphere_recovered_stress() {
    let (a, b, p, youngs, nu) = (1.0, 2.0, 1e5, 1e7, 0.3);
    let hoop = p * (2.0 * a * a * a + b * b * b) / (2.0 * (b * b * b - a * a * a));
    let material: Arc<dyn Material> = Arc::new(LinearElastic::new(lame(youngs, nu)));
    eprintln!("Lamé sphere a = 1, b = 2, p = 1e5: hoop stress at the inner wall {hoop:.1} Pa");
    eprintln!(
        "{:>8} {:>3} {:>3} {:>6} {:>14} {:>14} {:>11}",
        "order", "n", "m", "free", "raw (nearest)", "recovered", "effectivity"
    );
    let mut results = Vec::new();
    for (order, ns) in
        [(ElementOrder::Tet4, [(2usize, 4usize), (4, 8), (8, 16)]), (ElementOrder::Tet10, [(1, 4), (2, 8), (3, 12)])]
    {
        for (n, m) in ns {
            let mesh = shell_octant(n, m, a, b);
            let (asm, quadratic) = match order {
                ElementOrder::Tet4 => (Assembler::new(&mesh, material.clone()), None),
                ElementOrder::Tet10 => {
                    let (q, asm, _) = quadratic_model(&mesh, material.clone());
                    (asm, Some(q))
                }
            };
            let rest = asm.rest_positions().to_vec();
            let v = mesh.vertices();
            let inner: Vec<[usize; 3]> = mesh
                .boundary_faces()
                .into_iter()
                .filter(|f| f.iter().all(|&i| (v[i].norm() - a).abs() < 1e-9))
                .collect();
            let mut f = vec![0.0; asm.num_dofs()];
            match &quadratic {
                None => pressure_load(&rest, &inner, p, &mut f),
                Some(q) => {
                    let faces: Vec<[usize; 6]> = inner.iter().map(|&face| q.face_nodes(face).unwrap()).collect();
                    quadratic_pressure_load(&rest, &faces, p, &mut f);
                }
            }
            let mut fixed = Vec::new();
            for node in 0..asm.num_nodes() {
                let x = vertex(&rest, node);
                fixed.extend((0..3).filter(|&c| x[c].abs() < 1e-9).map(|c| (3 * node + c, 0.0)));
            }
            let dofs = DofMap::new(asm.num_dofs(), fixed).unwrap();
            let sol = solve_linear(&asm, &dofs, &f, &StaticOptions::default()).unwrap();
            assert!(sol.status.is_converged());
            let recovered = recover_stresses(&asm, &mesh, &sol.positions).unwrap();
            let critical = Vector3::new(2.0, 1.0, 1.0).normalize() * a;
            let node = (0..mesh.num_vertices()).find(|&w| (v[w] - critical).norm() < 1e-9).expect("critical vertex");
            let er = critical.normalize();
            let hoop_of = |s: &Matrix3<f64>| (s.trace() - (er.transpose() * s * er)[(0, 0)]) / 2.0;
            let nearest = nearest_element(&mesh, &critical);
            let raw_stress = |e: usize, l: &[f64; 4]| raw_stress(&asm, &sol.positions, e, l);
            // The exact error's energy norm, for the effectivity of the estimate.
            let lame = lame(youngs, nu);
            let exact = |x: &Vector3<f64>| {
                let (r, c) = (x.norm(), p * a.powi(3) / (b.powi(3) - a.powi(3)));
                let radial = c * (1.0 - b.powi(3) / r.powi(3));
                let tangential = c * (1.0 + b.powi(3) / (2.0 * r.powi(3)));
                let e = x / r;
                Matrix3::identity() * tangential + e * e.transpose() * (radial - tangential)
            };
            let mut energy = 0.0;
            for e in 0..mesh.num_tets() {
                let xs = mesh.tets()[e].map(|w| v[w]);
                for (l, w) in keast11() {
                    let x = xs[0] * l[0] + xs[1] * l[1] + xs[2] * l[2] + xs[3] * l[3];
                    energy += w * mesh.tet_volume(e) * compliance(lame, &(raw_stress(e, &l) - exact(&x)));
                }
            }
            let raw_error = (hoop_of(&raw_stress(nearest, &[0.25; 4])) - hoop) / hoop;
            let recovered_error = (hoop_of(&recovered.nodal[node]) - hoop) / hoop;
            let effectivity = recovered.estimate / energy.sqrt();
            eprintln!(
                "{:>8} {n:>3} {m:>3} {:>6} {raw_error:>14.4} {recovered_error:>14.4} {effectivity:>11.3}",
                if order == ElementOrder::Tet4 { "4-node" } else { "10-node" },
                dofs.num_free()
            );
            results.push((order, n, raw_error, recovered_error, effectivity));
        }
    }
    // Measured, σθ at the inner wall in the direction (2, 1, 1) (n through the wall, m
    // along each cube-face edge): 4-node (2, 4), (4, 8), (8, 16): nearest element +18.4,
    // +21.1, +14.4 %, recovered −19.0, +7.2, +8.2 %; 10-node (1, 4), (2, 8), (3, 12):
    // −19.2, −14.7, −12.2 % and −8.4, −0.71, +0.23 %; effectivity 0.88–1.02. The 4-node
    // recovery stalls near 8 % at this boundary point of the mapped mesh (its raw stresses
    // scatter by ±15 % between neighbouring tets there): first order at best, as in
    // bending; 10-node tets are the ones to read a surface stress from.
    for (order, n, raw, recovered, effectivity) in &results {
        assert!((0.85..1.25).contains(effectivity), "{order:?} n = {n}: effectivity {effectivity}");
        if *order == ElementOrder::Tet10 || *n > 2 {
            assert!(recovered.abs() < raw.abs(), "{order:?} n = {n}: recovered {recovered} vs raw {raw}");
        }
    }
    // The 2 % with 10-node tets at a modest mesh: two cells through the wall.
    assert!(results[4].3.abs() < 0.02 && results[5].3.abs() < 0.02, "{results:?}");
}
