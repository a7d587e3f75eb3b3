//! Every catchable signal whose default action would end `fesd run` goes through the stop
//! path, so the device gets its Stop and the recording is closed. The handlers only count (one
//! atomic add) and remember which signal came last; the main thread polls the counts and turns
//! them into operator commands ([`SignalState::take`]).
//!
//! | signal | reaction | why |
//! |---|---|---|
//! | SIGINT, SIGTERM, SIGHUP | first: normal stop (ramp down, exit 3); any further one: emergency stop (exit 4) | the operator's Ctrl-C, `systemctl stop`, `kill`; a lost terminal (SSH dropped) means nobody watches the session any more, and the careful reaction is to stop |
//! | SIGUSR1, SIGUSR2, SIGALRM | counted like SIGTERM: normal stop | their default action ends the process, so whoever sends one expects the session to end; fesd gives them no other meaning, and ignoring them would keep stimulating against that intent — a ramped stop is the safe reading |
//! | SIGQUIT, SIGABRT | emergency stop (output zero at once, exit 4) | their default action is an abnormal end (core dump); SIGABRT is also what systemd sends when its watchdog expires without `WatchdogSignal=` (the units set SIGQUIT) |
//! | SIGPIPE, SIGXFSZ | ignored | a closed pipe or a file-size limit must not kill the process: the failing write returns its error instead, which the recorder turns into a recorder fault and the terminal output ignores |
//!
//! A signal that arrives after the loop has ended changes nothing and says so (it does not
//! announce an emergency stop that can no longer happen). SIGKILL and SIGSTOP cannot be caught;
//! SIGSEGV, SIGBUS, SIGILL and SIGFPE are left to their defaults (the process state is not
//! trustworthy then; the stimulator's own watchdog is the last resort).
//!
//! The rt and telemetry threads block every handled signal
//! (`rt::setup::block_termination_signals`), so the handlers run on the main thread only.
//! An `abort()` of the process itself is not stopped by the SIGABRT handler: libc re-raises it
//! with the default action after the handler returns.

use std::sync::Arc;
use std::sync::atomic::{AtomicI32, AtomicUsize, Ordering};

use nix::sys::signal::{SaFlags, SigAction, SigHandler, SigSet, Signal, sigaction};
use signal_hook::SigId;
use signal_hook::consts::{SIGABRT, SIGALRM, SIGHUP, SIGINT, SIGQUIT, SIGTERM, SIGUSR1, SIGUSR2};

/// Signals counted as stop requests: the first a normal stop, any further one an emergency.
pub(crate) const STOP_SIGNALS: [i32; 6] = [SIGINT, SIGTERM, SIGHUP, SIGUSR1, SIGUSR2, SIGALRM];
/// Signals that are an emergency stop at once.
pub(crate) const EMERGENCY_SIGNALS: [i32; 2] = [SIGQUIT, SIGABRT];
/// Signals ignored while a session runs (the failing write reports the error instead).
const IGNORED_SIGNALS: [Signal; 2] = [Signal::SIGPIPE, Signal::SIGXFSZ];

/// The counts the handlers raise.
#[derive(Debug, Default)]
struct Counts {
    stop: AtomicUsize,
    emergency: AtomicUsize,
    last: AtomicI32,
}

/// Installed handlers; they are removed (and the ignored signals' old actions restored) on
/// drop.
pub(crate) struct TerminationSignals {
    counts: Arc<Counts>,
    ids: Vec<SigId>,
    ignored: Vec<(Signal, SigAction)>,
}

/// What a newly taken signal asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum SignalRequest {
    /// Ramp down.
    Stop,
    /// Output zero at once.
    EmergencyStop,
    /// The loop has already ended: nothing to do.
    AlreadyStopped,
}

impl SignalRequest {
    /// The words the operator reads.
    pub(crate) fn describe(self) -> &'static str {
        match self {
            Self::Stop => "normal stop (ramp down); send it again for an emergency stop",
            Self::EmergencyStop => "emergency stop (output zero at once)",
            Self::AlreadyStopped => "the session has already stopped; nothing to do",
        }
    }
}

/// The signals main has already handled.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub(crate) struct SignalState {
    stop: usize,
    emergency: usize,
}

