//! The fields of a result, laid out for `result.vtu`.

use tetfem_assembly::ElementStress;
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
    let ResultFields { stresses, reactions, pressure } = *fields;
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
    VtuMesh {
        points: points.iter().map(|p| [p.x, p.y, p.z]).collect(),
        tets,
        tets10,
        point_data: vec![array("displacement", 3, u.to_vec()), array("reaction_force", 3, reactions.to_vec())],
        cell_data,
        field_data: vec![],
    }
}
