//! The live interface's wire types and names (architecture.md §6): what `fesd/<instance>/state`,
//! `fesd/<instance>/events` and `fesd/<instance>/command` carry, for fesd itself, `fesd stop`,
//! `fesd monitor` and Python ctypes subscribers (`scripts/fesd_live.py` mirrors these structs).
//!
//! Layout rules: `#[repr(C)]`, fixed-size fields only, ordered from 8- to 1-byte fields with the
//! padding spelled out, so that a ctypes `Structure` declaring the same fields in the same
//! order has the same size and offsets on every 64-bit Linux. The iceoryx2 type name carries a
//! layout version: any change of fields is a new `::vN`, and old subscribers then fail to open
//! the service instead of misreading it. Tests pin the sizes and offsets.
//!
//! Units are in the field names; angles are knee flexion in degrees (0 = full extension, about
//! 90 = shank hanging at rest, positive = flexion).

use iceoryx2::prelude::ZeroCopySend;

use crate::rt::TickRecord;

/// Layout version of [`StateSample`] (also in its type name).
pub const STATE_LAYOUT_VERSION: u32 = 1;

/// Live state, one sample per tick, on `fesd/<instance>/state`.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("fesd::StateSample::v1")]
#[repr(C)]
pub struct StateSample {
    /// Tick index since session start.
    pub tick: u64,
    /// Time since session start [ns] (monotonic).
    pub t_ns: u64,
    /// Wall clock at `t_ns = 0` [ns since the Unix epoch]; wall time = this + `t_ns`.
    pub session_start_unix_ns: u64,
    /// Filtered knee angle [deg].
    pub knee_angle_deg: f64,
    /// Knee velocity [deg/s].
    pub knee_velocity_dps: f64,
    /// Newest calibrated angle, unfiltered [deg].
    pub raw_angle_deg: f64,
    /// Controller reference [deg]; NaN when none.
    pub reference_deg: f64,
    /// Simulated quadriceps moment [N·m]; NaN on hardware.
    pub active_moment_nm: f64,
    /// Simulated true knee angle [deg]; NaN on hardware.
    pub true_angle_deg: f64,
    /// Last completed cycle: maximum flexion [deg] (NaN before the first cycle).
    pub cycle_max_flexion_deg: f64,
    /// Last completed cycle: maximum extension [deg].
    pub cycle_max_extension_deg: f64,
    /// Last completed cycle: error [deg] (NaN for controllers without a target).
    pub cycle_error_deg: f64,
    /// Last completed cycle: stimulation delivered [s].
    pub cycle_burst_s: f64,
    /// Applied pulse width per channel slot [µs] (after the supervisor).
    pub pw_us: [f32; 4],
    /// Controller's requested pulse width per channel slot [µs].
    pub pw_cmd_us: [f32; 4],
    /// Applied current per channel slot [mA].
    pub current_ma: [f32; 4],
    /// Applied pulse frequency [Hz].
    pub frequency_hz: f32,
    /// Wake-up latency of this tick [µs].
    pub wake_latency_us: f32,
    /// Work of this tick [µs].
    pub exec_us: f32,
    /// Wake-up latency p99 of the session so far [µs] (refreshed a few times a second).
    pub latency_p99_us: f32,
    /// Largest wake-up latency of the session so far [µs].
    pub latency_max_us: f32,
    /// Age of the newest valid goniometer sample [ms] (infinite before the first).
    pub sensor_age_ms: f32,
    /// Latched fault bits (`FaultFlags`).
    pub fault_flags: u32,
    /// Supervisor event bits of this tick (`SafetyEvents`).
    pub safety_events: u32,
    /// Controller flags of this tick.
    pub controller_flags: u32,
    /// Overrunning ticks so far.
    pub overruns: u32,
    /// Deadlines missed so far (woke later than one period).
    pub missed_deadlines: u32,
    /// Records the recorder queue could not take so far.
    pub dropped_records: u32,
    /// Records the live queue could not take so far.
    pub live_drops: u32,
    /// Index of the last completed cycle (0 = none yet).
    pub cycle: u32,
    /// Loop rate [Hz].
    pub rate_hz: u32,
    /// [`STATE_LAYOUT_VERSION`].
    pub layout_version: u32,
    /// Controller phase (`ControllerPhase` as u8).
    pub controller_phase: u8,
    /// Supervisor state (`SupervisorState` as u8).
    pub supervisor_state: u8,
    /// Operator command seen on this tick (`OperatorCmd` as u8).
    pub operator: u8,
    /// Configured stimulation channels (slots in use).
    pub channels: u8,
    /// 1 on the session's last sample (output is zero for good), else 0.
    pub final_sample: u8,
    /// Explicit padding to the 8-byte alignment; always zero.
    pub _pad: [u8; 3],
}

