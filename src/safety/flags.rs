//! The supervisor's bit sets and totals: latched [`FaultFlags`], per-tick [`SafetyEvents`] and
//! the [`SafetyCounters`] behind them.
//!
//! Owns the bit values and their names; it must not decide anything (that is the
//! supervisor's job). The bit values are part of the recording format (`fault_flags` and
//! `safety_events` of every tick): never renumber a bit, only add new ones.

/// Latched fault bits (`fault_flags` in `/fesd/state`).
///
/// Once set, a bit stays set until the supervisor is rebuilt for a new session: there is no
/// clearing method on purpose ("explicit restart" = a new session builds a new supervisor).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct FaultFlags(pub u32);

impl FaultFlags {
    /// No valid sample for longer than `safety.sensor_timeout_ms` (or none at all within
    /// that time from the session start).
    pub const SENSOR_STALE: u32 = 1 << 0;
    /// The sensor conditioning reported a fault (rail, implausible angle, spike streak), or the
    /// angle was not a number although a valid sample exists.
    pub const SENSOR_FAULT: u32 = 1 << 1;
    /// Stimulation was requested or delivered while the knee was outside
    /// `[safety.angle_min_deg, safety.angle_max_deg]`.
    pub const ANGLE_LIMIT: u32 = 1 << 2;
    /// Stimulation was still requested after `safety.max_burst_s` of continuous stimulation.
    pub const BURST_TOO_LONG: u32 = 1 << 3;
    /// The stimulator reported an error or stopped answering (latched by the pipeline).
    pub const STIMULATOR: u32 = 1 << 4;
    /// The loop stalled: no tick completed for longer than `rt.stall_fault_ms` (latched by
    /// the loop on its first tick back).
    pub const OVERRUN: u32 = 1 << 5;
    /// The rt heartbeat stalled (seen by the main thread).
    pub const HEARTBEAT: u32 = 1 << 6;
    /// The recorder could not write (clean stop).
    pub const RECORDER: u32 = 1 << 7;
    /// The loop was unhealthy (no fresh sample, the stimulator not answering) for
    /// `safety.deadman_ms` without a break.
    pub const DEADMAN: u32 = 1 << 8;
    /// An emergency stop (operator or device e-stop).
    pub const EMERGENCY_STOP: u32 = 1 << 9;
    /// The controller asked for a pulse width that is not a number (NaN or infinite): a bug
    /// or a rule base that fails on this input. Latched rather than treated as "off", so the
    /// session ends with the reason instead of silently not stimulating.
    pub const CONTROLLER: u32 = 1 << 10;
    /// The goniometer adapter failed (port gone, garbage, a restart during stimulation).
    pub const GONIOMETER: u32 = 1 << 11;

    /// Every defined bit with its snake_case name and a one-line description, in bit order.
    /// [`crate::safety::fault_message`] and the recorder's `/fesd/event` names come from this table.
    pub const ALL: [(u32, &'static str, &'static str); 12] = [
        (
            Self::SENSOR_STALE,
            "sensor_stale",
            "sensor stale (no valid sample within safety.sensor_timeout_ms)",
        ),
        (
            Self::SENSOR_FAULT,
            "sensor_fault",
            "sensor fault (rail, implausible angle or spikes)",
        ),
        (
            Self::ANGLE_LIMIT,
            "angle_limit",
            "knee outside [safety.angle_min_deg, safety.angle_max_deg] while stimulating",
        ),
        (
            Self::BURST_TOO_LONG,
            "burst_too_long",
            "continuous stimulation longer than safety.max_burst_s",
        ),
        (
            Self::STIMULATOR,
            "stimulator",
            "stimulator error or not answering",
        ),
        (
            Self::OVERRUN,
            "overrun",
            "loop stalled (no tick completed within rt.stall_fault_ms)",
        ),
        (Self::HEARTBEAT, "heartbeat", "rt heartbeat stalled"),
        (Self::RECORDER, "recorder", "recording could not be written"),
        (
            Self::DEADMAN,
            "deadman",
            "deadman (no fresh sample or no device answer for safety.deadman_ms)",
        ),
        (Self::EMERGENCY_STOP, "emergency_stop", "emergency stop"),
        (
            Self::CONTROLLER,
            "controller",
            "controller output not a number (NaN or infinite pulse width)",
        ),
        (
            Self::GONIOMETER,
            "goniometer",
            "goniometer adapter failed (port gone, garbage or restart)",
        ),
    ];

    /// Union of every defined bit.
    pub const KNOWN: u32 = {
        let mut m = 0;
        let mut i = 0;
        while i < Self::ALL.len() {
            m |= Self::ALL[i].0;
            i += 1;
        }
        m
    };

