//! The free swing of a pendulum test, found in a recording (models.md §8.3).
//!
//! The release is where the leg starts to move after being held: the first sample whose
//! filtered velocity exceeds [`RELEASE_DPS`], walked back to the last sample before it that
//! was still (the recording may begin at the release, as a simulated drop does). The swing
//! runs from there for at most the fit window, and the rest angle is the mean of the last
//! [`REST_WINDOW_S`] of the recording, which must be still. Stimulation anywhere in the swing
//! makes it no free swing.

use crate::replay::{Recording, RecordingReadError};

use super::signal::{OFFLINE_FILTER_HZ, derivative, zero_phase_lowpass};

/// Velocity that marks the release [deg/s] (models.md §8.3).
pub const RELEASE_DPS: f64 = 20.0;
/// Velocity below which the leg counts as still [deg/s] (noise of the filtered derivative
/// at the default 0.2° sensor noise is a few deg/s).
pub const STILL_DPS: f64 = 5.0;
/// Shortest usable swing after the release [s].
pub const MIN_SWING_S: f64 = 3.0;
/// The rest angle is the mean over this final stretch [s].
pub const REST_WINDOW_S: f64 = 1.0;
/// Largest spread of the angle over the rest window for the leg to count as at rest [deg].
pub const REST_SPREAD_DEG: f64 = 2.0;
/// Smallest excursion from rest that makes a swing [deg].
pub const MIN_EXCURSION_DEG: f64 = 10.0;
/// Largest share of ticks without a valid angle sample.
pub const MAX_MISSING_SHARE: f64 = 0.05;

/// Why a recording holds no usable free swing (bad input: exit 2 at the CLI).
#[derive(Debug, thiserror::Error)]
pub enum SwingError {
    /// A message could not be read.
    #[error("{0}")]
    Read(#[from] RecordingReadError),
    /// Too few ticks at all.
    #[error(
        "the recording is too short ({seconds:.1} s); a pendulum test needs at least {need:.0} s of swing"
    )]
    TooShort {
        /// Recorded length [s].
        seconds: f64,
        /// Needed swing [s].
        need: f64,
    },
    /// Too many ticks without an angle.
    #[error(
        "{share:.0} % of the ticks have no valid angle sample; the recording is too noisy or broken to fit"
    )]
    Missing {
        /// Share of missing samples [%].
        share: f64,
    },
    /// The leg never moved fast enough, or not far enough.
    #[error(
        "no free swing found: the knee never moved faster than {RELEASE_DPS} deg/s over at least {MIN_EXCURSION_DEG} deg (a pendulum test drops the shank from extension)"
    )]
    NoSwing,
    /// The swing after the release is too short.
    #[error(
        "the free swing lasts {seconds:.1} s after the release at t = {release_s:.2} s; at least {need:.0} s is needed"
    )]
    SwingTooShort {
        /// Swing length [s].
        seconds: f64,
        /// Release time [s].
        release_s: f64,
        /// Needed [s].
        need: f64,
    },
    /// The leg was stimulated during the swing.
    #[error(
        "the leg was stimulated at t = {t_s:.2} s, during the swing: not a free swing (use a pendulum-test recording)"
    )]
    Stimulated {
        /// Time of the first pulse [s].
        t_s: f64,
    },
    /// The leg was still moving at the end.
    #[error(
        "the leg is not at rest at the end of the recording (the angle spans {spread_deg:.1} deg over the last {REST_WINDOW_S} s); record until the leg is still"
    )]
    NotAtRest {
        /// Spread over the rest window [deg].
        spread_deg: f64,
    },
}

/// A free swing, from its release.
#[derive(Debug, Clone, PartialEq)]
pub struct Swing {
    /// Sample spacing [s].
    pub dt_s: f64,
    /// Release time in the recording [s].
    pub release_s: f64,
    /// Calibrated raw angle from the release on [deg] (what the fit compares with).
    pub angle_deg: Vec<f64>,
    /// The zero-phase filtered angle [deg].
    pub filtered_deg: Vec<f64>,
    /// Its velocity [deg/s].
    pub velocity_dps: Vec<f64>,
    /// Its acceleration [deg/s²].
    pub accel_dps2: Vec<f64>,
    /// Rest angle [deg].
    pub rest_deg: f64,
}

