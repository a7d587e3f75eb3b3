//! Where records go: the seam between the loop (or `simulate`) and the recorder
//! (copper's `WriteStream`).

use super::TickRecord;

/// Why a record could not be written.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RecordWriteError {
    /// The underlying file write failed.
    #[error("recording write failed: {0}")]
    Io(String),
}

/// A consumer of tick records.
pub trait RecordSink {
    /// Take one tick's record.
    fn write(&mut self, r: &TickRecord) -> Result<(), RecordWriteError>;
}

/// Discards everything (recording disabled).
#[derive(Debug, Default)]
pub struct NullSink;

impl RecordSink for NullSink {
    fn write(&mut self, _r: &TickRecord) -> Result<(), RecordWriteError> {
        Ok(())
    }
}

/// Keeps every record in memory (tests).
#[derive(Debug, Default)]
pub struct VecSink {
    /// The records, in order.
    pub records: Vec<TickRecord>,
}

impl RecordSink for VecSink {
    fn write(&mut self, r: &TickRecord) -> Result<(), RecordWriteError> {
        self.records.push(*r);
        Ok(())
    }
}
