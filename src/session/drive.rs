//! The one loop every session runs — `fesd run` on the rt thread with the monotonic clock,
//! `fesd simulate` and replay inline with a virtual clock — and its policy: when the session
//! ends, when a normal stop has taken too long, when the loop has stalled, and that the
//! stimulator's Stop is the last frame on every way out.
//!
//! ```text
//! loop { wake = cadence.wait()                          sleep to the deadline, latency
//!        input = operator command, outside faults,      the loop's own policy:
//!                stall > limit → fault,                  a stall, the session's end,
//!                duration reached → normal stop,         a ramp-down that overstays
//!                ramp overstays → emergency stop
//!        pipeline.step(tick, t, input, rec)             the same step everywhere
//!        done? → Stop to the device (last frame)
//!        cadence.done(); sink.tick(rec)                 work time, skipped periods, record
//! }
//! ```
//!
//! What reaches each tick from outside the devices comes from a [`TickPolicy`]: the
//! [`LivePolicy`] of `run` and `simulate` (operator commands and outside faults from
//! [`TickInputs`], plus the [`StopPolicy`]'s own decisions), or replay's policy, which hands
//! back the recorded inputs tick by tick.
//!
//! Invariants: after the caller has built everything, `drive` allocates nothing, takes no
//! lock, logs nothing and makes no syscall but the clock's and the devices' (the sink and the
//! policy promise the same). The stimulator's Stop is the last frame on every way out, a
//! panic included (drop guard). Everything the policy decides goes into the tick's record as
//! an input (`policy_stop`, `external_faults`), so replay reproduces it without a clock.

use crate::devices::{Goniometer, Stimulator};
use crate::rt::{
    Cadence, Clock, LoopStats, OperatorCmd, Pipeline, PolicyStop, StepInput, TickInputs,
    TickRecord, TickSink, Wake, sat_u32,
};
use crate::safety::{FaultFlags, SupervisorState, TickTime};

/// When and how a session's loop stops.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StopPolicy {
    /// Session length [ns]; `None` runs until stopped.
    pub duration_ns: Option<u64>,
    /// Longest normal ramp-down [ticks] before it is escalated to an emergency stop.
    pub ramp_limit_ticks: u64,
    /// The loop latches [`FaultFlags::OVERRUN`] when it has not completed a tick for longer
    /// than this [ns] (`rt.stall_fault_ms`). Through a shorter stall the stimulator keeps the
    /// last approved command, as it would anyway.
    pub stall_fault_ns: u64,
}

/// Why the loop ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopCause {
    /// `session.duration_s` was reached and the ramp-down finished.
    SessionEnd,
    /// An operator STOP (signal or `fesd stop`) and the ramp-down finished.
    Operator,
    /// An emergency stop (operator, second signal or the device).
    Emergency,
    /// A latched fault.
    Fault,
    /// A normal ramp-down took longer than it can and was escalated to an emergency stop.
    RampTimeout,
    /// The policy had no more ticks to give (replay at the end of its recording).
    EndOfInputs,
}

/// How the loop ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[must_use]
pub struct LoopEnd {
    /// Why.
    pub cause: StopCause,
    /// Final supervisor state.
    pub state: SupervisorState,
    /// Latched faults at the end.
    pub fault_flags: u32,
    /// The device took the final Stop.
    pub stop_sent: bool,
}

/// Sends the device's Stop when dropped while armed: the last frame on a panicking way out.
struct StopOnDrop<'a, G: Goniometer, S: Stimulator> {
    pipe: &'a mut Pipeline<G, S>,
    t_ns: u64,
    armed: bool,
}

impl<G: Goniometer, S: Stimulator> Drop for StopOnDrop<'_, G, S> {
    fn drop(&mut self) {
        if self.armed {
            let mut rec = TickRecord::default();
            let _ = self.pipe.stop_device(self.t_ns, &mut rec);
        }
    }
}

/// What reaches each tick from outside the devices, and why the loop ended.
pub trait TickPolicy {
    /// The input of the tick woken at `wake`, with the supervisor in `state` after the
    /// previous tick and `sink_faults` asked for by the sink after it; `None` ends the loop
    /// (Stop is sent, the cause is [`StopCause::EndOfInputs`]).
    fn input(&mut self, wake: &Wake, state: SupervisorState, sink_faults: u32)
    -> Option<StepInput>;
    /// Why the loop ended, given the supervisor's final state.
    fn cause(&self, state: SupervisorState) -> StopCause;
}

/// The policy of a live session (`run`, `simulate`): the operator and outside faults from
/// `inputs`, the loop stall rule, the session's end and the ramp-down bound of `stop`.
#[derive(Debug)]
pub struct LivePolicy<I: TickInputs> {
    stop: StopPolicy,
    inputs: I,
    requested: Option<StopCause>,
    ramp_ticks: u64,
}

impl<I: TickInputs> LivePolicy<I> {
    /// The live policy of `stop` over `inputs`.
    pub fn new(stop: StopPolicy, inputs: I) -> Self {
        Self {
            stop,
            inputs,
            requested: None,
            ramp_ticks: 0,
        }
    }
}