    /// True when any bit is set.
    #[must_use]
    pub fn any(self) -> bool {
        self.0 != 0
    }

    /// True when all bits of `mask` are set.
    #[must_use]
    pub fn contains(self, mask: u32) -> bool {
        self.0 & mask == mask
    }
}

/// One line naming the latched faults in `flags` (`fault_flags` of `/fesd/state`), in bit
/// order, from [`FaultFlags::ALL`]; bits no version of fesd defines are named by value.
#[must_use]
pub fn fault_message(flags: u32) -> String {
    use FaultFlags as F;
    let mut names: Vec<String> = F::ALL
        .iter()
        .filter(|(bit, _, _)| flags & bit != 0)
        .map(|(_, _, message)| (*message).to_string())
        .collect();
    let unknown = flags & !F::KNOWN;
    if unknown != 0 {
        names.push(format!("unknown fault bits {unknown:#x}"));
    }
    if names.is_empty() {
        "no fault".to_string()
    } else {
        format!("fault: {}", names.join("; "))
    }
}

/// Per-tick event bits (`safety_events` of each tick): what the supervisor saw and did on the
/// last [`apply`](super::Supervisor::apply). The telemetry threads turn rising edges into
/// `/fesd/event` messages; [`SafetyCounters`] holds, per bit, the number of ticks it was set.
///
/// Each limit has its own bit. Clamp bits (`*_CLAMPED`, `SLEW_LIMITED`, `BELOW_DEVICE_MIN`,
/// `CHANGE_HELD`, `INVALID_REQUEST`) are set when that rule changed the output of at least one
/// channel this tick; inhibit bits are set on every tick the condition holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SafetyEvents(pub u32);

impl SafetyEvents {
    /// A requested pulse width was lowered to the pulse-width cap (the lower of device and
    /// subject cap).
    pub const PW_CLAMPED: u32 = 1 << 0;
    /// A requested current was lowered to the current cap (the lower of device and subject
    /// cap).
    pub const CURRENT_CLAMPED: u32 = 1 << 1;
    /// A pulse width was lowered so that the charge per phase I·PW stays within
    /// `safety.charge_max_uc`.
    pub const CHARGE_CLAMPED: u32 = 1 << 2;
    /// The pulse-width slew limit held the output away from its target (ramps up and down,
    /// the ramp-down of a normal stop included).
    pub const SLEW_LIMITED: u32 = 1 << 3;
    /// The knee is outside `[angle_min_deg, angle_max_deg]`: output forced to zero.
    pub const ANGLE_INHIBIT: u32 = 1 << 4;
    /// The sensor is stale, or has not delivered a valid sample yet: output forced to zero.
    pub const SENSOR_INHIBIT: u32 = 1 << 5;
    /// Stimulation was requested but output is finished for good (a fault or emergency stop
    /// latched on an earlier tick, or the normal stop completed): refused.
    pub const FAULT_INHIBIT: u32 = 1 << 6;
    /// The target was below what the device can deliver (pulse width under the device
    /// minimum, or current that rounds down to 0 on the device step): sent as zero.
    pub const BELOW_DEVICE_MIN: u32 = 1 << 7;
    /// A new fault bit latched on this tick (by the supervisor or through `latch`).
    pub const FAULT_LATCHED: u32 = 1 << 8;
    /// A normal stop began (ramp-down).
    pub const STOP_REQUESTED: u32 = 1 << 9;
    /// An emergency stop took effect.
    pub const EMERGENCY_STOP: u32 = 1 << 10;
    /// The ramp-down of a normal stop finished; output is zero.
    pub const STOPPED: u32 = 1 << 11;
    /// The sensor is implausible (conditioning fault, or no angle although a sample exists):
    /// output forced to zero.
    pub const SENSOR_IMPLAUSIBLE: u32 = 1 << 12;
    /// A request the supervisor cannot interpret (NaN, infinite or negative pulse width or
    /// current, frequency outside the device range, output on a channel slot that is not
    /// configured) was treated as "off" for that channel.
    pub const INVALID_REQUEST: u32 = 1 << 13;
    /// Stimulation was still requested after `safety.max_burst_s` of continuous
    /// stimulation: output cut to zero (and `BURST_TOO_LONG` latched).
    pub const BURST_LIMIT: u32 = 1 << 14;
    /// A current rise or frequency change requested while the channel was stimulating was
    /// held back until the next burst onset.
    pub const CHANGE_HELD: u32 = 1 << 15;

