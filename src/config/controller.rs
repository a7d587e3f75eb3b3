//! `[controller]`: which controller runs and its parameters.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use super::check::Checker;

/// `controller.kind`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ControllerKind {
    /// Discrete-time cycle-to-cycle fuzzy control of the swing (thesis Ch. 6).
    C2c,
    /// Natural-trajectory fuzzy tracking (thesis Ch. 5).
    Trajectory,
    /// No stimulation: release the leg and record (pendulum test).
    #[default]
    PendulumTest,
    /// A fixed pulse-width pattern (the electrical stimulation leg test).
    StimTest,
    /// A constant pulse width (`controller.pw_us`).
    Constant,
}

impl ControllerKind {
    /// The name used in `controller.kind`.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            ControllerKind::C2c => "c2c",
            ControllerKind::Trajectory => "trajectory",
            ControllerKind::PendulumTest => "pendulum-test",
            ControllerKind::StimTest => "stim-test",
            ControllerKind::Constant => "constant",
        }
    }
}

/// `controller.c2c.form`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum C2cForm {
    /// T_on(k+1) = T_on(k) + K_u·Δu (PI-type).
    #[default]
    Incremental,
    /// T_on(k+1) = K_u_abs·(Δu + 1)/2 (PD-type).
    Absolute,
}

/// Default reference sensitivity [deg/s]: the on-line estimate on the leg the shipped c2c
/// gains were tuned on (riener plant, `leg.fmax_scale = 0.45`, 135 µs, target 65°: 52-58 deg/s
/// over fatigue and spasticity on and off; `cargo run --release --example population -- --all`).
pub const DEFAULT_SENSITIVITY_REF_DEG_PER_S: f64 = 55.0;

/// `[controller.c2c]` (models.md §6.4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct C2cConfig {
    /// Burst duration of the first cycle [s].
    pub t_on_init_s: f64,
    /// Upper bound on the burst duration [s] (also ≤ `safety.max_burst_s`).
    pub t_on_max_s: f64,
    /// Error normalisation [1/deg].
    pub k_e_per_deg: f64,
    /// Change-of-error normalisation [1/deg].
    pub k_ce_per_deg: f64,
    /// Seconds of burst per unit FLC output (incremental form) [s].
    pub k_u_s: f64,
    /// Burst length at full output (absolute form) [s].
    pub k_u_abs_s: f64,
    /// Detector hysteresis [deg].
    pub hysteresis_deg: f64,
    /// Detector minimum half-period [s].
    pub min_half_period_s: f64,
    /// The first burst starts this long after the session starts [s].
    pub start_delay_s: f64,
    /// A new start burst is issued when no turning point was confirmed for this long [s].
    pub restart_s: f64,
    /// Incremental or absolute update.
    pub form: C2cForm,
    /// Adapt the output gain to the leg (issue 12): scale the FLC output by
    /// s_ref / ŝ, ŝ the on-line estimate of d(max extension)/d(burst duration). Incremental
    /// form only; the burst stays bounded by `t_on_max_s`.
    pub adaptive: bool,
    /// |d(max extension)/d(burst duration)| of the leg the gains were tuned on [deg/s]:
    /// the sensitivity at which the gain is 1.
    pub sensitivity_ref_deg_per_s: f64,
    /// Lowest adaptive gain (strong legs) [1].
    pub gain_min: f64,
    /// Highest adaptive gain (weak legs) [1].
    pub gain_max: f64,
    /// RLS forgetting factor per informative cycle, in (0, 1] [1].
    pub forgetting: f64,
    /// A cycle informs the estimate only when its burst changed by at least this much [s].
    pub adapt_min_step_s: f64,
    /// Informative cycles before the estimate replaces the fixed gain [cycles].
    pub adapt_min_updates: u32,
    /// Find the burst pulse width with a staircase of single bursts before the controlled
    /// swing (issue 12). Only when `controller.burst_pw_us` is not given.
    pub dose_finding: bool,
    /// First (lowest) pulse width of the staircase [µs].
    pub dose_pw_start_us: f64,
    /// Pulse-width step of the staircase [µs].
    pub dose_pw_step_us: f64,
    /// Duration of each test burst [s] (a moderate burst, well below `t_on_max_s`).
    pub dose_burst_s: f64,
    /// The staircase stops at the first burst that moves the knee by at least this much [deg].
    pub dose_movement_deg: f64,
    /// Rest after each test burst, for the leg to settle [s].
    pub dose_rest_s: f64,
}

