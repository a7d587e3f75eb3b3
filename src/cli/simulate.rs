//! `fesd simulate`: the configured session on the simulated leg, recorded like a real one.
//!
//! The recording goes to `--out FILE` (replaced if it exists: the user named it) or to
//! `session.record` with `{subject}` and `{time}` expanded (never replaced: a taken name gets a
//! `-2`, `-3`, ... suffix); `session.record = ""` without `--out` records nothing. Parent
//! directories are created. Exit codes: 2 when the recording cannot be created (a path
//! problem: nothing ran), 1 when writing fails (disk full, file too large) or a fault latched.

use std::path::Path;

use super::{AppError, Outcome, SimulateArgs, load_config, unix_now_ns};
use crate::config::Config;
use crate::fault_message;
use crate::rt::{SimulateError, SimulateOutcome, simulate};
use crate::safety::SupervisorState;
use crate::telemetry::{
    McapRecorder, NullSink, RecordSink, RecorderOpenError, RecorderOptions, SessionInfo,
};

pub(super) fn run(args: &SimulateArgs) -> Result<Outcome, AppError> {
    let cfg = load_config(&args.cfg, &[])?;
    let duration_s = args.duration.unwrap_or(cfg.session.duration_s);
    let start_unix_ns = unix_now_ns();
    let target = match &args.out {
        Some(p) => Some((p.clone(), true)),
        None => cfg
            .record_path(start_unix_ns / 1_000_000_000)
            .map(|p| (p, false)),
    };
    let Some((path, overwrite)) = target else {
        let out = simulate(&cfg, duration_s, &mut NullSink).map_err(app_error)?;
        print_summary(args, &out, None);
        return Ok(outcome(&out));
    };

    let mut recorder = open_recorder(&cfg, &path, overwrite, start_unix_ns)?;
    let out = match simulate(&cfg, duration_s, &mut recorder) {
        Ok(out) => out,
        Err(e) => {
            // A session that never produced a tick leaves no recording behind.
            if recorder.message_counts()[0].1 == 0 {
                recorder.discard();
            }
            return Err(app_error(e));
        }
    };
    let last_t_ns = out.summary.ticks.saturating_sub(1) * cfg.loop_.period_ns();
    recorder
        .session_event(last_t_ns, "stop", &stop_reason(&out))
        .and_then(|()| recorder.finish(&out.summary))
        .map_err(|e| AppError::Runtime(e.to_string()))?;
    print_summary(args, &out, Some(recorder.path()));
    Ok(outcome(&out))
}

fn open_recorder(
    cfg: &Config,
    path: &Path,
    overwrite: bool,
    start_unix_ns: u64,
) -> Result<McapRecorder, AppError> {
    // A path that cannot be used is a usage problem (nothing ran); a failing write is not.
    let usage = |e: RecorderOpenError| match e {
        RecorderOpenError::Write { .. } => AppError::Runtime(e.to_string()),
        _ => AppError::Usage(e.to_string()),
    };
    let opts = RecorderOptions::from_config(&cfg.telemetry, overwrite).map_err(usage)?;
    let info = SessionInfo {
        cfg,
        start_unix_ns,
        mode: "simulate",
        // `simulate` always drives the simulated leg, whatever the configured devices.
        goniometer_kind: "sim",
        stimulator_kind: "sim",
        clock: "virtual",
    };
    McapRecorder::create(path, &info, &opts).map_err(usage)
}

fn stop_reason(out: &SimulateOutcome) -> String {
    match out.state {
        SupervisorState::Faulted => format!(
            "session stopped by a latched {}",
            fault_message(out.summary.fault_flags)
        ),
        SupervisorState::EmergencyStopped => "session ended by an emergency stop".to_string(),
        _ => "simulated duration reached: normal stop".to_string(),
    }
}

fn print_summary(args: &SimulateArgs, out: &SimulateOutcome, path: Option<&Path>) {
    if args.quiet {
        return;
    }
    println!("{}", out.summary);
    match path {
        Some(p) => {
            let size_mb = std::fs::metadata(p).map_or(f64::NAN, |m| m.len() as f64 / 1e6);
            println!("recording: {} ({size_mb:.1} MB)", p.display());
        }
        None => println!("recording: off (session.record = \"\")"),
    }
}

fn app_error(e: SimulateError) -> AppError {
    match e {
        SimulateError::Config(c) => AppError::Config(c),
        SimulateError::NoDuration => AppError::Usage(e.to_string()),
        // A rule base the controller cannot use is a bad input file, like a bad config.
        SimulateError::Controller(c) => AppError::Input(c.to_string()),
        other => AppError::Runtime(other.to_string()),
    }
}

fn outcome(out: &SimulateOutcome) -> Outcome {
    match out.state {
        SupervisorState::Faulted => Outcome::Faulted(fault_message(out.summary.fault_flags)),
        SupervisorState::EmergencyStopped => Outcome::EmergencyStopped,
        _ => Outcome::Completed,
    }
}