impl<I: TickInputs> TickPolicy for LivePolicy<I> {
    fn input(
        &mut self,
        wake: &Wake,
        state: SupervisorState,
        sink_faults: u32,
    ) -> Option<StepInput> {
        let policy = self.stop;
        let (operator, mut faults) = self.inputs.take();
        faults |= sink_faults;
        if wake.since_last_tick_ns > policy.stall_fault_ns {
            faults |= FaultFlags::OVERRUN;
        }
        match operator {
            OperatorCmd::Stop => {
                self.requested.get_or_insert(StopCause::Operator);
            }
            OperatorCmd::EmergencyStop => self.requested = Some(StopCause::Emergency),
            OperatorCmd::None => {}
        }
        let mut policy_stop = PolicyStop::None;
        if self.requested.is_none() && policy.duration_ns.is_some_and(|d| wake.t_ns >= d) {
            policy_stop = PolicyStop::SessionEnd;
            self.requested = Some(StopCause::SessionEnd);
        }
        if state == SupervisorState::RampingDown {
            self.ramp_ticks += 1;
            if self.ramp_ticks > policy.ramp_limit_ticks {
                policy_stop = PolicyStop::RampTimeout;
                self.requested = Some(StopCause::RampTimeout);
            }
        }
        Some(StepInput {
            operator,
            policy: policy_stop,
            external_faults: faults,
        })
    }

    fn cause(&self, state: SupervisorState) -> StopCause {
        match state {
            SupervisorState::Faulted => StopCause::Fault,
            SupervisorState::EmergencyStopped if self.requested == Some(StopCause::RampTimeout) => {
                StopCause::RampTimeout
            }
            SupervisorState::EmergencyStopped => StopCause::Emergency,
            _ => self.requested.unwrap_or(StopCause::SessionEnd),
        }
    }
}

/// Run ticks on `clock` until the supervisor holds output at zero for good (stop, emergency
/// stop or fault) or the policy has no more ticks, then send the device's Stop. `t_ns` counts
/// from `origin_ns` on the clock when given (see [`Cadence::start`]). See the module doc for
/// the invariants.
pub fn drive<C, G, S, P, K>(
    clock: &mut C,
    origin_ns: Option<u64>,
    pipe: &mut Pipeline<G, S>,
    policy: &mut P,
    sink: &mut K,
    stats: &mut LoopStats,
) -> LoopEnd
where
    C: Clock,
    G: Goniometer,
    S: Stimulator,
    P: TickPolicy,
    K: TickSink,
{
    let mut cadence = Cadence::start(clock, pipe.period_ns(), origin_ns);
    let mut guard = StopOnDrop {
        pipe,
        t_ns: 0,
        armed: true,
    };
    let mut rec = TickRecord::default();
    let mut sink_faults = 0u32;
    let mut tick = 0u64;
    loop {
        let wake = cadence.wait(clock, stats);
        guard.t_ns = wake.t_ns;
        let state = guard.pipe.state();
        let Some(input) = policy.input(&wake, state, std::mem::take(&mut sink_faults)) else {
            let stop_sent = guard.pipe.stop_device(wake.t_ns, &mut rec);
            guard.armed = false;
            return LoopEnd {
                cause: StopCause::EndOfInputs,
                state,
                fault_flags: guard.pipe.faults().0,
                stop_sent,
            };
        };
        let at = TickTime {
            tick,
            t_ns: wake.t_ns,
        };
        guard.pipe.step(at, &input, &mut rec);
        let done = guard.pipe.finished();
        let mut stop_sent = false;
        if done {
            stop_sent = guard.pipe.stop_device(wake.t_ns, &mut rec);
            guard.armed = false;
        }
        let exec_ns = cadence.done(clock, &wake, stats);
        account(stats, &cadence, &wake, exec_ns, &mut rec);
        sink_faults |= sink.tick(&mut rec, stats);
        if done {
            let state = guard.pipe.state();
            return LoopEnd {
                cause: policy.cause(state),
                state,
                fault_flags: guard.pipe.faults().0,
                stop_sent,
            };
        }
        tick += 1;
    }
}

/// The loop's own figures of one tick, into the statistics and the record.
fn account(
    stats: &mut LoopStats,
    cadence: &Cadence,
    wake: &Wake,
    exec_ns: u64,
    rec: &mut TickRecord,
) {
    if rec.pw_us.iter().any(|&p| p > 0.0) {
        stats.stim_ticks += 1;
    }
    stats.ticks = rec.tick + 1;
    stats.last_t_ns = wake.t_ns;
    let wall = cadence.is_wall_clock();
    rec.wake_latency_us = if wall {
        wake.late_ns as f32 * 1e-3
    } else {
        0.0
    };
    rec.exec_us = if wall { exec_ns as f32 * 1e-3 } else { 0.0 };
    rec.overruns = sat_u32(stats.overruns);
    rec.missed_deadlines = sat_u32(stats.missed_deadlines);
}
