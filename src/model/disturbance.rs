//! "Voluntary activation" and external disturbance moments M_dist(t) (models.md §9.4).
//!
//! Pulses of extension moment with raised-cosine edges, either at Poisson arrival times with
//! uniformly drawn magnitude and duration (from the leg's disturbance stream, [`super::rng`]) or
//! from a deterministic schedule. A pulse's duration is its whole length, edges included; edges
//! shorter than half the duration are shortened to half of it. Overlapping pulses add up.
//!
//! Owns: the pulse source and a preallocated ring of the pulses alive now. Must not allocate
//! after construction; a pulse arriving when the ring is full is dropped and counted (the ring
//! holds far more than the configured rate and duration make plausible). Moments in N·m,
//! positive in flexion (so voluntary pulses are negative); times in seconds of plant time.

use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Exp1};

use super::delay::TIME_EPS_S;
use super::rng::{STREAM_DISTURBANCE, leg_rng, uniform01};
use crate::config::LegConfig;

/// Standard deviations of the Poisson count above its mean that the live ring covers.
const RING_SIGMAS: f64 = 6.0;
/// Extra ring entries on top of the computed need.
const RING_MARGIN: usize = 8;

/// One disturbance pulse.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pulse {
    /// Start of the rising edge [s].
    pub start_s: f64,
    /// Whole length, edges included [s].
    pub duration_s: f64,
    /// Raised-cosine edge length [s] (≤ half the duration).
    pub edge_s: f64,
    /// Plateau moment [N·m], positive in flexion.
    pub moment_nm: f64,
}

impl Pulse {
    fn new(start_s: f64, moment_nm: f64, duration_s: f64, edge_s: f64) -> Self {
        Self {
            start_s,
            duration_s,
            edge_s: edge_s.min(0.5 * duration_s).max(0.0),
            moment_nm,
        }
    }

    /// End of the falling edge [s].
    #[must_use]
    pub fn end_s(&self) -> f64 {
        self.start_s + self.duration_s
    }

    /// The pulse's moment at `t_s` [N·m].
    #[must_use]
    pub fn moment_at(&self, t_s: f64) -> f64 {
        let (s, e, end) = (self.start_s, self.edge_s, self.end_s());
        if t_s <= s || t_s >= end {
            return 0.0;
        }
        let w = if e > 0.0 && t_s < s + e {
            0.5 * (1.0 - (std::f64::consts::PI * (t_s - s) / e).cos())
        } else if e > 0.0 && t_s > end - e {
            0.5 * (1.0 + (std::f64::consts::PI * (t_s - (end - e)) / e).cos())
        } else {
            1.0
        };
        w * self.moment_nm
    }

    /// The instants where the pulse's shape changes law (start, end of rise, start of fall,
    /// end), in order.
    fn breakpoints(&self) -> [f64; 4] {
        let end = self.end_s();
        [
            self.start_s,
            self.start_s + self.edge_s,
            end - self.edge_s,
            end,
        ]
    }
}

/// Where new pulses come from.
// One long-lived value per plant, never moved on the hot path: the size of the generator in
// the Poisson variant does not matter.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone)]
enum Source {
    None,
    Schedule {
        pulses: Vec<Pulse>,
        next: usize,
    },
    Poisson {
        seed: u64,
        rng: ChaCha8Rng,
        rate_per_s: f64,
        magnitude_nm: [f64; 2],
        duration_s: [f64; 2],
        edge_s: f64,
        next_start_s: f64,
    },
}

/// The disturbance moment generator of one plant.
#[derive(Debug, Clone)]
pub struct Disturbance {
    source: Source,
    live: Vec<Pulse>,
    head: usize,
    len: usize,
    dropped: u64,
}

impl Disturbance {
    /// No disturbance at all.
    #[must_use]
    pub fn none() -> Self {
        Self::with_source(Source::None, 1)
    }

    fn with_source(source: Source, cap: usize) -> Self {
        Self {
            source,
            live: vec![Pulse::default(); cap.max(1)],
            head: 0,
            len: 0,
            dropped: 0,
        }
    }

    /// The pulses configured by `leg.spasticity.voluntary`: the schedule when one is given,
    /// else Poisson arrivals when enabled, else none.
    #[must_use]
    pub fn from_config(leg: &LegConfig) -> Self {
        let Some(sp) = leg.spasticity.params() else {
            return Self::none();
        };
        let v = &sp.voluntary;
        if !v.pulses.is_empty() {
            let pulses: Vec<Pulse> = v
                .pulses
                .iter()
                .map(|&[t, nm, dur]| Pulse::new(t, nm, dur, v.edge_s))
                .collect();
            return Self::schedule(pulses);
        }
        if !v.enabled || v.pulse_rate_per_min <= 0.0 {
            return Self::none();
        }
        let rate_per_s = v.pulse_rate_per_min / 60.0;
        let mean_live = rate_per_s * v.duration_s[1];
        let cap = (mean_live + RING_SIGMAS * mean_live.sqrt()).ceil() as usize + RING_MARGIN;
        let mut d = Self::with_source(
            Source::Poisson {
                seed: leg.seed,
                rng: leg_rng(leg.seed, STREAM_DISTURBANCE),
                rate_per_s,
                magnitude_nm: v.magnitude_nm,
                duration_s: v.duration_s,
                edge_s: v.edge_s,
                next_start_s: 0.0,
            },
            cap,
        );
        d.reset(0.0);
        d
    }

