//! The activation transport delay as a delay of the plant *input* (models.md §1, §2.1, §3.4):
//! a preallocated, time-stamped queue of stimulation-input changes.
//!
//! Because the recruitment map is static and the calcium dynamics are linear and time
//! invariant, delaying the zero-order-held input by τ_d is exactly the Simulink
//! `TransportDelay` on the activation output (initial activation at rest). The plant asks the
//! queue for the next change time so that no RK4 step ever straddles an input change.
//!
//! Owns: the queue and the delayed input in force. Must not allocate after construction: when
//! more changes arrive within one delay than the queue holds, the newest pending change is
//! overwritten (an intermediate input shorter than a quarter step is lost) and counted.
//! Times in seconds of plant time.

use super::PlantInput;

/// Two times closer than this are the same instant [s]. Plant times are sums of substeps,
/// change times are sums of a tick time and the delay: they meet up to rounding, and a change a
/// femtosecond inside a step must not create a femtosecond RK4 step. Recording timestamps are
/// integer nanoseconds, so 1 ns is below anything that can be observed.
pub const TIME_EPS_S: f64 = 1e-9;

/// Queue entries per largest step: a plant stepped at a quarter of `leg.step_ms` with a new input
/// every step still never coalesces.
const CHANGES_PER_MAX_STEP: f64 = 4.0;
/// Input changes per second the queue is never sized beyond: four per tick of the fastest loop
/// (`loop.rate_hz` ≤ 2000, architecture.md §8).
const CHANGES_PER_S_MAX: f64 = 8000.0;
/// Longest delay the queue is sized for at least [s]: the largest `delay_ms` the configuration
/// accepts, so identification can change the delay without reallocating.
pub const DELAY_SIZED_S: f64 = 0.2;
/// Extra entries on top of the computed need.
const CAPACITY_MARGIN: usize = 16;

/// The delayed stimulation input in force, with what the muscle models derive from it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DelayedInput {
    /// The delayed input (PW, frequency, current).
    pub input: PlantInput,
    /// Pulses are being delivered: PW, current and frequency all positive.
    pub stimulating: bool,
    /// Frequency that the fatigue weighting λ(f) uses [Hz]: the delayed frequency while
    /// stimulating, else that of the most recent stimulation (the activation that decays after
    /// a burst is the tail of that pulse train).
    pub lambda_frequency_hz: f64,
}

impl PlantInput {
    /// Pulses are being delivered: PW, current and frequency all positive.
    #[must_use]
    pub fn is_stimulating(&self) -> bool {
        self.pw_us > 0.0 && self.current_ma > 0.0 && self.frequency_hz > 0.0
    }
}

/// Preallocated ring of pending input changes.
#[derive(Debug, Clone)]
pub struct InputDelay {
    delay_s: f64,
    times_s: Vec<f64>,
    inputs: Vec<PlantInput>,
    head: usize,
    len: usize,
    last_pushed: PlantInput,
    current: DelayedInput,
    coalesced: u64,
}

impl InputDelay {
    /// A queue for delay `delay_s` (and any delay up to [`DELAY_SIZED_S`]), sized for a plant
    /// given a new input at most every quarter of `h_max_s`.
    #[must_use]
    pub fn new(delay_s: f64, h_max_s: f64) -> Self {
        let per_s = (CHANGES_PER_MAX_STEP / h_max_s.max(1e-6)).min(CHANGES_PER_S_MAX);
        let cap = (delay_s.max(DELAY_SIZED_S) * per_s).ceil() as usize + CAPACITY_MARGIN;
        Self {
            delay_s: delay_s.max(0.0),
            times_s: vec![0.0; cap],
            inputs: vec![PlantInput::default(); cap],
            head: 0,
            len: 0,
            last_pushed: PlantInput::default(),
            current: DelayedInput::default(),
            coalesced: 0,
        }
    }

    /// Empty the queue: no stimulation now and none pending (the plant at rest).
    pub fn reset(&mut self) {
        self.head = 0;
        self.len = 0;
        self.last_pushed = PlantInput::default();
        self.current = DelayedInput::default();
        self.coalesced = 0;
    }

    /// Change the delay; pending changes are forgotten (call at a reset).
    pub fn set_delay(&mut self, delay_s: f64) {
        self.delay_s = delay_s.max(0.0);
        self.reset();
    }

