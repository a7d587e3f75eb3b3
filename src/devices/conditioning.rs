//! Signal conditioning of the knee angle, shared by every goniometer adapter (devices.md
//! §4.7–4.8, models.md §5).
//!
//! Per sample: rail check on the voltage (a rail is a sensor fault, never an angle), linear
//! calibration θ = gain·V + offset, plausibility (−10…130°), rate-spike rejection over the
//! time since the last valid sample (three in a row are a fault), then a 2nd-order Butterworth
//! low-pass (bilinear transform with prewarp, designed once at start-up). Velocity is the
//! backward difference of the filtered angle over the measured sample interval, low-passed by a
//! second Butterworth at the same cut-off.
//! After more than [`REINIT_AFTER_MISSING`] missing sample periods, or after a fault, the filters
//! restart at steady state on the next valid sample — the filter never integrates across a gap.
//!
//! No allocation, no lock; deterministic for a given sample sequence.

use super::{RawSample, SampleStatus};
use crate::config::GoniometerConfig;
use crate::config::safety::{PLAUSIBLE_ANGLE_MAX_DEG, PLAUSIBLE_ANGLE_MIN_DEG};

/// Consecutive rate spikes that make a sensor fault (devices.md §4.7).
pub const SPIKES_FOR_FAULT: u32 = 3;
/// Missing sample periods after which the filters restart (devices.md §4.8).
pub const REINIT_AFTER_MISSING: u64 = 5;

/// A 2nd-order Butterworth low-pass in direct form I, f64 state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Butterworth2 {
    b0: f64,
    b1: f64,
    b2: f64,
    a1: f64,
    a2: f64,
    x1: f64,
    x2: f64,
    y1: f64,
    y2: f64,
}

impl Butterworth2 {
    /// Design for cut-off `fc_hz` at sample rate `fs_hz` (bilinear transform, prewarped).
    #[must_use]
    pub fn new(fc_hz: f64, fs_hz: f64) -> Self {
        let k = (std::f64::consts::PI * fc_hz / fs_hz).tan();
        let sqrt2 = std::f64::consts::SQRT_2;
        let norm = 1.0 / (1.0 + sqrt2 * k + k * k);
        let b0 = k * k * norm;
        Self {
            b0,
            b1: 2.0 * b0,
            b2: b0,
            a1: 2.0 * (k * k - 1.0) * norm,
            a2: (1.0 - sqrt2 * k + k * k) * norm,
            x1: 0.0,
            x2: 0.0,
            y1: 0.0,
            y2: 0.0,
        }
    }

    /// Set the state to the steady state of a constant input `x`.
    pub fn reset_to(&mut self, x: f64) {
        self.x1 = x;
        self.x2 = x;
        self.y1 = x;
        self.y2 = x;
    }

    /// Filter one sample.
    pub fn step(&mut self, x: f64) -> f64 {
        let y = self.b0 * x + self.b1 * self.x1 + self.b2 * self.x2
            - self.a1 * self.y1
            - self.a2 * self.y2;
        self.x2 = self.x1;
        self.x1 = x;
        self.y2 = self.y1;
        self.y1 = y;
        y
    }
}

/// What the conditioning made of one sample ([`RawSample::verdict`], recorded beside the
/// adapter's own status so that a replay can tell the step's input from its judgement).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[repr(u8)]
pub enum SampleVerdict {
    /// Not judged yet (as an adapter delivers it).
    #[default]
    NotJudged = 0,
    /// Accepted: calibrated, plausible and filtered.
    Accepted = 1,
    /// Refused because the adapter already marked it bad (stale, parse error, rail, ...).
    Refused = 2,
    /// At or beyond a voltage rail (a sensor fault, never an angle).
    Rail = 3,
    /// Calibrated angle outside the plausible range.
    Implausible = 4,
    /// A rate spike: further from the last valid angle than `max_rate_dps` allows.
    Spike = 5,
}