impl Default for C2cConfig {
    fn default() -> Self {
        Self {
            t_on_init_s: 0.2,
            t_on_max_s: 0.6,
            k_e_per_deg: 1.0 / 30.0,
            k_ce_per_deg: 1.0 / 15.0,
            k_u_s: 0.05,
            k_u_abs_s: 0.5,
            hysteresis_deg: 2.0,
            min_half_period_s: 0.2,
            start_delay_s: 1.0,
            restart_s: 3.0,
            form: C2cForm::Incremental,
            adaptive: true,
            sensitivity_ref_deg_per_s: DEFAULT_SENSITIVITY_REF_DEG_PER_S,
            gain_min: 0.2,
            gain_max: 2.0,
            forgetting: 0.9,
            adapt_min_step_s: 0.002,
            adapt_min_updates: 3,
            dose_finding: false,
            dose_pw_start_us: 60.0,
            dose_pw_step_us: 10.0,
            dose_burst_s: 0.3,
            dose_movement_deg: 30.0,
            dose_rest_s: 3.0,
        }
    }
}

/// `controller.trajectory.reference`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum ReferenceKind {
    /// θ_ref = θ_rest − A(t)·sin(2πt/T_n).
    #[default]
    Sine,
    /// One normalised recorded cycle, repeated at T_n.
    Pendulum,
}

/// `[controller.trajectory]` (models.md §7.3).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrajectoryConfig {
    /// Reference amplitude A [deg].
    pub amplitude_deg: f64,
    /// Natural period T_n [s]; from a simulated pendulum test when absent.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub period_s: Option<f64>,
    /// Rest angle θ_rest [deg]; from a simulated pendulum test when absent.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rest_deg: Option<f64>,
    /// Reference shape.
    pub reference: ReferenceKind,
    /// Error normalisation [1/deg].
    pub k_e_per_deg: f64,
    /// Error-rate normalisation [1/(deg/s)].
    pub k_ce_per_dps: f64,
    /// Pulse width at u = 0⁺ [µs].
    pub pw_offset_us: f64,
    /// Pulse width added at u = 1 [µs].
    pub pw_span_us: f64,
    /// Below this FLC output the pulse width is 0.
    pub u_min: f64,
    /// Rule weights, 5 rows (e: NB..PB) × 5 columns (ce: NB..PB), each in [0, 1].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub weights: Option<Vec<Vec<f64>>>,
    /// Peaks of the five e membership functions NB..PB (ascending, in [-1, 1]); the built-in
    /// rule base's -1, -0.5, 0, 0.5, 1 when absent. Ignored with `controller.fis`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub e_centres: Option<Vec<f64>>,
    /// Peaks of the five ce membership functions NB..PB, as `e_centres`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ce_centres: Option<Vec<f64>>,
    /// The five output singletons Z..VL (ascending, in [0, 1]); 0, 0.25, 0.5, 0.75, 1 when
    /// absent. Ignored with `controller.fis`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub outputs: Option<Vec<f64>>,
    /// Where this tuning came from (e.g. "hand-tuned", "moga P3 seed 1").
    pub tuning: String,
}

impl Default for TrajectoryConfig {
    fn default() -> Self {
        Self {
            amplitude_deg: 20.0,
            period_s: None,
            rest_deg: None,
            reference: ReferenceKind::Sine,
            k_e_per_deg: 1.0 / 30.0,
            k_ce_per_dps: 1.0 / 100.0,
            pw_offset_us: 100.0,
            pw_span_us: 200.0,
            u_min: 0.02,
            weights: None,
            e_centres: None,
            ce_centres: None,
            outputs: None,
            tuning: "default".to_string(),
        }
    }
}

/// `controller.stim_test.pattern`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum StimPatternKind {
    /// Evenly spaced burst levels from `pw_min_us` to `pw_max_us` (identification set).
    #[default]
    Staircase,
    /// Bursts with seeded random levels, holds and rests (validation set).
    Random,
    /// Explicit steps: `steps_us` levels, each a burst.
    Steps,
    /// One slow ramp from 0 to `pw_max_us` and back.
    Ramp,
    /// Pseudo-random binary sequence between 0 and `pw_max_us`.
    Prbs,
}

