//! `fesd simulate`: the configured session on the simulated leg, recorded like a real one
//! ([`crate::session::simulate()`]).
//!
//! The recording goes to `--out FILE` (replaced if it exists: the user named it) or to
//! `session.record` with `{subject}` and `{time}` expanded (never replaced: a taken name gets a
//! `-2`, `-3`, ... suffix); `session.record = ""` without `--out` records nothing. Parent
//! directories are created. Exit codes: 2 when the recording cannot be created (a path
//! problem: nothing ran), 1 when writing fails (disk full, file too large) or a fault latched.

use super::run_report::print_recording;
use super::{AppError, SimulateArgs, load_config};
use crate::session::{
    self, Outcome, RecordTarget, RecordedAs, SessionPlan, SimulateOutcome, open_recorder,
    outcome_of_state, unix_now_ns,
};
use crate::telemetry::{NullSink, RecordSink, SessionEventKind};

pub(super) fn run(args: &SimulateArgs) -> Result<Outcome, AppError> {
    let cfg = load_config(&args.cfg, &[])?;
    let mut plan = SessionPlan::new(&cfg)?;
    if let Some(d) = args.duration {
        plan.set_duration_s(d)?;
    }
    let start_unix_ns = unix_now_ns();
    let Some(target) = RecordTarget::choose(&plan, args.out.clone(), start_unix_ns / 1_000_000_000)
    else {
        let out = session::simulate(&plan, &mut NullSink)?;
        print_summary(args, &out, None);
        return Ok(outcome(&out));
    };
    let how = RecordedAs {
        mode: "simulate",
        clock: "virtual",
        // `simulate` always drives the simulated leg, whatever the configured devices.
        devices: ("sim", "sim"),
        sample_rate_hz: plan.devices.sim.sample_rate_hz,
        start_unix_ns,
    };
    let mut recorder = open_recorder(&plan, &target, &how)?;
    let out = session::simulate(&plan, &mut recorder)?;
    if out.summary.ticks == 0 {
        // A session that never produced a tick leaves no recording behind.
        recorder.discard();
        return Ok(outcome(&out));
    }
    let last_t_ns = out.summary.ticks.saturating_sub(1) * plan.period_ns;
    let closed = recorder
        .session_event(last_t_ns, SessionEventKind::Stop, &stop_reason(&out))
        .and_then(|()| recorder.finish(&out.summary));
    if let (Err(e), None) = (&closed, &out.record_error) {
        return Ok(Outcome::Faulted(format!(
            "the session ran, but the recording failed: {e}"
        )));
    }
    print_summary(args, &out, Some(recorder.path()));
    Ok(outcome(&out))
}

fn stop_reason(out: &SimulateOutcome) -> String {
    match outcome_of_state(out.state(), out.summary.fault_flags) {
        Outcome::Faulted(m) => format!("session stopped by a latched {m}"),
        Outcome::EmergencyStopped => "session ended by an emergency stop".to_string(),
        _ => "simulated duration reached: normal stop".to_string(),
    }
}

fn print_summary(args: &SimulateArgs, out: &SimulateOutcome, path: Option<&std::path::Path>) {
    if args.quiet {
        return;
    }
    super::say(&out.summary.to_string());
    print_recording(path);
}

fn outcome(out: &SimulateOutcome) -> Outcome {
    Outcome::of(
        &out.end,
        out.record_error
            .as_ref()
            .map(ToString::to_string)
            .as_deref(),
    )
}