impl SampleVerdict {
    /// Every verdict with its recorded name, in code order.
    pub const ALL: [(SampleVerdict, &'static str); 6] = [
        (SampleVerdict::NotJudged, "not_judged"),
        (SampleVerdict::Accepted, "accepted"),
        (SampleVerdict::Refused, "refused"),
        (SampleVerdict::Rail, "rail"),
        (SampleVerdict::Implausible, "implausible"),
        (SampleVerdict::Spike, "spike"),
    ];

    /// The verdict recorded as `code` (unknown codes read as not judged).
    #[must_use]
    pub fn from_code(code: u8) -> Self {
        Self::ALL
            .iter()
            .find(|(v, _)| *v as u8 == code)
            .map_or(SampleVerdict::NotJudged, |(v, _)| *v)
    }
}

/// Why the sensor is considered faulty this tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum SensorFaultKind {
    /// Voltage at or beyond a rail.
    Rail = 1,
    /// Angle outside the plausible range.
    Implausible = 2,
    /// Three rate spikes in a row.
    Spikes = 3,
}

/// The conditioned knee state of one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Conditioned {
    /// Filtered knee angle [deg]; NaN before the first valid sample.
    pub angle_deg: f64,
    /// Knee velocity [deg/s]; 0 before two valid samples.
    pub velocity_dps: f64,
    /// Newest accepted calibrated angle, unfiltered [deg]; NaN when none.
    pub raw_angle_deg: f64,
    /// Newest raw adapter value of this tick (NaN when no sample arrived).
    pub raw_value: f64,
    /// Age of the newest valid sample [ns]; `u64::MAX` when there never was one.
    pub sample_age_ns: u64,
    /// A sensor fault seen this tick.
    pub fault: Option<SensorFaultKind>,
    /// Samples accepted this tick.
    pub accepted: u32,
    /// Samples rejected this tick.
    pub rejected: u32,
}

/// Calibration, checks and filters of the knee angle.
#[derive(Debug, Clone)]
pub struct KneeSensor {
    gain_deg_per_v: f64,
    offset_deg: f64,
    rail_low_v: f64,
    rail_high_v: f64,
    max_rate_dps: f64,
    nominal_dt_ns: u64,
    angle_lp: Butterworth2,
    vel_lp: Butterworth2,
    filtered_deg: f64,
    velocity_dps: f64,
    last_raw_deg: f64,
    last_valid_t_ns: Option<u64>,
    last_dev_us: Option<u32>,
    spike_run: u32,
    needs_reinit: bool,
}

impl KneeSensor {
    /// Conditioning for `cfg` with samples arriving at `sample_rate_hz`.
    #[must_use]
    pub fn new(cfg: &GoniometerConfig, sample_rate_hz: f64) -> Self {
        let fs = sample_rate_hz.max(1.0);
        Self {
            gain_deg_per_v: cfg.calibration.gain_deg_per_v,
            offset_deg: cfg.calibration.offset_deg,
            rail_low_v: cfg.rail_low_v,
            rail_high_v: cfg.rail_high_v,
            max_rate_dps: cfg.max_rate_dps,
            nominal_dt_ns: (1e9 / fs) as u64,
            angle_lp: Butterworth2::new(cfg.filter_hz, fs),
            vel_lp: Butterworth2::new(cfg.filter_hz, fs),
            filtered_deg: f64::NAN,
            velocity_dps: 0.0,
            last_raw_deg: f64::NAN,
            last_valid_t_ns: None,
            last_dev_us: None,
            spike_run: 0,
            needs_reinit: true,
        }
    }

    /// Calibrate a voltage to a knee angle [deg].
    #[must_use]
    pub fn angle_of_volts(&self, volts: f64) -> f64 {
        self.gain_deg_per_v * volts + self.offset_deg
    }

