//! Natural-trajectory fuzzy tracking (`controller.kind = "trajectory"`, thesis Ch. 5,
//! models.md §7).
//!
//! The knee tracks a reference derived from the leg's own free swing, so the quadriceps only has
//! to replace the energy lost each cycle:
//!
//! ```text
//! A(t)         = A · min(1, t / (3·T_n))                  amplitude ramp-in over 3 cycles
//! θ_ref(t)     = θ_rest − A(t) · sin(2π t / T_n)          [deg], the first half-cycle extends
//! e            = θ_k − θ_ref        ce = θ̇_k − θ̇_ref      (e > 0: too flexed → extend)
//! u            = FLC(clamp(K_e e), clamp(K_ce ce))  ∈ [0, 1]
//! PW           = 0 if u < u_min, else pw_offset + u · pw_span            [µs]
//! ```
//!
//! θ_rest and T_n come from the subject's pendulum test (`controller.trajectory.rest_deg`,
//! `period_s`) or, before one exists, from a simulated pendulum test of the configured plant.
//! Only the quadriceps is stimulated, so the output is one-sided. A `/fesd/cycle` record is
//! published at each confirmed maximum extension, with `error_deg` the RMS tracking error of the
//! cycle and `burst_s` the stimulated time. The update allocates nothing.

use std::f64::consts::PI;

use super::cycle::{CycleDetector, CycleEvent, DetectorConfig};
use super::rules::RuleBase;
use super::{
    ControlInput, Controller, ControllerPhase, CycleRecord, KneeState, PwRequest, request_flags,
};

/// The leg's natural swing: rest angle and damped period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NaturalSwing {
    /// Final rest angle θ_rest [deg].
    pub rest_deg: f64,
    /// Mean damped period T_n [s].
    pub period_s: f64,
}

/// Parameters of the trajectory controller.
#[derive(Debug, Clone, PartialEq)]
pub struct TrajectoryParams {
    /// θ_rest and T_n.
    pub swing: NaturalSwing,
    /// Reference amplitude A [deg].
    pub amplitude_deg: f64,
    /// Error normalisation K_e [1/deg].
    pub k_e_per_deg: f64,
    /// Error-rate normalisation K_ce [1/(deg/s)].
    pub k_ce_per_dps: f64,
    /// Pulse width at u = 0⁺ [µs].
    pub pw_offset_us: f64,
    /// Pulse width added at u = 1 [µs].
    pub pw_span_us: f64,
    /// Below this FLC output the pulse width is 0.
    pub u_min: f64,
    /// Channel slot of the quadriceps.
    pub slot: usize,
}

/// Reference angle and rate at time `t_s` since the controller started.
#[must_use]
pub fn reference(p: &TrajectoryParams, t_s: f64) -> (f64, f64) {
    let tn = p.swing.period_s;
    let ramp_s = 3.0 * tn;
    let (a, a_dot) = if t_s < ramp_s {
        (p.amplitude_deg * t_s / ramp_s, p.amplitude_deg / ramp_s)
    } else {
        (p.amplitude_deg, 0.0)
    };
    let w = 2.0 * PI / tn;
    let s = (w * t_s).sin();
    let c = (w * t_s).cos();
    (p.swing.rest_deg - a * s, -a_dot * s - a * w * c)
}

/// The natural-trajectory controller.
pub struct TrajectoryController {
    p: TrajectoryParams,
    rules: Box<dyn RuleBase>,
    t_start_s: f64,
    detector: CycleDetector,
    cycle: u32,
    flexion_deg: f64,
    sq_err_sum: f64,
    err_n: u64,
    burst_acc_s: f64,
}

impl TrajectoryController {
    /// A controller with rule base `rules` (two inputs in [-1, 1] → u in [0, 1]).
    #[must_use]
    pub fn new(p: TrajectoryParams, rules: Box<dyn RuleBase>) -> Self {
        Self {
            p,
            rules,
            t_start_s: f64::NAN,
            detector: CycleDetector::new(DetectorConfig::default()),
            cycle: 0,
            flexion_deg: f64::NAN,
            sq_err_sum: 0.0,
            err_n: 0,
            burst_acc_s: 0.0,
        }
    }

    /// The parameters in force.
    #[must_use]
    pub fn params(&self) -> &TrajectoryParams {
        &self.p
    }
}

impl Controller for TrajectoryController {
    fn reset(&mut self, init: &KneeState) {
        self.t_start_s = f64::NAN;
        self.detector.reset(0.0);
        self.cycle = 0;
        self.flexion_deg = init.angle_deg;
        self.sq_err_sum = 0.0;
        self.err_n = 0;
        self.burst_acc_s = 0.0;
    }

