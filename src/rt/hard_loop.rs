//! The hard loop: sleep to the next absolute deadline, measure the wake-up latency, run one
//! [`Pipeline::step`], account overruns, copy the tick's record into the telemetry queues.
//!
//! ```text
//! loop { sleep_until(deadline); latency = now − deadline          (cyclictest's measure)
//!        take operator command and external faults (atomics)
//!        step(goniometer → conditioning → controller → supervisor → stimulator → record)
//!        deadline += whole periods past the end of the work        (overrun: ≥ 1 skipped)
//!        try_send(record) to recorder and bridge                   (full queue: count a drop)
//!        heartbeat = ticks done }
//! ```
//!
//! Invariants, after the caller has built everything: `run_loop` allocates nothing, takes no
//! lock, logs nothing and makes no syscall but the clock's and the devices' (the queues are
//! crossbeam array channels whose receivers poll, so `try_send` never wakes a blocked thread).
//! The stimulator's Stop is the last frame on every way out, a panic included (drop guard).
//! Units: ns on the clock's time base; records carry ns since session start and µs figures.

use crossbeam_channel::Sender;

use super::{OperatorCmd, TickRecord};
use crate::config::Config;
use crate::devices::{Goniometer, Stimulator};
use crate::safety::{FaultFlags, StopKind, SupervisorState};

use super::{Clock, Deadline, LatencyHistogram, Pipeline, RtShared};

/// Ticks added to the computed ramp-down length before a normal stop that has not finished is
/// escalated to an emergency stop (a guard against a defect, never reached in normal operation).
const RAMP_SLACK_TICKS: u64 = 2;

/// The loop's fixed parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopParams {
    /// Tick period [ns].
    pub period_ns: u64,
    /// Session length [ns]; `None` runs until stopped.
    pub duration_ns: Option<u64>,
    /// Consecutive overrunning ticks that latch [`FaultFlags::OVERRUN`].
    pub overrun_fault_streak: u32,
    /// Longest normal ramp-down [ticks] before it is escalated to an emergency stop.
    pub ramp_limit_ticks: u64,
}

impl LoopParams {
    /// The parameters of `cfg` for a session of `duration_s` (0 = until stopped).
    #[must_use]
    pub fn from_config(cfg: &Config, duration_s: f64, pw_max_us: f32, slew_us_per_s: f32) -> Self {
        let period_ns = cfg.loop_.period_ns();
        let step_us = f64::from(slew_us_per_s) * cfg.loop_.period_s();
        let ramp_ticks = if step_us > 0.0 {
            (f64::from(pw_max_us) / step_us).ceil() as u64
        } else {
            0
        };
        Self {
            period_ns,
            duration_ns: (duration_s.is_finite() && duration_s > 0.0)
                .then(|| (duration_s * 1e9).round() as u64),
            overrun_fault_streak: cfg.rt.overrun_fault_streak.max(1),
            ramp_limit_ticks: ramp_ticks + RAMP_SLACK_TICKS,
        }
    }
}

/// The two telemetry queues the loop feeds (either may be absent).
#[derive(Debug, Default)]
pub struct TickQueues {
    /// To the recorder thread.
    pub recorder: Option<Sender<TickRecord>>,
    /// To the live bridge thread.
    pub live: Option<Sender<TickRecord>>,
}

/// What the loop counted. Built (and its histograms allocated) before the loop starts.
#[derive(Debug, Clone, Default)]
pub struct LoopStats {
    /// Ticks run.
    pub ticks: u64,
    /// Ticks that ended after the next deadline.
    pub overruns: u64,
    /// Wake-ups later than one period after their deadline.
    pub missed_deadlines: u64,
    /// Deadlines skipped after overruns.
    pub skipped_periods: u64,
    /// Longest run of consecutive overrunning ticks.
    pub longest_overrun_streak: u32,
    /// Records the recorder queue could not take.
    pub recorder_drops: u64,
    /// Records the live queue could not take.
    pub live_drops: u64,
    /// Ticks with any channel stimulating.
    pub stim_ticks: u64,
    /// Time of the last tick [ns since session start].
    pub last_t_ns: u64,
    /// Wake-up latency (now − deadline).
    pub latency: LatencyHistogram,
    /// Work per tick (wake-up to the end of the step).
    pub exec: LatencyHistogram,
}

impl LoopStats {
    /// Empty statistics (allocates the histograms).
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }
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
    /// The device acknowledged the final Stop.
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

