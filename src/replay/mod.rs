//! Replay: reading recordings and stepping them lock-step (architecture.md §4).
//!
//! This room owns reading recordings and the three replay modes:
//!
//! * [`Recording`] — open a fesd MCAP recording, its session metadata and its messages decoded
//!   in order (the whole file in memory: for tools and tests on short sessions);
//! * [`TickStream`] — the recording tick by tick, chunk by chunk, in bounded memory, CRCs
//!   checked, damage ending the readable part (what the replay modes read);
//! * [`verify()`] — the recorded inputs through the same `drive` loop and `Pipeline::step` on a
//!   mock clock, every output compared bit for bit;
//! * [`plant()`] — the simulated leg driven by the recorded stimulation, angles compared;
//! * [`closed()`] — the recorded configuration with changes, simulated and recorded anew.
//!
//! All modes step as fast as the CPU allows, never timed. User documentation: docs/replay.md.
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
