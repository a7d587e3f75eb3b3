//! On-line sensitivity estimate and adaptive output gain of the c2c controller (issue 12,
//! beyond the thesis).
//!
//! The c2c controller's output is a change of burst duration, but how many degrees of
//! extension one second of burst buys differs several-fold between subjects. This block
//! estimates that sensitivity s = d θ_ext / d T_on [deg/s] (negative: a longer burst extends
//! the knee further, to a smaller angle) from the cycles so far, and scales the fuzzy output by
//! g = clamp(s_ref / |ŝ|, g_min, g_max), where s_ref is the sensitivity of the leg the shipped
//! gains were tuned on. The fuzzy rule base is untouched; only its output scaling adapts.
//!
//! Estimator: recursive least squares with exponential forgetting on the cycle-to-cycle
//! differences Δθ_ext(k) = s · ΔT_on(k) + b · Δθ_flex(k) (differences remove the slowly
//! drifting offset that fatigue adds; the flexion term accounts for where the swing started,
//! which otherwise biases s badly while the swing amplitude is still settling). A cycle updates the estimate only when its burst
//! changed by at least `adapt_min_step_s` (otherwise the regressor carries no information and
//! the covariance would wind up). Until `adapt_min_updates` informative cycles have been seen,
//! or while the estimate has the wrong sign or is implausibly small, the gain is 1 (the fixed
//! gain of the configuration): the safe fallback.
//!
//! Invariants: the gain is always within [g_min, g_max] and finite; the burst itself is still
//! clamped to `t_on_max_s` by the controller, so adaptation can never raise the burst, nor the
//! pulse width, above a cap. No allocation, no clock, no randomness: the same cycles give the
//! same gains, bit for bit.

use crate::config::C2cConfig;

/// Initial covariance of the RLS estimate: a few hundred deg/s of uncertainty on s
/// [(deg/s)²], so the first informative cycles dominate the prior s_ref, and about one unit on
/// the dimensionless flexion coefficient b.
const P0: [[f64; 2]; 2] = [[1e5, 0.0], [0.0, 1.0]];
/// Bound on the covariance trace: keeps the estimate responsive without letting forgetting blow
/// the covariance up over long unexcited stretches.
const P_MAX: f64 = 1e6;
/// An estimate smaller than this fraction of s_ref in magnitude (or of the wrong sign) is
/// treated as poor: the gain falls back to 1.
const MIN_PLAUSIBLE_FRACTION: f64 = 0.05;

/// What the estimator reports for one cycle (recorded in `/fesd/cycle`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdaptState {
    /// Current sensitivity estimate ŝ [deg/s] (NaN while no informative cycle was seen).
    pub sensitivity_deg_per_s: f64,
    /// Gain applied to the fuzzy output (1 = the configured fixed gain).
    pub gain: f64,
}

/// RLS estimate of d θ_ext / d T_on and the gain derived from it.
#[derive(Debug, Clone)]
pub struct SensitivityEstimator {
    enabled: bool,
    s_ref: f64,
    gain_min: f64,
    gain_max: f64,
    lambda: f64,
    min_step_s: f64,
    min_updates: u32,
    /// θ = [s, b]: Δθ_ext = s·ΔT_on + b·Δθ_flex.
    theta: [f64; 2],
    p: [[f64; 2]; 2],
    updates: u32,
    prev: Option<(f64, f64, f64)>,
}

impl SensitivityEstimator {
    /// An estimator with the `[controller.c2c]` adaptation keys of `c`.
    #[must_use]
    pub fn new(c: &C2cConfig) -> Self {
        Self {
            enabled: c.adaptive,
            // Stored negative: a longer burst gives a smaller extension angle.
            s_ref: -c.sensitivity_ref_deg_per_s.abs(),
            gain_min: c.gain_min,
            gain_max: c.gain_max,
            lambda: c.forgetting,
            min_step_s: c.adapt_min_step_s,
            min_updates: c.adapt_min_updates,
            theta: [-c.sensitivity_ref_deg_per_s.abs(), 0.0],
            p: P0,
            updates: 0,
            prev: None,
        }
    }

    /// Forget everything (a new session).
    pub fn reset(&mut self) {
        self.theta = [self.s_ref, 0.0];
        self.p = P0;
        self.updates = 0;
        self.prev = None;
    }

    /// Take cycle k: the burst duration commanded for it [s], the maximum flexion it started
    /// from and the maximum extension it reached [deg]; returns the estimate and the gain for
    /// the next update.
    pub fn observe(&mut self, t_on_s: f64, flex_deg: f64, ext_deg: f64) -> AdaptState {
        let finite = t_on_s.is_finite() && flex_deg.is_finite() && ext_deg.is_finite();
        if self.enabled
            && finite
            && let Some((t_prev, f_prev, e_prev)) = self.prev
        {
            let x = [t_on_s - t_prev, flex_deg - f_prev];
            let y = ext_deg - e_prev;
            if x[0].abs() >= self.min_step_s {
                self.rls_update(x, y);
            }
        }
        if finite {
            self.prev = Some((t_on_s, flex_deg, ext_deg));
        }
        self.state()
    }

