//! Discrete-time cycle-to-cycle fuzzy control of the swing (`controller.kind = "c2c"`,
//! thesis Ch. 6, models.md §6).
//!
//! No predefined trajectory: the controller regulates the **maximum extension** reached in each
//! swing cycle towards `controller.target_deg` by changing the duration of one burst per cycle.
//! The blocks, as in thesis Fig. 6.1:
//!
//! * maximum flexion / extension detector ([`CycleDetector`], hysteresis and half-period guards);
//! * activation switch: stimulation only in the extension stage, from the confirmed maximum
//!   flexion (TRIGGER) to the confirmed maximum extension; the flexion stage has zero output;
//! * amplitude-to-time-duration converter: at TRIGGER a ramp restarts and the burst stays on
//!   while the ramp is below T_on(k), at the fixed `burst_pw_us`;
//! * the FLC on the cycle error e(k) = θ_ext(k) − θ_d and its change Δe(k), in incremental
//!   form T_on(k+1) = clamp(T_on(k) + K_u·Δu(k), 0, T_on_max) (or the absolute form).
//!
//! The first burst starts `start_delay_s` after the session starts, from rest (TRIGGER 0); if no
//! turning point is confirmed for `restart_s` (the swing died out), a new start burst is issued
//! with the current T_on. Everything is decided from the filtered angle and the given time; the
//! update allocates nothing.

use super::adapt::SensitivityEstimator;
use super::cycle::{CycleDetector, CycleEvent, DetectorConfig};
use super::rules::RuleBase;
use super::{
    ControlInput, Controller, ControllerPhase, CycleRecord, KneeState, PwRequest, request_flags,
};
use crate::config::{C2cConfig, C2cForm};

/// Bursts shorter than this many pulse periods are not physically meaningful (models.md §6.4).
pub const MIN_BURST_PULSES: f64 = 3.0;
/// Cycles over which the T_on trend (online fatigue indicator, models.md §12) is fitted.
pub const TREND_CYCLES: usize = 10;

/// Parameters of the c2c controller, in the units of the algorithm.
#[derive(Debug, Clone, PartialEq)]
pub struct C2cParams {
    /// Desired maximum extension θ_d [deg].
    pub target_deg: f64,
    /// Burst pulse width [µs] (the staircase's starting point is `c2c.dose_pw_start_us`
    /// instead when `dose_finding` is set).
    pub burst_pw_us: f64,
    /// Run the dose-finding staircase before the controlled swing.
    pub dose_finding: bool,
    /// The subject's pulse-width cap (`safety.pw_max_us`) [µs]: the staircase never asks more.
    pub pw_cap_us: f64,
    /// Pulse frequency [Hz] (for the too-short-burst check).
    pub frequency_hz: f64,
    /// Channel slot of the quadriceps.
    pub slot: usize,
    /// `[controller.c2c]`.
    pub c2c: C2cConfig,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Stage {
    /// Before the first burst.
    Waiting,
    /// Dose finding: test burst `step` at `pw_us` from `t_start_s`, starting at `start_deg`;
    /// `min_deg` is the smallest angle (furthest extension) seen since.
    Dose {
        step: u32,
        pw_us: f64,
        t_start_s: f64,
        start_deg: f64,
        min_deg: f64,
    },
    /// From TRIGGER to the confirmed maximum extension; the burst runs for T_on from `t_trigger_s`.
    Extension { t_trigger_s: f64 },
    /// From the confirmed maximum extension to the next maximum flexion; output zero.
    Flexion,
}

/// Least-squares slope of `ys` against their index.
fn slope(ys: &[f64]) -> f64 {
    let n = ys.len() as f64;
    if ys.len() < 2 {
        return f64::NAN;
    }
    let mean_x = (n - 1.0) / 2.0;
    let mean_y = ys.iter().sum::<f64>() / n;
    let (mut sxy, mut sxx) = (0.0, 0.0);
    for (i, y) in ys.iter().enumerate() {
        let dx = i as f64 - mean_x;
        sxy += dx * (y - mean_y);
        sxx += dx * dx;
    }
    sxy / sxx
}

/// The cycle-to-cycle controller.
pub struct C2cController {
    p: C2cParams,
    rules: Box<dyn RuleBase>,
    detector: CycleDetector,
    stage: Stage,
    t_on_s: f64,
    prev_error_deg: Option<f64>,
    cycle: u32,
    flexion_deg: f64,
    burst_acc_s: f64,
    fallback: bool,
    restarted: bool,
    t_on_history: [f64; TREND_CYCLES],
    history_len: usize,
    adapt: SensitivityEstimator,
    burst_pw_us: f64,
}

impl C2cController {
    /// A controller with rule base `rules` (two inputs in [-1, 1] → Δu in [-1, 1]).
    #[must_use]
    pub fn new(p: C2cParams, rules: Box<dyn RuleBase>) -> Self {
        let detector = CycleDetector::new(DetectorConfig {
            hysteresis_deg: p.c2c.hysteresis_deg,
            min_half_period_s: p.c2c.min_half_period_s,
        });
        let t_on_s = p.c2c.t_on_init_s;
        // The gain scales an increment; the absolute form has none to scale.
        let adapt = SensitivityEstimator::new(&C2cConfig {
            adaptive: p.c2c.adaptive && p.c2c.form == C2cForm::Incremental,
            ..p.c2c.clone()
        });
        Self {
            adapt,
            burst_pw_us: p.burst_pw_us,
            p,
            rules,
            detector,
            stage: Stage::Waiting,
            t_on_s,
            prev_error_deg: None,
            cycle: 0,
            flexion_deg: f64::NAN,
            burst_acc_s: 0.0,
            fallback: false,
            restarted: false,
            t_on_history: [0.0; TREND_CYCLES],
            history_len: 0,
        }
    }

