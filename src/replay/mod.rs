//! Replay: reading recordings and stepping them lock-step (architecture.md §4).
//!
//! This room owns [`Recording`]: open a fesd MCAP recording, get its session metadata (the
//! configuration text it ran with) and its messages decoded in order. The replay modes
//! (`verify`, `plant`, `closed`) build on it; they step as fast as the CPU allows, never timed.
//!
//! A recording cut short by a crash opens as far as its last complete chunk;
//! [`Recording::end`] says whether the file was closed properly.
//!
//! ```no_run
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let rec = fesd::replay::Recording::open(std::path::Path::new("session.mcap"))?;
//! println!("subject {} at {} Hz", rec.session().subject_id, rec.session().loop_rate_hz);
//! for state in rec.states() {
//!     let s = state?;
//!     println!("{} {:.2} deg, {:?} us", s.t_ns, s.knee_angle_deg, s.pw_us);
//! }
//! # Ok(()) }
//! ```

mod closed;
mod plant;
mod recording;
mod stream;
mod verify;

pub use closed::{ClosedError, ClosedOutcome, closed};
pub use plant::{CyclePeak, PlantOutcome, plant};
pub use recording::{
    Messages, Recording, RecordingEnd, RecordingOpenError, RecordingReadError, SessionMeta, TOPICS,
};
pub use stream::{RECORD_LENGTH_LIMIT, RecordedTick, TickReadError, TickStream};
pub use verify::{
    Divergence, ReplayClock, ReplayError, VerifyOutcome, replay_config, replay_plan, verify,
};