    /// A deterministic schedule of pulses (any order; overlapping pulses add up).
    #[must_use]
    pub fn schedule(mut pulses: Vec<Pulse>) -> Self {
        pulses.sort_by(|a, b| a.start_s.total_cmp(&b.start_s));
        // The ring must hold the largest number of simultaneously live pulses.
        let mut most = 0;
        for (i, p) in pulses.iter().enumerate() {
            let alive = pulses[..=i]
                .iter()
                .filter(|q| q.end_s() > p.start_s)
                .count();
            most = most.max(alive);
        }
        let cap = most + RING_MARGIN;
        Self::with_source(Source::Schedule { pulses, next: 0 }, cap)
    }

    /// Restart the source at plant time `t0_s`: the same pulses as after construction (the
    /// Poisson stream is re-seeded), none alive.
    pub fn reset(&mut self, t0_s: f64) {
        self.head = 0;
        self.len = 0;
        self.dropped = 0;
        match &mut self.source {
            Source::None => {}
            Source::Schedule { pulses, next } => {
                *next = pulses.partition_point(|p| p.end_s() <= t0_s);
            }
            Source::Poisson {
                seed,
                rng,
                rate_per_s,
                next_start_s,
                ..
            } => {
                *rng = leg_rng(*seed, STREAM_DISTURBANCE);
                let gap: f64 = Exp1.sample(rng);
                *next_start_s = t0_s + gap / *rate_per_s;
            }
        }
    }

    /// Pulses dropped because the live ring was full.
    #[must_use]
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// Make every pulse that starts before `t_end_s` alive and forget those that ended by
    /// `t_now_s`. Call before integrating over [t_now, t_end].
    pub fn prepare(&mut self, t_now_s: f64, t_end_s: f64) {
        let cap = self.live.len();
        while self.len > 0 && self.live[self.head].end_s() <= t_now_s {
            self.head = (self.head + 1) % cap;
            self.len -= 1;
        }
        loop {
            let pulse = match &mut self.source {
                Source::None => return,
                Source::Schedule { pulses, next } => {
                    if *next >= pulses.len() || pulses[*next].start_s >= t_end_s {
                        return;
                    }
                    *next += 1;
                    pulses[*next - 1]
                }
                Source::Poisson {
                    rng,
                    rate_per_s,
                    magnitude_nm,
                    duration_s,
                    edge_s,
                    next_start_s,
                    ..
                } => {
                    if *next_start_s >= t_end_s {
                        return;
                    }
                    // Draw order is part of the format: magnitude, duration, next gap.
                    let m = magnitude_nm[0] + (magnitude_nm[1] - magnitude_nm[0]) * uniform01(rng);
                    let d = duration_s[0] + (duration_s[1] - duration_s[0]) * uniform01(rng);
                    let p = Pulse::new(*next_start_s, -m, d, *edge_s);
                    let gap: f64 = Exp1.sample(rng);
                    *next_start_s += gap / *rate_per_s;
                    p
                }
            };
            self.admit(pulse, t_now_s);
        }
    }

    fn admit(&mut self, p: Pulse, t_now_s: f64) {
        let cap = self.live.len();
        if self.len == cap {
            // Compact: drop pulses that ended behind a longer one still alive.
            let mut kept = 0;
            for i in 0..self.len {
                let q = self.live[(self.head + i) % cap];
                if q.end_s() > t_now_s {
                    self.live[(self.head + kept) % cap] = q;
                    kept += 1;
                }
            }
            self.len = kept;
        }
        if self.len == cap {
            self.dropped += 1;
            return;
        }
        self.live[(self.head + self.len) % cap] = p;
        self.len += 1;
    }

    /// M_dist(t) [N·m]: the sum of the live pulses.
    #[must_use]
    pub fn moment_nm(&self, t_s: f64) -> f64 {
        let cap = self.live.len();
        let mut m = 0.0;
        for i in 0..self.len {
            m += self.live[(self.head + i) % cap].moment_at(t_s);
        }
        m
    }