    /// One RLS step with forgetting on θ = [s, b], regressor `x`, measurement `y`.
    fn rls_update(&mut self, x: [f64; 2], y: f64) {
        let p = &self.p;
        let px = [
            p[0][0] * x[0] + p[0][1] * x[1],
            p[1][0] * x[0] + p[1][1] * x[1],
        ];
        let denom = self.lambda + x[0] * px[0] + x[1] * px[1];
        if !(denom.is_finite() && denom > 0.0) {
            return;
        }
        let k = [px[0] / denom, px[1] / denom];
        let innovation = y - (self.theta[0] * x[0] + self.theta[1] * x[1]);
        let theta = [
            self.theta[0] + k[0] * innovation,
            self.theta[1] + k[1] * innovation,
        ];
        let mut np = [[0.0; 2]; 2];
        for (i, row) in np.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v = (p[i][j] - k[i] * px[j]) / self.lambda;
            }
        }
        if !(theta[0].is_finite() && theta[1].is_finite()) {
            return;
        }
        // Bound the covariance: scale it down as a whole when its trace exceeds P_MAX, so
        // long unexcited stretches cannot wind it up.
        let trace = np[0][0] + np[1][1];
        if trace > P_MAX {
            let f = P_MAX / trace;
            for row in &mut np {
                for v in row {
                    *v *= f;
                }
            }
        }
        self.theta = theta;
        self.p = np;
        self.updates = self.updates.saturating_add(1);
    }

    /// The estimate and gain now.
    #[must_use]
    pub fn state(&self) -> AdaptState {
        AdaptState {
            sensitivity_deg_per_s: if self.updates > 0 {
                self.theta[0]
            } else {
                f64::NAN
            },
            gain: self.gain(),
        }
    }

    /// g = clamp(s_ref / ŝ, g_min, g_max), or 1 while the estimate is poor or disabled.
    fn gain(&self) -> f64 {
        let s_hat = self.theta[0];
        let plausible = s_hat.is_finite()
            && s_hat < 0.0
            && s_hat.abs() >= MIN_PLAUSIBLE_FRACTION * self.s_ref.abs();
        if !self.enabled || self.updates < self.min_updates || !plausible {
            return 1.0;
        }
        let g = self.s_ref / s_hat;
        if g.is_finite() {
            g.clamp(self.gain_min, self.gain_max)
        } else {
            1.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn est(s_ref: f64) -> SensitivityEstimator {
        SensitivityEstimator::new(&C2cConfig {
            sensitivity_ref_deg_per_s: s_ref,
            ..C2cConfig::default()
        })
    }

    /// Feed a linear leg ext = 100 + s·T_on with a varying burst.
    fn feed(e: &mut SensitivityEstimator, s: f64, n: usize) -> AdaptState {
        let mut st = e.state();
        for k in 0..n {
            let t = 0.2 + 0.05 * ((k % 4) as f64);
            let flex = 100.0 + 3.0 * ((k % 3) as f64);
            st = e.observe(t, flex, 20.0 + 0.8 * flex + s * t);
        }
        st
    }

    #[test]
    fn the_gain_is_one_until_enough_informative_cycles() {
        let mut e = est(100.0);
        let st = e.observe(0.2, 100.0, 70.0);
        assert_eq!(st.gain, 1.0);
        assert!(st.sensitivity_deg_per_s.is_nan());
        // No change of burst: no information, still the fixed gain.
        for _ in 0..10 {
            assert_eq!(e.observe(0.2, 100.0, 70.0).gain, 1.0);
        }
    }

    #[test]
    fn a_linear_leg_is_identified_and_the_gain_is_the_ratio() {
        let mut e = est(100.0);
        let st = feed(&mut e, -300.0, 20);
        assert!((st.sensitivity_deg_per_s + 300.0).abs() < 1.0, "{st:?}");
        assert!((st.gain - 1.0 / 3.0).abs() < 0.01, "{st:?}");
        let mut e = est(100.0);
        let st = feed(&mut e, -80.0, 20);
        assert!((st.gain - 1.25).abs() < 0.02, "{st:?}");
    }

    #[test]
    fn the_gain_stays_within_its_bounds_and_falls_back_on_a_wrong_sign() {
        let c = C2cConfig::default();
        let mut e = est(100.0);
        let st = feed(&mut e, -5000.0, 20);
        assert_eq!(st.gain, c.gain_min);
        let mut e = est(100.0);
        let st = feed(&mut e, -10.0, 20);
        assert_eq!(st.gain, c.gain_max);
        let mut e = est(100.0);
        let st = feed(&mut e, 200.0, 20);
        assert_eq!(
            st.gain, 1.0,
            "a longer burst flexing the knee is not believed"
        );
    }

    #[test]
    fn disabled_adaptation_is_the_fixed_gain() {
        let mut e = SensitivityEstimator::new(&C2cConfig {
            adaptive: false,
            ..C2cConfig::default()
        });
        assert_eq!(feed(&mut e, -300.0, 20).gain, 1.0);
    }

    #[test]
    fn non_finite_inputs_leave_the_estimate_alone() {
        let mut e = est(100.0);
        let before = feed(&mut e, -200.0, 10);
        let after = e.observe(f64::NAN, 100.0, 50.0);
        assert_eq!(before, after);
        let after = e.observe(0.3, 100.0, f64::INFINITY);
        assert_eq!(before, after);
    }
}
