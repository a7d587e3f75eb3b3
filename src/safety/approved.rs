//! [`ApprovedPw`]: a stimulation command that passed the supervisor, the only input a
//! `Stimulator` accepts.
//!
//! Its fields are private and the only constructors are [`ApprovedPw::zero`] (always safe) and
//! the supervisor's own, so no code outside `safety` can make a non-zero command. Units: pulse
//! width µs, current mA, frequency Hz.
//!
//! Invariants of every value (checked by the property tests): all numbers finite and ≥ 0; on
//! each channel slot pulse width and current are both zero or both non-zero (devices.md §0.6);
//! a non-zero pulse width is at least the device minimum; the frequency is 0 exactly when
//! every channel is off.

use crate::config::MAX_CHANNELS;

/// A stimulation command that passed the supervisor. Only this module can make one.
///
/// Pulse widths are not snapped to the device's 1 µs grid: an encoder must round them
/// **down** (truncate), so that every cap holds for the encoded value too. Currents already lie
/// on the device's current step.
#[derive(Debug, Clone, Copy, PartialEq)]
#[must_use]
pub struct ApprovedPw {
    pw_us: [f32; MAX_CHANNELS],
    current_ma: [f32; MAX_CHANNELS],
    frequency_hz: f32,
}

impl ApprovedPw {
    /// No output on any channel (pulse width 0 and current 0).
    pub const fn zero() -> Self {
        Self {
            pw_us: [0.0; MAX_CHANNELS],
            current_ma: [0.0; MAX_CHANNELS],
            frequency_hz: 0.0,
        }
    }

    /// The supervisor's constructor. The caller guarantees the invariants of the module doc;
    /// this only restores "both zero or both non-zero" and "frequency 0 when off" so that no
    /// caller can get those two wrong.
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
            return Self::zero();
        }
        Self {
            pw_us,
            current_ma,
            frequency_hz,
        }
    }

    /// Approved pulse width per channel slot [µs].
    #[must_use]
    pub fn pw_us(&self) -> [f32; MAX_CHANNELS] {
        self.pw_us
    }

    /// Approved current per channel slot [mA] (0 wherever the pulse width is 0).
    #[must_use]
    pub fn current_ma(&self) -> [f32; MAX_CHANNELS] {
        self.current_ma
    }

    /// Pulse frequency [Hz]; 0 when every channel is off.
    #[must_use]
    pub fn frequency_hz(&self) -> f32 {
        self.frequency_hz
    }

    /// True when every channel is off (pulse width 0 and current 0 everywhere).
    #[must_use]
    pub fn is_zero(&self) -> bool {
        self.pw_us.iter().all(|&p| p == 0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zero_current_or_zero_pw_makes_the_channel_fully_off() {
        let a = ApprovedPw::new([100.0, 50.0, 0.0, 0.0], [0.0, 30.0, 20.0, 0.0], 20.0);
        assert_eq!(a.pw_us(), [0.0, 50.0, 0.0, 0.0]);
        assert_eq!(a.current_ma(), [0.0, 30.0, 0.0, 0.0]);
        assert_eq!(a.frequency_hz(), 20.0);
    }

    #[test]
    fn no_channel_on_or_no_frequency_is_zero() {
        assert_eq!(
            ApprovedPw::new([0.0; 4], [40.0; 4], 20.0),
            ApprovedPw::zero()
        );
        assert_eq!(
            ApprovedPw::new([100.0; 4], [40.0; 4], f32::NAN),
            ApprovedPw::zero()
        );
        assert!(ApprovedPw::zero().is_zero());
    }
}
