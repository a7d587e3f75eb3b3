//! `[safety]`: the subject caps and limits the supervisor enforces.
//!
//! Every limit has a safe default and a hard ceiling that configuration cannot exceed: the
//! device cap of the configured stimulator (hw/ profile) or, for limits no device knows, a named
//! constant below. Relations are checked too: a cap below what the device can deliver (no
//! pulse would ever be possible), a slew so fast that the loop cannot ramp (the ramp would be
//! a step) or so slow that a normal stop would drag on, an angle window outside the plausible
//! goniometer range. The supervisor (`crate::safety`) enforces these limits at run time; this
//! module only decides which configurations are acceptable, and touches no device.

use serde::{Deserialize, Serialize};

use super::check::Checker;
use super::profiles::DeviceCaps;

/// Largest charge per phase fesd accepts from config [µC]: 130 mA × 500 µs, the largest pulse
/// any supported device can deliver.
pub const HARD_CHARGE_MAX_UC: f64 = 65.0;
/// Fastest pulse-width slew fesd accepts from config [µs/s]: 0 → 500 µs in 25 ms.
pub const HARD_PW_SLEW_MAX_US_PER_S: f64 = 20_000.0;
/// Longest continuous stimulation fesd accepts from config [s].
pub const HARD_MAX_BURST_S: f64 = 10.0;
/// Longest sensor silence fesd accepts from config [ms].
pub const HARD_SENSOR_TIMEOUT_MAX_MS: f64 = 500.0;
/// Angle range a plausible goniometer reading can have [deg] (devices.md §4.7); the movement
/// window `[angle_min_deg, angle_max_deg]` must lie inside it.
pub const PLAUSIBLE_ANGLE_MIN_DEG: f64 = -10.0;
/// See [`PLAUSIBLE_ANGLE_MIN_DEG`].
pub const PLAUSIBLE_ANGLE_MAX_DEG: f64 = 130.0;
/// A deadline a sensor timeout must leave: this many loop periods at least.
pub const SENSOR_TIMEOUT_MIN_PERIODS: f64 = 2.0;
/// The deadman must allow at least this many loop periods of unhealthy ticks before it
/// latches (devices.md §5.2 counts three failed ticks at the default rate; fewer than two
/// would make a single late tick a fault).
pub const DEADMAN_MIN_PERIODS: f64 = 2.0;
/// The deadman's default: three loop periods of unhealthy ticks (devices.md §5.2: "3
/// consecutive failed ticks"), measured in time.
pub const DEADMAN_DEFAULT_PERIODS: f64 = 3.0;
/// Longest deadman time fesd accepts from config [ms]: the deadman is a fast guard, slower
/// than the sensor timeout's hard cap it would guard nothing.
pub const HARD_DEADMAN_MAX_MS: f64 = HARD_SENSOR_TIMEOUT_MAX_MS;
/// Fewest loop ticks a ramp from 0 to `safety.pw_max_us` may take: with fewer, the slew limit
/// no longer shapes anything and the "ramp" is a step (devices.md §5.3: start from zero output
/// and ramp up).
pub const MIN_RAMP_TICKS: f64 = 2.0;
/// Longest a ramp from `safety.pw_max_us` to 0 may take [s]: a normal stop (operator STOP,
/// SIGINT) ramps down at the slew limit, and an operator expects it to be over within a second.
pub const MAX_STOP_RAMP_S: f64 = 1.0;

/// `[safety]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SafetyConfig {
    /// Subject pulse-width cap [µs].
    pub pw_max_us: f64,
    /// Subject current cap [mA].
    pub current_max_ma: f64,
    /// Subject charge-per-phase cap Q = I·PW [µC].
    pub charge_max_uc: f64,
    /// Largest pulse-width change per second [µs/s].
    pub pw_slew_us_per_s: f64,
    /// Stimulation stops while the knee is more extended than this [deg].
    pub angle_min_deg: f64,
    /// Stimulation stops while the knee is more flexed than this [deg].
    pub angle_max_deg: f64,
    /// The sensor is stale when its newest valid sample is older than this [ms].
    pub sensor_timeout_ms: f64,
    /// Longest continuous stimulation [s]; longer latches a fault.
    pub max_burst_s: f64,
    /// How long the loop may be unhealthy without a break (no fresh sample, the stimulator not
    /// answering) before the deadman latches a fault [ms]. Measured on the loop's clock, so a
    /// frozen process faults on its first tick back. Unset: [`DEADMAN_DEFAULT_PERIODS`] loop
    /// periods.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub deadman_ms: Option<f64>,
}

