//! The rt thread: its own set-up (signals blocked, pinned, SCHED_FIFO, stack prefaulted), a
//! report of that set-up to main, the start gate, then [`run_loop`] on the monotonic clock.
//!
//! Start-up handshake: the thread sends its list of [`RtSetupError`]s once, then waits on the
//! gate in [`RtShared`]. Main either opens it (the loop starts) or aborts (the device gets its
//! Stop and the thread returns without running a tick). Everything the loop needs — pipeline,
//! queues, statistics with their histograms — is built before the gate opens.

use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

use crossbeam_channel::{Receiver, bounded};

use super::TickRecord;
use crate::devices::{Goniometer, Stimulator};

use super::setup::{STACK_MARGIN_KB, setup_rt_thread};
use super::{
    LoopEnd, LoopParams, LoopStats, MonotonicClock, Pipeline, RtSetupError, RtShared, StartGate,
    TickQueues, run_loop,
};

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

/// What the rt thread returns.
#[derive(Debug)]
pub enum RtExit {
    /// The loop ran and ended.
    Ran {
        /// How it ended.
        end: LoopEnd,
        /// What it counted.
        stats: Box<LoopStats>,
    },
    /// Main aborted at the gate; the device got its Stop and no tick ran.
    Aborted,
    /// The thread panicked (a bug); the loop's drop guard sent the device's Stop.
    Panicked,
}

/// A running rt thread.
#[derive(Debug)]
pub struct RtThread {
    handle: JoinHandle<RtExit>,
    setup: Receiver<Vec<RtSetupError>>,
}

impl RtThread {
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
    pub fn join(self) -> RtExit {
        self.handle.join().unwrap_or(RtExit::Panicked)
    }
}

/// Spawn the rt thread for `pipe`. The loop starts only when main opens the gate in `shared`.
pub fn spawn_rt<G, S>(
    mut pipe: Pipeline<G, S>,
    params: LoopParams,
    thread: RtThreadConfig,
    shared: Arc<RtShared>,
    queues: TickQueues,
) -> std::io::Result<RtThread>
where
    G: Goniometer + 'static,
    S: Stimulator + 'static,
{
    let (setup_tx, setup_rx) = bounded(1);
    let handle = std::thread::Builder::new()
        .name("fesd-rt".to_string())
        .stack_size((thread.stack_kb + STACK_MARGIN_KB) * 1024)
        .spawn(move || {
            let errors = setup_rt_thread(thread.priority, thread.cpu, thread.stack_kb);
            let _ = setup_tx.send(errors);
            let mut stats = Box::new(LoopStats::new());
            loop {
                match shared.gate() {
                    StartGate::Go => break,
                    StartGate::Abort => {
                        let mut rec = TickRecord::default();
                        let _ = pipe.stop_device(0, &mut rec);
                        shared.set_finished();
                        return RtExit::Aborted;
                    }
                    StartGate::Wait => std::thread::sleep(GATE_POLL),
                }
            }
            let mut clock = MonotonicClock;
            let end = run_loop(&mut clock, &mut pipe, &shared, &queues, &params, &mut stats);
            // IMPORTANT: finished is set before the senders drop, so a telemetry thread that
            // sees its queue close also sees the loop finished (main relies on it to tell a
            // normal end from a telemetry thread that died).
            shared.set_finished();
            // Dropping the senders tells the telemetry threads that no record follows.
            drop(queues);
            RtExit::Ran { end, stats }
        })?;
    Ok(RtThread {
        handle,
        setup: setup_rx,
    })
}
