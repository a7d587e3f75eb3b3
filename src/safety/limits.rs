//! The limits the supervisor enforces: the lower of the device cap (the compiled-in `hw/`
//! profile of the configured stimulator kind) and the subject cap (`[safety]`) per quantity,
//! plus the timing limits, built once per session.
//!
//! Owns the two-level combination and the check that every limit is a usable number. It must
//! not read files or the clock. Units are in the names (µs, mA, µC, deg, ns, s, Hz).
//!
//! The only constructor is [`SafetyLimits::new`], which takes a subject's `[safety]` section
//! and a [`DeviceCaps`] — and a `DeviceCaps` exists only as a compiled-in profile — so no value
//! of this type is looser than either. The fields are private; tools read them through the
//! accessors:
//!
//! ```compile_fail
//! // A hand-built value could loosen a cap: it does not compile.
//! let l = fesd::safety::SafetyLimits { pw_max_us: 10_000.0, ..todo!() };
//! ```

use crate::config::{DeviceCaps, MAX_CHANNELS, SafetyConfig};

/// The timing and channel facts of a session that the limits depend on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopFacts {
    /// Loop period [s].
    pub dt_s: f64,
    /// Number of configured channel slots (`stimulator.channels`).
    pub channels: usize,
}

/// The limits in force: the lower of the device cap and the subject cap, per quantity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafetyLimits {
    /// Pulse-width cap [µs]: min(device `pw_max_us`, `safety.pw_max_us`).
    pub(super) pw_max_us: f32,
    /// Smallest non-zero pulse width the device delivers [µs]; shorter targets are sent as 0.
    pub(super) pw_min_us: f32,
    /// Current cap [mA]: min(device `current_max_ma`, `safety.current_max_ma`).
    pub(super) current_max_ma: f32,
    /// Current resolution of the device [mA]; currents are rounded down to it.
    pub(super) current_step_ma: f32,
    /// Charge-per-phase cap Q = I·PW [µC]: min(`safety.charge_max_uc`, the device's largest
    /// pulse, `pw_max_us` × `current_max_ma` of the profile).
    pub(super) charge_max_uc: f32,
    /// Pulse-width slew limit [µs/s].
    pub(super) pw_slew_us_per_s: f32,
    /// Lower end of the angle window [deg] (0 = full extension).
    pub(super) angle_min_deg: f64,
    /// Upper end of the angle window [deg].
    pub(super) angle_max_deg: f64,
    /// The sensor is stale when its newest valid sample is older than this [ns].
    pub(super) sensor_timeout_ns: u64,
    /// Longest continuous stimulation [s].
    pub(super) max_burst_s: f64,
    /// The deadman latches after the loop has been unhealthy (no fresh sample, device not
    /// answering) for this long without a break [ns].
    pub(super) deadman_ns: u64,
    /// Lowest pulse frequency of the device [Hz].
    pub(super) frequency_min_hz: f32,
    /// Highest pulse frequency of the device [Hz].
    pub(super) frequency_max_hz: f32,
    /// Loop period [s].
    pub(super) dt_s: f64,
    /// Number of configured channel slots (`stimulator.channels`, at most `MAX_CHANNELS`).
    pub(super) channels: usize,
}

/// Why the limits of a configuration could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SafetyLimitsError {
    /// A limit is not a usable number (a defective device profile, or a section that escaped
    /// validation).
    #[error(
        "safety limit {field} = {value} is not usable (expected a finite positive value); check the [safety] section"
    )]
    Unusable {
        /// The limit, named as its config key or profile field.
        field: &'static str,
        /// Its value.
        value: f64,
    },
}

fn positive(field: &'static str, value: f64) -> Result<(), SafetyLimitsError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(SafetyLimitsError::Unusable { field, value })
    }
}

