//! The scene file: one TOML document describing mesh, selections, materials, fixes,
//! loads, analysis and outputs. Every key is documented here; every table rejects keys it
//! does not know, naming the file, line and column and the keys allowed there.

use crate::validate;
use anyhow::{bail, Context, Result};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

mod analysis;
mod dynamics;
pub use analysis::{AnalysisModel, AnalysisSpec, ControlKind, FormulationKind, SolverKind, AUTO_MULTIGRID_MIN_DOFS};
pub use dynamics::{time_factor, DynamicsSpec, InitialVelocity, IntegratorKind, MassKind};

/// The embedded default scene: the 20×8×8 reference beam, linear and Neo-Hookean.
pub const DEFAULT_SCENE: &str = include_str!("../../../data/scenes/beam.toml");

/// A whole scene.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// Where the mesh comes from.
    pub mesh: MeshSpec,
    /// Named selections of nodes, boundary faces or elements, used by name below.
    #[serde(default)]
    pub selection: BTreeMap<String, SelectionSpec>,
    /// Materials and the elements they apply to.
    pub material: Vec<MaterialSpec>,
    /// Fixed displacement components.
    #[serde(default)]
    pub fix: Vec<FixSpec>,
    /// Applied loads.
    #[serde(default)]
    pub load: Vec<LoadSpec>,
    /// What to solve.
    #[serde(default)]
    pub analysis: AnalysisSpec,
    /// What to write.
    #[serde(default)]
    pub output: OutputSpec,
    /// A motion instead of an equilibrium, when present.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dynamics: Option<DynamicsSpec>,
    /// Named probes: values at a point or over a selection, in `summary.json`.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub probe: BTreeMap<String, ProbeSpec>,
}

/// `[probe.NAME]`: exactly one of `point` and `selection`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProbeSpec {
    /// A point inside the mesh, in metres: displacement and stress there.
    pub point: Option<[f64; 3]>,
    /// A node selection: mean, least and greatest displacement and stress over it.
    pub selection: Option<String>,
}

/// `[mesh]`: exactly one of `box`, `file` or `stl`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeshSpec {
    /// A generated box: `box = { vertices = [20, 8, 8], spacing = 0.025 }`.
    #[serde(rename = "box")]
    pub grid: Option<BoxSpec>,
    /// A mesh file, relative to the scene file: TetGen (`part.1.node` or `part.1.ele`, the
    /// pair is read with `part.1.face` when present) or a voxel file (`.txt`).
    pub file: Option<PathBuf>,
    /// Overrides the format guessed from the file's extension.
    pub format: Option<MeshFormat>,
    /// A surface (STL, relative to the scene file) to mesh, with exactly one of
    /// `voxel_size`, `voxels` or `tetgen`.
    pub stl: Option<PathBuf>,
    /// Mesh the STL by voxels of this size, in metres.
    pub voxel_size: Option<f64>,
    /// Mesh the STL by voxels, this many along its longest side.
    pub voxels: Option<usize>,
    /// Mesh the STL with TetGen, switches as TetGen takes them (`pq1.414a0.1`).
    pub tetgen: Option<String>,
    /// Length unit of the coordinates; they are converted to metres.
    #[serde(default)]
    pub unit: LengthUnit,
    /// Scale factor applied to the coordinates (after the unit).
    #[serde(default = "one")]
    pub scale: f64,
    /// Translation in metres applied after scaling.
    #[serde(default)]
    pub translate: [f64; 3],
    /// Element order: 1 (4-node tets, the default) or 2 (10-node tets with a node on
    /// every edge of the mesh).
    #[serde(default = "one_u8")]
    pub order: u8,
}

fn one_u8() -> u8 {
    1
}

fn one() -> f64 {
    1.0
}

/// `box = { vertices = [nx, ny, nz], spacing = h, split = "conforming" }`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoxSpec {
    /// Grid vertex counts along x, y, z (each at least 2).
    pub vertices: [usize; 3],
    /// Grid spacing, in the mesh unit.
    pub spacing: f64,
    /// Cube split: `conforming` (default), `kuhn` (six tets around the main diagonal) or
    /// `legacy5` (the reference code's, not conforming).
    #[serde(default)]
    pub split: SplitSpec,
}

