//! `fesd simulate`: the planned session on the simulated leg, on a virtual clock, as fast as
//! the CPU allows — through the same [`drive`] and `Pipeline::step` as the real loop.
//!
//! Single-threaded on purpose: records go straight to the sink, so the figure "one simulated
//! hour in N seconds" is the cost on one core, recording included. A sink that cannot write
//! latches the recorder fault on the next tick, as the recorder thread does in `fesd run`: the
//! session stops with zero output and Stop, and the outcome carries the write error.

use crate::control;
use crate::devices::sim;
use crate::model::PlantBuildError;
use crate::rt::{LoopStats, NoInputs, Pipeline, TickRecord, TickSink, VirtualClock};
use crate::safety::{FaultFlags, SupervisorState};
use crate::telemetry::{RecordSink, RecordWriteError, SessionSummary};

use super::drive::{LivePolicy, LoopEnd, drive};
use super::plan::SessionPlan;

/// Why a simulation could not run.
#[derive(Debug, thiserror::Error)]
pub enum SimulateError {
    /// The simulated leg could not be built.
    #[error("simulated leg: {0}")]
    Plant(#[from] PlantBuildError),
    /// No duration: a simulation must end by itself.
    #[error(
        "session.duration_s is 0 (until stopped), which a simulation cannot be; pass --duration S"
    )]
    NoDuration,
}

/// How a simulated session ended.
#[derive(Debug, Clone, PartialEq)]
pub struct SimulateOutcome {
    /// How the loop ended.
    pub end: LoopEnd,
    /// Summary of the session.
    pub summary: SessionSummary,
    /// The first write error of the sink, if writing failed (the session then stopped with
    /// the recorder fault).
    pub record_error: Option<RecordWriteError>,
}

impl SimulateOutcome {
    /// Final supervisor state.
    #[must_use]
    pub fn state(&self) -> SupervisorState {
        self.end.state
    }
}

/// Feeds a [`RecordSink`] from the loop and keeps the summary.
struct SinkFeed<'a> {
    sink: &'a mut dyn RecordSink,
    summary: SessionSummary,
    error: Option<RecordWriteError>,
}

impl TickSink for SinkFeed<'_> {
    fn tick(&mut self, rec: &mut TickRecord, _stats: &mut LoopStats) -> u32 {
        self.summary.observe(rec);
        if self.error.is_some() {
            return 0;
        }
        match self.sink.write(rec) {
            Ok(()) => 0,
            Err(e) => {
                self.error = Some(e);
                FaultFlags::RECORDER
            }
        }
    }
}

/// Simulate `plan` (its duration must be set), writing every record to `sink`.
pub fn simulate(
    plan: &SessionPlan,
    sink: &mut dyn RecordSink,
) -> Result<SimulateOutcome, SimulateError> {
    if plan.stop.duration_ns.is_none() {
        return Err(SimulateError::NoDuration);
    }
    // `simulate` always drives the simulated leg, whatever devices the plan names.
    let (gonio, stim) = sim::pair(&plan.devices.sim)?;
    let controller = control::build(&plan.controller);
    let mut pipe = Pipeline::new(&plan.pipeline, gonio, stim, controller);
    let mut feed = SinkFeed {
        sink,
        summary: SessionSummary::new(plan.period_s()),
        error: None,
    };
    let mut stats = LoopStats::new();
    let mut clock = VirtualClock::new(0);
    let end = drive(
        &mut clock,
        None,
        &mut pipe,
        &mut LivePolicy::new(plan.stop, NoInputs),
        &mut feed,
        &mut stats,
    );
    let mut summary = feed.summary;
    summary.stop_sent = end.stop_sent;
    Ok(SimulateOutcome {
        end,
        summary,
        record_error: feed.error,
    })
}
