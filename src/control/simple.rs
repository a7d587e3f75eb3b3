//! The simple controllers: `pendulum-test` (no stimulation), `constant` (`controller.pw_us`)
//! and `stim-test` (a fixed pulse-width pattern: the electrical stimulation leg test).
//!
//! Each of them also tracks swing cycles with the §6.1 detector, so that every session's
//! `/fesd/cycle` shows its flexion and extension peaks; their `error_deg` is NaN (no target).

use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;

use super::cycle::{CycleDetector, CycleEvent, DetectorConfig};
use super::{ControlInput, Controller, ControllerPhase, CycleRecord, KneeState, PwRequest};
use crate::config::{StimPatternKind, StimTestConfig};
use crate::model::rng::uniform01;

/// Cycle bookkeeping for controllers without a target.
#[derive(Debug, Clone)]
pub struct CycleTracker {
    detector: CycleDetector,
    cycle: u32,
    flexion_deg: f64,
    burst_s: f64,
}

impl CycleTracker {
    /// A tracker with the given detector guards.
    #[must_use]
    pub fn new(cfg: DetectorConfig) -> Self {
        Self {
            detector: CycleDetector::new(cfg),
            cycle: 0,
            flexion_deg: f64::NAN,
            burst_s: 0.0,
        }
    }

    /// Start over at `init`.
    pub fn reset(&mut self, init: &KneeState, t_s: f64) {
        self.detector.reset(t_s);
        self.cycle = 0;
        self.flexion_deg = init.angle_deg;
        self.burst_s = 0.0;
    }

    /// Feed one tick; returns a record when a maximum extension closes a cycle.
    pub fn update(&mut self, x: &ControlInput) -> Option<CycleRecord> {
        if x.applied_pw_us.iter().any(|&p| p > 0.0) {
            self.burst_s += x.dt_s;
        }
        match self.detector.update(x.angle_deg, x.t_s(), true)? {
            CycleEvent::MaxFlexion { angle_deg, .. } => {
                self.flexion_deg = angle_deg;
                None
            }
            CycleEvent::MaxExtension { angle_deg, .. } => {
                self.cycle += 1;
                let rec = CycleRecord {
                    cycle: self.cycle,
                    max_flexion_deg: self.flexion_deg,
                    max_extension_deg: angle_deg,
                    error_deg: f64::NAN,
                    burst_s: self.burst_s,
                    next_burst_s: f64::NAN,
                    t_on_trend_s_per_cycle: f64::NAN,
                    sensitivity_deg_per_s: f64::NAN,
                    output_gain: f64::NAN,
                    burst_pw_us: f64::NAN,
                    dose_step: 0,
                };
                self.burst_s = 0.0;
                Some(rec)
            }
        }
    }
}

/// `pendulum-test`: never stimulates; the leg is released and recorded.
#[derive(Debug, Clone)]
pub struct PendulumTest {
    cycles: CycleTracker,
}

impl PendulumTest {
    /// A pendulum test.
    #[must_use]
    pub fn new() -> Self {
        Self {
            cycles: CycleTracker::new(DetectorConfig::default()),
        }
    }
}

impl Default for PendulumTest {
    fn default() -> Self {
        Self::new()
    }
}

impl Controller for PendulumTest {
    fn reset(&mut self, init: &KneeState) {
        self.cycles.reset(init, 0.0);
    }

    fn update(&mut self, x: &ControlInput, out: &mut PwRequest) {
        *out = PwRequest::zero();
        out.cycle = self.cycles.update(x);
    }

    fn name(&self) -> &'static str {
        "pendulum-test"
    }
}

/// `constant`: the same pulse width on the quadriceps channel slot the whole session.
#[derive(Debug, Clone)]
pub struct ConstantController {
    pw_us: f32,
    slot: usize,
    cycles: CycleTracker,
}

impl ConstantController {
    /// Constant `pw_us` on channel slot `slot`.
    #[must_use]
    pub fn new(pw_us: f64, slot: usize) -> Self {
        Self {
            pw_us: pw_us as f32,
            slot,
            cycles: CycleTracker::new(DetectorConfig::default()),
        }
    }
}

impl Controller for ConstantController {
    fn reset(&mut self, init: &KneeState) {
        self.cycles.reset(init, 0.0);
    }

