//! SIGINT, SIGTERM and SIGHUP for `fesd run`: the handlers only count (one atomic add) and
//! remember which signal came last; the main thread polls the count and turns it into
//! operator commands (first signal: normal stop; any further one: emergency stop).
//!
//! SIGHUP counts like SIGTERM: a lost controlling terminal means nobody watches the session
//! any more, and the careful reaction is to stop. The rt and telemetry threads block all three
//! signals (rt::setup::block_termination_signals), so the handlers run on the main thread only.

use std::sync::Arc;
use std::sync::atomic::{AtomicI32, AtomicUsize, Ordering};

use signal_hook::SigId;
use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};

/// Installed termination-signal handlers; they are removed again on drop.
pub(crate) struct TerminationSignals {
    count: Arc<AtomicUsize>,
    last: Arc<AtomicI32>,
    ids: Vec<SigId>,
}

impl TerminationSignals {
    /// Install the handlers.
    pub(crate) fn install() -> std::io::Result<Self> {
        let count = Arc::new(AtomicUsize::new(0));
        let last = Arc::new(AtomicI32::new(0));
        let mut ids = Vec::new();
        for sig in [SIGINT, SIGTERM, SIGHUP] {
            let (c, l) = (Arc::clone(&count), Arc::clone(&last));
            // SAFETY: the handler only performs two lock-free atomic operations, which are
            // async-signal-safe; it allocates nothing and takes no lock.
            let id = unsafe {
                signal_hook::low_level::register(sig, move || {
                    l.store(sig, Ordering::SeqCst);
                    c.fetch_add(1, Ordering::SeqCst);
                })
            }?;
            ids.push(id);
        }
        Ok(Self { count, last, ids })
    }

    /// Termination signals received so far.
    pub(crate) fn count(&self) -> usize {
        self.count.load(Ordering::SeqCst)
    }

    /// Name of the last signal received.
    pub(crate) fn last_name(&self) -> &'static str {
        match self.last.load(Ordering::SeqCst) {
            SIGINT => "SIGINT",
            SIGTERM => "SIGTERM",
            SIGHUP => "SIGHUP",
            _ => "signal",
        }
    }
}

impl Drop for TerminationSignals {
    fn drop(&mut self) {
        for id in self.ids.drain(..) {
            signal_hook::low_level::unregister(id);
        }
    }
}
