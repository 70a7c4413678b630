//! Every check of a scene's values that needs no mesh, in one place: `tetfem check`, `run`
//! and `study` reach it through [`Scene::parse`], `tetfem beam` and `study`'s own flags call
//! [`problems`] on the scene they build, so no command accepts what another refuses.
//!
//! A refused value is an [`Invalid`]: the key with its table path, the value given and what
//! is allowed. [`located`] adds the scene file and, from the TOML document's spans, the line.

mod locate;
mod materials;

pub use locate::{key_at, line_at, located};
use materials::material_spec;

use crate::scene::{AnalysisModel, LoadSpec, Scene, SelectionSpec};
use std::fmt;
use std::path::Path;

/// Lengths in metres outside this range (grid spacings, voxel sizes, extents) make element
/// volumes (length³) and stiffness products under- or overflow double precision.
pub const LENGTH_RANGE_M: (f64, f64) = (1e-100, 1e100);

/// Elastic moduli in pascals outside this range make the squared stresses, residuals and
/// energies that the solvers compare under- or overflow double precision: Newton then sees
/// a zero residual where there is none, or an infinite one.
pub const MODULUS_RANGE_PA: (f64, f64) = (1e-30, 1e30);

/// One step of a key's path from the root of the scene document.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Step {
    /// A key of a table.
    Key(String),
    /// An entry of an array (of tables, or of values), 0-based.
    Index(usize),
}

/// A value of a scene that tetfem refuses.
#[derive(Debug, Clone, PartialEq)]
pub struct Invalid {
    /// The key's path from the document root: `analysis` › `rtol`, `material` › 0 › `youngs`.
    pub path: Vec<Step>,
    /// The value as given (TOML spelling: `nan`, `[0, 0, 1]`, `""`).
    pub value: String,
    /// What is allowed, and why.
    pub allowed: String,
}

impl Invalid {
    fn new(path: &[Step], value: impl Into<String>, allowed: impl Into<String>) -> Self {
        Invalid { path: path.to_vec(), value: value.into(), allowed: allowed.into() }
    }

    /// The key as a person reads it: `[analysis] rtol`, `[[material]] number 2 youngs`,
    /// `[mesh] box.spacing`, `[selection.left] sphere.radius`.
    pub fn key(&self) -> String {
        key_name(&self.path)
    }
}

impl fmt::Display for Invalid {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} = {}: {}", self.key(), self.value, self.allowed)
    }
}

/// A key path as a person reads it (see [`Invalid::key`]).
pub fn key_name(path: &[Step]) -> String {
    let name = |s: &Step| match s {
        Step::Key(k) => k.clone(),
        Step::Index(i) => format!("number {}", i + 1),
    };
    let (table, rest) = match path {
        [Step::Key(t), Step::Index(i), rest @ ..] => (format!("[[{t}]] number {}", i + 1), rest),
        [Step::Key(t), Step::Key(name), rest @ ..] if t == "selection" || t == "probe" => {
            (format!("[{t}.{name}]"), rest)
        }
        [Step::Key(t), rest @ ..] => (format!("[{t}]"), rest),
        _ => return "the scene".into(),
    };
    if rest.is_empty() {
        return table;
    }
    let mut key = String::new();
    for s in rest {
        match s {
            Step::Key(_) if !key.is_empty() => key.push('.'),
            Step::Index(_) => key.push(' '),
            Step::Key(_) => {}
        }
        key.push_str(&name(s));
    }
    format!("{table} {key}")
}

