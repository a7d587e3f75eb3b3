//! `/fesd/event`: the session's rare events, derived from the tick records by the recorder
//! thread (the rt thread only counts; style.md §4), plus the session-level events callers pass
//! in (start, stop reason, warnings).
//!
//! What becomes an event:
//!
//! * a fault bit that latches (`fault.<name>`, error), named as [`crate::safety::fault_message`] does;
//! * a change of the supervisor state (`supervisor.<state>`);
//! * an operator command reaching the loop (`operator.stop`, `operator.emergency_stop`);
//! * the start of an *episode* of a supervisor event bit (`safety.<name>`: clamps, inhibits,
//!   slew limit, stop requested, emergency stop, stopped) or of a controller flag
//!   (`controller.<name>`). An episode is a run of ticks with the bit set; a gap shorter than
//!   [`EPISODE_MERGE_GAP_NS`] continues the episode, so a bit that flickers does not flood the
//!   channel. The event carries the episode number and the ticks with the bit so far;
//! * increments of a counter (`counter.<name>`: overruns, missed deadlines, dropped records,
//!   goniometer samples dropped or bad, stimulator frames dropped or truncated), at most one
//!   event per counter per [`COUNTER_EVENT_MIN_INTERVAL_NS`] of session time, carrying the
//!   increment; [`EventDeriver::flush`] reports what is still pending at the end.
//!
//! Must not: run on the rt thread. Allocates only when an event is produced (rare).

use serde::{Deserialize, Serialize};

use crate::control::{ControllerPhase, request_flags};
use crate::devices::{SampleStatus, SampleVerdict};
use crate::rt::{OperatorCmd, PolicyStop, TickRecord};
use crate::safety::{FaultFlags, SafetyEvents, SupervisorState};

/// Episodes of the same bit closer than this are one episode [ns] (1 s: longer than any
/// flicker of a clamp at the loop rates of architecture.md §8, shorter than a swing cycle's
/// stimulation pause, so every burst's episode is still seen).
pub const EPISODE_MERGE_GAP_NS: u64 = 1_000_000_000;

/// Shortest interval between two events of one counter [ns] (1 s of session time).
pub const COUNTER_EVENT_MIN_INTERVAL_NS: u64 = 1_000_000_000;

/// Controller phases by value: [`ControllerPhase::ALL`], the names' one owner.
pub fn phase_names() -> impl Iterator<Item = (u32, &'static str)> {
    ControllerPhase::ALL.iter().map(|(p, n)| (*p as u32, *n))
}

/// Supervisor states by value: [`SupervisorState::ALL`], the names' one owner.
pub fn supervisor_state_names() -> impl Iterator<Item = (u32, &'static str)> {
    SupervisorState::ALL.iter().map(|(s, n)| (*s as u32, *n))
}

/// Fault bits by short name: [`FaultFlags::ALL`], the names' one owner.
pub fn fault_names() -> impl Iterator<Item = (u32, &'static str)> {
    FaultFlags::ALL.iter().map(|(bit, n, _)| (*bit, *n))
}

/// Supervisor event bits by short name: [`SafetyEvents::ALL`], the names' one owner.
pub fn safety_event_names() -> impl Iterator<Item = (u32, &'static str)> {
    SafetyEvents::ALL.iter().map(|(bit, n, _)| (*bit, *n))
}

/// Controller flags by short name: [`request_flags::ALL`], the names' one owner.
pub fn controller_flag_names() -> impl Iterator<Item = (u32, &'static str)> {
    request_flags::ALL.iter().copied()
}

/// Operator commands by value: [`OperatorCmd::ALL`], the names' one owner.
pub fn operator_names() -> impl Iterator<Item = (u32, &'static str)> {
    OperatorCmd::ALL.iter().map(|(c, n)| (*c as u32, *n))
}

/// The loop policy's stop requests by value: [`PolicyStop::ALL`], the names' one owner.
pub fn policy_stop_names() -> impl Iterator<Item = (u32, &'static str)> {
    PolicyStop::ALL.iter().map(|(p, n)| (*p as u32, *n))
}

