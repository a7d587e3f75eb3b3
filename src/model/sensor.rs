//! The simulated goniometer chain (models.md §10, devices.md §4.6–4.7): true angle → gain
//! error, bias, Gaussian noise and stimulation artefact → K800-style volts → ADC counts
//! (rounded and clamped, so the rails appear at the ends of the range) → the volts a DAQ
//! driver would report. Fault injection: dropouts (a lost sample) and a stuck sensor (the
//! reading freezes from `stuck_after_s` on).
//!
//! Randomness comes from the sensor stream of the leg's one generator ([`super::rng`]); the
//! draw order per sample (dropout, then noise) is part of the recording format. Owns no plant
//! state; allocates nothing per reading. Angles in degrees, voltages in volts.

use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use super::LegPlan;
use super::rng::{STREAM_SENSOR, leg_rng, uniform01};

/// One simulated ADC reading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorReading {
    /// ADC counts.
    pub counts: u32,
    /// Volts reconstructed from the counts (what a DAQ driver reports).
    pub volts: f64,
    /// The sample was lost (dropout): the adapter delivers nothing this time.
    pub lost: bool,
    /// The sensor is frozen (`leg.sensor.stuck_after_s`): this is a repeat of an earlier
    /// reading, which an adapter recognises by its unchanged device time (a stale sample).
    pub stuck: bool,
}

/// Simulated K800-style amplifier and ADC.
pub struct SimSensor {
    rng: ChaCha8Rng,
    noise_deg: f64,
    bias_deg: f64,
    gain_error: f64,
    gain_deg_per_v: f64,
    offset_deg: f64,
    full_scale: f64,
    vref_v: f64,
    dropout_prob: f64,
    stuck_after_s: Option<f64>,
    artefact_deg: f64,
    stuck: Option<SensorReading>,
}

impl SimSensor {
    /// The sensor of `plan` (`[leg]`, `[leg.sensor]`, `goniometer.calibration`).
    #[must_use]
    pub fn new(plan: &LegPlan) -> Self {
        let s = &plan.leg.sensor;
        Self {
            rng: leg_rng(plan.leg.seed, STREAM_SENSOR),
            noise_deg: plan.leg.noise_deg,
            bias_deg: s.bias_deg,
            gain_error: s.gain_error,
            gain_deg_per_v: plan.calibration.gain_deg_per_v,
            offset_deg: plan.calibration.offset_deg,
            full_scale: f64::from((1u32 << s.adc_bits.min(31)) - 1),
            vref_v: s.vref_v,
            dropout_prob: s.dropout_prob,
            stuck_after_s: s.stuck_after_s,
            artefact_deg: s.artefact_deg,
            stuck: None,
        }
    }