    /// Burst duration of the current cycle [s].
    #[must_use]
    pub fn t_on_s(&self) -> f64 {
        self.t_on_s
    }

    fn trigger(&mut self, angle_deg: f64, t_s: f64) {
        self.detector.force_extending(angle_deg, t_s);
        self.flexion_deg = angle_deg;
        self.burst_acc_s = 0.0;
        self.stage = Stage::Extension { t_trigger_s: t_s };
    }

    /// Close cycle k at maximum extension `ext_deg`: error, FLC, next burst duration.
    fn close_cycle(&mut self, ext_deg: f64) -> CycleRecord {
        let c = &self.p.c2c;
        let e = ext_deg - self.p.target_deg;
        let de = self.prev_error_deg.map_or(0.0, |prev| e - prev);
        self.prev_error_deg = Some(e);
        let out = self.rules.eval(
            (c.k_e_per_deg * e).clamp(-1.0, 1.0),
            (c.k_ce_per_deg * de).clamp(-1.0, 1.0),
        );
        self.fallback = out.fallback;
        let du = out.value.clamp(-1.0, 1.0);
        // The burst of this cycle and the extension it gave inform the sensitivity estimate.
        let adapt = self.adapt.observe(self.t_on_s, self.flexion_deg, ext_deg);
        self.t_on_s = match c.form {
            C2cForm::Incremental => {
                (self.t_on_s + adapt.gain * c.k_u_s * du).clamp(0.0, c.t_on_max_s)
            }
            C2cForm::Absolute => (c.k_u_abs_s * (du + 1.0) / 2.0).clamp(0.0, c.t_on_max_s),
        };
        if self.history_len == TREND_CYCLES {
            self.t_on_history.copy_within(1.., 0);
            self.history_len -= 1;
        }
        self.t_on_history[self.history_len] = self.t_on_s;
        self.history_len += 1;
        self.cycle += 1;
        CycleRecord {
            cycle: self.cycle,
            max_flexion_deg: self.flexion_deg,
            max_extension_deg: ext_deg,
            error_deg: e,
            burst_s: self.burst_acc_s,
            next_burst_s: self.t_on_s,
            t_on_trend_s_per_cycle: if self.history_len == TREND_CYCLES {
                slope(&self.t_on_history)
            } else {
                f64::NAN
            },
            sensitivity_deg_per_s: adapt.sensitivity_deg_per_s,
            output_gain: adapt.gain,
            burst_pw_us: self.burst_pw_us,
            dose_step: 0,
        }
    }

    /// Burst pulse width of the controlled swing [µs] (the dose found, once it is).
    #[must_use]
    pub fn burst_pw_us(&self) -> f64 {
        self.burst_pw_us
    }