/// `[controller.stim_test]` (models.md §8.4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StimTestConfig {
    /// Pattern kind.
    pub pattern: StimPatternKind,
    /// Lowest burst level (about the recruitment threshold) [µs].
    pub pw_min_us: f64,
    /// Highest burst level [µs]; must not exceed `safety.pw_max_us`.
    pub pw_max_us: f64,
    /// Number of bursts (staircase, random).
    pub bursts: u32,
    /// Ramp up / ramp down time of each burst [s].
    pub ramp_s: f64,
    /// Hold time of each burst at its level [s].
    pub hold_s: f64,
    /// Rest between bursts [s].
    pub rest_s: f64,
    /// Explicit levels for `steps` [µs].
    pub steps_us: Vec<f64>,
    /// PRBS bit duration [s].
    pub bit_s: f64,
    /// PRBS register length (sequence length 2^order − 1 bits), 3..=16.
    pub prbs_order: u8,
    /// Random-pattern hold range [s].
    pub hold_range_s: [f64; 2],
    /// Random-pattern rest range [s].
    pub rest_range_s: [f64; 2],
    /// Seed of the random pattern and the PRBS register.
    pub seed: u64,
    /// Wait before the first burst [s].
    pub start_delay_s: f64,
    /// Repeat the pattern until the session ends.
    pub repeat: bool,
}

impl Default for StimTestConfig {
    fn default() -> Self {
        // models.md §8.4: 6 bursts, 0.2 s ramp up, 1.5 s hold, 0.2 s ramp down, 3.1 s rest.
        Self {
            pattern: StimPatternKind::Staircase,
            pw_min_us: 100.0,
            pw_max_us: 300.0,
            bursts: 6,
            ramp_s: 0.2,
            hold_s: 1.5,
            rest_s: 3.1,
            steps_us: Vec::new(),
            bit_s: 0.2,
            prbs_order: 7,
            hold_range_s: [0.3, 1.5],
            rest_range_s: [2.0, 4.0],
            seed: 1,
            start_delay_s: 1.0,
            repeat: false,
        }
    }
}

/// c2c burst pulse width when `controller.burst_pw_us` is absent and no dose finding runs [µs].
pub const DEFAULT_BURST_PW_US: f64 = 150.0;

/// `[controller]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerConfig {
    /// Controller kind.
    pub kind: ControllerKind,
    /// c2c target extension angle θ_d [deg] (65 steady swinging, 10 full extension).
    pub target_deg: f64,
    /// Pulse width of `constant` [µs].
    pub pw_us: f64,
    /// Burst pulse width of `c2c` [µs]; [`DEFAULT_BURST_PW_US`] when absent. Given
    /// explicitly, it disables `controller.c2c.dose_finding`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub burst_pw_us: Option<f64>,
    /// A MATLAB `.fis` or fuzzylite `.fll` file replacing the controller's built-in rule base,
    /// relative to the configuration file.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fis: Option<PathBuf>,
    /// c2c parameters.
    pub c2c: C2cConfig,
    /// Trajectory parameters.
    pub trajectory: TrajectoryConfig,
    /// Stim-test pattern.
    pub stim_test: StimTestConfig,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        Self {
            kind: ControllerKind::PendulumTest,
            target_deg: 65.0,
            pw_us: 0.0,
            burst_pw_us: None,
            fis: None,
            c2c: C2cConfig::default(),
            trajectory: TrajectoryConfig::default(),
            stim_test: StimTestConfig::default(),
        }
    }
}

impl ControllerConfig {
    pub(crate) fn check(&self, c: &mut Checker, pw_max_us: f64, max_burst_s: f64) {
        c.range("controller.target_deg", self.target_deg, 0.0, 120.0, " deg");
        c.range("controller.pw_us", self.pw_us, 0.0, 500.0, " us");
        if self.kind == ControllerKind::Constant {
            c.at_most(
                "controller.pw_us",
                self.pw_us,
                pw_max_us,
                " us",
                "safety.pw_max_us",
            );
        }
        let burst_pw_us = self.burst_pw_us.unwrap_or(DEFAULT_BURST_PW_US);
        c.range("controller.burst_pw_us", burst_pw_us, 0.0, 500.0, " us");
        if self.kind == ControllerKind::C2c {
            c.at_most(
                "controller.burst_pw_us",
                burst_pw_us,
                pw_max_us,
                " us",
                "safety.pw_max_us",
            );
        }
        self.check_c2c(c, max_burst_s);
        self.check_trajectory(c, pw_max_us);
        self.check_stim_test(c, pw_max_us);
    }

