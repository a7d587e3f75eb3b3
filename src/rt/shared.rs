//! The lock-free cells between the rt thread and everyone else.
//!
//! * the operator command (main's signal handling and the bridge write it, rt takes it);
//! * fault bits found outside the loop (recorder write error, heartbeat stall) for rt to latch;
//! * the heartbeat: ticks completed, which main watches before feeding systemd's watchdog;
//! * the start gate: rt waits, after its thread set-up, until main says go or abort;
//! * the session's time origin: the monotonic instant main paired with the wall clock, so
//!   that `t_ns` and the recording's wall-clock anchor agree.
//!
//! Every access is one atomic operation: nothing here blocks, allocates or takes a lock, so the
//! rt thread may use it on every tick.

use std::sync::atomic::{AtomicU8, AtomicU32, AtomicU64, Ordering};

use super::OperatorCmd;

/// What the start gate says.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum StartGate {
    /// Wait: main is still checking the set-up.
    Wait = 0,
    /// Start the loop.
    Go = 1,
    /// Do not start: send Stop to the device and return.
    Abort = 2,
}

/// The shared cells of one session.
#[derive(Debug, Default)]
pub struct RtShared {
    command: AtomicU8,
    external_faults: AtomicU32,
    heartbeat: AtomicU64,
    gate: AtomicU8,
    finished: AtomicU8,
    origin_ns: AtomicU64,
    origin_unix_ns: AtomicU64,
}

impl RtShared {
    /// Fresh cells: no command, no fault, heartbeat 0, gate closed.
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    /// Ask the loop to stop. A stronger command is never downgraded: an emergency stop stays an
    /// emergency stop however many normal stops follow.
    pub fn command(&self, cmd: OperatorCmd) {
        self.command.fetch_max(cmd as u8, Ordering::AcqRel);
    }

    /// Take the pending command (rt, once per tick).
    pub fn take_command(&self) -> OperatorCmd {
        OperatorCmd::from_u8(self.command.swap(OperatorCmd::None as u8, Ordering::AcqRel))
    }

    /// Ask the loop to latch `bits` ([`crate::safety::FaultFlags`]).
    pub fn latch_fault(&self, bits: u32) {
        self.external_faults.fetch_or(bits, Ordering::AcqRel);
    }

    /// Take the fault bits to latch (rt, once per tick).
    pub fn take_faults(&self) -> u32 {
        self.external_faults.swap(0, Ordering::AcqRel)
    }

    /// Publish the number of completed ticks (rt).
    pub fn beat(&self, ticks: u64) {
        self.heartbeat.store(ticks, Ordering::Release);
    }

    /// Completed ticks so far.
    #[must_use]
    pub fn heartbeat(&self) -> u64 {
        self.heartbeat.load(Ordering::Acquire)
    }

    /// Open or close the start gate (main).
    pub fn set_gate(&self, gate: StartGate) {
        self.gate.store(gate as u8, Ordering::Release);
    }

    /// The start gate (rt, before the loop).
    #[must_use]
    pub fn gate(&self) -> StartGate {
        match self.gate.load(Ordering::Acquire) {
            1 => StartGate::Go,
            2 => StartGate::Abort,
            _ => StartGate::Wait,
        }
    }

    /// Set the session's time origin: `origin_ns` on the loop clock, which is the wall-clock
    /// instant `origin_unix_ns` (main, before opening the gate).
    pub fn set_origin(&self, origin_ns: u64, origin_unix_ns: u64) {
        self.origin_unix_ns.store(origin_unix_ns, Ordering::Release);
        self.origin_ns.store(origin_ns, Ordering::Release);
    }

    /// The wall clock at session time 0 [ns since the Unix epoch]; 0 when not set.
    #[must_use]
    pub fn origin_unix_ns(&self) -> u64 {
        self.origin_unix_ns.load(Ordering::Acquire)
    }

    /// The session's time origin; `None` when main set none (the loop then starts the session
    /// clock at its first tick).
    #[must_use]
    pub fn origin_ns(&self) -> Option<u64> {
        match self.origin_ns.load(Ordering::Acquire) {
            0 => None,
            t => Some(t),
        }
    }

    /// Mark the loop as ended (rt, after its last tick and the device Stop).
    pub fn set_finished(&self) {
        self.finished.store(1, Ordering::Release);
    }

    /// True once the loop has ended and will produce no more records.
    #[must_use]
    pub fn is_finished(&self) -> bool {
        self.finished.load(Ordering::Acquire) != 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_emergency_stop_is_never_downgraded_by_a_later_stop() {
        let s = RtShared::new();
        s.command(OperatorCmd::EmergencyStop);
        s.command(OperatorCmd::Stop);
        assert_eq!(s.take_command(), OperatorCmd::EmergencyStop);
        assert_eq!(s.take_command(), OperatorCmd::None);
    }

    #[test]
    fn fault_bits_accumulate_until_taken() {
        let s = RtShared::new();
        s.latch_fault(1);
        s.latch_fault(4);
        assert_eq!(s.take_faults(), 5);
        assert_eq!(s.take_faults(), 0);
    }

    #[test]
    fn the_gate_starts_closed() {
        let s = RtShared::new();
        assert_eq!(s.gate(), StartGate::Wait);
        s.set_gate(StartGate::Go);
        assert_eq!(s.gate(), StartGate::Go);
    }
}
