//! A small Levenberg–Marquardt least-squares solver.
//!
//! Written here rather than taken from the `levenberg-marquardt` crate because that crate
//! (0.15) builds on nalgebra 0.34 while the workspace is on 0.35 (a second nalgebra, and
//! its types would not mix), and because a fit needs what it does not offer directly: a
//! trial point whose constants the model refuses (μ₀ ≤ 0) is a rejected step, not an
//! error. Each step is solved through the SVD of the column-scaled Jacobian, never the
//! normal equations, so that an ill-conditioned Ogden fit (condition numbers of 1e6 and
//! more) loses no digits to squaring.

use crate::FitError;
use nalgebra::{DMatrix, DVector};

/// How a minimization ended.
#[derive(Debug, Clone)]
pub(crate) struct Outcome {
    /// The parameters at the end.
    pub params: Vec<f64>,
    /// The residuals there.
    pub residuals: DVector<f64>,
    /// The Jacobian there.
    pub jacobian: DMatrix<f64>,
    /// Iterations taken (Jacobian evaluations).
    pub iterations: usize,
    /// Whether a convergence test was met (rather than the iteration limit).
    pub converged: bool,
}

/// Residuals r(p), and their Jacobian ∂r/∂p when asked for.
pub(crate) trait Problem {
    /// r(p), and J(p) if `jacobian`; an error for parameters the model refuses.
    fn evaluate(&self, p: &[f64], jacobian: bool) -> Result<(DVector<f64>, Option<DMatrix<f64>>), FitError>;
}

/// The iteration limit.
const MAX_ITERATIONS: usize = 400;

/// Minimizes ½|r(p)|² from `p0` (which the model must accept).
///
/// Marquardt's scaling: the step solves min |J δ + r|² + λ |D δ|² with D the largest
/// column norms of J seen so far (Moré 1978), which makes the iteration independent of the
/// parameters' units (pascals beside dimensionless exponents). λ falls by Nielsen's rule
/// after a good step and grows fourfold after a rejected one. The iteration stops when a
/// step changes the scaled parameters by less than 1e-13 relative, when the sum of squares
/// falls by less than 1e-15 relative, or when no step reduces it even at large λ (the
/// gradient is zero to rounding).
pub(crate) fn minimize(problem: &impl Problem, p0: &[f64]) -> Result<Outcome, FitError> {
    let (mut r, j) = problem.evaluate(p0, true)?;
    let mut jac = j.expect("asked for the Jacobian");
    let n = p0.len();
    let mut p = p0.to_vec();
    let mut d = vec![0.0f64; n];
    let mut lambda = 1e-3;
    let mut ssr = r.norm_squared();
    let mut iterations = 0;
    let mut converged = false;
    while iterations < MAX_ITERATIONS {
        iterations += 1;
        for (k, dk) in d.iter_mut().enumerate() {
            *dk = dk.max(jac.column(k).norm());
        }
        if ssr == 0.0 || d.iter().all(|&v| v == 0.0) {
            converged = true;
            break;
        }
        let scale: Vec<f64> = d.iter().map(|&v| if v > 0.0 { v } else { 1.0 }).collect();
        let mut js = jac.clone();
        for (k, s) in scale.iter().enumerate() {
            js.column_mut(k).scale_mut(s.recip());
        }
        let svd = js.clone().svd(true, true);
        let (u, vt) = (svd.u.as_ref().expect("u"), svd.v_t.as_ref().expect("v_t"));
        let utr = u.transpose() * &r;
        let scaled_p: f64 = p.iter().zip(&scale).map(|(v, s)| (v * s).powi(2)).sum::<f64>().sqrt();
        let mut accepted = false;
        let mut stop = false;
        for _ in 0..60 {
            let mut ds = DVector::zeros(n);
            for (i, &sigma) in svd.singular_values.iter().enumerate() {
                let f = sigma / (sigma * sigma + lambda);
                ds -= vt.row(i).transpose() * (f * utr[i]);
            }
            let step_norm = ds.norm();
            if step_norm <= 1e-13 * (scaled_p + 1e-13) {
                stop = true;
                break;
            }
            let trial: Vec<f64> = p.iter().zip(ds.iter().zip(&scale)).map(|(v, (s, c))| v + s / c).collect();
            let trial_r = match problem.evaluate(&trial, false) {
                Ok((tr, _)) if tr.iter().all(|v| v.is_finite()) => tr,
                // Constants the model refuses, or no traction-free state: too long a step.
                _ => {
                    lambda *= 4.0;
                    continue;
                }
            };
            let trial_ssr = trial_r.norm_squared();
            if trial_ssr < ssr {
                let predicted = ssr - (&js * &ds + &r).norm_squared();
                let rho = if predicted > 0.0 { (ssr - trial_ssr) / predicted } else { 0.0 };
                lambda *= (1.0 - (2.0 * rho - 1.0).powi(3)).max(1.0 / 3.0);
                let small_gain = ssr - trial_ssr <= 1e-15 * ssr;
                p = trial;
                let (nr, nj) = problem.evaluate(&p, true)?;
                r = nr;
                jac = nj.expect("asked for the Jacobian");
                ssr = trial_ssr;
                accepted = true;
                stop = small_gain;
                break;
            }
            lambda *= 4.0;
            if lambda > 1e20 {
                stop = true;
                break;
            }
        }
        if stop || !accepted {
            converged = true;
            break;
        }
    }
    Ok(Outcome { params: p, residuals: r, jacobian: jac, iterations, converged })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// y = a exp(b x) with a in the millions and b of order 1: the scaling must cope.
    struct Exponential {
        x: Vec<f64>,
        y: Vec<f64>,
    }

    impl Problem for Exponential {
        fn evaluate(&self, p: &[f64], jacobian: bool) -> Result<(DVector<f64>, Option<DMatrix<f64>>), FitError> {
            if p[0] <= 0.0 {
                return Err(FitError::InvalidParameters("a must be positive".into()));
            }
            let r = DVector::from_iterator(
                self.x.len(),
                self.x.iter().zip(&self.y).map(|(x, y)| p[0] * (p[1] * x).exp() - y),
            );
            let j = jacobian.then(|| {
                DMatrix::from_fn(self.x.len(), 2, |i, k| {
                    let e = (p[1] * self.x[i]).exp();
                    if k == 0 {
                        e
                    } else {
                        p[0] * self.x[i] * e
                    }
                })
            });
            Ok((r, j))
        }
    }

    #[test]
    fn recovers_exact_parameters_across_scales() {
        let x: Vec<f64> = (0..12).map(|i| 0.25 * i as f64).collect();
        let y = x.iter().map(|x| 3.2e6 * (0.7 * x).exp()).collect();
        let out = minimize(&Exponential { x, y }, &[1e6, 0.1]).unwrap();
        assert!(out.converged);
        assert!((out.params[0] / 3.2e6 - 1.0).abs() < 1e-12, "{:?}", out.params);
        assert!((out.params[1] / 0.7 - 1.0).abs() < 1e-12, "{:?}", out.params);
    }
}