/// How much an event matters to the person running the session.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Severity {
    /// Normal operation worth a mark on the time line.
    Info,
    /// Something limited or degraded the session.
    Warning,
    /// A fault or an emergency stop.
    Error,
}

/// One `/fesd/event` message (JSON; schema [`EVENT_JSON_SCHEMA`]).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Event {
    /// Time since session start [ns] (the tick's `t_ns`).
    pub t_ns: u64,
    /// Tick of the event (the last tick seen, for session events).
    pub tick: u64,
    /// Dotted tag: `session.*`, `fault.*`, `supervisor.*`, `operator.*`, `safety.*`,
    /// `controller.*`, `counter.*`.
    pub kind: String,
    /// How much it matters.
    pub severity: Severity,
    /// One sentence for a person.
    pub message: String,
    /// Episode number (`safety.*`, `controller.*`), increment (`counter.*`), 1 otherwise.
    pub count: u64,
    /// Ticks with the condition so far (`safety.*`, `controller.*`), counter value
    /// (`counter.*`), 0 otherwise.
    pub total: u64,
    /// The bits concerned: all latched faults (`fault.*`), the event bit (`safety.*`,
    /// `controller.*`), 0 otherwise.
    pub flags: u32,
}

/// The JSON Schema of [`Event`], registered as `fesd.Event` with encoding `jsonschema`.
pub const EVENT_JSON_SCHEMA: &str = r#"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "fesd.Event",
  "description": "A session event of fesd: start and stop, latched faults, supervisor state changes, operator commands, episodes of safety limits and controller flags, counter increments.",
  "type": "object",
  "properties": {
    "t_ns": { "type": "integer", "minimum": 0, "description": "time since session start [ns]" },
    "tick": { "type": "integer", "minimum": 0, "description": "tick of the event" },
    "kind": { "type": "string", "description": "dotted tag: session.*, fault.*, supervisor.*, operator.*, safety.*, controller.*, counter.*" },
    "severity": { "type": "string", "enum": ["info", "warning", "error"] },
    "message": { "type": "string", "description": "one sentence for a person" },
    "count": { "type": "integer", "minimum": 0, "description": "episode number (safety.*, controller.*) or increment (counter.*)" },
    "total": { "type": "integer", "minimum": 0, "description": "ticks with the condition so far, or the counter value" },
    "flags": { "type": "integer", "minimum": 0, "description": "bits concerned (all latched faults for fault.*)" }
  },
  "required": ["t_ns", "tick", "kind", "severity", "message", "count", "total", "flags"],
  "additionalProperties": false
}
"#;

