//! The seams of the loop to the rest of the session: [`TickInputs`] (what reaches a tick from
//! outside: operator commands and fault bits) and [`TickSink`] (where each tick's record
//! goes), with the rt thread's implementations over [`RtShared`] and the telemetry queues.
//!
//! Invariants: both are called on the rt thread once per tick; implementations never block,
//! allocate, lock or log (`try_send` on crossbeam array channels whose receivers poll).

use crossbeam_channel::Sender;
use std::sync::Arc;

use super::{LoopStats, OperatorCmd, RtShared, TickRecord};

/// What the loop reads from outside the devices at the start of each tick.
pub trait TickInputs {
    /// The pending operator command and the fault bits to latch (both taken: the next call
    /// returns only what arrived since).
    fn take(&mut self) -> (OperatorCmd, u32);
}

/// No operator and no outside faults (`simulate`).
#[derive(Debug, Default, Clone, Copy)]
pub struct NoInputs;

impl TickInputs for NoInputs {
    fn take(&mut self) -> (OperatorCmd, u32) {
        (OperatorCmd::None, 0)
    }
}

impl TickInputs for &RtShared {
    fn take(&mut self) -> (OperatorCmd, u32) {
        (self.take_command(), self.take_faults())
    }
}

/// Where the loop puts each tick's record.
pub trait TickSink {
    /// Take the finished record of one tick. The sink may stamp its own counters into it
    /// (queue drops) before passing it on; it must not block. Returns fault bits to latch on
    /// the next tick (a sink that cannot write: `FaultFlags::RECORDER`), 0 when none.
    fn tick(&mut self, rec: &mut TickRecord, stats: &mut LoopStats) -> u32;
}

/// The rt thread's sink: the recorder and live queues (either may be absent), then the
/// heartbeat main watches.
#[derive(Debug)]
pub struct QueueSink {
    /// To the recorder thread.
    pub recorder: Option<Sender<TickRecord>>,
    /// To the live bridge thread.
    pub live: Option<Sender<TickRecord>>,
    /// The heartbeat.
    pub shared: Arc<RtShared>,
}

impl TickSink for QueueSink {
    fn tick(&mut self, rec: &mut TickRecord, stats: &mut LoopStats) -> u32 {
        rec.queue_drops = sat_u32(stats.recorder_drops);
        rec.live_drops = sat_u32(stats.live_drops);
        if let Some(tx) = &self.recorder
            && tx.try_send(*rec).is_err()
        {
            stats.recorder_drops += 1;
        }
        if let Some(tx) = &self.live
            && tx.try_send(*rec).is_err()
        {
            stats.live_drops += 1;
        }
        self.shared.beat(rec.tick + 1);
        // The recorder thread reports its faults through `RtShared` itself.
        0
    }
}

/// `v` as u32, saturating.
#[must_use]
pub fn sat_u32(v: u64) -> u32 {
    u32::try_from(v).unwrap_or(u32::MAX)
}
