//! `fesd replay RECORDING [--mode verify|plant] [--set k=v] [--summary-json FILE]`
//! (architecture.md §4, §9): parse, run [`crate::replay::verify`], print, pick the exit code.
//!
//! stdout: one line about the recording, then either `identical: N ticks` (exit 0) or
//! `diverged at tick T (t = S s): FIELD recorded R, replayed P` (exit 1) as the last line. A
//! recording cut short or damaged replays as far as it can be read, with one `warning:` line
//! on stderr and the usual exit code; one that cannot be opened exits 2 with one line.
//! `--mode plant` prints a table of per-cycle peak extensions and ends with `rms_deg: X` and
//! `max_abs_deg: Y`.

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
    /// Drive the simulated leg with the recorded stimulation; compare the knee angles.
    Plant,
    /// Run the recorded configuration (changed by --set) on the simulated leg; record to --out.
    Closed,
}

impl ReplayMode {
    fn name(self) -> &'static str {
        match self {
            ReplayMode::Verify => "verify",
            ReplayMode::Plant => "plant",
            ReplayMode::Closed => "closed",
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
    /// The what-if recording of `--mode closed` (required there; replaced if it exists).
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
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
    match args.mode {
        ReplayMode::Plant => return run_plant(args),
        ReplayMode::Closed => return run_closed(args),
        ReplayMode::Verify => {}
    }
    let started = Instant::now();
    let out = replay::verify(&args.recording, &args.set).map_err(app_error)?;
    let wall_s = started.elapsed().as_secs_f64();
    let speed_x = if wall_s > 0.0 {
        out.recorded_s / wall_s
    } else {
        f64::INFINITY
    };
    describe(&args.recording, &out.session);
    warn(out.ticks, out.read_error.as_ref(), &out.end);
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

fn app_error(e: replay::ReplayError) -> AppError {
    match e {
        e @ (replay::ReplayError::Open(_) | replay::ReplayError::NoTicks { .. }) => {
            AppError::Input(e.to_string())
        }
        replay::ReplayError::Config(e) => AppError::Config(e),
        replay::ReplayError::Plan(e) => AppError::Plan(e),
        e @ replay::ReplayError::Leg(_) => AppError::Input(e.to_string()),
    }
}

/// `--mode plant`: the per-cycle table, then `rms_deg:` and `max_abs_deg:` as the last lines.
fn run_plant(args: &ReplayArgs) -> Result<Outcome, AppError> {
    let started = Instant::now();
    let out = replay::plant(&args.recording, &args.set).map_err(app_error)?;
    let wall_s = started.elapsed().as_secs_f64();
    let speed_x = if wall_s > 0.0 {
        out.recorded_s / wall_s
    } else {
        0.0
    };
    describe(&args.recording, &out.session);
    warn(out.ticks, out.read_error.as_ref(), &out.end);
    say(&format!(
        "recorded ({} plant) vs simulated ({} plant) knee angle over {:.1} s, {} ticks:",
        out.session.plant, out.plant, out.recorded_s, out.compared
    ));
    if !out.cycles.is_empty() {
        say("cycle  recorded_ext_deg  simulated_ext_deg  error_deg");
        for c in &out.cycles {
            say(&format!(
                "{:>5}  {:>16.2}  {:>17.2}  {:>9.2}",
                c.cycle,
                c.recorded_deg,
                c.simulated_deg,
                c.error_deg()
            ));
        }
    }
    if let Some(p) = &args.summary_json {
        let peaks: Vec<f64> = out
            .cycles
            .iter()
            .map(replay::CyclePeak::error_deg)
            .collect();
        let json = serde_json::json!({
            "mode": "plant",
            "recording": args.recording.display().to_string(),
            "ticks": out.ticks,
            "truncated": out.read_error.is_some() || out.end != RecordingEnd::Complete,
            "speed_x": speed_x,
            "plant": out.plant,
            "recorded_plant": out.session.plant,
            "rms_deg": finite(out.rms_deg),
            "max_abs_deg": finite(out.max_abs_deg),
            "cycle_peak_errors_deg": peaks,
        });
        write_json(p, &json)?;
    }
    say(&format!("rms_deg: {:.4}", out.rms_deg));
    say(&format!("max_abs_deg: {:.4}", out.max_abs_deg));
    Ok(Outcome::Completed)
}

/// `--mode closed`: the what-if session, its summary and where it was recorded.
fn run_closed(args: &ReplayArgs) -> Result<Outcome, AppError> {
    let Some(out_path) = &args.out else {
        return Err(AppError::Usage(
            "--mode closed writes a new recording: give it with --out FILE".to_string(),
        ));
    };
    let started = Instant::now();
    let out = replay::closed(&args.recording, &args.set, out_path).map_err(|e| match e {
        replay::ClosedError::Replay(e) => app_error(e),
        replay::ClosedError::Recorder(e) => AppError::Recording(e),
        replay::ClosedError::Simulate(e) => AppError::Simulate(e),
        e @ replay::ClosedError::Write(_) => AppError::Runtime(e.to_string()),
    })?;
    let wall_s = started.elapsed().as_secs_f64();
    describe(&args.recording, &out.session);
    if out.changes.is_empty() {
        say("what-if: the recorded configuration, unchanged");
    } else {
        say(&format!("what-if: --set {}", out.changes.join(" --set ")));
    }
    say(&out.out.summary.to_string());
    if let Some(p) = &args.summary_json {
        let recorded_s = out.out.summary.ticks as f64 * out.out.summary.period_s;
        let json = serde_json::json!({
            "mode": "closed",
            "recording": args.recording.display().to_string(),
            "ticks": out.out.summary.ticks,
            "truncated": false,
            "speed_x": if wall_s > 0.0 { recorded_s / wall_s } else { 0.0 },
            "changes": out.changes,
            "out": out.path.display().to_string(),
        });
        write_json(p, &json)?;
    }
    super::run_report::print_recording(Some(&out.path));
    Ok(Outcome::of(&out.out.end, None))
}

fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

fn write_json(path: &Path, value: &impl Serialize) -> Result<(), AppError> {
    let text = serde_json::to_string_pretty(value)
        .map_err(|e| AppError::Runtime(format!("--summary-json: {e}")))?;
    std::fs::write(path, text + "\n").map_err(|e| {
        AppError::Runtime(format!(
            "--summary-json {}: cannot write it ({e})",
            path.display()
        ))
    })
}

fn describe(path: &Path, s: &replay::SessionMeta) {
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
fn warn(ticks: u64, read_error: Option<&replay::TickReadError>, end: &RecordingEnd) {
    if let Some(e) = read_error {
        tell(&format!("warning: replay stopped after {ticks} ticks: {e}"));
    } else if let RecordingEnd::Truncated { reason, .. } = end {
        tell(&format!(
            "warning: the recording is cut short or damaged ({reason}); replayed its {ticks} complete ticks"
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
