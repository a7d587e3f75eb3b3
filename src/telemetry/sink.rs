//! Where records go: the seam between the loop (or `simulate`) and the recorder
//! (copper's `WriteStream`). The MCAP recorder implements it; so do the test sinks.

use super::SessionSummary;
use super::events::SessionEventKind;
use crate::rt::TickRecord;

/// Why a record could not be written.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RecordWriteError {
    /// The underlying file write failed.
    #[error("recording write failed: {0}")]
    Io(String),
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