    /// The transport delay [s].
    #[must_use]
    pub fn delay_s(&self) -> f64 {
        self.delay_s
    }

    /// Changes that had to be merged into the newest pending one because the queue was full.
    #[must_use]
    pub fn coalesced(&self) -> u64 {
        self.coalesced
    }

    /// The input `u` is applied from plant time `t_s` on; it reaches the muscle at
    /// `t_s + delay`. Repeating the same input queues nothing.
    pub fn push(&mut self, t_s: f64, u: &PlantInput) {
        if *u == self.last_pushed {
            return;
        }
        self.last_pushed = *u;
        let cap = self.times_s.len();
        if self.len == cap {
            let newest = (self.head + self.len - 1) % cap;
            self.inputs[newest] = *u;
            self.coalesced += 1;
            return;
        }
        let slot = (self.head + self.len) % cap;
        self.times_s[slot] = t_s + self.delay_s;
        self.inputs[slot] = *u;
        self.len += 1;
    }

    /// Make every change due at `t_s` (within [`TIME_EPS_S`]) the input in force.
    pub fn apply_due(&mut self, t_s: f64) {
        let cap = self.times_s.len();
        while self.len > 0 && self.times_s[self.head] <= t_s + TIME_EPS_S {
            let u = self.inputs[self.head];
            let stimulating = u.is_stimulating();
            self.current = DelayedInput {
                input: u,
                stimulating,
                lambda_frequency_hz: if stimulating {
                    u.frequency_hz
                } else {
                    self.current.lambda_frequency_hz
                },
            };
            self.head = (self.head + 1) % cap;
            self.len -= 1;
        }
    }

    /// Time of the next pending change [s], if any.
    #[must_use]
    pub fn next_change_s(&self) -> Option<f64> {
        (self.len > 0).then(|| self.times_s[self.head])
    }

    /// The delayed input in force.
    #[must_use]
    pub fn current(&self) -> &DelayedInput {
        &self.current
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pw(pw_us: f64) -> PlantInput {
        PlantInput {
            pw_us,
            frequency_hz: 20.0,
            current_ma: 40.0,
        }
    }

    #[test]
    fn an_input_reaches_the_muscle_one_delay_after_it_is_applied() {
        let mut d = InputDelay::new(0.025, 0.001);
        d.push(0.010, &pw(200.0));
        d.apply_due(0.034);
        assert!(!d.current().stimulating);
        assert_eq!(d.next_change_s(), Some(0.035));
        d.apply_due(0.035);
        assert!(d.current().stimulating);
        assert_eq!(d.current().input.pw_us, 200.0);
        assert_eq!(d.next_change_s(), None);
    }

    #[test]
    fn repeated_inputs_queue_nothing_and_changes_keep_their_order() {
        let mut d = InputDelay::new(0.025, 0.001);
        for i in 0..5 {
            d.push(f64::from(i) * 0.001, &pw(100.0));
        }
        d.push(0.005, &pw(150.0));
        d.push(0.006, &PlantInput::default());
        assert_eq!(d.next_change_s(), Some(0.025));
        d.apply_due(0.030);
        assert_eq!(d.current().input.pw_us, 150.0);
        d.apply_due(0.031);
        assert!(!d.current().stimulating);
        assert_eq!(
            d.current().lambda_frequency_hz,
            20.0,
            "lambda keeps the frequency of the last stimulation"
        );
    }

    #[test]
    fn a_full_queue_overwrites_its_newest_change_and_counts_it() {
        let mut d = InputDelay::new(0.025, 0.001);
        let cap = d.times_s.len();
        for i in 0..cap + 3 {
            d.push(i as f64 * 1e-6, &pw(100.0 + i as f64));
        }
        assert_eq!(d.coalesced(), 3);
        d.apply_due(1.0);
        assert_eq!(d.current().input.pw_us, 100.0 + (cap + 2) as f64);
    }

    #[test]
    fn zero_delay_applies_at_once() {
        let mut d = InputDelay::new(0.0, 0.001);
        d.push(0.5, &pw(300.0));
        d.apply_due(0.5);
        assert_eq!(d.current().input.pw_us, 300.0);
    }
}