impl Default for StateSample {
    fn default() -> Self {
        Self {
            tick: 0,
            t_ns: 0,
            session_start_unix_ns: 0,
            knee_angle_deg: f64::NAN,
            knee_velocity_dps: 0.0,
            raw_angle_deg: f64::NAN,
            reference_deg: f64::NAN,
            active_moment_nm: f64::NAN,
            true_angle_deg: f64::NAN,
            cycle_max_flexion_deg: f64::NAN,
            cycle_max_extension_deg: f64::NAN,
            cycle_error_deg: f64::NAN,
            cycle_burst_s: f64::NAN,
            pw_us: [0.0; 4],
            pw_cmd_us: [0.0; 4],
            current_ma: [0.0; 4],
            frequency_hz: 0.0,
            wake_latency_us: 0.0,
            exec_us: 0.0,
            latency_p99_us: 0.0,
            latency_max_us: 0.0,
            sensor_age_ms: f32::INFINITY,
            fault_flags: 0,
            safety_events: 0,
            controller_flags: 0,
            overruns: 0,
            missed_deadlines: 0,
            dropped_records: 0,
            live_drops: 0,
            cycle: 0,
            rate_hz: 0,
            layout_version: STATE_LAYOUT_VERSION,
            controller_phase: 0,
            supervisor_state: 0,
            operator: 0,
            channels: 0,
            final_sample: 0,
            _pad: [0; 3],
        }
    }
}

impl StateSample {
    /// Update this sample from a tick record. Cycle fields change only when the record
    /// completes a cycle (they hold the last completed cycle); session-level figures
    /// (`latency_p99_us`, `latency_max_us`, `rate_hz`, ...) are set by the caller.
    pub fn update_from(&mut self, r: &TickRecord) {
        self.tick = r.tick;
        self.t_ns = r.t_ns;
        self.knee_angle_deg = r.knee_angle_deg;
        self.knee_velocity_dps = r.knee_velocity_dps;
        self.raw_angle_deg = r.raw_angle_deg;
        self.reference_deg = r.reference_deg;
        self.active_moment_nm = r.active_moment_nm;
        self.true_angle_deg = r.true_angle_deg;
        if let Some(c) = r.cycle {
            self.cycle = c.cycle;
            self.cycle_max_flexion_deg = c.max_flexion_deg;
            self.cycle_max_extension_deg = c.max_extension_deg;
            self.cycle_error_deg = c.error_deg;
            self.cycle_burst_s = c.burst_s;
        }
        self.pw_us = r.pw_us;
        self.pw_cmd_us = r.pw_cmd_us;
        self.current_ma = r.current_ma;
        self.frequency_hz = r.frequency_hz;
        self.wake_latency_us = r.wake_latency_us;
        self.exec_us = r.exec_us;
        self.sensor_age_ms = r.sensor_age_ms;
        self.fault_flags = r.fault_flags;
        self.safety_events = r.safety_events;
        self.controller_flags = r.controller_flags;
        self.overruns = r.overruns;
        self.missed_deadlines = r.missed_deadlines;
        self.dropped_records = r.queue_drops;
        self.live_drops = r.live_drops;
        self.controller_phase = r.controller_phase;
        self.supervisor_state = r.supervisor_state;
        self.operator = r.operator as u8;
        // Stopped (2), Faulted (3), EmergencyStopped (4): the loop ends on such a tick.
        self.final_sample = u8::from(r.supervisor_state >= 2);
    }
}

/// Command code: normal stop (ramp down, then Stop).
pub const COMMAND_STOP: u32 = 1;
/// Command code: emergency stop (zero output and Stop at once).
pub const COMMAND_EMERGENCY_STOP: u32 = 2;

/// A request on `fesd/<instance>/command` (request-response).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[type_name("fesd::CommandRequest::v1")]
#[repr(C)]
pub struct CommandRequest {
    /// [`COMMAND_STOP`] or [`COMMAND_EMERGENCY_STOP`]; anything else is refused.
    pub code: u32,
    /// Process id of the sender (informational: it goes into the recording's event).
    pub sender_pid: u32,
}

/// Reply status: the command reached the loop.
pub const REPLY_ACCEPTED: u32 = 0;
/// Reply status: the code is not a command fesd takes.
pub const REPLY_REFUSED_UNKNOWN: u32 = 1;
/// Reply status: the session has already ended; nothing to stop.
pub const REPLY_SESSION_ENDED: u32 = 2;