    /// The session starts: the staircase's first test burst, or the controlled swing.
    fn start(&mut self, angle_deg: f64, t_s: f64) {
        if self.p.dose_finding {
            self.stage = Stage::Dose {
                step: 1,
                pw_us: self.p.c2c.dose_pw_start_us.min(self.p.pw_cap_us),
                t_start_s: t_s,
                start_deg: angle_deg,
                min_deg: angle_deg,
            };
        } else {
            self.trigger(angle_deg, t_s);
        }
    }

    /// One tick of dose finding; a completed step returns its record (`dose_step` > 0).
    ///
    /// Each step is one burst of `dose_burst_s` at the step's pulse width, then `dose_rest_s`
    /// of rest; the movement is the start angle minus the furthest extension seen. The
    /// staircase stops at the first step that moves the knee by `dose_movement_deg`, or at
    /// the cap (`safety.pw_max_us`), which it never exceeds; the controlled swing then runs
    /// at that pulse width.
    fn dose_tick(&mut self, angle_deg: f64, t_s: f64) -> Option<CycleRecord> {
        let Stage::Dose {
            step,
            pw_us,
            t_start_s,
            start_deg,
            min_deg,
        } = self.stage
        else {
            return None;
        };
        let c = &self.p.c2c;
        let min_deg = min_deg.min(angle_deg);
        if t_s - t_start_s < c.dose_burst_s + c.dose_rest_s {
            self.stage = Stage::Dose {
                step,
                pw_us,
                t_start_s,
                start_deg,
                min_deg,
            };
            return None;
        }
        let moved_deg = start_deg - min_deg;
        let next_pw_us = pw_us + c.dose_pw_step_us;
        let done = moved_deg >= c.dose_movement_deg || next_pw_us > self.p.pw_cap_us;
        let rec = CycleRecord {
            cycle: self.cycle,
            max_flexion_deg: start_deg,
            max_extension_deg: min_deg,
            error_deg: moved_deg - c.dose_movement_deg,
            burst_s: self.burst_acc_s,
            next_burst_s: if done { self.t_on_s } else { f64::NAN },
            t_on_trend_s_per_cycle: f64::NAN,
            sensitivity_deg_per_s: f64::NAN,
            output_gain: f64::NAN,
            burst_pw_us: pw_us,
            dose_step: step,
        };
        self.burst_acc_s = 0.0;
        if done {
            self.burst_pw_us = pw_us;
            self.trigger(angle_deg, t_s);
        } else {
            self.stage = Stage::Dose {
                step: step + 1,
                pw_us: next_pw_us,
                t_start_s: t_s,
                start_deg: angle_deg,
                min_deg: angle_deg,
            };
        }
        Some(rec)
    }
}

impl Controller for C2cController {
    fn reset(&mut self, _init: &KneeState) {
        self.detector.reset(0.0);
        self.stage = Stage::Waiting;
        self.t_on_s = self.p.c2c.t_on_init_s;
        self.prev_error_deg = None;
        self.cycle = 0;
        self.burst_acc_s = 0.0;
        self.history_len = 0;
        self.restarted = false;
        self.adapt.reset();
        self.burst_pw_us = self.p.burst_pw_us;
    }