/// Name of value `v` in a table, or `"unknown"`.
#[must_use]
pub fn name_of(mut table: impl Iterator<Item = (u32, &'static str)>, v: u32) -> &'static str {
    table.find(|(k, _)| *k == v).map_or("unknown", |(_, n)| n)
}

/// Description and severity of a supervisor event bit. `None`: not reported as an episode
/// (`fault_latched` is reported per fault bit as `fault.*`).
fn safety_bit_info(bit: u32) -> Option<(&'static str, Severity)> {
    use Severity::{Error, Info, Warning};
    Some(match bit {
        SafetyEvents::PW_CLAMPED => ("pulse width lowered to the subject or device cap", Warning),
        SafetyEvents::CURRENT_CLAMPED => ("current lowered to the subject or device cap", Warning),
        SafetyEvents::CHARGE_CLAMPED => (
            "pulse width lowered to keep I*PW under safety.charge_max_uc",
            Warning,
        ),
        SafetyEvents::SLEW_LIMITED => (
            "pulse-width change limited by safety.pw_slew_us_per_s",
            Info,
        ),
        SafetyEvents::ANGLE_INHIBIT => (
            "stimulation refused: knee outside [safety.angle_min_deg, safety.angle_max_deg]",
            Warning,
        ),
        SafetyEvents::SENSOR_INHIBIT => (
            "stimulation refused: goniometer sample stale or implausible",
            Warning,
        ),
        SafetyEvents::FAULT_INHIBIT => ("stimulation refused: a fault is latched", Info),
        SafetyEvents::BELOW_DEVICE_MIN => {
            ("pulse width below the device minimum sent as zero", Info)
        }
        SafetyEvents::STOP_REQUESTED => ("normal stop: ramping the output down", Info),
        SafetyEvents::EMERGENCY_STOP => ("emergency stop: output set to zero at once", Error),
        SafetyEvents::STOPPED => ("ramp-down finished: output is zero", Info),
        SafetyEvents::SENSOR_IMPLAUSIBLE => (
            "stimulation refused: goniometer reading implausible",
            Warning,
        ),
        SafetyEvents::INVALID_REQUEST => (
            "controller request not a valid number or on an unconfigured channel: treated as off",
            Warning,
        ),
        SafetyEvents::BURST_LIMIT => (
            "stimulation cut: continuous stimulation reached safety.max_burst_s",
            Error,
        ),
        SafetyEvents::CHANGE_HELD => (
            "current rise or frequency change held until the next burst",
            Info,
        ),
        _ => return None,
    })
}

/// One sentence for a dose-finding step record (`control::CycleRecord::dose_step` > 0).
fn dose_step_message(c: &crate::control::CycleRecord) -> String {
    let moved = c.max_flexion_deg - c.max_extension_deg;
    let verdict = if c.next_burst_s.is_finite() {
        format!("staircase ends: the swing runs at {:.0} us", c.burst_pw_us)
    } else {
        "next step".to_string()
    };
    format!(
        "dose finding step {}: {:.0} us for {:.2} s moved the knee {moved:.1} deg ({:+.1} deg from the wanted movement); {verdict}",
        c.dose_step, c.burst_pw_us, c.burst_s, c.error_deg
    )
}

fn controller_bit_info(bit: u32) -> (&'static str, Severity) {
    use crate::control::request_flags as rf;
    match bit {
        rf::FIS_FALLBACK => (
            "every relevant fuzzy rule was silent; the controller used its fallback output",
            Severity::Warning,
        ),
        rf::BURST_TOO_SHORT => (
            "c2c burst shorter than three pulse periods",
            Severity::Warning,
        ),
        rf::BURST_SATURATED => (
            "c2c burst duration at its upper bound (pulse-width saturation)",
            Severity::Warning,
        ),
        rf::RESTART_BURST => ("c2c restart burst: the swing had died out", Severity::Info),
        rf::DOSE_FINDING => (
            "c2c dose finding: test bursts before the controlled swing",
            Severity::Info,
        ),
        _ => ("controller flag", Severity::Info),
    }
}

/// Bookkeeping of one event bit.
#[derive(Debug, Clone, Copy, Default)]
struct Episodes {
    /// Last tick time the bit was set.
    last_set_ns: Option<u64>,
    /// Episodes so far.
    episodes: u64,
    /// Ticks with the bit set so far.
    ticks: u64,
}

/// Counters reported as `counter.*` events.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(usize)]
enum CounterId {
    Overruns,
    MissedDeadlines,
    QueueDrops,
    SamplesDropped,
    FramesDropped,
    FramesTruncated,
    SamplesRail,
    SamplesImplausible,
    SamplesStale,
    SamplesGap,
    SamplesParseError,
}

const COUNTERS: usize = 11;

const COUNTER_INFO: [(&str, &str, Severity); COUNTERS] = [
    (
        "overruns",
        "loop ticks overran their period",
        Severity::Warning,
    ),
    (
        "missed_deadlines",
        "loop wake-ups later than one period",
        Severity::Warning,
    ),
    (
        "queue_drops",
        "tick records dropped by a full telemetry queue",
        Severity::Warning,
    ),
    (
        "samples_dropped",
        "goniometer samples dropped: more arrived in one tick than the sample log holds",
        Severity::Warning,
    ),
    (
        "frames_dropped",
        "stimulator frames not logged: more in one tick than the frame log holds",
        Severity::Warning,
    ),
    (
        "frames_truncated",
        "stimulator frames longer than the frame log holds were cut",
        Severity::Warning,
    ),
    (
        "samples_rail",
        "goniometer samples at a voltage rail",
        Severity::Warning,
    ),
    (
        "samples_implausible",
        "goniometer samples implausible (angle range or rate spike)",
        Severity::Warning,
    ),
    (
        "samples_stale",
        "goniometer samples repeated (frozen device time)",
        Severity::Warning,
    ),
    (
        "samples_gap",
        "goniometer sample gaps (samples lost before these)",
        Severity::Warning,
    ),
    (
        "samples_parse_error",
        "goniometer lines or messages that could not be parsed",
        Severity::Warning,
    ),
];

#[derive(Debug, Clone, Copy, Default)]
struct Counter {
    value: u64,
    reported: u64,
    last_report_ns: Option<u64>,
}

/// Turns successive tick records into events (see the module doc for the rules).
#[derive(Debug, Clone)]
pub struct EventDeriver {
    prev_faults: u32,
    prev_safety: u32,
    prev_controller: u32,
    prev_state: u8,
    prev_operator: u8,
    safety: [Episodes; 32],
    controller: [Episodes; 32],
    counters: [Counter; COUNTERS],
    last_tick: u64,
    last_t_ns: u64,
}

impl Default for EventDeriver {
    fn default() -> Self {
        Self::new()
    }
}

impl EventDeriver {
    /// A deriver that has seen no record (everything clear, supervisor running).
    #[must_use]
    pub fn new() -> Self {
        Self {
            prev_faults: 0,
            prev_safety: 0,
            prev_controller: 0,
            prev_state: 0,
            prev_operator: 0,
            safety: [Episodes::default(); 32],
            controller: [Episodes::default(); 32],
            counters: [Counter::default(); COUNTERS],
            last_tick: 0,
            last_t_ns: 0,
        }
    }

    /// Tick and time of the last record seen.
    #[must_use]
    pub fn last_seen(&self) -> (u64, u64) {
        (self.last_tick, self.last_t_ns)
    }

    /// Account one record; append its events to `out`.
    pub fn observe(&mut self, r: &TickRecord, out: &mut Vec<Event>) {
        let t = r.t_ns;
        self.last_tick = r.tick;
        self.last_t_ns = t;
        let ev = |kind: String, severity, message: String, count, total, flags| Event {
            t_ns: t,
            tick: r.tick,
            kind,
            severity,
            message,
            count,
            total,
            flags,
        };

        let new_faults = r.fault_flags & !self.prev_faults;
        if new_faults != 0 {
            for_each_bit(new_faults, |bit| {
                let mut message = crate::safety::fault_message(bit);
                if r.fault_flags != bit {
                    message.push_str(&format!(
                        " (all latched: {})",
                        crate::safety::fault_message(r.fault_flags).trim_start_matches("fault: ")
                    ));
                }
                out.push(ev(
                    format!("fault.{}", name_of(fault_names(), bit)),
                    Severity::Error,
                    message,
                    1,
                    u64::from(r.fault_flags.count_ones()),
                    r.fault_flags,
                ));
            });
        }
        self.prev_faults = r.fault_flags;

        if r.supervisor_state != self.prev_state {
            let to = name_of(supervisor_state_names(), u32::from(r.supervisor_state));
            let from = name_of(supervisor_state_names(), u32::from(self.prev_state));
            let severity = match r.supervisor_state {
                3 | 4 => Severity::Error,
                _ => Severity::Info,
            };
            out.push(ev(
                format!("supervisor.{to}"),
                severity,
                format!("safety supervisor: {from} -> {to}"),
                1,
                0,
                0,
            ));
            self.prev_state = r.supervisor_state;
        }

        let op = r.operator as u8;
        if op != self.prev_operator && op != 0 {
            let (kind, severity, message) = if op == 2 {
                (
                    "operator.emergency_stop",
                    Severity::Error,
                    "operator EMERGENCY STOP reached the loop",
                )
            } else {
                (
                    "operator.stop",
                    Severity::Info,
                    "operator STOP reached the loop: ramping down",
                )
            };
            out.push(ev(kind.to_string(), severity, message.to_string(), 1, 0, 0));
        }
        self.prev_operator = op;

        if r.safety_events != 0 {
            let prev = self.prev_safety;
            let table = &mut self.safety;
            for_each_bit(r.safety_events, |bit| {
                let Some((what, severity)) = safety_bit_info(bit) else {
                    return;
                };
                if let Some(n) =
                    episode_start(&mut table[bit.trailing_zeros() as usize], bit, prev, t)
                {
                    let e = &table[bit.trailing_zeros() as usize];
                    out.push(ev(
                        format!("safety.{}", name_of(safety_event_names(), bit)),
                        severity,
                        format!("{what} (episode {n}; {} ticks so far)", e.ticks),
                        n,
                        e.ticks,
                        bit,
                    ));
                }
            });
        }
        self.prev_safety = r.safety_events;

        if r.controller_flags != 0 {
            let prev = self.prev_controller;
            let table = &mut self.controller;
            for_each_bit(r.controller_flags, |bit| {
                let (what, severity) = controller_bit_info(bit);
                if let Some(n) =
                    episode_start(&mut table[bit.trailing_zeros() as usize], bit, prev, t)
                {
                    let e = &table[bit.trailing_zeros() as usize];
                    out.push(ev(
                        format!("controller.{}", name_of(controller_flag_names(), bit)),
                        severity,
                        format!("{what} (episode {n}; {} ticks so far)", e.ticks),
                        n,
                        e.ticks,
                        bit,
                    ));
                }
            });
        }
        self.prev_controller = r.controller_flags;

        // Every step of the c2c dose-finding staircase (issue 12) is an event of its own.
        if let Some(c) = r.cycle.filter(|c| c.dose_step > 0) {
            out.push(ev(
                "controller.dose_step".to_string(),
                Severity::Info,
                dose_step_message(&c),
                u64::from(c.dose_step),
                0,
                0,
            ));
        }

        if self.count_record(r) {
            for i in 0..COUNTERS {
                self.report_counter(i, r.tick, t, false, out);
            }
        }
    }

    /// Add the record's counts; true when some counter has increments not yet reported.
    fn count_record(&mut self, r: &TickRecord) -> bool {
        use CounterId as C;
        let c = &mut self.counters;
        c[C::Overruns as usize].value = u64::from(r.overruns);
        c[C::MissedDeadlines as usize].value = u64::from(r.missed_deadlines);
        c[C::QueueDrops as usize].value = u64::from(r.queue_drops);
        c[C::SamplesDropped as usize].value += u64::from(r.samples.dropped());
        c[C::FramesDropped as usize].value += u64::from(r.frames.dropped());
        for f in r.frames.as_slice() {
            if f.truncated {
                c[C::FramesTruncated as usize].value += 1;
            }
        }
        for s in r.samples.as_slice() {
            // The conditioning's verdict where it refused a sample the adapter passed, else
            // the adapter's own status: each bad sample is counted once.
            let id = match (s.verdict, s.status) {
                (SampleVerdict::Rail, _) | (_, SampleStatus::Rail) => C::SamplesRail,
                (SampleVerdict::Implausible | SampleVerdict::Spike, _)
                | (_, SampleStatus::Implausible) => C::SamplesImplausible,
                (_, SampleStatus::Stale) => C::SamplesStale,
                (_, SampleStatus::Gap) => C::SamplesGap,
                (_, SampleStatus::ParseError) => C::SamplesParseError,
                (_, SampleStatus::Ok) => continue,
            };
            c[id as usize].value += 1;
        }
        c.iter().any(|k| k.value > k.reported)
    }

    fn report_counter(
        &mut self,
        i: usize,
        tick: u64,
        t_ns: u64,
        force: bool,
        out: &mut Vec<Event>,
    ) {
        let c = &mut self.counters[i];
        if c.value <= c.reported {
            return;
        }
        let due = c
            .last_report_ns
            .is_none_or(|last| t_ns.saturating_sub(last) >= COUNTER_EVENT_MIN_INTERVAL_NS);
        if !(due || force) {
            return;
        }
        let (name, what, severity) = COUNTER_INFO[i];
        let inc = c.value - c.reported;
        out.push(Event {
            t_ns,
            tick,
            kind: format!("counter.{name}"),
            severity,
            message: format!("{what}: {inc} more, {} in total", c.value),
            count: inc,
            total: c.value,
            flags: 0,
        });
        c.reported = c.value;
        c.last_report_ns = Some(t_ns);
    }

    /// Report counter increments still held back by the rate limit (end of session).
    pub fn flush(&mut self, out: &mut Vec<Event>) {
        let (tick, t) = (self.last_tick, self.last_t_ns);
        for i in 0..COUNTERS {
            self.report_counter(i, tick, t, true, out);
        }
    }

    /// Totals for the session summary: (kind, episodes or counter value, ticks) of every
    /// safety bit, controller flag and counter that occurred.
    #[must_use]
    pub fn totals(&self) -> Vec<(String, u64, u64)> {
        let mut v = Vec::new();
        for (bit, name) in safety_event_names() {
            let e = &self.safety[bit.trailing_zeros() as usize];
            if e.ticks > 0 && safety_bit_info(bit).is_some() {
                v.push((format!("safety.{name}"), e.episodes, e.ticks));
            }
        }
        for (bit, name) in controller_flag_names() {
            let e = &self.controller[bit.trailing_zeros() as usize];
            if e.ticks > 0 {
                v.push((format!("controller.{name}"), e.episodes, e.ticks));
            }
        }
        for (i, (name, _, _)) in COUNTER_INFO.iter().enumerate() {
            if self.counters[i].value > 0 {
                v.push((format!("counter.{name}"), self.counters[i].value, 0));
            }
        }
        v
    }
}

/// Count a tick with `bit` set; `Some(episode number)` when it starts a new episode.
fn episode_start(e: &mut Episodes, bit: u32, prev: u32, t_ns: u64) -> Option<u64> {
    e.ticks += 1;
    let rising = prev & bit == 0;
    let new_episode = rising
        && e.last_set_ns
            .is_none_or(|last| t_ns.saturating_sub(last) > EPISODE_MERGE_GAP_NS);
    e.last_set_ns = Some(t_ns);
    if new_episode {
        e.episodes += 1;
        Some(e.episodes)
    } else {
        None
    }
}

fn for_each_bit(mut bits: u32, mut f: impl FnMut(u32)) {
    while bits != 0 {
        let bit = bits & bits.wrapping_neg();
        f(bit);
        bits &= bits - 1;
    }
}

/// What a session-level event is about: `session.<tag>` in `/fesd/event`. Session events
/// are the ones no tick record carries; their tags are recorded, so they may be added to but
/// never renamed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SessionEventKind {
    /// The recording opened: subject, rate, controller and devices (first event).
    Start,
    /// The loop started, with its real-time set-up in one line.
    SessionStart,
    /// A real-time set-up step that did not succeed (the session runs best effort).
    RtSetup,
    /// A signal reached the process and what it did.
    Signal,
    /// The rt heartbeat stalled and main sent the device's Stop itself.
    Heartbeat,
    /// The rt heartbeat advances again after a stall.
    HeartbeatResumed,
    /// The live interface thread ended during the session.
    BridgeFailed,
    /// An operator command accepted over the command service.
    OperatorCommand,
    /// An operator command refused.
    CommandRefused,
    /// The command service could not be read.
    CommandError,
    /// Why the session stopped.
    Stop,
    /// The session ended, with its summary in one line (last event).
    End,
}

impl SessionEventKind {
    /// Every kind with its recorded tag and severity.
    pub const ALL: [(SessionEventKind, &'static str, Severity); 12] = [
        (Self::Start, "start", Severity::Info),
        (Self::SessionStart, "session_start", Severity::Info),
        (Self::RtSetup, "rt_setup", Severity::Warning),
        (Self::Signal, "signal", Severity::Info),
        (Self::Heartbeat, "heartbeat", Severity::Error),
        (
            Self::HeartbeatResumed,
            "heartbeat_resumed",
            Severity::Warning,
        ),
        (Self::BridgeFailed, "bridge_failed", Severity::Warning),
        (Self::OperatorCommand, "operator_command", Severity::Info),
        (Self::CommandRefused, "command_refused", Severity::Warning),
        (Self::CommandError, "command_error", Severity::Warning),
        (Self::Stop, "stop", Severity::Info),
        (Self::End, "end", Severity::Info),
    ];

    /// The recorded tag (after `session.`).
    #[must_use]
    pub fn tag(self) -> &'static str {
        Self::ALL[self as usize].1
    }

    /// How much it matters.
    #[must_use]
    pub fn severity(self) -> Severity {
        Self::ALL[self as usize].2
    }
}

/// A session-level event of `kind`.
#[must_use]
pub fn session_event(tick: u64, t_ns: u64, kind: SessionEventKind, message: &str) -> Event {
    Event {
        t_ns,
        tick,
        kind: format!("session.{}", kind.tag()),
        severity: kind.severity(),
        message: message.to_string(),
        count: 1,
        total: 0,
        flags: 0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::ControllerPhase;
    use crate::devices::RawSample;
    use crate::rt::OperatorCmd;
    use crate::safety::SupervisorState;

    fn rec(tick: u64, period_ns: u64) -> TickRecord {
        TickRecord {
            tick,
            t_ns: tick * period_ns,
            ..TickRecord::default()
        }
    }

    #[test]
    fn recorded_names_come_from_their_owners_and_never_move() {
        // Recordings made so far hold these names: they may be added to, never changed.
        assert_eq!(
            name_of(phase_names(), ControllerPhase::Extension as u32),
            "extension"
        );
        assert_eq!(
            name_of(
                supervisor_state_names(),
                SupervisorState::RampingDown as u32
            ),
            "ramping_down"
        );
        assert_eq!(name_of(fault_names(), FaultFlags::OVERRUN), "overrun");
        assert_eq!(name_of(fault_names(), FaultFlags::GONIOMETER), "goniometer");
        assert_eq!(
            name_of(safety_event_names(), SafetyEvents::SENSOR_INHIBIT),
            "sensor_inhibit"
        );
        assert_eq!(
            name_of(safety_event_names(), SafetyEvents::FAULT_INHIBIT),
            "fault_inhibit"
        );
        assert_eq!(name_of(operator_names(), 2), "emergency_stop");
        assert_eq!(name_of(policy_stop_names(), 1), "session_end");
        assert_eq!(name_of(fault_names(), 1 << 30), "unknown");
        // every supervisor event bit but fault_latched (reported per fault) is an episode
        for (bit, name) in safety_event_names() {
            assert_eq!(
                safety_bit_info(bit).is_none(),
                bit == SafetyEvents::FAULT_LATCHED,
                "{name}"
            );
        }
    }

    #[test]
    fn a_latched_fault_is_one_error_event_naming_the_fault() {
        let mut d = EventDeriver::new();
        let mut out = Vec::new();
        for tick in 0..100 {
            let mut r = rec(tick, 10_000_000);
            if tick >= 50 {
                r.fault_flags = FaultFlags::ANGLE_LIMIT;
                r.supervisor_state = SupervisorState::Faulted as u8;
            }
            d.observe(&r, &mut out);
        }
        let faults: Vec<_> = out
            .iter()
            .filter(|e| e.kind.starts_with("fault."))
            .collect();
        assert_eq!(faults.len(), 1);
        assert_eq!(faults[0].kind, "fault.angle_limit");
        assert_eq!(faults[0].tick, 50);
        assert_eq!(faults[0].severity, Severity::Error);
        assert!(
            faults[0].message.contains("knee outside"),
            "{}",
            faults[0].message
        );
        assert!(out.iter().any(|e| e.kind == "supervisor.faulted"));
    }

    #[test]
    fn a_long_episode_is_one_event_and_a_flicker_does_not_flood() {
        let mut d = EventDeriver::new();
        let mut out = Vec::new();
        // 1 kHz: slew limited on every other tick for 3 s (flicker), then clear for 2 s,
        // then set again: two episodes.
        for tick in 0..6000u64 {
            let mut r = rec(tick, 1_000_000);
            if (tick < 3000 && tick % 2 == 0) || tick >= 5000 {
                r.safety_events = SafetyEvents::SLEW_LIMITED;
            }
            d.observe(&r, &mut out);
        }
        let slew: Vec<_> = out
            .iter()
            .filter(|e| e.kind == "safety.slew_limited")
            .collect();
        assert_eq!(slew.len(), 2, "{slew:?}");
        assert_eq!(slew[0].count, 1);
        assert_eq!(slew[1].count, 2);
        assert_eq!(slew[1].total, 1501);
        let totals = d.totals();
        assert!(totals.contains(&("safety.slew_limited".to_string(), 2, 2500)));
    }

    #[test]
    fn counters_are_rate_limited_and_flushed() {
        let mut d = EventDeriver::new();
        let mut out = Vec::new();
        // an overrun on every tick for 2.5 s at 100 Hz
        for tick in 0..250u64 {
            let mut r = rec(tick, 10_000_000);
            r.overruns = tick as u32 + 1;
            d.observe(&r, &mut out);
        }
        d.flush(&mut out);
        let ov: Vec<_> = out
            .iter()
            .filter(|e| e.kind == "counter.overruns")
            .collect();
        assert_eq!(ov.len(), 4, "{ov:?}"); // t = 0, 1 s, 2 s, and the flush
        assert_eq!(ov.iter().map(|e| e.count).sum::<u64>(), 250);
        assert_eq!(ov.last().map(|e| e.total), Some(250));
    }

    #[test]
    fn bad_samples_and_operator_commands_are_reported() {
        let mut d = EventDeriver::new();
        let mut out = Vec::new();
        let mut r = rec(3, 10_000_000);
        r.samples.push(RawSample {
            verdict: SampleVerdict::Rail,
            ..RawSample::default()
        });
        r.operator = OperatorCmd::EmergencyStop;
        d.observe(&r, &mut out);
        assert!(
            out.iter()
                .any(|e| e.kind == "counter.samples_rail" && e.count == 1)
        );
        assert!(
            out.iter()
                .any(|e| e.kind == "operator.emergency_stop" && e.severity == Severity::Error)
        );
    }

    #[test]
    fn quiet_records_make_no_events() {
        let mut d = EventDeriver::new();
        let mut out = Vec::new();
        for tick in 0..1000 {
            d.observe(&rec(tick, 1_000_000), &mut out);
        }
        d.flush(&mut out);
        assert!(out.is_empty(), "{out:?}");
    }

    #[test]
    fn event_json_matches_its_schema_fields() {
        let e = session_event(7, 70, SessionEventKind::RtSetup, "best effort");
        let v = serde_json::to_value(&e).expect("serialisable");
        let schema: serde_json::Value =
            serde_json::from_str(EVENT_JSON_SCHEMA).expect("schema is JSON");
        let props = schema["properties"].as_object().expect("properties");
        let obj = v.as_object().expect("object");
        assert_eq!(
            obj.keys().collect::<Vec<_>>(),
            props.keys().collect::<Vec<_>>()
        );
        assert_eq!(e.severity, Severity::Warning);
        assert_eq!(e.kind, "session.rt_setup");
    }

    #[test]
    fn session_event_kinds_are_in_declaration_order_with_unique_tags() {
        let mut tags = Vec::new();
        for (i, (kind, tag, _)) in SessionEventKind::ALL.iter().enumerate() {
            assert_eq!(*kind as usize, i, "{tag}");
            assert_eq!(kind.tag(), *tag);
            tags.push(*tag);
        }
        tags.sort_unstable();
        tags.dedup();
        assert_eq!(tags.len(), SessionEventKind::ALL.len());
    }
}
