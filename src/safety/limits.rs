//! The limits the supervisor enforces: the lower of the device cap (hw/ profile of the
//! configured stimulator kind) and the subject cap (`[safety]`) per quantity, plus the timing
//! limits, built once per session.
//!
//! Owns the two-level combination and the check that every limit is a usable number. It must
//! not read files or the clock. Units are in the field names (µs, mA, µC, deg, ns, s, Hz).

use crate::config::Config;
use crate::config::MAX_CHANNELS;

/// The limits in force: the lower of the device cap and the subject cap, per quantity.
///
/// Build it with [`SafetyLimits::from_config`]. The fields are public so tests and tools can
/// read (and tests construct) them; [`Supervisor::new`](super::Supervisor::new) treats any
/// field that is not a usable number fail-safe (a cap that is NaN or negative allows no output
/// at all), so a hand-built value can never loosen a limit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafetyLimits {
    /// Pulse-width cap [µs]: min(device `pw_max_us`, `safety.pw_max_us`).
    pub pw_max_us: f32,
    /// Smallest non-zero pulse width the device delivers [µs]; shorter targets are sent as 0.
    pub pw_min_us: f32,
    /// Current cap [mA]: min(device `current_max_ma`, `safety.current_max_ma`).
    pub current_max_ma: f32,
    /// Current resolution of the device [mA]; currents are rounded down to it.
    pub current_step_ma: f32,
    /// Charge-per-phase cap Q = I·PW [µC]: min(`safety.charge_max_uc`, the device's largest
    /// pulse, `pw_max_us` × `current_max_ma` of the profile).
    pub charge_max_uc: f32,
    /// Pulse-width slew limit [µs/s].
    pub pw_slew_us_per_s: f32,
    /// Lower end of the angle window [deg] (0 = full extension).
    pub angle_min_deg: f64,
    /// Upper end of the angle window [deg].
    pub angle_max_deg: f64,
    /// The sensor is stale when its newest valid sample is older than this [ns].
    pub sensor_timeout_ns: u64,
    /// Longest continuous stimulation [s].
    pub max_burst_s: f64,
    /// Lowest pulse frequency of the device [Hz].
    pub frequency_min_hz: f32,
    /// Highest pulse frequency of the device [Hz].
    pub frequency_max_hz: f32,
    /// Loop period [s].
    pub dt_s: f64,
    /// Number of configured channel slots (`stimulator.channels`, at most `MAX_CHANNELS`).
    pub channels: usize,
}

/// Why the limits of a configuration could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SafetyLimitsError {
    /// The built-in device profile of the stimulator kind did not load.
    #[error("{message}")]
    DeviceProfile {
        /// What the profile loader said.
        message: String,
    },
    /// A limit is not a usable number (the configuration was changed after validation, or a
    /// device profile is defective).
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
    /// The limits of a validated configuration: per quantity the lower of the device cap of
    /// `stimulator.kind` and the subject cap of `[safety]`.
    pub fn from_config(cfg: &Config) -> Result<Self, SafetyLimitsError> {
        let caps = cfg
            .device_caps()
            .map_err(|message| SafetyLimitsError::DeviceProfile { message })?;
        let s = &cfg.safety;
        let device_charge_uc = f64::from(caps.pw_max_us) * f64::from(caps.current_max_ma) * 1e-3;
        let limits = Self {
            pw_max_us: (s.pw_max_us as f32).min(caps.pw_max_us),
            pw_min_us: caps.pw_min_us,
            current_max_ma: (s.current_max_ma as f32).min(caps.current_max_ma),
            current_step_ma: caps.current_step_ma,
            charge_max_uc: s.charge_max_uc.min(device_charge_uc) as f32,
            pw_slew_us_per_s: s.pw_slew_us_per_s as f32,
            angle_min_deg: s.angle_min_deg,
            angle_max_deg: s.angle_max_deg,
            sensor_timeout_ns: (s.sensor_timeout_ms * 1e6).round() as u64,
            max_burst_s: s.max_burst_s,
            frequency_min_hz: caps.frequency_min_hz,
            frequency_max_hz: caps.frequency_max_hz,
            dt_s: cfg.loop_.period_s(),
            channels: cfg.stimulator.channels.len().min(MAX_CHANNELS),
        };
        limits.check()?;
        Ok(limits)
    }

    /// Every limit is a finite positive number and the window is not empty.
    pub fn check(&self) -> Result<(), SafetyLimitsError> {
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
    /// Ticks of continuous stimulation allowed: floor(max_burst_s / dt_s).
    pub max_burst_ticks: u64,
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

/// Slack for `max_burst_s / dt_s` landing a hair below a whole number of ticks in binary
/// floating point (2.0 s at 1/300 s per tick is 599.9999…): one part in 10⁹ of a tick.
const TICK_ROUNDING_SLACK: f64 = 1e-9;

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
        let max_burst_ticks = if dt_ok && l.max_burst_s.is_finite() && l.max_burst_s > 0.0 {
            (l.max_burst_s / l.dt_s + TICK_ROUNDING_SLACK).floor() as u64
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
            max_burst_ticks,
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
        let l = SafetyLimits::from_config(&cfg(&[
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
        let l = SafetyLimits::from_config(&cfg(&[
            "loop.rate_hz=2000",
            "safety.sensor_timeout_ms=12.5",
        ]))
        .expect("limits");
        assert_eq!(l.sensor_timeout_ns, 12_500_000);
        assert_eq!(l.dt_s, 0.0005);
    }

    #[test]
    fn unusable_hand_built_limits_are_reported() {
        let mut l = SafetyLimits::from_config(&cfg(&[])).expect("limits");
        l.pw_slew_us_per_s = f32::NAN;
        let e = l.check().expect_err("NaN slew");
        assert!(e.to_string().contains("safety.pw_slew_us_per_s"), "{e}");
        let mut l = SafetyLimits::from_config(&cfg(&[])).expect("limits");
        l.angle_max_deg = l.angle_min_deg;
        assert!(l.check().is_err(), "an empty window");
    }

    #[test]
    fn derived_limits_are_fail_safe() {
        let mut l = SafetyLimits::from_config(&cfg(&[])).expect("limits");
        l.pw_max_us = f32::NAN;
        l.current_step_ma = 0.0;
        l.dt_s = f64::NAN;
        l.frequency_min_hz = 200.0; // above the max: no frequency allowed
        let d = Derived::new(&l);
        assert_eq!(d.pw_cap_us, 0.0);
        assert_eq!(d.current_cap_ma, 0.0);
        assert_eq!(d.step_us, 0.0);
        assert_eq!(d.max_burst_ticks, 0);
        assert!(d.frequency_min_hz > d.frequency_max_hz);
    }

    #[test]
    fn burst_ticks_survive_binary_rounding() {
        let mut l = SafetyLimits::from_config(&cfg(&[])).expect("limits");
        l.max_burst_s = 2.0;
        l.dt_s = 1.0 / 300.0;
        assert_eq!(Derived::new(&l).max_burst_ticks, 600);
        l.dt_s = 0.01;
        assert_eq!(Derived::new(&l).max_burst_ticks, 200);
    }
}
