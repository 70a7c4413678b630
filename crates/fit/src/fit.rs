//! The least-squares fit and what is reported of it: parameters with their standard
//! errors, correlations and condition number, per-mode errors, single-mode predictions,
//! stability and warnings.

use crate::lm::{self, Problem};
use crate::model::{compressible_stress, incompressible_stress};
use crate::stability::{drucker_stability, Stability, DEFAULT_STABILITY_RANGE};
use crate::{FitError, Mode, Model, ModelKind, TestData, Volume};
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

/// How the residuals of points of different magnitude are weighed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Weighting {
    /// (model − data) / |data|: every point counts by its relative error, so the small
    /// stresses of small strains and of compression are fitted as well as the large
    /// ones. |data| is floored at 1 % of the file's largest stress, so a zero point at
    /// λ = 1 does not dominate.
    #[default]
    Relative,
    /// (model − data) in pascals: the large stresses dominate.
    Absolute,
}

/// Choices of a fit beyond the model and data.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitOptions {
    /// The residual weighting.
    pub weighting: Weighting,
    /// The stretch range of the Drucker stability check, `[min, max]`.
    pub stability_range: [f64; 2],
    /// Whether to fit each supplied mode alone as well and report how it predicts the
    /// others (only when data of two or more modes are given).
    pub single_mode_fits: bool,
}

impl Default for FitOptions {
    fn default() -> Self {
        FitOptions { weighting: Weighting::Relative, stability_range: DEFAULT_STABILITY_RANGE, single_mode_fits: true }
    }
}

/// A fitted constant and how well the data determine it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Parameter {
    /// Its name (see [`ModelKind::parameter_names`]).
    pub name: String,
    /// The fitted value (Pa for moduli; exponents are dimensionless).
    pub value: f64,
    /// Its standard error from the Jacobian at the optimum, s √((JᵀJ)⁻¹ᵢᵢ) with s² the
    /// weighted sum of squares over (points − constants); `None` where the Jacobian is
    /// rank-deficient or there are no more points than constants.
    pub standard_error: Option<f64>,
}

impl Parameter {
    /// The standard error relative to |value|.
    pub fn relative_standard_error(&self) -> Option<f64> {
        self.standard_error.map(|s| s / self.value.abs())
    }
}

/// How the fitted model matches the data of one mode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModeError {
    /// The mode.
    pub mode: Mode,
    /// How many points of this mode there are.
    pub points: usize,
    /// 1 − Σ(model − data)² / Σ(data − mean)², in stress (unweighted).
    pub r_squared: f64,
    /// max |model − data| / |data| (|data| floored at 1 % of the mode's largest stress).
    pub max_relative_error: f64,
    /// The stretch of that worst point.
    pub worst_stretch: f64,
}

/// How a fit to one mode alone predicts another supplied mode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SingleModePrediction {
    /// The mode fitted alone.
    pub fitted_on: Mode,
    /// The errors in each supplied mode (the fitted one included); empty if the fit failed.
    pub errors: Vec<ModeError>,
    /// Why the single-mode fit failed, if it did.
    pub failure: Option<String>,
}

/// What one data file contributed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DataSummary {
    /// The file.
    pub source: String,
    /// Its mode.
    pub mode: Mode,
    /// Its number of points.
    pub points: usize,
    /// Its smallest and largest stretch.
    pub stretch_range: [f64; 2],
}

/// A finished fit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FitReport {
    /// The model and volume behaviour fitted.
    pub model: Model,
    /// The residual weighting used.
    pub weighting: Weighting,
    /// The data files.
    pub data: Vec<DataSummary>,
    /// The fitted constants (Ogden terms sorted by exponent).
    pub parameters: Vec<Parameter>,
    /// Correlations of the constants' estimates, from (JᵀJ)⁻¹; `NaN` where undetermined.
    pub correlation: Vec<Vec<f64>>,
    /// σ_max/σ_min of the Jacobian with its columns scaled to unit length: how nearly
    /// some combination of the constants leaves the fit unchanged (units aside).
    pub condition_number: f64,
    /// √(Σ r² / points) of the weighted residuals at the optimum (a relative error for
    /// relative weighting).
    pub weighted_rms: f64,
    /// Iterations of the best start.
    pub iterations: usize,
    /// How many starting points were tried.
    pub starts: usize,
    /// Whether the best start's iteration met a convergence test.
    pub converged: bool,
    /// The errors per supplied mode.
    pub modes: Vec<ModeError>,
    /// Fits to each mode alone and their predictions of the others.
    pub single_mode: Vec<SingleModePrediction>,
    /// Drucker stability of the fitted model.
    pub stability: Stability,
    /// What the user should know: poorly determined constants, mispredicted modes,
    /// instability.
    pub warnings: Vec<String>,
}

