//! The mixed formulations at finite strain: a Neo-Hookean block compressed 30 % and a
//! rubber cylinder twisted 90°, against closed forms.

use super::*;

// ---------------------------------------------------------------------------------------
// Near-incompressible rubber at finite strain: a compressed block, a twisted cylinder
// ---------------------------------------------------------------------------------------

/// The model of `mesh` with elements of `order` and `formulation`: the assembler and the
/// rest position of every node.
fn model(
    mesh: &TetMesh,
    order: ElementOrder,
    formulation: Formulation,
    material: Arc<dyn Material>,
) -> (Assembler, Vec<Vector3<f64>>) {
    let (asm, positions) = match order {
        ElementOrder::Tet4 => (Assembler::new(mesh, material), mesh.vertices().to_vec()),
        ElementOrder::Tet10 => {
            let (_, asm, positions) = quadratic_model(mesh, material);
            (asm, positions)
        }
    };
    (asm.with_formulation(formulation).unwrap(), positions)
}

/// The DOF map that fixes, for each node, the components `fix(X)` gives a displacement for.
fn fix_components(positions: &[Vector3<f64>], fix: impl Fn(&Vector3<f64>) -> [Option<f64>; 3]) -> DofMap {
    let fixed = positions.iter().enumerate().flat_map(|(n, p)| {
        let f = fix(p);
        (0..3).filter_map(move |c| f[c].map(|u| (3 * n + c, u)))
    });
    DofMap::new(3 * positions.len(), fixed).unwrap()
}

/// Barycentric coordinates of the 4-point rule of 10-node tets (each point weighs V/4):
/// (5 ± 3√5)/20 and (5 − √5)/20, written here.
fn four_point_rule() -> [[f64; 4]; 4] {
    let (a, b) = ((5.0 + 3.0 * 5f64.sqrt()) / 20.0, (5.0 - 5f64.sqrt()) / 20.0);
    [[a, b, b, b], [b, a, b, b], [b, b, a, b], [b, b, b, a]]
}

/// Walkington's 14-point degree-5 rule (barycentric coordinates, fraction of the volume),
/// written here from the published orbits: the quadrature of 10-node mixed tets.
fn fourteen_point_rule() -> Vec<([f64; 4], f64)> {
    let mut rule = Vec::new();
    for (a, w) in [(0.092_735_250_310_891_23, 0.07349304311636196), (0.310_885_919_263_300_6, 0.11268792571801584)] {
        for i in 0..4 {
            let mut l = [a; 4];
            l[i] = 1.0 - 3.0 * a;
            rule.push((l, w));
        }
    }
    let (b, w) = (0.045_503_704_125_649_65, 0.042546020777081466);
    for i in 0..4 {
        for j in i + 1..4 {
            let mut l = [0.5 - b; 4];
            l[i] = b;
            l[j] = b;
            rule.push((l, w));
        }
    }
    rule
}

/// The volume ratios of a deformed mixed model, computed here from the positions.
#[derive(Debug)]
struct VolumeRatios {
    /// What the formulation constrains, with where: the patch volume ratio
    /// Σ_{e∋a} w_ea v_e / Σ_{e∋a} w_ea V_e of each vertex a that holds a share w_ea of its
    /// tets (4-node tets, at the vertex), the mean
    /// of det F over the quadrature points of each element (10-node tets under the mean
    /// dilatation, at its centroid), or the P1 projection θ of det F with the bubble
    /// (10-node mixed tets, at each corner: the extremes of a linear field).
    constrained: Vec<(Vector3<f64>, f64)>,
    /// det F at the quadrature points (the tet's one value for 4-node tets).
    quadrature: Vec<f64>,
    /// det F at the corners of 10-node tets (empty for 4-node tets).
    corners: Vec<f64>,
    /// The largest difference between the pressures U'(J̄) computed here from
    /// `constrained` (per element: the mean of its corners' for 4-node tets) and
    /// [`Assembler::pressures`], relative to the largest pressure: that the formulation
    /// constrains what this test measures.
    pressure_mismatch: f64,
}

impl VolumeRatios {
    /// The range of the constrained ratios at the places `select` keeps.
    fn constrained_where(&self, select: impl Fn(&Vector3<f64>) -> bool) -> (f64, f64) {
        range(self.constrained.iter().filter(|(x, _)| select(x)).map(|(_, j)| *j))
    }
}

