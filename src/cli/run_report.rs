//! What `fesd run` reports at the end: the loop's own figures as a [`SessionSummary`], the
//! one-line description of the real-time set-up, the end reason, and `--summary-json` (the
//! summary plus both latency histograms, read by scripts/bench-latency). Pure formatting and
//! one file write; nothing here touches a thread or a device.

use std::path::PathBuf;

use serde::Serialize;

use super::AppError;
use crate::config::Config;
use crate::fault_message;
use crate::rt::{LoopStats, RtSetupError, StopCause};
use crate::telemetry::SessionSummary;

pub(super) fn describe_rt(
    cfg: &Config,
    cpu: usize,
    errors: &[RtSetupError],
    locked: bool,
) -> String {
    let fifo = !errors
        .iter()
        .any(|e| matches!(e, RtSetupError::Priority { .. }));
    let pinned = !errors
        .iter()
        .any(|e| matches!(e, RtSetupError::Affinity { .. }));
    let dma = cfg.rt.dma_latency
        && !errors
            .iter()
            .any(|e| matches!(e, RtSetupError::DmaLatency { .. }));
    format!(
        "{}, {}, {}{}",
        if fifo {
            format!("SCHED_FIFO {}", cfg.rt.priority)
        } else {
            "normal scheduling".to_string()
        },
        if pinned {
            format!("CPU {cpu}")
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

pub(super) fn end_reason(cause: StopCause, flags: u32) -> String {
    match cause {
        StopCause::SessionEnd => "session.duration_s reached".to_string(),
        StopCause::Operator => "operator stop".to_string(),
        StopCause::Emergency => "emergency stop".to_string(),
        StopCause::Fault => fault_message(flags),
        StopCause::RampTimeout => "ramp-down timeout, escalated to an emergency stop".to_string(),
    }
}

/// The summary figures the loop counted itself (authoritative: it saw every tick).
pub(super) fn loop_figures(cfg: &Config, stats: &LoopStats) -> SessionSummary {
    let period_s = cfg.loop_.period_s();
    let sat = |v: u64| u32::try_from(v).unwrap_or(u32::MAX);
    SessionSummary {
        ticks: stats.ticks,
        duration_s: if stats.ticks == 0 {
            0.0
        } else {
            stats.last_t_ns as f64 * 1e-9 + period_s
        },
        period_s,
        stim_time_s: stats.stim_ticks as f64 * period_s,
        overruns: sat(stats.overruns),
        missed_deadlines: sat(stats.missed_deadlines),
        dropped_records: sat(stats.recorder_drops),
        latency: (stats.latency.count() > 0).then(|| stats.latency.summary()),
        exec: (stats.exec.count() > 0).then(|| stats.exec.summary()),
        skipped_periods: stats.skipped_periods,
        live_dropped_records: sat(stats.live_drops),
        ..SessionSummary::new(period_s)
    }
}

/// `--summary-json`: the summary plus both histograms, for scripts (scripts/bench-latency).
#[derive(Serialize)]
struct SummaryJson<'a> {
    summary: &'a SessionSummary,
    rate_hz: u32,
    rt: RtJson,
    latency_histogram_us: Vec<(u32, u64)>,
    latency_overflow: u64,
    latency_count: u64,
    exec_histogram_us: Vec<(u32, u64)>,
}

#[derive(Serialize)]
struct RtJson {
    required: bool,
    priority: u8,
    cpu: usize,
    memory_locked: bool,
    problems: Vec<String>,
}

pub(super) fn write_summary_json(
    path: &PathBuf,
    summary: &SessionSummary,
    stats: &LoopStats,
    cfg: &Config,
    cpu: usize,
    errors: &[RtSetupError],
    memory_locked: bool,
) -> Result<(), AppError> {
    let doc = SummaryJson {
        summary,
        rate_hz: cfg.loop_.rate_hz,
        rt: RtJson {
            required: cfg.rt.required,
            priority: cfg.rt.priority,
            cpu,
            memory_locked,
            problems: errors.iter().map(ToString::to_string).collect(),
        },
        latency_histogram_us: stats.latency.nonzero_bins(),
        latency_overflow: stats.latency.overflow(),
        latency_count: stats.latency.count(),
        exec_histogram_us: stats.exec.nonzero_bins(),
    };
    let text = serde_json::to_string_pretty(&doc)
        .map_err(|e| AppError::Runtime(format!("cannot serialise the summary: {e}")))?;
    std::fs::write(path, text).map_err(|e| {
        AppError::Runtime(format!(
            "cannot write the summary to {}: {e}",
            path.display()
        ))
    })
}