    /// The first instant after `t_s` and before `t_end_s` where a live pulse changes shape law
    /// (so that an RK4 step can end there), if any.
    #[must_use]
    pub fn next_breakpoint_s(&self, t_s: f64, t_end_s: f64) -> Option<f64> {
        let cap = self.live.len();
        let mut best: Option<f64> = None;
        for i in 0..self.len {
            for b in self.live[(self.head + i) % cap].breakpoints() {
                if b > t_s + TIME_EPS_S && b < t_end_s - TIME_EPS_S && best.is_none_or(|x| b < x) {
                    best = Some(b);
                }
            }
        }
        best
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{SpasticityParams, Switchable, VoluntaryParams};

    #[test]
    fn a_pulse_rises_and_falls_by_raised_cosines_around_its_plateau() {
        let p = Pulse::new(1.0, -8.0, 0.4, 0.05);
        assert_eq!(p.moment_at(0.99), 0.0);
        assert!((p.moment_at(1.025) + 4.0).abs() < 1e-12, "half way up");
        assert_eq!(p.moment_at(1.2), -8.0);
        assert!((p.moment_at(1.375) + 4.0).abs() < 1e-12, "half way down");
        assert_eq!(p.moment_at(1.41), 0.0);
        let short = Pulse::new(0.0, -1.0, 0.06, 0.05);
        assert_eq!(short.edge_s, 0.03, "edges shrink to half a short pulse");
    }

    #[test]
    fn a_schedule_adds_overlapping_pulses_and_reports_breakpoints() {
        let mut d = Disturbance::schedule(vec![
            Pulse::new(2.0, -5.0, 1.0, 0.05),
            Pulse::new(1.0, -3.0, 2.0, 0.05),
        ]);
        d.prepare(0.0, 1.5);
        assert_eq!(d.moment_nm(1.4), -3.0);
        d.prepare(1.5, 2.5);
        assert_eq!(d.moment_nm(2.4), -8.0);
        assert_eq!(d.next_breakpoint_s(2.4, 3.0), Some(2.95));
        d.prepare(3.5, 4.0);
        assert_eq!(d.moment_nm(3.5), 0.0);
        assert_eq!(d.dropped(), 0);
    }

    fn poisson_leg(rate_per_min: f64, seed: u64) -> LegConfig {
        LegConfig {
            seed,
            spasticity: Switchable::Params(SpasticityParams {
                voluntary: VoluntaryParams {
                    enabled: true,
                    pulse_rate_per_min: rate_per_min,
                    ..VoluntaryParams::default()
                },
                ..SpasticityParams::default()
            }),
            ..LegConfig::default()
        }
    }

    /// Starts, magnitudes and durations of the pulses in [0, t_end), stepping by 1 ms.
    fn collect(d: &mut Disturbance, t_end: f64) -> Vec<Pulse> {
        let mut out: Vec<Pulse> = Vec::new();
        let mut t = 0.0;
        while t < t_end {
            d.prepare(t, t + 0.001);
            let cap = d.live.len();
            for i in 0..d.len {
                let p = d.live[(d.head + i) % cap];
                if !out.contains(&p) {
                    out.push(p);
                }
            }
            t += 0.001;
        }
        out
    }

    #[test]
    fn poisson_pulses_have_the_configured_rate_magnitudes_and_durations() {
        let mut d = Disturbance::from_config(&poisson_leg(60.0, 7));
        let pulses = collect(&mut d, 1000.0);
        // 1000 s at 1/s: the count is Poisson(1000), sd ≈ 32.
        assert!((880..1120).contains(&pulses.len()), "{}", pulses.len());
        for p in &pulses {
            assert!((-10.0..=-5.0).contains(&p.moment_nm), "{p:?}");
            assert!((0.2..=0.5).contains(&p.duration_s), "{p:?}");
        }
        let mean_gap = pulses.last().map_or(0.0, |p| p.start_s) / pulses.len() as f64;
        assert!((0.9..1.1).contains(&mean_gap), "{mean_gap}");
        assert_eq!(d.dropped(), 0);
    }

    #[test]
    fn poisson_pulses_repeat_after_reset_and_depend_on_the_seed() {
        let mut a = Disturbance::from_config(&poisson_leg(6.0, 1));
        let first = collect(&mut a, 60.0);
        a.reset(0.0);
        assert_eq!(collect(&mut a, 60.0), first);
        let mut b = Disturbance::from_config(&poisson_leg(6.0, 2));
        assert_ne!(collect(&mut b, 60.0), first);
    }

    #[test]
    fn disabled_voluntary_pulses_give_no_moment() {
        let leg = LegConfig {
            spasticity: Switchable::Flag(true),
            ..LegConfig::default()
        };
        let mut d = Disturbance::from_config(&leg);
        d.prepare(0.0, 1000.0);
        assert_eq!(d.moment_nm(500.0), 0.0);
    }
}