/// [`VolumeRatios`] of `asm` (a mixed assembler on `mesh`) at positions `x`, for a bulk
/// energy whose pressure at volume ratio J is `pressure(J)`.
fn volume_ratios(mesh: &TetMesh, asm: &Assembler, x: &[f64], pressure: impl Fn(f64) -> f64) -> VolumeRatios {
    let corners = |e: usize| mesh.tets()[e].map(|v| mesh.vertices()[v]);
    let f_at = |e: usize, l: &[f64; 4]| {
        let (_, grads) = shape_functions(asm.order(), l, &barycentric_grads(&corners(e)));
        asm.element_nodes(e).iter().zip(&grads).fold(Matrix3::zeros(), |f, (&n, dn)| f + vertex(x, n) * dn.transpose())
    };
    let (constrained, quadrature, corner_j, own): (Vec<_>, Vec<f64>, Vec<f64>, Vec<f64>) = match asm.order() {
        ElementOrder::Tet4 => {
            // Each tet's volume goes to its corners inside the mesh in equal parts (to all
            // four where none is inside); a vertex that gets no share constrains nothing.
            let mut boundary = vec![false; mesh.num_vertices()];
            for face in mesh.boundary_faces() {
                for v in face {
                    boundary[v] = true;
                }
            }
            let weights: Vec<[f64; 4]> = mesh
                .tets()
                .iter()
                .map(|t| {
                    let inside = t.iter().filter(|&&v| !boundary[v]).count();
                    t.map(|v| match inside {
                        0 => 0.25,
                        k if !boundary[v] => 1.0 / k as f64,
                        _ => 0.0,
                    })
                })
                .collect();
            let j: Vec<f64> = (0..mesh.num_tets()).map(|e| f_at(e, &[0.25; 4]).determinant()).collect();
            let (mut deformed, mut rest) = (vec![0.0; mesh.num_vertices()], vec![0.0; mesh.num_vertices()]);
            for (e, tet) in mesh.tets().iter().enumerate() {
                for (c, &v) in tet.iter().enumerate() {
                    deformed[v] += weights[e][c] * mesh.tet_volume(e) * j[e];
                    rest[v] += weights[e][c] * mesh.tet_volume(e);
                }
            }
            let vertex_j: Vec<f64> =
                deformed.iter().zip(&rest).map(|(d, r)| if *r > 0.0 { d / r } else { 1.0 }).collect();
            let own = mesh
                .tets()
                .iter()
                .zip(&weights)
                .map(|(t, w)| (0..4).filter(|&c| w[c] > 0.0).map(|c| w[c] * pressure(vertex_j[t[c]])).sum::<f64>())
                .collect();
            let constrained = (0..mesh.num_vertices())
                .filter(|&v| rest[v] > 0.0)
                .map(|v| (mesh.vertices()[v], vertex_j[v]))
                .collect();
            (constrained, j, Vec::new(), own)
        }
        ElementOrder::Tet10 if asm.formulation() == Formulation::LinearPressure => {
            // J̄ = 1 + θ with θ = M⁻¹ ∫ λ (J − 1) the L2 projection onto P1, J of the
            // quadratic field plus the bubble β N_int, on the 14-point rule; the element's
            // pressure is the mean of U'(1 + θ) (the projection keeps the mean).
            let bubbles = asm.interior_displacements(x, 1.0).unwrap().expect("10-node mixed tets have bubbles");
            let rule = fourteen_point_rule();
            let (mut constrained, mut quadrature, mut corner_j, mut own) =
                (Vec::new(), Vec::new(), Vec::new(), Vec::new());
            for (e, beta) in bubbles.iter().enumerate() {
                let g = barycentric_grads(&corners(e));
                let volume = mesh.tet_volume(e);
                let mut moments = [0.0; 4];
                for (l, w) in &rule {
                    let grad_b = bubble_gradient(l, &g);
                    let j = (f_at(e, l) + beta * grad_b.transpose()).determinant();
                    quadrature.push(j);
                    for i in 0..4 {
                        moments[i] += w * volume * l[i] * (j - 1.0);
                    }
                }
                let total: f64 = moments.iter().sum();
                let c: Vec<f64> = moments.iter().map(|m| 20.0 / volume * (m - total / 5.0)).collect();
                let mut mean_pressure = 0.0;
                for (l, w) in &rule {
                    let theta: f64 = (0..4).map(|i| l[i] * c[i]).sum();
                    mean_pressure += w * pressure(1.0 + theta);
                }
                own.push(mean_pressure);
                for corner in 0..4 {
                    constrained.push((corners(e)[corner], 1.0 + c[corner]));
                    let mut l = [0.0; 4];
                    l[corner] = 1.0;
                    corner_j.push(f_at(e, &l).determinant());
                }
            }
            (constrained, quadrature, corner_j, own)
        }
        ElementOrder::Tet10 if asm.formulation() == Formulation::ContinuousPressure => {
            // J̄ per vertex: ∫ λ_a J / ∫ λ_a over the vertex's tets, on the 4-point rule;
            // the element's pressure is the mean of its corners' U'(J̄).
            let n = mesh.num_vertices();
            let (mut deformed, mut rest) = (vec![0.0; n], vec![0.0; n]);
            let (mut quadrature, mut corner_j) = (Vec::new(), Vec::new());
            for (e, tet) in mesh.tets().iter().enumerate() {
                let w = mesh.tet_volume(e) / 4.0;
                for l in &four_point_rule() {
                    let j = f_at(e, l).determinant();
                    quadrature.push(j);
                    for (c, &v) in tet.iter().enumerate() {
                        deformed[v] += w * l[c] * j;
                        rest[v] += w * l[c];
                    }
                }
                for c in 0..4 {
                    let mut l = [0.0; 4];
                    l[c] = 1.0;
                    corner_j.push(f_at(e, &l).determinant());
                }
            }
            let vertex_j: Vec<f64> = deformed.iter().zip(&rest).map(|(d, r)| d / r).collect();
            let own = mesh.tets().iter().map(|t| t.iter().map(|&v| pressure(vertex_j[v])).sum::<f64>() / 4.0).collect();
            (mesh.vertices().iter().copied().zip(vertex_j).collect(), quadrature, corner_j, own)
        }
        ElementOrder::Tet10 => {
            let (mut constrained, mut quadrature, mut corner_j) = (Vec::new(), Vec::new(), Vec::new());
            for e in 0..mesh.num_tets() {
                let j: Vec<f64> = four_point_rule().iter().map(|l| f_at(e, l).determinant()).collect();
                let centroid = corners(e).iter().sum::<Vector3<f64>>() / 4.0;
                constrained.push((centroid, j.iter().sum::<f64>() / 4.0));
                quadrature.extend(j);
                for c in 0..4 {
                    let mut l = [0.0; 4];
                    l[c] = 1.0;
                    corner_j.push(f_at(e, &l).determinant());
                }
            }
            let own = constrained.iter().map(|(_, j)| pressure(*j)).collect();
            (constrained, quadrature, corner_j, own)
        }
    };
    let theirs = asm.pressures(x).unwrap().expect("a mixed assembler has pressures");
    let largest = own.iter().fold(0.0f64, |m, p| m.max(p.abs()));
    let pressure_mismatch = own.iter().zip(&theirs).map(|(p, (q, _))| (p - q).abs()).fold(0.0, f64::max) / largest;
    VolumeRatios { constrained, quadrature, corners: corner_j, pressure_mismatch }
}