/// Cube split of a generated box.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SplitSpec {
    /// Conforming five-tet split.
    #[default]
    Conforming,
    /// The reference code's split, the same in every cube.
    Legacy5,
    /// Six tets around each cube's main diagonal (Kuhn's split), conforming.
    Kuhn,
}

/// Mesh file formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MeshFormat {
    /// TetGen `.node`/`.ele` (and `.face`).
    Tetgen,
    /// The reference voxelizer's occupancy file.
    Voxel,
    /// MEDIT `.mesh` (libigl, Gmsh).
    Medit,
    /// Gmsh `.msh` 2.2 or 4.1.
    Gmsh,
    /// VTK XML `.vtu`.
    Vtu,
}

/// Length units.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LengthUnit {
    /// Metres.
    #[default]
    M,
    /// Centimetres.
    Cm,
    /// Millimetres.
    Mm,
}

impl LengthUnit {
    /// Metres per unit.
    pub fn metres(self) -> f64 {
        match self {
            LengthUnit::M => 1.0,
            LengthUnit::Cm => 0.01,
            LengthUnit::Mm => 0.001,
        }
    }
}

/// `[selection.NAME]`: exactly one shape key. Coordinates are in metres after the mesh
/// transform. A selection picks nodes (for fixes and node forces), boundary faces (for
/// tractions, pressure and spread forces: faces whose three nodes are selected) or elements
/// (for materials and gravity: elements whose centroid is inside), as its user needs.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SelectionSpec {
    /// `side = "x_min"`: a face of the bounding box (x_min, x_max, y_min, y_max, z_min, z_max).
    pub side: Option<SideSpec>,
    /// `box = { min = [..], max = [..] }`: an axis-aligned box, boundary included.
    #[serde(rename = "box")]
    pub aabb: Option<BoxRegionSpec>,
    /// `relative_box = { min = [0, 0, 0], max = [0.1, 1, 1] }`: a box in coordinates
    /// relative to the bounding box (0 at its min, 1 at its max).
    pub relative_box: Option<BoxRegionSpec>,
    /// `plane = { point = [..], normal = [..], tolerance = 1e-6 }`: nodes within tolerance
    /// (metres) of a plane.
    pub plane: Option<PlaneSpec>,
    /// `half_space = { point = [..], normal = [..] }`: the side of a plane opposite its normal.
    pub half_space: Option<HalfSpaceSpec>,
    /// `sphere = { center = [..], radius = r }`.
    pub sphere: Option<SphereSpec>,
    /// `nodes = [0, 5, 7]`: node indices (0-based).
    pub nodes: Option<Vec<usize>>,
    /// `nodes_file = "clamp.txt"`: node indices, whitespace separated, `#` comments; relative
    /// to the scene file.
    pub nodes_file: Option<PathBuf>,
    /// `marker = 3`: nodes and boundary faces carrying this TetGen boundary marker.
    pub marker: Option<i64>,
    /// `region = 2`: elements whose first TetGen region attribute equals this.
    pub region: Option<f64>,
    /// `all = true`: everything.
    pub all: Option<bool>,
    /// `face_normal = { direction = [0, 0, 1], angle = 30 }`: the boundary faces whose
    /// outward normal (at rest) is within `angle` degrees of `direction`, with their nodes
    /// and the elements they bound.
    pub face_normal: Option<FaceNormalSpec>,
    /// `all_of = ["a", "b"]`: what every named selection holds (their intersection).
    pub all_of: Option<Vec<String>>,
    /// `any_of = ["a", "b"]`: what any named selection holds (their union).
    pub any_of: Option<Vec<String>>,
    /// `not = "a"`: what the named selection does not hold (its complement).
    pub not: Option<String>,
}

/// Boundary faces facing a direction.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaceNormalSpec {
    /// The direction (any length).
    pub direction: [f64; 3],
    /// Largest angle between it and a face's outward normal, in degrees (0 to 180).
    pub angle: f64,
}

/// A bounding-box side.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[allow(missing_docs)]
pub enum SideSpec {
    XMin,
    XMax,
    YMin,
    YMax,
    ZMin,
    ZMax,
}

/// An axis-aligned box.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoxRegionSpec {
    /// Lowest corner.
    pub min: [f64; 3],
    /// Highest corner.
    pub max: [f64; 3],
}

