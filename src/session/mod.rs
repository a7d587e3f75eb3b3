//! The session room: assembles a session from a validated configuration and runs it.
//!
//! * [`SessionPlan`] — built once from [`Config`](crate::config::Config): typed per-room
//!   parameters, caps applied, rule bases read and checked; `Config` and string keys stop here;
//! * [`drive`] — the one loop `run`, `simulate` and replay run, with its [`StopPolicy`]
//!   (session length, ramp-down bound, the stall rule, Stop on every way out);
//! * [`simulate()`] — the session on the simulated leg on a virtual clock, in-process;
//! * [`run()`] — the real-time session: threads, signals, systemd, heartbeat, recording;
//! * [`open_recorder`] — the one place a session's recorder is made;
//! * [`Outcome`] — how a session ended, for the exit code.
//!
//! The CLI only parses, prints and maps outcomes to exit codes. This room may use every room
//! below it (telemetry, rt, devices, safety, control, model, config, fuzzy); none of them
//! uses it.

mod drive;
mod plan;
mod recording;
mod report;
mod run;
pub(crate) mod signals;
mod simulate;

pub use drive::{LivePolicy, LoopEnd, StopCause, StopPolicy, TickPolicy, drive};
pub use plan::{
    MAX_SESSION_S, PlanError, RAMP_SLACK_TICKS, SessionPlan, TelemetryPlan, leg_plan, natural_swing,
};
pub use recording::{RecordTarget, RecordedAs, open_recorder, unix_now_ns};
pub use report::{Outcome, describe_rt, end_reason, loop_figures, outcome_of_state};
pub use run::{RunClock, RunError, RunOptions, RunReport, run};
pub use simulate::{SimulateError, SimulateOutcome, simulate};
