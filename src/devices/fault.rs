//! Why a device failed: the typed reasons a driver reports and the event log carries
//! (devices.md §5.4).
//!
//! Each reason is a small `Copy` value with a stable numeric code, so that the rt thread can
//! carry it in a tick record (no allocation, no string) and a recording can be replayed: the
//! code is part of the recording format. Never renumber a variant; add new ones at the end.

/// Why a stimulator driver latched a fault (devices.md §2.6, §3.2, §5.4).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum StimFault {
    /// Replies missing past the profile's reply timeout, too many in a row.
    ReplyTimeout = 1,
    /// Busy replies (SM2 result −8), too many in a row.
    Busy = 2,
    /// Transfer-error replies (bad CRC or length at the device), too many in a row.
    TransferError = 3,
    /// Any other error result or error ack (parameter error, wrong mode, HV error, ...).
    ErrorReply = 4,
    /// The device answered a command fesd never sent, or reported an unknown command.
    UnexpectedReply = 5,
    /// The device reported a stimulation error other than the emergency switch (SM2 −2, −3).
    StimulationError = 6,
    /// An electrode error (SM2 StimulationError −2, SM3 result 10 or status bits).
    ElectrodeError = 7,
    /// The device reset during the session (an SM2 Init after the handshake).
    DeviceReset = 8,
    /// The device stopped stimulating on its own (SM3 running bit lost).
    NotRunning = 9,
    /// A write failed, was short, or would have blocked.
    WriteFailed = 10,
    /// The port vanished or returned an I/O error.
    PortGone = 11,
    /// Too many unparseable bytes from the device.
    Garbage = 12,
    /// The device's emergency switch was activated or is not connected (SM2
    /// StimulationError −1): reported as an emergency stop, exit 4.
    EmergencySwitch = 13,
}

impl StimFault {
    /// Every reason, in code order.
    pub const ALL: [StimFault; 13] = [
        StimFault::ReplyTimeout,
        StimFault::Busy,
        StimFault::TransferError,
        StimFault::ErrorReply,
        StimFault::UnexpectedReply,
        StimFault::StimulationError,
        StimFault::ElectrodeError,
        StimFault::DeviceReset,
        StimFault::NotRunning,
        StimFault::WriteFailed,
        StimFault::PortGone,
        StimFault::Garbage,
        StimFault::EmergencySwitch,
    ];

    /// The stable code recorded for this reason (never 0: 0 is "no fault").
    #[must_use]
    pub const fn code(self) -> u8 {
        self as u8
    }

    /// The reason recorded as `code`; `None` for 0 and for codes no version defines.
    #[must_use]
    pub fn from_code(code: u8) -> Option<Self> {
        Self::ALL.iter().copied().find(|f| f.code() == code)
    }

    /// The snake_case name recorded and shown for this reason.
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            StimFault::ReplyTimeout => "reply_timeout",
            StimFault::Busy => "busy",
            StimFault::TransferError => "transfer_error",
            StimFault::ErrorReply => "error_reply",
            StimFault::UnexpectedReply => "unexpected_reply",
            StimFault::StimulationError => "stimulation_error",
            StimFault::ElectrodeError => "electrode_error",
            StimFault::DeviceReset => "device_reset",
            StimFault::NotRunning => "not_running",
            StimFault::WriteFailed => "write_failed",
            StimFault::PortGone => "port_gone",
            StimFault::Garbage => "garbage",
            StimFault::EmergencySwitch => "emergency_switch",
        }
    }

    /// A few words for the one-line message ("the stimulator stopped answering").
    #[must_use]
    pub const fn message(self) -> &'static str {
        match self {
            StimFault::ReplyTimeout => "stopped answering (reply timeouts in a row)",
            StimFault::Busy => "answered busy too many times in a row",
            StimFault::TransferError => "reported transfer errors too many times in a row",
            StimFault::ErrorReply => "answered with an error result",
            StimFault::UnexpectedReply => "sent an unexpected reply or reported an unknown command",
            StimFault::StimulationError => "reported a stimulation module error",
            StimFault::ElectrodeError => "reported an electrode error",
            StimFault::DeviceReset => "reset during the session",
            StimFault::NotRunning => "stopped stimulating on its own",
            StimFault::WriteFailed => "could not be written to (short or failed write)",
            StimFault::PortGone => "vanished (port I/O error)",
            StimFault::Garbage => "sent too many unreadable bytes",
            StimFault::EmergencySwitch => "reported its emergency switch",
        }
    }

    /// True for the device's own emergency stop (exit code 4, not 1).
    #[must_use]
    pub const fn is_emergency(self) -> bool {
        matches!(self, StimFault::EmergencySwitch)
    }
}

