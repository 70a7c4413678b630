//! `[probe.NAME]`: what a result is at a point (displacement by the element's shape
//! functions, the recovered and the element's own stress there) or over a selection (the
//! mean, least and greatest displacement and recovered stress), for `summary.json`.

use crate::model::MeshData;
use crate::scene::Scene;
use crate::selection::Selections;
use anyhow::{bail, Result};
use nalgebra::{Matrix3, Vector3};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;
use tetfem_assembly::{Assembler, RecoveredStress};
use tetfem_mesh::{PointLocation, QuadraticNodes};

/// Where a probe looks.
#[derive(Debug, Clone)]
enum Target {
    /// A point, in tet `tet` at barycentric coordinates `barycentric`.
    Point { point: [f64; 3], tet: usize, barycentric: [f64; 4] },
    /// The nodes of a selection (with 10-node tets' edge nodes).
    Nodes { selection: String, nodes: Vec<usize> },
}

/// The scene's probes, resolved on its mesh.
#[derive(Debug, Clone, Default)]
pub struct Probes(Vec<(String, Target)>);

/// A stress as `summary.json` gives it: 9 components row by row, von Mises, principal.
#[derive(Debug, Clone, Serialize)]
pub struct StressAtPoint {
    /// Cauchy stress, row by row, in Pa.
    pub cauchy_pa: [f64; 9],
    /// Von Mises stress, in Pa.
    pub von_mises_pa: f64,
    /// Principal stresses, descending, in Pa.
    pub principal_pa: [f64; 3],
}

impl StressAtPoint {
    fn of(s: &Matrix3<f64>) -> Self {
        let (von_mises_pa, principal_pa) = crate::vtk::invariants(s);
        let mut cauchy_pa = [0.0; 9];
        for i in 0..3 {
            for j in 0..3 {
                cauchy_pa[3 * i + j] = s[(i, j)];
            }
        }
        StressAtPoint { cauchy_pa, von_mises_pa, principal_pa }
    }
}

/// Least, mean and greatest of a quantity over a selection's nodes.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Range {
    /// The least value.
    pub min: f64,
    /// The mean over the nodes.
    pub mean: f64,
    /// The greatest value.
    pub max: f64,
}

impl Range {
    fn of(values: impl IntoIterator<Item = f64>) -> Self {
        let (mut min, mut max, mut sum, mut n) = (f64::INFINITY, f64::NEG_INFINITY, 0.0, 0usize);
        for v in values {
            (min, max, sum, n) = (min.min(v), max.max(v), sum + v, n + 1);
        }
        Range { min, mean: sum / n.max(1) as f64, max }
    }
}

/// What one probe reports.
#[derive(Debug, Clone, Serialize)]
#[serde(untagged)]
pub enum ProbeResult {
    /// At a point.
    Point {
        /// The point, in metres.
        point_m: [f64; 3],
        /// The element holding it (0-based, as in `result.vtu`).
        element: usize,
        /// Displacement there, by the element's shape functions, in metres.
        displacement_m: [f64; 3],
        /// Its length.
        displacement_magnitude_m: f64,
        /// The recovered stress there (absent with `recovered_stress = false`).
        #[serde(skip_serializing_if = "Option::is_none")]
        stress_recovered: Option<StressAtPoint>,
        /// The element's own stress there.
        stress_element: StressAtPoint,
    },
    /// Over a selection.
    Selection {
        /// The selection.
        selection: String,
        /// Its nodes.
        nodes: usize,
        /// Mean displacement vector, in metres.
        mean_displacement_m: [f64; 3],
        /// Displacement components and length over the nodes, in metres.
        ux_m: Range,
        /// As `ux_m`.
        uy_m: Range,
        /// As `ux_m`.
        uz_m: Range,
        /// As `ux_m`.
        displacement_magnitude_m: Range,
        /// The recovered von Mises stress over the nodes, in Pa (absent with
        /// `recovered_stress = false`).
        #[serde(skip_serializing_if = "Option::is_none")]
        von_mises_recovered_pa: Option<Range>,
    },
}