    fn update(&mut self, x: &ControlInput, out: &mut PwRequest) {
        *out = PwRequest::zero();
        if x.applied_pw_us.get(self.p.slot).is_some_and(|&p| p > 0.0) {
            self.burst_acc_s += x.dt_s;
        }
        if self.t_start_s.is_nan() {
            self.t_start_s = x.t_s();
        }
        let t = x.t_s() - self.t_start_s;
        let (ref_deg, ref_dps) = reference(&self.p, t);
        out.reference_deg = ref_deg;
        out.phase = ControllerPhase::Tracking;
        if !(x.angle_deg.is_finite() && x.velocity_dps.is_finite()) {
            return;
        }
        let e = x.angle_deg - ref_deg;
        let ce = x.velocity_dps - ref_dps;
        self.sq_err_sum += e * e;
        self.err_n += 1;
        let r = self.rules.eval(
            (self.p.k_e_per_deg * e).clamp(-1.0, 1.0),
            (self.p.k_ce_per_dps * ce).clamp(-1.0, 1.0),
        );
        if r.fallback {
            out.flags |= request_flags::FIS_FALLBACK;
        }
        let u = if r.value.is_finite() {
            r.value.clamp(0.0, 1.0)
        } else {
            0.0
        };
        if u >= self.p.u_min
            && let Some(pw) = out.pw_us.get_mut(self.p.slot)
        {
            *pw = (self.p.pw_offset_us + u * self.p.pw_span_us) as f32;
        }
        match self.detector.update(x.angle_deg, x.t_s(), true) {
            Some(CycleEvent::MaxFlexion { angle_deg, .. }) => self.flexion_deg = angle_deg,
            Some(CycleEvent::MaxExtension { angle_deg, .. }) => {
                self.cycle += 1;
                let rms = if self.err_n > 0 {
                    (self.sq_err_sum / self.err_n as f64).sqrt()
                } else {
                    f64::NAN
                };
                out.cycle = Some(CycleRecord {
                    cycle: self.cycle,
                    max_flexion_deg: self.flexion_deg,
                    max_extension_deg: angle_deg,
                    error_deg: rms,
                    burst_s: self.burst_acc_s,
                    next_burst_s: f64::NAN,
                    t_on_trend_s_per_cycle: f64::NAN,
                    sensitivity_deg_per_s: f64::NAN,
                    output_gain: f64::NAN,
                    burst_pw_us: f64::NAN,
                    dose_step: 0,
                });
                self.sq_err_sum = 0.0;
                self.err_n = 0;
                self.burst_acc_s = 0.0;
            }
            None => {}
        }
    }

    fn name(&self) -> &'static str {
        "trajectory"
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::rules::RuleOutput;

    struct Proportional;
    impl RuleBase for Proportional {
        fn eval(&mut self, e: f64, _ce: f64) -> RuleOutput {
            RuleOutput {
                value: e.max(0.0),
                fallback: false,
            }
        }
    }

    fn params() -> TrajectoryParams {
        TrajectoryParams {
            swing: NaturalSwing {
                rest_deg: 85.0,
                period_s: 1.2,
            },
            amplitude_deg: 20.0,
            k_e_per_deg: 1.0 / 30.0,
            k_ce_per_dps: 1.0 / 100.0,
            pw_offset_us: 100.0,
            pw_span_us: 200.0,
            u_min: 0.02,
            slot: 0,
        }
    }

    #[test]
    fn reference_ramps_in_over_three_periods_and_extends_first() {
        let p = params();
        let (r0, _) = reference(&p, 0.0);
        assert_eq!(r0, 85.0);
        let (r_quarter, _) = reference(&p, 0.3);
        assert!(r_quarter < 85.0, "first half-cycle extends: {r_quarter}");
        // After the ramp the amplitude is A.
        let (r, _) = reference(&p, 3.0 * 1.2 + 0.3);
        assert!((r - 65.0).abs() < 1e-9, "{r}");
    }

    #[test]
    fn reference_rate_is_the_derivative_of_the_reference() {
        let p = params();
        for &t in &[0.1, 1.0, 2.9, 3.7, 10.0] {
            let h = 1e-6;
            let numeric = (reference(&p, t + h).0 - reference(&p, t - h).0) / (2.0 * h);
            let (_, analytic) = reference(&p, t);
            assert!(
                (numeric - analytic).abs() < 1e-4,
                "t {t}: {numeric} vs {analytic}"
            );
        }
    }

    #[test]
    fn output_is_one_sided_and_within_offset_plus_span() {
        let mut c = TrajectoryController::new(params(), Box::new(Proportional));
        c.reset(&KneeState {
            angle_deg: 85.0,
            velocity_dps: 0.0,
        });
        let mut out = PwRequest::zero();
        for n in 0..2000 {
            let t = f64::from(n) * 0.01;
            let angle = 85.0 + 30.0 * (t * 3.0).sin();
            let x = ControlInput {
                tick: n as u64,
                t_ns: (t * 1e9) as u64,
                dt_s: 0.01,
                angle_deg: angle,
                velocity_dps: 90.0 * (t * 3.0).cos(),
                sensor_ok: true,
                applied_pw_us: [0.0; 4],
            };
            c.update(&x, &mut out);
            let pw = out.pw_us[0];
            assert!(pw == 0.0 || (100.0..=300.0).contains(&pw), "{pw}");
            if angle < out.reference_deg {
                assert_eq!(pw, 0.0, "too extended → no stimulation");
            }
        }
    }
}
