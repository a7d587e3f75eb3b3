//! What `fesd run` and `fesd simulate` write besides the summary: where the recording went
//! and what to do with it, and `--summary-json` (the summary plus both latency histograms,
//! read by scripts/bench-latency).

use std::path::Path;

use serde::Serialize;

use super::AppError;
use crate::session::{RunReport, SessionPlan};
use crate::telemetry::SessionSummary;

/// The recording's path and the commands that open it (the last lines of every session).
pub(super) fn print_recording(path: Option<&Path>) {
    match path {
        Some(p) => {
            let size_mb = std::fs::metadata(p).map_or(f64::NAN, |m| m.len() as f64 / 1e6);
            super::say(&format!("recording: {} ({size_mb:.1} MB)", p.display()));
            super::say(&format!(
                "  plot it:   fesd report {} --out {}",
                p.display(),
                p.with_extension("svg").display()
            ));
            super::say(&format!("  replay it: fesd replay {}", p.display()));
        }
        None => super::say("recording: off (session.record = \"\")"),
    }
}

/// Fail now, before the session, when `path` cannot be written.
pub(super) fn check_writable(path: &Path) -> Result<(), AppError> {
    std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .map(drop)
        .map_err(|e| {
            AppError::Usage(format!(
                "--summary-json {}: cannot write it ({e}); nothing was stimulated",
                path.display()
            ))
        })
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
    path: &Path,
    plan: &SessionPlan,
    report: &RunReport,
) -> Result<(), AppError> {
    let stats = &report.stats;
    let doc = SummaryJson {
        summary: &report.summary,
        rate_hz: plan.rate_hz,
        rt: RtJson {
            required: plan.rt_required,
            priority: plan.rt_thread.priority,
            cpu: plan.rt_thread.cpu,
            memory_locked: report.memory_locked,
            problems: report.rt_problems.iter().map(ToString::to_string).collect(),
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
