//! `fesd replay --mode closed --out FILE`: a what-if session. The recorded configuration,
//! changed by `--set`, runs against the simulated leg through `session::simulate` (the same
//! drive loop, on a virtual clock), and is recorded to FILE like any session.
//!
//! The new recording's `fesd.session` says what it is: `mode = replay`, `replay_of` = the
//! replayed file, `overrides` = the changes (`--set`, in order); its start time is the replayed
//! session's, so both share one time axis. The leg starts from the recorded initial state: a
//! recording of the simulated leg carries it in its configuration (`leg.initial_angle_deg`);
//! for one from real hardware the first recorded knee angle is used (and listed among the
//! changes), unless `--set leg.initial_angle_deg=...` names one. The what-if runs as long as
//! the recorded session did (to the tick that saw its end; listed among the changes when that
//! differs from `session.duration_s`, e.g. after `--duration` or a stop).

use std::path::{Path, PathBuf};

use crate::rt::PolicyStop;
use crate::session::{
    RecordTarget, RecordedAs, SimulateError, SimulateOutcome, open_recorder, simulate,
};
use crate::telemetry::{RecordSink, RecordWriteError, RecorderOpenError, SessionEventKind};

use super::recording::SessionMeta;
use super::stream::TickStream;
use super::verify::{ReplayError, replay_config, replay_plan};

/// Why a closed replay could not write its recording.
#[derive(Debug, thiserror::Error)]
pub enum ClosedError {
    /// The recording, its configuration or its plan.
    #[error("{0}")]
    Replay(#[from] ReplayError),
    /// The new recording cannot be created.
    #[error("{0}")]
    Recorder(#[from] RecorderOpenError),
    /// The simulation cannot run.
    #[error("{0}")]
    Simulate(#[from] SimulateError),
    /// Writing the new recording failed.
    #[error("writing the what-if recording failed: {0}")]
    Write(#[from] RecordWriteError),
}

/// How a closed replay ran.
#[derive(Debug)]
pub struct ClosedOutcome {
    /// The replayed recording's session metadata.
    pub session: SessionMeta,
    /// The changes applied, in order (`--set`, plus the initial angle of a hardware session).
    pub changes: Vec<String>,
    /// The simulated session.
    pub out: SimulateOutcome,
    /// The new recording.
    pub path: PathBuf,
}

/// The recorded session's length [s] (the time of the tick that saw its end, else its last
/// tick) and its first recorded knee angle [deg] (NaN when none).
fn recorded_extent(stream: &mut TickStream) -> (f64, f64) {
    let (mut end_t_ns, mut first_deg) = (None, f64::NAN);
    let mut last_t_ns = 0u64;
    while let Ok(Some(t)) = stream.next_tick() {
        if first_deg.is_nan() && t.state.knee_angle_deg.is_finite() {
            first_deg = t.state.knee_angle_deg;
        }
        if end_t_ns.is_none() && PolicyStop::from_u8(t.state.policy_stop) == PolicyStop::SessionEnd
        {
            end_t_ns = Some(t.state.t_ns);
        }
        last_t_ns = t.state.t_ns;
    }
    (end_t_ns.unwrap_or(last_t_ns) as f64 * 1e-9, first_deg)
}

/// Run the what-if session of the recording at `path` with `overrides`, recorded at `out`.
pub fn closed(path: &Path, overrides: &[String], out: &Path) -> Result<ClosedOutcome, ClosedError> {
    let (mut stream, session) = TickStream::open(path).map_err(ReplayError::from)?;
    let mut changes = overrides.to_vec();
    let recorded = replay_config(path, &session, &changes).map_err(ReplayError::from)?;
    let named = |key: &str| overrides.iter().any(|o| o.trim_start().starts_with(key));
    let (length_s, first_deg) = recorded_extent(&mut stream);
    if session.goniometer_kind != "sim" && !named("leg.initial_angle_deg") && first_deg.is_finite()
    {
        changes.push(format!("leg.initial_angle_deg={first_deg:?}"));
    }
    // The session may have run shorter than its configuration says (`--duration`, a stop).
    if !named("session.duration_s") && recorded.session.duration_s != length_s && length_s > 0.0 {
        changes.push(format!("session.duration_s={length_s:?}"));
    }
    let cfg = replay_config(path, &session, &changes).map_err(ReplayError::from)?;
    let mut plan = replay_plan(&cfg, &session, &changes).map_err(ReplayError::from)?;
    plan.provenance.overrides.clone_from(&changes);
    plan.provenance.replay_of = Some(path.display().to_string());
    let target = RecordTarget {
        path: out.to_path_buf(),
        overwrite: true,
    };
    let how = RecordedAs {
        mode: "replay",
        clock: "virtual",
        devices: ("sim", "sim"),
        sample_rate_hz: plan.devices.sim.sample_rate_hz,
        start_unix_ns: session.start_unix_ns,
    };
    let mut recorder = open_recorder(&plan, &target, &how)?;
    let result = simulate(&plan, &mut recorder)?;
    let last_t_ns = result.summary.ticks.saturating_sub(1) * plan.period_ns;
    recorder.session_event(last_t_ns, SessionEventKind::Stop, "what-if replay ended")?;
    recorder.finish(&result.summary)?;
    if let Some(e) = &result.record_error {
        return Err(ClosedError::Write(e.clone()));
    }
    Ok(ClosedOutcome {
        session,
        changes,
        out: result,
        path: out.to_path_buf(),
    })
}
