//! The per-tick record: everything one tick read and did, in one `Copy` value (copper's
//! CopperList). Which fields are the tick's inputs (what replay feeds back) and which are its
//! outputs (what replay compares) is listed in [`super::Pipeline`]'s module doc.

use crate::config::MAX_CHANNELS;
use crate::control::CycleRecord;
use crate::devices::{FrameLog, SampleBuf};

use super::PolicyStop;

/// An operator command that reached the loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[repr(u8)]
pub enum OperatorCmd {
    /// Nothing.
    #[default]
    None = 0,
    /// Normal stop: ramp down, then Stop.
    Stop = 1,
    /// Emergency stop: zero at once.
    EmergencyStop = 2,
}

impl OperatorCmd {
    /// Every command with its snake_case name, in value order: the one table of these names.
    pub const ALL: [(OperatorCmd, &'static str); 3] = [
        (OperatorCmd::None, "none"),
        (OperatorCmd::Stop, "stop"),
        (OperatorCmd::EmergencyStop, "emergency_stop"),
    ];

    /// Decode the value stored in the command cell.
    #[must_use]
    pub fn from_u8(v: u8) -> Self {
        match v {
            1 => OperatorCmd::Stop,
            2 => OperatorCmd::EmergencyStop,
            _ => OperatorCmd::None,
        }
    }
}

/// One tick, as the rt thread hands it to the telemetry threads.
#[derive(Debug, Clone, Copy)]
pub struct TickRecord {
    /// Tick index since session start.
    pub tick: u64,
    /// Time since session start [ns] (monotonic; virtual in `simulate` and replay).
    pub t_ns: u64,
    /// Filtered knee angle [deg].
    pub knee_angle_deg: f64,
    /// Knee velocity [deg/s].
    pub knee_velocity_dps: f64,
    /// Newest accepted calibrated angle, unfiltered [deg].
    pub raw_angle_deg: f64,
    /// Newest raw adapter value (counts or mV) of this tick.
    pub sensor_raw: f64,
    /// Age of the newest valid sample [ms] (infinite before the first).
    pub sensor_age_ms: f32,
    /// Controller's requested pulse width per slot [µs].
    pub pw_cmd_us: [f32; MAX_CHANNELS],
    /// Pulse width applied after the supervisor per slot [µs].
    pub pw_us: [f32; MAX_CHANNELS],
    /// Current applied per slot [mA].
    pub current_ma: [f32; MAX_CHANNELS],
    /// Pulse frequency applied [Hz].
    pub frequency_hz: f32,
    /// Controller reference [deg] (trajectory reference, c2c target) or NaN.
    pub reference_deg: f64,
    /// Simulated quadriceps moment [N·m]; NaN on hardware.
    pub active_moment_nm: f64,
    /// Simulated true knee angle [deg]; NaN on hardware.
    pub true_angle_deg: f64,
    /// Simulated muscle fitness; NaN on hardware.
    pub fitness: f64,
    /// Wake-up latency of this tick [µs]; 0 on a virtual clock.
    pub wake_latency_us: f32,
    /// Duration of this tick's work [µs]; 0 on a virtual clock.
    pub exec_us: f32,
    /// Latched supervisor faults.
    pub fault_flags: u32,
    /// Supervisor event bits of this tick.
    pub safety_events: u32,
    /// Controller flags of this tick.
    pub controller_flags: u32,
    /// Controller phase.
    pub controller_phase: u8,
    /// Supervisor state.
    pub supervisor_state: u8,
    /// Input: the operator command seen on this tick.
    pub operator: OperatorCmd,
    /// Input: the loop's own stop request on this tick (session end, ramp-down bound).
    pub policy_stop: PolicyStop,
    /// Input: fault bits found outside the step and latched before it (heartbeat, recorder,
    /// loop stall).
    pub external_faults: u32,
    /// Input: the goniometer's error code on this tick (`GonioFault::code`, 0 = none).
    pub gonio_fault: u8,
    /// Input: the stimulator answered healthy on this tick.
    pub stim_healthy: bool,
    /// Input: the stimulator's fault code on this tick (`StimFault::code`, 0 = none).
    pub stim_fault: u8,
    /// Overruns so far.
    pub overruns: u32,
    /// Deadlines missed so far (woke later than one period).
    pub missed_deadlines: u32,
    /// Records the rt thread could not queue for the recorder so far.
    pub queue_drops: u32,
    /// Records the rt thread could not queue for the live bridge so far.
    pub live_drops: u32,
    /// Goniometer samples drained this tick (`/fesd/sensor/raw`).
    pub samples: SampleBuf,
    /// Stimulator frames of this tick (`/fesd/stim/tx`, `/fesd/stim/rx`).
    pub frames: FrameLog,
    /// A swing cycle completed on this tick.
    pub cycle: Option<CycleRecord>,
}

impl Default for TickRecord {
    fn default() -> Self {
        Self {
            tick: 0,
            t_ns: 0,
            knee_angle_deg: f64::NAN,
            knee_velocity_dps: 0.0,
            raw_angle_deg: f64::NAN,
            sensor_raw: f64::NAN,
            sensor_age_ms: f32::INFINITY,
            pw_cmd_us: [0.0; MAX_CHANNELS],
            pw_us: [0.0; MAX_CHANNELS],
            current_ma: [0.0; MAX_CHANNELS],
            frequency_hz: 0.0,
            reference_deg: f64::NAN,
            active_moment_nm: f64::NAN,
            true_angle_deg: f64::NAN,
            fitness: f64::NAN,
            wake_latency_us: 0.0,
            exec_us: 0.0,
            fault_flags: 0,
            safety_events: 0,
            controller_flags: 0,
            controller_phase: 0,
            supervisor_state: 0,
            operator: OperatorCmd::None,
            policy_stop: PolicyStop::None,
            external_faults: 0,
            gonio_fault: 0,
            stim_healthy: true,
            stim_fault: 0,
            overruns: 0,
            missed_deadlines: 0,
            queue_drops: 0,
            live_drops: 0,
            samples: SampleBuf::default(),
            frames: FrameLog::default(),
            cycle: None,
        }
    }
}
