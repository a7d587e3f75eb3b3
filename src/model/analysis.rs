//! Analysis helpers on the configured plant and on sampled angle traces (models.md §7.1,
//! §11): the figures of a pendulum (drop) test from any trace (a simulation or a recording),
//! a simulated pendulum test giving θ_rest and T_n, the static PW → steady-angle map, and the
//! reference burst pattern.
//!
//! Not on the rt path: these functions allocate their result vectors freely. Angles in
//! degrees (knee flexion, 0 = full extension), times in seconds from the first sample.

use super::LegPlan;
use super::{AnyPlant, Disturbance, Plant, PlantBuildError, PlantInput};

/// Settling band and oscillation threshold of models.md §11.2 [deg].
pub const BAND_DEG: f64 = 1.0;
/// Normal relaxation index R2 of Bajd & Vodovnik (R2n = R2 / 1.6) `[memory]`.
pub const R2_NORMAL: f64 = 1.6;

/// How a drop trace is analysed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DropOptions {
    /// |θ − θ_rest| within this counts as settled [deg].
    pub settle_band_deg: f64,
    /// A flexion peak further than this from rest counts as an oscillation [deg].
    pub oscillation_band_deg: f64,
    /// A new half-cycle starts when θ crosses this far to the other side of rest [deg]; it
    /// keeps sensor noise from making peaks.
    pub hysteresis_deg: f64,
    /// θ_rest is the mean over this final part of the trace [s].
    pub rest_window_s: f64,
    /// T_n is the mean of this many periods between successive flexion peaks (§7.1: 3).
    pub periods_averaged: usize,
}

impl Default for DropOptions {
    fn default() -> Self {
        Self {
            settle_band_deg: BAND_DEG,
            oscillation_band_deg: BAND_DEG,
            hysteresis_deg: 0.2,
            rest_window_s: 1.0,
            periods_averaged: 3,
        }
    }
}

/// An extremum of the angle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Peak {
    /// Time from release [s] (refined by a parabola through the three samples around it).
    pub t_s: f64,
    /// Angle [deg].
    pub angle_deg: f64,
}

/// The figures of one drop.
#[derive(Debug, Clone, PartialEq)]
pub struct DropFigures {
    /// Release angle θ_0 [deg] (the first sample).
    pub start_deg: f64,
    /// Final rest angle θ_rest [deg].
    pub rest_deg: f64,
    /// Flexion peaks (maxima of θ), in order.
    pub flexion_peaks: Vec<Peak>,
    /// Extension peaks (minima of θ) after the release, in order.
    pub extension_peaks: Vec<Peak>,
    /// Mean damped period between flexion peaks over the first cycles [s].
    pub period_s: Option<f64>,
    /// How many periods the mean covers.
    pub periods_used: usize,
    /// Flexion peaks more than `oscillation_band_deg` from rest.
    pub oscillations: usize,
    /// Time from release after which θ stays within `settle_band_deg` of rest [s].
    pub settling_time_s: Option<f64>,
    /// Relaxation index R2 = (θ_flex1 − θ_0) / (θ_rest − θ_0).
    pub relaxation_index: Option<f64>,
}

impl DropFigures {
    /// R2n = R2 / 1.6.
    #[must_use]
    pub fn relaxation_index_normalised(&self) -> Option<f64> {
        self.relaxation_index.map(|r| r / R2_NORMAL)
    }
}

/// Why a trace could not be analysed.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum AnalysisError {
    /// Time and angle vectors differ in length.
    #[error("the trace has {t} times but {angle} angles")]
    LengthMismatch {
        /// Times.
        t: usize,
        /// Angles.
        angle: usize,
    },
    /// Fewer than three samples, or not a finite, increasing time axis.
    #[error("the trace needs at least three samples with finite angles and increasing times")]
    BadTrace,
    /// The leg is still moving at the end of the trace.
    #[error(
        "the leg has not come to rest: the final {window_s} s span {range_deg:.2} deg; record longer"
    )]
    NotAtRest {
        /// The final window [s].
        window_s: f64,
        /// Its angle range [deg].
        range_deg: f64,
    },
}

fn refine(t: &[f64], y: &[f64], k: usize) -> Peak {
    if k == 0 || k + 1 >= t.len() {
        return Peak {
            t_s: t[k],
            angle_deg: y[k],
        };
    }
    // Vertex of the parabola through (t[k-1], y[k-1]), (t[k], y[k]), (t[k+1], y[k+1]).
    let (t0, t1, t2) = (t[k - 1] - t[k], 0.0, t[k + 1] - t[k]);
    let (y0, y1, y2) = (y[k - 1], y[k], y[k + 1]);
    let d = (t0 - t1) * (t0 - t2) * (t1 - t2);
    let a = (t2 * (y1 - y0) + t1 * (y0 - y2) + t0 * (y2 - y1)) / d;
    let b = (t2 * t2 * (y0 - y1) + t1 * t1 * (y2 - y0) + t0 * t0 * (y1 - y2)) / d;
    if a == 0.0 || !a.is_finite() {
        return Peak {
            t_s: t[k],
            angle_deg: y[k],
        };
    }
    let tv = (-b / (2.0 * a)).clamp(t0, t2);
    let yv = y1 + b * tv + a * tv * tv;
    Peak {
        t_s: t[k] + tv,
        angle_deg: yv,
    }
}