impl SignalState {
    /// Turn counts `stop`/`emergency` (as raised by the handlers) into at most one request:
    /// an emergency signal or a second stop signal is an emergency stop, the first stop signal
    /// a normal one; after the loop has `finished`, nothing.
    pub(crate) fn take(
        &mut self,
        stop: usize,
        emergency: usize,
        finished: bool,
    ) -> Option<SignalRequest> {
        if stop <= self.stop && emergency <= self.emergency {
            return None;
        }
        let first = self.stop == 0 && self.emergency == 0;
        let req = if finished {
            SignalRequest::AlreadyStopped
        } else if emergency > self.emergency || !first || stop > 1 {
            SignalRequest::EmergencyStop
        } else {
            SignalRequest::Stop
        };
        self.stop = stop;
        self.emergency = emergency;
        Some(req)
    }
}

impl TerminationSignals {
    /// Install the handlers and ignore SIGPIPE and SIGXFSZ.
    pub(crate) fn install() -> std::io::Result<Self> {
        let counts = Arc::new(Counts::default());
        let mut me = Self {
            counts: Arc::clone(&counts),
            ids: Vec::new(),
            ignored: Vec::new(),
        };
        for (sigs, emergency) in [(&STOP_SIGNALS[..], false), (&EMERGENCY_SIGNALS[..], true)] {
            for &sig in sigs {
                let c = Arc::clone(&counts);
                // SAFETY: the handler only performs two lock-free atomic operations, which are
                // async-signal-safe; it allocates nothing and takes no lock.
                let id = unsafe {
                    signal_hook::low_level::register(sig, move || {
                        c.last.store(sig, Ordering::SeqCst);
                        let n = if emergency { &c.emergency } else { &c.stop };
                        n.fetch_add(1, Ordering::SeqCst);
                    })
                }?;
                me.ids.push(id);
            }
        }
        let ignore = SigAction::new(SigHandler::SigIgn, SaFlags::empty(), SigSet::empty());
        for sig in IGNORED_SIGNALS {
            // SAFETY: SIG_IGN installs no code; the old action is kept to be restored on drop.
            let old = unsafe { sigaction(sig, &ignore) }.map_err(std::io::Error::from)?;
            me.ignored.push((sig, old));
        }
        Ok(me)
    }

    /// The request of the signals received since `state`, if any.
    pub(crate) fn take(&self, state: &mut SignalState, finished: bool) -> Option<SignalRequest> {
        state.take(
            self.counts.stop.load(Ordering::SeqCst),
            self.counts.emergency.load(Ordering::SeqCst),
            finished,
        )
    }

    /// Name of the last signal received.
    pub(crate) fn last_name(&self) -> &'static str {
        signal_name(self.counts.last.load(Ordering::SeqCst))
    }
}

/// The conventional name of a handled signal.
fn signal_name(sig: i32) -> &'static str {
    Signal::try_from(sig).map_or("signal", Signal::as_str)
}

impl Drop for TerminationSignals {
    fn drop(&mut self) {
        for id in self.ids.drain(..) {
            signal_hook::low_level::unregister(id);
        }
        for (sig, old) in self.ignored.drain(..) {
            // SAFETY: restores the action that was in place before `install`.
            let _ = unsafe { sigaction(sig, &old) };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_stop_signal_ramps_and_a_second_is_an_emergency() {
        let mut s = SignalState::default();
        assert_eq!(s.take(0, 0, false), None);
        assert_eq!(s.take(1, 0, false), Some(SignalRequest::Stop));
        assert_eq!(s.take(1, 0, false), None);
        assert_eq!(s.take(2, 0, false), Some(SignalRequest::EmergencyStop));
    }

    #[test]
    fn two_stop_signals_seen_at_once_are_an_emergency() {
        let mut s = SignalState::default();
        assert_eq!(s.take(2, 0, false), Some(SignalRequest::EmergencyStop));
    }

    #[test]
    fn an_emergency_signal_is_an_emergency_even_first() {
        let mut s = SignalState::default();
        assert_eq!(s.take(0, 1, false), Some(SignalRequest::EmergencyStop));
        let mut s = SignalState::default();
        assert_eq!(s.take(1, 0, false), Some(SignalRequest::Stop));
        assert_eq!(s.take(1, 1, false), Some(SignalRequest::EmergencyStop));
    }

    #[test]
    fn a_signal_after_the_loop_ended_asks_for_nothing() {
        let mut s = SignalState::default();
        assert_eq!(s.take(1, 0, false), Some(SignalRequest::Stop));
        assert_eq!(s.take(2, 0, true), Some(SignalRequest::AlreadyStopped));
        assert_eq!(s.take(2, 1, true), Some(SignalRequest::AlreadyStopped));
    }

    #[test]
    fn names_are_the_conventional_ones() {
        assert_eq!(signal_name(SIGQUIT), "SIGQUIT");
        assert_eq!(signal_name(SIGUSR1), "SIGUSR1");
        assert_eq!(signal_name(0), "signal");
    }
}