/// Neo-Hookean's bulk pressure U'(J) = λ ln J / J (U = λ/2 (ln J)²).
fn neohookean_pressure(lame: Lame) -> impl Fn(f64) -> f64 {
    move |j: f64| lame.lambda * j.ln() / j
}

/// How the compressed block is held.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Ends {
    /// Top and bottom slide on the plates (symmetry planes x = 0, y = 0 hold the rest):
    /// the state is homogeneous.
    Frictionless,
    /// Top and bottom bonded to the plates: the block barrels.
    Bonded,
}

/// A compressed Neo-Hookean unit cube, solved.
struct Compression {
    mesh: TetMesh,
    asm: Assembler,
    positions: Vec<Vector3<f64>>,
    dofs: DofMap,
    solution: StaticSolution,
}

impl Compression {
    /// The unit cube of `n` vertices per side with elements of `order` and `formulation`,
    /// Neo-Hookean `lame`, its top face pushed down by `shortening` in `steps` load steps,
    /// held by `ends`.
    fn run(
        n: usize,
        order: ElementOrder,
        formulation: Formulation,
        ends: Ends,
        lame: Lame,
        shortening: f64,
        steps: usize,
    ) -> Self {
        let mesh = box_mesh([n, n, n], 1.0 / (n - 1) as f64, BoxSplit::Conforming).unwrap();
        let (asm, positions) = model(&mesh, order, formulation, Arc::new(NeoHookean::new(lame)));
        let eps = 1e-9;
        let dofs = fix_components(&positions, |p| {
            let (bottom, top) = (p.z < eps, p.z > 1.0 - eps);
            let axial = if bottom { Some(0.0) } else { top.then_some(-shortening) };
            match ends {
                Ends::Frictionless => [(p.x < eps).then_some(0.0), (p.y < eps).then_some(0.0), axial],
                Ends::Bonded if bottom || top => [Some(0.0), Some(0.0), axial],
                Ends::Bonded => [None; 3],
            }
        });
        let options = StaticOptions { load_steps: steps, ..StaticOptions::default() };
        let solution = solve_newton(&asm, &dofs, &vec![0.0; asm.num_dofs()], &options).unwrap();
        Compression { mesh, asm, positions, dofs, solution }
    }