    /// Condition this tick's samples at host time `now_ns`, writing each sample's
    /// [`RawSample::verdict`] (the adapter's status is left as delivered).
    pub fn update(&mut self, now_ns: u64, samples: &mut [RawSample]) -> Conditioned {
        let mut fault = None;
        let mut accepted = 0;
        let mut rejected = 0;
        let mut raw_value = f64::NAN;
        for s in samples.iter_mut() {
            raw_value = s.raw;
            if !matches!(s.status, SampleStatus::Ok | SampleStatus::Gap) {
                s.verdict = SampleVerdict::Refused;
                rejected += 1;
                continue;
            }
            if !s.volts.is_finite() || s.volts <= self.rail_low_v || s.volts >= self.rail_high_v {
                s.verdict = SampleVerdict::Rail;
                fault = Some(SensorFaultKind::Rail);
                self.needs_reinit = true;
                rejected += 1;
                continue;
            }
            let angle = self.angle_of_volts(s.volts);
            if !(PLAUSIBLE_ANGLE_MIN_DEG..=PLAUSIBLE_ANGLE_MAX_DEG).contains(&angle) {
                s.verdict = SampleVerdict::Implausible;
                fault = Some(SensorFaultKind::Implausible);
                self.needs_reinit = true;
                rejected += 1;
                continue;
            }
            let dt_s = self.sample_dt_s(s);
            if let Some(_prev_t) = self.last_valid_t_ns
                && !self.needs_reinit
                && ((angle - self.last_raw_deg) / self.elapsed_since_valid_s(s)).abs()
                    > self.max_rate_dps
            {
                s.verdict = SampleVerdict::Spike;
                self.spike_run += 1;
                if self.spike_run >= SPIKES_FOR_FAULT {
                    fault = Some(SensorFaultKind::Spikes);
                    self.needs_reinit = true;
                }
                rejected += 1;
                continue;
            }
            self.spike_run = 0;
            if let Some(prev_t) = self.last_valid_t_ns
                && s.t_host_ns.saturating_sub(prev_t) > REINIT_AFTER_MISSING * self.nominal_dt_ns
            {
                self.needs_reinit = true;
            }
            if self.needs_reinit {
                self.angle_lp.reset_to(angle);
                self.vel_lp.reset_to(0.0);
                self.filtered_deg = angle;
                self.velocity_dps = 0.0;
                self.needs_reinit = false;
            } else {
                let y = self.angle_lp.step(angle);
                let v = (y - self.filtered_deg) / dt_s;
                self.filtered_deg = y;
                self.velocity_dps = self.vel_lp.step(v);
            }
            self.last_raw_deg = angle;
            self.last_valid_t_ns = Some(s.t_host_ns);
            self.last_dev_us = (s.t_dev_us != 0).then_some(s.t_dev_us);
            s.verdict = SampleVerdict::Accepted;
            accepted += 1;
        }
        let sample_age_ns = self
            .last_valid_t_ns
            .map_or(u64::MAX, |t| now_ns.saturating_sub(t));
        Conditioned {
            angle_deg: self.filtered_deg,
            velocity_dps: self.velocity_dps,
            raw_angle_deg: self.last_raw_deg,
            raw_value,
            sample_age_ns,
            fault,
            accepted,
            rejected,
        }
    }

    /// Time since the last valid sample [s] by the host clock and, when the adapter stamps its
    /// samples, by the device clock (`None` where there is no previous stamp).
    fn intervals_s(&self, s: &RawSample) -> (Option<f64>, Option<f64>) {
        let host_s = self
            .last_valid_t_ns
            .map(|prev| s.t_host_ns.saturating_sub(prev) as f64 * 1e-9);
        let device_s = match (self.last_dev_us, s.t_dev_us) {
            (Some(prev), now) if now != 0 => Some(f64::from(now.wrapping_sub(prev)) * 1e-6),
            _ => None,
        };
        (host_s, device_s)
    }