impl Default for SafetyConfig {
    fn default() -> Self {
        Self {
            pw_max_us: 300.0,
            current_max_ma: 60.0,
            charge_max_uc: 18.0,
            pw_slew_us_per_s: 5000.0,
            angle_min_deg: 5.0,
            angle_max_deg: 120.0,
            sensor_timeout_ms: 50.0,
            max_burst_s: 2.0,
            deadman_ms: None,
        }
    }
}

impl SafetyConfig {
    /// The deadman time for a loop of `period_s` [ms]: `safety.deadman_ms`, or
    /// [`DEADMAN_DEFAULT_PERIODS`] periods when unset.
    #[must_use]
    pub fn deadman_ms_at(&self, period_s: f64) -> f64 {
        self.deadman_ms
            .unwrap_or(DEADMAN_DEFAULT_PERIODS * period_s * 1e3)
    }

    pub(crate) fn check(&self, c: &mut Checker, caps: &DeviceCaps, rate_hz: u32) {
        let cap_name = format!("{} device cap", caps.kind);
        self.check_caps(c, caps, &cap_name);
        let min_timeout_ms = SENSOR_TIMEOUT_MIN_PERIODS * 1000.0 / f64::from(rate_hz.max(1));
        c.at_least(
            "safety.sensor_timeout_ms",
            self.sensor_timeout_ms,
            min_timeout_ms,
            " ms",
            "two loop periods",
        );
        c.at_most(
            "safety.sensor_timeout_ms",
            self.sensor_timeout_ms,
            HARD_SENSOR_TIMEOUT_MAX_MS,
            " ms",
            "fesd hard cap",
        );
        self.check_slew(c, rate_hz);
        self.check_window(c);
        c.positive("safety.max_burst_s", self.max_burst_s, " s");
        c.at_most(
            "safety.max_burst_s",
            self.max_burst_s,
            HARD_MAX_BURST_S,
            " s",
            "fesd hard cap",
        );
        if let Some(ms) = self.deadman_ms {
            let min_deadman_ms = DEADMAN_MIN_PERIODS * 1000.0 / f64::from(rate_hz.max(1));
            c.at_least(
                "safety.deadman_ms",
                ms,
                min_deadman_ms,
                " ms",
                "two loop periods",
            );
            c.at_most(
                "safety.deadman_ms",
                ms,
                HARD_DEADMAN_MAX_MS,
                " ms",
                "fesd hard cap",
            );
        }
    }

    /// Pulse width, current and charge: within the device, and not below what it delivers.
    fn check_caps(&self, c: &mut Checker, caps: &DeviceCaps, cap_name: &str) {
        c.positive("safety.pw_max_us", self.pw_max_us, " us");
        c.at_most(
            "safety.pw_max_us",
            self.pw_max_us,
            f64::from(caps.pw_max_us),
            " us",
            cap_name,
        );
        c.at_least(
            "safety.pw_max_us",
            self.pw_max_us,
            f64::from(caps.pw_min_us),
            " us",
            &format!(
                "the {} device's shortest pulse; below it no pulse is possible",
                caps.kind
            ),
        );
        c.positive("safety.current_max_ma", self.current_max_ma, " mA");
        c.at_most(
            "safety.current_max_ma",
            self.current_max_ma,
            f64::from(caps.current_max_ma),
            " mA",
            cap_name,
        );
        c.at_least(
            "safety.current_max_ma",
            self.current_max_ma,
            f64::from(caps.current_step_ma),
            " mA",
            &format!("one current step of the {} device", caps.kind),
        );
        c.positive("safety.charge_max_uc", self.charge_max_uc, " uC");
        // The device's largest pulse bounds the charge too (e.g. RehaStim 500 us x 126 mA).
        let device_charge_uc = f64::from(caps.pw_max_us) * f64::from(caps.current_max_ma) * 1e-3;
        let (charge_cap, charge_cap_name) = if device_charge_uc < HARD_CHARGE_MAX_UC {
            (device_charge_uc, format!("{cap_name}: its largest pulse"))
        } else {
            (HARD_CHARGE_MAX_UC, "fesd hard cap".to_string())
        };
        c.at_most(
            "safety.charge_max_uc",
            self.charge_max_uc,
            charge_cap,
            " uC",
            &charge_cap_name,
        );
    }

