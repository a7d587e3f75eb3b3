//! The loop's timing mechanism: sleep to the next absolute deadline, measure how late the
//! wake-up was and how long the work took, skip whole missed periods, and say how long the
//! loop went without completing a tick (a stall). The policy — what a stall or a late session
//! means — is the session room's; this only measures.
//!
//! ```text
//! let wake = cadence.wait(clock);     sleep_until(deadline); latency = now − deadline
//! ... one step at wake.t_ns ...
//! cadence.done(clock, &wake, stats);  exec time; deadline += whole periods past the end
//! ```
//!
//! Invariants: allocates nothing, takes no lock, logs nothing; the only syscalls are the
//! clock's. Units: ns on the clock's time base; `t_ns` counts from the session origin.

use super::{Clock, Deadline, LatencyHistogram};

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
    /// Longest time the loop went without completing a tick [ns].
    pub longest_stall_ns: u64,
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

/// One wake-up of the loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Wake {
    /// Time of the tick [ns since the session origin].
    pub t_ns: u64,
    /// On the clock's own base [ns].
    pub clock_ns: u64,
    /// How late the wake-up came after its deadline [ns].
    pub late_ns: u64,
    /// How long since the previous tick completed (since the loop started, for the first)
    /// [ns]: the loop did not run for this long.
    pub since_last_tick_ns: u64,
}

/// Deadlines and time measurements of one loop.
#[derive(Debug, Clone, Copy)]
pub struct Cadence {
    deadline: Deadline,
    origin_ns: u64,
    last_done_ns: u64,
    wall: bool,
}

impl Cadence {
    /// Start at the clock's now; `t_ns` counts from `origin_ns` when given (the instant main
    /// paired with the wall clock, shortly before the first tick), else from the first tick.
    pub fn start<C: Clock>(clock: &C, period_ns: u64, origin_ns: Option<u64>) -> Self {
        let first_ns = clock.now_ns();
        Self {
            deadline: Deadline::new(first_ns, period_ns.max(1)),
            origin_ns: origin_ns.filter(|&o| o <= first_ns).unwrap_or(first_ns),
            last_done_ns: first_ns,
            wall: clock.is_wall_clock(),
        }
    }

    /// True when the clock is a wall clock (latency and work times mean something).
    #[must_use]
    pub fn is_wall_clock(&self) -> bool {
        self.wall
    }

    /// Sleep until the next deadline and measure the wake-up.
    pub fn wait<C: Clock>(&mut self, clock: &mut C, stats: &mut LoopStats) -> Wake {
        clock.sleep_until(self.deadline.at_ns());
        let clock_ns = clock.now_ns();
        let late_ns = clock_ns.saturating_sub(self.deadline.at_ns());
        stats.latency.record(late_ns);
        if late_ns > self.deadline.period_ns() {
            stats.missed_deadlines += 1;
        }
        let since_last_tick_ns = clock_ns.saturating_sub(self.last_done_ns);
        stats.longest_stall_ns = stats.longest_stall_ns.max(since_last_tick_ns);
        Wake {
            t_ns: clock_ns.saturating_sub(self.origin_ns),
            clock_ns,
            late_ns,
            since_last_tick_ns,
        }
    }

    /// The tick woken at `wake` is done: account its work and move the deadline on by whole
    /// periods. Returns the work time [ns].
    pub fn done<C: Clock>(&mut self, clock: &C, wake: &Wake, stats: &mut LoopStats) -> u64 {
        let end_ns = clock.now_ns();
        let exec_ns = end_ns.saturating_sub(wake.clock_ns);
        stats.exec.record(exec_ns);
        let passed = self.deadline.advance(end_ns);
        if passed > 0 {
            stats.overruns += 1;
            stats.skipped_periods += passed;
        }
        self.last_done_ns = end_ns;
        exec_ns
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rt::VirtualClock;

    #[test]
    fn a_stall_shows_as_time_since_the_last_tick_and_a_skip() {
        // Wake-up 3 (0-based) comes 25 ms late at a 1 ms period.
        let mut clock = VirtualClock::with_lateness(0, |n| if n == 3 { 25_000_000 } else { 0 });
        let mut stats = LoopStats::new();
        let mut c = Cadence::start(&clock, 1_000_000, None);
        let mut since = Vec::new();
        for _ in 0..6 {
            let w = c.wait(&mut clock, &mut stats);
            since.push(w.since_last_tick_ns);
            c.done(&clock, &w, &mut stats);
        }
        assert_eq!(since[..3], [0, 1_000_000, 1_000_000]);
        assert_eq!(since[3], 26_000_000);
        assert_eq!(stats.longest_stall_ns, 26_000_000);
        assert_eq!(stats.missed_deadlines, 1);
        // The late tick ended past 25 deadlines: it is an overrun and they are skipped.
        assert_eq!((stats.overruns, stats.skipped_periods), (1, 25));
    }
}