impl FitReport {
    /// The fitted constants as a parameter vector (for [`Model::nominal_stress`]).
    pub fn values(&self) -> Vec<f64> {
        self.parameters.iter().map(|p| p.value).collect()
    }

    /// The fitted model's nominal stress in `mode` at `stretch`.
    ///
    /// # Errors
    /// As [`Model::nominal_stress`].
    pub fn nominal_stress(&self, mode: Mode, stretch: f64) -> Result<f64, FitError> {
        self.model.nominal_stress(&self.values(), mode, stretch)
    }
}

/// |r| above which two constants are reported as inseparable.
pub const CORRELATION_WARNING: f64 = 0.99;
/// Relative standard error above which a constant is reported as poorly determined.
pub const RELATIVE_ERROR_WARNING: f64 = 0.5;
/// Maximum relative error in another mode above which a single-mode fit is reported as
/// mispredicting it.
pub const MISPREDICTION_WARNING: f64 = 0.10;

/// Fits `model` to the data of every file together.
///
/// Linear least squares on the incompressible closed forms gives the starting constants
/// (exact for Neo-Hookean, Mooney–Rivlin and Yeoh, whose stresses are linear in them;
/// for Ogden, the moduli for each of several sets of starting exponents), then
/// Levenberg–Marquardt refines all constants on the model's own response; the best start
/// is kept.
///
/// # Errors
/// [`FitError::InvalidInput`] for no data, fewer points than constants, a Poisson ratio
/// outside (−1, 0.5) or a bad stability range; [`FitError::NoConvergence`] if no start
/// gives an admissible fit.
pub fn fit(data: &[TestData], model: Model, options: &FitOptions) -> Result<FitReport, FitError> {
    let best = fit_constants(data, model, options.weighting)?;
    let p = best.params.clone();
    let kind = model.kind;
    let names = kind.parameter_names();
    let points: usize = data.iter().map(|d| d.points.len()).sum();

    // Statistics from the column-scaled Jacobian, whose singular values are unit-free.
    let jac = &best.outcome.jacobian;
    let colnorm: Vec<f64> = (0..p.len()).map(|k| jac.column(k).norm()).collect();
    let mut js = jac.clone();
    for (k, c) in colnorm.iter().enumerate() {
        js.column_mut(k).scale_mut(if *c > 0.0 { c.recip() } else { 1.0 });
    }
    let svd = js.svd(false, true);
    let sv = &svd.singular_values;
    let (smax, smin) = (sv.max(), sv.min());
    let condition_number = if smin > 0.0 { smax / smin } else { f64::INFINITY };
    let determined = smin > 1e-13 * smax && colnorm.iter().all(|&c| c > 0.0);
    let ssr = best.outcome.residuals.norm_squared();
    let dof = points.saturating_sub(p.len());
    let k = p.len();
    let mut inv = DMatrix::from_element(k, k, f64::NAN);
    if determined {
        let vt = svd.v_t.as_ref().expect("v_t");
        inv = DMatrix::from_fn(k, k, |i, j| {
            (0..k).map(|m| vt[(m, i)] * vt[(m, j)] / (sv[m] * sv[m])).sum::<f64>() / (colnorm[i] * colnorm[j])
        });
    }
    let s2 = if dof > 0 { ssr / dof as f64 } else { f64::NAN };
    let parameters: Vec<Parameter> = (0..k)
        .map(|i| {
            let se = (s2 * inv[(i, i)]).sqrt();
            Parameter { name: names[i].clone(), value: p[i], standard_error: se.is_finite().then_some(se) }
        })
        .collect();
    let correlation: Vec<Vec<f64>> =
        (0..k).map(|i| (0..k).map(|j| inv[(i, j)] / (inv[(i, i)] * inv[(j, j)]).sqrt()).collect()).collect();

    let supplied = supplied_modes(data);
    let mut warnings = Vec::new();
    let modes: Vec<ModeError> = supplied
        .iter()
        .filter_map(|&m| match mode_error(model, &p, data, m) {
            Ok(e) => Some(e),
            Err(e) => {
                warnings.push(format!("the fitted model cannot be evaluated in {m}: {e}"));
                None
            }
        })
        .collect();

    let mut single_mode = Vec::new();
    if options.single_mode_fits && supplied.len() > 1 {
        for &m in &supplied {
            let only: Vec<TestData> = data.iter().filter(|d| d.mode == m).cloned().collect();
            let prediction = match fit_constants(&only, model, options.weighting) {
                Ok(single) => {
                    let errors: Vec<ModeError> =
                        supplied.iter().filter_map(|&o| mode_error(model, &single.params, data, o).ok()).collect();
                    SingleModePrediction { fitted_on: m, errors, failure: None }
                }
                Err(e) => SingleModePrediction { fitted_on: m, errors: Vec::new(), failure: Some(e.to_string()) },
            };
            single_mode.push(prediction);
        }
    }

    let stability = drucker_stability(kind, &p, options.stability_range)?;

    if !best.outcome.converged {
        warnings.push(format!(
            "the iteration stopped at its limit ({} iterations) before converging",
            best.outcome.iterations
        ));
    }
    if dof == 0 {
        warnings
            .push(format!("{points} points for {k} constants: no degrees of freedom are left to estimate the errors"));
    } else if !determined {
        warnings.push(format!(
            "the data do not determine the constants (the Jacobian is rank-deficient, condition number {condition_number:.3e}): \
             some combination of them leaves the fit unchanged"
        ));
    }
    for i in 0..k {
        for j in i + 1..k {
            let r = correlation[i][j];
            if r.abs() > CORRELATION_WARNING {
                warnings.push(format!(
                    "{} and {} are correlated (r = {r:.4}): the data hardly tell them apart",
                    names[i], names[j]
                ));
            }
        }
    }
    for prm in &parameters {
        if let Some(rse) = prm.relative_standard_error() {
            if rse > RELATIVE_ERROR_WARNING {
                warnings.push(format!(
                    "{} = {:.4e} ± {:.2e} (relative standard error {:.0} %): poorly determined",
                    prm.name,
                    prm.value,
                    prm.standard_error.unwrap_or(f64::NAN),
                    100.0 * rse
                ));
            }
        }
    }
    if supplied.len() == 1 {
        let others: Vec<&str> = Mode::ALL.iter().filter(|m| !supplied.contains(m)).map(|m| m.key()).collect();
        warnings.push(format!(
            "only {} data: the {} response is untested, and constants that fit one mode can predict others badly",
            supplied[0],
            others.join(" and ")
        ));
    }
    for single in &single_mode {
        for e in &single.errors {
            if e.mode != single.fitted_on && e.max_relative_error > MISPREDICTION_WARNING {
                let by = if e.max_relative_error > 10.0 {
                    "more than 1000 %".to_string()
                } else {
                    format!("up to {:.1} %", 100.0 * e.max_relative_error)
                };
                warnings.push(format!(
                    "fitted to {} alone, {kind} mispredicts {} by {by} (at λ = {:.3}): fit all modes together",
                    single.fitted_on, e.mode, e.worst_stretch
                ));
            }
        }
    }
    for m in &stability.modes {
        for (side, at) in [("tension", m.first_unstable_tension), ("compression", m.first_unstable_compression)] {
            if let Some(l) = at {
                warnings.push(format!(
                    "Drucker unstable in {} {side} from λ = {l:.4} (checked {}–{}): do not use the fit there",
                    m.mode, stability.range[0], stability.range[1]
                ));
            }
        }
    }

    let summaries = data
        .iter()
        .map(|d| DataSummary {
            source: d.source.clone(),
            mode: d.mode,
            points: d.points.len(),
            stretch_range: d
                .points
                .iter()
                .fold([f64::INFINITY, f64::NEG_INFINITY], |[a, b], q| [a.min(q.stretch), b.max(q.stretch)]),
        })
        .collect();
    Ok(FitReport {
        model,
        weighting: options.weighting,
        data: summaries,
        parameters,
        correlation,
        condition_number,
        weighted_rms: (ssr / points as f64).sqrt(),
        iterations: best.outcome.iterations,
        starts: best.starts,
        converged: best.outcome.converged,
        modes,
        single_mode,
        stability,
        warnings,
    })
}