/// A number as TOML spells it, short: `nan`, `-inf`, `1e-300`, `0.025`.
pub fn num(x: f64) -> String {
    if x.is_nan() {
        "nan".into()
    } else if x.is_infinite() {
        if x > 0.0 { "inf" } else { "-inf" }.into()
    } else if x == 0.0 || (1e-5..1e16).contains(&x.abs()) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

fn vec3(v: &[f64; 3]) -> String {
    format!("[{}, {}, {}]", num(v[0]), num(v[1]), num(v[2]))
}

fn list(v: &[f64]) -> String {
    format!("[{}]", v.iter().map(|x| num(*x)).collect::<Vec<_>>().join(", "))
}

fn quoted(s: &str) -> String {
    format!("{s:?}")
}

fn path(steps: &[&str]) -> Vec<Step> {
    steps.iter().map(|s| Step::Key(s.to_string())).collect()
}

fn at(prefix: &[Step], key: &str) -> Vec<Step> {
    let mut p = prefix.to_vec();
    p.push(Step::Key(key.into()));
    p
}

/// The values of `scene` that tetfem refuses, in document order, each naming its key.
pub fn problems(scene: &Scene) -> Vec<Invalid> {
    let mut out = Vec::new();
    mesh(scene, &mut out);
    for (name, s) in &scene.selection {
        selection(&[Step::Key("selection".into()), Step::Key(name.clone())], s, &mut out);
    }
    let defined = |p: &[Step], name: &str, out: &mut Vec<Invalid>| {
        if !scene.selection.contains_key(name) {
            let known: Vec<String> = scene.selection.keys().map(|k| quoted(k)).collect();
            let known = if known.is_empty() { "none".to_string() } else { known.join(", ") };
            out.push(Invalid::new(
                p,
                quoted(name),
                format!("is not defined: must name a [selection.NAME] table of the scene (defined: {known})"),
            ));
        }
    };
    for (name, s) in &scene.selection {
        let p = [Step::Key("selection".into()), Step::Key(name.clone())];
        for (key, names) in [("all_of", &s.all_of), ("any_of", &s.any_of)] {
            let Some(names) = names else { continue };
            if names.is_empty() {
                out.push(Invalid::new(&at(&p, key), "[]", "names no selection: list one or more [selection.NAME]s"));
            }
            for (i, n) in names.iter().enumerate() {
                let mut q = at(&p, key);
                q.push(Step::Index(i));
                defined(&q, n, &mut out);
            }
        }
        if let Some(n) = &s.not {
            defined(&at(&p, "not"), n, &mut out);
        }
        if let Some(cycle) = selection_cycle(scene, name) {
            out.push(Invalid::new(
                &p,
                quoted(name),
                format!("refers back to itself through {}: a combined selection must be built from others", cycle),
            ));
        }
    }
    for (name, probe) in &scene.probe {
        let p = [Step::Key("probe".into()), Step::Key(name.clone())];
        if let Some(point) = &probe.point {
            if point.iter().any(|x| !x.is_finite()) {
                out.push(Invalid::new(&at(&p, "point"), vec3(point), "must be three finite numbers, in metres"));
            }
        }
        if let Some(s) = &probe.selection {
            defined(&at(&p, "selection"), s, &mut out);
        }
    }
    for (i, m) in scene.material.iter().enumerate() {
        let p = [Step::Key("material".into()), Step::Index(i)];
        material_spec(&p, m, &mut out);
        if let Some(s) = &m.elements {
            defined(&at(&p, "elements"), s, &mut out);
        }
    }
    for (i, f) in scene.fix.iter().enumerate() {
        let p = [Step::Key("fix".into()), Step::Index(i)];
        defined(&at(&p, "selection"), &f.selection, &mut out);
        if f.components.is_empty() {
            out.push(Invalid::new(
                &at(&p, "components"),
                "[]",
                "holds nothing: list one or more of \"x\", \"y\", \"z\" (or leave the key out to hold all three)",
            ));
        }
        if f.displacement.iter().any(|d| !d.is_finite()) {
            out.push(Invalid::new(
                &at(&p, "displacement"),
                vec3(&f.displacement),
                "must be three finite numbers, in metres",
            ));
        } else if scene.analysis.control == crate::scene::ControlKind::ArcLength
            && f.displacement.iter().any(|&d| d != 0.0)
        {
            out.push(Invalid::new(
                &at(&p, "displacement"),
                vec3(&f.displacement),
                "cannot be prescribed with control = \"arc_length\", which follows force loads: load the part \
                 by a force, or prescribe the motion under load control (control = \"load\")",
            ));
        }
    }
    for (i, l) in scene.load.iter().enumerate() {
        let p = [Step::Key("load".into()), Step::Index(i)];
        if let Some(s) = &l.selection {
            defined(&at(&p, "selection"), s, &mut out);
        }
        load(&p, l, &mut out);
    }
    analysis(scene, &mut out);
    dynamics(scene, &mut out);
    time_functions(scene, &mut out);
    let o = &scene.output;
    if o.directory.as_os_str().is_empty() {
        out.push(Invalid::new(
            &path(&["output", "directory"]),
            "\"\"",
            "must name a folder (relative to the working directory); write \".\" for the working directory itself",
        ));
    }
    if let Some(probe) = &o.probe {
        defined(&path(&["output", "probe"]), probe, &mut out);
    }
    picture(scene, &mut out);
    out
}

/// `[output] picture_field` needs what it shows to be computed; `picture_views` is 1 or 3.
fn picture(scene: &Scene, out: &mut Vec<Invalid>) {
    use crate::scene::{FormulationKind, PictureField};
    let o = &scene.output;
    if !matches!(o.picture_views, 1 | 3) {
        out.push(Invalid::new(
            &path(&["output", "picture_views"]),
            o.picture_views.to_string(),
            "must be 1 (an oblique view) or 3 (oblique, front and top)",
        ));
    }
    let field = o.picture_field;
    let p = path(&["output", "picture_field"]);
    let value = quoted(field.key());
    if field != PictureField::Displacement && scene.dynamics.is_some() {
        out.push(Invalid::new(
            &p,
            value,
            "must be \"displacement\" for a motion ([dynamics]): its pictures show the displacement of the final state",
        ));
    } else if matches!(field, PictureField::VonMises | PictureField::ErrorIndicator) && !o.recovered_stress {
        out.push(Invalid::new(
            &p,
            value,
            "needs the recovered stresses: set [output] recovered_stress = true (the default), or picture the \
             \"displacement\"",
        ));
    } else if field == PictureField::Pressure && scene.analysis.formulation == FormulationKind::Displacement {
        out.push(Invalid::new(
            &p,
            value,
            "needs a pressure of the elements' own: [analysis] formulation = \"mixed\", \"linear_pressure\" or \
             \"continuous_pressure\" (displacement elements have no pressure unknown; their mean stress is in \
             result.vtu)",
        ));
    }
}

fn mesh(scene: &Scene, out: &mut Vec<Invalid>) {
    let m = &scene.mesh;
    let (lo, hi) = LENGTH_RANGE_M;
    if !(m.scale.is_finite() && m.scale > 0.0 && m.scale.is_normal()) {
        out.push(Invalid::new(
            &path(&["mesh", "scale"]),
            num(m.scale),
            "must be a positive, finite number (the factor the coordinates are multiplied by)",
        ));
        return;
    }
    if m.translate.iter().any(|t| !t.is_finite()) {
        out.push(Invalid::new(
            &path(&["mesh", "translate"]),
            vec3(&m.translate),
            "must be three finite numbers, in metres",
        ));
    } else if let Some(t) = m.translate.iter().find(|t| t.abs() > hi) {
        out.push(Invalid::new(
            &path(&["mesh", "translate"]),
            vec3(&m.translate),
            format!(
                "moves the mesh {} m away: coordinates beyond {} m make volumes overflow double precision",
                num(t.abs()),
                num(hi)
            ),
        ));
    }
    let metres = m.unit.metres() * m.scale;
    if let Some(grid) = &m.grid {
        if let Some(&n) = grid.vertices.iter().find(|&&n| n < 2) {
            out.push(Invalid::new(
                &path(&["mesh", "box", "vertices"]),
                format!("{:?}", grid.vertices),
                format!("has a count of {n}: each count must be at least 2 (vertices along x, y and z)"),
            ));
        }
        let h = grid.spacing;
        let p = path(&["mesh", "box", "spacing"]);
        if !(h.is_finite() && h > 0.0) {
            out.push(Invalid::new(&p, num(h), "must be a positive, finite length (in the mesh unit)"));
        } else {
            let h_m = h * metres;
            let cells = grid.vertices.iter().max().map_or(0, |n| n.saturating_sub(1)) as f64;
            let extent = h_m * cells;
            if !(lo..=hi).contains(&h_m) || extent > hi {
                out.push(Invalid::new(
                    &p,
                    num(h),
                    format!(
                        "gives cells of {} m (after `unit` and `scale`) and a box {} m long: spacings and \
                         extents must lie between {} and {} m, where the cells' volumes (spacing³ = {} m³) \
                         neither under- nor overflow double precision",
                        num(h_m),
                        num(extent),
                        num(lo),
                        num(hi),
                        num(h_m * h_m * h_m)
                    ),
                ));
            }
        }
    }
    if let Some(size) = m.voxel_size {
        let p = path(&["mesh", "voxel_size"]);
        if !(size.is_finite() && size > 0.0) {
            out.push(Invalid::new(&p, num(size), "must be a positive, finite length in metres"));
        } else if !(lo..=hi).contains(&size) {
            out.push(Invalid::new(
                &p,
                num(size),
                format!(
                    "must lie between {} and {} m: outside, the voxels' volumes under- or overflow double precision",
                    num(lo),
                    num(hi)
                ),
            ));
        }
    }
    if m.voxels == Some(0) {
        out.push(Invalid::new(
            &path(&["mesh", "voxels"]),
            "0",
            "must be at least 1 (voxels along the surface's longest side)",
        ));
    }
}

/// The chain of names by which selection `start` (through `all_of`, `any_of`, `not`)
/// reaches itself, if it does.
fn selection_cycle(scene: &Scene, start: &str) -> Option<String> {
    fn refs(s: &SelectionSpec) -> Vec<&String> {
        s.all_of.iter().chain(&s.any_of).flatten().chain(&s.not).collect()
    }
    // Depth-first from start; a path that comes back to start is the cycle.
    let mut stack: Vec<(String, Vec<String>)> = vec![(start.to_string(), vec![start.to_string()])];
    let mut seen = std::collections::BTreeSet::new();
    while let Some((name, path)) = stack.pop() {
        let Some(s) = scene.selection.get(&name) else { continue };
        for next in refs(s) {
            if next == start {
                let mut path = path.clone();
                path.push(next.clone());
                return Some(path.iter().map(|n| quoted(n)).collect::<Vec<_>>().join(" → "));
            }
            if seen.insert(next.clone()) {
                let mut path = path.clone();
                path.push(next.clone());
                stack.push((next.clone(), path));
            }
        }
    }
    None
}

fn selection(p: &[Step], s: &SelectionSpec, out: &mut Vec<Invalid>) {
    if let Some(f) = &s.face_normal {
        let key = at(p, "face_normal.direction");
        if f.direction.iter().any(|x| !x.is_finite()) || f.direction.iter().all(|&x| x == 0.0) {
            out.push(Invalid::new(&key, vec3(&f.direction), "must be three finite numbers, not all zero"));
        }
        if !(f.angle.is_finite() && (0.0..=180.0).contains(&f.angle)) {
            out.push(Invalid::new(&at(p, "face_normal.angle"), num(f.angle), "must be an angle from 0 to 180 degrees"));
        }
    }
    let finite3 = |key: &str, v: &[f64; 3], out: &mut Vec<Invalid>| {
        if v.iter().any(|x| !x.is_finite()) {
            out.push(Invalid::new(&at(p, key), vec3(v), "must be three finite numbers, in metres"));
        }
    };
    if let Some(b) = &s.aabb {
        finite3("box.min", &b.min, out);
        finite3("box.max", &b.max, out);
    }
    if let Some(b) = &s.relative_box {
        finite3("relative_box.min", &b.min, out);
        finite3("relative_box.max", &b.max, out);
    }
    if let Some(pl) = &s.plane {
        finite3("plane.point", &pl.point, out);
        finite3("plane.normal", &pl.normal, out);
        if !(pl.tolerance.is_finite() && pl.tolerance >= 0.0) {
            out.push(Invalid::new(
                &at(p, "plane.tolerance"),
                num(pl.tolerance),
                "must be a finite distance of at least 0, in metres",
            ));
        }
    }
    if let Some(h) = &s.half_space {
        finite3("half_space.point", &h.point, out);
        finite3("half_space.normal", &h.normal, out);
    }
    if let Some(sp) = &s.sphere {
        finite3("sphere.center", &sp.center, out);
        if !(sp.radius.is_finite() && sp.radius >= 0.0) {
            out.push(Invalid::new(
                &at(p, "sphere.radius"),
                num(sp.radius),
                "must be a finite radius of at least 0, in metres",
            ));
        }
    }
    if let Some(r) = s.region {
        if !r.is_finite() {
            out.push(Invalid::new(&at(p, "region"), num(r), "must be a finite region attribute"));
        }
    }
    if s.all == Some(false) {
        out.push(Invalid::new(&at(p, "all"), "false", "selects nothing: write `all = true`, or remove the selection"));
    }
    if s.nodes_file.as_ref().is_some_and(|f| f.as_os_str().is_empty()) {
        out.push(Invalid::new(&at(p, "nodes_file"), "\"\"", "must name a file of node indices"));
    }
}

fn load(p: &[Step], l: &LoadSpec, out: &mut Vec<Invalid>) {
    let vectors =
        [("node_force", l.node_force, "N"), ("total_force", l.total_force, "N"), ("traction", l.traction, "Pa")];
    for (key, v, unit) in vectors {
        if let Some(v) = v.filter(|v| v.iter().any(|x| !x.is_finite())) {
            out.push(Invalid::new(&at(p, key), vec3(&v), format!("must be three finite numbers, in {unit}")));
        }
    }
    if let Some(g) = l.gravity.filter(|v| v.iter().any(|x| !x.is_finite())) {
        out.push(Invalid::new(&at(p, "gravity"), vec3(&g), "must be three finite numbers, in m/s²"));
    }
    if let Some(pr) = l.pressure.filter(|x| !x.is_finite()) {
        out.push(Invalid::new(&at(p, "pressure"), num(pr), "must be a finite pressure in pascals"));
    }
}

fn dynamics(scene: &Scene, out: &mut Vec<Invalid>) {
    let Some(d) = &scene.dynamics else { return };
    let p = |k: &str| path(&["dynamics", k]);
    if !(d.dt > 0.0 && d.dt.is_finite()) {
        out.push(Invalid::new(&p("dt"), num(d.dt), "must be a positive time step in seconds"));
    }
    if !(d.duration > 0.0 && d.duration.is_finite()) {
        out.push(Invalid::new(&p("duration"), num(d.duration), "must be a positive time in seconds"));
    } else if d.dt > 0.0 && d.duration / d.dt > 1e7 {
        out.push(Invalid::new(
            &p("duration"),
            num(d.duration),
            format!("is {:.3e} steps of dt = {}: at most 1e7", d.duration / d.dt, num(d.dt)),
        ));
    }
    if d.output_every == 0 {
        out.push(Invalid::new(&p("output_every"), "0", "must be at least 1 (write every that many steps)"));
    }
    if let Some(t) = d.load_ramp {
        if !(t > 0.0 && t.is_finite()) {
            out.push(Invalid::new(&p("load_ramp"), num(t), "must be a positive time in seconds"));
        }
    }
    if let Some(r) = d.rayleigh {
        if r.iter().any(|c| !(c.is_finite() && *c >= 0.0)) {
            out.push(Invalid::new(&p("rayleigh"), list(&r), "must be [α, β], both finite and non-negative (1/s, s)"));
        }
    }
    match &d.initial_velocity {
        Some(crate::scene::InitialVelocity::Uniform(v)) if v.iter().any(|c| !c.is_finite()) => {
            out.push(Invalid::new(&p("initial_velocity"), vec3(v), "must be finite, m/s"));
        }
        Some(crate::scene::InitialVelocity::PerSelection(list)) => {
            for (i, e) in list.iter().enumerate() {
                if e.velocity.iter().any(|c| !c.is_finite()) {
                    out.push(Invalid::new(
                        &[p("initial_velocity"), vec![Step::Index(i), Step::Key("velocity".into())]].concat(),
                        vec3(&e.velocity),
                        "velocity must be finite, m/s",
                    ));
                }
            }
        }
        _ => {}
    }
    if d.checkpoint_every == Some(0) {
        out.push(Invalid::new(&p("checkpoint_every"), "0", "must be at least 1 (save every that many steps)"));
    }
    if d.integrator == crate::scene::IntegratorKind::CentralDifference
        && d.mass == Some(crate::scene::MassKind::Consistent)
    {
        out.push(Invalid::new(
            &p("mass"),
            "\"consistent\"",
            "central differences need mass = \"lumped\" (a consistent mass would need a solve per step: take an \
             implicit integrator for it)",
        ));
    }
    let varies = d.load_ramp.is_some() || scene.load.iter().any(|l| l.ramp.is_some() || l.history.is_some());
    if varies
        && scene.analysis.formulation == crate::scene::FormulationKind::LinearPressure
        && scene.load.iter().any(|l| l.gravity.is_some())
    {
        out.push(Invalid::new(
            &p("load_ramp"),
            "a load varying in time",
            "gravity on `linear_pressure` elements is applied in full inside them (their bubbles): it cannot vary in \
             time yet; take formulation = \"mixed\" or a constant gravity",
        ));
    }
}

/// A `ramp` or `history` of a load or fix: only with `[dynamics]`, one of them, a positive
/// ramp, and a history of finite points in increasing time.
fn time_function(
    scene: &Scene,
    prefix: &[Step],
    ramp: Option<f64>,
    history: Option<&[[f64; 2]]>,
    out: &mut Vec<Invalid>,
) {
    if ramp.is_none() && history.is_none() {
        return;
    }
    if scene.dynamics.is_none() {
        let (key, value) = match (ramp, history) {
            (Some(r), _) => ("ramp", num(r)),
            (None, h) => ("history", format!("{:?}", h.unwrap_or_default())),
        };
        out.push(Invalid::new(
            &at(prefix, key),
            value,
            "varies a load in time, which only a motion has: add [dynamics] (a static scene takes its loads in \
             `load_steps`)",
        ));
        return;
    }
    if ramp.is_some() && history.is_some() {
        out.push(Invalid::new(&at(prefix, "ramp"), "with history", "give one of `ramp` and `history`"));
    }
    if let Some(r) = ramp.filter(|r| !(*r > 0.0 && r.is_finite())) {
        out.push(Invalid::new(&at(prefix, "ramp"), num(r), "must be a positive time in seconds"));
    }
    if let Some(h) = history {
        let finite = h.iter().all(|p| p[0].is_finite() && p[1].is_finite());
        let increasing = h.windows(2).all(|w| w[1][0] > w[0][0]);
        if h.is_empty() || !finite || !increasing {
            out.push(Invalid::new(
                &at(prefix, "history"),
                format!("{h:?}"),
                "must be [[time, factor], ...]: at least one point, finite, times increasing",
            ));
        }
    }
}

/// The time functions of every load and fix.
fn time_functions(scene: &Scene, out: &mut Vec<Invalid>) {
    for (i, l) in scene.load.iter().enumerate() {
        time_function(scene, &[Step::Key("load".into()), Step::Index(i)], l.ramp, l.history.as_deref(), out);
    }
    for (i, f) in scene.fix.iter().enumerate() {
        time_function(scene, &[Step::Key("fix".into()), Step::Index(i)], f.ramp, f.history.as_deref(), out);
    }
}

fn analysis(scene: &Scene, out: &mut Vec<Invalid>) {
    let a = &scene.analysis;
    let p = |k: &str| path(&["analysis", k]);
    let models = a.model.to_vec();
    if models.is_empty() {
        out.push(Invalid::new(&p("model"), "[]", "must name \"linear\", \"nonlinear\" or both"));
    } else if models.len() == 2 && models[0] == models[1] {
        out.push(Invalid::new(
            &p("model"),
            format!("{:?}", models.iter().map(|m| format!("{m:?}").to_lowercase()).collect::<Vec<_>>()),
            "names the same analysis twice: both would write to the same folder",
        ));
    } else if models.len() > 2 {
        out.push(Invalid::new(
            &p("model"),
            format!("{} entries", models.len()),
            "must name \"linear\", \"nonlinear\" or both, each once",
        ));
    }
    if !a.formulation.to_assembly().on_linear_tets() && scene.mesh.order == 1 {
        out.push(Invalid::new(
            &p("formulation"),
            format!("\"{}\"", a.formulation.to_assembly().name()),
            "needs 10-node tets ([mesh] order = 2); \"mixed\" is the locking-free choice for 4-node tets",
        ));
    }
    let nonlinear = models.contains(&AnalysisModel::Nonlinear);
    if a.load_steps == 0 {
        out.push(Invalid::new(
            &p("load_steps"),
            "0",
            "must be at least 1 (the load is applied in this many equal increments)",
        ));
    }
    if !(a.min_load_increment.is_finite() && a.min_load_increment > 0.0 && a.min_load_increment <= 1.0) {
        out.push(Invalid::new(
            &p("min_load_increment"),
            num(a.min_load_increment),
            "must lie in (0, 1], e.g. 1e-4: the smallest fraction of the load a failed step may be cut back to",
        ));
    }
    if let Some(inc) = a.arc_length_initial_increment {
        if !(inc.is_finite() && inc > 0.0 && inc <= 1.0) {
            out.push(Invalid::new(
                &p("arc_length_initial_increment"),
                num(inc),
                "must lie in (0, 1], e.g. 0.05: the load factor increment of the first arc-length step",
            ));
        }
    }
    if a.arc_length_max_steps == 0 {
        out.push(Invalid::new(
            &p("arc_length_max_steps"),
            "0",
            "must be at least 1 (converged points of the arc-length path)",
        ));
    }
    if a.control == crate::scene::ControlKind::ArcLength {
        if !nonlinear {
            out.push(Invalid::new(
                &p("control"),
                "\"arc_length\"",
                "needs model = \"nonlinear\": a linear analysis has no path to follow",
            ));
        }
        if !matches!(a.solver, crate::scene::SolverKind::Direct | crate::scene::SolverKind::Auto) {
            out.push(Invalid::new(
                &p("control"),
                "\"arc_length\"",
                "needs solver = \"direct\": past a limit point the tangent is indefinite, which conjugate \
                 gradients cannot solve (the direct solver factors it by LDLᵀ)",
            ));
        }
    }
    if a.stability && !matches!(a.solver, crate::scene::SolverKind::Direct | crate::scene::SolverKind::Auto) {
        out.push(Invalid::new(
            &p("stability"),
            "true",
            "needs solver = \"direct\": the negative eigenvalues are counted by an LDLᵀ factorization",
        ));
    }
    if !(a.rtol.is_finite() && a.rtol > 0.0 && a.rtol < 1.0) {
        out.push(Invalid::new(
            &p("rtol"),
            num(a.rtol),
            "must lie strictly between 0 and 1, e.g. 1e-9: a solve has converged when the residual is below \
             rtol times the load",
        ));
    }
    if a.max_iterations == 0 {
        out.push(Invalid::new(
            &p("max_iterations"),
            "0",
            if nonlinear {
                "must be at least 1: with 0 Newton iterations no nonlinear analysis can converge"
            } else {
                "must be at least 1 (Newton iterations allowed per load step)"
            },
        ));
    }
    if !(a.cg_rtol.is_finite() && a.cg_rtol > 0.0 && a.cg_rtol < 1.0) {
        out.push(Invalid::new(
            &p("cg_rtol"),
            num(a.cg_rtol),
            "must lie between 0 and 1 (e.g. 1e-10): the relative residual each conjugate-gradient solve reaches",
        ));
    }
    if a.cg_max_iterations == 0 {
        out.push(Invalid::new(
            &p("cg_max_iterations"),
            "0",
            "must be at least 1 (conjugate-gradient iterations allowed per linear solve)",
        ));
    }
}

/// The shape rules of a scene (which keys go together), for [`Scene::parse`]: one mesh
/// source, one meshing method for an STL, one shape per selection, one kind per load.
///
/// # Errors
/// The first rule broken, in words, naming the table.
pub fn shape(scene: &Scene) -> Result<(), String> {
    let m = &scene.mesh;
    let sources = [m.grid.is_some(), m.file.is_some(), m.stl.is_some()].iter().filter(|&&b| b).count();
    if sources != 1 {
        return Err("[mesh] needs exactly one of `box = { vertices = [..], spacing = .. }`, `file = \"..\"` \
                    or `stl = \"..\"`"
            .into());
    }
    let methods = [m.voxel_size.is_some(), m.voxels.is_some(), m.tetgen.is_some()].iter().filter(|&&b| b).count();
    if m.stl.is_some() && methods != 1 {
        return Err("[mesh] `stl` needs exactly one of `voxel_size`, `voxels` or `tetgen`".into());
    }
    if !(1..=2).contains(&m.order) {
        return Err(format!("[mesh] order = {}: must be 1 (4-node tets) or 2 (10-node tets)", m.order));
    }
    if m.stl.is_none() && methods > 0 {
        return Err("[mesh] `voxel_size`, `voxels` and `tetgen` mesh an `stl` surface; there is none".into());
    }
    for (name, s) in &scene.selection {
        let keys = s.shape_keys();
        if keys.len() != 1 {
            return Err(format!(
                "[selection.{name}] needs exactly one shape key (side, box, relative_box, plane, half_space, \
                 sphere, nodes, nodes_file, marker, region, all, face_normal, all_of, any_of, not), found {}",
                if keys.is_empty() { "none".to_string() } else { keys.join(", ") }
            ));
        }
    }
    if scene.material.is_empty() {
        return Err("the scene has no [[material]]".into());
    }
    for (name, p) in &scene.probe {
        if p.point.is_some() == p.selection.is_some() {
            return Err(format!(
                "[probe.{name}] needs exactly one of `point` (a point inside the mesh) and `selection` (a node \
                 selection), found {}",
                if p.point.is_some() { "both" } else { "neither" }
            ));
        }
    }
    for (i, l) in scene.load.iter().enumerate() {
        let kinds = l.kinds();
        if kinds.len() != 1 {
            return Err(format!(
                "[[load]] number {} needs exactly one of node_force, total_force, traction, pressure, gravity, \
                 found {}",
                i + 1,
                if kinds.is_empty() { "none".to_string() } else { kinds.join(", ") }
            ));
        }
        if l.selection.is_none() && l.gravity.is_none() {
            return Err(format!("[[load]] number {} ({}) needs a `selection`", i + 1, kinds[0]));
        }
    }
    Ok(())
}

/// Checks that tetfem can write its results into `dir` (creating it where missing) before
/// any computing, by creating and removing a probe file in `dir` or its nearest existing
/// parent: nothing is left behind, and no folder is created. `key` names where `dir` came
/// from (`[output] directory`, `--out`).
///
/// # Errors
/// An empty path, a part of the path that is a file, or a folder tetfem may not write in.
pub fn output_dir_writable(dir: &Path, key: &str) -> anyhow::Result<()> {
    // A flag is followed by its value, a scene key by `= value`.
    let given = if key.starts_with("--") {
        format!("{key} \"{}\"", dir.display())
    } else {
        format!("{key} = \"{}\"", dir.display())
    };
    if dir.as_os_str().is_empty() {
        anyhow::bail!(
            "{given}: must name a folder (relative to the working directory); write \".\" for the working \
             directory itself"
        );
    }
    let mut existing = dir;
    while std::fs::symlink_metadata(existing).is_err() {
        match existing.parent() {
            Some(p) if !p.as_os_str().is_empty() => existing = p,
            _ => {
                existing = Path::new(".");
                break;
            }
        }
    }
    let meta =
        std::fs::metadata(existing).map_err(|e| anyhow::anyhow!("{given}: cannot use {}: {e}", existing.display()))?;
    if !meta.is_dir() {
        anyhow::bail!(
            "{given}: {} is a file, not a folder; allowed: a folder tetfem can create and write in",
            existing.display()
        );
    }
    let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.subsec_nanos());
    let probe = existing.join(format!(".tetfem-write-test-{}-{nanos}", std::process::id()));
    match std::fs::OpenOptions::new().write(true).create_new(true).open(&probe) {
        Ok(file) => {
            drop(file);
            std::fs::remove_file(&probe)
                .map_err(|e| anyhow::anyhow!("removing the write test {}: {e}", probe.display()))?;
            Ok(())
        }
        Err(e) => anyhow::bail!(
            "{given}: tetfem cannot write in {} ({e}); allowed: a folder tetfem can create and write in",
            if existing == dir { "it".to_string() } else { existing.display().to_string() }
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::materials::material;
    use super::*;

    const BASE: &str = "[mesh]\nbox = { vertices = [4, 2, 2], spacing = 0.1 }\n[selection.left]\nside = \"x_min\"\n\
                        [[material]]\nmodel = \"linear\"\nyoungs = 1e6\npoisson = 0.3\n[[fix]]\nselection = \"left\"\n";

    fn scene(text: &str) -> Scene {
        toml::from_str(text).unwrap()
    }

    #[test]
    fn every_shipped_scene_passes() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/scenes");
        let mut seen = 0;
        let files = |d: &Path| std::fs::read_dir(d).unwrap().map(|e| e.unwrap().path()).collect::<Vec<_>>();
        for path in files(&dir).into_iter().chain(files(&dir.join("verify"))) {
            if path.extension().is_some_and(|e| e == "toml") {
                let text = std::fs::read_to_string(&path).unwrap();
                let s = scene(&text);
                assert_eq!(shape(&s), Ok(()), "{}", path.display());
                assert_eq!(problems(&s), vec![], "{}", path.display());
                seen += 1;
            }
        }
        assert!(seen >= 10, "only {seen} scenes in {}", dir.display());
        assert_eq!(problems(&scene(BASE)), vec![]);
    }

    #[test]
    fn keys_are_named_with_their_tables() {
        let k = |steps: &[Step]| key_name(steps);
        let key = |s: &str| Step::Key(s.into());
        assert_eq!(k(&[key("analysis"), key("rtol")]), "[analysis] rtol");
        assert_eq!(k(&[key("material"), Step::Index(1), key("youngs")]), "[[material]] number 2 youngs");
        assert_eq!(k(&[key("mesh"), key("box"), key("spacing")]), "[mesh] box.spacing");
        assert_eq!(k(&[key("selection"), key("left"), key("sphere.radius")]), "[selection.left] sphere.radius");
        assert_eq!(k(&[key("analysis"), key("model"), Step::Index(1)]), "[analysis] model number 2");
        assert_eq!(k(&[key("fix"), Step::Index(0)]), "[[fix]] number 1");
        assert_eq!(k(&[]), "the scene");
    }

    #[test]
    fn problems_name_key_value_and_line() {
        let text = BASE.replace("spacing = 0.1", "spacing = 1e300").replace("youngs = 1e6", "youngs = nan")
            + "[[fix]]\nselection = \"left\"\ncomponents = []\n[analysis]\nrtol = 0\n";
        let found = problems(&scene(&text));
        let keys: Vec<(String, &str)> = found.iter().map(|p| (p.key(), p.value.as_str())).collect();
        assert_eq!(
            keys,
            [
                ("[mesh] box.spacing".to_string(), "1e300"),
                ("[[material]] number 1 youngs".to_string(), "nan"),
                ("[[fix]] number 2 components".to_string(), "[]"),
                ("[analysis] rtol".to_string(), "0"),
            ]
        );
        let message = located(&found, "s.toml", Some(&text));
        let lines: Vec<&str> = message.lines().collect();
        assert_eq!(lines[0], "s.toml: 4 values are not allowed:");
        assert!(lines[1].starts_with("  line 2: [mesh] box.spacing = 1e300: "), "{message}");
        assert!(lines[2].starts_with("  line 7: [[material]] number 1 youngs = nan: "), "{message}");
        assert!(lines[3].starts_with("  line 13: [[fix]] number 2 components = []: "), "{message}");
        assert!(lines[4].starts_with("  line 15: [analysis] rtol = 0: must lie strictly between 0 and 1"), "{message}");
        // Without the text (a scene built by `tetfem beam`), no line.
        assert_eq!(located(&found[3..], "beam", None), format!("beam: {}", found[3]));
    }

    /// A picture field that the run does not compute is refused at its key, with what
    /// would compute it; one that it does is accepted.
    #[test]
    fn picture_fields_need_what_they_show() {
        let refused = |extra: &str| -> Vec<String> {
            problems(&scene(&format!("{BASE}{extra}"))).iter().map(|p| format!("{}: {}", p.key(), p.allowed)).collect()
        };
        let pressure = refused("[output]\npicture_field = \"pressure\"\n");
        assert!(
            pressure.len() == 1 && pressure[0].starts_with("[output] picture_field: needs a pressure"),
            "{pressure:?}"
        );
        assert!(refused("[analysis]\nformulation = \"mixed\"\n[output]\npicture_field = \"pressure\"\n").is_empty());
        let stress = refused("[output]\npicture_field = \"von_mises\"\nrecovered_stress = false\n");
        assert!(stress.len() == 1 && stress[0].contains("recovered_stress = true"), "{stress:?}");
        assert!(refused("[output]\npicture_field = \"error_indicator\"\npicture_views = 3\n").is_empty());
        let views = refused("[output]\npicture_views = 2\n");
        assert!(views.len() == 1 && views[0].starts_with("[output] picture_views: must be 1"), "{views:?}");
        let text = format!("{BASE}[output]\npicture_field = \"wrong\"\n");
        let e = toml::from_str::<Scene>(&text).unwrap_err().to_string();
        assert!(e.contains("wrong") && e.contains("von_mises") && e.contains("error_indicator"), "{e}");
    }

    #[test]
    fn a_repeated_model_is_found_at_its_key() {
        let text = format!("{BASE}[analysis]\nmodel = [\"nonlinear\", \"nonlinear\"]\n");
        let found = problems(&scene(&text));
        assert_eq!(found.len(), 1, "{found:?}");
        assert_eq!(located(&found, "s", Some(&text)).split(": ").next(), Some("s line 12"));
    }

    #[test]
    fn lame_constants_and_moduli_have_a_range() {
        let material = |e: f64, nu: f64| {
            let mut out = Vec::new();
            material(&[Step::Key("material".into()), Step::Index(0)], e, nu, None, &mut out);
            out.into_iter().map(|p| p.key()).collect::<Vec<_>>()
        };
        assert!(material(1e-30, 0.3).is_empty() && material(1e30 / 2.0, 0.0).is_empty());
        assert_eq!(material(1e-31, 0.3), ["[[material]] number 1 youngs"]);
        assert_eq!(material(2e30, 0.3), ["[[material]] number 1 youngs"]);
        // E is fine, but ν this close to 0.5 (or −1) makes λ (or μ) overflow the range.
        assert_eq!(material(1e20, 0.4999999999999), ["[[material]] number 1 poisson"]);
        assert_eq!(material(1e29, -0.99), ["[[material]] number 1 poisson"]);
        assert!(material(1e6, 0.4999999999999).is_empty());
    }

    #[test]
    fn folder_test_creates_nothing() {
        let root = std::env::temp_dir().join(format!("tetfem-validate-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        std::fs::create_dir_all(&root).unwrap();
        let listing = || std::fs::read_dir(&root).unwrap().map(|e| e.unwrap().file_name()).collect::<Vec<_>>();
        output_dir_writable(&root.join("a/b/c"), "[output] directory").unwrap();
        output_dir_writable(&root, "--out").unwrap();
        assert!(listing().is_empty(), "{:?}", listing());
        std::fs::write(root.join("file"), "x").unwrap();
        let err = output_dir_writable(&root.join("file/out"), "--out").unwrap_err().to_string();
        assert!(err.contains("--out \"") && err.contains("file is a file, not a folder"), "{err}");
        let err = output_dir_writable(Path::new(""), "[output] directory").unwrap_err().to_string();
        assert!(err.starts_with("[output] directory = \"\": must name a folder"), "{err}");
        assert_eq!(listing(), ["file"]);
        std::fs::remove_dir_all(&root).unwrap();
    }
}
