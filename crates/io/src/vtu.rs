//! VTK XML UnstructuredGrid (`.vtu`) files: tet meshes with point, cell and field data, in
//! the ASCII or inline binary layout that ParaView, VTK and meshio read.

mod read;
mod write;
mod xml;

pub use read::{parse_vtu, read_vtu};
pub use write::{write_vtu, write_vtu_with};

use tetfem_mesh::TetMesh;

/// VTK's cell type number of a linear tetrahedron.
const VTK_TETRA: i64 = 10;
const VTK_QUADRATIC_TETRA: i64 = 24;

/// How the values of a [`VtuArray`] are stored in the file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum VtuKind {
    /// 64-bit floating point, VTK's `Float64`.
    #[default]
    Float64,
    /// 32-bit signed integers, VTK's `Int32`, e.g. material ids. The values must be whole
    /// numbers within `i32`'s range (a −0 reads back as 0).
    Int32,
}

/// A named data array: `values.len() / components` tuples of `components` values each,
/// stored flat (tuple after tuple).
#[derive(Debug, Clone, PartialEq)]
pub struct VtuArray {
    /// The array's name, as ParaView lists it.
    pub name: String,
    /// Values per tuple (1 for a scalar, 3 for a vector, 9 for a 3×3 tensor), at least 1.
    pub components: usize,
    /// All values, tuple after tuple.
    pub values: Vec<f64>,
    /// The type the values are written as.
    pub kind: VtuKind,
}

impl VtuArray {
    /// A `Float64` array.
    pub fn float64(name: impl Into<String>, components: usize, values: Vec<f64>) -> Self {
        VtuArray { name: name.into(), components, values, kind: VtuKind::Float64 }
    }

    /// An `Int32` array.
    pub fn int32(name: impl Into<String>, components: usize, values: impl IntoIterator<Item = i32>) -> Self {
        let values = values.into_iter().map(f64::from).collect();
        VtuArray { name: name.into(), components, values, kind: VtuKind::Int32 }
    }

    /// Number of tuples, `values.len() / components` (0 when `components` is 0).
    pub fn tuples(&self) -> usize {
        self.values.len().checked_div(self.components).unwrap_or(0)
    }
}

/// A tet mesh with its data, as a `.vtu` file holds it.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct VtuMesh {
    /// Point positions.
    pub points: Vec<[f64; 3]>,
    /// Tets as four 0-based indices into `points` (VTK_TETRA, VTK's corner order).
    pub tets: Vec<[usize; 4]>,
    /// 10-node tets (VTK_QUADRATIC_TETRA): corners, then the nodes on edges 01, 12, 20,
    /// 03, 13, 23 (the order of `tetfem_mesh::TET_EDGES`). They follow `tets` in cell order.
    pub tets10: Vec<[usize; 10]>,
    /// Arrays with one tuple per point (`<PointData>`).
    pub point_data: Vec<VtuArray>,
    /// Arrays with one tuple per tet (`<CellData>`).
    pub cell_data: Vec<VtuArray>,
    /// Arrays of any length belonging to the whole mesh (`<FieldData>`), e.g. the time.
    pub field_data: Vec<VtuArray>,
}

impl VtuMesh {
    /// Number of cells: 4-node and then 10-node tets.
    pub fn num_cells(&self) -> usize {
        self.tets.len() + self.tets10.len()
    }

    /// The points and tets of `mesh`, with no data arrays.
    pub fn from_tet_mesh(mesh: &TetMesh) -> Self {
        VtuMesh {
            points: mesh.vertices().iter().map(|p| [p.x, p.y, p.z]).collect(),
            tets: mesh.tets().to_vec(),
            ..VtuMesh::default()
        }
    }
}

/// How [`write_vtu_with`] stores the data arrays.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum VtuEncoding {
    /// Text (`format="ascii"`): readable, one tuple per line, about 20 bytes per `Float64`.
    #[default]
    Ascii,
    /// Inline base64 of the little-endian values after a `UInt64` byte count
    /// (`format="binary"`, uncompressed): about 11 bytes per `Float64`, for large meshes.
    Binary,
}