    /// The slew limit, against the hard cap and the loop rate.
    fn check_slew(&self, c: &mut Checker, rate_hz: u32) {
        c.positive("safety.pw_slew_us_per_s", self.pw_slew_us_per_s, " us/s");
        c.at_most(
            "safety.pw_slew_us_per_s",
            self.pw_slew_us_per_s,
            HARD_PW_SLEW_MAX_US_PER_S,
            " us/s",
            "fesd hard cap",
        );
        if !(c.ok() && self.pw_max_us > 0.0) {
            return; // the relations below need sane values
        }
        let fastest = self.pw_max_us * f64::from(rate_hz.max(1)) / MIN_RAMP_TICKS;
        c.at_most(
            "safety.pw_slew_us_per_s",
            self.pw_slew_us_per_s,
            fastest,
            " us/s",
            &format!(
                "at loop.rate_hz = {rate_hz} a ramp to safety.pw_max_us must take at least {MIN_RAMP_TICKS} ticks; raise loop.rate_hz or lower the slew"
            ),
        );
        let slowest = self.pw_max_us / MAX_STOP_RAMP_S;
        c.at_least(
            "safety.pw_slew_us_per_s",
            self.pw_slew_us_per_s,
            slowest,
            " us/s",
            &format!(
                "a normal stop must ramp down from safety.pw_max_us within {MAX_STOP_RAMP_S} s"
            ),
        );
    }