/// A plane with a tolerance.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlaneSpec {
    /// A point on the plane.
    pub point: [f64; 3],
    /// Its normal (any length).
    pub normal: [f64; 3],
    /// Distance in metres within which a node counts as on the plane.
    #[serde(default = "plane_tolerance")]
    pub tolerance: f64,
}

fn plane_tolerance() -> f64 {
    1e-9
}

/// A half space.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HalfSpaceSpec {
    /// A point on the bounding plane.
    pub point: [f64; 3],
    /// Outward normal: selected nodes have (p − point)·normal ≤ 0.
    pub normal: [f64; 3],
}

/// A ball.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SphereSpec {
    /// Centre.
    pub center: [f64; 3],
    /// Radius in metres.
    pub radius: f64,
}

/// `[[material]]`: a model and its constants. `linear` and `neohookean` take `youngs` and
/// `poisson`; the rubber models take their own constants and exactly one of `bulk` or
/// `poisson` (see docs/scenes.md).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialSpec {
    /// A name for reports (default `material N`).
    pub name: Option<String>,
    /// `linear`, `neohookean`, `mooney_rivlin`, `yeoh` or `ogden`.
    pub model: MaterialModel,
    /// Young's modulus in pascals (`linear`, `neohookean`).
    pub youngs: Option<f64>,
    /// Poisson's ratio, −1 < ν < 0.5 (`linear`, `neohookean`; for the rubber models, the
    /// small-strain ν that sets κ from μ₀, instead of `bulk`).
    pub poisson: Option<f64>,
    /// Bulk modulus κ in pascals (rubber models, instead of `poisson`).
    pub bulk: Option<f64>,
    /// C₁₀ in pascals (`mooney_rivlin`, `yeoh`).
    pub c10: Option<f64>,
    /// C₀₁ in pascals (`mooney_rivlin`).
    pub c01: Option<f64>,
    /// C₂₀ in pascals (`yeoh`, default 0).
    pub c20: Option<f64>,
    /// C₃₀ in pascals (`yeoh`, default 0).
    pub c30: Option<f64>,
    /// The moduli μₚ in pascals (`ogden`, 1 to 6, paired with `alpha`).
    pub mu: Option<Vec<f64>>,
    /// The exponents αₚ, non-zero (`ogden`).
    pub alpha: Option<Vec<f64>>,
    /// Density in kg/m³; needed only where gravity acts.
    pub density: Option<f64>,
    /// The element selection it applies to (default: every element).
    pub elements: Option<String>,
}

/// Constitutive models.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MaterialModel {
    /// Small-strain linear elasticity.
    #[default]
    Linear,
    /// Compressible Neo-Hookean.
    Neohookean,
    /// Mooney–Rivlin rubber: `c10`, `c01`.
    MooneyRivlin,
    /// Yeoh rubber: `c10`, `c20`, `c30`.
    Yeoh,
    /// Ogden rubber: `mu`, `alpha`.
    Ogden,
}

impl MaterialModel {
    /// The name a scene spells it with.
    pub fn key(self) -> &'static str {
        match self {
            MaterialModel::Linear => "linear",
            MaterialModel::Neohookean => "neohookean",
            MaterialModel::MooneyRivlin => "mooney_rivlin",
            MaterialModel::Yeoh => "yeoh",
            MaterialModel::Ogden => "ogden",
        }
    }

    /// Whether this is one of the rubber models that take `bulk` or `poisson`.
    pub fn is_rubber(self) -> bool {
        matches!(self, MaterialModel::MooneyRivlin | MaterialModel::Yeoh | MaterialModel::Ogden)
    }
}

/// A material as built from its keys: the model, and what `check` reports of it.
#[derive(Clone)]
pub struct BuiltMaterial {
    /// The constitutive model.
    pub material: std::sync::Arc<dyn tetfem_material::Material>,
    /// Lamé constants of its linearization at rest (μ = μ₀, λ = κ − 2μ₀/3).
    pub lame: tetfem_material::Lame,
}