    fn update(&mut self, x: &ControlInput, out: &mut PwRequest) {
        *out = PwRequest::zero();
        out.reference_deg = self.p.target_deg;
        let t = x.t_s();
        if x.applied_pw_us.get(self.p.slot).is_some_and(|&p| p > 0.0) {
            self.burst_acc_s += x.dt_s;
        }
        if !x.angle_deg.is_finite() {
            // No angle, no decision: stay silent (the supervisor refuses output anyway).
            return;
        }
        match self.stage {
            Stage::Waiting => {
                if t >= self.p.c2c.start_delay_s {
                    self.start(x.angle_deg, t);
                }
            }
            Stage::Dose { .. } => out.cycle = self.dose_tick(x.angle_deg, t),
            Stage::Extension { t_trigger_s } => {
                let burst_over = t - t_trigger_s >= self.t_on_s;
                if let Some(CycleEvent::MaxExtension { angle_deg, .. }) =
                    self.detector.update(x.angle_deg, t, burst_over)
                {
                    out.cycle = Some(self.close_cycle(angle_deg));
                    self.stage = Stage::Flexion;
                }
            }
            Stage::Flexion => {
                if let Some(CycleEvent::MaxFlexion { angle_deg, .. }) =
                    self.detector.update(x.angle_deg, t, true)
                {
                    self.trigger(angle_deg, t);
                }
            }
        }
        // The swing died out: no turning point for restart_s → a new start burst.
        if !matches!(self.stage, Stage::Waiting | Stage::Dose { .. })
            && t - self.detector.last_event_t_s() >= self.p.c2c.restart_s
        {
            let burst_running = matches!(self.stage, Stage::Extension { t_trigger_s } if t - t_trigger_s < self.t_on_s);
            if !burst_running {
                self.trigger(x.angle_deg, t);
                self.restarted = true;
            }
        }
        match self.stage {
            Stage::Waiting => out.phase = ControllerPhase::Idle,
            Stage::Flexion => out.phase = ControllerPhase::Flexion,
            Stage::Dose {
                pw_us, t_start_s, ..
            } => {
                out.phase = ControllerPhase::Extension;
                out.flags |= request_flags::DOSE_FINDING;
                if t - t_start_s < self.p.c2c.dose_burst_s
                    && let Some(p) = out.pw_us.get_mut(self.p.slot)
                {
                    *p = pw_us.min(self.p.pw_cap_us) as f32;
                }
            }
            Stage::Extension { t_trigger_s } => {
                out.phase = ControllerPhase::Extension;
                if t - t_trigger_s < self.t_on_s
                    && let Some(p) = out.pw_us.get_mut(self.p.slot)
                {
                    *p = self.burst_pw_us.min(self.p.pw_cap_us) as f32;
                }
            }
        }
        if self.t_on_s < MIN_BURST_PULSES / self.p.frequency_hz.max(1e-9) {
            out.flags |= request_flags::BURST_TOO_SHORT;
        }
        if self.t_on_s >= self.p.c2c.t_on_max_s {
            out.flags |= request_flags::BURST_SATURATED;
        }
        if self.fallback {
            out.flags |= request_flags::FIS_FALLBACK;
        }
        if std::mem::take(&mut self.restarted) {
            out.flags |= request_flags::RESTART_BURST;
        }
    }

    fn name(&self) -> &'static str {
        "c2c"
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::rules::{RuleBase, RuleOutput};

    /// A linear PI-like stand-in for the fuzzy table: Δu = e_n (clamped).
    struct Linear;
    impl RuleBase for Linear {
        fn eval(&mut self, e: f64, _de: f64) -> RuleOutput {
            RuleOutput {
                value: e,
                fallback: false,
            }
        }
    }

    fn params() -> C2cParams {
        C2cParams {
            target_deg: 65.0,
            burst_pw_us: 150.0,
            dose_finding: false,
            pw_cap_us: 300.0,
            frequency_hz: 20.0,
            slot: 0,
            c2c: C2cConfig::default(),
        }
    }

    fn input(t_s: f64, angle_deg: f64, applied: f32) -> ControlInput {
        ControlInput {
            tick: (t_s * 100.0).round() as u64,
            t_ns: (t_s * 1e9).round() as u64,
            dt_s: 0.01,
            angle_deg,
            velocity_dps: 0.0,
            sensor_ok: true,
            applied_pw_us: [applied, 0.0, 0.0, 0.0],
        }
    }

    #[test]
    fn first_burst_starts_after_the_start_delay_and_lasts_t_on() {
        let mut c = C2cController::new(params(), Box::new(Linear));
        c.reset(&KneeState {
            angle_deg: 85.0,
            velocity_dps: 0.0,
        });
        let mut out = PwRequest::zero();
        let mut on_ticks = 0;
        for n in 0..200 {
            let t = f64::from(n) * 0.01;
            c.update(&input(t, 85.0, 0.0), &mut out);
            if t < 1.0 {
                assert_eq!(out.pw_us[0], 0.0, "nothing before start_delay_s");
            }
            if out.pw_us[0] > 0.0 {
                assert_eq!(out.pw_us[0], 150.0);
                on_ticks += 1;
            }
        }
        assert_eq!(on_ticks, 20, "T_on(0) = 0.2 s at 100 Hz");
    }