    /// Read the sensor for a true angle at time `t_s`; `on_pulse` says the sample coincides
    /// with a stimulation pulse (it then carries the `artefact_deg` spike).
    pub fn read(&mut self, true_deg: f64, t_s: f64, on_pulse: bool) -> SensorReading {
        if self.dropout_prob > 0.0 && uniform01(&mut self.rng) < self.dropout_prob {
            return SensorReading {
                counts: 0,
                volts: f64::NAN,
                lost: true,
                stuck: false,
            };
        }
        if let Some(r) = self.stuck {
            return SensorReading { stuck: true, ..r };
        }
        let noise: f64 = if self.noise_deg > 0.0 {
            StandardNormal.sample(&mut self.rng)
        } else {
            0.0
        };
        let artefact = if on_pulse { self.artefact_deg } else { 0.0 };
        let meas =
            (1.0 + self.gain_error) * true_deg + self.bias_deg + self.noise_deg * noise + artefact;
        let volts = (meas - self.offset_deg) / self.gain_deg_per_v;
        let counts = (volts / self.vref_v * self.full_scale)
            .round()
            .clamp(0.0, self.full_scale) as u32;
        let reading = SensorReading {
            counts,
            volts: f64::from(counts) * self.vref_v / self.full_scale,
            lost: false,
            stuck: false,
        };
        if let Some(t_stuck) = self.stuck_after_s
            && t_s >= t_stuck
        {
            self.stuck = Some(reading);
        }
        reading
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sensor(extra: &str) -> SimSensor {
        let cfg = crate::config::Config::from_text(
            &format!("[subject]\nid = \"s\"\n[leg]\n{extra}"),
            "s.toml",
            std::path::Path::new("."),
            &[],
        )
        .expect("valid");
        SimSensor::new(&LegPlan::of_config(&cfg))
    }

    fn degrees(r: &SensorReading) -> f64 {
        // The demo calibration: θ = 60·V − 60.
        60.0 * r.volts - 60.0
    }

    #[test]
    fn angle_becomes_quantised_counts_through_the_k800_scale() {
        let mut s = sensor("noise_deg = 0.0\n");
        let r = s.read(30.0, 0.0, false);
        // 1.5 V of 4.096 V on 12 bits.
        assert_eq!(r.counts, 1500);
        assert!(
            (degrees(&r) - 30.0).abs() < 0.06 / 2.0 + 1e-9,
            "half an LSB"
        );
        assert!(!r.lost);
    }

    #[test]
    fn out_of_range_angles_clamp_to_the_rails() {
        let mut s = sensor("noise_deg = 0.0\n");
        let high = s.read(200.0, 0.0, false);
        assert_eq!(high.counts, 4095);
        assert!(high.volts >= 3.95);
        let low = s.read(-70.0, 0.0, false);
        assert_eq!(low.counts, 0);
        assert_eq!(low.volts, 0.0);
        assert_eq!(
            s.read(f64::NAN, 0.0, false).counts,
            0,
            "NaN reads as the low rail"
        );
    }

    #[test]
    fn bias_gain_error_and_artefact_shift_the_reading() {
        let mut s = sensor(
            "noise_deg = 0.0\n[leg.sensor]\nbias_deg = 2.0\ngain_error = 0.1\nartefact_deg = 5.0\n",
        );
        let r = s.read(40.0, 0.0, false);
        assert!((degrees(&r) - 46.0).abs() < 0.04, "{}", degrees(&r));
        let spike = s.read(40.0, 0.0, true);
        assert!((degrees(&spike) - 51.0).abs() < 0.04);
    }

    #[test]
    fn noise_has_the_configured_spread_and_a_pinned_sequence() {
        let mut s = sensor("noise_deg = 0.2\n[leg.sensor]\nadc_bits = 24\n");
        let first = s.read(30.0, 0.0, false);
        // Pinned: seed 1, sensor stream, StandardNormal of rand_distr 0.6.0 (models.md §10).
        assert_eq!(first.counts, PINNED_FIRST_COUNTS);
        let n = 20_000;
        let xs: Vec<f64> = (0..n).map(|_| degrees(&s.read(30.0, 0.0, false))).collect();
        let mean = xs.iter().sum::<f64>() / f64::from(n);
        let sd = (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / f64::from(n - 1)).sqrt();
        assert!((mean - 30.0).abs() < 0.01, "{mean}");
        assert!((sd - 0.2).abs() < 0.01, "{sd}");
    }

    /// First 24-bit reading of 30° with σ = 0.2° and seed 1.
    const PINNED_FIRST_COUNTS: u32 = 6_140_793;

    #[test]
    fn dropouts_lose_samples_and_a_stuck_sensor_freezes() {
        let mut s = sensor("[leg.sensor]\ndropout_prob = 1.0\n");
        assert!(s.read(30.0, 0.0, false).lost);
        let mut s = sensor("noise_deg = 0.0\n[leg.sensor]\nstuck_after_s = 1.0\n");
        assert_eq!(s.read(30.0, 0.5, false).counts, 1500);
        let frozen = s.read(31.0, 1.0, false);
        assert!(
            !frozen.stuck,
            "the reading at the freeze is still a fresh one"
        );
        let later = s.read(80.0, 2.0, false);
        assert_eq!((later.counts, later.volts), (frozen.counts, frozen.volts));
        assert!(
            later.stuck,
            "repeats are marked, so the adapter reports them stale"
        );
        let mut s = sensor("[leg.sensor]\ndropout_prob = 0.25\n");
        let lost = (0..4000).filter(|_| s.read(30.0, 0.0, false).lost).count();
        assert!((900..1100).contains(&lost), "{lost}");
    }
}
