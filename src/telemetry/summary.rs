//! The session summary: built from the records as they pass, printed at exit and stored in the
//! recording (`fesd.summary` metadata).

use std::fmt;

use serde::Serialize;

use crate::control::CycleRecord;
use crate::rt::{LatencySummary, TickRecord};

/// What a session did, in numbers.
#[derive(Debug, Clone, PartialEq, Serialize, Default)]
pub struct SessionSummary {
    /// Ticks run.
    pub ticks: u64,
    /// Session time [s] (virtual in `simulate`).
    pub duration_s: f64,
    /// Loop period [s].
    pub period_s: f64,
    /// Time with any channel stimulating (applied PW > 0) [s].
    pub stim_time_s: f64,
    /// Largest applied pulse width [µs].
    pub pw_max_applied_us: f64,
    /// Completed swing cycles.
    pub cycles: Vec<CycleRecord>,
    /// Latched faults at the end.
    pub fault_flags: u32,
    /// Supervisor state at the end (numeric, as recorded).
    pub supervisor_state: u8,
    /// Overrunning ticks.
    pub overruns: u32,
    /// Deadlines missed (woke later than one period).
    pub missed_deadlines: u32,
    /// Records dropped by full queues.
    pub dropped_records: u32,
    /// Wake-up latency, for real-time sessions.
    pub latency: Option<LatencySummary>,
    /// Work per tick (wake-up to end of step), for real-time sessions.
    pub exec: Option<LatencySummary>,
    /// Deadlines skipped after overruns.
    pub skipped_periods: u64,
    /// Longest time between two completed ticks [ms] (the figure `rt.stall_fault_ms` bounds;
    /// one period when the loop never stalled; 0 when unknown, e.g. in `simulate`).
    pub longest_stall_ms: f64,
    /// Records dropped by a full live (bridge) queue; the recording is unaffected.
    pub live_dropped_records: u32,
    /// Why the session ended, in a few words (empty when not known, e.g. in `simulate`).
    pub end_reason: String,
    /// The stimulator took the final Stop (false when it failed or was never sent).
    pub stop_sent: bool,
}

impl SessionSummary {
    /// An empty summary for a loop of period `period_s`.
    #[must_use]
    pub fn new(period_s: f64) -> Self {
        Self {
            period_s,
            ..Self::default()
        }
    }

    /// Account one record.
    pub fn observe(&mut self, r: &TickRecord) {
        self.ticks += 1;
        self.duration_s = (r.t_ns as f64 * 1e-9) + self.period_s;
        let pw = r.pw_us.iter().fold(0.0f32, |a, &b| a.max(b));
        if pw > 0.0 {
            self.stim_time_s += self.period_s;
        }
        self.pw_max_applied_us = self.pw_max_applied_us.max(f64::from(pw));
        if let Some(c) = r.cycle {
            self.cycles.push(c);
        }
        self.fault_flags = r.fault_flags;
        self.supervisor_state = r.supervisor_state;
        self.overruns = r.overruns;
        self.missed_deadlines = r.missed_deadlines;
        self.dropped_records = self.dropped_records.max(r.queue_drops);
    }
}

impl fmt::Display for SessionSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "session: {:.2} s, {} ticks at {:.0} Hz",
            self.duration_s,
            self.ticks,
            1.0 / self.period_s
        )?;
        writeln!(
            f,
            "stimulation: {:.2} s in total, largest pulse width {:.0} us",
            self.stim_time_s, self.pw_max_applied_us
        )?;
        let ext: Vec<String> = self
            .cycles
            .iter()
            .map(|c| format!("{:.1}", c.max_extension_deg))
            .collect();
        if ext.is_empty() {
            writeln!(f, "cycles: none")?;
        } else {
            let shown = if ext.len() > 12 {
                format!(
                    "{} ... {}",
                    ext[..6].join(" "),
                    ext[ext.len() - 6..].join(" ")
                )
            } else {
                ext.join(" ")
            };
            writeln!(f, "cycles: {}; extension peaks [deg]: {shown}", ext.len())?;
            let errs: Vec<f64> = self
                .cycles
                .iter()
                .map(|c| c.error_deg)
                .filter(|e| e.is_finite())
                .collect();
            if !errs.is_empty() {
                let last = errs
                    .iter()
                    .rev()
                    .take(10)
                    .map(|e| e.abs())
                    .fold(0.0, f64::max);
                writeln!(
                    f,
                    "cycle error: last {:.2} deg, largest |error| of the last 10 cycles {last:.2} deg",
                    errs[errs.len() - 1]
                )?;
            }
        }
        if let Some(l) = self.latency {
            writeln!(
                f,
                "wake-up latency [us]: p50 {:.1}  p99 {:.1}  p99.9 {:.1}  max {:.1}",
                l.p50_us, l.p99_us, l.p999_us, l.max_us
            )?;
        }
        if let Some(l) = self.exec {
            writeln!(
                f,
                "tick work [us]: p50 {:.1}  p99 {:.1}  p99.9 {:.1}  max {:.1}",
                l.p50_us, l.p99_us, l.p999_us, l.max_us
            )?;
        }
        if !self.end_reason.is_empty() {
            writeln!(f, "ended: {}", self.end_reason)?;
        }
        write!(
            f,
            "overruns: {}, missed deadlines: {}, dropped records: {}, faults: {:#06x}",
            self.overruns, self.missed_deadlines, self.dropped_records, self.fault_flags
        )?;
        if self.longest_stall_ms > 0.0 {
            write!(f, ", longest stall: {:.1} ms", self.longest_stall_ms)?;
        }
        if self.skipped_periods > 0 || self.live_dropped_records > 0 {
            write!(
                f,
                "\nskipped periods: {}, dropped live samples: {}",
                self.skipped_periods, self.live_dropped_records
            )?;
        }
        Ok(())
    }
}