    fn update(&mut self, x: &ControlInput, out: &mut PwRequest) {
        *out = PwRequest::zero();
        if let Some(p) = out.pw_us.get_mut(self.slot) {
            *p = self.pw_us;
        }
        out.phase = ControllerPhase::Pattern;
        out.cycle = self.cycles.update(x);
    }

    fn name(&self) -> &'static str {
        "constant"
    }
}

/// One linear piece of a pattern: pulse width goes from `pw0_us` at `t0_s` to `pw1_us` at
/// `t1_s` (times relative to the pattern start).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    /// Start [s].
    pub t0_s: f64,
    /// End [s].
    pub t1_s: f64,
    /// Pulse width at the start [µs].
    pub pw0_us: f64,
    /// Pulse width at the end [µs].
    pub pw1_us: f64,
}

/// A stim-test pattern: piecewise-linear pulse width over time, built once.
#[derive(Debug, Clone, PartialEq)]
pub struct StimTestPattern {
    segments: Vec<Segment>,
    duration_s: f64,
}

/// Feedback taps of maximal-length Fibonacci LFSRs, orders 3..=16 (bit numbers, 1-based).
const LFSR_TAPS: [&[u32]; 14] = [
    &[3, 2],
    &[4, 3],
    &[5, 3],
    &[6, 5],
    &[7, 6],
    &[8, 6, 5, 4],
    &[9, 5],
    &[10, 7],
    &[11, 9],
    &[12, 11, 10, 4],
    &[13, 12, 11, 8],
    &[14, 13, 12, 2],
    &[15, 14],
    &[16, 15, 13, 4],
];

/// The maximal-length binary sequence of an LFSR of `order` (3..=16), 2^order − 1 bits,
/// starting from the all-ones register.
#[must_use]
pub fn prbs_bits(order: u8) -> Vec<bool> {
    let order = u32::from(order.clamp(3, 16));
    let taps = LFSR_TAPS[(order - 3) as usize];
    let mask = (1u32 << order) - 1;
    let mut reg = mask;
    let len = (1usize << order) - 1;
    let mut bits = Vec::with_capacity(len);
    for _ in 0..len {
        bits.push(reg & 1 == 1);
        let fb = taps
            .iter()
            .fold(0, |acc, &t| acc ^ ((reg >> (order - t)) & 1));
        reg = ((reg >> 1) | (fb << (order - 1))) & mask;
    }
    bits
}

impl StimTestPattern {
    /// Build the pattern of `cfg`.
    #[must_use]
    pub fn new(cfg: &StimTestConfig) -> Self {
        let mut segments = Vec::new();
        let mut t = cfg.start_delay_s;
        let burst = |segments: &mut Vec<Segment>, t: &mut f64, level: f64, hold: f64, rest: f64| {
            let pieces = [
                (cfg.ramp_s, 0.0, level),
                (hold, level, level),
                (cfg.ramp_s, level, 0.0),
                (rest, 0.0, 0.0),
            ];
            for (dur, a, b) in pieces {
                if dur > 0.0 {
                    segments.push(Segment {
                        t0_s: *t,
                        t1_s: *t + dur,
                        pw0_us: a,
                        pw1_us: b,
                    });
                    *t += dur;
                }
            }
        };
        match cfg.pattern {
            StimPatternKind::Staircase => {
                let n = cfg.bursts.max(1);
                for k in 0..n {
                    let frac = if n == 1 {
                        1.0
                    } else {
                        f64::from(k) / f64::from(n - 1)
                    };
                    let level = cfg.pw_min_us + (cfg.pw_max_us - cfg.pw_min_us) * frac;
                    burst(&mut segments, &mut t, level, cfg.hold_s, cfg.rest_s);
                }
            }
            StimPatternKind::Random => {
                let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
                let mut uniform = |lo: f64, hi: f64| lo + (hi - lo) * uniform01(&mut rng);
                for _ in 0..cfg.bursts.max(1) {
                    let level = uniform(cfg.pw_min_us, cfg.pw_max_us);
                    let hold = uniform(cfg.hold_range_s[0], cfg.hold_range_s[1]);
                    let rest = uniform(cfg.rest_range_s[0], cfg.rest_range_s[1]);
                    burst(&mut segments, &mut t, level, hold, rest);
                }
            }
            StimPatternKind::Steps => {
                for &level in &cfg.steps_us {
                    burst(&mut segments, &mut t, level, cfg.hold_s, cfg.rest_s);
                }
            }
            StimPatternKind::Ramp => {
                segments.push(Segment {
                    t0_s: t,
                    t1_s: t + cfg.hold_s,
                    pw0_us: cfg.pw_min_us,
                    pw1_us: cfg.pw_max_us,
                });
                t += cfg.hold_s;
                segments.push(Segment {
                    t0_s: t,
                    t1_s: t + cfg.hold_s,
                    pw0_us: cfg.pw_max_us,
                    pw1_us: 0.0,
                });
                t += cfg.hold_s;
                segments.push(Segment {
                    t0_s: t,
                    t1_s: t + cfg.rest_s,
                    pw0_us: 0.0,
                    pw1_us: 0.0,
                });
                t += cfg.rest_s;
            }
            StimPatternKind::Prbs => {
                for bit in prbs_bits(cfg.prbs_order) {
                    let pw = if bit { cfg.pw_max_us } else { 0.0 };
                    segments.push(Segment {
                        t0_s: t,
                        t1_s: t + cfg.bit_s,
                        pw0_us: pw,
                        pw1_us: pw,
                    });
                    t += cfg.bit_s;
                }
                segments.push(Segment {
                    t0_s: t,
                    t1_s: t + cfg.rest_s,
                    pw0_us: 0.0,
                    pw1_us: 0.0,
                });
                t += cfg.rest_s;
            }
        }
        Self {
            segments,
            duration_s: t,
        }
    }

