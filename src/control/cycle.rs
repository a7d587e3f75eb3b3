//! Maximum flexion / maximum extension detector (models.md §6.1).
//!
//! Works on the filtered knee angle. Peak-hold with hysteresis and a minimum half-period,
//! so that sensor noise and small wobbles do not create turning points:
//!
//! * FLEXING: track the running maximum; when the angle falls `hysteresis_deg` below it and
//!   at least `min_half_period_s` passed since the last turning point, a maximum flexion is
//!   confirmed ([`CycleEvent::MaxFlexion`]) and the detector starts EXTENDING.
//! * EXTENDING: track the running minimum; when the angle rises `hysteresis_deg` above it
//!   (and the half-period guard holds, and the caller allows it — c2c confirms only after
//!   its burst ended), a maximum extension is confirmed ([`CycleEvent::MaxExtension`]).
//!
//! Remember the angle convention: maximum flexion = largest angle, maximum extension =
//! smallest angle. The detector allocates nothing and ignores NaN samples.

/// Detector guards.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DetectorConfig {
    /// Hysteresis [deg] a turning point must be left by before it is confirmed.
    pub hysteresis_deg: f64,
    /// Minimum time between two confirmed turning points [s].
    pub min_half_period_s: f64,
}

impl Default for DetectorConfig {
    fn default() -> Self {
        // models.md §6.4 defaults.
        Self {
            hysteresis_deg: 2.0,
            min_half_period_s: 0.2,
        }
    }
}

/// A confirmed turning point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CycleEvent {
    /// A maximum flexion (peak angle) at `t_s` with `angle_deg`.
    MaxFlexion {
        /// Peak angle [deg].
        angle_deg: f64,
        /// Time of the peak [s].
        t_s: f64,
    },
    /// A maximum extension (trough angle) at `t_s` with `angle_deg`.
    MaxExtension {
        /// Trough angle [deg].
        angle_deg: f64,
        /// Time of the trough [s].
        t_s: f64,
    },
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Stage {
    Flexing,
    Extending,
}

/// Peak-hold turning-point detector with hysteresis and a minimum half-period.
#[derive(Debug, Clone)]
pub struct CycleDetector {
    cfg: DetectorConfig,
    stage: Stage,
    extreme_deg: f64,
    extreme_t_s: f64,
    last_event_t_s: f64,
}

impl CycleDetector {
    /// A detector that starts in the flexion stage (the leg falls or hangs first).
    #[must_use]
    pub fn new(cfg: DetectorConfig) -> Self {
        Self {
            cfg,
            stage: Stage::Flexing,
            extreme_deg: f64::NAN,
            extreme_t_s: 0.0,
            last_event_t_s: f64::NEG_INFINITY,
        }
    }

    /// Forget all history and start in the flexion stage at `t_s`.
    pub fn reset(&mut self, t_s: f64) {
        *self = Self::new(self.cfg);
        self.last_event_t_s = t_s - self.cfg.min_half_period_s;
    }

    /// Force the detector into the extension stage, as if a maximum flexion had just been
    /// confirmed at (`angle_deg`, `t_s`) — used for the c2c start burst (TRIGGER 0).
    pub fn force_extending(&mut self, angle_deg: f64, t_s: f64) {
        self.stage = Stage::Extending;
        self.extreme_deg = angle_deg;
        self.extreme_t_s = t_s;
        self.last_event_t_s = t_s;
    }

    /// True while tracking a minimum (between a max flexion and the next max extension).
    #[must_use]
    pub fn is_extending(&self) -> bool {
        self.stage == Stage::Extending
    }

    /// Time of the last confirmed turning point [s].
    #[must_use]
    pub fn last_event_t_s(&self) -> f64 {
        self.last_event_t_s
    }

