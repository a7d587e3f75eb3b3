//! Clocks that drive the loop (copper's mockable robot clock): [`MonotonicClock`] for
//! `fesd run` (CLOCK_MONOTONIC, absolute-deadline sleeps) and [`VirtualClock`] for tests and
//! anything stepped as fast as the CPU allows.
//!
//! Units: nanoseconds on the clock's own time base (for the monotonic clock, the kernel's
//! CLOCK_MONOTONIC; for the virtual clock, whatever the caller starts it at).
//! Invariants: `now_ns` and `sleep_until` allocate nothing, take no lock and never log; the
//! only syscalls are `clock_gettime` and `clock_nanosleep`.

use nix::sys::time::TimeSpec;
use nix::time::{ClockId, ClockNanosleepFlags, clock_gettime, clock_nanosleep};

const NS_PER_S: u64 = 1_000_000_000;

/// A time source the loop can read and sleep on.
pub trait Clock {
    /// Now [ns] on this clock's time base.
    fn now_ns(&self) -> u64;
    /// Sleep until `deadline_ns` (absolute, same base). Returns at once when it has passed.
    fn sleep_until(&mut self, deadline_ns: u64);
    /// True when wake-up latency and execution time measured on this clock mean anything
    /// (false for a virtual clock: there they are 0 by construction).
    fn is_wall_clock(&self) -> bool;
}

/// CLOCK_MONOTONIC with `clock_nanosleep(TIMER_ABSTIME)`, as cyclictest measures it.
#[derive(Debug, Default, Clone, Copy)]
pub struct MonotonicClock;

impl Clock for MonotonicClock {
    fn now_ns(&self) -> u64 {
        // CLOCK_MONOTONIC exists on every Linux kernel; clock_gettime can only fail for an
        // invalid clock id or a bad pointer, neither of which can happen here.
        let ts = clock_gettime(ClockId::CLOCK_MONOTONIC)
            .expect("CLOCK_MONOTONIC is always readable on Linux");
        ts.tv_sec() as u64 * NS_PER_S + ts.tv_nsec() as u64
    }

    fn sleep_until(&mut self, deadline_ns: u64) {
        let ts = TimeSpec::new(
            (deadline_ns / NS_PER_S) as libc::time_t,
            (deadline_ns % NS_PER_S) as libc::c_long,
        );
        // An absolute sleep restarted after a signal still ends at the same instant, so
        // EINTR is simply retried. Any other error (impossible with a valid timespec) ends
        // the sleep early; the loop then measures a zero latency and carries on.
        while let Err(nix::errno::Errno::EINTR) = clock_nanosleep(
            ClockId::CLOCK_MONOTONIC,
            ClockNanosleepFlags::TIMER_ABSTIME,
            &ts,
        ) {}
    }

    fn is_wall_clock(&self) -> bool {
        true
    }
}

/// A clock that jumps to each deadline instead of sleeping. `lateness` (a plain function of the
/// wake-up index, so nothing is allocated) adds a scripted delay to every wake-up, which lets
/// tests provoke late wake-ups and overruns deterministically.
#[derive(Debug, Clone, Copy)]
pub struct VirtualClock {
    now_ns: u64,
    wakes: u64,
    lateness: fn(u64) -> u64,
}

fn on_time(_wake: u64) -> u64 {
    0
}

impl VirtualClock {
    /// A virtual clock at `start_ns` that wakes exactly at every deadline.
    #[must_use]
    pub fn new(start_ns: u64) -> Self {
        Self {
            now_ns: start_ns,
            wakes: 0,
            lateness: on_time,
        }
    }

    /// A virtual clock whose `n`-th wake-up (0-based) comes `lateness(n)` ns after its deadline.
    #[must_use]
    pub fn with_lateness(start_ns: u64, lateness: fn(u64) -> u64) -> Self {
        Self {
            now_ns: start_ns,
            wakes: 0,
            lateness,
        }
    }

    /// Move time forward by `ns` (work that takes time, in tests).
    pub fn advance(&mut self, ns: u64) {
        self.now_ns += ns;
    }
}

impl Clock for VirtualClock {
    fn now_ns(&self) -> u64 {
        self.now_ns
    }

    fn sleep_until(&mut self, deadline_ns: u64) {
        let late = (self.lateness)(self.wakes);
        self.wakes += 1;
        self.now_ns = self.now_ns.max(deadline_ns) + late;
    }

    fn is_wall_clock(&self) -> bool {
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn monotonic_clock_sleeps_until_an_absolute_deadline() {
        let mut c = MonotonicClock;
        let t0 = c.now_ns();
        let deadline = t0 + 2_000_000;
        c.sleep_until(deadline);
        assert!(c.now_ns() >= deadline);
    }

    #[test]
    fn monotonic_clock_returns_at_once_for_a_past_deadline() {
        let mut c = MonotonicClock;
        let t0 = c.now_ns();
        c.sleep_until(t0.saturating_sub(1_000_000_000));
        // No assertion on elapsed time (timing belongs in benchmarks); it must just return.
        assert!(c.now_ns() >= t0);
    }

    #[test]
    fn virtual_clock_jumps_to_deadlines_and_adds_scripted_lateness() {
        let mut c = VirtualClock::with_lateness(100, |n| if n == 1 { 7 } else { 0 });
        c.sleep_until(50); // in the past: stays
        assert_eq!(c.now_ns(), 100);
        c.sleep_until(200);
        assert_eq!(c.now_ns(), 207);
        c.advance(3);
        assert_eq!(c.now_ns(), 210);
    }
}