    /// Drive the controller with a swing whose extension peak is `ext(k)`.
    fn run_cycles(
        c: &mut C2cController,
        ext: impl Fn(u32) -> f64,
        cycles: u32,
    ) -> Vec<CycleRecord> {
        let mut out = PwRequest::zero();
        let mut records = Vec::new();
        let mut t = 0.0;
        // rest, then cycles of 1 s: 0.5 s extension from 100 to ext, 0.5 s flexion back to 100.
        while t < 1.0 {
            c.update(&input(t, 100.0, 0.0), &mut out);
            t += 0.01;
        }
        for k in 0..cycles {
            let e = ext(k);
            for n in 0..100 {
                let phase = f64::from(n) / 100.0;
                let a = e + (100.0 - e) * (0.5 + 0.5 * (2.0 * std::f64::consts::PI * phase).cos());
                c.update(&input(t, a, out.pw_us[0]), &mut out);
                if let Some(r) = out.cycle {
                    records.push(r);
                }
                t += 0.01;
            }
        }
        records
    }

    #[test]
    fn under_extension_lengthens_the_burst_and_over_extension_shortens_it() {
        let mut c = C2cController::new(params(), Box::new(Linear));
        c.reset(&KneeState {
            angle_deg: 100.0,
            velocity_dps: 0.0,
        });
        let recs = run_cycles(&mut c, |_| 80.0, 3);
        assert!(!recs.is_empty());
        for w in recs.windows(2) {
            assert!(
                w[1].next_burst_s > w[0].next_burst_s,
                "e > 0 → longer bursts: {recs:?}"
            );
        }
        assert!((recs[0].error_deg - 15.0).abs() < 0.5, "{recs:?}");
        let mut c = C2cController::new(params(), Box::new(Linear));
        c.reset(&KneeState {
            angle_deg: 100.0,
            velocity_dps: 0.0,
        });
        let recs = run_cycles(&mut c, |_| 40.0, 3);
        for w in recs.windows(2) {
            assert!(
                w[1].next_burst_s < w[0].next_burst_s,
                "e < 0 → shorter bursts: {recs:?}"
            );
        }
    }

    #[test]
    fn burst_is_bounded_by_t_on_max_and_flags_saturation() {
        let mut c = C2cController::new(params(), Box::new(Linear));
        c.reset(&KneeState {
            angle_deg: 100.0,
            velocity_dps: 0.0,
        });
        let recs = run_cycles(&mut c, |_| 95.0, 30);
        let last = recs.last().expect("cycles");
        assert_eq!(last.next_burst_s, C2cConfig::default().t_on_max_s);
        let mut out = PwRequest::zero();
        c.update(&input(100.0, 100.0, 0.0), &mut out);
        assert_ne!(out.flags & request_flags::BURST_SATURATED, 0);
    }

    #[test]
    fn cycle_records_count_from_one_and_carry_the_delivered_burst() {
        let mut c = C2cController::new(params(), Box::new(Linear));
        c.reset(&KneeState {
            angle_deg: 100.0,
            velocity_dps: 0.0,
        });
        let recs = run_cycles(&mut c, |_| 65.0, 4);
        assert_eq!(recs.first().map(|r| r.cycle), Some(1));
        for r in &recs {
            assert!(r.error_deg.abs() < 0.5, "{r:?}");
            // The controller sees the applied pw one tick late; the burst is 0.2 s.
            assert!((r.burst_s - 0.2).abs() <= 0.011, "{r:?}");
        }
    }

    #[test]
    fn a_dead_swing_gets_a_restart_burst() {
        let mut c = C2cController::new(params(), Box::new(Linear));
        c.reset(&KneeState {
            angle_deg: 90.0,
            velocity_dps: 0.0,
        });
        let mut out = PwRequest::zero();
        let mut bursts = 0;
        let mut was_on = false;
        let mut restarts = 0;
        for n in 0..1000 {
            let t = f64::from(n) * 0.01;
            c.update(&input(t, 90.0, 0.0), &mut out);
            let on = out.pw_us[0] > 0.0;
            if on && !was_on {
                bursts += 1;
            }
            was_on = on;
            if out.flags & request_flags::RESTART_BURST != 0 {
                restarts += 1;
            }
        }
        // Start burst at 1 s, restarts every 3 s after: 4, 7 (and 10 is outside).
        assert_eq!(bursts, 3);
        assert_eq!(restarts, 2);
    }