    /// Feed one filtered sample. `allow_extension` gates the confirmation of a maximum
    /// extension (c2c passes `false` while its burst is still on).
    pub fn update(
        &mut self,
        angle_deg: f64,
        t_s: f64,
        allow_extension: bool,
    ) -> Option<CycleEvent> {
        if !angle_deg.is_finite() {
            return None;
        }
        if !self.extreme_deg.is_finite() {
            self.extreme_deg = angle_deg;
            self.extreme_t_s = t_s;
            return None;
        }
        let guard_ok = t_s - self.last_event_t_s >= self.cfg.min_half_period_s;
        match self.stage {
            Stage::Flexing => {
                if angle_deg > self.extreme_deg {
                    self.extreme_deg = angle_deg;
                    self.extreme_t_s = t_s;
                } else if angle_deg < self.extreme_deg - self.cfg.hysteresis_deg && guard_ok {
                    let ev = CycleEvent::MaxFlexion {
                        angle_deg: self.extreme_deg,
                        t_s: self.extreme_t_s,
                    };
                    self.stage = Stage::Extending;
                    self.last_event_t_s = t_s;
                    self.extreme_deg = angle_deg;
                    self.extreme_t_s = t_s;
                    return Some(ev);
                }
            }
            Stage::Extending => {
                if angle_deg < self.extreme_deg {
                    self.extreme_deg = angle_deg;
                    self.extreme_t_s = t_s;
                } else if angle_deg > self.extreme_deg + self.cfg.hysteresis_deg
                    && guard_ok
                    && allow_extension
                {
                    let ev = CycleEvent::MaxExtension {
                        angle_deg: self.extreme_deg,
                        t_s: self.extreme_t_s,
                    };
                    self.stage = Stage::Flexing;
                    self.last_event_t_s = t_s;
                    self.extreme_deg = angle_deg;
                    self.extreme_t_s = t_s;
                    return Some(ev);
                }
            }
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(
        detector: &mut CycleDetector,
        f: impl Fn(f64) -> f64,
        t_end_s: f64,
        dt_s: f64,
    ) -> Vec<CycleEvent> {
        let mut events = Vec::new();
        let mut t = 0.0;
        while t <= t_end_s {
            if let Some(ev) = detector.update(f(t), t, true) {
                events.push(ev);
            }
            t += dt_s;
        }
        events
    }

    #[test]
    fn detects_turning_points_of_a_sine_within_hysteresis_lag() {
        let mut d = CycleDetector::new(DetectorConfig::default());
        // 1 s period, 20 deg amplitude around 70 deg; starts rising (flexing).
        let events = run(
            &mut d,
            |t| 70.0 + 20.0 * (2.0 * std::f64::consts::PI * t).sin(),
            3.0,
            0.01,
        );
        let flexions: Vec<_> = events
            .iter()
            .filter_map(|e| match e {
                CycleEvent::MaxFlexion { angle_deg, t_s } => Some((*angle_deg, *t_s)),
                _ => None,
            })
            .collect();
        let extensions: Vec<_> = events
            .iter()
            .filter_map(|e| match e {
                CycleEvent::MaxExtension { angle_deg, t_s } => Some((*angle_deg, *t_s)),
                _ => None,
            })
            .collect();
        assert_eq!(flexions.len(), 3, "{events:?}");
        assert_eq!(extensions.len(), 3, "{events:?}");
        for (a, t) in flexions {
            assert!((a - 90.0).abs() < 0.1, "peak {a}");
            let r = (t - 0.25).rem_euclid(1.0);
            assert!(r.min(1.0 - r) < 0.011, "peak time {t}");
        }
        for (a, _) in extensions {
            assert!((a - 50.0).abs() < 0.1, "trough {a}");
        }
    }

    #[test]
    fn noise_below_hysteresis_creates_no_events() {
        let mut d = CycleDetector::new(DetectorConfig::default());
        let events = run(&mut d, |t| 90.0 + 0.9 * (37.0 * t).sin(), 10.0, 0.01);
        assert!(events.is_empty(), "{events:?}");
    }

    #[test]
    fn min_half_period_rejects_fast_wobble() {
        let mut d = CycleDetector::new(DetectorConfig {
            hysteresis_deg: 1.0,
            min_half_period_s: 0.2,
        });
        // 10 Hz wobble of 5 deg: half period 0.05 s, far below the guard.
        let events = run(
            &mut d,
            |t| 60.0 + 5.0 * (2.0 * std::f64::consts::PI * 10.0 * t).sin(),
            2.0,
            0.001,
        );
        // Events can only be 0.2 s apart at least.
        assert!(events.len() <= 11, "{}", events.len());
    }

    #[test]
    fn extension_is_not_confirmed_while_gated() {
        let mut d = CycleDetector::new(DetectorConfig::default());
        d.force_extending(90.0, 0.0);
        assert!(d.update(50.0, 0.5, true).is_none());
        assert!(d.update(60.0, 1.0, false).is_none(), "gated");
        assert!(
            matches!(d.update(60.0, 1.01, true), Some(CycleEvent::MaxExtension { angle_deg, .. }) if angle_deg == 50.0)
        );
    }

    #[test]
    fn nan_samples_are_ignored() {
        let mut d = CycleDetector::new(DetectorConfig::default());
        assert!(d.update(f64::NAN, 0.0, true).is_none());
        assert!(d.update(80.0, 0.1, true).is_none());
        assert!(d.update(f64::NAN, 0.2, true).is_none());
        assert!(d.update(90.0, 0.3, true).is_none());
        assert!(matches!(
            d.update(85.0, 0.6, true),
            Some(CycleEvent::MaxFlexion { .. })
        ));
    }
}