impl MaterialSpec {
    /// Builds the model these keys describe. Keys the model does not take are ignored here;
    /// [`validate::problems`] refuses them.
    ///
    /// # Errors
    /// The material crate's reason for constants it refuses, and
    /// [`MaterialError::InvalidParameters`](tetfem_material::MaterialError::InvalidParameters)
    /// naming a required key that is missing.
    pub fn build(&self) -> std::result::Result<BuiltMaterial, tetfem_material::MaterialError> {
        use std::sync::Arc;
        use tetfem_material::{
            Compressibility, Lame, LinearElastic, Material, MaterialError, MooneyRivlin, NeoHookean, Ogden, Yeoh,
        };
        let model = self.model.key();
        let need = |v: Option<f64>, key: &str| {
            v.ok_or_else(|| MaterialError::InvalidParameters { reason: format!("{model} needs `{key}`") })
        };
        let compressibility = || match (self.bulk, self.poisson) {
            (Some(k), None) => Ok(Compressibility::Bulk(k)),
            (None, Some(nu)) => Ok(Compressibility::Poisson(nu)),
            _ => Err(MaterialError::InvalidParameters {
                reason: format!("{model} needs exactly one of `bulk` (Pa) or `poisson`"),
            }),
        };
        let material: Arc<dyn Material> = match self.model {
            MaterialModel::Linear | MaterialModel::Neohookean => {
                let lame = Lame::from_youngs_poisson(need(self.youngs, "youngs")?, need(self.poisson, "poisson")?)?;
                if self.model == MaterialModel::Linear {
                    Arc::new(LinearElastic::new(lame))
                } else {
                    Arc::new(NeoHookean::new(lame))
                }
            }
            MaterialModel::MooneyRivlin => {
                Arc::new(MooneyRivlin::new(need(self.c10, "c10")?, need(self.c01, "c01")?, compressibility()?)?)
            }
            MaterialModel::Yeoh => Arc::new(Yeoh::new(
                need(self.c10, "c10")?,
                self.c20.unwrap_or(0.0),
                self.c30.unwrap_or(0.0),
                compressibility()?,
            )?),
            MaterialModel::Ogden => {
                let empty = Vec::new();
                Arc::new(Ogden::new(
                    self.mu.as_ref().unwrap_or(&empty),
                    self.alpha.as_ref().unwrap_or(&empty),
                    compressibility()?,
                )?)
            }
        };
        let lame = material.linearized().lame();
        Ok(BuiltMaterial { material, lame })
    }
}

/// `[[fix]]`: hold components of the selected nodes.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FixSpec {
    /// The node selection.
    pub selection: String,
    /// Which components: any of `"x"`, `"y"`, `"z"` (default all three).
    #[serde(default = "all_components")]
    pub components: Vec<Component>,
    /// Prescribed displacement `[ux, uy, uz]` in metres for the fixed components
    /// (default zero; entries of components not listed are ignored).
    #[serde(default)]
    pub displacement: [f64; 3],
    /// With `[dynamics]`: the displacement rises linearly to its value over this time, s.
    #[serde(default)]
    pub ramp: Option<f64>,
    /// With `[dynamics]`: the displacement's factor over time, `[[t, factor], ...]`
    /// (piecewise linear, constant outside).
    #[serde(default)]
    pub history: Option<Vec<[f64; 2]>>,
}

fn all_components() -> Vec<Component> {
    vec![Component::X, Component::Y, Component::Z]
}

/// A displacement component.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
#[allow(missing_docs)]
pub enum Component {
    X,
    Y,
    Z,
}

/// `[[load]]`: exactly one of the load keys.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LoadSpec {
    /// The selection it acts on (nodes, faces or elements by load kind; gravity defaults to
    /// every element).
    pub selection: Option<String>,
    /// Force in newtons on each selected node.
    pub node_force: Option<[f64; 3]>,
    /// Total force in newtons, spread over the selected boundary faces by area.
    pub total_force: Option<[f64; 3]>,
    /// Traction in pascals on the selected boundary faces (reference configuration).
    pub traction: Option<[f64; 3]>,
    /// Pressure in pascals along the inward normal of the selected boundary faces; follows
    /// the deformed faces in nonlinear analyses.
    pub pressure: Option<f64>,
    /// Gravitational acceleration in m/s² on the selected elements (needs `density`).
    pub gravity: Option<[f64; 3]>,
    /// With `[dynamics]`: the load rises linearly to its value over this time, s
    /// (overriding `[dynamics] load_ramp`).
    pub ramp: Option<f64>,
    /// With `[dynamics]`: the load's factor over time, `[[t, factor], ...]` (piecewise
    /// linear, constant outside).
    pub history: Option<Vec<[f64; 2]>>,
}

