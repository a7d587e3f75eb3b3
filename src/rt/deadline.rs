//! Absolute-deadline arithmetic of the loop (ros2_control's and copper's rate limiter): the next
//! deadline is always the previous one plus whole periods, so jitter never accumulates, and a
//! tick that runs past one or more deadlines skips them instead of bunching up ticks to catch up.
//!
//! Units: ns on the loop clock's time base. Invariant: the deadline only moves forward, by whole
//! periods, and after [`Deadline::advance`] it lies after the instant the tick ended (or at it).

/// The loop's next deadline.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Deadline {
    at_ns: u64,
    period_ns: u64,
}

impl Deadline {
    /// First deadline at `start_ns`, then every `period_ns` (> 0).
    #[must_use]
    pub fn new(start_ns: u64, period_ns: u64) -> Self {
        Self {
            at_ns: start_ns,
            period_ns: period_ns.max(1),
        }
    }

    /// The deadline the loop sleeps until.
    #[must_use]
    pub fn at_ns(&self) -> u64 {
        self.at_ns
    }

    /// The period [ns].
    #[must_use]
    pub fn period_ns(&self) -> u64 {
        self.period_ns
    }

    /// Move on after a tick whose work ended at `end_ns`. Returns the number of deadlines the
    /// tick ran past (0 = on time; ≥ 1 = an overrun, and that many periods are skipped).
    pub fn advance(&mut self, end_ns: u64) -> u64 {
        let next = self.at_ns + self.period_ns;
        if end_ns <= next {
            self.at_ns = next;
            return 0;
        }
        let passed = (end_ns - self.at_ns) / self.period_ns;
        self.at_ns += (passed + 1) * self.period_ns;
        passed
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_on_time_tick_moves_the_deadline_by_one_period() {
        let mut d = Deadline::new(1_000, 100);
        assert_eq!(d.advance(1_050), 0);
        assert_eq!(d.at_ns(), 1_100);
        // Ending exactly at the next deadline is not an overrun.
        assert_eq!(d.advance(1_200), 0);
        assert_eq!(d.at_ns(), 1_200);
    }

    #[test]
    fn an_overrun_skips_whole_missed_periods() {
        let mut d = Deadline::new(0, 100);
        // Ends at 250: deadlines 100 and 200 have passed; the next one is 300.
        assert_eq!(d.advance(250), 2);
        assert_eq!(d.at_ns(), 300);
        // Ends at 401: only 400 passed.
        assert_eq!(d.advance(401), 1);
        assert_eq!(d.at_ns(), 500);
    }

    #[test]
    fn the_deadline_stays_on_the_period_grid() {
        let mut d = Deadline::new(7, 10);
        for end in [8, 33, 35, 90, 91, 200] {
            d.advance(end);
            assert_eq!((d.at_ns() - 7) % 10, 0);
            assert!(d.at_ns() >= end);
        }
    }
}
