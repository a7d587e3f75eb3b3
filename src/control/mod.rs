//! Controllers: the `update` step of the loop (ros2_control's controller interface).
//!
//! A controller turns the conditioned knee state of one tick into a stimulation *request*.
//! It is given time (tick, `t_ns`, `dt_s`) and never reads a clock; it knows nothing about
//! devices. Its output is a [`PwRequest`], which only the safety supervisor can turn into a
//! command for a stimulator — no controller can bypass it.
//!
//! Invariants: `update` allocates nothing, takes no lock and never panics on any input
//! (NaN angles included); the same inputs give bit-identical outputs (replay `verify`).
//!
//! Units: angles in degrees (0 = full extension, positive = flexion), rates in deg/s,
//! pulse width in µs, current in mA, frequency in Hz, time in s or ns as the name says.

mod c2c;
mod cycle;
mod rules;
mod simple;
mod trajectory;

pub use c2c::{C2cController, C2cParams};
pub use cycle::{CycleDetector, CycleEvent, DetectorConfig};
pub use rules::{FisRules, RuleBase, RuleOutput};
pub use simple::{
    ConstantController, CycleTracker, PendulumTest, Segment, StimTest, StimTestPattern, prbs_bits,
};
pub use trajectory::{NaturalSwing, TrajectoryController, TrajectoryParams};

use crate::config::MAX_CHANNELS;

/// What a controller sees each tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlInput {
    /// Tick index since session start.
    pub tick: u64,
    /// Time since session start [ns] (monotonic, or virtual in `simulate`/replay).
    pub t_ns: u64,
    /// Nominal loop period [s].
    pub dt_s: f64,
    /// Filtered knee flexion angle [deg]; NaN when no valid sample exists yet.
    pub angle_deg: f64,
    /// Knee angular velocity [deg/s], from the filtered angle.
    pub velocity_dps: f64,
    /// True when the sensor delivered a fresh, plausible sample for this tick.
    pub sensor_ok: bool,
    /// Pulse width the supervisor actually applied on the previous tick [µs], per channel
    /// slot. Controllers use it to account delivered stimulation (`burst_s`).
    pub applied_pw_us: [f32; MAX_CHANNELS],
}

impl ControlInput {
    /// Time since session start [s].
    #[must_use]
    pub fn t_s(&self) -> f64 {
        self.t_ns as f64 * 1e-9
    }
}

/// Controller phase, recorded in `/fesd/state` (`controller_phase`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[repr(u8)]
pub enum ControllerPhase {
    /// Not stimulating and not tracking anything (pendulum test, start delay).
    #[default]
    Idle = 0,
    /// Flexion stage: the leg falls under gravity with zero output (c2c).
    Flexion = 1,
    /// Extension stage: stimulation allowed (c2c burst window).
    Extension = 2,
    /// Tracking a reference trajectory.
    Tracking = 3,
    /// Running a fixed test pattern (stim-test, constant).
    Pattern = 4,
    /// The controller finished its pattern or was told to stop.
    Done = 5,
}

/// One completed swing cycle (`/fesd/cycle`).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct CycleRecord {
    /// Cycle index, 1 for the first completed cycle.
    pub cycle: u32,
    /// Maximum flexion (largest angle) that started the cycle [deg].
    pub max_flexion_deg: f64,
    /// Maximum extension (smallest angle) reached in the cycle [deg].
    pub max_extension_deg: f64,
    /// Cycle error [deg] (c2c: max extension − target; trajectory: RMS tracking error;
    /// NaN for controllers without a target).
    pub error_deg: f64,
    /// Stimulation time actually delivered in the cycle (applied PW > 0) [s].
    pub burst_s: f64,
    /// Burst duration the controller will use in the next cycle [s] (NaN if none).
    pub next_burst_s: f64,
    /// c2c online fatigue indicator: slope of the burst duration over the last 10 cycles
    /// [s per cycle]; rising at constant error means the muscle tires (NaN until known).
    pub t_on_trend_s_per_cycle: f64,
}