/// A value or a list of values.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum OneOrMany<T> {
    /// One value.
    One(T),
    /// Several values.
    Many(Vec<T>),
}

/// The values a [`OneOrMany`] may hold, in words, for the message when a scene gives
/// something else (serde's untagged enums say only "did not match any variant").
pub trait Choices {
    /// E.g. `"linear" or "nonlinear"`.
    const CHOICES: &'static str;
}

/// A key that takes one of a few strings, refusing anything else with the [`Choices`].
fn one_choice<'de, D: serde::Deserializer<'de>, T: Deserialize<'de> + Choices>(
    deserializer: D,
) -> std::result::Result<T, D::Error> {
    Choice::<T>::deserialize(deserializer).map(|c| c.0)
}

/// An optional [`one_choice`] (with `#[serde(default)]`: absent is `None`).
fn one_choice_opt<'de, D: serde::Deserializer<'de>, T: Deserialize<'de> + Choices>(
    deserializer: D,
) -> std::result::Result<Option<T>, D::Error> {
    Choice::<T>::deserialize(deserializer).map(|c| Some(c.0))
}

/// One of a [`OneOrMany`]'s values, read from a string only, so that anything else gets a
/// message naming the [`Choices`].
struct Choice<T>(T);

impl<'de, T: Deserialize<'de> + Choices> Deserialize<'de> for Choice<T> {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> std::result::Result<Self, D::Error> {
        struct Visit<T>(std::marker::PhantomData<T>);
        impl<'de, T: Deserialize<'de> + Choices> serde::de::Visitor<'de> for Visit<T> {
            type Value = Choice<T>;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(T::CHOICES)
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> std::result::Result<Self::Value, E> {
                use serde::de::IntoDeserializer;
                T::deserialize(v.into_deserializer()).map(Choice)
            }
        }
        deserializer.deserialize_any(Visit(std::marker::PhantomData))
    }
}

impl<'de, T: Deserialize<'de> + Choices> Deserialize<'de> for OneOrMany<T> {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> std::result::Result<Self, D::Error> {
        struct Visit<T>(std::marker::PhantomData<T>);
        impl<'de, T: Deserialize<'de> + Choices> serde::de::Visitor<'de> for Visit<T> {
            type Value = OneOrMany<T>;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                write!(f, "{}, or a list of them", T::CHOICES)
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> std::result::Result<Self::Value, E> {
                Choice::<T>::deserialize(serde::de::value::StrDeserializer::new(v)).map(|c| OneOrMany::One(c.0))
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> std::result::Result<Self::Value, A::Error> {
                let mut items = Vec::new();
                while let Some(Choice(item)) = seq.next_element::<Choice<T>>()? {
                    items.push(item);
                }
                Ok(OneOrMany::Many(items))
            }
        }
        deserializer.deserialize_any(Visit(std::marker::PhantomData))
    }
}

impl<T: Clone> OneOrMany<T> {
    /// All values.
    pub fn to_vec(&self) -> Vec<T> {
        match self {
            OneOrMany::One(v) => vec![v.clone()],
            OneOrMany::Many(v) => v.clone(),
        }
    }
}

