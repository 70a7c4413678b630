//! The result files of a solved state: the deformed surface (STL), the course's
//! every-tet STL, TetGen files, `result.vtu` and the pictures, written side by side on
//! threads of their own where they are large.

use crate::model::{MeshData, Setup};
use crate::run::Outcome;
use crate::scene::Scene;
use anyhow::{Context, Result};
use nalgebra::Vector3;
use std::path::Path;

/// The picture of the deformed surface: its files' base name, its title and what it is
/// coloured by.
pub struct Picture {
    /// File name without extension.
    pub name: &'static str,
    /// The title drawn above it.
    pub title: String,
    /// The value per vertex the surface is coloured by; `None`: the displacement's
    /// magnitude.
    pub colouring: Option<crate::picture::Colouring>,
}

/// Writes the result files the scene's `[output]` asks for into `dir` (names marked as
/// `outcome` says), `result.vtu` only with the element fields and
/// reactions for it; returns their names. `u` is the displacement of every node and
/// `magnitude` its length per node.
#[allow(clippy::too_many_arguments)]
pub fn write_results(
    scene: &Scene,
    data: &MeshData,
    positions: &[f64],
    u: &[f64],
    magnitude: &[f64],
    fields: Option<crate::vtk::ResultFields>,
    setup: &Setup,
    dir: &Path,
    outcome: Outcome,
    picture: &Picture,
) -> Result<Vec<String>> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating the output directory {}", dir.display()))?;
    let name = |base: &str, ext: &str| outcome.file_name(base, ext);
    let out = &scene.output;
    let mesh = &data.mesh;
    // The surface files and the picture show the vertices (the corners of 10-node tets);
    // result.vtu carries every node.
    let positions: Vec<Vector3<f64>> =
        positions.chunks(3).take(mesh.num_vertices()).map(|p| Vector3::new(p[0], p[1], p[2])).collect();
    let magnitude = &magnitude[..mesh.num_vertices()];
    let faces = data.boundary_faces();
    // The course STL (every tet's four faces as text: the largest file by far, 227 MB on
    // the 80×32×32 beam) and the picture (a rasterized, supersampled surface) are written
    // on threads of their own while the other files are written here; the list of names
    // keeps its fixed order.
    let course_name = out.course_stl.then(|| name("deformed", "stl"));
    let colouring = out
        .picture
        .then(|| picture.colouring.clone().unwrap_or_else(|| crate::picture::Colouring::displacement(magnitude)));
    let png_name = out.picture.then(|| name(picture.name, "png"));
    std::thread::scope(|scope| -> Result<Vec<String>> {
        let course = course_name.as_ref().map(|f| {
            let (path, positions) = (dir.join(f), &positions);
            scope.spawn(move || {
                tetfem_io::write_atomic(path, |w| tetfem_io::write_course_stl(w, mesh.tets(), positions))
            })
        });
        let png = png_name.as_ref().zip(colouring.as_ref()).map(|(f, colouring)| {
            let (path, positions) = (dir.join(f), &positions);
            scope.spawn(move || {
                let (rest, title) = (mesh.vertices(), &picture.title);
                crate::picture::write_png(&path, positions, rest, faces, colouring, title, out.picture_views)
            })
        });
        let others = (|| -> Result<(Vec<String>, Vec<String>)> {
            let mut files = Vec::new();
            if let Some(fields) = fields {
                let f = name("result", "vtu");
                let vtu = crate::vtk::result_vtu(mesh, setup.quadratic.as_ref(), u, &fields, &setup.material_of);
                // Inline base64: a third of the size of ASCII, bit-exact, read by ParaView and meshio.
                tetfem_io::write_atomic(dir.join(&f), |w| {
                    tetfem_io::write_vtu_with(w, &vtu, tetfem_io::VtuEncoding::Binary)
                })?;
                files.push(f);
            }
            if out.surface_stl {
                let f = name("surface", "stl");
                if out.ascii_stl {
                    tetfem_io::write_atomic(dir.join(&f), |w| {
                        tetfem_io::write_stl_ascii(w, &positions, faces, "tetfem")
                    })?;
                } else {
                    tetfem_io::write_atomic(dir.join(&f), |w| tetfem_io::write_stl_binary(w, &positions, faces))?;
                }
                files.push(f);
            }
            let mut later = Vec::new();
            if out.tetgen {
                let f = name("deformed", "node");
                tetfem_io::write_atomic(dir.join(&f), |w| tetfem_io::write_tetgen_node(w, &positions))?;
                later.push(f);
                tetfem_io::write_atomic(dir.join("mesh.ele"), |w| tetfem_io::write_tetgen_ele(w, mesh.tets()))?;
                later.push("mesh.ele".into());
            }
            if let Some(colouring) = &colouring {
                let f = name(picture.name, "svg");
                let view = tetfem_io::SvgView {
                    title: picture.title.clone(),
                    quantity: colouring.quantity(),
                    ..Default::default()
                };
                tetfem_io::write_atomic(dir.join(&f), |w| {
                    tetfem_io::write_svg_surface(w, &positions, faces, &colouring.values, &view)
                })?;
                later.push(f);
            }
            Ok((files, later))
        })();
        let course = course.map(|h| h.join().unwrap_or_else(|p| std::panic::resume_unwind(p)));
        let png = png.map(|h| h.join().unwrap_or_else(|p| std::panic::resume_unwind(p)));
        let (mut files, later) = others?;
        if let (Some(result), Some(f)) = (course, course_name) {
            result?;
            files.push(f);
        }
        files.extend(later);
        if let (Some(result), Some(f)) = (png, png_name) {
            result?;
            files.push(f);
        }
        Ok(files)
    })
}