/// The figures of a drop trace that starts at the release (θ̇ ≈ 0) and ends at rest.
pub fn drop_figures(
    t_s: &[f64],
    angle_deg: &[f64],
    opts: &DropOptions,
) -> Result<DropFigures, AnalysisError> {
    if t_s.len() != angle_deg.len() {
        return Err(AnalysisError::LengthMismatch {
            t: t_s.len(),
            angle: angle_deg.len(),
        });
    }
    let n = t_s.len();
    if n < 3
        || angle_deg.iter().any(|a| !a.is_finite())
        || t_s.iter().any(|t| !t.is_finite())
        || t_s.windows(2).any(|w| w[1] <= w[0])
    {
        return Err(AnalysisError::BadTrace);
    }
    let t0 = t_s[0];
    let t: Vec<f64> = t_s.iter().map(|x| x - t0).collect();
    let t_end = t[n - 1];
    let first_rest = t.partition_point(|&x| x < t_end - opts.rest_window_s);
    let tail = &angle_deg[first_rest..];
    let rest_deg = tail.iter().sum::<f64>() / tail.len() as f64;
    let (lo, hi) = tail
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &a| {
            (l.min(a), h.max(a))
        });
    if hi - lo > opts.settle_band_deg {
        return Err(AnalysisError::NotAtRest {
            window_s: opts.rest_window_s,
            range_deg: hi - lo,
        });
    }

    let e: Vec<f64> = angle_deg.iter().map(|a| a - rest_deg).collect();
    let h = opts.hysteresis_deg;
    let mut flexion_peaks = Vec::new();
    let mut extension_peaks = Vec::new();
    let mut sign = if e[0] < 0.0 { -1 } else { 1 };
    let mut ext = 0usize;
    let mut release_half = true;
    let mut push = |sign: i32, k: usize, release_half: bool| {
        if release_half {
            return;
        }
        let p = refine(&t, angle_deg, k);
        if sign > 0 {
            flexion_peaks.push(p);
        } else {
            extension_peaks.push(p);
        }
    };
    for i in 1..n {
        if sign > 0 {
            if e[i] > e[ext] {
                ext = i;
            }
            if e[i] < -h {
                push(sign, ext, release_half);
                release_half = false;
                sign = -1;
                ext = i;
            }
        } else {
            if e[i] < e[ext] {
                ext = i;
            }
            if e[i] > h {
                push(sign, ext, release_half);
                release_half = false;
                sign = 1;
                ext = i;
            }
        }
    }
    // The last half-cycle decays inside the hysteresis band before crossing: its extreme is a
    // peak if it stands out and is not the end of the trace.
    if e[ext].abs() > h && ext + 1 < n {
        push(sign, ext, release_half);
    }

    let periods_used = flexion_peaks
        .len()
        .saturating_sub(1)
        .min(opts.periods_averaged);
    let period_s = (periods_used > 0)
        .then(|| (flexion_peaks[periods_used].t_s - flexion_peaks[0].t_s) / periods_used as f64);
    let oscillations = flexion_peaks
        .iter()
        .filter(|p| p.angle_deg - rest_deg > opts.oscillation_band_deg)
        .count();
    let settling_time_s = match e.iter().rposition(|x| x.abs() > opts.settle_band_deg) {
        None => Some(0.0),
        Some(k) if k + 1 < n => Some(t[k + 1]),
        Some(_) => None,
    };
    let start_deg = angle_deg[0];
    let relaxation_index = flexion_peaks.first().and_then(|p| {
        let plateau = rest_deg - start_deg;
        (plateau.abs() > f64::EPSILON).then(|| (p.angle_deg - start_deg) / plateau)
    });
    Ok(DropFigures {
        start_deg,
        rest_deg,
        flexion_peaks,
        extension_peaks,
        period_s,
        periods_used,
        oscillations,
        settling_time_s,
        relaxation_index,
    })
}

/// A simulated pendulum test (models.md §7.1, §8.3): the configured plant released at rest
/// from `release_deg`, no stimulation and no voluntary pulses (the reflex stays: it is part of
/// the leg), its true angle sampled at `sample_rate_hz`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PendulumTest {
    /// Release angle [deg].
    pub release_deg: f64,
    /// Length of the record [s].
    pub duration_s: f64,
    /// Sampling rate [Hz].
    pub sample_rate_hz: f64,
}

