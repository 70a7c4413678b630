#![doc = include_str!("../README.md")]
#![deny(missing_docs)]

/// Order of convergence theory predicts for displacement quantities under uniform
/// refinement: h² with 4-node (P1, `element_order` 1) tets, h³ with 10-node (P2) ones.
pub fn expected_displacement_order(element_order: u8) -> f64 {
    if element_order == 2 {
        3.0
    } else {
        2.0
    }
}

/// How far the error estimate of a sequence can be trusted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Trust {
    /// Fewer than three levels: only the difference to the finest level.
    TooFewLevels,
    /// The last two differences change sign (or vanish): the sequence is not yet in the
    /// asymptotic range and Richardson extrapolation does not apply.
    Oscillating,
    /// The differences grow: the finest levels do not converge.
    Diverging,
    /// Richardson with the observed order, which lies within a factor 2 of the expected one.
    Asymptotic,
    /// The observed order is far from the expected one, so the expected order is used
    /// instead; a guess until another level confirms it.
    OrderOutOfRange,
}

impl Trust {
    /// The verdict in words, for a reader of the study's report, with the `observed` and
    /// `expected` orders it was made from.
    pub fn describe(&self, observed: Option<f64>, expected: f64) -> String {
        let p = observed.map(|p| format!("{p:.2}")).unwrap_or_else(|| "-".into());
        match self {
            Trust::TooFewLevels => "error estimates need at least 3 levels (run with --levels 3 or more)".into(),
            Trust::Oscillating => "the last two changes of the QoI have opposite signs: not yet in the asymptotic \
                                   range, so there is no Richardson estimate; the error vs the finest level is a \
                                   lower bound only. Add a level, or choose a smoother QoI (--probe SELECTION)"
                .into(),
            Trust::Diverging => "the QoI changes more between the finest levels than before: not converging \
                                 (a singular QoI, or an unconverged solve)"
                .into(),
            Trust::Asymptotic => format!(
                "observed order {p} (expected {expected}); Richardson extrapolation of \
                 the finest three levels"
            ),
            Trust::OrderOutOfRange => format!(
                "observed order {p} is more than a factor 2 from the expected {expected}: Richardson \
                 extrapolation uses the expected order; treat the estimate as rough until another level agrees"
            ),
        }
    }
}

/// What a sequence of levels says about its convergence ([`analyze`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Convergence {
    /// How far the estimates can be trusted.
    pub trust: Trust,
    /// The order theory predicts, as given.
    pub expected_order: f64,
    /// log₂ of the ratio of the last two differences, when they share a sign.
    pub observed_order: Option<f64>,
    /// The order the Richardson estimates use: the observed one when it is within a
    /// factor 2 of the expected one, else the expected one; `None` without an estimate.
    pub order_used: Option<f64>,
    /// The extrapolated value at h → 0, with [`order_used`](Self::order_used).
    pub limit: Option<f64>,
    /// Per level, |q − q_finest| / |q_finest|; `None` for the finest level itself.
    pub error_vs_finest: Vec<Option<f64>>,
    /// Per level, |q − limit| / |limit|, where the limit is finite and nonzero.
    pub error_richardson: Vec<Option<f64>>,
}

/// Analyses the quantity of interest `q` of levels 0, 1, … (each halving the mesh size of
/// the previous one) against the `expected` order of convergence
/// ([`expected_displacement_order`] for displacements): the verdict on the last three
/// levels, their observed order, the extrapolated limit and every level's relative error.
/// An empty `q` gives [`Trust::TooFewLevels`] and empty error lists.
pub fn analyze(q: &[f64], expected: f64) -> Convergence {
    let n = q.len();
    let mut c = Convergence {
        trust: Trust::TooFewLevels,
        expected_order: expected,
        observed_order: None,
        order_used: None,
        limit: None,
        error_vs_finest: vec![None; n],
        error_richardson: vec![None; n],
    };
    let Some(&finest) = q.last() else { return c };
    if n >= 3 {
        let (d1, d2) = (q[n - 3] - q[n - 2], q[n - 2] - q[n - 1]);
        // NaN products count as oscillating too: no estimate from them.
        if d1 * d2 <= 0.0 || (d1 * d2).is_nan() {
            c.trust = Trust::Oscillating;
        } else {
            let p = (d1 / d2).log2();
            c.observed_order = Some(p);
            if p <= 0.0 {
                c.trust = Trust::Diverging;
            } else if (expected / 2.0..=expected * 2.0).contains(&p) {
                c.trust = Trust::Asymptotic;
                c.order_used = Some(p);
            } else {
                c.trust = Trust::OrderOutOfRange;
                c.order_used = Some(expected);
            }
        }
    }
    c.limit = c.order_used.map(|p| finest - (q[n - 2] - finest) / (2f64.powf(p) - 1.0));
    let usable = c.limit.filter(|v| v.is_finite() && *v != 0.0);
    for (k, &qk) in q.iter().enumerate() {
        if k + 1 < n {
            c.error_vs_finest[k] = Some(((qk - finest) / finest).abs());
        }
        c.error_richardson[k] = usable.map(|limit| ((qk - limit) / limit).abs());
    }
    c
}

/// How many more levels past one with relative error `error` reach `target`, with errors
/// shrinking as hᵖ for `order` p (each level dividing them by 2ᵖ): at least 1. A NaN
/// `error` gives 1.
pub fn further_levels(error: f64, target: f64, order: f64) -> i32 {
    ((error / target).log2() / order).ceil().max(1.0) as i32
}