    fn check_c2c(&self, c: &mut Checker, max_burst_s: f64) {
        let p = &self.c2c;
        c.range("controller.c2c.t_on_max_s", p.t_on_max_s, 0.01, 10.0, " s");
        if self.kind == ControllerKind::C2c {
            c.at_most(
                "controller.c2c.t_on_max_s",
                p.t_on_max_s,
                max_burst_s,
                " s",
                "safety.max_burst_s",
            );
        }
        c.range(
            "controller.c2c.t_on_init_s",
            p.t_on_init_s,
            0.0,
            p.t_on_max_s,
            " s",
        );
        c.range(
            "controller.c2c.k_e_per_deg",
            p.k_e_per_deg,
            1e-4,
            10.0,
            " /deg",
        );
        c.range(
            "controller.c2c.k_ce_per_deg",
            p.k_ce_per_deg,
            0.0,
            10.0,
            " /deg",
        );
        c.range("controller.c2c.k_u_s", p.k_u_s, 0.0, 2.0, " s");
        c.range("controller.c2c.k_u_abs_s", p.k_u_abs_s, 0.0, 10.0, " s");
        c.range(
            "controller.c2c.hysteresis_deg",
            p.hysteresis_deg,
            0.1,
            20.0,
            " deg",
        );
        c.range(
            "controller.c2c.min_half_period_s",
            p.min_half_period_s,
            0.0,
            5.0,
            " s",
        );
        c.range(
            "controller.c2c.start_delay_s",
            p.start_delay_s,
            0.0,
            600.0,
            " s",
        );
        c.range("controller.c2c.restart_s", p.restart_s, 0.5, 600.0, " s");
        self.check_c2c_adaptation(c);
    }

    fn check_c2c_adaptation(&self, c: &mut Checker) {
        let p = &self.c2c;
        c.range(
            "controller.c2c.sensitivity_ref_deg_per_s",
            p.sensitivity_ref_deg_per_s,
            1.0,
            10_000.0,
            " deg/s",
        );
        c.range("controller.c2c.gain_min", p.gain_min, 0.01, 1.0, "");
        c.range("controller.c2c.gain_max", p.gain_max, 1.0, 10.0, "");
        c.range("controller.c2c.forgetting", p.forgetting, 0.5, 1.0, "");
        c.range(
            "controller.c2c.adapt_min_step_s",
            p.adapt_min_step_s,
            1e-4,
            1.0,
            " s",
        );
        c.range(
            "controller.c2c.adapt_min_updates",
            f64::from(p.adapt_min_updates),
            1.0,
            1000.0,
            "",
        );
        c.range(
            "controller.c2c.dose_pw_start_us",
            p.dose_pw_start_us,
            0.0,
            500.0,
            " us",
        );
        c.range(
            "controller.c2c.dose_pw_step_us",
            p.dose_pw_step_us,
            1.0,
            100.0,
            " us",
        );
        c.range(
            "controller.c2c.dose_burst_s",
            p.dose_burst_s,
            0.05,
            p.t_on_max_s,
            " s",
        );
        c.range(
            "controller.c2c.dose_movement_deg",
            p.dose_movement_deg,
            1.0,
            120.0,
            " deg",
        );
        c.range("controller.c2c.dose_rest_s", p.dose_rest_s, 0.5, 60.0, " s");
    }

    fn check_trajectory(&self, c: &mut Checker, pw_max_us: f64) {
        let p = &self.trajectory;
        c.range(
            "controller.trajectory.amplitude_deg",
            p.amplitude_deg,
            0.0,
            60.0,
            " deg",
        );
        if let Some(t) = p.period_s {
            c.range("controller.trajectory.period_s", t, 0.3, 5.0, " s");
        }
        if let Some(r) = p.rest_deg {
            c.range("controller.trajectory.rest_deg", r, 30.0, 120.0, " deg");
        }
        c.range(
            "controller.trajectory.k_e_per_deg",
            p.k_e_per_deg,
            1e-4,
            10.0,
            " /deg",
        );
        c.range(
            "controller.trajectory.k_ce_per_dps",
            p.k_ce_per_dps,
            0.0,
            10.0,
            " /(deg/s)",
        );
        c.range(
            "controller.trajectory.pw_offset_us",
            p.pw_offset_us,
            0.0,
            500.0,
            " us",
        );
        c.range(
            "controller.trajectory.pw_span_us",
            p.pw_span_us,
            0.0,
            500.0,
            " us",
        );
        if self.kind == ControllerKind::Trajectory {
            c.at_most(
                "controller.trajectory.pw_span_us",
                p.pw_offset_us + p.pw_span_us,
                pw_max_us,
                " us (pw_offset_us + pw_span_us)",
                "safety.pw_max_us",
            );
        }
        c.range("controller.trajectory.u_min", p.u_min, 0.0, 1.0, "");
        if let Some(w) = &p.weights {
            if w.len() != 5 || w.iter().any(|row| row.len() != 5) {
                c.fail(
                    "controller.trajectory.weights",
                    "a 5 x 5 table (rows e NB..PB, columns ce NB..PB)",
                    format!("{} rows", w.len()),
                );
            } else if let Some(bad) = w
                .iter()
                .flatten()
                .find(|x| !(x.is_finite() && (0.0..=1.0).contains(*x)))
            {
                c.fail(
                    "controller.trajectory.weights",
                    "weights from 0 to 1",
                    format!("{bad}"),
                );
            }
        }
        let ordered = [
            ("controller.trajectory.e_centres", &p.e_centres, -1.0),
            ("controller.trajectory.ce_centres", &p.ce_centres, -1.0),
            ("controller.trajectory.outputs", &p.outputs, 0.0),
        ];
        for (key, v, lo) in ordered {
            if let Some(v) = v {
                check_ascending_five(c, key, v, lo);
            }
        }
    }