impl Default for PendulumTest {
    /// The drop of models.md §11.2: from 3°, 30 s, sampled at 1 kHz.
    fn default() -> Self {
        Self {
            release_deg: 3.0,
            duration_s: 30.0,
            sample_rate_hz: 1000.0,
        }
    }
}

/// A simulated pendulum test's record and figures.
#[derive(Debug, Clone, PartialEq)]
pub struct PendulumResult {
    /// Sample times [s].
    pub t_s: Vec<f64>,
    /// True knee angle [deg].
    pub angle_deg: Vec<f64>,
    /// The drop figures of the record.
    pub figures: DropFigures,
    /// The plant's exact passive equilibrium [deg].
    pub equilibrium_deg: f64,
}

impl PendulumResult {
    /// θ_rest for the trajectory reference [deg]: the final rest angle of the record.
    #[must_use]
    pub fn rest_deg(&self) -> f64 {
        self.figures.rest_deg
    }

    /// T_n for the trajectory reference [s]: the mean damped period of the first three cycles.
    #[must_use]
    pub fn period_s(&self) -> Option<f64> {
        self.figures.period_s
    }
}

/// Why a simulated test failed.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum PendulumError {
    /// The plant could not be built.
    #[error("{0}")]
    Plant(#[from] PlantBuildError),
    /// The record could not be analysed.
    #[error("{0}")]
    Analysis(#[from] AnalysisError),
    /// Unusable test settings.
    #[error("the pendulum test needs a positive duration and sample rate")]
    BadSettings,
}

/// Run a simulated pendulum test on the plant of `plan`.
pub fn simulate_pendulum_test(
    plan: &LegPlan,
    test: &PendulumTest,
) -> Result<PendulumResult, PendulumError> {
    if !(test.duration_s > 0.0 && test.sample_rate_hz > 0.0 && test.release_deg.is_finite()) {
        return Err(PendulumError::BadSettings);
    }
    let mut plant = AnyPlant::new(plan)?;
    plant.core_mut().set_disturbance(Disturbance::none());
    plant.reset(test.release_deg.to_radians(), 0.0);
    let dt = 1.0 / test.sample_rate_hz;
    let n_samples = (test.duration_s * test.sample_rate_hz).round() as usize + 1;
    let h_max = plan.leg.step_ms * 1e-3;
    let off = PlantInput::default();
    let mut t_s = Vec::with_capacity(n_samples);
    let mut angle_deg = Vec::with_capacity(n_samples);
    for k in 0..n_samples {
        if k > 0 {
            plant.advance(&off, dt, h_max);
        }
        t_s.push(k as f64 * dt);
        angle_deg.push(plant.output().q_rad.to_degrees());
    }
    let figures = drop_figures(&t_s, &angle_deg, &DropOptions::default())?;
    Ok(PendulumResult {
        t_s,
        angle_deg,
        figures,
        equilibrium_deg: plant.passive_equilibrium_rad().to_degrees(),
    })
}

/// Rounding slack of the burst phase (periods).
const PHASE_SLACK: f64 = 1e-9;

/// A periodic burst pattern: `pw_us` at `frequency_hz` and `current_ma` for the first `duty`
/// of every `period_s`, nothing in between; bursts start at t = 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BurstPattern {
    /// Pulse width during a burst [µs].
    pub pw_us: f64,
    /// Pulse frequency [Hz].
    pub frequency_hz: f64,
    /// Current [mA].
    pub current_ma: f64,
    /// Burst period [s].
    pub period_s: f64,
    /// Fraction of the period stimulated.
    pub duty: f64,
}

impl BurstPattern {
    /// The input applied at time `t_s` (tick times; bursts switch on tick boundaries when the
    /// period and duty are multiples of the tick).
    #[must_use]
    pub fn input_at(&self, t_s: f64) -> PlantInput {
        // Tick times are sums of tick periods: a tick within rounding of a period or burst
        // boundary counts as on that boundary.
        let x = t_s / self.period_s;
        let phase = x - (x + PHASE_SLACK).floor();
        if phase < self.duty - PHASE_SLACK {
            PlantInput {
                pw_us: self.pw_us,
                frequency_hz: self.frequency_hz,
                current_ma: self.current_ma,
            }
        } else {
            PlantInput {
                pw_us: 0.0,
                frequency_hz: self.frequency_hz,
                current_ma: self.current_ma,
            }
        }
    }
}