/// Flags a controller raises in its request (bit set, recorded).
pub mod request_flags {
    /// Every relevant fuzzy rule was pruned or silent; the fallback output was used.
    pub const FIS_FALLBACK: u32 = 1 << 0;
    /// c2c: the burst is shorter than three pulse periods (not physically meaningful).
    pub const BURST_TOO_SHORT: u32 = 1 << 1;
    /// c2c: the burst duration is at its upper bound (pulse-width saturation warning).
    pub const BURST_SATURATED: u32 = 1 << 2;
    /// c2c: a restart burst was issued because the swing died out.
    pub const RESTART_BURST: u32 = 1 << 3;
}

/// A controller's output for one tick: what it would like the stimulator to do.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PwRequest {
    /// Requested pulse width per channel slot [µs] (slot i = `stimulator.channels[i]`).
    pub pw_us: [f32; MAX_CHANNELS],
    /// Requested current per channel slot [mA].
    pub current_ma: [f32; MAX_CHANNELS],
    /// Requested pulse frequency [Hz].
    pub frequency_hz: f32,
    /// The reference the controller tracks [deg] (trajectory reference, c2c target), or NaN.
    pub reference_deg: f64,
    /// Controller phase for telemetry.
    pub phase: ControllerPhase,
    /// [`request_flags`] raised this tick.
    pub flags: u32,
    /// A cycle completed on this tick.
    pub cycle: Option<CycleRecord>,
}

impl PwRequest {
    /// A request for no stimulation at all.
    #[must_use]
    pub const fn zero() -> Self {
        Self {
            pw_us: [0.0; MAX_CHANNELS],
            current_ma: [0.0; MAX_CHANNELS],
            frequency_hz: 0.0,
            reference_deg: f64::NAN,
            phase: ControllerPhase::Idle,
            flags: 0,
            cycle: None,
        }
    }
}

impl Default for PwRequest {
    fn default() -> Self {
        Self::zero()
    }
}

/// The knee state a controller is reset to when a session starts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KneeState {
    /// Knee flexion angle [deg].
    pub angle_deg: f64,
    /// Knee angular velocity [deg/s].
    pub velocity_dps: f64,
}

/// The controller interface: `reset` once at start-up, then `update` every tick.
///
/// `update` must overwrite every field of `out` it is responsible for; the loop resets `out`
/// to [`PwRequest::zero`] before each call.
pub trait Controller: Send {
    /// Prepare for a session starting from `init`.
    fn reset(&mut self, init: &KneeState);
    /// Compute this tick's request.
    fn update(&mut self, x: &ControlInput, out: &mut PwRequest);
    /// Short name, as in `controller.kind`.
    fn name(&self) -> &'static str;
}

/// The built-in c2c rule base (models.md §6.3), compiled in from `config/fis/`.
pub const C2C_DEFAULT_FIS: &str = include_str!("../../config/fis/c2c-default.fis");
/// The built-in trajectory rule base (models.md §7.2), compiled in from `config/fis/`.
pub const TRAJECTORY_DEFAULT_FIS: &str = include_str!("../../config/fis/trajectory-default.fis");

/// Why a controller could not be built from the configuration.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControllerBuildError {
    /// The rule base (built-in or `controller.fis`) could not be used.
    #[error("controller.fis: {message}")]
    RuleBase {
        /// One line saying what is wrong with which file.
        message: String,
    },
    /// The trajectory controller needs θ_rest and T_n and could not derive them.
    #[error("controller.trajectory: {message}; set controller.trajectory.rest_deg and period_s")]
    NaturalSwing {
        /// Why the simulated pendulum test failed.
        message: String,
    },
}

