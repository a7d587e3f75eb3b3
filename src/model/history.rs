//! A preallocated history of one signal (the knee velocity) for a delayed read-out, as the
//! spinal reflex of models.md §9.3 needs: q̇(t − τ_r) by linear interpolation between the
//! values stored at substep boundaries.
//!
//! Owns: a ring of (time, value) pairs, oldest overwritten first. Must not allocate after
//! construction. To bound the ring when a caller steps in tiny steps, a value is stored only
//! when at least a quarter of the largest step has passed since the last stored one; at the
//! configured step every substep is stored. Times in seconds of plant time; the value's unit is
//! the caller's (rad/s for the reflex).

/// Stored samples per largest step, at most.
const SAMPLES_PER_MAX_STEP: f64 = 4.0;
/// Extra ring entries on top of the computed need.
const CAPACITY_MARGIN: usize = 4;

/// Ring of (t, v) samples at substep boundaries.
#[derive(Debug, Clone)]
pub struct DelayLine {
    delay_s: f64,
    min_spacing_s: f64,
    t_s: Vec<f64>,
    v: Vec<f64>,
    head: usize,
    len: usize,
}

impl DelayLine {
    /// A history long enough to read `delay_s` back for a plant stepped at up to `h_max_s`.
    #[must_use]
    pub fn new(delay_s: f64, h_max_s: f64) -> Self {
        let delay_s = delay_s.max(0.0);
        let min_spacing_s = h_max_s / SAMPLES_PER_MAX_STEP;
        let cap = ((delay_s + 2.0 * h_max_s) / min_spacing_s).ceil() as usize + CAPACITY_MARGIN;
        Self {
            delay_s,
            min_spacing_s,
            t_s: vec![0.0; cap],
            v: vec![0.0; cap],
            head: 0,
            len: 0,
        }
    }

    /// Forget the past: the signal has been `v` forever until `t_s`.
    pub fn reset(&mut self, t_s: f64, v: f64) {
        self.head = 0;
        self.len = 1;
        self.t_s[0] = t_s;
        self.v[0] = v;
    }

    fn at(&self, i: usize) -> (f64, f64) {
        let k = (self.head + i) % self.t_s.len();
        (self.t_s[k], self.v[k])
    }

    /// Store the value `v` at time `t_s` (non-decreasing times).
    pub fn record(&mut self, t_s: f64, v: f64) {
        if self.len > 0 {
            let (t_new, _) = self.at(self.len - 1);
            if t_s - t_new < self.min_spacing_s * (1.0 - 1e-6) {
                return;
            }
        }
        let cap = self.t_s.len();
        let slot = (self.head + self.len) % cap;
        self.t_s[slot] = t_s;
        self.v[slot] = v;
        if self.len == cap {
            self.head = (self.head + 1) % cap;
        } else {
            self.len += 1;
        }
    }

    /// The value one delay before `t_now_s`, where the signal is `v_now` at `t_now_s` (an RK4
    /// stage inside the current step). Before the first sample the signal is taken as
    /// constant; after the newest stored sample it is interpolated towards `(t_now_s, v_now)`.
    #[must_use]
    pub fn delayed(&self, t_now_s: f64, v_now: f64) -> f64 {
        let tq = t_now_s - self.delay_s;
        if self.len == 0 {
            return v_now;
        }
        let (t_last, v_last) = self.at(self.len - 1);
        if tq >= t_last {
            let span = t_now_s - t_last;
            if span <= 0.0 {
                return v_last;
            }
            return v_last + (v_now - v_last) * ((tq - t_last) / span);
        }
        let (t_first, v_first) = self.at(0);
        if tq <= t_first {
            return v_first;
        }
        // Largest i with t[i] <= tq; t[0] <= tq < t[len-1] here.
        let (mut lo, mut hi) = (0usize, self.len - 1);
        while hi - lo > 1 {
            let mid = (lo + hi) / 2;
            if self.at(mid).0 <= tq {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let (t0, v0) = self.at(lo);
        let (t1, v1) = self.at(hi);
        v0 + (v1 - v0) * ((tq - t0) / (t1 - t0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_ramp_is_read_back_exactly_one_delay_late() {
        let mut h = DelayLine::new(0.05, 0.001);
        h.reset(0.0, 0.0);
        for i in 1..=200 {
            let t = f64::from(i) * 0.001;
            h.record(t, 3.0 * t);
        }
        let t_now = 0.2004;
        let v = h.delayed(t_now, 3.0 * t_now);
        assert!((v - 3.0 * (t_now - 0.05)).abs() < 1e-12, "{v}");
    }

    #[test]
    fn before_the_first_sample_the_initial_value_holds() {
        let mut h = DelayLine::new(0.05, 0.001);
        h.reset(0.0, 1.5);
        h.record(0.001, 2.0);
        assert_eq!(h.delayed(0.01, 9.0), 1.5);
    }

    #[test]
    fn a_delay_shorter_than_the_step_interpolates_towards_the_current_stage() {
        let mut h = DelayLine::new(0.0005, 0.001);
        h.reset(0.0, 0.0);
        // Stage at t = 0.001 with v = 1: the value at 0.0005 is half way.
        assert!((h.delayed(0.001, 1.0) - 0.5).abs() < 1e-12);
        let h0 = DelayLine::new(0.0, 0.001);
        assert_eq!(
            h0.delayed(0.3, 7.0),
            7.0,
            "no delay reads the current value"
        );
    }

    #[test]
    fn tiny_steps_do_not_overrun_the_ring() {
        let mut h = DelayLine::new(0.05, 0.001);
        h.reset(0.0, 0.0);
        let mut t = 0.0;
        for _ in 0..200_000 {
            t += 1e-6;
            h.record(t, t);
        }
        let v = h.delayed(t, t);
        assert!((v - (t - 0.05)).abs() < 1e-9, "{v} vs {}", t - 0.05);
    }
}