/// The modes present in `data`, in [`Mode::ALL`] order.
fn supplied_modes(data: &[TestData]) -> Vec<Mode> {
    Mode::ALL.into_iter().filter(|m| data.iter().any(|d| d.mode == *m)).collect()
}

/// The errors of constants `p` against every point of mode `mode` in `data`.
fn mode_error(model: Model, p: &[f64], data: &[TestData], mode: Mode) -> Result<ModeError, FitError> {
    let pts: Vec<_> = data.iter().filter(|d| d.mode == mode).flat_map(|d| d.points.iter().copied()).collect();
    let floor = 0.01 * pts.iter().map(|q| q.stress.abs()).fold(0.0, f64::max);
    let mean = pts.iter().map(|q| q.stress).sum::<f64>() / pts.len() as f64;
    let (mut ss_res, mut ss_tot, mut worst, mut at) = (0.0, 0.0, 0.0, f64::NAN);
    for q in &pts {
        let f = model.nominal_stress(p, mode, q.stretch)?;
        ss_res += (f - q.stress).powi(2);
        ss_tot += (q.stress - mean).powi(2);
        let rel = (f - q.stress).abs() / q.stress.abs().max(floor).max(f64::MIN_POSITIVE);
        if rel > worst || at.is_nan() {
            worst = rel;
            at = q.stretch;
        }
    }
    Ok(ModeError {
        mode,
        points: pts.len(),
        r_squared: 1.0 - ss_res / ss_tot,
        max_relative_error: worst,
        worst_stretch: at,
    })
}