/// Load the rule base: the user's `controller.fis` or the built-in one; the fallback when no
/// rule fires is 0 (no stimulation / no change) whatever the file says (models.md §4).
fn rule_base(
    cfg: &crate::config::Config,
    builtin: &str,
    builtin_name: &str,
    weights: Option<&[f64]>,
) -> Result<rules::FisRules, ControllerBuildError> {
    let rb = |message: String| ControllerBuildError::RuleBase { message };
    let fis = match cfg.controller_fis_path() {
        Some(path) => crate::fuzzy::load_path(&path).map_err(|e| rb(e.to_string()))?,
        None => crate::fuzzy::parse_fis(builtin, builtin_name).map_err(|e| rb(e.to_string()))?,
    };
    let name = cfg
        .controller_fis_path()
        .map_or_else(|| builtin_name.to_string(), |p| p.display().to_string());
    rules::FisRules::check_shape(&fis).map_err(|m| rb(format!("{name}: {m}")))?;
    let mut fis = fis
        .with_fallback(0, 0.0)
        .map_err(|e| rb(format!("{name}: {e}")))?;
    if let Some(w) = weights {
        fis = fis
            .with_rule_weights(w)
            .map_err(|e| rb(format!("{name} with controller.trajectory.weights: {e}")))?;
    }
    Ok(rules::FisRules::new(fis))
}

/// θ_rest and T_n for the trajectory reference: from `[controller.trajectory]`, else from a
/// simulated pendulum test of the configured plant (models.md §7.1, §7.3).
pub fn natural_swing(cfg: &crate::config::Config) -> Result<NaturalSwing, ControllerBuildError> {
    let t = &cfg.controller.trajectory;
    if let (Some(rest_deg), Some(period_s)) = (t.rest_deg, t.period_s) {
        return Ok(NaturalSwing { rest_deg, period_s });
    }
    let sim = crate::model::analysis::simulate_pendulum_test(
        cfg,
        &crate::model::analysis::PendulumTest::default(),
    )
    .map_err(|e| ControllerBuildError::NaturalSwing {
        message: format!("simulated pendulum test failed: {e}"),
    })?;
    let period_s = match t.period_s.or(sim.period_s()) {
        Some(p) => p,
        None => {
            return Err(ControllerBuildError::NaturalSwing {
                message: "the simulated pendulum test shows fewer than two swing cycles"
                    .to_string(),
            });
        }
    };
    Ok(NaturalSwing {
        rest_deg: t.rest_deg.unwrap_or(sim.rest_deg()),
        period_s,
    })
}

/// Build the controller of `cfg`.
pub fn build(cfg: &crate::config::Config) -> Result<Box<dyn Controller>, ControllerBuildError> {
    use crate::config::ControllerKind;
    let slot = cfg.quadriceps_slot();
    Ok(match cfg.controller.kind {
        ControllerKind::PendulumTest => Box::new(PendulumTest::new()),
        ControllerKind::Constant => Box::new(ConstantController::new(cfg.controller.pw_us, slot)),
        ControllerKind::StimTest => Box::new(StimTest::new(&cfg.controller.stim_test, slot)),
        ControllerKind::C2c => {
            let rules = rule_base(
                cfg,
                C2C_DEFAULT_FIS,
                "<built-in config/fis/c2c-default.fis>",
                None,
            )?;
            Box::new(C2cController::new(
                C2cParams {
                    target_deg: cfg.controller.target_deg,
                    burst_pw_us: cfg.controller.burst_pw_us,
                    frequency_hz: cfg.stimulator.frequency_hz,
                    slot,
                    c2c: cfg.controller.c2c.clone(),
                },
                Box::new(rules),
            ))
        }
        ControllerKind::Trajectory => {
            let t = &cfg.controller.trajectory;
            let weights: Option<Vec<f64>> = t
                .weights
                .as_ref()
                .map(|w| w.iter().flatten().copied().collect());
            let rules = rule_base(
                cfg,
                TRAJECTORY_DEFAULT_FIS,
                "<built-in config/fis/trajectory-default.fis>",
                weights.as_deref(),
            )?;
            Box::new(TrajectoryController::new(
                TrajectoryParams {
                    swing: natural_swing(cfg)?,
                    amplitude_deg: t.amplitude_deg,
                    k_e_per_deg: t.k_e_per_deg,
                    k_ce_per_dps: t.k_ce_per_dps,
                    pw_offset_us: t.pw_offset_us,
                    pw_span_us: t.pw_span_us,
                    u_min: t.u_min,
                    slot,
                },
                Box::new(rules),
            ))
        }
    })
}
