#![doc = include_str!("../README.md")]
#![deny(missing_docs)]

mod atomic;
mod error;
mod gmsh;
mod medit;
mod output_set;
mod raster;
mod stl;
mod svg;
mod tagged;
mod tetgen;
mod text;
mod voxel;
mod vtu;

pub use atomic::{remove_stale_temporaries, write_atomic, AtomicFiles};
pub use error::IoError;
pub use gmsh::{parse_gmsh, read_gmsh, write_gmsh41};
pub use medit::{parse_medit, read_medit, write_medit};
pub use output_set::{OutputSet, LOCK_FILE};
pub use raster::{
    draw_surface, viridis, Align, ColourBar, Label, Picture, PictureLayout, RasterError, RgbImage, Surface, View,
};
pub use stl::{parse_stl, read_stl, write_course_stl, write_stl_ascii, write_stl_binary, StlMesh};
pub use svg::{write_svg_surface, SvgView};
pub use tagged::{TaggedMesh, TenNodeTets};
pub use tetgen::{
    parse_tetgen, parse_tetgen_faces, read_tetgen, read_tetgen_base, read_tetgen_faces, write_tetgen_ele,
    write_tetgen_node, TetGenMesh,
};
pub use voxel::{parse_voxel_file, read_voxel_file, write_voxel_file};
pub use vtu::{parse_vtu, read_vtu, write_vtu, write_vtu_with, VtuArray, VtuEncoding, VtuKind, VtuMesh};
