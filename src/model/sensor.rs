//! The simulated goniometer chain (models.md §10): angle → volts → ADC counts, with noise,
//! bias, gain error, dropouts, a stuck sensor and stimulation artefacts, all from the leg's
//! one seeded PRNG.

use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{Rng, SeedableRng};
use rand_distr::{Distribution, StandardNormal};

use crate::config::Config;

/// One simulated ADC reading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorReading {
    /// ADC counts.
    pub counts: u32,
    /// Volts reconstructed from the counts (what a DAQ driver reports).
    pub volts: f64,
    /// The sample was lost (dropout): the adapter delivers nothing this time.
    pub lost: bool,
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
    stuck: Option<SensorReading>,
}

impl SimSensor {
    /// The sensor of `cfg` (`[leg]`, `[leg.sensor]`, `goniometer.calibration`).
    #[must_use]
    pub fn new(cfg: &Config) -> Self {
        let s = &cfg.leg.sensor;
        Self {
            rng: ChaCha8Rng::seed_from_u64(cfg.leg.seed),
            noise_deg: cfg.leg.noise_deg,
            bias_deg: s.bias_deg,
            gain_error: s.gain_error,
            gain_deg_per_v: cfg.goniometer.calibration.gain_deg_per_v,
            offset_deg: cfg.goniometer.calibration.offset_deg,
            full_scale: f64::from((1u32 << s.adc_bits.min(31)) - 1),
            vref_v: s.vref_v,
            dropout_prob: s.dropout_prob,
            stuck_after_s: s.stuck_after_s,
            stuck: None,
        }
    }

    /// Read the sensor for a true angle at time `t_s`.
    pub fn read(&mut self, true_deg: f64, t_s: f64, _stimulating: bool) -> SensorReading {
        if self.dropout_prob > 0.0 {
            let u = (self.rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
            if u < self.dropout_prob {
                return SensorReading {
                    counts: 0,
                    volts: f64::NAN,
                    lost: true,
                };
            }
        }
        if let Some(r) = self.stuck {
            return r;
        }
        let noise: f64 = if self.noise_deg > 0.0 {
            StandardNormal.sample(&mut self.rng)
        } else {
            0.0
        };
        let meas = (1.0 + self.gain_error) * true_deg + self.bias_deg + self.noise_deg * noise;
        let volts = (meas - self.offset_deg) / self.gain_deg_per_v;
        let counts = (volts / self.vref_v * self.full_scale)
            .round()
            .clamp(0.0, self.full_scale) as u32;
        let reading = SensorReading {
            counts,
            volts: f64::from(counts) * self.vref_v / self.full_scale,
            lost: false,
        };
        if let Some(t_stuck) = self.stuck_after_s
            && t_s >= t_stuck
        {
            self.stuck = Some(reading);
        }
        reading
    }
}
