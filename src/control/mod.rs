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

mod adapt;
mod c2c;
mod cycle;
mod rules;
mod simple;
mod trajectory;

pub use adapt::{AdaptState, SensitivityEstimator};
pub use c2c::{C2cController, C2cParams};
pub use cycle::{CycleDetector, CycleEvent, DetectorConfig};
pub use rules::{FisRules, RuleBase, RuleOutput};
pub use simple::{
    ConstantController, CycleTracker, PendulumTest, Segment, StimTest, StimTestPattern, prbs_bits,
};
pub use trajectory::{NaturalSwing, TrajectoryController, TrajectoryParams};

use crate::config::{MAX_CHANNELS, StimTestConfig};
use crate::fuzzy::Fis;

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

impl ControllerPhase {
    /// Every phase with its snake_case name, in value order: the one table of these names.
    pub const ALL: [(ControllerPhase, &'static str); 6] = [
        (ControllerPhase::Idle, "idle"),
        (ControllerPhase::Flexion, "flexion"),
        (ControllerPhase::Extension, "extension"),
        (ControllerPhase::Tracking, "tracking"),
        (ControllerPhase::Pattern, "pattern"),
        (ControllerPhase::Done, "done"),
    ];

    /// The phase of a recorded value; `None` for a value no phase has.
    #[must_use]
    pub fn from_u8(v: u8) -> Option<Self> {
        Self::ALL.iter().map(|(p, _)| *p).find(|p| *p as u8 == v)
    }

    /// The snake_case name.
    #[must_use]
    pub fn name(self) -> &'static str {
        Self::ALL[self as usize].1
    }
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
    /// c2c adaptive gain: estimate of d(max extension)/d(burst duration) [deg/s] (NaN when
    /// not estimated).
    pub sensitivity_deg_per_s: f64,
    /// c2c adaptive gain: factor applied to the FLC output this cycle (1 = fixed gain; NaN
    /// for other controllers).
    pub output_gain: f64,
    /// c2c: pulse width of the bursts [µs] (the dose found by the staircase, once found;
    /// NaN for other controllers).
    pub burst_pw_us: f64,
    /// 0 for a swing cycle; n for step n of the c2c dose-finding staircase, whose record
    /// holds the start angle (`max_flexion_deg`), the furthest extension (`max_extension_deg`),
    /// movement − wanted movement (`error_deg`), the delivered burst, and `next_burst_s` set
    /// only on the step that ended the staircase.
    pub dose_step: u32,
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
    /// c2c: the dose-finding staircase is running (test bursts, not the controlled swing).
    pub const DOSE_FINDING: u32 = 1 << 4;

    /// Every flag with its snake_case name, in bit order: the one table of these names.
    pub const ALL: [(u32, &str); 5] = [
        (FIS_FALLBACK, "fis_fallback"),
        (BURST_TOO_SHORT, "burst_too_short"),
        (BURST_SATURATED, "burst_saturated"),
        (RESTART_BURST, "restart_burst"),
        (DOSE_FINDING, "dose_finding"),
    ];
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

/// Why a rule base cannot drive a controller.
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

/// Check a parsed rule base for a swinging controller and prepare it: two inputs and one output;
/// the fallback when no rule fires is 0 (no stimulation / no change) whatever the file says
/// (models.md §4); `weights` (the trajectory controller's rule weights) replace the file's.
/// `name` is the file's name for messages.
pub fn rule_base(
    fis: Fis,
    name: &str,
    weights: Option<&[f64]>,
) -> Result<Fis, ControllerBuildError> {
    let rb = |message: String| ControllerBuildError::RuleBase { message };
    FisRules::check_shape(&fis).map_err(|m| rb(format!("{name}: {m}")))?;
    let mut fis = fis
        .with_fallback(0, 0.0)
        .map_err(|e| rb(format!("{name}: {e}")))?;
    if let Some(w) = weights {
        fis = fis
            .with_rule_weights(w)
            .map_err(|e| rb(format!("{name} with controller.trajectory.weights: {e}")))?;
    }
    Ok(fis)
}

/// What a controller is built from: typed parameters and checked rule bases (the session
/// plan fills it; nothing here reads a file or a configuration).
#[derive(Debug, Clone)]
pub enum ControllerPlan {
    /// `pendulum-test`: release and record, never stimulate.
    PendulumTest,
    /// `constant`: `pw_us` on the quadriceps slot.
    Constant {
        /// Pulse width [µs].
        pw_us: f64,
        /// Channel slot of the quadriceps.
        slot: usize,
    },
    /// `stim-test`: a fixed pulse-width pattern.
    StimTest {
        /// `[controller.stim_test]`.
        test: StimTestConfig,
        /// Channel slot of the quadriceps.
        slot: usize,
    },
    /// `c2c`: the cycle-to-cycle controller.
    C2c {
        /// Its parameters.
        params: C2cParams,
        /// Its rule base (checked by [`rule_base`]).
        rules: Fis,
    },
    /// `trajectory`: natural-trajectory tracking.
    Trajectory {
        /// Its parameters (θ_rest and T_n resolved).
        params: TrajectoryParams,
        /// Its rule base (checked by [`rule_base`], weights applied).
        rules: Fis,
    },
}

impl ControllerPlan {
    /// The controller's name, as in `controller.kind`.
    #[must_use]
    pub fn name(&self) -> &'static str {
        match self {
            ControllerPlan::PendulumTest => "pendulum-test",
            ControllerPlan::Constant { .. } => "constant",
            ControllerPlan::StimTest { .. } => "stim-test",
            ControllerPlan::C2c { .. } => "c2c",
            ControllerPlan::Trajectory { .. } => "trajectory",
        }
    }
}

/// Build the controller of `plan` (its rule base was checked when the plan was made).
#[must_use]
pub fn build(plan: &ControllerPlan) -> Box<dyn Controller> {
    match plan {
        ControllerPlan::PendulumTest => Box::new(PendulumTest::new()),
        ControllerPlan::Constant { pw_us, slot } => {
            Box::new(ConstantController::new(*pw_us, *slot))
        }
        ControllerPlan::StimTest { test, slot } => Box::new(StimTest::new(test, *slot)),
        ControllerPlan::C2c { params, rules } => Box::new(C2cController::new(
            params.clone(),
            Box::new(FisRules::new(rules.clone())),
        )),
        ControllerPlan::Trajectory { params, rules } => Box::new(TrajectoryController::new(
            params.clone(),
            Box::new(FisRules::new(rules.clone())),
        )),
    }
}
