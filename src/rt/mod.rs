//! The loop: the per-tick [`Pipeline`] and the clocks that drive it.
//!
//! `simulate` and replay drive the pipeline from a virtual clock as fast as the CPU allows;
//! `fesd run` drives it from the hard loop (SCHED_FIFO, pinned, memory locked, absolute
//! deadlines). The step itself is the same function in all three.
//!
//! Must not: allocate, lock, log, or call iceoryx2 or MCAP once the loop runs.

mod pipeline;
mod simulate;

pub use pipeline::Pipeline;
pub use simulate::{SimulateError, SimulateOutcome, simulate};