/// The reply to a [`CommandRequest`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[type_name("fesd::CommandReply::v1")]
#[repr(C)]
pub struct CommandReply {
    /// The request's code, echoed.
    pub code: u32,
    /// [`REPLY_ACCEPTED`], [`REPLY_REFUSED_UNKNOWN`] or [`REPLY_SESSION_ENDED`].
    pub status: u32,
    /// Ticks the loop had completed when the command was handed to it.
    pub tick: u64,
}

/// Event ids on `fesd/<instance>/events`.
pub mod event_id {
    /// The session started (the loop runs).
    pub const SESSION_START: usize = 1;
    /// The supervisor state changed (`supervisor_state` of the state sample).
    pub const STATE_CHANGED: usize = 2;
    /// A new fault latched.
    pub const FAULT: usize = 3;
    /// A swing cycle completed.
    pub const CYCLE: usize = 4;
    /// An operator command was accepted.
    pub const COMMAND_ACCEPTED: usize = 5;
    /// A command was refused.
    pub const COMMAND_REFUSED: usize = 6;
    /// Records were dropped by a full telemetry queue.
    pub const DROPS: usize = 7;
    /// The session ended; the state service receives no more samples.
    pub const SESSION_END: usize = 8;
    /// The largest id in use (the service's `event_id_max_value`).
    pub const MAX: usize = 15;
}

/// `fesd/<instance>/state`.
#[must_use]
pub fn state_service(instance: &str) -> String {
    format!("fesd/{instance}/state")
}

/// `fesd/<instance>/events`.
#[must_use]
pub fn events_service(instance: &str) -> String {
    format!("fesd/{instance}/events")
}

/// `fesd/<instance>/command`.
#[must_use]
pub fn command_service(instance: &str) -> String {
    format!("fesd/{instance}/command")
}

/// Subscriber buffer the state service allows [samples]: one second at 1000 Hz, so a monitor
/// that polls a few times a second sees every sample.
pub const STATE_MAX_SUBSCRIBER_BUFFER: usize = 1024;
/// Subscribers the state service allows at once.
pub const STATE_MAX_SUBSCRIBERS: usize = 8;
/// History a late subscriber gets [samples] (architecture.md §6).
pub const STATE_HISTORY: usize = 1;
/// Clients the command service allows at once.
pub const COMMAND_MAX_CLIENTS: usize = 8;

#[cfg(test)]
mod tests {
    use super::*;
    use std::mem::{align_of, offset_of, size_of};

    #[test]
    fn state_sample_layout_is_pinned() {
        // These numbers are the contract with ctypes subscribers (scripts/fesd_live.py).
        assert_eq!(size_of::<StateSample>(), 224);
        assert_eq!(align_of::<StateSample>(), 8);
        assert_eq!(offset_of!(StateSample, knee_angle_deg), 24);
        assert_eq!(offset_of!(StateSample, pw_us), 104);
        assert_eq!(offset_of!(StateSample, frequency_hz), 152);
        assert_eq!(offset_of!(StateSample, fault_flags), 176);
        assert_eq!(offset_of!(StateSample, layout_version), 212);
        assert_eq!(offset_of!(StateSample, controller_phase), 216);
        assert_eq!(offset_of!(StateSample, final_sample), 220);
        assert_eq!(offset_of!(StateSample, _pad), 221);
    }

    #[test]
    fn command_types_have_no_implicit_padding() {
        assert_eq!(size_of::<CommandRequest>(), 8);
        assert_eq!(size_of::<CommandReply>(), 16);
        assert_eq!(offset_of!(CommandReply, tick), 8);
    }

    #[test]
    fn type_names_carry_the_layout_version() {
        // SAFETY: type_name only returns the string given in the derive attribute.
        let (s, q, r) = unsafe {
            (
                StateSample::type_name(),
                CommandRequest::type_name(),
                CommandReply::type_name(),
            )
        };
        assert_eq!(s, "fesd::StateSample::v1");
        assert_eq!(q, "fesd::CommandRequest::v1");
        assert_eq!(r, "fesd::CommandReply::v1");
    }

    #[test]
    fn cycle_fields_hold_the_last_completed_cycle() {
        let mut s = StateSample::default();
        let mut r = TickRecord {
            cycle: Some(crate::control::CycleRecord {
                cycle: 3,
                max_extension_deg: 61.0,
                error_deg: -4.0,
                ..Default::default()
            }),
            ..TickRecord::default()
        };
        s.update_from(&r);
        r.cycle = None;
        r.tick = 9;
        s.update_from(&r);
        assert_eq!((s.tick, s.cycle, s.cycle_error_deg), (9, 3, -4.0));
    }
}
