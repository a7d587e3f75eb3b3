//! The loop's mechanism: the per-tick [`Pipeline`], the clocks, the deadline arithmetic, the
//! latency histogram, the rt thread and its set-up, and the seams to the rest of a session.
//!
//! `run`, `simulate` and replay drive the same [`Pipeline::step`]; only the clock, the devices
//! and where the records go differ. The loop's *policy* — when a session ends, what a stall
//! means, Stop on every way out — is the session room's (`session::drive`), which runs on
//! the thread this room starts.
//!
//! * [`clock`] — [`Clock`]: [`MonotonicClock`] (CLOCK_MONOTONIC, absolute sleeps) and
//!   [`VirtualClock`];
//! * [`Cadence`] — sleep to the next deadline, wake-up latency, work time, whole skipped
//!   periods, time since the last completed tick; [`Deadline`] — its arithmetic;
//! * [`LatencyHistogram`] — preallocated 1 µs-bin histogram (cyclictest's measure);
//! * [`TickRecord`] — everything one tick read and did; [`OperatorCmd`];
//! * [`TickInputs`], [`TickSink`] — what reaches a tick from outside, where its record goes;
//! * [`setup`] — mallopt, mlockall, `/dev/cpu_dma_latency`, SCHED_FIFO, affinity, prefault;
//! * [`RtShared`] — the atomics between rt and the other threads (command, faults, heartbeat);
//! * [`spawn_rt`] — the rt thread around an [`RtBody`].
//!
//! Must not: allocate, lock, log, or call iceoryx2 or MCAP once the loop runs; import the
//! session or telemetry rooms.

mod cadence;
pub mod clock;
mod deadline;
mod histogram;
mod pipeline;
mod record;
pub mod setup;
mod shared;
mod sink;
mod thread;

pub use cadence::{Cadence, LoopStats, Wake};
pub use clock::{Clock, MonotonicClock, VirtualClock};
pub use deadline::Deadline;
pub use histogram::{HISTOGRAM_SPAN_US, LatencyHistogram, LatencySummary};
pub use pipeline::{FRESH_SAMPLE_PERIODS, Pipeline, PipelinePlan, PolicyStop, StepInput};
pub use record::{OperatorCmd, TickRecord};
pub use setup::RtSetupError;
pub use shared::{RtShared, StartGate};
pub use sink::{NoInputs, QueueSink, TickInputs, TickSink, sat_u32};
pub use thread::{RtBody, RtExit, RtThread, RtThreadConfig, spawn_rt};
