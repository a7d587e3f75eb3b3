//! Muscle fatigue (models.md §9.1–9.2): the Riener fitness ODE driven by the (delayed)
//! activation and weighted by the stimulation frequency, or a simple exponential loss with the
//! accumulated stimulation time.
//!
//! Owns only the laws (rates and gains); the fitness and stimulation-time states live in the
//! plants' state vectors so RK4 integrates them with everything else. Units: s, Hz; fitness and
//! gain are dimensionless in [0, 1].

use crate::config::{FatigueModel, FatigueParams, Switchable};

/// Highest frequency λ(f) is defined for [Hz]: above it a·λ could exceed 1 (models.md §9.1).
const LAMBDA_F_MAX_HZ: f64 = 100.0;

/// The fatigue law in force.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Fatigue {
    /// No fatigue: fitness stays 1.
    Off,
    /// Riener fitness model: `fit' = (fit_min − fit)·a·λ/T_fat + (1 − fit)(1 − a·λ)/T_rec`.
    Riener {
        /// Lowest fitness.
        fit_min: f64,
        /// Fatigue time constant [s].
        t_fat_s: f64,
        /// Recovery time constant [s].
        t_rec_s: f64,
        /// Frequency weighting β.
        beta: f64,
    },
    /// `gain = g_min + (1 − g_min)·exp(−t_stim/τ_f)`, t_stim the accumulated stimulation time.
    Exponential {
        /// Lowest gain.
        g_min: f64,
        /// Time constant [s].
        tau_f_s: f64,
    },
}

impl Fatigue {
    /// The law configured by `leg.fatigue`.
    #[must_use]
    pub fn from_config(cfg: &Switchable<FatigueParams>) -> Self {
        match cfg.params() {
            None => Fatigue::Off,
            Some(p) => match p.model {
                FatigueModel::Riener => Fatigue::Riener {
                    fit_min: p.fit_min,
                    t_fat_s: p.t_fat_s,
                    t_rec_s: p.t_rec_s,
                    beta: p.beta,
                },
                FatigueModel::Exponential => Fatigue::Exponential {
                    g_min: p.g_min,
                    tau_f_s: p.tau_f_s,
                },
            },
        }
    }

    /// λ(f) = 1 − β + β·(f/100)², f clamped to [0, 100] Hz (1 when the law has no λ).
    #[must_use]
    pub fn lambda(&self, frequency_hz: f64) -> f64 {
        match *self {
            Fatigue::Riener { beta, .. } => {
                let f = frequency_hz.clamp(0.0, LAMBDA_F_MAX_HZ) / LAMBDA_F_MAX_HZ;
                1.0 - beta + beta * f * f
            }
            _ => 1.0,
        }
    }

    /// d(fit)/dt for fitness `fit` under activation `a` (clamped to [0, 1]) and weighting λ.
    #[inline]
    #[must_use]
    pub fn fitness_rate(&self, fit: f64, a: f64, lambda: f64) -> f64 {
        match *self {
            Fatigue::Riener {
                fit_min,
                t_fat_s,
                t_rec_s,
                ..
            } => {
                let al = a.clamp(0.0, 1.0) * lambda;
                (fit_min - fit) * al / t_fat_s + (1.0 - fit) * (1.0 - al) / t_rec_s
            }
            _ => 0.0,
        }
    }

    /// d(t_stim)/dt: 1 while pulses reach the muscle under the exponential law, else 0.
    #[inline]
    #[must_use]
    pub fn stim_time_rate(&self, stimulating: bool) -> f64 {
        match self {
            Fatigue::Exponential { .. } if stimulating => 1.0,
            _ => 0.0,
        }
    }

    /// The moment gain of the exponential law after `t_stim_s` of stimulation (1 otherwise).
    #[inline]
    #[must_use]
    pub fn gain(&self, t_stim_s: f64) -> f64 {
        match *self {
            Fatigue::Exponential { g_min, tau_f_s } => {
                g_min + (1.0 - g_min) * (-t_stim_s / tau_f_s).exp()
            }
            _ => 1.0,
        }
    }

    /// The force factor of a fitness state: clamped to [0, 1] against rounding.
    #[inline]
    #[must_use]
    pub fn fitness_factor(fit: f64) -> f64 {
        fit.clamp(0.0, 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn default_riener() -> Fatigue {
        Fatigue::from_config(&Switchable::Flag(true))
    }

    #[test]
    fn lambda_at_20_hz_is_0_424_and_saturates_at_100_hz() {
        let f = default_riener();
        assert!((f.lambda(20.0) - 0.424).abs() < 1e-12);
        assert_eq!(f.lambda(150.0), 1.0);
        assert_eq!(f.lambda(100.0), 1.0);
    }

    #[test]
    fn fitness_falls_towards_fit_min_under_full_activation_and_recovers_at_rest() {
        let f = default_riener();
        // At fit = 1 with a·λ = 1 the rate is (0.2 − 1)/5.
        assert!((f.fitness_rate(1.0, 1.0, 1.0) - (-0.16)).abs() < 1e-12);
        // At rest the fitness recovers with T_rec = 40 s.
        assert!((f.fitness_rate(0.6, 0.0, 0.424) - 0.01).abs() < 1e-12);
        // fit_min is a fixed point under full activation.
        assert_eq!(f.fitness_rate(0.2, 1.0, 1.0), 0.0);
    }

    #[test]
    fn exponential_gain_starts_at_one_and_tends_to_g_min() {
        let f = Fatigue::from_config(&Switchable::Params(FatigueParams {
            model: FatigueModel::Exponential,
            ..FatigueParams::default()
        }));
        assert_eq!(f.gain(0.0), 1.0);
        assert!((f.gain(45.0) - (0.4 + 0.6 / std::f64::consts::E)).abs() < 1e-12);
        assert_eq!(f.stim_time_rate(true), 1.0);
        assert_eq!(f.stim_time_rate(false), 0.0);
        assert_eq!(f.fitness_rate(1.0, 1.0, 1.0), 0.0);
    }

    #[test]
    fn no_fatigue_changes_nothing() {
        let f = Fatigue::from_config(&Switchable::Flag(false));
        assert_eq!(f, Fatigue::Off);
        assert_eq!(f.fitness_rate(1.0, 1.0, 1.0), 0.0);
        assert_eq!(f.gain(100.0), 1.0);
    }
}
