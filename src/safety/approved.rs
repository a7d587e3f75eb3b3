//! [`ApprovedPw`]: a stimulation command that passed the supervisor, the only input a
//! `Stimulator` accepts.
//!
//! Its fields are private and the only constructors are [`ApprovedPw::zero`] (always safe) and
//! the supervisor's own, so no code outside `safety` can make a non-zero command; it is neither
//! `Copy` nor `Clone`, so no code can keep one past its tick. Units: pulse
//! width µs, current mA, frequency Hz.
//!
//! Invariants of every value (checked by the property tests): all numbers finite and ≥ 0; on
//! each channel slot pulse width and current are both zero or both non-zero (devices.md §0.6);
//! a non-zero pulse width is at least the device minimum; the frequency is 0 exactly when
//! every channel is off.

use crate::config::MAX_CHANNELS;

/// The output values of one tick: what the supervisor computed and remembers as "last tick"
/// (`Copy`, private to `safety`). Only [`ApprovedPw`] carries them out of the room.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Output {
    pw_us: [f32; MAX_CHANNELS],
    current_ma: [f32; MAX_CHANNELS],
    frequency_hz: f32,
}

impl Output {
    /// No output on any channel.
    pub(super) const ZERO: Output = Output {
        pw_us: [0.0; MAX_CHANNELS],
        current_ma: [0.0; MAX_CHANNELS],
        frequency_hz: 0.0,
    };

    /// The supervisor's values. The caller guarantees the invariants of the module doc; this
    /// only restores "both zero or both non-zero" and "frequency 0 when off" so that no caller
    /// can get those two wrong.
    pub(super) fn new(
        mut pw_us: [f32; MAX_CHANNELS],
        mut current_ma: [f32; MAX_CHANNELS],
        frequency_hz: f32,
    ) -> Self {
        for (pw, cur) in pw_us.iter_mut().zip(current_ma.iter_mut()) {
            if !(*pw > 0.0 && *cur > 0.0) {
                *pw = 0.0;
                *cur = 0.0;
            }
        }
        let on = pw_us.iter().any(|&p| p > 0.0);
        if !on || frequency_hz.is_nan() || frequency_hz <= 0.0 {
            return Self::ZERO;
        }
        Self {
            pw_us,
            current_ma,
            frequency_hz,
        }
    }

    pub(super) fn pw_us(&self) -> [f32; MAX_CHANNELS] {
        self.pw_us
    }

    pub(super) fn current_ma(&self) -> [f32; MAX_CHANNELS] {
        self.current_ma
    }

    pub(super) fn frequency_hz(&self) -> f32 {
        self.frequency_hz
    }

    pub(super) fn is_zero(&self) -> bool {
        self.pw_us.iter().all(|&p| p == 0.0)
    }
}

/// A stimulation command that passed this session's supervisor on one tick. Only the
/// supervisor can make a non-zero one.
///
/// It is neither `Copy` nor `Clone` and a stimulator's `set_target` consumes it, so an
/// approval cannot be kept and replayed after the supervisor moved on (a fault latched, a stop
/// began); it carries the tick it was approved for.
///
/// Pulse widths are not snapped to the device's 1 µs grid: an encoder must round them
/// **down** (truncate), so that every cap holds for the encoded value too. Currents already lie
/// on the device's current step.
///
/// Nothing outside `safety` can build a non-zero command, copy one or loosen one:
///
/// ```compile_fail
/// // No public constructor takes values.
/// let pw = fesd::safety::ApprovedPw { out: todo!(), tick: 0 };
/// ```
///
/// ```compile_fail
/// fn keep(pw: &fesd::safety::ApprovedPw) -> fesd::safety::ApprovedPw {
///     pw.clone() // not Clone
/// }
/// ```
///
/// ```compile_fail
/// fn twice(pw: fesd::safety::ApprovedPw) -> (fesd::safety::ApprovedPw, fesd::safety::ApprovedPw) {
///     (pw, pw) // not Copy
/// }
/// ```
#[derive(Debug, PartialEq)]
#[must_use]
pub struct ApprovedPw {
    out: Output,
    tick: u64,
}

impl ApprovedPw {
    /// No output on any channel (pulse width 0 and current 0), always safe, for `tick`.
    pub const fn zero(tick: u64) -> Self {
        Self {
            out: Output::ZERO,
            tick,
        }
    }

    /// The supervisor's stamp on this tick's output.
    pub(super) fn stamp(out: Output, tick: u64) -> Self {
        Self { out, tick }
    }

    /// The tick this command was approved for.
    #[must_use]
    pub fn tick(&self) -> u64 {
        self.tick
    }

    /// Approved pulse width per channel slot [µs].
    #[must_use]
    pub fn pw_us(&self) -> [f32; MAX_CHANNELS] {
        self.out.pw_us
    }

    /// Approved current per channel slot [mA] (0 wherever the pulse width is 0).
    #[must_use]
    pub fn current_ma(&self) -> [f32; MAX_CHANNELS] {
        self.out.current_ma
    }

    /// Pulse frequency [Hz]; 0 when every channel is off.
    #[must_use]
    pub fn frequency_hz(&self) -> f32 {
        self.out.frequency_hz
    }

    /// True when every channel is off (pulse width 0 and current 0 everywhere).
    #[must_use]
    pub fn is_zero(&self) -> bool {
        self.out.is_zero()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zero_current_or_zero_pw_makes_the_channel_fully_off() {
        let a = Output::new([100.0, 50.0, 0.0, 0.0], [0.0, 30.0, 20.0, 0.0], 20.0);
        assert_eq!(a.pw_us(), [0.0, 50.0, 0.0, 0.0]);
        assert_eq!(a.current_ma(), [0.0, 30.0, 0.0, 0.0]);
        assert_eq!(a.frequency_hz(), 20.0);
    }

    #[test]
    fn no_channel_on_or_no_frequency_is_zero() {
        assert_eq!(Output::new([0.0; 4], [40.0; 4], 20.0), Output::ZERO);
        assert_eq!(Output::new([100.0; 4], [40.0; 4], f32::NAN), Output::ZERO);
        assert!(ApprovedPw::zero(7).is_zero());
        assert_eq!(ApprovedPw::zero(7).tick(), 7);
    }
}