    /// Every defined bit with its snake_case name and a one-line description, in bit order.
    pub const ALL: [(u32, &'static str, &'static str); 16] = [
        (
            Self::PW_CLAMPED,
            "pw_clamped",
            "pulse width lowered to the pulse-width cap",
        ),
        (
            Self::CURRENT_CLAMPED,
            "current_clamped",
            "current lowered to the current cap",
        ),
        (
            Self::CHARGE_CLAMPED,
            "charge_clamped",
            "pulse width lowered to keep I*PW within safety.charge_max_uc",
        ),
        (
            Self::SLEW_LIMITED,
            "slew_limited",
            "pulse-width change limited by safety.pw_slew_us_per_s",
        ),
        (
            Self::ANGLE_INHIBIT,
            "angle_inhibit",
            "knee outside the safety angle window: no stimulation",
        ),
        (
            Self::SENSOR_INHIBIT,
            "sensor_inhibit",
            "sensor stale or not delivering yet: no stimulation",
        ),
        (
            Self::FAULT_INHIBIT,
            "fault_inhibit",
            "stimulation requested after a fault, emergency stop or completed stop: refused",
        ),
        (
            Self::BELOW_DEVICE_MIN,
            "below_device_min",
            "target below what the device can deliver: sent as zero",
        ),
        (Self::FAULT_LATCHED, "fault_latched", "a fault latched"),
        (
            Self::STOP_REQUESTED,
            "stop_requested",
            "normal stop: ramping down",
        ),
        (
            Self::EMERGENCY_STOP,
            "emergency_stop",
            "emergency stop: output zero at once",
        ),
        (Self::STOPPED, "stopped", "ramp-down finished: output zero"),
        (
            Self::SENSOR_IMPLAUSIBLE,
            "sensor_implausible",
            "sensor implausible: no stimulation",
        ),
        (
            Self::INVALID_REQUEST,
            "invalid_request",
            "controller request not a valid number or on an unconfigured channel: treated as off",
        ),
        (
            Self::BURST_LIMIT,
            "burst_limit",
            "stimulation still requested after safety.max_burst_s: cut to zero",
        ),
        (
            Self::CHANGE_HELD,
            "change_held",
            "current rise or frequency change during a burst held until the next burst",
        ),
    ];

    /// True when all bits of `mask` are set.
    #[must_use]
    pub fn contains(self, mask: u32) -> bool {
        self.0 & mask == mask
    }

    /// True when any bit of `mask` is set.
    #[must_use]
    pub fn intersects(self, mask: u32) -> bool {
        self.0 & mask != 0
    }
}

/// Totals since the session started: for each [`SafetyEvents`] bit, the number of ticks on
/// which it was set (a tick with two clamped channels counts once).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SafetyCounters {
    /// Ticks with [`SafetyEvents::PW_CLAMPED`].
    pub pw_clamps: u64,
    /// Ticks with [`SafetyEvents::CURRENT_CLAMPED`].
    pub current_clamps: u64,
    /// Ticks with [`SafetyEvents::CHARGE_CLAMPED`].
    pub charge_clamps: u64,
    /// Ticks with [`SafetyEvents::SLEW_LIMITED`].
    pub slew_limits: u64,
    /// Ticks with [`SafetyEvents::ANGLE_INHIBIT`].
    pub angle_inhibits: u64,
    /// Ticks with [`SafetyEvents::SENSOR_INHIBIT`] (stale or not yet delivering).
    pub sensor_inhibits: u64,
    /// Ticks with [`SafetyEvents::FAULT_INHIBIT`].
    pub fault_inhibits: u64,
    /// Ticks with [`SafetyEvents::BELOW_DEVICE_MIN`].
    pub below_device_min: u64,
    /// Ticks with [`SafetyEvents::FAULT_LATCHED`].
    pub faults_latched: u64,
    /// Ticks with [`SafetyEvents::STOP_REQUESTED`].
    pub stop_requests: u64,
    /// Ticks with [`SafetyEvents::EMERGENCY_STOP`].
    pub emergency_stops: u64,
    /// Ticks with [`SafetyEvents::STOPPED`].
    pub stops_completed: u64,
    /// Ticks with [`SafetyEvents::SENSOR_IMPLAUSIBLE`].
    pub sensor_implausible: u64,
    /// Ticks with [`SafetyEvents::INVALID_REQUEST`].
    pub invalid_requests: u64,
    /// Ticks with [`SafetyEvents::BURST_LIMIT`].
    pub burst_limits: u64,
    /// Ticks with [`SafetyEvents::CHANGE_HELD`].
    pub changes_held: u64,
}

/// One list of (event bit, counter field), so the mutable and the shared accessor cannot
/// drift apart.
macro_rules! counter_slot {
    ($self:ident, $bit:ident, $($b:ident => $f:ident),* $(,)?) => {
        match $bit {
            $(SafetyEvents::$b => Some(&$self.$f),)*
            _ => None,
        }
    };
    (mut $self:ident, $bit:ident, $($b:ident => $f:ident),* $(,)?) => {
        match $bit {
            $(SafetyEvents::$b => Some(&mut $self.$f),)*
            _ => None,
        }
    };
}