/// Run ticks on `clock` until the supervisor holds output at zero for good (stop, emergency
/// stop or fault), then send the device's Stop. See the module doc for the invariants.
pub fn run_loop<C: Clock, G: Goniometer, S: Stimulator>(
    clock: &mut C,
    pipe: &mut Pipeline<G, S>,
    shared: &RtShared,
    queues: &TickQueues,
    params: &LoopParams,
    stats: &mut LoopStats,
) -> LoopEnd {
    let wall = clock.is_wall_clock();
    let period_ns = params.period_ns.max(1);
    let first_ns = clock.now_ns();
    // t_ns counts from the origin main paired with the wall clock (a few ms before the first
    // tick), or from the first tick when there is none.
    let start_ns = shared
        .origin_ns()
        .filter(|&o| o <= first_ns)
        .unwrap_or(first_ns);
    let mut deadline = Deadline::new(first_ns, period_ns);
    let mut guard = StopOnDrop {
        pipe,
        t_ns: 0,
        armed: true,
    };
    let mut rec = TickRecord::default();
    let mut requested: Option<StopCause> = None;
    let mut ramp_ticks = 0u64;
    let mut streak = 0u32;
    let mut tick = 0u64;
    let stop_sent;
    loop {
        clock.sleep_until(deadline.at_ns());
        let woke_ns = clock.now_ns();
        let late_ns = woke_ns.saturating_sub(deadline.at_ns());
        stats.latency.record(late_ns);
        if late_ns > period_ns {
            stats.missed_deadlines += 1;
        }
        let t_ns = woke_ns.saturating_sub(start_ns);
        guard.t_ns = t_ns;

        let faults = shared.take_faults();
        if faults != 0 {
            guard.pipe.latch(faults);
        }
        let cmd = shared.take_command();
        match cmd {
            OperatorCmd::Stop => {
                requested.get_or_insert(StopCause::Operator);
            }
            OperatorCmd::EmergencyStop => requested = Some(StopCause::Emergency),
            OperatorCmd::None => {}
        }
        if requested.is_none() && params.duration_ns.is_some_and(|d| t_ns >= d) {
            guard.pipe.request_stop(StopKind::Normal);
            requested = Some(StopCause::SessionEnd);
        }
        if guard.pipe.state() == SupervisorState::RampingDown {
            ramp_ticks += 1;
            if ramp_ticks > params.ramp_limit_ticks {
                guard.pipe.request_stop(StopKind::Emergency);
                requested = Some(StopCause::RampTimeout);
            }
        }

        guard.pipe.step(tick, t_ns, cmd, &mut rec);
        let done = guard.pipe.finished();
        let mut acked = false;
        if done {
            acked = guard.pipe.stop_device(t_ns, &mut rec);
            guard.armed = false;
        }

        let end_ns = clock.now_ns();
        let exec_ns = end_ns.saturating_sub(woke_ns);
        stats.exec.record(exec_ns);
        let passed = deadline.advance(end_ns);
        if passed > 0 {
            stats.overruns += 1;
            stats.skipped_periods += passed;
            streak += 1;
            stats.longest_overrun_streak = stats.longest_overrun_streak.max(streak);
            if streak >= params.overrun_fault_streak {
                // Effective on the next step: zero output, then Stop.
                guard.pipe.latch(FaultFlags::OVERRUN);
            }
        } else {
            streak = 0;
        }
        if rec.pw_us.iter().any(|&p| p > 0.0) {
            stats.stim_ticks += 1;
        }
        stats.ticks = tick + 1;
        stats.last_t_ns = t_ns;

        rec.wake_latency_us = if wall { late_ns as f32 * 1e-3 } else { 0.0 };
        rec.exec_us = if wall { exec_ns as f32 * 1e-3 } else { 0.0 };
        rec.overruns = sat_u32(stats.overruns);
        rec.missed_deadlines = sat_u32(stats.missed_deadlines);
        rec.queue_drops = sat_u32(stats.recorder_drops);
        rec.live_drops = sat_u32(stats.live_drops);
        if let Some(tx) = &queues.recorder
            && tx.try_send(rec).is_err()
        {
            stats.recorder_drops += 1;
        }
        if let Some(tx) = &queues.live
            && tx.try_send(rec).is_err()
        {
            stats.live_drops += 1;
        }
        shared.beat(tick + 1);
        if done {
            stop_sent = acked;
            break;
        }
        tick += 1;
    }
    let state = guard.pipe.state();
    let cause = match state {
        SupervisorState::Faulted => StopCause::Fault,
        SupervisorState::EmergencyStopped if requested == Some(StopCause::RampTimeout) => {
            StopCause::RampTimeout
        }
        SupervisorState::EmergencyStopped => StopCause::Emergency,
        _ => requested.unwrap_or(StopCause::SessionEnd),
    };
    LoopEnd {
        cause,
        state,
        fault_flags: guard.pipe.supervisor().faults().0,
        stop_sent,
    }
}

fn sat_u32(v: u64) -> u32 {
    u32::try_from(v).unwrap_or(u32::MAX)
}
