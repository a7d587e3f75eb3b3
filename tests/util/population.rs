//! A simulated subject population for the cycle-to-cycle controller (issue 12), shared by
//! `tests/population_c2c.rs` and `examples/population.rs`.
//!
//! One shipped configuration is run, unchanged apart from the subject keys under `[leg]`,
//! in process (`session::simulate` into a sink that keeps only the cycle records) on every
//! subject of the population: `leg.fmax_scale` from weak to strong, both plants, fatigue and
//! spasticity on and off, and a few (seed, initial angle) variants. The figure of merit is the
//! worst |max extension − target| over the cycles from [`FROM_CYCLE`] on.

#![allow(dead_code)]

use std::path::Path;

use fesd::config::Config;
use fesd::control::CycleRecord;
use fesd::rt::TickRecord;
use fesd::safety::SupervisorState;
use fesd::session::{SessionPlan, simulate};
use fesd::telemetry::{RecordSink, RecordWriteError};

/// The criterion applies from this cycle on.
pub const FROM_CYCLE: u32 = 10;
/// Quadriceps strengths of the population (`leg.fmax_scale`).
pub const FMAX_SCALES: [f64; 6] = [0.3, 0.45, 0.6, 0.7, 0.85, 1.0];
/// Plants.
pub const PLANTS: [&str; 2] = ["riener", "thesis"];
/// (seed, initial angle) variants; `None` is the passive equilibrium.
pub const VARIANTS: [(u64, Option<f64>); 2] = [(1, None), (7, Some(40.0))];

/// One simulated subject.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Subject {
    pub plant: &'static str,
    pub fmax_scale: f64,
    pub fatigue: bool,
    pub spasticity: bool,
    pub seed: u64,
    pub initial_angle_deg: Option<f64>,
}

impl Subject {
    /// The `--set` overrides that make the shipped configuration this subject.
    pub fn overrides(&self, duration_s: f64) -> Vec<String> {
        let mut v = vec![
            format!("leg.plant={}", self.plant),
            format!("leg.fmax_scale={}", self.fmax_scale),
            format!("leg.fatigue={}", self.fatigue),
            format!("leg.spasticity={}", self.spasticity),
            format!("leg.seed={}", self.seed),
            format!("session.duration_s={duration_s}"),
        ];
        if let Some(a) = self.initial_angle_deg {
            v.push(format!("leg.initial_angle_deg={a}"));
        }
        v
    }

    /// Short label: plant, fmax, F/S switches, seed.
    pub fn label(&self) -> String {
        format!(
            "{:<6} fmax {:.2} {}{} seed {} init {}",
            self.plant,
            self.fmax_scale,
            if self.fatigue { "F" } else { "-" },
            if self.spasticity { "S" } else { "-" },
            self.seed,
            self.initial_angle_deg
                .map_or_else(|| "eq".to_string(), |a| format!("{a:.0}")),
        )
    }
}

/// The whole population, in a fixed order.
pub fn population() -> Vec<Subject> {
    let mut v = Vec::new();
    for &plant in &PLANTS {
        for &fmax_scale in &FMAX_SCALES {
            for fatigue in [false, true] {
                for spasticity in [false, true] {
                    for &(seed, initial_angle_deg) in &VARIANTS {
                        v.push(Subject {
                            plant,
                            fmax_scale,
                            fatigue,
                            spasticity,
                            seed,
                            initial_angle_deg,
                        });
                    }
                }
            }
        }
    }
    v
}

/// Keeps the cycle records and the worst fault flags of a simulated session.
#[derive(Default)]
struct CycleSink {
    cycles: Vec<CycleRecord>,
    dose_steps: Vec<CycleRecord>,
    fault_flags: u32,
    pw_max_us: f32,
}

impl RecordSink for CycleSink {
    fn write(&mut self, r: &TickRecord) -> Result<(), RecordWriteError> {
        if let Some(c) = r.cycle {
            if c.dose_step == 0 {
                self.cycles.push(c);
            } else {
                self.dose_steps.push(c);
            }
        }
        self.fault_flags |= r.fault_flags;
        for &p in &r.pw_us {
            self.pw_max_us = self.pw_max_us.max(p);
        }
        Ok(())
    }
}

/// What one subject's session gave.
#[derive(Debug, Clone)]
pub struct Outcome {
    pub subject: Subject,
    pub target_deg: f64,
    /// Swing cycles completed (dose-finding steps not counted).
    pub cycles: usize,
    /// Worst |max extension − target| from [`FROM_CYCLE`] on [deg] (∞ if no such cycle).
    pub worst_error_deg: f64,
    /// Smallest max extension from [`FROM_CYCLE`] on (how far the knee got) [deg].
    pub best_extension_deg: f64,
    /// Largest max extension from [`FROM_CYCLE`] on [deg].
    pub worst_extension_deg: f64,
    /// Any fault latched during the session.
    pub fault_flags: u32,
    /// Largest applied pulse width [µs].
    pub pw_max_us: f32,
    /// Final supervisor state.
    pub state: SupervisorState,
    /// The swing cycle records (for diagnosis).
    pub records: Vec<CycleRecord>,
    /// The dose-finding steps, if the staircase ran.
    pub dose_steps: Vec<CycleRecord>,
}

