//! `fesd replay RECORDING [--mode verify] [--set k=v] [--summary-json FILE]`
//! (architecture.md §4, §9): parse, run [`crate::replay::verify`], print, pick the exit code.
//!
//! stdout: one line about the recording, then either `identical: N ticks` (exit 0) or
//! `diverged at tick T (t = S s): FIELD recorded R, replayed P` (exit 1) as the last line. A
//! recording cut short or damaged replays as far as it can be read, with one `warning:` line
//! on stderr and the usual exit code; one that cannot be opened exits 2 with one line.

use std::path::{Path, PathBuf};
use std::time::Instant;

use clap::{Args, ValueEnum};
use serde::Serialize;

use super::{AppError, Outcome, say, tell};
use crate::replay::{self, Divergence, RecordingEnd, VerifyOutcome};

/// What a replay does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ValueEnum)]
pub enum ReplayMode {
    /// Feed the recorded inputs to the recorded configuration; compare every output bit for bit.
    #[default]
    Verify,
}

impl ReplayMode {
    fn name(self) -> &'static str {
        match self {
            ReplayMode::Verify => "verify",
        }
    }
}

/// Arguments of `replay`.
#[derive(Debug, Args, Clone)]
pub struct ReplayArgs {
    /// The recording (MCAP) to replay.
    #[arg(value_name = "RECORDING")]
    pub recording: PathBuf,
    /// What to do with it.
    #[arg(long, value_enum, default_value_t = ReplayMode::Verify)]
    pub mode: ReplayMode,
    /// Change a key of the recorded configuration, e.g. --set controller.c2c.k_e_per_deg=0.02
    /// (repeatable; TOML values as in `fesd run`).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Also write a JSON summary of the replay to FILE.
    #[arg(long, value_name = "FILE")]
    pub summary_json: Option<PathBuf>,
}

/// `--summary-json` (architecture.md §9).
#[derive(Debug, Serialize)]
struct Summary<'a> {
    mode: &'static str,
    recording: String,
    ticks: u64,
    truncated: bool,
    speed_x: f64,
    identical: bool,
    first_divergence: Option<DivergenceJson<'a>>,
}

#[derive(Debug, Serialize)]
struct DivergenceJson<'a> {
    tick: u64,
    t_s: f64,
    field: &'a str,
    recorded: &'a str,
    replayed: &'a str,
}

pub(super) fn run(args: &ReplayArgs) -> Result<Outcome, AppError> {
    if let Some(p) = &args.summary_json {
        super::run_report::check_writable(p)?;
    }
    let started = Instant::now();
    let out = replay::verify(&args.recording, &args.set).map_err(|e| match e {
        e @ (replay::ReplayError::Open(_) | replay::ReplayError::NoTicks { .. }) => {
            AppError::Input(e.to_string())
        }
        replay::ReplayError::Config(e) => AppError::Config(e),
        replay::ReplayError::Plan(e) => AppError::Plan(e),
    })?;
    let wall_s = started.elapsed().as_secs_f64();
    let speed_x = if wall_s > 0.0 {
        out.recorded_s / wall_s
    } else {
        f64::INFINITY
    };
    describe(&args.recording, &out);
    warn_damage(&out);
    if let Some(p) = &args.summary_json {
        write_summary(p, args, &out, speed_x)?;
    }
    match &out.divergence {
        None => {
            say(&format!(
                "replayed {:.1} s at {speed_x:.0}x real time",
                out.recorded_s
            ));
            say(&format!("identical: {} ticks", out.ticks));
            Ok(Outcome::Completed)
        }
        Some(d) => {
            say(&format!(
                "diverged at tick {} (t = {:.3} s): {} recorded {}, replayed {}",
                d.tick,
                d.t_ns as f64 * 1e-9,
                d.field,
                d.recorded,
                d.replayed
            ));
            Ok(Outcome::Faulted(format!(
                "the replay differs from the recording from tick {}",
                d.tick
            )))
        }
    }
}

fn describe(path: &Path, out: &VerifyOutcome) {
    let s = &out.session;
    let changed = if s.overrides.is_empty() {
        String::new()
    } else {
        format!(", recorded with --set {}", s.overrides.join(" --set "))
    };
    say(&format!(
        "replaying {} ({} session of subject {}, controller {}, {} Hz, {} goniometer, {} stimulator{changed})",
        path.display(),
        s.mode,
        s.subject_id,
        s.controller_kind,
        s.loop_rate_hz,
        s.goniometer_kind,
        s.stimulator_kind,
    ));
}

/// The one `warning:` line of a recording that could not be read to its end.
fn warn_damage(out: &VerifyOutcome) {
    if let Some(e) = &out.read_error {
        tell(&format!(
            "warning: replay stopped after {} ticks: {e}",
            out.ticks
        ));
    } else if let RecordingEnd::Truncated { reason, .. } = &out.end {
        tell(&format!(
            "warning: the recording is cut short or damaged ({reason}); replayed its {} complete ticks",
            out.ticks
        ));
    }
}

fn write_summary(
    path: &Path,
    args: &ReplayArgs,
    out: &VerifyOutcome,
    speed_x: f64,
) -> Result<(), AppError> {
    let div = out
        .divergence
        .as_ref()
        .map(|d: &Divergence| DivergenceJson {
            tick: d.tick,
            t_s: d.t_ns as f64 * 1e-9,
            field: &d.field,
            recorded: &d.recorded,
            replayed: &d.replayed,
        });
    let summary = Summary {
        mode: args.mode.name(),
        recording: args.recording.display().to_string(),
        ticks: out.ticks,
        truncated: out.read_error.is_some() || out.end != RecordingEnd::Complete,
        speed_x: if speed_x.is_finite() { speed_x } else { 0.0 },
        identical: out.identical(),
        first_divergence: div,
    };
    let text = serde_json::to_string_pretty(&summary)
        .map_err(|e| AppError::Runtime(format!("--summary-json: {e}")))?;
    std::fs::write(path, text + "\n").map_err(|e| {
        AppError::Runtime(format!(
            "--summary-json {}: cannot write it ({e})",
            path.display()
        ))
    })
}