    /// Length of one pass, start delay included [s].
    #[must_use]
    pub fn duration_s(&self) -> f64 {
        self.duration_s
    }

    /// The pieces of the pattern.
    #[must_use]
    pub fn segments(&self) -> &[Segment] {
        &self.segments
    }

    /// Pulse width at `t_s` [µs], searching from segment `cursor` (advanced in place, so a
    /// forward-moving time costs O(1) per call).
    pub fn pw_at(&self, t_s: f64, cursor: &mut usize) -> Option<f64> {
        if *cursor > 0 && self.segments.get(*cursor).is_some_and(|s| t_s < s.t0_s) {
            *cursor = 0;
        }
        while let Some(s) = self.segments.get(*cursor) {
            if t_s < s.t0_s {
                return Some(0.0);
            }
            if t_s < s.t1_s {
                let f = (t_s - s.t0_s) / (s.t1_s - s.t0_s);
                return Some(s.pw0_us + (s.pw1_us - s.pw0_us) * f);
            }
            *cursor += 1;
        }
        None
    }
}

/// `stim-test`: plays a [`StimTestPattern`] on the quadriceps channel slot.
#[derive(Debug, Clone)]
pub struct StimTest {
    pattern: StimTestPattern,
    repeat: bool,
    slot: usize,
    cursor: usize,
    t_start_s: f64,
    cycles: CycleTracker,
}

impl StimTest {
    /// The stim-test of `cfg` on channel slot `slot`.
    #[must_use]
    pub fn new(cfg: &StimTestConfig, slot: usize) -> Self {
        Self {
            pattern: StimTestPattern::new(cfg),
            repeat: cfg.repeat,
            slot,
            cursor: 0,
            t_start_s: 0.0,
            cycles: CycleTracker::new(DetectorConfig::default()),
        }
    }

    /// The pattern played.
    #[must_use]
    pub fn pattern(&self) -> &StimTestPattern {
        &self.pattern
    }
}

impl Controller for StimTest {
    fn reset(&mut self, init: &KneeState) {
        self.cursor = 0;
        self.t_start_s = f64::NAN;
        self.cycles.reset(init, 0.0);
    }

    fn update(&mut self, x: &ControlInput, out: &mut PwRequest) {
        *out = PwRequest::zero();
        if self.t_start_s.is_nan() {
            self.t_start_s = x.t_s();
        }
        let mut t = x.t_s() - self.t_start_s;
        if self.repeat && self.pattern.duration_s > 0.0 {
            t %= self.pattern.duration_s;
        }
        match self.pattern.pw_at(t, &mut self.cursor) {
            Some(pw) => {
                if let Some(p) = out.pw_us.get_mut(self.slot) {
                    *p = pw as f32;
                }
                out.phase = ControllerPhase::Pattern;
            }
            None => out.phase = ControllerPhase::Done,
        }
        out.cycle = self.cycles.update(x);
    }