    /// The total z reaction on the top face (negative: the plate pushes down).
    fn top_force(&self) -> f64 {
        let r = reactions(&self.asm, &self.dofs, &self.solution.positions, &vec![0.0; self.asm.num_dofs()]).unwrap();
        (0..self.positions.len()).filter(|&i| self.positions[i].z > 1.0 - 1e-9).map(|i| r[3 * i + 2]).sum()
    }
}

/// Homogeneous uniaxial compression of compressible Neo-Hookean to axial stretch `s`:
/// the lateral stretch a where the lateral stress μ(a − 1/a) + λ ln J / a vanishes,
/// J = s a² (bisection), and the nominal axial stress μ(s − 1/s) + λ ln J / s.
fn uniaxial_neohookean(lame: Lame, s: f64) -> (f64, f64) {
    let lateral = |a: f64| lame.mu * (a - 1.0 / a) + lame.lambda * (s * a * a).ln() / a;
    let (mut lo, mut hi) = (1.0, 2.0);
    assert!(lateral(lo) < 0.0 && lateral(hi) > 0.0, "no root in [1, 2]");
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if lateral(mid) < 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let a = 0.5 * (lo + hi);
    (a, lame.mu * (s - 1.0 / s) + lame.lambda * (s * a * a).ln() / s)
}