/// Why a goniometer adapter failed (devices.md §4, §5.4). Rail, implausible values and rate
/// spikes are found by the signal conditioning, not by the adapter, and are not listed here.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum GonioFault {
    /// The port vanished or returned an I/O error.
    PortGone = 1,
    /// Too many lines or messages that could not be parsed.
    Garbage = 2,
    /// The sensor restarted (its counter jumped backwards and stayed consistent) while
    /// stimulation was on.
    Restarted = 3,
    /// Samples arrive faster than they can be taken (a backlog the adapter cannot drain).
    Backlog = 4,
    /// The device's sample clock is inconsistent with its counter.
    ClockInconsistent = 5,
}

impl GonioFault {
    /// Every reason, in code order.
    pub const ALL: [GonioFault; 5] = [
        GonioFault::PortGone,
        GonioFault::Garbage,
        GonioFault::Restarted,
        GonioFault::Backlog,
        GonioFault::ClockInconsistent,
    ];

    /// The stable code recorded for this reason (never 0: 0 is "no fault").
    #[must_use]
    pub const fn code(self) -> u8 {
        self as u8
    }

    /// The reason recorded as `code`; `None` for 0 and for codes no version defines.
    #[must_use]
    pub fn from_code(code: u8) -> Option<Self> {
        Self::ALL.iter().copied().find(|f| f.code() == code)
    }

    /// The snake_case name recorded and shown for this reason.
    #[must_use]
    pub const fn name(self) -> &'static str {
        match self {
            GonioFault::PortGone => "port_gone",
            GonioFault::Garbage => "garbage",
            GonioFault::Restarted => "restarted",
            GonioFault::Backlog => "backlog",
            GonioFault::ClockInconsistent => "clock_inconsistent",
        }
    }

    /// A few words for the one-line message ("the goniometer vanished").
    #[must_use]
    pub const fn message(self) -> &'static str {
        match self {
            GonioFault::PortGone => "vanished (port I/O error)",
            GonioFault::Garbage => "sent too many unreadable lines",
            GonioFault::Restarted => "restarted during stimulation",
            GonioFault::Backlog => "sent more samples than can be taken",
            GonioFault::ClockInconsistent => "reported sample times inconsistent with its counter",
        }
    }
}

impl std::fmt::Display for StimFault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "the stimulator {}", self.message())
    }
}

impl std::fmt::Display for GonioFault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "the goniometer {}", self.message())
    }
}

impl std::error::Error for StimFault {}
impl std::error::Error for GonioFault {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_are_unique_nonzero_and_round_trip() {
        for (i, f) in StimFault::ALL.iter().enumerate() {
            assert_eq!(usize::from(f.code()), i + 1);
            assert_eq!(StimFault::from_code(f.code()), Some(*f));
        }
        for (i, f) in GonioFault::ALL.iter().enumerate() {
            assert_eq!(usize::from(f.code()), i + 1);
            assert_eq!(GonioFault::from_code(f.code()), Some(*f));
        }
        assert_eq!(StimFault::from_code(0), None);
        assert_eq!(GonioFault::from_code(200), None);
    }
}
