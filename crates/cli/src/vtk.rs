//! The fields of a result, laid out for `result.vtu`.

use nalgebra::{Matrix3, SymmetricEigen};
use rayon::prelude::*;
use tetfem_assembly::{ElementStress, RecoveredStress};
use tetfem_io::{VtuArray, VtuKind, VtuMesh};
use tetfem_mesh::{QuadraticNodes, TetMesh};

fn array(name: &str, components: usize, values: Vec<f64>) -> VtuArray {
    VtuArray { name: name.into(), components, values, kind: VtuKind::Float64 }
}

/// What `result.vtu` holds beside the mesh and the displacement.
pub struct ResultFields<'a> {
    /// Per element.
    pub stresses: &'a [ElementStress],
    /// Per DOF, nonzero at fixed ones.
    pub reactions: &'a [f64],
    /// The mixed formulation's pressure per element, in Pa; `None` for displacement-only
    /// elements, which have none of their own.
    pub pressure: Option<&'a [f64]>,
    /// Recovered nodal stresses and the error indicator, where the scene asks for them.
    pub recovered: Option<&'a RecoveredStress>,
    /// For 10-node tets, the raw stress averaged at every node, beside the recovered one.
    pub nodal_average: Option<&'a [Matrix3<f64>]>,
}

/// Von Mises stress and the principal stresses (descending) of a symmetric stress.
pub fn invariants(s: &Matrix3<f64>) -> (f64, [f64; 3]) {
    let deviator = s - Matrix3::identity() * (s.trace() / 3.0);
    let mut principal: [f64; 3] = SymmetricEigen::new(*s).eigenvalues.into();
    principal.sort_by(|a, b| b.total_cmp(a));
    ((1.5 * deviator.norm_squared()).sqrt(), principal)
}

/// A stress per node as the point arrays `{name}` (9 components, row by row),
/// `von_mises_{suffix}` and `principal_stress_{suffix}`.
fn stress_point_arrays(name: &str, suffix: &str, stresses: &[Matrix3<f64>]) -> Vec<VtuArray> {
    let measures: Vec<(f64, [f64; 3])> = stresses.par_iter().map(invariants).collect();
    vec![
        array(name, 9, stresses.iter().flat_map(|s| s.transpose().as_slice().to_vec()).collect()),
        array(&format!("von_mises_{suffix}"), 1, measures.iter().map(|m| m.0).collect()),
        array(&format!("principal_stress_{suffix}"), 3, measures.iter().flat_map(|m| m.1).collect()),
    ]
}

/// Rest positions with displacement and reactions per node, and J, Cauchy stress, von
/// Mises stress, principal stresses, energy density, material id and (mixed formulation)
/// pressure per tet. With `quadratic`, the cells are 10-node tets over all nodes
/// (VTK_QUADRATIC_TETRA), so ParaView interpolates the quadratic displacement; `u` and
/// `reactions` then cover all nodes.
pub fn result_vtu(
    mesh: &TetMesh,
    quadratic: Option<&QuadraticNodes>,
    u: &[f64],
    fields: &ResultFields,
    material_of: &[usize],
) -> VtuMesh {
    let ResultFields { stresses, reactions, pressure, recovered, nodal_average } = *fields;
    let cauchy: Vec<f64> = stresses.iter().flat_map(|s| s.cauchy.transpose().as_slice().to_vec()).collect();
    let (points, tets, tets10) = match quadratic {
        None => (mesh.vertices().to_vec(), mesh.tets().to_vec(), Vec::new()),
        Some(q) => (q.positions(mesh), Vec::new(), q.elements().to_vec()),
    };
    let mut cell_data = vec![
        array("J", 1, stresses.iter().map(|s| s.j).collect()),
        // VTK reads 9-component tensors row by row.
        array("cauchy_stress", 9, cauchy),
        array("von_mises", 1, stresses.iter().map(|s| s.von_mises).collect()),
        array("principal_stress", 3, stresses.iter().flat_map(|s| s.principal).collect()),
        array("energy_density", 1, stresses.iter().map(|s| s.energy_density).collect()),
        VtuArray {
            name: "material_id".into(),
            components: 1,
            values: material_of.iter().map(|&m| m as f64).collect(),
            kind: VtuKind::Int32,
        },
    ];
    if let Some(p) = pressure {
        cell_data.push(array("pressure", 1, p.to_vec()));
    }
    let mut point_data = vec![array("displacement", 3, u.to_vec()), array("reaction_force", 3, reactions.to_vec())];
    if let Some(r) = recovered {
        point_data.extend(stress_point_arrays("stress_recovered", "recovered", &r.nodal));
        cell_data.push(array("error_indicator", 1, r.indicator.clone()));
    }
    if let Some(a) = nodal_average {
        point_data.extend(stress_point_arrays("stress_nodal_average", "nodal_average", a));
    }
    VtuMesh {
        points: points.iter().map(|p| [p.x, p.y, p.z]).collect(),
        tets,
        tets10,
        point_data,
        cell_data,
        field_data: vec![],
    }
}
