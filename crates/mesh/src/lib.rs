//! Tetrahedral meshes for tetfem.
//!
//! This crate holds the geometry every other tetfem crate works on:
//!
//! - [`TetMesh`]: rest positions and 4-vertex tetrahedra, validated on construction
//!   ([`TetMesh::new`]) with typed errors ([`MeshError`]) that name the offending element
//!   or vertex, and a [`MeshReport`] of what was repaired (re-oriented tets) or noticed
//!   (unreferenced vertices).
//! - [`box_mesh`]: a structured box of `nx × ny × nz` grid vertices, each grid cube split
//!   into five tets, either [`BoxSplit::Conforming`] (the default) or the course's
//!   [`BoxSplit::Legacy5`].
//! - [`VoxelGrid`] and [`voxel_mesh`]: occupancy grids to conforming tet meshes.
//! - [`TriangleSurface`]: triangle surfaces welded by exact position ([`VertexWelder`]), with
//!   closedness and orientation checks ([`SurfaceDefect`]) and repair, exact self-intersection
//!   tests, [`enclosed_volume`] and the generalized [`winding_number`]; [`voxelize`] turns one
//!   into an occupancy grid. TetGen meshing of surfaces lives in the separate, AGPL-licensed
//!   `tetfem-tetgen` crate.
//! - [`TetMesh::boundary_faces`]: the outward-oriented boundary surface.
//! - [`TetMesh::quality`]: dihedral angles, aspect ratios and volumes
//!   ([`TetMesh::dihedral_angles`], [`TetMesh::aspect_ratio`]) summed up in [`QualityStats`].
//! - [`TetMesh::components`]: connected [`Components`] of tets sharing a vertex.
//! - [`QuadraticNodes`]: the edge nodes and 10-node elements of second-order tets.
//! - [`Region`] (with [`Side`]): named geometric selections of nodes
//!   ([`TetMesh::select_nodes`]), boundary faces ([`TetMesh::select_boundary_faces`]) and
//!   tets ([`TetMesh::select_tets`]).
//!
//! # Orientation convention
//! A tet `[a, b, c, d]` is positively oriented when `det[b − a, c − a, d − a] > 0`
//! (TetGen's convention). Every mesh held by a [`TetMesh`] is positively oriented;
//! negatively oriented input tets are repaired by swapping their last two vertices.
//!
//! # Example
//! ```
//! use tetfem_mesh::{box_mesh, BoxSplit};
//! // 3 × 2 × 2 grid vertices, spacing 0.5: two cubes, five tets each.
//! let mesh = box_mesh([3, 2, 2], 0.5, BoxSplit::Conforming).unwrap();
//! assert_eq!(mesh.num_vertices(), 12);
//! assert_eq!(mesh.num_tets(), 10);
//! assert!((mesh.total_volume() - 0.25).abs() < 1e-14);
//! // Two cubes have 10 outer squares, each split into two triangles.
//! assert_eq!(mesh.boundary_faces().len(), 20);
//! ```
#![deny(missing_docs)]

mod boundary;
mod boxmesh;
mod components;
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
pub use boxmesh::{box_mesh, BoxSplit};
pub use components::Components;
pub use nalgebra::Vector3;
pub use quadratic::{NotATetFace, QuadraticNodes, TET_EDGES};
pub use quality::QualityStats;
pub use refine::{Refinement, UnknownEdge};
pub use select::{Region, Side};
pub use surface::{enclosed_volume, winding_number, SurfaceDefect, TriangleSurface, VertexWelder};
pub use tetmesh::{MeshError, MeshReport, TetMesh, DEGENERATE_VOLUME_TOLERANCE};
pub use voxel::{voxel_mesh, VoxelGrid};
pub use voxelize::{voxelize, VoxelResolution, Voxelization, MAX_VOXELS};