/// The best of several starts.
struct Best {
    params: Vec<f64>,
    outcome: lm::Outcome,
    starts: usize,
}

/// One weighted point: mode, stretch, measured stress, weight.
type WeightedPoint = (Mode, f64, f64, f64);

/// The weighted residuals of a model against the points.
struct Residuals {
    model: Model,
    points: Vec<WeightedPoint>,
}

impl Problem for Residuals {
    fn evaluate(&self, p: &[f64], jacobian: bool) -> Result<(DVector<f64>, Option<DMatrix<f64>>), FitError> {
        let kind = self.model.kind;
        let material = self.model.material(p)?;
        let n = self.points.len();
        let k = p.len();
        let mut r = DVector::zeros(n);
        let mut jac = jacobian.then(|| DMatrix::zeros(n, k));
        match self.model.volume {
            Volume::Incompressible => {
                let mut g = vec![0.0; k];
                for (i, &(mode, l, y, w)) in self.points.iter().enumerate() {
                    let f = incompressible_stress(kind, p, mode, l, Some(&mut g));
                    r[i] = w * (f - y);
                    if let Some(j) = jac.as_mut() {
                        for (c, gc) in g.iter().enumerate() {
                            j[(i, c)] = w * gc;
                        }
                    }
                }
            }
            Volume::Poisson(_) => {
                for (i, &(mode, l, y, w)) in self.points.iter().enumerate() {
                    r[i] = w * (compressible_stress(material.as_ref(), mode, l)?.0 - y);
                }
                if let Some(j) = jac.as_mut() {
                    // Central differences of the root-found response: its error, of order
                    // h² ≈ 1e-12 relative, is far below any data's.
                    let mu0 = kind.initial_shear_modulus(p).abs();
                    for c in 0..k {
                        let typical = if kind.is_modulus(c) { mu0 } else { 1.0 };
                        let h = 1e-6 * p[c].abs().max(typical);
                        let (mut pp, mut pm) = (p.to_vec(), p.to_vec());
                        pp[c] += h;
                        pm[c] -= h;
                        let (mp, mm) = (self.model.material(&pp)?, self.model.material(&pm)?);
                        for (i, &(mode, l, _, w)) in self.points.iter().enumerate() {
                            let fp = compressible_stress(mp.as_ref(), mode, l)?.0;
                            let fm = compressible_stress(mm.as_ref(), mode, l)?.0;
                            j[(i, c)] = w * (fp - fm) / (pp[c] - pm[c]);
                        }
                    }
                }
            }
        }
        Ok((r, jac))
    }
}