#[cfg(test)]
mod tests {
    use super::*;

    /// q = 1 + h²: Richardson recovers the limit 1 exactly and the order 2.
    #[test]
    fn richardson_recovers_a_second_order_sequence() {
        let c = analyze(&[1.0 + 1.0, 1.0 + 0.25, 1.0 + 0.0625], 2.0);
        assert_eq!(c.trust, Trust::Asymptotic);
        assert!((c.observed_order.unwrap() - 2.0).abs() < 1e-12);
        for (e, exact) in c.error_richardson.iter().zip([1.0, 0.25, 0.0625]) {
            assert!((e.unwrap() - exact).abs() < 1e-12, "{e:?}");
        }
    }

    /// e_h = C hᵖ with C, the limit and the first h arbitrary: the observed order is p and
    /// the limit exact (to roundoff), from four levels as from three, for p = 2 and 3.
    #[test]
    fn power_law_errors_give_their_order_and_the_exact_limit() {
        let (limit, c0, h0) = (-0.0731, 4.6, 0.3);
        for p in [2.0, 3.0] {
            let q: Vec<f64> = (0..4).map(|k| limit + c0 * (h0 / f64::from(1 << k)).powf(p)).collect();
            for levels in [3, 4] {
                let c = analyze(&q[..levels], p);
                assert_eq!(c.trust, Trust::Asymptotic, "p = {p}");
                assert!((c.observed_order.unwrap() - p).abs() < 1e-9, "p = {p}: {:?}", c.observed_order);
                assert_eq!(c.order_used, c.observed_order);
                assert!((c.limit.unwrap() - limit).abs() < 1e-13, "p = {p}: {:?}", c.limit);
                let finest = q[levels - 1];
                for k in 0..levels {
                    let exact = (q[k] - limit).abs() / limit.abs();
                    assert!((c.error_richardson[k].unwrap() - exact).abs() < 1e-11 * exact.max(1.0));
                    let vs_finest = c.error_vs_finest[k];
                    assert_eq!(vs_finest.is_none(), k + 1 == levels);
                    if let Some(e) = vs_finest {
                        assert_eq!(e, ((q[k] - finest) / finest).abs());
                    }
                }
            }
        }
    }

    /// The linear 20×8×8 reference beam's max |u| (0.1294, 0.12475, 0.12483): no Richardson estimate.
    #[test]
    fn oscillating_sequences_get_no_richardson_estimate() {
        let c = analyze(&[1.294301e-1, 1.247511e-1, 1.248277e-1], 2.0);
        assert_eq!(c.trust, Trust::Oscillating);
        assert!(c.error_richardson.iter().all(Option::is_none) && c.limit.is_none());
        assert!(c.error_vs_finest[0].unwrap() > 0.03);
        assert!(c.trust.describe(c.observed_order, 2.0).contains("not yet in the asymptotic range"));
        // A NaN level gives no estimate either.
        assert_eq!(analyze(&[1.0, f64::NAN, 1.1], 2.0).trust, Trust::Oscillating);
    }

    #[test]
    fn diverging_and_out_of_range_orders_are_flagged() {
        assert_eq!(analyze(&[1.0, 1.1, 1.3], 2.0).trust, Trust::Diverging);
        // Differences 1 and 1/64: order 6, so the expected order 2 is used instead.
        let c = analyze(&[2.0 + 1.0 / 64.0, 1.0 + 1.0 / 64.0, 1.0], 2.0);
        assert_eq!(c.trust, Trust::OrderOutOfRange);
        assert!((c.observed_order.unwrap() - 6.0).abs() < 1e-12);
        assert_eq!(c.order_used, Some(2.0));
        let q_inf = 1.0 - (1.0 / 64.0) / 3.0;
        assert_eq!(c.limit, Some(q_inf));
        assert!((c.error_richardson[2].unwrap() - (1.0 - q_inf) / q_inf).abs() < 1e-14);
        assert!(c.trust.describe(c.observed_order, 2.0).contains("observed order 6.00"));
    }

    #[test]
    fn two_levels_give_only_the_difference_to_the_finest() {
        let c = analyze(&[1.0, 2.0], 2.0);
        assert_eq!(c.trust, Trust::TooFewLevels);
        assert_eq!(c.error_vs_finest, vec![Some(0.5), None]);
        assert!(c.error_richardson.iter().all(Option::is_none));
        let none = analyze(&[], 3.0);
        assert_eq!(none.trust, Trust::TooFewLevels);
        assert!(none.error_vs_finest.is_empty() && none.limit.is_none());
    }

    /// 6.25 % at order 2: 1 % two levels on (0.39 %), 0.1 % three on (0.098 %).
    #[test]
    fn further_levels_to_a_target() {
        assert_eq!(further_levels(0.0625, 1e-2, 2.0), 2);
        assert_eq!(further_levels(0.0625, 1e-3, 2.0), 3);
        assert_eq!(further_levels(0.0625, 1e-3, 3.0), 2);
        // Already within the target, or no error known: one more level.
        assert_eq!(further_levels(1e-4, 1e-2, 2.0), 1);
        assert_eq!(further_levels(f64::NAN, 1e-2, 2.0), 1);
    }

    #[test]
    fn expected_orders_of_the_element_orders() {
        assert_eq!(expected_displacement_order(1), 2.0);
        assert_eq!(expected_displacement_order(2), 3.0);
    }
}