    /// The time the knee had to move since the last valid sample, for the rate-spike check.
    ///
    /// Unlike [`Self::sample_dt_s`] this is not capped at a few periods: after a host stall
    /// (a late wake-up, a long read) the knee really has moved for the whole gap, and judging
    /// that movement over a nominal period would call a 300 °/s swing a 3000 °/s spike and
    /// fault a healthy sensor. The device clock is trusted when present, but it may not
    /// claim more time than the host saw (plus one period of stamping jitter), so a device
    /// counter that resets cannot hide a spike. The floor keeps samples stamped together
    /// (one serial read) from dividing by zero.
    fn elapsed_since_valid_s(&self, s: &RawSample) -> f64 {
        let nominal_s = self.nominal_dt_ns as f64 * 1e-9;
        let (host_s, device_s) = self.intervals_s(s);
        let host_s = host_s.unwrap_or(nominal_s);
        let elapsed_s = device_s.map_or(host_s, |d| d.min(host_s + nominal_s));
        elapsed_s.max(0.25 * nominal_s)
    }

    /// Interval to the previous valid sample [s]: device time when the adapter has it, else
    /// host time, bounded to 0.25…4 nominal periods so one late read cannot blow up the
    /// velocity (a longer gap restarts the filters anyway).
    fn sample_dt_s(&self, s: &RawSample) -> f64 {
        let nominal_s = self.nominal_dt_ns as f64 * 1e-9;
        let (host_s, device_s) = self.intervals_s(s);
        device_s
            .or(host_s)
            .unwrap_or(nominal_s)
            .clamp(0.25 * nominal_s, 4.0 * nominal_s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(t_ns: u64, volts: f64) -> RawSample {
        RawSample {
            t_host_ns: t_ns,
            raw: volts * 1000.0,
            volts,
            seq: 0,
            t_dev_us: 0,
            status: SampleStatus::Ok,
            verdict: SampleVerdict::NotJudged,
        }
    }

    fn sensor() -> KneeSensor {
        KneeSensor::new(&GoniometerConfig::default(), 100.0)
    }

    #[test]
    fn butterworth_has_unit_dc_gain_and_minus_3db_at_cutoff() {
        let mut f = Butterworth2::new(10.0, 100.0);
        let mut y = 0.0;
        for _ in 0..500 {
            y = f.step(1.0);
        }
        assert!((y - 1.0).abs() < 1e-12);
        // Amplitude at the cut-off: a 10 Hz sine at 100 Hz sampling.
        let mut f = Butterworth2::new(10.0, 100.0);
        let mut peak: f64 = 0.0;
        for n in 0..2000 {
            let x = (2.0 * std::f64::consts::PI * 10.0 * n as f64 / 100.0).sin();
            let y = f.step(x);
            if n > 1000 {
                peak = peak.max(y.abs());
            }
        }
        assert!(
            (peak - std::f64::consts::FRAC_1_SQRT_2).abs() < 0.01,
            "{peak}"
        );
    }

    #[test]
    fn calibrates_and_tracks_velocity_of_a_ramp() {
        let mut k = sensor();
        // 1.0 V = 0 deg; ramp 30 deg/s = 0.5 V/s.
        let mut out = None;
        for n in 0..200u64 {
            let v = 2.0 + 0.005 * n as f64;
            let mut s = [sample(n * 10_000_000, v)];
            out = Some(k.update(n * 10_000_000, &mut s));
        }
        let c = out.expect("ran");
        assert!((c.velocity_dps - 30.0).abs() < 0.01, "{}", c.velocity_dps);
        assert!((c.raw_angle_deg - (60.0 * (2.0 + 0.005 * 199.0) - 60.0)).abs() < 1e-9);
        assert_eq!(c.sample_age_ns, 0);
    }

    #[test]
    fn rail_is_a_fault_never_an_angle() {
        let mut k = sensor();
        let mut s = [sample(0, 2.0)];
        let c = k.update(0, &mut s);
        assert!(c.fault.is_none());
        let mut s = [sample(10_000_000, 3.99)];
        let c = k.update(10_000_000, &mut s);
        assert_eq!(c.fault, Some(SensorFaultKind::Rail));
        assert_eq!(s[0].verdict, SampleVerdict::Rail);
        assert_eq!(
            s[0].status,
            SampleStatus::Ok,
            "the adapter status is left as delivered"
        );
        assert_eq!(
            c.sample_age_ns, 10_000_000,
            "the rail sample is not a valid sample"
        );
    }

    #[test]
    fn three_spikes_in_a_row_are_a_fault_one_is_not() {
        let mut k = sensor();
        let mut t = 0;
        let mut feed = |k: &mut KneeSensor, v: f64| {
            let mut s = [sample(t, v)];
            let c = k.update(t, &mut s);
            t += 10_000_000;
            c
        };
        feed(&mut k, 2.0);
        let c = feed(&mut k, 3.0); // 60 deg in 10 ms
        assert!(c.fault.is_none() && c.rejected == 1);
        let c = feed(&mut k, 2.0);
        assert!(c.fault.is_none() && c.accepted == 1);
        feed(&mut k, 3.0);
        feed(&mut k, 3.0);
        let c = feed(&mut k, 3.0);
        assert_eq!(c.fault, Some(SensorFaultKind::Spikes));
    }

    #[test]
    fn a_swing_across_a_host_stall_is_judged_over_the_whole_stall_not_one_period() {
        // 2 kHz nominal; the host wakes 20 ms late while the knee swings at 300 deg/s:
        // 6 deg in 20 ms is a plausible swing, although it is 12 000 deg/s per period.
        const PERIOD_NS: u64 = 500_000;
        let mut k = KneeSensor::new(&GoniometerConfig::default(), 2000.0);
        let v0 = 2.0;
        let v1 = v0 + 6.0 / 60.0;
        let mut s = [sample(0, v0)];
        k.update(0, &mut s);
        let t_stall = 40 * PERIOD_NS;
        let mut s = [sample(t_stall, v1)];
        let c = k.update(t_stall, &mut s);
        assert_eq!((c.accepted, c.rejected), (1, 0), "{:?}", s[0].verdict);
        assert!(c.fault.is_none());
        // Jumps of 30 deg, one per period after the stall, are still spikes and fault.
        let mut last = c;
        for n in 1..=3u64 {
            let t = t_stall + n * PERIOD_NS;
            let mut s = [sample(t, v1 + 0.5)];
            last = k.update(t, &mut s);
        }
        assert_eq!(last.fault, Some(SensorFaultKind::Spikes));
    }

    #[test]
    fn a_device_clock_cannot_claim_more_time_than_the_host_saw() {
        // A device counter that jumps (reset, corruption) would excuse any jump if trusted.
        let mut k = sensor();
        let mut s = [RawSample {
            t_dev_us: 1_000,
            ..sample(0, 2.0)
        }];
        k.update(0, &mut s);
        let mut s = [RawSample {
            t_dev_us: 1_001_000,
            ..sample(10_000_000, 2.5)
        }];
        let c = k.update(10_000_000, &mut s);
        assert_eq!(c.rejected, 1, "30 deg in 10 ms of host time is a spike");
    }

    #[test]
    fn no_samples_ages_and_gap_reinitialises() {
        let mut k = sensor();
        let mut s = [sample(0, 2.0)];
        k.update(0, &mut s);
        let c = k.update(70_000_000, &mut []);
        assert_eq!(c.sample_age_ns, 70_000_000);
        let mut s = [sample(80_000_000, 2.5)];
        let c = k.update(80_000_000, &mut s);
        assert_eq!(
            c.angle_deg,
            60.0 * 2.5 - 60.0,
            "restarted at steady state after the gap"
        );
        assert_eq!(c.velocity_dps, 0.0);
    }
}
