//! `fesd simulate`.

use super::{AppError, Outcome, SimulateArgs, load_config};
use crate::fault_message;
use crate::rt::{SimulateError, simulate};
use crate::safety::SupervisorState;
use crate::telemetry::NullSink;

pub(super) fn run(args: &SimulateArgs) -> Result<Outcome, AppError> {
    let cfg = load_config(&args.cfg, &[])?;
    let duration_s = args.duration.unwrap_or(cfg.session.duration_s);
    let mut sink = NullSink;
    let out = simulate(&cfg, duration_s, &mut sink).map_err(|e| match e {
        SimulateError::Config(c) => AppError::Config(c),
        SimulateError::NoDuration => AppError::Usage(e.to_string()),
        other => AppError::Runtime(other.to_string()),
    })?;
    if !args.quiet {
        println!("{}", out.summary);
    }
    Ok(match out.state {
        SupervisorState::Faulted => Outcome::Faulted(fault_message(out.summary.fault_flags)),
        SupervisorState::EmergencyStopped => Outcome::EmergencyStopped,
        _ => Outcome::Completed,
    })
}