    fn check_stim_test(&self, c: &mut Checker, pw_max_us: f64) {
        let p = &self.stim_test;
        c.range(
            "controller.stim_test.pw_min_us",
            p.pw_min_us,
            0.0,
            500.0,
            " us",
        );
        c.range(
            "controller.stim_test.pw_max_us",
            p.pw_max_us,
            p.pw_min_us,
            500.0,
            " us",
        );
        if self.kind == ControllerKind::StimTest {
            c.at_most(
                "controller.stim_test.pw_max_us",
                p.pw_max_us,
                pw_max_us,
                " us",
                "safety.pw_max_us",
            );
            for (i, s) in p.steps_us.iter().enumerate() {
                c.range(
                    &format!("controller.stim_test.steps_us[{i}]"),
                    *s,
                    0.0,
                    pw_max_us,
                    " us",
                );
            }
            if p.pattern == StimPatternKind::Steps && p.steps_us.is_empty() {
                c.fail(
                    "controller.stim_test.steps_us",
                    "at least one level for pattern = \"steps\"",
                    "an empty list",
                );
            }
        }
        c.range(
            "controller.stim_test.bursts",
            f64::from(p.bursts),
            1.0,
            1000.0,
            "",
        );
        c.range("controller.stim_test.ramp_s", p.ramp_s, 0.0, 10.0, " s");
        c.range("controller.stim_test.hold_s", p.hold_s, 0.0, 10.0, " s");
        c.range("controller.stim_test.rest_s", p.rest_s, 0.0, 60.0, " s");
        c.range("controller.stim_test.bit_s", p.bit_s, 0.01, 10.0, " s");
        c.range(
            "controller.stim_test.prbs_order",
            f64::from(p.prbs_order),
            3.0,
            16.0,
            "",
        );
        let [h0, h1] = p.hold_range_s;
        if !(h0.is_finite() && h1.is_finite() && 0.0 <= h0 && h0 <= h1 && h1 <= 10.0) {
            c.fail(
                "controller.stim_test.hold_range_s",
                "[min, max] with 0 <= min <= max <= 10 s",
                format!("[{h0}, {h1}]"),
            );
        }
        let [r0, r1] = p.rest_range_s;
        if !(r0.is_finite() && r1.is_finite() && 0.0 <= r0 && r0 <= r1 && r1 <= 60.0) {
            c.fail(
                "controller.stim_test.rest_range_s",
                "[min, max] with 0 <= min <= max <= 60 s",
                format!("[{r0}, {r1}]"),
            );
        }
        c.range(
            "controller.stim_test.start_delay_s",
            p.start_delay_s,
            0.0,
            600.0,
            " s",
        );
    }
}

/// `v` is five strictly ascending values within [`lo`, 1] (membership-function peaks or
/// output singletons).
fn check_ascending_five(c: &mut Checker, key: &str, v: &[f64], lo: f64) {
    let expected = format!("5 strictly ascending values from {lo} to 1");
    let in_range = v.iter().all(|x| x.is_finite() && (lo..=1.0).contains(x));
    if v.len() != 5 || !in_range || v.windows(2).any(|w| w[1] <= w[0]) {
        c.fail(key, expected, format!("{v:?}"));
    }
}
