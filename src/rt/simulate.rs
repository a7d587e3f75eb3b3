//! `fesd simulate`: the configured session on the simulated leg, on a virtual clock, as fast as
//! the CPU allows — through the same [`Pipeline`] as the real loop.
//!
//! Single-threaded on purpose: records go straight to the sink, so the figure "one simulated
//! hour in N seconds" is the cost on one core, recording included.

use super::{OperatorCmd, TickRecord};
use crate::config::{Config, ConfigError};
use crate::control::{self, ControllerBuildError};
use crate::devices::{Goniometer, sim};
use crate::model::PlantBuildError;
use crate::safety::{StopKind, SupervisorState};
use crate::telemetry::{RecordSink, RecordWriteError, SessionSummary};

use super::Pipeline;

/// Why a simulation could not run.
#[derive(Debug, thiserror::Error)]
pub enum SimulateError {
    /// The configuration is unusable for this session.
    #[error("{0}")]
    Config(#[from] ConfigError),
    /// The simulated leg could not be built.
    #[error("simulated leg: {0}")]
    Plant(#[from] PlantBuildError),
    /// The controller could not be built.
    #[error("{0}")]
    Controller(#[from] ControllerBuildError),
    /// The recording failed.
    #[error("{0}")]
    Record(#[from] RecordWriteError),
    /// No duration: a simulation must end by itself.
    #[error(
        "session.duration_s is 0 (until stopped), which a simulation cannot be; pass --duration S"
    )]
    NoDuration,
}

/// How a simulated session ended.
#[derive(Debug, Clone, PartialEq)]
pub struct SimulateOutcome {
    /// Final supervisor state (Stopped after a normal end, Faulted, ...).
    pub state: SupervisorState,
    /// Summary of the session.
    pub summary: SessionSummary,
}

/// Simulate `cfg` for `duration_s`, writing every record to `sink`.
pub fn simulate(
    cfg: &Config,
    duration_s: f64,
    sink: &mut dyn RecordSink,
) -> Result<SimulateOutcome, SimulateError> {
    if duration_s.is_nan() || duration_s <= 0.0 {
        return Err(SimulateError::NoDuration);
    }
    let (gonio, stim) = sim::pair(cfg)?;
    let rate_hz = gonio.sample_rate_hz();
    let controller = control::build(cfg)?;
    let mut pipe = Pipeline::new(cfg, gonio, stim, controller, rate_hz)?;
    let period_ns = cfg.loop_.period_ns();
    let end_tick = (duration_s * f64::from(cfg.loop_.rate_hz)).round() as u64;
    // A normal stop ramps at the slew limit; bound the ramp so a defect cannot loop forever.
    let ramp_ticks = (f64::from(pipe.supervisor().limits().pw_max_us)
        / (f64::from(pipe.supervisor().limits().pw_slew_us_per_s) * cfg.loop_.period_s()))
    .ceil() as u64
        + 2;
    let mut summary = SessionSummary::new(cfg.loop_.period_s());
    let mut rec = TickRecord::default();
    let mut tick = 0u64;
    loop {
        if tick == end_tick {
            pipe.request_stop(StopKind::Normal);
        } else if tick > end_tick + ramp_ticks {
            pipe.request_stop(StopKind::Emergency);
        }
        pipe.step(tick, tick * period_ns, OperatorCmd::None, &mut rec);
        let done = pipe.finished();
        if done {
            pipe.stop_device(tick * period_ns, &mut rec);
        }
        summary.observe(&rec);
        sink.write(&rec)?;
        if done {
            break;
        }
        tick += 1;
    }
    Ok(SimulateOutcome {
        state: pipe.state(),
        summary,
    })
}