impl SafetyLimits {
    /// The limits of a session: per quantity the lower of the device cap in `device` and the
    /// subject cap in `subject`, with the loop's period and channel count.
    pub fn new(
        subject: &SafetyConfig,
        device: &DeviceCaps,
        facts: LoopFacts,
    ) -> Result<Self, SafetyLimitsError> {
        let s = subject;
        let device_charge_uc =
            f64::from(device.pw_max_us) * f64::from(device.current_max_ma) * 1e-3;
        let limits = Self {
            pw_max_us: (s.pw_max_us as f32).min(device.pw_max_us),
            pw_min_us: device.pw_min_us,
            current_max_ma: (s.current_max_ma as f32).min(device.current_max_ma),
            current_step_ma: device.current_step_ma,
            charge_max_uc: s.charge_max_uc.min(device_charge_uc) as f32,
            pw_slew_us_per_s: s.pw_slew_us_per_s as f32,
            angle_min_deg: s.angle_min_deg,
            angle_max_deg: s.angle_max_deg,
            sensor_timeout_ns: ms_to_ns(s.sensor_timeout_ms),
            max_burst_s: s.max_burst_s,
            deadman_ns: ms_to_ns(s.deadman_ms_at(facts.dt_s)),
            frequency_min_hz: device.frequency_min_hz,
            frequency_max_hz: device.frequency_max_hz,
            dt_s: facts.dt_s,
            channels: facts.channels.min(MAX_CHANNELS),
        };
        limits.check()?;
        Ok(limits)
    }

    /// Every limit is a finite positive number and the window is not empty.
    fn check(&self) -> Result<(), SafetyLimitsError> {
        positive("safety.pw_max_us", f64::from(self.pw_max_us))?;
        positive("pw_min_us (device profile)", f64::from(self.pw_min_us))?;
        positive("safety.current_max_ma", f64::from(self.current_max_ma))?;
        positive(
            "current_step_ma (device profile)",
            f64::from(self.current_step_ma),
        )?;
        positive("safety.charge_max_uc", f64::from(self.charge_max_uc))?;
        positive("safety.pw_slew_us_per_s", f64::from(self.pw_slew_us_per_s))?;
        positive("safety.sensor_timeout_ms", self.sensor_timeout_ns as f64)?;
        positive("safety.max_burst_s", self.max_burst_s)?;
        positive("safety.deadman_ms", self.deadman_ns as f64)?;
        positive(
            "frequency_min_hz (device profile)",
            f64::from(self.frequency_min_hz),
        )?;
        positive(
            "frequency_max_hz (device profile)",
            f64::from(self.frequency_max_hz),
        )?;
        positive("loop.rate_hz", self.dt_s)?;
        positive("stimulator.channels", self.channels as f64)?;
        if !(self.angle_min_deg.is_finite()
            && self.angle_max_deg.is_finite()
            && self.angle_min_deg < self.angle_max_deg)
        {
            return Err(SafetyLimitsError::Unusable {
                field: "safety.angle_max_deg",
                value: self.angle_max_deg,
            });
        }
        Ok(())
    }

    /// Pulse-width cap [µs].
    #[must_use]
    pub fn pw_max_us(&self) -> f32 {
        self.pw_max_us
    }

    /// Smallest pulse width the device delivers [µs].
    #[must_use]
    pub fn pw_min_us(&self) -> f32 {
        self.pw_min_us
    }

    /// Current cap [mA].
    #[must_use]
    pub fn current_max_ma(&self) -> f32 {
        self.current_max_ma
    }

    /// Current resolution of the device [mA].
    #[must_use]
    pub fn current_step_ma(&self) -> f32 {
        self.current_step_ma
    }

    /// Charge-per-phase cap [µC].
    #[must_use]
    pub fn charge_max_uc(&self) -> f32 {
        self.charge_max_uc
    }

    /// Pulse-width slew limit [µs/s].
    #[must_use]
    pub fn pw_slew_us_per_s(&self) -> f32 {
        self.pw_slew_us_per_s
    }

    /// The angle window [deg] (0 = full extension, positive = flexion).
    #[must_use]
    pub fn angle_window_deg(&self) -> (f64, f64) {
        (self.angle_min_deg, self.angle_max_deg)
    }

    /// Sensor timeout [ns].
    #[must_use]
    pub fn sensor_timeout_ns(&self) -> u64 {
        self.sensor_timeout_ns
    }

