//! `[safety]`: the subject caps and limits the supervisor enforces.
//!
//! Every limit has a safe default and a hard ceiling that configuration cannot exceed: the
//! device cap of the configured stimulator (hw/ profile) or, for limits no device knows, a named
//! constant below.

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
    /// Consecutive failed ticks (no fresh sample, device not answering) that latch a fault.
    pub deadman_ticks: u32,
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
            deadman_ticks: 3,
        }
    }
}

impl SafetyConfig {
    pub(crate) fn check(&self, c: &mut Checker, caps: &DeviceCaps, rate_hz: u32) {
        let cap_name = format!("{} device cap", caps.kind);
        c.positive("safety.pw_max_us", self.pw_max_us, " us");
        c.at_most(
            "safety.pw_max_us",
            self.pw_max_us,
            f64::from(caps.pw_max_us),
            " us",
            &cap_name,
        );
        c.positive("safety.current_max_ma", self.current_max_ma, " mA");
        c.at_most(
            "safety.current_max_ma",
            self.current_max_ma,
            f64::from(caps.current_max_ma),
            " mA",
            &cap_name,
        );
        c.positive("safety.charge_max_uc", self.charge_max_uc, " uC");
        c.at_most(
            "safety.charge_max_uc",
            self.charge_max_uc,
            HARD_CHARGE_MAX_UC,
            " uC",
            "fesd hard cap",
        );
        c.positive("safety.pw_slew_us_per_s", self.pw_slew_us_per_s, " us/s");
        c.at_most(
            "safety.pw_slew_us_per_s",
            self.pw_slew_us_per_s,
            HARD_PW_SLEW_MAX_US_PER_S,
            " us/s",
            "fesd hard cap",
        );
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
        c.positive("safety.max_burst_s", self.max_burst_s, " s");
        c.at_most(
            "safety.max_burst_s",
            self.max_burst_s,
            HARD_MAX_BURST_S,
            " s",
            "fesd hard cap",
        );
        c.range(
            "safety.deadman_ticks",
            f64::from(self.deadman_ticks),
            1.0,
            100.0,
            "",
        );
    }
}
