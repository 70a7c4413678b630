//! The run's picture: the value the deformed surface is coloured by (`[output]
//! picture_field`), and `picture.png`, drawn by `tetfem_io`'s rasterizer with its text
//! set here in the font the plots use (the rasterizer has none).

use crate::scene::PictureField;
use anyhow::{anyhow, Context, Result};
use nalgebra::Vector3;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::path::Path;
use tetfem_io::{Align, ColourBar, PictureLayout, Surface, View};
use tetfem_mesh::TetMesh;

/// Pixels across a picture of one view; three views take half as much again.
const WIDTH: u32 = 1200;
const WIDTH_THREE_VIEWS: u32 = 1800;

/// What a picture colours its surface by: a value per vertex and what the colour bar
/// calls it.
#[derive(Debug, Clone)]
pub struct Colouring {
    /// One value per mesh vertex.
    pub values: Vec<f64>,
    /// The colour bar's quantity and unit.
    pub bar: ColourBar,
}

impl Colouring {
    /// The displacement's magnitude, one value per vertex (the first of `magnitude`).
    pub fn displacement(magnitude: &[f64]) -> Self {
        Colouring {
            values: magnitude.to_vec(),
            bar: ColourBar { quantity: "displacement |u|".into(), unit: "m".into(), si_prefix: true },
        }
    }

    /// The colour bar's label as one string, for the SVG picture: `displacement |u| [m]`.
    pub fn quantity(&self) -> String {
        if self.bar.unit.is_empty() {
            self.bar.quantity.clone()
        } else {
            format!("{} [{}]", self.bar.quantity, self.bar.unit)
        }
    }
}

/// What a static analysis computed that a picture may show.
pub struct Fields<'a> {
    /// The displacement's magnitude per node.
    pub magnitude: &'a [f64],
    /// Recovered nodal stresses (per node, vertices first) and the error indicator per
    /// element, when the run recovers them.
    pub recovered: Option<&'a tetfem_assembly::RecoveredStress>,
    /// The mixed formulation's pressure per element.
    pub pressure: Option<&'a [f64]>,
}

/// The colouring `field` asks for, from `fields` on `mesh`.
///
/// # Errors
/// If the field is not among `fields` (the scene's validation refuses such a pairing, so
/// this is a guard for callers that skip it).
pub fn colouring(field: PictureField, mesh: &TetMesh, fields: &Fields) -> Result<Colouring> {
    let missing = |what: &str| anyhow!("[output] picture_field = \"{}\": this run computed no {what}", field.key());
    let nv = mesh.num_vertices();
    let stress = |quantity: &str| ColourBar { quantity: quantity.into(), unit: "Pa".into(), si_prefix: true };
    Ok(match field {
        PictureField::Displacement => Colouring::displacement(&fields.magnitude[..nv]),
        PictureField::VonMises => {
            let r = fields.recovered.ok_or_else(|| missing("recovered stresses"))?;
            Colouring {
                values: r.nodal[..nv].iter().map(|s| crate::vtk::invariants(s).0).collect(),
                bar: stress("von Mises (recovered)"),
            }
        }
        PictureField::Pressure => {
            let p = fields.pressure.ok_or_else(|| missing("pressure (a mixed formulation's)"))?;
            Colouring { values: vertex_average(mesh, p), bar: stress("pressure") }
        }
        PictureField::ErrorIndicator => {
            let r = fields.recovered.ok_or_else(|| missing("error indicator"))?;
            Colouring {
                values: vertex_average(mesh, &r.indicator),
                // √ is not in the embedded font; a prefix on √J would read as a metre.
                bar: ColourBar { quantity: "error indicator".into(), unit: "J^0.5".into(), si_prefix: false },
            }
        }
    })
}

/// A value per element as a value per vertex: the mean over the vertex's elements
/// weighted by their rest volumes, so that a small element at a vertex does not outweigh
/// its large neighbours.
pub fn vertex_average(mesh: &TetMesh, per_element: &[f64]) -> Vec<f64> {
    let mut sum = vec![0.0; mesh.num_vertices()];
    let mut weight = vec![0.0; mesh.num_vertices()];
    for (e, tet) in mesh.tets().iter().enumerate() {
        let v = mesh.tet_volume(e).abs();
        for &n in tet {
            sum[n] += v * per_element[e];
            weight[n] += v;
        }
    }
    sum.iter().zip(&weight).map(|(s, w)| if *w > 0.0 { s / w } else { f64::NAN }).collect()
}

/// Writes `picture.png` (its name is `path`'s) of the boundary `faces` at `deformed`
/// over the `rest` shape, coloured as `colouring` says, in `views` views (1 or 3).
pub fn write_png(
    path: &Path,
    deformed: &[Vector3<f64>],
    rest: &[Vector3<f64>],
    faces: &[[usize; 3]],
    colouring: &Colouring,
    title: &str,
    views: u8,
) -> Result<()> {
    let (width, views) = if views == 3 {
        (WIDTH_THREE_VIEWS, vec![View::oblique(), View::front(), View::top()])
    } else {
        (WIDTH, vec![View::oblique()])
    };
    let layout = PictureLayout { width, views, title: title.to_string(), colour_bar: colouring.bar.clone() };
    let surface = Surface { deformed, rest: Some(rest), faces, values: &colouring.values };
    let mut picture =
        tetfem_io::draw_surface(&surface, &layout).with_context(|| format!("drawing {}", path.display()))?;
    crate::plot::register_font();
    let (w, h) = (picture.image.width(), picture.image.height());
    {
        let root = BitMapBackend::with_buffer(picture.image.pixels_mut(), (w, h)).into_drawing_area();
        let err = |e: DrawingAreaErrorKind<_>| anyhow!("drawing the text of {}: {e}", path.display());
        for label in &picture.labels {
            let h = match label.align {
                Align::Left => HPos::Left,
                Align::Centre => HPos::Center,
            };
            let style = ("sans-serif", label.size).into_text_style(&root).pos(Pos::new(h, VPos::Center));
            root.draw_text(&label.text, &style, (label.x.round() as i32, label.y.round() as i32)).map_err(err)?;
        }
        root.present().map_err(err)?;
    }
    picture.image.save_png(path)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two tets of volumes 1/6 and 4/6 sharing a face: the shared vertices' value leans to
    /// the large one's, the others keep their own element's.
    #[test]
    fn vertex_average_weights_by_volume() {
        let v = vec![Vector3::zeros(), Vector3::x(), Vector3::y(), Vector3::z(), Vector3::new(0.0, 0.0, -4.0)];
        let (mesh, _) = TetMesh::new(v, vec![[0, 1, 2, 3], [0, 2, 1, 4]]).unwrap();
        let vols = [mesh.tet_volume(0), mesh.tet_volume(1)];
        let avg = vertex_average(&mesh, &[1.0, 10.0]);
        assert_eq!(avg[3], 1.0);
        assert_eq!(avg[4], 10.0);
        let shared = (vols[0] * 1.0 + vols[1] * 10.0) / (vols[0] + vols[1]);
        assert!((avg[0] - shared).abs() < 1e-12 && (avg[0] - 8.2).abs() < 1e-12, "{avg:?} {vols:?}");
    }
}
