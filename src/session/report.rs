//! How a session ended, in figures and words: the loop's own figures as a
//! [`SessionSummary`], the one-line description of the real-time set-up, the end reason, and
//! the [`Outcome`] every command that ran a session maps to its exit code.
//!
//! Pure functions: no thread, no device, no printing.

use crate::rt::{LoopStats, RtSetupError, sat_u32};
use crate::safety::fault_message;
use crate::safety::{FaultFlags, SupervisorState};
use crate::telemetry::SessionSummary;

use super::drive::{LoopEnd, StopCause};
use super::plan::SessionPlan;

/// How a session ended, for the exit code (architecture.md §3).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Outcome {
    /// Ran its duration (exit 0).
    Completed,
    /// A latched fault or a failure ended it (exit 1); the message says which.
    Faulted(String),
    /// Stopped by the operator (exit 3).
    Stopped,
    /// Emergency stop (exit 4).
    EmergencyStopped,
}

impl Outcome {
    /// The outcome of a loop that ended as `end`, with the recording's first write error.
    #[must_use]
    pub fn of(end: &LoopEnd, record_error: Option<&str>) -> Self {
        match end.cause {
            StopCause::Fault => {
                let mut msg = fault_message(end.fault_flags);
                if end.fault_flags & FaultFlags::RECORDER != 0
                    && let Some(e) = record_error
                {
                    msg.push_str(&format!(" ({e})"));
                }
                Outcome::Faulted(msg)
            }
            StopCause::RampTimeout => Outcome::Faulted(
                "the normal stop did not finish its ramp-down in time; output was zeroed at once (this is a bug)"
                    .to_string(),
            ),
            StopCause::Emergency => Outcome::EmergencyStopped,
            StopCause::Operator => Outcome::Stopped,
            StopCause::SessionEnd | StopCause::EndOfInputs => match record_error {
                Some(e) => {
                    Outcome::Faulted(format!("the session ran, but the recording failed: {e}"))
                }
                None => Outcome::Completed,
            },
        }
    }
}

/// The real-time set-up in a few words ("SCHED_FIFO 80, CPU 1, memory locked, ...").
#[must_use]
pub fn describe_rt(plan: &SessionPlan, problems: &[RtSetupError], locked: bool) -> String {
    let has = |f: fn(&RtSetupError) -> bool| problems.iter().any(f);
    let fifo = !has(|e| matches!(e, RtSetupError::Priority { .. }));
    let pinned = !has(|e| matches!(e, RtSetupError::Affinity { .. }));
    let dma = plan.rt_dma_latency && !has(|e| matches!(e, RtSetupError::DmaLatency { .. }));
    format!(
        "{}, {}, {}{}",
        if fifo {
            format!("SCHED_FIFO {}", plan.rt_thread.priority)
        } else {
            "normal scheduling".to_string()
        },
        if pinned {
            format!("CPU {}", plan.rt_thread.cpu)
        } else {
            "unpinned".to_string()
        },
        if locked {
            "memory locked"
        } else {
            "memory not locked"
        },
        if dma { ", cpu_dma_latency 0" } else { "" }
    )
}

/// Why the loop ended, in a few words.
#[must_use]
pub fn end_reason(cause: StopCause, flags: u32) -> String {
    match cause {
        StopCause::SessionEnd => "session.duration_s reached".to_string(),
        StopCause::Operator => "operator stop".to_string(),
        StopCause::Emergency => "emergency stop".to_string(),
        StopCause::Fault => fault_message(flags),
        StopCause::RampTimeout => "ramp-down timeout, escalated to an emergency stop".to_string(),
        StopCause::EndOfInputs => "the recorded inputs ended".to_string(),
    }
}

/// The summary figures the loop counted itself (authoritative: it saw every tick).
#[must_use]
pub fn loop_figures(plan: &SessionPlan, stats: &LoopStats) -> SessionSummary {
    let period_s = plan.period_s();
    SessionSummary {
        ticks: stats.ticks,
        duration_s: if stats.ticks == 0 {
            0.0
        } else {
            stats.last_t_ns as f64 * 1e-9 + period_s
        },
        period_s,
        stim_time_s: stats.stim_ticks as f64 * period_s,
        overruns: sat_u32(stats.overruns),
        missed_deadlines: sat_u32(stats.missed_deadlines),
        dropped_records: sat_u32(stats.recorder_drops),
        latency: (stats.latency.count() > 0).then(|| stats.latency.summary()),
        exec: (stats.exec.count() > 0).then(|| stats.exec.summary()),
        skipped_periods: stats.skipped_periods,
        longest_stall_ms: stats.longest_stall_ns as f64 * 1e-6,
        live_dropped_records: sat_u32(stats.live_drops),
        ..SessionSummary::new(period_s)
    }
}

/// The outcome of a simulated or replayed session: a normal end is completion.
#[must_use]
pub fn outcome_of_state(state: SupervisorState, fault_flags: u32) -> Outcome {
    match state {
        SupervisorState::Faulted => Outcome::Faulted(fault_message(fault_flags)),
        SupervisorState::EmergencyStopped => Outcome::EmergencyStopped,
        _ => Outcome::Completed,
    }
}