    /// Longest continuous stimulation [s].
    #[must_use]
    pub fn max_burst_s(&self) -> f64 {
        self.max_burst_s
    }

    /// Deadman time [ns].
    #[must_use]
    pub fn deadman_ns(&self) -> u64 {
        self.deadman_ns
    }

    /// The device's pulse-frequency range [Hz].
    #[must_use]
    pub fn frequency_range_hz(&self) -> (f32, f32) {
        (self.frequency_min_hz, self.frequency_max_hz)
    }

    /// Configured channel slots.
    #[must_use]
    pub fn channels(&self) -> usize {
        self.channels
    }

    /// Ticks a normal stop takes at most to ramp from the pulse-width cap to zero at the slew
    /// limit (0 when the slew is unusable: nothing could ramp).
    #[must_use]
    pub fn ramp_down_ticks(&self) -> u64 {
        let step_us = f64::from(self.pw_slew_us_per_s) * self.dt_s;
        if step_us > 0.0 {
            (f64::from(self.pw_max_us) / step_us).ceil() as u64
        } else {
            0
        }
    }
}

/// Milliseconds to nanoseconds, rounded; negative or NaN is 0 (unusable, refused by `check`).
fn ms_to_ns(ms: f64) -> u64 {
    if ms.is_finite() && ms > 0.0 {
        (ms * 1e6).round() as u64
    } else {
        0
    }
}

/// The limits as the supervisor uses them, derived once in `Supervisor::new`: fail-safe
/// (anything unusable allows no output) and in the units of the per-tick arithmetic.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Derived {
    pub pw_cap_us: f32,
    pub pw_min_us: f32,
    pub current_cap_ma: f32,
    pub current_step_ma: f32,
    /// Charge cap in nC = mA·µs, the unit of I·PW.
    pub charge_cap_nc: f64,
    /// Largest pulse-width change per tick [µs].
    pub step_us: f32,
    pub angle_min_deg: f64,
    pub angle_max_deg: f64,
    pub sensor_timeout_ns: u64,
    /// Continuous stimulation allowed [ns] (`max_burst_s`; 0 when unusable).
    pub max_burst_ns: u64,
    /// Unhealthy time that latches the deadman [ns] (0 when unusable: the first unhealthy
    /// tick latches).
    pub deadman_ns: u64,
    pub frequency_min_hz: f32,
    pub frequency_max_hz: f32,
    pub dt_s: f64,
    pub period_ns: u64,
    pub channels: usize,
}

/// `v` if it is a finite non-negative number, else 0 (a cap of 0 allows no output).
fn cap_f32(v: f32) -> f32 {
    if v.is_finite() && v > 0.0 { v } else { 0.0 }
}

impl Derived {
    pub(super) fn new(l: &SafetyLimits) -> Self {
        let dt_ok = l.dt_s.is_finite() && l.dt_s > 0.0;
        let mut current_cap_ma = cap_f32(l.current_max_ma);
        let current_step_ma = cap_f32(l.current_step_ma);
        if current_step_ma == 0.0 {
            // Without a device step there is no grid to round down to: no output.
            current_cap_ma = 0.0;
        }
        let step_us = if dt_ok {
            (f64::from(cap_f32(l.pw_slew_us_per_s)) * l.dt_s) as f32
        } else {
            0.0
        };
        let max_burst_ns = if l.max_burst_s.is_finite() && l.max_burst_s > 0.0 {
            (l.max_burst_s * 1e9).round() as u64
        } else {
            0
        };
        let period_ns = if dt_ok {
            (l.dt_s * 1e9).round() as u64
        } else {
            u64::MAX
        };
        let (fmin, fmax) = (cap_f32(l.frequency_min_hz), cap_f32(l.frequency_max_hz));
        Self {
            pw_cap_us: cap_f32(l.pw_max_us),
            pw_min_us: cap_f32(l.pw_min_us),
            current_cap_ma,
            current_step_ma,
            charge_cap_nc: f64::from(cap_f32(l.charge_max_uc)) * 1e3,
            step_us: cap_f32(step_us),
            angle_min_deg: l.angle_min_deg,
            angle_max_deg: l.angle_max_deg,
            sensor_timeout_ns: l.sensor_timeout_ns,
            max_burst_ns,
            deadman_ns: l.deadman_ns,
            // A frequency range that is not a range admits no frequency: no output.
            frequency_min_hz: if fmin > 0.0 && fmin <= fmax {
                fmin
            } else {
                f32::INFINITY
            },
            frequency_max_hz: fmax,
            dt_s: if dt_ok { l.dt_s } else { 0.0 },
            period_ns,
            channels: l.channels.min(MAX_CHANNELS),
        }
    }
}

