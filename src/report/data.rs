//! What a report shows of one recording, read once and reduced to what a page can hold.
//!
//! The per-tick channels are reduced while they stream by: the time axis is cut into at most
//! [`MAX_BUCKETS`] buckets and each keeps the lowest and highest knee angle and the highest
//! pulse width, so an hour at 1 kHz costs the same memory as a minute and no swing peak
//! disappears between two plotted points. Cycles and events are few and kept whole.

use crate::replay::{Recording, RecordingReadError};
use crate::safety::fault_message;
use crate::telemetry::{CycleMsg, Event, Severity};

use super::ReportError;

/// Most buckets per trace: about two per pixel column of an A4 page at 150 dpi.
pub const MAX_BUCKETS: u64 = 2400;

/// Cycles at the start of a c2c session that the error figures leave out: the controller
/// is still finding the burst (the c2c scenarios judge from cycle 6 on).
pub const SETTLING_CYCLES: u32 = 5;

/// One bucket of the per-tick channels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bucket {
    /// Start of the bucket [s since session start].
    pub t_s: f64,
    /// Lowest and highest filtered knee angle in the bucket [deg].
    pub angle_min_deg: f64,
    /// See `angle_min_deg`.
    pub angle_max_deg: f64,
    /// The controller's reference at the end of the bucket [deg] (NaN when none).
    pub reference_deg: f64,
    /// Highest applied pulse width over the channels in the bucket [µs].
    pub pw_max_us: f64,
}

/// A recording reduced for the page.
#[derive(Debug, Clone)]
pub struct Trace {
    /// The file's name, for legends.
    pub label: String,
    /// Per-tick channels, bucketed.
    pub buckets: Vec<Bucket>,
    /// Each bucket holds exactly one tick (nothing was reduced).
    pub one_tick_per_bucket: bool,
    /// Every completed cycle.
    pub cycles: Vec<CycleMsg>,
    /// The events worth a mark on the time axis (warnings and errors, stops).
    pub marks: Vec<Event>,
    /// The session summary, in lines for a person.
    pub summary: Vec<String>,
    /// Session length [s].
    pub duration_s: f64,
}

/// Running totals while the states stream by.
#[derive(Debug, Default)]
struct Totals {
    ticks: u64,
    stim_ticks: u64,
    last_t_ns: u64,
    faults: u32,
}

impl Trace {
    /// Read `rec` into a trace labelled `label`.
    pub fn read(rec: &Recording, label: &str) -> Result<Self, ReportError> {
        let meta = rec.session();
        let period_ns = 1_000_000_000 / u64::from(meta.loop_rate_hz.max(1));
        let ticks = rec.message_count(crate::telemetry::messages::TOPIC_STATE);
        let bucket_ns = period_ns.max((ticks * period_ns).div_ceil(MAX_BUCKETS));
        let (buckets, totals) = bucket_states(rec, bucket_ns).map_err(|e| ReportError::Read {
            path: rec.path().to_path_buf(),
            reason: e.to_string(),
        })?;
        if totals.ticks == 0 {
            return Err(ReportError::NoTicks {
                path: rec.path().to_path_buf(),
            });
        }
        let duration_s = (totals.last_t_ns + period_ns) as f64 * 1e-9;
        let mut trace = Self {
            label: label.to_string(),
            buckets,
            one_tick_per_bucket: bucket_ns == period_ns,
            // Dose-finding test bursts are recorded as cycle records too; the page shows swings.
            cycles: rec
                .cycles()
                .iter()
                .filter(|c| c.dose_step == 0)
                .cloned()
                .collect(),
            marks: rec
                .events()
                .iter()
                .filter(|e| is_mark(e))
                .cloned()
                .collect(),
            summary: Vec::new(),
            duration_s,
        };
        trace.summary = summary_lines(rec, &trace, &totals, period_ns);
        Ok(trace)
    }
}