/// Starting exponents for the Ogden fits: spread over the signs and magnitudes fits of
/// rubber data end up with (a small one for the initial slope, a large one for the
/// upturn, a negative one for compression and biaxial response).
const OGDEN2_STARTS: [[f64; 2]; 6] = [[2.0, -2.0], [1.3, 5.0], [3.0, -1.0], [0.7, 3.5], [1.5, 8.0], [-1.0, 4.0]];
const OGDEN3_STARTS: [[f64; 3]; 6] =
    [[1.3, 5.0, -2.0], [2.0, 4.0, -2.0], [0.5, 3.0, 8.0], [1.0, -1.0, 6.0], [2.5, 6.0, -0.5], [1.5, 9.0, -3.0]];

/// The weighted points of `data`.
fn weighted_points(data: &[TestData], weighting: Weighting) -> Vec<WeightedPoint> {
    let overall = data.iter().flat_map(|d| d.points.iter()).map(|q| q.stress.abs()).fold(0.0, f64::max);
    let mut out = Vec::new();
    for d in data {
        let floor = 0.01 * d.points.iter().map(|q| q.stress.abs()).fold(0.0, f64::max);
        for q in &d.points {
            let scale = match weighting {
                Weighting::Relative => q.stress.abs().max(floor),
                Weighting::Absolute => overall,
            };
            out.push((d.mode, q.stretch, q.stress, scale.max(f64::MIN_POSITIVE).recip()));
        }
    }
    out
}

/// The moduli minimizing the weighted incompressible residuals with exponents `alpha`
/// (none for the invariant models, where every constant is a modulus).
fn linear_start(kind: ModelKind, points: &[WeightedPoint], alpha: &[f64]) -> Vec<f64> {
    let n_lin = kind.parameter_count() - alpha.len();
    let mut probe: Vec<f64> = vec![1.0; n_lin];
    probe.extend_from_slice(alpha);
    let mut g = vec![0.0; probe.len()];
    let mut a = DMatrix::zeros(points.len(), n_lin);
    let mut b = DVector::zeros(points.len());
    for (i, &(mode, l, y, w)) in points.iter().enumerate() {
        incompressible_stress(kind, &probe, mode, l, Some(&mut g));
        for c in 0..n_lin {
            a[(i, c)] = w * g[c];
        }
        b[i] = w * y;
    }
    let x = a.svd(true, true).solve(&b, 1e-13).unwrap_or_else(|_| DVector::zeros(n_lin));
    let mut p: Vec<f64> = x.iter().copied().collect();
    p.extend_from_slice(alpha);
    p
}