macro_rules! with_counter_list {
    ($m:ident ! ($($pre:tt)*)) => {
        $m!($($pre)*
            PW_CLAMPED => pw_clamps,
            CURRENT_CLAMPED => current_clamps,
            CHARGE_CLAMPED => charge_clamps,
            SLEW_LIMITED => slew_limits,
            ANGLE_INHIBIT => angle_inhibits,
            SENSOR_INHIBIT => sensor_inhibits,
            FAULT_INHIBIT => fault_inhibits,
            BELOW_DEVICE_MIN => below_device_min,
            FAULT_LATCHED => faults_latched,
            STOP_REQUESTED => stop_requests,
            EMERGENCY_STOP => emergency_stops,
            STOPPED => stops_completed,
            SENSOR_IMPLAUSIBLE => sensor_implausible,
            INVALID_REQUEST => invalid_requests,
            BURST_LIMIT => burst_limits,
            CHANGE_HELD => changes_held,
        )
    };
}

impl SafetyCounters {
    fn slot_mut(&mut self, bit: u32) -> Option<&mut u64> {
        with_counter_list!(counter_slot!(mut self, bit,))
    }

    /// Count one tick's events.
    pub(super) fn count(&mut self, events: u32) {
        for (bit, _, _) in SafetyEvents::ALL {
            if events & bit != 0
                && let Some(n) = self.slot_mut(bit)
            {
                *n = n.saturating_add(1);
            }
        }
    }

    /// The counter of event `bit` (one of the [`SafetyEvents`] constants); 0 for an unknown bit.
    #[must_use]
    pub fn get(&self, bit: u32) -> u64 {
        let slot: Option<&u64> = with_counter_list!(counter_slot!(self, bit,));
        slot.copied().unwrap_or(0)
    }

    /// Every counter with the snake_case name of its event, in bit order.
    #[must_use]
    pub fn named(&self) -> [(&'static str, u64); 16] {
        let mut out = [("", 0); 16];
        for (o, (bit, name, _)) in out.iter_mut().zip(SafetyEvents::ALL) {
            *o = (name, self.get(bit));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fault_message_names_every_bit_in_order() {
        use FaultFlags as F;
        assert_eq!(fault_message(0), "no fault");
        assert_eq!(
            fault_message(F::SENSOR_STALE | F::BURST_TOO_LONG),
            "fault: sensor stale (no valid sample within safety.sensor_timeout_ms); \
             continuous stimulation longer than safety.max_burst_s"
        );
        for (bit, _, message) in F::ALL {
            assert_eq!(fault_message(bit), format!("fault: {message}"));
        }
        assert!(fault_message(1 << 31).contains("unknown fault bits 0x80000000"));
    }

    #[test]
    fn every_event_bit_is_distinct_and_has_a_counter() {
        let mut seen = 0u32;
        for (bit, name, _) in SafetyEvents::ALL {
            assert_eq!(bit.count_ones(), 1, "{name}");
            assert_eq!(seen & bit, 0, "{name} reuses a bit");
            seen |= bit;
            let mut c = SafetyCounters::default();
            c.count(bit);
            assert_eq!(c.get(bit), 1, "{name} has no counter");
            c.count(!bit);
            assert_eq!(c.get(bit), 1, "{name} counts another bit");
        }
        let names: Vec<&str> = SafetyEvents::ALL.iter().map(|e| e.1).collect();
        let mut dedup = names.clone();
        dedup.sort_unstable();
        dedup.dedup();
        assert_eq!(dedup.len(), names.len(), "event names are unique");
    }

    #[test]
    fn every_fault_bit_is_distinct_and_named() {
        let mut seen = 0u32;
        for (bit, name, msg) in FaultFlags::ALL {
            assert_eq!(bit.count_ones(), 1, "{name}");
            assert_eq!(seen & bit, 0, "{name} reuses a bit");
            assert!(!msg.is_empty());
            seen |= bit;
        }
        assert_eq!(seen, FaultFlags::KNOWN);
    }

    #[test]
    fn recorded_bit_values_never_move() {
        // The recording format depends on these numbers (see the module doc).
        assert_eq!(FaultFlags::SENSOR_STALE, 1);
        assert_eq!(FaultFlags::EMERGENCY_STOP, 1 << 9);
        assert_eq!(SafetyEvents::PW_CLAMPED, 1);
        assert_eq!(SafetyEvents::STOPPED, 1 << 11);
        assert_eq!(SafetyEvents::CHANGE_HELD, 1 << 15);
    }
}