fn bucket_states(
    rec: &Recording,
    bucket_ns: u64,
) -> Result<(Vec<Bucket>, Totals), RecordingReadError> {
    let mut out: Vec<Bucket> = Vec::new();
    let mut totals = Totals::default();
    for msg in rec.states() {
        let s = msg?;
        let pw = s.pw_us.iter().fold(0.0f64, |m, &p| m.max(f64::from(p)));
        totals.ticks += 1;
        totals.stim_ticks += u64::from(pw > 0.0);
        totals.last_t_ns = s.t_ns;
        totals.faults |= s.fault_flags;
        let t_s = (s.t_ns / bucket_ns * bucket_ns) as f64 * 1e-9;
        match out.last_mut() {
            Some(b) if b.t_s == t_s => {
                b.angle_min_deg = b.angle_min_deg.min(s.knee_angle_deg);
                b.angle_max_deg = b.angle_max_deg.max(s.knee_angle_deg);
                b.pw_max_us = b.pw_max_us.max(pw);
                b.reference_deg = s.reference_deg;
            }
            _ => out.push(Bucket {
                t_s,
                angle_min_deg: s.knee_angle_deg,
                angle_max_deg: s.knee_angle_deg,
                reference_deg: s.reference_deg,
                pw_max_us: pw,
            }),
        }
    }
    Ok((out, totals))
}

/// Events marked on the time axis: faults, stops and anything a clinician should see.
fn is_mark(e: &Event) -> bool {
    e.severity == Severity::Error
        || e.kind.starts_with("fault.")
        || e.kind.starts_with("operator.")
        || e.kind == "session.stop"
        || e.kind == "supervisor.ramping_down"
}

fn summary_lines(rec: &Recording, trace: &Trace, totals: &Totals, period_ns: u64) -> Vec<String> {
    let meta = rec.session();
    let stim_s = (totals.stim_ticks * period_ns) as f64 * 1e-9;
    let mut lines = vec![
        format!(
            "subject {}  ·  {}  ·  {} ({} clock)  ·  controller {}  ·  leg model {}  ·  devices {}/{}",
            meta.subject_id,
            crate::monitor::view::local_time(meta.start_unix_ns),
            meta.mode,
            meta.clock,
            meta.controller_kind,
            meta.plant,
            meta.goniometer_kind,
            meta.stimulator_kind,
        ),
        format!(
            "duration {:.1} s at {} Hz  ·  {} cycles  ·  stimulation {:.1} s ({:.0} % of the session)",
            trace.duration_s,
            meta.loop_rate_hz,
            trace.cycles.len(),
            stim_s,
            100.0 * stim_s / trace.duration_s.max(f64::MIN_POSITIVE),
        ),
    ];
    lines.push(error_line(&trace.cycles));
    let ended = rec
        .summary()
        .and_then(|s| s.get("end_reason").cloned())
        .filter(|s| !s.is_empty());
    lines.push(match ended {
        Some(why) => format!("{}  ·  ended: {why}", fault_message(totals.faults)),
        None => fault_message(totals.faults),
    });
    lines
}

/// The cycle errors after settling, in one line.
fn error_line(cycles: &[CycleMsg]) -> String {
    let settled: Vec<f64> = cycles
        .iter()
        .filter(|c| c.cycle > SETTLING_CYCLES && c.error_deg.is_finite())
        .map(|c| c.error_deg.abs())
        .collect();
    if settled.is_empty() {
        return format!("cycle error: no cycle after the first {SETTLING_CYCLES}");
    }
    let mean = settled.iter().sum::<f64>() / settled.len() as f64;
    let max = settled.iter().fold(0.0f64, |m, &e| m.max(e));
    format!(
        "cycle error from cycle {}: mean |e| {mean:.2}°, max |e| {max:.2}° over {} cycles",
        SETTLING_CYCLES + 1,
        settled.len()
    )
}