    #[test]
    fn nan_angle_gives_no_output() {
        let mut c = C2cController::new(params(), Box::new(Linear));
        c.reset(&KneeState {
            angle_deg: 90.0,
            velocity_dps: 0.0,
        });
        let mut out = PwRequest::zero();
        for n in 0..300 {
            c.update(&input(f64::from(n) * 0.01, f64::NAN, 0.0), &mut out);
            assert_eq!(out.pw_us[0], 0.0);
        }
    }

    /// A leg whose extension is 100 − s·T_on: a linear plant of sensitivity `s_deg_per_s`.
    fn run_linear_leg(s_deg_per_s: f64, adaptive: bool, cycles: u32) -> Vec<CycleRecord> {
        let mut p = params();
        p.c2c.adaptive = adaptive;
        // The shipped c2c-65 gains: loop gain 0.01·s per cycle, unstable above 200 deg/s.
        p.c2c.k_e_per_deg = 0.1;
        p.c2c.k_u_s = 0.1;
        let mut c = C2cController::new(p, Box::new(Linear));
        c.reset(&KneeState {
            angle_deg: 100.0,
            velocity_dps: 0.0,
        });
        let mut out = PwRequest::zero();
        let mut records = Vec::new();
        let mut t = 0.0;
        while t < 1.0 {
            c.update(&input(t, 100.0, 0.0), &mut out);
            t += 0.01;
        }
        for _ in 0..cycles {
            let e = 100.0 - s_deg_per_s * c.t_on_s();
            for n in 0..100 {
                let phase = f64::from(n) / 100.0;
                let a = e + (100.0 - e) * (0.5 + 0.5 * (2.0 * std::f64::consts::PI * phase).cos());
                c.update(&input(t, a, out.pw_us[0]), &mut out);
                if let Some(r) = out.cycle {
                    records.push(r);
                }
                t += 0.01;
            }
        }
        records
    }

    #[test]
    fn the_adaptive_gain_tames_a_strong_leg_and_the_fixed_gain_does_not() {
        // 400 deg/s: seven times the reference leg; the fixed gain overshoots every cycle.
        let fixed = run_linear_leg(400.0, false, 40);
        let adaptive = run_linear_leg(400.0, true, 40);
        let worst = |r: &[CycleRecord]| {
            r.iter()
                .skip(20)
                .map(|c| c.error_deg.abs())
                .fold(0.0, f64::max)
        };
        assert!(
            worst(&adaptive) < 0.5 * worst(&fixed),
            "adaptive {:.2} vs fixed {:.2}",
            worst(&adaptive),
            worst(&fixed)
        );
        let last = adaptive.last().expect("cycles");
        assert!(last.output_gain < 0.5, "{last:?}");
        assert!(last.sensitivity_deg_per_s < -200.0, "{last:?}");
        assert!(fixed.iter().all(|c| c.output_gain == 1.0));
    }

    #[test]
    fn adaptation_never_lengthens_the_burst_beyond_t_on_max() {
        // A very weak leg: the gain goes to its maximum, the burst to its cap and no further.
        let recs = run_linear_leg(5.0, true, 40);
        let cap = C2cConfig::default().t_on_max_s;
        assert!(recs.iter().all(|c| c.next_burst_s <= cap), "{recs:?}");
        assert!(
            recs.iter()
                .all(|c| c.output_gain <= C2cConfig::default().gain_max)
        );
    }

    #[test]
    fn update_allocates_nothing_with_adaptation() {
        let mut c = C2cController::new(params(), Box::new(Linear));
        c.reset(&KneeState {
            angle_deg: 100.0,
            velocity_dps: 0.0,
        });
        let mut out = PwRequest::zero();
        let inputs: Vec<ControlInput> = (0..5000)
            .map(|n| {
                let t = f64::from(n) * 0.01;
                let e = 60.0 + 10.0 * (f64::from(n) * 0.001).sin();
                let a = e + (100.0 - e) * (0.5 + 0.5 * (2.0 * std::f64::consts::PI * t).cos());
                input(t, if n % 997 == 0 { f64::NAN } else { a }, 0.0)
            })
            .collect();
        let (allocs, cycles) = crate::test_alloc::allocations_during(|| {
            let mut cycles = 0;
            for x in &inputs {
                c.update(x, &mut out);
                cycles += u32::from(out.cycle.is_some());
            }
            cycles
        });
        assert!(cycles > 20, "{cycles} cycles");
        assert_eq!(allocs, 0);
    }