/// Raw angles (gaps filled linearly), applied quadriceps PW and the tick spacing.
fn read_series(rec: &Recording) -> Result<(Vec<f64>, Vec<f64>, f64), SwingError> {
    let mut angle = Vec::new();
    let mut pw = Vec::new();
    for s in rec.states() {
        let s = s?;
        angle.push(s.raw_angle_deg);
        pw.push(s.pw_us.iter().copied().fold(0.0f32, f32::max) as f64);
    }
    let rate = f64::from(rec.session().loop_rate_hz.max(1));
    let missing = angle.iter().filter(|a| !a.is_finite()).count();
    if !angle.is_empty() && missing as f64 > MAX_MISSING_SHARE * angle.len() as f64 {
        return Err(SwingError::Missing {
            share: 100.0 * missing as f64 / angle.len() as f64,
        });
    }
    fill_gaps(&mut angle);
    Ok((angle, pw, 1.0 / rate))
}

/// Replace non-finite values by linear interpolation (nearest value at the ends).
fn fill_gaps(x: &mut [f64]) {
    let good: Vec<usize> = (0..x.len()).filter(|&i| x[i].is_finite()).collect();
    let (Some(&first), Some(&last)) = (good.first(), good.last()) else {
        return;
    };
    for w in good.windows(2) {
        let (a, b) = (w[0], w[1]);
        for i in a + 1..b {
            x[i] = x[a] + (x[b] - x[a]) * (i - a) as f64 / (b - a) as f64;
        }
    }
    let (vf, vl) = (x[first], x[last]);
    x[..first].fill(vf);
    x[last + 1..].fill(vl);
}

impl Swing {
    /// The free swing of `rec`, at most `max_s` long.
    pub fn find(rec: &Recording, max_s: f64) -> Result<Self, SwingError> {
        let (angle, pw, dt) = read_series(rec)?;
        let total_s = angle.len() as f64 * dt;
        if total_s < MIN_SWING_S + REST_WINDOW_S {
            return Err(SwingError::TooShort {
                seconds: total_s,
                need: MIN_SWING_S,
            });
        }
        let filtered = zero_phase_lowpass(&angle, OFFLINE_FILTER_HZ, 1.0 / dt);
        let vel = derivative(&filtered, dt);
        let n_rest = ((REST_WINDOW_S / dt).round() as usize).max(1);
        let tail = &angle[angle.len() - n_rest..];
        let rest_deg = tail.iter().sum::<f64>() / n_rest as f64;
        let spread = tail.iter().fold(f64::NEG_INFINITY, |m, v| m.max(*v))
            - tail.iter().fold(f64::INFINITY, |m, v| m.min(*v));
        let first_fast = vel.iter().position(|v| v.abs() > RELEASE_DPS);
        let excursion = filtered
            .iter()
            .map(|a| (a - rest_deg).abs())
            .fold(0.0, f64::max);
        let Some(fast) = first_fast.filter(|_| excursion >= MIN_EXCURSION_DEG) else {
            return Err(SwingError::NoSwing);
        };
        if spread > REST_SPREAD_DEG {
            return Err(SwingError::NotAtRest { spread_deg: spread });
        }
        let release = (0..fast)
            .rev()
            .find(|&i| vel[i].abs() < STILL_DPS)
            .unwrap_or(0);
        let end = (release + (max_s / dt).round() as usize).min(angle.len());
        let seconds = (end - release) as f64 * dt;
        if seconds < MIN_SWING_S {
            return Err(SwingError::SwingTooShort {
                seconds,
                release_s: release as f64 * dt,
                need: MIN_SWING_S,
            });
        }
        if let Some(k) = pw[release..end].iter().position(|p| *p > 0.0) {
            return Err(SwingError::Stimulated {
                t_s: (release + k) as f64 * dt,
            });
        }
        let accel = derivative(&vel, dt);
        Ok(Self {
            dt_s: dt,
            release_s: release as f64 * dt,
            angle_deg: angle[release..end].to_vec(),
            filtered_deg: filtered[release..end].to_vec(),
            velocity_dps: vel[release..end].to_vec(),
            accel_dps2: accel[release..end].to_vec(),
            rest_deg,
        })
    }

    /// The swing's duration [s].
    #[must_use]
    pub fn seconds(&self) -> f64 {
        self.angle_deg.len() as f64 * self.dt_s
    }
}
