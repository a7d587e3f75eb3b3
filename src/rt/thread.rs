//! The rt thread: its own set-up (signals blocked, pinned, SCHED_FIFO, stack prefaulted), a
//! report of that set-up to main, the start gate, then the session's loop body.
//!
//! Start-up handshake: the thread sends its list of [`RtSetupError`]s once, then waits on the
//! gate in [`RtShared`]. Main either opens it (the body runs) or aborts (the body's `abort`
//! sends the device its Stop and the thread returns without running a tick). Everything the
//! loop needs is built before the gate opens. What the loop does is the session's (an
//! [`RtBody`]); this module only owns the thread.

use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

use crossbeam_channel::{Receiver, bounded};

use super::setup::{STACK_MARGIN_KB, setup_rt_thread};
use super::{RtSetupError, RtShared, StartGate};

/// How often the rt thread looks at the start gate while main checks the set-up.
const GATE_POLL: Duration = Duration::from_millis(1);

/// Thread-level real-time settings (`[rt]`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RtThreadConfig {
    /// SCHED_FIFO priority.
    pub priority: u8,
    /// Core to pin to.
    pub cpu: usize,
    /// Stack to prefault [KiB].
    pub stack_kb: usize,
}

/// What runs on the rt thread once the gate opens.
pub trait RtBody: Send + 'static {
    /// What the loop returns.
    type Output: Send + 'static;
    /// Run the loop to its end.
    ///
    /// IMPORTANT: call [`RtShared::set_finished`] before dropping any telemetry queue sender,
    /// so that a telemetry thread that sees its queue close also sees the loop finished (main
    /// relies on it to tell a normal end from a telemetry thread that died).
    fn run(self, shared: &RtShared) -> Self::Output;
    /// The gate was aborted: send the device its Stop, run no tick.
    fn abort(self);
}

/// What the rt thread returns.
#[derive(Debug)]
pub enum RtExit<T> {
    /// The loop ran and ended.
    Ran(T),
    /// Main aborted at the gate; the device got its Stop and no tick ran.
    Aborted,
    /// The thread panicked (a bug); the loop's drop guard sent the device's Stop.
    Panicked,
}

/// A running rt thread.
#[derive(Debug)]
pub struct RtThread<T> {
    handle: JoinHandle<RtExit<T>>,
    setup: Receiver<Vec<RtSetupError>>,
}

impl<T> RtThread<T> {
    /// Wait up to `timeout` for the thread's set-up report. `None` when it did not come (the
    /// thread died or hangs in set-up).
    pub fn setup_report(&self, timeout: Duration) -> Option<Vec<RtSetupError>> {
        self.setup.recv_timeout(timeout).ok()
    }

    /// True once the thread has returned.
    #[must_use]
    pub fn is_finished(&self) -> bool {
        self.handle.is_finished()
    }

    /// Join the thread.
    pub fn join(self) -> RtExit<T> {
        self.handle.join().unwrap_or(RtExit::Panicked)
    }
}

/// Spawn the rt thread for `body`. It runs only when main opens the gate in `shared`.
pub fn spawn_rt<B: RtBody>(
    body: B,
    thread: RtThreadConfig,
    shared: Arc<RtShared>,
) -> std::io::Result<RtThread<B::Output>> {
    let (setup_tx, setup_rx) = bounded(1);
    let handle = std::thread::Builder::new()
        .name("fesd-rt".to_string())
        .stack_size((thread.stack_kb + STACK_MARGIN_KB) * 1024)
        .spawn(move || {
            let errors = setup_rt_thread(thread.priority, thread.cpu, thread.stack_kb);
            let _ = setup_tx.send(errors);
            loop {
                match shared.gate() {
                    StartGate::Go => break,
                    StartGate::Abort => {
                        body.abort();
                        shared.set_finished();
                        return RtExit::Aborted;
                    }
                    StartGate::Wait => std::thread::sleep(GATE_POLL),
                }
            }
            let out = body.run(&shared);
            // Idempotent: `run` has set it already (see its doc).
            shared.set_finished();
            RtExit::Ran(out)
        })?;
    Ok(RtThread {
        handle,
        setup: setup_rx,
    })
}
