//! Where records go: the seam between the loop (or `simulate`) and the recorder
//! (copper's `WriteStream`). The MCAP recorder implements it; so do the test sinks.

use std::path::{Path, PathBuf};

use super::SessionSummary;
use super::events::SessionEventKind;
use crate::rt::TickRecord;

/// Why a record could not be written.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RecordWriteError {
    /// The file could not be written or closed (a full disk, a file-size limit, a lost
    /// device); `kind` keeps the operating system's class of error.
    #[error("{action} the recording {}: {reason}", path.display())]
    Io {
        /// What was being done (`writing`, `closing`).
        action: &'static str,
        /// The recording.
        path: PathBuf,
        /// The class of the operating system's error.
        kind: std::io::ErrorKind,
        /// The operating system's words.
        reason: String,
    },
    /// An earlier write failed; nothing more is written to this recording.
    #[error("the recording {} failed earlier ({first}); nothing more is written", path.display())]
    FailedEarlier {
        /// The recording.
        path: PathBuf,
        /// The first failure, in words.
        first: String,
    },
    /// The recording was already closed.
    #[error("the recording {} is already closed", path.display())]
    Closed {
        /// The recording.
        path: PathBuf,
    },
    /// An event could not be encoded as JSON.
    #[error("event {kind} could not be encoded: {reason}")]
    EventEncoding {
        /// The event's kind.
        kind: String,
        /// The encoder's words.
        reason: String,
    },
}

impl RecordWriteError {
    /// The error of `action` on the recording at `path` failing with `e`.
    #[must_use]
    pub fn io(action: &'static str, path: &Path, e: &std::io::Error) -> Self {
        RecordWriteError::Io {
            action,
            path: path.to_path_buf(),
            kind: e.kind(),
            reason: e.to_string(),
        }
    }
}

/// A consumer of tick records. `write` is called once per tick in tick order; the sink derives
/// per-tick events (rising edges of fault and safety bits, cycles) from the records itself.
pub trait RecordSink {
    /// Take one tick's record.
    fn write(&mut self, r: &TickRecord) -> Result<(), RecordWriteError>;
    /// A session-level event that no record carries (start, stop reason, operator command
    /// source, set-up warnings).
    fn session_event(
        &mut self,
        _t_ns: u64,
        _kind: SessionEventKind,
        _message: &str,
    ) -> Result<(), RecordWriteError> {
        Ok(())
    }
    /// Close the recording with the session summary.
    fn finish(&mut self, _summary: &SessionSummary) -> Result<(), RecordWriteError> {
        Ok(())
    }
}

/// Discards everything (recording disabled).
#[derive(Debug, Default)]
pub struct NullSink;

impl RecordSink for NullSink {
    fn write(&mut self, _r: &TickRecord) -> Result<(), RecordWriteError> {
        Ok(())
    }
}

/// Keeps every record and session event in memory (tests).
#[derive(Debug, Default)]
pub struct VecSink {
    /// The records, in order.
    pub records: Vec<TickRecord>,
    /// Session events as (t_ns, kind, message).
    pub events: Vec<(u64, SessionEventKind, String)>,
    /// The summary passed to `finish`.
    pub summary: Option<SessionSummary>,
}

impl RecordSink for VecSink {
    fn write(&mut self, r: &TickRecord) -> Result<(), RecordWriteError> {
        self.records.push(*r);
        Ok(())
    }

    fn session_event(
        &mut self,
        t_ns: u64,
        kind: SessionEventKind,
        message: &str,
    ) -> Result<(), RecordWriteError> {
        self.events.push((t_ns, kind, message.to_string()));
        Ok(())
    }

    fn finish(&mut self, summary: &SessionSummary) -> Result<(), RecordWriteError> {
        self.summary = Some(summary.clone());
        Ok(())
    }
}