    fn name(&self) -> &'static str {
        "stim-test"
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn input(t_s: f64) -> ControlInput {
        ControlInput {
            tick: (t_s * 100.0) as u64,
            t_ns: (t_s * 1e9) as u64,
            dt_s: 0.01,
            angle_deg: 90.0,
            velocity_dps: 0.0,
            sensor_ok: true,
            applied_pw_us: [0.0; 4],
        }
    }

    #[test]
    fn prbs_has_maximal_period_for_every_order() {
        for order in 3..=16u8 {
            let bits = prbs_bits(order);
            assert_eq!(bits.len(), (1 << order) - 1);
            // A maximal sequence has 2^(n-1) ones and its longest run of ones is n.
            let ones = bits.iter().filter(|&&b| b).count();
            assert_eq!(ones, 1 << (order - 1), "order {order}");
            let mut run = 0;
            let mut longest = 0;
            for &b in bits.iter().chain(bits.iter()) {
                run = if b { run + 1 } else { 0 };
                longest = longest.max(run);
            }
            assert_eq!(longest, usize::from(order), "order {order}");
        }
    }

    #[test]
    fn staircase_levels_and_timing_match_the_identification_set() {
        let cfg = StimTestConfig::default();
        let p = StimTestPattern::new(&cfg);
        // 6 bursts of 0.2 + 1.5 + 0.2 + 3.1 s after a 1 s delay.
        assert!((p.duration_s() - (1.0 + 6.0 * 5.0)).abs() < 1e-9);
        let mut cur = 0;
        assert_eq!(p.pw_at(0.5, &mut cur), Some(0.0));
        assert_eq!(
            p.pw_at(1.2 + 0.5, &mut cur),
            Some(100.0),
            "first burst holds at pw_min"
        );
        let last_hold = 1.0 + 5.0 * 5.0 + 0.2 + 0.7;
        let pw = p.pw_at(last_hold, &mut cur).expect("inside");
        assert!(
            (pw - 300.0).abs() < 1e-9,
            "last burst holds at pw_max, got {pw}"
        );
        assert_eq!(p.pw_at(40.0, &mut cur), None);
    }

    #[test]
    fn random_pattern_is_seeded_and_within_ranges() {
        let cfg = StimTestConfig {
            pattern: StimPatternKind::Random,
            bursts: 8,
            ..StimTestConfig::default()
        };
        let a = StimTestPattern::new(&cfg);
        let b = StimTestPattern::new(&cfg);
        assert_eq!(a, b, "same seed, same pattern");
        let c = StimTestPattern::new(&StimTestConfig {
            seed: 2,
            ..cfg.clone()
        });
        assert_ne!(a, c);
        for s in a.segments() {
            assert!(s.pw0_us <= cfg.pw_max_us && s.pw1_us <= cfg.pw_max_us);
        }
    }

    #[test]
    fn stim_test_plays_pattern_then_done() {
        let cfg = StimTestConfig {
            pattern: StimPatternKind::Steps,
            steps_us: vec![150.0],
            ..StimTestConfig::default()
        };
        let mut c = StimTest::new(&cfg, 0);
        c.reset(&KneeState {
            angle_deg: 90.0,
            velocity_dps: 0.0,
        });
        let mut out = PwRequest::zero();
        c.update(&input(0.0), &mut out);
        assert_eq!(out.pw_us[0], 0.0);
        c.update(&input(1.2 + 1.0), &mut out);
        assert_eq!(out.pw_us[0], 150.0);
        c.update(&input(100.0), &mut out);
        assert_eq!(out.phase, ControllerPhase::Done);
        assert_eq!(out.pw_us[0], 0.0);
    }

    #[test]
    fn pendulum_test_never_stimulates() {
        let mut c = PendulumTest::new();
        c.reset(&KneeState {
            angle_deg: 10.0,
            velocity_dps: 0.0,
        });
        let mut out = PwRequest::zero();
        for n in 0..1000 {
            let mut x = input(f64::from(n) * 0.01);
            x.angle_deg = 50.0 + 40.0 * (f64::from(n) * 0.05).cos();
            c.update(&x, &mut out);
            assert!(out.pw_us.iter().all(|&p| p == 0.0));
        }
    }
}