/// Reference problem: a Neo-Hookean unit cube at ν = 0.4999 compressed 30 %, between
/// frictionless plates (homogeneous: the nominal stress is known in closed form, and for
/// the incompressible limit μ(λ − λ⁻²)) and between bonded plates (it barrels, with a
/// pressure singularity along the bonded edges); both orders, both formulations.
#[test]
fn neohookean_block_compressed_30_percent() {
    let start = Instant::now();
    let lame = lame(3e5, 0.4999);
    let stretch = 0.7;
    let (lateral, nominal) = uniaxial_neohookean(lame, stretch);
    let j_exact = stretch * lateral * lateral;
    let incompressible = lame.mu * (stretch - stretch.powi(-2));
    // With the lateral equation, P = μ(s − J/s²); J − 1 ≈ −(μ/λ)(a² − 1) ≈ −(μ/λ)(1/s − 1),
    // so P differs from μ(s − 1/s²) by (μ/λ)(1/s − 1)/s² · μ to first order in μ/λ.
    let estimate = lame.mu / lame.lambda * (1.0 / stretch - 1.0) / stretch.powi(2) * lame.mu / incompressible.abs();
    let relative = (nominal - incompressible).abs() / incompressible.abs();
    eprintln!(
        "Neo-Hookean μ = {:.4e} Pa, λ = {:.4e} Pa (ν = 0.4999), stretch {stretch}: lateral stretch {lateral:.8}, \
         J = {j_exact:.8}, nominal stress {nominal:.6e} Pa; incompressible μ(λ − λ⁻²) = {incompressible:.6e} Pa, \
         {relative:.3e} apart (first-order estimate {estimate:.3e})",
        lame.mu, lame.lambda
    );
    // The closed forms agree to the first-order compressibility estimate; the second-order
    // terms are (μ/λ)² smaller, so 5 % of the estimate is ample and still tests its formula.
    assert!((relative - estimate).abs() < 0.05 * estimate, "{relative:e} vs {estimate:e}");
    eprintln!(
        "{:>12} {:>8} {:>13} {:>5} {:>6} {:>13} {:>9} {:>17} {:>17} {:>17} {:>17} {:>8}",
        "ends",
        "order",
        "formulation",
        "conv.",
        "newton",
        "top force N",
        "vs exact",
        "J̄ (constrained)",
        "J̄ off plates",
        "det F quad. pts",
        "det F corners",
        "p check"
    );
    let steps = 6;
    // Vertices (and centroids) off the bonded faces, whose edges carry the singular pressure.
    let inside = |x: &Vector3<f64>| x.z > 1e-9 && x.z < 1.0 - 1e-9;
    for ends in [Ends::Frictionless, Ends::Bonded] {
        for (order, n) in [(ElementOrder::Tet4, 6), (ElementOrder::Tet10, 4)] {
            for formulation in Formulation::ALL {
                if !formulation.on_linear_tets() && order == ElementOrder::Tet4 {
                    continue;
                }
                let c = Compression::run(n, order, formulation, ends, lame, 1.0 - stretch, steps);
                let x = &c.solution.positions;
                let force = c.top_force();
                let ratios = (formulation != Formulation::Displacement)
                    .then(|| volume_ratios(&c.mesh, &c.asm, x, neohookean_pressure(lame)));
                let centroid_j =
                    || range((0..c.asm.num_elements()).map(|e| c.asm.deformation_gradient(x, e).determinant()));
                eprintln!(
                    "{:>12} {:>8} {:>13} {:>5} {:>6} {:>13.6e} {:>9} {:>17} {:>17} {:>17} {:>17} {:>8}",
                    format!("{ends:?}"),
                    order_name(order),
                    formulation.name(),
                    c.solution.status.is_converged(),
                    c.solution.newton_iterations,
                    force,
                    if ends == Ends::Frictionless {
                        format!("{:.1e}", (force - nominal).abs() / nominal.abs())
                    } else {
                        "-".into()
                    },
                    ratios.as_ref().map_or("-".into(), |v| show_range(v.constrained_where(|_| true))),
                    ratios.as_ref().map_or("-".into(), |v| show_range(v.constrained_where(inside))),
                    ratios
                        .as_ref()
                        .map_or_else(|| show_range(centroid_j()), |v| show_range(range(v.quadrature.iter().copied()))),
                    ratios.as_ref().map_or("-".into(), |v| show_range(range(v.corners.iter().copied()))),
                    ratios.as_ref().map_or("-".into(), |v| format!("{:.0e}", v.pressure_mismatch)),
                );
                match (ends, &ratios) {
                    (Ends::Frictionless, _) => {
                        // Both formulations hold the homogeneous state exactly (it is in
                        // both spaces), so only the solver's tolerance (rtol 1e-9 on the
                        // residual) separates them from it: 1e-6 leaves room for its
                        // conditioning at λ/μ = 5000.
                        assert!(c.solution.status.is_converged(), "{ends:?} {order:?} {formulation:?}");
                        assert!((force - nominal).abs() < 1e-6 * nominal.abs(), "force {force:e}, exact {nominal:e}");
                        let homogeneous = |p: &Vector3<f64>| Vector3::new(lateral * p.x, lateral * p.y, stretch * p.z);
                        let off = (0..c.positions.len())
                            .map(|i| (vertex(x, i) - homogeneous(&c.positions[i])).norm())
                            .fold(0.0, f64::max);
                        assert!(off < 1e-6, "not homogeneous: {off:e}");
                        // The target: J within 1 % of 1 everywhere; here J is the
                        // exact 0.99991 at every point.
                        let j = ratios.as_ref().map_or_else(centroid_j, |v| range(v.quadrature.iter().copied()));
                        assert!(off_one(j) < 0.01 && (j.0 - j_exact).abs() < 1e-6, "{j:?}");
                    }
                    (Ends::Bonded, Some(v)) => {
                        assert!(c.solution.status.is_converged(), "{ends:?} {order:?}: {:?}", c.solution.status);
                        // The formulation constrains what this test computes: 1e-10 is
                        // roundoff of U' at λ = 5e8 Pa against pressures of ~1e7 Pa.
                        assert!(v.pressure_mismatch < 1e-10, "pressures differ by {:e}", v.pressure_mismatch);
                        let all = v.constrained_where(|_| true);
                        match order {
                            // The element means stay within 1 % (the target):
                            // measured 0.99959–1.00008.
                            ElementOrder::Tet10 => assert!(off_one(all) < 0.01, "element mean J {all:?}"),
                            // The vertex ratios meet it too (measured 0.99494–1.00071;
                            // 0.98448 at the bonded faces' corners when the vertices on the
                            // boundary held volumes of their own), and within 0.3 % off the
                            // bonded faces (measured 0.99794).
                            ElementOrder::Tet4 => {
                                let off = v.constrained_where(inside);
                                assert!(off_one(off) < 0.003, "vertex J off the bonded faces {off:?}");
                                assert!(off_one(all) < 0.01, "vertex J {all:?}");
                            }
                        }
                        // det F pointwise is what neither formulation constrains: the
                        // table shows it per tet (4-node) and at the quadrature points and
                        // corners (10-node), far outside 1 % near the bonded edges. Only
                        // admissibility is asserted, at the points where the energy lives.
                        assert!(range(v.quadrature.iter().copied()).0 > 0.0);
                    }
                    (Ends::Bonded, None) => {}
                }
            }
        }
    }
    eprintln!("neohookean_block_compressed_30_percent: {:.2} s", start.elapsed().as_secs_f64());
}