    /// A leg that extends at (pw − 50 µs)·`deg_per_s_per_us` while stimulated and relaxes
    /// back to 90° otherwise; returns the dose records and the controller after `seconds`.
    fn run_dose(
        deg_per_s_per_us: f64,
        pw_cap_us: f64,
        seconds: u32,
    ) -> (Vec<CycleRecord>, C2cController) {
        let mut p = params();
        p.dose_finding = true;
        p.pw_cap_us = pw_cap_us;
        let mut c = C2cController::new(p, Box::new(Linear));
        c.reset(&KneeState {
            angle_deg: 90.0,
            velocity_dps: 0.0,
        });
        let mut out = PwRequest::zero();
        let mut recs = Vec::new();
        let mut angle = 90.0;
        let mut dosing = true;
        for n in 0..seconds * 100 {
            let t = f64::from(n) * 0.01;
            let applied = out.pw_us[0];
            c.update(&input(t, angle, applied), &mut out);
            if let Some(r) = out.cycle
                && r.dose_step > 0
            {
                recs.push(r);
            }
            dosing &= out.flags & request_flags::DOSE_FINDING != 0 || t < 1.0;
            if dosing {
                assert!(f64::from(out.pw_us[0]) <= pw_cap_us, "never above the cap");
            }
            let pw = f64::from(out.pw_us[0]);
            angle += if pw > 0.0 {
                -(pw - 50.0).max(0.0) * deg_per_s_per_us * 0.01
            } else {
                (90.0 - angle) * 0.01 / 0.5
            };
        }
        (recs, c)
    }

    #[test]
    fn dose_finding_climbs_until_the_knee_moves_enough() {
        // 0.3 s bursts; 30 deg wanted → (pw − 50)·k·0.3 ≥ 30 → pw ≥ 50 + 100/k.
        let (recs, c) = run_dose(2.0, 300.0, 60);
        assert!(recs.len() >= 2, "{recs:?}");
        for (i, r) in recs.iter().enumerate() {
            assert_eq!(r.dose_step as usize, i + 1);
            assert!(
                (r.burst_pw_us - (60.0 + 10.0 * i as f64)).abs() < 1e-9,
                "{r:?}"
            );
        }
        let last = recs.last().expect("steps");
        assert!(last.next_burst_s.is_finite(), "the last step ends it");
        assert!(last.error_deg >= 0.0, "{last:?}");
        assert!(recs[..recs.len() - 1].iter().all(|r| r.error_deg < 0.0));
        assert_eq!(c.burst_pw_us(), last.burst_pw_us);
        assert!(
            (c.burst_pw_us() - 100.0).abs() <= 10.0,
            "{}",
            c.burst_pw_us()
        );
        // A stronger leg needs less.
        let (_, strong) = run_dose(8.0, 300.0, 60);
        assert!(strong.burst_pw_us() < c.burst_pw_us());
    }

    #[test]
    fn dose_finding_stops_at_the_cap() {
        let (recs, c) = run_dose(0.05, 120.0, 100);
        let last = recs.last().expect("steps");
        assert!(last.error_deg < 0.0, "the weak leg never moves enough");
        assert_eq!(c.burst_pw_us(), 120.0);
        assert!(recs.iter().all(|r| r.burst_pw_us <= 120.0));
    }

    #[test]
    fn without_dose_finding_the_swing_starts_at_the_given_pulse_width() {
        let mut c = C2cController::new(params(), Box::new(Linear));
        c.reset(&KneeState {
            angle_deg: 90.0,
            velocity_dps: 0.0,
        });
        let mut out = PwRequest::zero();
        for n in 0..150 {
            c.update(&input(f64::from(n) * 0.01, 90.0, 0.0), &mut out);
            assert_eq!(out.flags & request_flags::DOSE_FINDING, 0);
        }
        assert_eq!(c.burst_pw_us(), 150.0);
    }

    #[test]
    fn trend_slope_is_least_squares() {
        assert!((slope(&[1.0, 2.0, 3.0, 4.0]) - 1.0).abs() < 1e-12);
        assert!(slope(&[1.0]).is_nan());
    }
}
