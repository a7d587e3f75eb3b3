//! The part of a plant step both plants share (models.md §1, §9): plant time, the input-delay
//! queue, the fatigue law, the spastic reflex with its velocity history, the disturbance
//! pulses, and the rule that an RK4 step never straddles an input change (nor a corner of a
//! disturbance pulse): the step is split at those instants.
//!
//! A plant supplies its equations through [`Dynamics`]; the state vector is the plant's, with
//! q [rad] at index [`Q`] and q̇ [rad/s] at index [`QD`]. Nothing here allocates after
//! construction.

use super::PlantInput;
use super::delay::{DelayedInput, InputDelay, TIME_EPS_S};
use super::disturbance::Disturbance;
use super::fatigue::Fatigue;
use super::history::DelayLine;
use super::integrator::rk4_step;
use super::spasticity::Reflex;
use crate::config::LegConfig;

/// State index of q [rad].
pub const Q: usize = 0;
/// State index of q̇ [rad/s].
pub const QD: usize = 1;

/// What a plant's derivative may read besides its state, constant over one RK4 step.
pub(crate) struct Env<'a> {
    /// The delayed stimulation input in force.
    pub input: &'a DelayedInput,
    /// The plant's muscle drive for that input (its [`Dynamics::drive`]).
    pub drive: f64,
    /// Fatigue weighting λ(f) for that input.
    pub lambda: f64,
    /// The fatigue law.
    pub fatigue: &'a Fatigue,
    reflex: Option<&'a Reflex>,
    history: &'a DelayLine,
    disturbance: &'a Disturbance,
}

impl Env<'_> {
    /// M_dist(t) [N·m].
    #[inline]
    #[must_use]
    pub fn disturbance_nm(&self, t_s: f64) -> f64 {
        self.disturbance.moment_nm(t_s)
    }

    /// dM_sp/dt at time `t_s` for the stage velocity `qd` and reflex moment `m_sp` (0 when the
    /// reflex is off, so M_sp stays 0).
    #[inline]
    #[must_use]
    pub fn spastic_rate(&self, t_s: f64, qd_rad_s: f64, m_sp_nm: f64) -> f64 {
        match self.reflex {
            None => 0.0,
            Some(r) => r.rate(m_sp_nm, self.history.delayed(t_s, qd_rad_s)),
        }
    }
}

/// A plant's equations.
pub(crate) trait Dynamics<const N: usize> {
    /// The muscle drive (the input to the activation dynamics) of a delayed input.
    fn drive(&self, input: &DelayedInput) -> f64;
    /// x' at time `t_s`.
    fn deriv(&self, env: &Env<'_>, t_s: f64, x: &[f64; N]) -> [f64; N];
}

/// Shared per-plant machinery.
#[derive(Debug, Clone)]
pub struct Core {
    t_s: f64,
    delay: InputDelay,
    /// The fatigue law.
    pub fatigue: Fatigue,
    reflex: Option<Reflex>,
    history: DelayLine,
    disturbance: Disturbance,
}

impl Core {
    /// Machinery for a plant with input delay `delay_s` stepped at up to `h_max_s`, with the
    /// fatigue, spasticity and disturbances of `leg`.
    #[must_use]
    pub(crate) fn new(delay_s: f64, h_max_s: f64, leg: &LegConfig) -> Self {
        let reflex = Reflex::from_config(&leg.spasticity);
        let history_delay_s = reflex.map_or(0.0, |r| r.delay_s);
        Self {
            t_s: 0.0,
            delay: InputDelay::new(delay_s, h_max_s),
            fatigue: Fatigue::from_config(&leg.fatigue),
            reflex,
            history: DelayLine::new(history_delay_s, h_max_s),
            disturbance: Disturbance::from_config(leg),
        }
    }

    /// Change the input delay (identification genes); forgets pending input changes.
    pub(crate) fn set_input_delay(&mut self, delay_s: f64) {
        self.delay.set_delay(delay_s);
    }

    /// Replace the disturbance source (tests, scenario tools).
    pub fn set_disturbance(&mut self, d: Disturbance) {
        self.disturbance = d;
        self.disturbance.reset(self.t_s);
    }

    /// Back to time 0 at rest with velocity `qd0` (no stimulation pending, pulses restarted).
    pub(crate) fn reset(&mut self, qd0_rad_s: f64) {
        self.t_s = 0.0;
        self.delay.reset();
        self.history.reset(0.0, qd0_rad_s);
        self.disturbance.reset(0.0);
    }

    /// Plant time [s].
    #[must_use]
    pub fn time_s(&self) -> f64 {
        self.t_s
    }

    /// The delayed input in force.
    #[must_use]
    pub fn delayed_input(&self) -> &DelayedInput {
        self.delay.current()
    }

    /// The input-delay queue (diagnostics).
    #[must_use]
    pub fn delay(&self) -> &InputDelay {
        &self.delay
    }

    /// The disturbance source (diagnostics).
    #[must_use]
    pub fn disturbance(&self) -> &Disturbance {
        &self.disturbance
    }

    /// M_dist now [N·m].
    #[must_use]
    pub fn disturbance_nm(&self) -> f64 {
        self.disturbance.moment_nm(self.t_s)
    }

    /// Whether the reflex is on.
    #[must_use]
    pub fn reflex(&self) -> Option<&Reflex> {
        self.reflex.as_ref()
    }

    /// Advance `x` by `h_s` with `u` applied from now on (zero-order hold), splitting the step
    /// at every delayed input change and pulse corner inside it.
    pub(crate) fn step<const N: usize, D: Dynamics<N>>(
        &mut self,
        x: &mut [f64; N],
        u: &PlantInput,
        h_s: f64,
        dynamics: &D,
    ) {
        if !(h_s > 0.0 && h_s.is_finite()) {
            return;
        }
        self.delay.push(self.t_s, u);
        let t_end = self.t_s + h_s;
        self.disturbance.prepare(self.t_s, t_end);
        loop {
            self.delay.apply_due(self.t_s);
            let mut seg_end = t_end;
            if let Some(tc) = self.delay.next_change_s()
                && tc < seg_end - TIME_EPS_S
            {
                seg_end = tc;
            }
            if let Some(tb) = self.disturbance.next_breakpoint_s(self.t_s, seg_end) {
                seg_end = tb;
            }
            let input = self.delay.current();
            let env = Env {
                input,
                drive: dynamics.drive(input),
                lambda: self.fatigue.lambda(input.lambda_frequency_hz),
                fatigue: &self.fatigue,
                reflex: self.reflex.as_ref(),
                history: &self.history,
                disturbance: &self.disturbance,
            };
            rk4_step(x, self.t_s, seg_end - self.t_s, |t, s| {
                dynamics.deriv(&env, t, s)
            });
            self.t_s = seg_end;
            if seg_end >= t_end {
                break;
            }
        }
        self.delay.apply_due(self.t_s);
        if self.reflex.is_some() {
            self.history.record(self.t_s, x[QD]);
        }
    }
}
