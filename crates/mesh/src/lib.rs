#![doc = include_str!("../README.md")]
#![deny(missing_docs)]

mod boundary;
mod boxmesh;
mod components;
mod locate;
pub mod memory;
mod quadratic;
mod quality;
mod refine;
mod select;
mod surface;
#[cfg(test)]
mod test_shapes;
mod tetmesh;
mod voxel;
mod voxelize;

pub use boundary::FaceUsage;
pub use boxmesh::{box_mesh, check_grid_geometry, circular_arch, BoxSplit, MIN_RELATIVE_SPACING};
pub use components::Components;
pub use locate::PointLocation;
pub use nalgebra::Vector3;
pub use quadratic::{NotATetFace, QuadraticNodes, TET_EDGES};
pub use quality::QualityStats;
pub use refine::{Refinement, UnknownEdge};
pub use select::{Region, Side};
pub use surface::{enclosed_volume, winding_number, SurfaceDefect, TriangleSurface, VertexWelder};
pub use tetmesh::{
    MeshError, MeshReport, TetMesh, DEGENERATE_VOLUME_TOLERANCE, MAX_TET_VOLUME, MEASURABLE_EDGE_RANGE, MIN_TET_VOLUME,
};
pub use voxel::{voxel_mesh, VoxelGrid};
pub use voxelize::{voxelize, VoxelResolution, Voxelization, MAX_VOXELS};