impl Probes {
    /// Resolves the scene's `[probe.NAME]` tables on its mesh: a point is located (an
    /// error names a point outside the mesh, with its distance to the boundary), a
    /// selection resolved to its nodes.
    ///
    /// # Errors
    /// A point outside the mesh, a selection that selects no node.
    pub fn resolve(scene: &Scene, data: &MeshData, base: &Path, quadratic: Option<&QuadraticNodes>) -> Result<Self> {
        let sel = Selections::new(scene, data, base);
        let mut out = Vec::new();
        for (name, spec) in &scene.probe {
            let target = match (&spec.point, &spec.selection) {
                (Some(p), None) => match data.mesh.locate(&Vector3::from(*p)) {
                    PointLocation::Inside { tet, barycentric } => Target::Point { point: *p, tet, barycentric },
                    PointLocation::Outside { distance, nearest } => bail!(
                        "[probe.{name}] point = [{}, {}, {}] m is outside the mesh: the nearest boundary point is \
                         ({:.6}, {:.6}, {:.6}) m, {distance:.3e} m away",
                        p[0],
                        p[1],
                        p[2],
                        nearest.x,
                        nearest.y,
                        nearest.z
                    ),
                },
                (None, Some(s)) => Target::Nodes {
                    selection: s.clone(),
                    nodes: sel.dof_nodes(s, &format!("[probe.{name}]"), quadratic)?,
                },
                _ => unreachable!("Scene::parse checks one of point and selection"),
            };
            out.push((name.clone(), target));
        }
        Ok(Probes(out))
    }

    /// One line per probe for `tetfem check`: where it looks.
    pub fn describe(&self) -> Vec<String> {
        self.0
            .iter()
            .map(|(name, target)| match target {
                Target::Point { point, tet, barycentric } => format!(
                    "probe \"{name}\": point ({}, {}, {}) m, in element {tet} (barycentric {:.3}, {:.3}, {:.3}, {:.3})",
                    point[0], point[1], point[2], barycentric[0], barycentric[1], barycentric[2], barycentric[3]
                ),
                Target::Nodes { selection, nodes } => {
                    format!("probe \"{name}\": selection \"{selection}\", {} nodes", nodes.len())
                }
            })
            .collect()
    }

    /// Every probe's values for the displacement `u` (per DOF) of the state `positions`.
    ///
    /// # Errors
    /// The element stress at a point where the element is inverted or the material fails.
    pub fn evaluate(
        &self,
        asm: &Assembler,
        u: &[f64],
        positions: &[f64],
        recovered: Option<&RecoveredStress>,
    ) -> Result<BTreeMap<String, ProbeResult>> {
        let mixed = if self.0.iter().any(|(_, t)| matches!(t, Target::Point { .. })) {
            asm.pressures(positions)?
        } else {
            None
        };
        let mut out = BTreeMap::new();
        for (name, target) in &self.0 {
            let result = match target {
                Target::Point { point, tet, barycentric } => {
                    let d = asm.interpolate(u, *tet, barycentric);
                    let f = asm.deformation_gradient_at(positions, *tet, barycentric);
                    let own = tetfem_assembly::stress_at_point(asm, *tet, &f, mixed.as_deref())?;
                    ProbeResult::Point {
                        point_m: *point,
                        element: *tet,
                        displacement_m: [d.x, d.y, d.z],
                        displacement_magnitude_m: d.norm(),
                        stress_recovered: recovered.map(|r| StressAtPoint::of(&r.at(asm, *tet, barycentric))),
                        stress_element: StressAtPoint::of(&own),
                    }
                }
                Target::Nodes { selection, nodes } => {
                    let at = |n: usize| Vector3::new(u[3 * n], u[3 * n + 1], u[3 * n + 2]);
                    let mean = nodes.iter().map(|&n| at(n)).sum::<Vector3<f64>>() / nodes.len().max(1) as f64;
                    ProbeResult::Selection {
                        selection: selection.clone(),
                        nodes: nodes.len(),
                        mean_displacement_m: [mean.x, mean.y, mean.z],
                        ux_m: Range::of(nodes.iter().map(|&n| u[3 * n])),
                        uy_m: Range::of(nodes.iter().map(|&n| u[3 * n + 1])),
                        uz_m: Range::of(nodes.iter().map(|&n| u[3 * n + 2])),
                        displacement_magnitude_m: Range::of(nodes.iter().map(|&n| at(n).norm())),
                        von_mises_recovered_pa: recovered
                            .map(|r| Range::of(nodes.iter().map(|&n| crate::vtk::invariants(&r.nodal[n]).0))),
                    }
                }
            };
            out.insert(name.clone(), result);
        }
        Ok(out)
    }
}
