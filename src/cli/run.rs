//! `fesd run` (the default command): parse, plan, run the real-time session
//! ([`crate::session::run()`]), print the summary, map the outcome to the exit code.
//!
//! Exit codes: 0 the session ran its `session.duration_s`; 1 a latched fault (device, sensor,
//! loop stall, heartbeat, recorder) or a thread that failed; 2 usage or configuration,
//! including real-time privileges missing while `rt.required = true` (nothing has been
//! stimulated when that is reported); 3 normal stop by the operator (SIGINT, SIGTERM, SIGHUP,
//! `fesd stop`); 4 emergency stop (a second signal, `fesd stop --emergency`, the device).

use super::run_report::{check_writable, print_recording, write_summary_json};
use super::{AppError, RunArgs, load_config};
use crate::session::{self, Outcome, RecordTarget, RunClock, RunOptions, SessionPlan, unix_now_ns};

pub(super) fn run(args: &RunArgs) -> Result<Outcome, AppError> {
    let cfg = load_config(&args.cfg, &[])?;
    let mut plan = SessionPlan::new(&cfg)?;
    if let Some(d) = args.duration {
        plan.set_duration_s(d)?;
    }
    // Outputs are checked before anything is stimulated, not found unwritable afterwards.
    if let Some(path) = &args.summary_json {
        check_writable(path)?;
    }
    let record = RecordTarget::choose(&plan, args.record.clone(), unix_now_ns() / 1_000_000_000);
    let report = session::run(
        &plan,
        &RunOptions {
            record,
            clock: RunClock::Monotonic,
        },
    )?;
    super::say(&report.summary.to_string());
    print_recording(report.record_path.as_deref());
    if report.publish_errors > 0 {
        tracing::info!(
            "note: {} live samples could not be published",
            report.publish_errors
        );
    }
    if let Some(path) = &args.summary_json {
        write_summary_json(path, &plan, &report)?;
    }
    if let Some(msg) = report.thread_failure {
        return Ok(Outcome::Faulted(msg));
    }
    Ok(match &report.end {
        Some(end) => Outcome::of(end, report.record_error.as_deref()),
        None => Outcome::Faulted(
            "the rt thread failed (internal error); Stop was sent to the stimulator".to_string(),
        ),
    })
}
