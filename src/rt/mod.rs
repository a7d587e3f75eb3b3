//! The loop: the per-tick [`Pipeline`] and the clocks that drive it.
//!
//! `simulate` and replay drive the pipeline from a virtual clock as fast as the CPU allows;
//! `fesd run` drives it from the hard loop (SCHED_FIFO, pinned, memory locked, absolute
//! deadlines). The step itself is the same function in all three.
//!
//! * [`clock`] — [`Clock`]: [`MonotonicClock`] (CLOCK_MONOTONIC, absolute sleeps) and
//!   [`VirtualClock`];
//! * [`Deadline`] — absolute-deadline arithmetic that skips whole missed periods;
//! * [`LatencyHistogram`] — preallocated 1 µs-bin histogram (cyclictest's measure);
//! * [`setup`] — mallopt, mlockall, `/dev/cpu_dma_latency`, SCHED_FIFO, affinity, prefault;
//! * [`RtShared`] — the atomics between rt and the other threads (command, faults, heartbeat);
//! * [`run_loop`] — the hard loop; [`spawn_rt`] — the rt thread around it.
//!
//! Must not: allocate, lock, log, or call iceoryx2 or MCAP once the loop runs.

pub mod clock;
mod deadline;
mod hard_loop;
mod histogram;
mod pipeline;
mod record;
pub mod setup;
mod shared;
mod simulate;
mod thread;

pub use clock::{Clock, MonotonicClock, VirtualClock};
pub use deadline::Deadline;
pub use hard_loop::{LoopEnd, LoopParams, LoopStats, StopCause, TickQueues, run_loop};
pub use histogram::{HISTOGRAM_SPAN_US, LatencyHistogram, LatencySummary};
pub use pipeline::Pipeline;
pub use record::{OperatorCmd, TickRecord};
pub use setup::RtSetupError;
pub use shared::{RtShared, StartGate};
pub use simulate::{SimulateError, SimulateOutcome, simulate};
pub use thread::{RtExit, RtThread, RtThreadConfig, spawn_rt};