/// Runs the starts and keeps the fit with the least weighted sum of squares.
fn fit_constants(data: &[TestData], model: Model, weighting: Weighting) -> Result<Best, FitError> {
    let kind = model.kind;
    if data.is_empty() {
        return Err(FitError::InvalidInput("no data files given".into()));
    }
    if let Volume::Poisson(nu) = model.volume {
        if !(nu.is_finite() && nu > -1.0 && nu < 0.5) {
            return Err(FitError::InvalidInput(format!("Poisson's ratio {nu}: it must satisfy -1 < nu < 0.5")));
        }
    }
    for d in data {
        if let Some(q) = d.points.iter().find(|q| !(q.stretch.is_finite() && q.stretch > 0.0 && q.stress.is_finite())) {
            return Err(FitError::InvalidInput(format!(
                "{}: the point (stretch {}, stress {}) is not a positive finite stretch with a finite stress",
                d.source, q.stretch, q.stress
            )));
        }
        if d.points.iter().all(|q| q.stress == 0.0) {
            return Err(FitError::InvalidInput(format!("{}: every stress is zero; there is nothing to fit", d.source)));
        }
    }
    let points = weighted_points(data, weighting);
    let k = kind.parameter_count();
    if points.len() < k {
        return Err(FitError::InvalidInput(format!(
            "{} points cannot determine the {k} constants of {kind}",
            points.len()
        )));
    }
    let problem = Residuals { model, points };
    // The Neo-Hookean fit's μ gives a fallback start every model accepts.
    let mu = linear_start(ModelKind::Neohookean, &problem.points, &[])[0].abs().max(f64::MIN_POSITIVE);
    let mut starts: Vec<Vec<f64>> = Vec::new();
    match kind.ogden_terms() {
        0 => {
            starts.push(linear_start(kind, &problem.points, &[]));
            starts.push(match kind {
                ModelKind::Neohookean => vec![mu],
                ModelKind::MooneyRivlin => vec![0.5 * mu, 0.0],
                _ => vec![0.5 * mu, 0.0, 0.0],
            });
        }
        n => {
            let sets: Vec<Vec<f64>> = if n == 2 {
                OGDEN2_STARTS.iter().map(|a| a.to_vec()).collect()
            } else {
                OGDEN3_STARTS.iter().map(|a| a.to_vec()).collect()
            };
            for alpha in sets {
                starts.push(linear_start(kind, &problem.points, &alpha));
                let mut even = vec![mu / n as f64; n];
                even.extend_from_slice(&alpha);
                starts.push(even);
            }
        }
    }
    let mut searched = 0;
    if kind.ogden_terms() > 0 && model.volume != Volume::Incompressible {
        // A compressible response costs a root find per point and evaluation: search the
        // starts on the closed forms, and refine only the two best on the model itself
        // (a nearly incompressible rubber's optimum lies close to the incompressible one).
        let closed =
            Residuals { model: Model { kind, volume: Volume::Incompressible }, points: problem.points.clone() };
        let mut ranked: Vec<(f64, Vec<f64>)> = starts
            .iter()
            .filter(|s| closed.evaluate(s, false).is_ok())
            .filter_map(|s| lm::minimize(&closed, s).ok())
            .map(|o| (o.residuals.norm_squared(), o.params))
            .collect();
        ranked.sort_by(|a, b| a.0.total_cmp(&b.0));
        searched = ranked.len();
        let mut refined: Vec<Vec<f64>> = ranked.into_iter().take(2).map(|r| r.1).collect();
        // The raw starts stay as a fallback if the closed-form optima are refused.
        refined.extend(starts.into_iter().take(2));
        starts = refined;
    }
    let mut best: Option<(f64, Vec<f64>, lm::Outcome)> = None;
    let mut tried = 0;
    let mut last_error = None;
    for s in starts {
        if problem.evaluate(&s, false).is_err() {
            continue;
        }
        tried += 1;
        match lm::minimize(&problem, &s) {
            Ok(out) => {
                let ssr = out.residuals.norm_squared();
                if best.as_ref().is_none_or(|b| ssr < b.0) {
                    best = Some((ssr, out.params.clone(), out));
                }
            }
            Err(e) => last_error = Some(e),
        }
    }
    let Some((_, mut params, mut outcome)) = best else {
        return Err(FitError::NoConvergence(match last_error {
            Some(e) => format!("no start gave an admissible {kind} fit: {e}"),
            None => format!("no admissible starting constants for {kind}"),
        }));
    };
    let n = kind.ogden_terms();
    if n > 0 {
        // Ogden's terms commute: list them by exponent so that reports are comparable.
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by(|&a, &b| params[n + a].total_cmp(&params[n + b]));
        let perm: Vec<usize> = order.iter().copied().chain(order.iter().map(|&i| n + i)).collect();
        params = perm.iter().map(|&i| params[i]).collect();
        let jac = &outcome.jacobian;
        outcome.jacobian = DMatrix::from_fn(jac.nrows(), jac.ncols(), |r, c| jac[(r, perm[c])]);
    }
    Ok(Best { params, outcome, starts: tried.max(searched) })
}