    /// The angle window lies inside the plausible goniometer range and is not empty.
    fn check_window(&self, c: &mut Checker) {
        c.range(
            "safety.angle_min_deg",
            self.angle_min_deg,
            PLAUSIBLE_ANGLE_MIN_DEG,
            PLAUSIBLE_ANGLE_MAX_DEG,
            " deg",
        );
        c.range(
            "safety.angle_max_deg",
            self.angle_max_deg,
            PLAUSIBLE_ANGLE_MIN_DEG,
            PLAUSIBLE_ANGLE_MAX_DEG,
            " deg",
        );
        if self.angle_max_deg <= self.angle_min_deg {
            c.fail(
                "safety.angle_max_deg",
                format!(
                    "more than safety.angle_min_deg ({} deg)",
                    self.angle_min_deg
                ),
                format!("{} deg", self.angle_max_deg),
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use crate::config::{Config, ConfigError};

    fn load(overrides: &[&str]) -> Result<Config, ConfigError> {
        let ov: Vec<String> = overrides.iter().map(|s| (*s).to_string()).collect();
        Config::from_text("[subject]\nid = \"S01\"\n", "t.toml", Path::new("."), &ov)
    }

    /// The config is rejected, naming `key`, and the message contains `says`.
    fn rejected(overrides: &[&str], key: &str, says: &str) {
        let e = load(overrides).expect_err("must be rejected");
        assert_eq!(e.key.as_deref(), Some(key), "{e}");
        assert!(e.to_string().contains(says), "{e}");
    }

    const REHASTIM: &str = "stimulator.kind=rehastim";
    const PORT: &str = "stimulator.port=/dev/null";

    #[test]
    fn defaults_are_valid_from_50_hz_to_the_top_rate() {
        // (below 50 Hz the default 50 ms sensor timeout is under two loop periods)
        for rate in [50, 100, 200, 500, 1000, 2000] {
            load(&[&format!("loop.rate_hz={rate}")]).expect("defaults");
        }
    }

    #[test]
    fn pw_cap_is_bounded_by_the_device() {
        rejected(
            &["safety.pw_max_us=600"],
            "safety.pw_max_us",
            "at most 500 us (sim device cap)",
        );
        rejected(
            &["safety.pw_max_us=10"],
            "safety.pw_max_us",
            "at least 20 us",
        );
        rejected(
            &["safety.pw_max_us=0"],
            "safety.pw_max_us",
            "a positive number",
        );
        rejected(
            &["safety.pw_max_us=nan"],
            "safety.pw_max_us",
            "a finite number, found NaN",
        );
    }

    #[test]
    fn current_cap_is_bounded_by_the_device() {
        rejected(
            &[REHASTIM, PORT, "safety.current_max_ma=127"],
            "safety.current_max_ma",
            "at most 126 mA (rehastim device cap)",
        );
        rejected(
            &[
                REHASTIM,
                PORT,
                "safety.current_max_ma=1.5",
                "stimulator.current_ma=1",
            ],
            "safety.current_max_ma",
            "one current step",
        );
        rejected(
            &["safety.current_max_ma=-1"],
            "safety.current_max_ma",
            "a positive number",
        );
    }

    #[test]
    fn charge_cap_is_bounded_by_the_hard_cap_and_the_device() {
        rejected(
            &["safety.charge_max_uc=70"],
            "safety.charge_max_uc",
            "at most 65 uC (fesd hard cap)",
        );
        // RehaStim: 500 us x 126 mA = 63 uC.
        rejected(
            &[REHASTIM, PORT, "safety.charge_max_uc=64"],
            "safety.charge_max_uc",
            "at most 63 uC (rehastim device cap: its largest pulse)",
        );
        load(&[REHASTIM, PORT, "safety.charge_max_uc=63"]).expect("at the device's largest pulse");
        rejected(
            &["safety.charge_max_uc=0"],
            "safety.charge_max_uc",
            "a positive number",
        );
    }

    #[test]
    fn slew_is_bounded_and_fits_the_loop_rate() {
        rejected(
            &["safety.pw_slew_us_per_s=25000", "loop.rate_hz=1000"],
            "safety.pw_slew_us_per_s",
            "fesd hard cap",
        );
        rejected(
            &["safety.pw_slew_us_per_s=0"],
            "safety.pw_slew_us_per_s",
            "a positive number",
        );
        // 10 Hz: 300 us in 2 ticks allows at most 1500 us/s.
        rejected(
            &[
                "loop.rate_hz=10",
                "goniometer.filter_hz=2.25",
                "safety.sensor_timeout_ms=250",
            ],
            "safety.pw_slew_us_per_s",
            "at most 1500 us/s (at loop.rate_hz = 10 a ramp to safety.pw_max_us must take at least 2 ticks",
        );
        load(&[
            "loop.rate_hz=10",
            "goniometer.filter_hz=2.25",
            "safety.sensor_timeout_ms=250",
            "safety.pw_slew_us_per_s=1500",
        ])
        .expect("a two-tick ramp");
        rejected(
            &["safety.pw_slew_us_per_s=200"],
            "safety.pw_slew_us_per_s",
            "at least 300 us/s (a normal stop must ramp down from safety.pw_max_us within 1 s)",
        );
    }

    #[test]
    fn angle_window_lies_inside_the_plausible_range() {
        rejected(
            &["safety.angle_min_deg=-20"],
            "safety.angle_min_deg",
            "from -10 deg to 130 deg",
        );
        rejected(
            &["safety.angle_max_deg=140"],
            "safety.angle_max_deg",
            "from -10 deg to 130 deg",
        );
        rejected(
            &["safety.angle_min_deg=60", "safety.angle_max_deg=60"],
            "safety.angle_max_deg",
            "more than safety.angle_min_deg (60 deg)",
        );
    }

    #[test]
    fn timing_limits_are_bounded() {
        rejected(
            &[
                "loop.rate_hz=20",
                "safety.sensor_timeout_ms=50",
                "goniometer.filter_hz=4.5",
            ],
            "safety.sensor_timeout_ms",
            "at least 100 ms (two loop periods)",
        );
        rejected(
            &["safety.sensor_timeout_ms=600"],
            "safety.sensor_timeout_ms",
            "fesd hard cap",
        );
        rejected(
            &["safety.max_burst_s=0"],
            "safety.max_burst_s",
            "a positive number",
        );
        rejected(
            &["safety.max_burst_s=11"],
            "safety.max_burst_s",
            "at most 10 s (fesd hard cap)",
        );
        rejected(
            &["safety.deadman_ms=10"],
            "safety.deadman_ms",
            "at least 20 ms (two loop periods)",
        );
        rejected(
            &["safety.deadman_ms=501"],
            "safety.deadman_ms",
            "fesd hard cap",
        );
        rejected(&["rt.stall_fault_ms=0.5"], "rt.stall_fault_ms", "from 1 ms");
    }
}
