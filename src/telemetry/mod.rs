//! Telemetry: the MCAP recorder and the live iceoryx2 bridge, fed with the rt room's
//! per-tick [`TickRecord`](crate::rt::TickRecord)s.
//!
//! The rt thread fills one fixed-size [`TickRecord`] per tick and copies it into the telemetry
//! queues with `try_send`. Everything else in this room runs on other threads (or inline in
//! `simulate`, which has no rt thread): the recorder turns records into MCAP messages on the
//! channels of architecture.md §5, and the bridge publishes live state on iceoryx2.
//! Nothing here may be called from the rt thread.

pub mod bridge;
pub mod cdr;
mod command_client;
pub mod events;
pub mod live;
mod mcap_writer;
pub mod messages;
pub mod metadata;
mod recorder;
mod recorder_thread;
mod sink;
mod summary;

pub use bridge::{BridgeCreateError, BridgeReport, BridgeSettings, BridgeThread, spawn_bridge};
pub use command_client::{CommandClient, CommandSendError};
pub use events::{Event, SessionEventKind, Severity};
pub use live::StateSample;
pub use mcap_writer::Compression;
pub use messages::{CdrMessage, CycleMsg, SensorRawMsg, StateMsg, StimFrameMsg};
pub use metadata::{Provenance, RuleBaseText, SessionInfo};
pub use recorder::{McapRecorder, RecorderOpenError, RecorderOptions, ZSTD_LEVEL};
pub use recorder_thread::{
    EventChannel, EventSender, RecorderJoinError, RecorderReport, RecorderThread, SessionEvent,
    merge_summaries, spawn_recorder,
};
pub use sink::{NullSink, RecordSink, RecordWriteError, VecSink};
pub use summary::SessionSummary;