/// A cylinder of radius `radius` and height `height` on the z axis, base at z = 0: a disk
/// of `rings` concentric rings (ring i has 6i vertices on the circle of radius i·R/rings;
/// consecutive rings are joined by merging their vertices by angle), extruded in `layers`
/// layers of prisms, each split into three tets by the order of its vertex indices (the
/// quad face between bottom vertices i < j takes the diagonal from i to j's top copy, so
/// neighbouring prisms agree and the mesh is conforming).
fn cylinder_mesh(radius: f64, height: f64, rings: usize, layers: usize) -> TetMesh {
    let mut disk = vec![[0.0, 0.0]];
    let mut ring_start = vec![0usize];
    for i in 1..=rings {
        ring_start.push(disk.len());
        let r = radius * i as f64 / rings as f64;
        for j in 0..6 * i {
            let t = 2.0 * PI * j as f64 / (6 * i) as f64;
            disk.push([r * t.cos(), r * t.sin()]);
        }
    }
    let mut triangles = Vec::new();
    for i in 1..=rings {
        let (inner, outer) = (6 * (i - 1), 6 * i);
        let b = |k: usize| ring_start[i] + k % outer;
        if i == 1 {
            triangles.extend((0..outer).map(|k| [0, b(k), b(k + 1)]));
            continue;
        }
        let a = |k: usize| ring_start[i - 1] + k % inner;
        let (mut ka, mut kb) = (0, 0);
        while ka < inner || kb < outer {
            // Advance on the ring whose next vertex comes first by angle.
            let (next_a, next_b) = ((ka + 1) as f64 / inner as f64, (kb + 1) as f64 / outer as f64);
            if kb == outer || (ka < inner && next_a < next_b) {
                triangles.push([a(ka), a(ka + 1), b(kb)]);
                ka += 1;
            } else {
                triangles.push([a(ka), b(kb + 1), b(kb)]);
                kb += 1;
            }
        }
    }
    let np = disk.len();
    let vertices: Vec<Vector3<f64>> = (0..=layers)
        .flat_map(|k| disk.iter().map(move |p| Vector3::new(p[0], p[1], height * k as f64 / layers as f64)))
        .collect();
    let mut tets = Vec::new();
    for k in 0..layers {
        for t in &triangles {
            let mut s = t.map(|v| v + k * np);
            s.sort_unstable();
            let [a, b, c] = s;
            tets.extend([[a, b, c, c + np], [a, b, b + np, c + np], [a, a + np, b + np, c + np]]);
        }
    }
    TetMesh::new(vertices, tets).unwrap().0
}