/// `[output]`: what to write, each on or off.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    /// Directory, relative to the working directory.
    #[serde(default = "default_out")]
    pub directory: PathBuf,
    /// `result.vtu` for ParaView: displacement, stresses, J, energy density, reactions.
    #[serde(default = "yes")]
    pub vtu: bool,
    /// `surface.stl`: the deformed boundary surface.
    #[serde(default = "yes")]
    pub surface_stl: bool,
    /// Write `surface.stl` as ASCII instead of binary.
    #[serde(default)]
    pub ascii_stl: bool,
    /// `deformed.stl` in the reference code's tet-soup layout.
    #[serde(default)]
    pub course_stl: bool,
    /// `deformed.node` and `mesh.ele` (TetGen).
    #[serde(default)]
    pub tetgen: bool,
    /// `picture.svg` and `picture.png`: the deformed surface, coloured by
    /// `picture_field`, over the rest shape's outline.
    #[serde(default = "yes")]
    pub picture: bool,
    /// What the picture colours the surface by: `displacement` (its magnitude, the
    /// default), `von_mises` (of the recovered nodal stresses), `pressure` (of a mixed
    /// formulation) or `error_indicator` (the recovered stresses' Zienkiewicz–Zhu
    /// indicator); the per-element ones averaged at the vertices, weighted by volume.
    #[serde(default, deserialize_with = "one_choice")]
    pub picture_field: PictureField,
    /// Views in `picture.png`: 1 (oblique, the default) or 3 (oblique, front and top).
    #[serde(default = "one_u8")]
    pub picture_views: u8,
    /// A node selection whose mean displacement the summary reports (`probe`), the
    /// quantity `tetfem study` follows first.
    pub probe: Option<String>,
    /// Recovered nodal stresses (superconvergent patch recovery) in `result.vtu` and the
    /// error estimate they give in `summary.json`.
    #[serde(default = "yes")]
    pub recovered_stress: bool,
}

fn yes() -> bool {
    true
}
fn default_out() -> PathBuf {
    PathBuf::from("out")
}

impl Default for OutputSpec {
    fn default() -> Self {
        OutputSpec {
            directory: default_out(),
            vtu: true,
            surface_stl: true,
            ascii_stl: false,
            course_stl: false,
            tetgen: false,
            picture: true,
            picture_field: PictureField::default(),
            picture_views: 1,
            probe: None,
            recovered_stress: true,
        }
    }
}

/// The `picture_field` key of a scene's `[output]` table.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PictureField {
    /// The displacement's magnitude at the vertices, in metres.
    #[default]
    Displacement,
    /// The von Mises stress of the recovered nodal stresses, in pascals.
    VonMises,
    /// The mixed formulation's pressure (positive in tension, as summary.json gives it), in pascals.
    Pressure,
    /// The Zienkiewicz–Zhu error indicator of the elements, in √J.
    ErrorIndicator,
}

impl PictureField {
    /// The key's value as a scene spells it.
    pub fn key(self) -> &'static str {
        match self {
            PictureField::Displacement => "displacement",
            PictureField::VonMises => "von_mises",
            PictureField::Pressure => "pressure",
            PictureField::ErrorIndicator => "error_indicator",
        }
    }
}

impl Choices for PictureField {
    const CHOICES: &'static str = "\"displacement\", \"von_mises\", \"pressure\" or \"error_indicator\"";
}

impl Scene {
    /// Parses a scene; `origin` names the file in messages.
    ///
    /// # Errors
    /// Syntax errors, unknown keys (with the keys allowed there), wrong types, scenes that
    /// are inconsistent on their face (two shape keys in one selection, no load kind), and
    /// every value [`validate::problems`] refuses, each with its key, value and line.
    pub fn parse(text: &str, origin: &str) -> Result<Scene> {
        let scene: Scene = toml::from_str(text).map_err(|e| anyhow::anyhow!(syntax_message(&e, text, origin)))?;
        validate::shape(&scene).map_err(|e| anyhow::anyhow!("{origin}: {e}"))?;
        let problems = validate::problems(&scene);
        if !problems.is_empty() {
            bail!(validate::located(&problems, origin, Some(text)));
        }
        Ok(scene)
    }

    /// Reads and parses a scene file.
    ///
    /// # Errors
    /// As [`parse`](Self::parse), a missing or unreadable file, and one larger than
    /// [`MAX_SCENE_BYTES`].
    pub fn read(path: &Path) -> Result<Scene> {
        let size = std::fs::metadata(path).with_context(|| format!("reading the scene file {}", path.display()))?.len();
        if size > MAX_SCENE_BYTES {
            anyhow::bail!(
                "the scene file {} is {size} bytes; a scene is at most {MAX_SCENE_BYTES} bytes (meshes and node \
                 lists go in files of their own, named by the scene)",
                path.display()
            );
        }
        let text =
            std::fs::read_to_string(path).with_context(|| format!("reading the scene file {}", path.display()))?;
        Scene::parse(&text, &path.display().to_string())
    }
}