/// The steady knee angle [deg] after `hold_s` of constant `u` from the plant's passive
/// equilibrium (the static PW → angle map of models.md §11.2), and the final speed [deg/s]
/// that shows whether it is steady. No voluntary pulses.
pub fn steady_angle_deg(
    plan: &LegPlan,
    u: &PlantInput,
    hold_s: f64,
) -> Result<(f64, f64), PlantBuildError> {
    let mut plant = AnyPlant::new(plan)?;
    plant.core_mut().set_disturbance(Disturbance::none());
    let q_eq = plant.passive_equilibrium_rad();
    plant.reset(q_eq, 0.0);
    plant.advance(u, hold_s, plan.leg.step_ms * 1e-3);
    let o = plant.output();
    Ok((o.q_rad.to_degrees(), o.qd_rad_s.to_degrees()))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A damped cosine around 90° released from 10°: ω_d = 2π/1.1 s, decay 0.6/s.
    fn damped(n: usize, dt: f64) -> (Vec<f64>, Vec<f64>) {
        let w = 2.0 * std::f64::consts::PI / 1.1;
        let t: Vec<f64> = (0..n).map(|k| k as f64 * dt).collect();
        let a: Vec<f64> = t
            .iter()
            .map(|&t| 90.0 - 80.0 * (-0.6 * t).exp() * (w * t).cos())
            .collect();
        (t, a)
    }

    #[test]
    fn a_damped_cosine_gives_its_period_peaks_and_settling_time() {
        let (t, a) = damped(30_001, 0.001);
        let f = drop_figures(&t, &a, &DropOptions::default()).expect("figures");
        assert!((f.rest_deg - 90.0).abs() < 1e-6);
        let p = f.period_s.expect("period");
        assert!((p - 1.1).abs() < 1e-3, "{p}");
        assert_eq!(f.periods_used, 3);
        // The first flexion peak is near half a period, the first extension peak near one.
        assert!((f.flexion_peaks[0].t_s - 0.55).abs() < 0.02);
        assert!((f.extension_peaks[0].t_s - 1.1).abs() < 0.02);
        // Flexion peaks exceed 1° while 80·exp(−0.6·t) > 1, t < 7.3 s: at 0.55 + 1.1k, k ≤ 6.
        assert_eq!(f.oscillations, 7);
        let ts = f.settling_time_s.expect("settles");
        assert!((6.5..7.5).contains(&ts), "{ts}");
        let r2 = f.relaxation_index.expect("r2");
        let first = 90.0 + 80.0 * (-0.6 * 0.55f64).exp();
        assert!((r2 - (first - 10.0) / 80.0).abs() < 0.01, "{r2}");
    }

    #[test]
    fn coarse_sampling_is_refined_by_the_parabola() {
        let (t, a) = damped(3_001, 0.01);
        let f = drop_figures(&t, &a, &DropOptions::default()).expect("figures");
        assert!((f.period_s.expect("period") - 1.1).abs() < 2e-3);
    }

    #[test]
    fn noise_inside_the_hysteresis_band_makes_no_peaks() {
        let n = 5000;
        let t: Vec<f64> = (0..n).map(|k| k as f64 * 0.001).collect();
        let a: Vec<f64> = (0..n)
            .map(|k| 90.0 + 0.1 * if k % 2 == 0 { 1.0 } else { -1.0 })
            .collect();
        let f = drop_figures(&t, &a, &DropOptions::default()).expect("figures");
        assert!(f.flexion_peaks.is_empty() && f.extension_peaks.is_empty());
        assert_eq!(f.settling_time_s, Some(0.0));
    }

    #[test]
    fn a_trace_still_moving_at_its_end_is_refused() {
        let (t, a) = damped(2_000, 0.001);
        assert!(matches!(
            drop_figures(&t, &a, &DropOptions::default()),
            Err(AnalysisError::NotAtRest { .. })
        ));
        assert_eq!(
            drop_figures(&t[..2], &a[..2], &DropOptions::default()),
            Err(AnalysisError::BadTrace)
        );
        assert!(matches!(
            drop_figures(&t, &a[..10], &DropOptions::default()),
            Err(AnalysisError::LengthMismatch { .. })
        ));
    }

    #[test]
    fn the_burst_pattern_switches_on_tick_boundaries() {
        let b = BurstPattern {
            pw_us: 300.0,
            frequency_hz: 20.0,
            current_ma: 40.0,
            period_s: 1.0,
            duty: 0.35,
        };
        assert_eq!(b.input_at(0.0).pw_us, 300.0);
        assert_eq!(b.input_at(0.34).pw_us, 300.0);
        assert_eq!(b.input_at(0.35).pw_us, 0.0);
        assert_eq!(b.input_at(1.0).pw_us, 300.0);
        assert_eq!(b.input_at(57.35).pw_us, 0.0);
        // Tick times accumulated in floating point land on the boundaries.
        let mut t = 0.0;
        for k in 0..2000 {
            let on = b.input_at(t).pw_us > 0.0;
            assert_eq!(on, k % 100 < 35, "tick {k}");
            t += 0.01;
        }
    }
}