/// ∫ r² dA of the mesh's cross-section, as ∫ r² dV / height (Keast's rule is exact for the
/// quadratic r² on straight-sided tets).
fn polar_moment(mesh: &TetMesh, height: f64) -> f64 {
    let rule = keast11();
    let mut sum = 0.0;
    for (e, tet) in mesh.tets().iter().enumerate() {
        let xs = tet.map(|v| mesh.vertices()[v]);
        for (l, w) in &rule {
            let x = xs[0] * l[0] + xs[1] * l[1] + xs[2] * l[2] + xs[3] * l[3];
            sum += w * mesh.tet_volume(e) * (x.x * x.x + x.y * x.y);
        }
    }
    sum / height
}

/// Solves the cylinder of `asm` twisted by `angle` about z at its top face (bottom fixed,
/// the top face rotated rigidly in its plane) in `steps` load steps. Returns the solution
/// and the torque about z that the top support exerts (from the reactions).
fn twisted_cylinder(
    asm: &Assembler,
    positions: &[Vector3<f64>],
    height: f64,
    angle: f64,
    steps: usize,
) -> (StaticSolution, f64) {
    let eps = 1e-9 * height;
    let rotation = nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), angle);
    let dofs = fix_components(positions, |p| {
        if p.z < eps {
            [Some(0.0); 3]
        } else if p.z > height - eps {
            let u = rotation * p - p;
            [Some(u.x), Some(u.y), Some(0.0)]
        } else {
            [None; 3]
        }
    });
    let zeros = vec![0.0; asm.num_dofs()];
    // The load steps move the top face along the chord of the rotation (half-way, its radius
    // is at 71 %); the end state is the rotated one.
    let options = StaticOptions { load_steps: steps, ..StaticOptions::default() };
    let sol = solve_newton(asm, &dofs, &zeros, &options).unwrap();
    let x = &sol.positions;
    let r = reactions(asm, &dofs, x, &zeros).unwrap();
    let torque = (0..positions.len())
        .filter(|&n| positions[n].z > height - eps)
        .map(|n| x[3 * n] * r[3 * n + 1] - x[3 * n + 1] * r[3 * n])
        .sum();
    (sol, torque)
}