/// The largest scene file read: TOML's parser holds about 100 bytes per token, so a
/// pathological file costs 100 times its size before it is refused.
pub const MAX_SCENE_BYTES: u64 = 1 << 20;

impl SelectionSpec {
    /// The shape keys that are set.
    pub fn shape_keys(&self) -> Vec<&'static str> {
        let mut k = Vec::new();
        let pairs: [(&'static str, bool); 15] = [
            ("side", self.side.is_some()),
            ("box", self.aabb.is_some()),
            ("relative_box", self.relative_box.is_some()),
            ("plane", self.plane.is_some()),
            ("half_space", self.half_space.is_some()),
            ("sphere", self.sphere.is_some()),
            ("nodes", self.nodes.is_some()),
            ("nodes_file", self.nodes_file.is_some()),
            ("marker", self.marker.is_some()),
            ("region", self.region.is_some()),
            ("all", self.all.is_some()),
            ("face_normal", self.face_normal.is_some()),
            ("all_of", self.all_of.is_some()),
            ("any_of", self.any_of.is_some()),
            ("not", self.not.is_some()),
        ];
        for (name, set) in pairs {
            if set {
                k.push(name);
            }
        }
        k
    }
}

impl LoadSpec {
    /// The load kinds that are set.
    pub fn kinds(&self) -> Vec<&'static str> {
        let pairs: [(&'static str, bool); 5] = [
            ("node_force", self.node_force.is_some()),
            ("total_force", self.total_force.is_some()),
            ("traction", self.traction.is_some()),
            ("pressure", self.pressure.is_some()),
            ("gravity", self.gravity.is_some()),
        ];
        pairs.into_iter().filter(|p| p.1).map(|p| p.0).collect()
    }
}

/// A TOML error as `origin line L, column C: [table] key: message`, the key found from the
/// document where it parses (toml's own text names neither the table nor the key).
fn syntax_message(e: &toml::de::Error, text: &str, origin: &str) -> String {
    let Some(span) = e.span() else { return format!("{origin}: {}", e.message()) };
    let line = validate::line_at(text, span.start);
    let line_start = text[..span.start.min(text.len())].rfind('\n').map_or(0, |i| i + 1);
    let column = 1 + text[line_start..span.start.min(text.len())].chars().count();
    let key = toml::de::DeTable::parse(text)
        .ok()
        .map(|doc| validate::key_at(doc.get_ref(), span.start))
        .filter(|p| !p.is_empty())
        .map(|p| format!("{}: ", validate::key_name(&p)))
        .unwrap_or_default();
    format!("{origin} line {line}, column {column}: {key}{}", e.message().trim_end())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `auto` is direct below the threshold and wherever a factorization's eigenvalue
    /// count is needed, multigrid from it; a named solver is kept.
    #[test]
    fn auto_solver_resolves_by_size_and_analysis() {
        let a = AnalysisSpec::default();
        assert_eq!(a.solver, SolverKind::Auto);
        assert_eq!(a.resolved_solver(AUTO_MULTIGRID_MIN_DOFS - 1), SolverKind::Direct);
        assert_eq!(a.resolved_solver(AUTO_MULTIGRID_MIN_DOFS), SolverKind::Multigrid);
        let counting = AnalysisSpec { stability: true, ..AnalysisSpec::default() };
        assert_eq!(counting.resolved_solver(10 * AUTO_MULTIGRID_MIN_DOFS), SolverKind::Direct);
        let path = AnalysisSpec { control: ControlKind::ArcLength, ..AnalysisSpec::default() };
        assert_eq!(path.resolved_solver(10 * AUTO_MULTIGRID_MIN_DOFS), SolverKind::Direct);
        let named = AnalysisSpec { solver: SolverKind::Lu, ..AnalysisSpec::default() };
        assert_eq!(named.resolved_solver(10 * AUTO_MULTIGRID_MIN_DOFS), SolverKind::Lu);
        assert!(matches!(
            a.static_options_for(AUTO_MULTIGRID_MIN_DOFS).solver,
            tetfem_solve::LinearSolver::ConjugateGradient(tetfem_solve::CgOptions {
                preconditioner: tetfem_solve::Preconditioner::Multigrid,
                ..
            })
        ));
    }
}