/// Run `config` (a shipped file) on `subject` for `duration_s`, with `extra` overrides after
/// the subject's.
pub fn run(config: &Path, subject: Subject, duration_s: f64, extra: &[String]) -> Outcome {
    let mut sets = subject.overrides(duration_s);
    sets.extend_from_slice(extra);
    let cfg = Config::load(config, &sets)
        .unwrap_or_else(|e| panic!("{}: {e} ({sets:?})", config.display()));
    let mut plan = SessionPlan::new(&cfg).unwrap_or_else(|e| panic!("plan: {e}"));
    plan.set_duration_s(duration_s).expect("duration");
    let mut sink = CycleSink::default();
    let out = simulate(&plan, &mut sink).unwrap_or_else(|e| panic!("simulate: {e}"));
    let target_deg = cfg.controller.target_deg;
    let from: Vec<&CycleRecord> = sink
        .cycles
        .iter()
        .filter(|c| c.cycle >= FROM_CYCLE)
        .collect();
    let worst_error_deg = if from.is_empty() {
        f64::INFINITY
    } else {
        from.iter()
            .map(|c| (c.max_extension_deg - target_deg).abs())
            .fold(0.0, f64::max)
    };
    Outcome {
        subject,
        target_deg,
        cycles: sink.cycles.len(),
        worst_error_deg,
        best_extension_deg: from
            .iter()
            .map(|c| c.max_extension_deg)
            .fold(f64::INFINITY, f64::min),
        worst_extension_deg: from
            .iter()
            .map(|c| c.max_extension_deg)
            .fold(f64::NEG_INFINITY, f64::max),
        fault_flags: sink.fault_flags,
        pw_max_us: sink.pw_max_us,
        state: out.state(),
        records: sink.cycles,
        dose_steps: sink.dose_steps,
    }
}

/// Run every subject, on `threads` worker threads; the result keeps the population order.
pub fn run_all(
    config: &Path,
    subjects: &[Subject],
    duration_s: f64,
    extra: &[String],
    threads: usize,
) -> Vec<Outcome> {
    let threads = threads.max(1);
    let mut slots: Vec<Option<Outcome>> = vec![None; subjects.len()];
    std::thread::scope(|s| {
        let chunks: Vec<_> = slots
            .chunks_mut(subjects.len().div_ceil(threads).max(1))
            .zip(subjects.chunks(subjects.len().div_ceil(threads).max(1)))
            .map(|(out, subj)| {
                s.spawn(move || {
                    for (o, &sub) in out.iter_mut().zip(subj) {
                        *o = Some(run(config, sub, duration_s, extra));
                    }
                })
            })
            .collect();
        for c in chunks {
            c.join().expect("worker");
        }
    });
    slots.into_iter().flatten().collect()
}

/// Worker threads for the population runs: the machine's parallelism, at most 4.
pub fn default_threads() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get().min(4))
}

/// Subject class: plant, fmax, fatigue, spasticity (seeds and initial angles pooled).
pub fn class_key(s: &Subject) -> String {
    format!(
        "{:<6} {:.2} {:<3} {:<3}",
        s.plant,
        s.fmax_scale,
        if s.fatigue { "on" } else { "off" },
        if s.spasticity { "on" } else { "off" }
    )
}

/// The table of worst errors per subject class: one row per class, one column per run set
/// (`columns[i]` is the header of `results[i]`).
pub fn table(columns: &[String], results: &[Vec<Outcome>]) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = write!(s, "| plant | fmax | fatigue | spasticity |");
    for c in columns {
        let _ = write!(s, " {c} |");
    }
    s.push('\n');
    let _ = write!(s, "|---|---|---|---|");
    for _ in columns {
        s.push_str("---|");
    }
    s.push('\n');
    let Some(first) = results.first() else {
        return s;
    };
    let mut keys: Vec<String> = Vec::new();
    for o in first {
        let k = class_key(&o.subject);
        if !keys.contains(&k) {
            keys.push(k);
        }
    }
    for k in &keys {
        let cells: Vec<&str> = k.split_whitespace().collect();
        let _ = write!(s, "| {} |", cells.join(" | "));
        for r in results {
            let w = r
                .iter()
                .filter(|o| &class_key(&o.subject) == k)
                .map(|o| o.worst_error_deg)
                .fold(0.0, f64::max);
            let _ = write!(s, " {w:.2} |");
        }
        s.push('\n');
    }
    s
}