/// Reference problem: a rubber cylinder (R = 0.5, H = 1) twisted 90° with its ends held,
/// Neo-Hookean at ν = 0.4999 and Mooney–Rivlin at κ = 5000 μ₀. For an incompressible
/// Neo-Hookean or Mooney–Rivlin solid, rigidly rotating cross-sections are an exact
/// solution at any twist (Rivlin), with the torque M = μ₀ ψ I_p (ψ the twist per unit
/// length, I_p the polar moment of the section): linear in the twist. Here I_p is the
/// meshed polygon's.
#[test]
fn rubber_cylinder_twisted_90_degrees() {
    let start = Instant::now();
    let lame = lame(3e5, 0.4999);
    let (radius, height, angle) = (0.5, 1.0, PI / 2.0);
    let (c10, c01) = (0.35 * lame.mu, 0.15 * lame.mu);
    let mu0 = 2.0 * (c10 + c01);
    let kappa = 5000.0 * mu0;
    let neo_hookean: Arc<dyn Material> = Arc::new(NeoHookean::new(lame));
    let mooney_rivlin: Arc<dyn Material> = Arc::new(MooneyRivlin::new(c10, c01, Compressibility::Bulk(kappa)).unwrap());
    let rubber_pressure = move |j: f64| 0.5 * kappa * (j * j - 1.0) / j;
    eprintln!(
        "cylinder R = {radius}, H = {height}, twisted {:.0}°: Neo-Hookean μ = {:.4e} Pa, ν = 0.4999; Mooney–Rivlin \
         C10 = {c10:.4e}, C01 = {c01:.4e}, κ = {kappa:.4e} Pa",
        angle.to_degrees(),
        lame.mu
    );
    eprintln!(
        "{:>15} {:>8} {:>13} {:>5} {:>5} {:>6} {:>7} {:>12} {:>8} {:>17} {:>17} {:>17} {:>7}",
        "material",
        "order",
        "formulation",
        "rings",
        "tets",
        "conv.",
        "newton",
        "torque N m",
        "÷μ₀ψI_p",
        "J̄ (constrained)",
        "det F quad. pts",
        "det F corners",
        "time s"
    );
    let cases = [
        ("Neo-Hookean", &neo_hookean, ElementOrder::Tet4, Formulation::Mixed, 2),
        ("Neo-Hookean", &neo_hookean, ElementOrder::Tet4, Formulation::Mixed, 3),
        ("Neo-Hookean", &neo_hookean, ElementOrder::Tet4, Formulation::Displacement, 3),
        ("Neo-Hookean", &neo_hookean, ElementOrder::Tet10, Formulation::Mixed, 2),
        ("Neo-Hookean", &neo_hookean, ElementOrder::Tet10, Formulation::LinearPressure, 2),
        ("Mooney–Rivlin", &mooney_rivlin, ElementOrder::Tet10, Formulation::Mixed, 2),
    ];
    let mut p1_mixed = Vec::new();
    for (name, material, order, formulation, rings) in cases {
        let clock = Instant::now();
        let mesh = cylinder_mesh(radius, height, rings, 2 * rings);
        let reference = mu0 * (angle / height) * polar_moment(&mesh, height);
        let (asm, positions) = model(&mesh, order, formulation, material.clone());
        let (sol, torque) = twisted_cylinder(&asm, &positions, height, angle, 6);
        let ratios = (formulation != Formulation::Displacement).then(|| {
            if name == "Neo-Hookean" {
                volume_ratios(&mesh, &asm, &sol.positions, neohookean_pressure(lame))
            } else {
                volume_ratios(&mesh, &asm, &sol.positions, rubber_pressure)
            }
        });
        let ratio = torque / reference;
        eprintln!(
            "{:>15} {:>8} {:>13} {:>5} {:>5} {:>6} {:>7} {:>12.5e} {:>8.4} {:>17} {:>17} {:>17} {:>7.2}",
            name,
            order_name(order),
            formulation.name(),
            rings,
            mesh.num_tets(),
            sol.status.is_converged(),
            sol.newton_iterations,
            torque,
            ratio,
            ratios.as_ref().map_or("-".into(), |v| show_range(v.constrained_where(|_| true))),
            ratios.as_ref().map_or("-".into(), |v| show_range(range(v.quadrature.iter().copied()))),
            ratios.as_ref().map_or("-".into(), |v| show_range(range(v.corners.iter().copied()))),
            clock.elapsed().as_secs_f64()
        );
        assert!(sol.status.is_converged(), "{name} {order:?} {formulation:?}: {:?}", sol.status);
        let Some(v) = ratios else {
            // 4-node tets without the mixed formulation lock: measured 20–22× too stiff.
            assert!(ratio > 5.0, "displacement 4-node tets do not lock in torsion: {ratio}");
            continue;
        };
        // The target, on what the formulation constrains (measured within 0.2 %
        // for 4-node, 0.01 % for 10-node tets). det F per tet and at the corners of 10-node
        // tets is not constrained, and is far outside 1 % (the table).
        let j = v.constrained_where(|_| true);
        assert!(off_one(j) < 0.01, "{name} {order:?}: constrained J {j:?}");
        // The pressures are the formulation's (roundoff of U' at κ ≈ 5e8 Pa).
        assert!(v.pressure_mismatch < 1e-10, "pressures differ by {:e}", v.pressure_mismatch);
        match order {
            // Within 1 % of Rivlin's torque on 288 tets (measured 0.24 % for both
            // models): the room covers compressibility (μ/κ = 2e-4), the polygonal
            // section's warping and the discretization.
            ElementOrder::Tet10 => assert!((ratio - 1.0).abs() < 0.01, "{name}: torque ÷ μ₀ψI_p = {ratio}"),
            ElementOrder::Tet4 => p1_mixed.push(ratio),
        }
    }
    // 4-node mixed tets are too stiff in torsion on these coarse meshes (37 %, 15 % at 2 and
    // 3 rings; 72 % and 26 % with each tet's own shear and a volume at every vertex, 14 %
    // and 6 % at 4 and 6 rings then, measured once, too slow for the suite), and converge:
    // the excess shrinks, and is below 20 % on 3 rings.
    assert!(p1_mixed[1] < p1_mixed[0] && p1_mixed[1] > 1.0, "{p1_mixed:?}");
    assert!(p1_mixed[1] < 1.2, "{p1_mixed:?}");
    eprintln!("rubber_cylinder_twisted_90_degrees: {:.2} s", start.elapsed().as_secs_f64());
}