#[cfg(test)]
impl SafetyLimits {
    /// The limits of a whole configuration, as a session plan builds them (unit tests only).
    pub(crate) fn of_config(cfg: &crate::config::Config) -> Result<Self, SafetyLimitsError> {
        let caps =
            crate::config::DeviceCaps::for_kind(cfg.stimulator.kind).expect("compiled-in profile");
        Self::new(
            &cfg.safety,
            &caps,
            LoopFacts {
                dt_s: cfg.loop_.period_s(),
                channels: cfg.stimulator.channels.len(),
            },
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;

    fn cfg(overrides: &[&str]) -> Config {
        let ov: Vec<String> = overrides.iter().map(|s| (*s).to_string()).collect();
        Config::from_text(
            "[subject]\nid = \"S01\"\n",
            "t.toml",
            std::path::Path::new("."),
            &ov,
        )
        .expect("valid config")
    }

    #[test]
    fn caps_are_the_lower_of_device_and_subject() {
        let l = SafetyLimits::of_config(&cfg(&[
            "stimulator.kind=rehastim",
            "stimulator.port=/dev/null",
            "safety.pw_max_us=250",
            "safety.current_max_ma=126",
        ]))
        .expect("limits");
        assert_eq!(l.pw_max_us, 250.0, "subject cap below the device's 500");
        assert_eq!(l.current_max_ma, 126.0, "equal to the RehaStim cap");
        assert_eq!(l.current_step_ma, 2.0);
        assert_eq!(l.pw_min_us, 20.0);
        assert_eq!(l.frequency_max_hz, 333.0);
    }

    #[test]
    fn timing_limits_convert_units() {
        let l = SafetyLimits::of_config(&cfg(&[
            "loop.rate_hz=2000",
            "safety.sensor_timeout_ms=12.5",
        ]))
        .expect("limits");
        assert_eq!(l.sensor_timeout_ns, 12_500_000);
        assert_eq!(l.dt_s, 0.0005);
    }

    #[test]
    fn unusable_hand_built_limits_are_reported() {
        let mut l = SafetyLimits::of_config(&cfg(&[])).expect("limits");
        l.pw_slew_us_per_s = f32::NAN;
        let e = l.check().expect_err("NaN slew");
        assert!(e.to_string().contains("safety.pw_slew_us_per_s"), "{e}");
        let mut l = SafetyLimits::of_config(&cfg(&[])).expect("limits");
        l.angle_max_deg = l.angle_min_deg;
        assert!(l.check().is_err(), "an empty window");
    }

    #[test]
    fn derived_limits_are_fail_safe() {
        let mut l = SafetyLimits::of_config(&cfg(&[])).expect("limits");
        l.pw_max_us = f32::NAN;
        l.current_step_ma = 0.0;
        l.dt_s = f64::NAN;
        l.frequency_min_hz = 200.0; // above the max: no frequency allowed
        let d = Derived::new(&l);
        assert_eq!(d.pw_cap_us, 0.0);
        assert_eq!(d.current_cap_ma, 0.0);
        assert_eq!(d.step_us, 0.0);
        assert_eq!(d.period_ns, u64::MAX);
        assert!(d.frequency_min_hz > d.frequency_max_hz);
    }

    #[test]
    fn time_limits_are_in_nanoseconds() {
        let l = SafetyLimits::of_config(&cfg(&["safety.max_burst_s=2", "safety.deadman_ms=30"]))
            .expect("limits");
        let d = Derived::new(&l);
        assert_eq!(d.max_burst_ns, 2_000_000_000);
        assert_eq!(d.deadman_ns, 30_000_000);
    }
}
