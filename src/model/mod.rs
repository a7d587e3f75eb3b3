//! The simulated knee: plants, disturbances, the simulated goniometer, the integrator.
//!
//! Both plants share one equation of motion in radians (models.md §1):
//! `J·q̈ = M_g(q) + M_p(q, q̇) + M_a + M_sp + M_dist`, moments positive in flexion, so the
//! quadriceps moment `M_a` is ≤ 0. [`RienerPlant`] is the Riener & Fuhr muscle model (§2, the
//! default and the simulation ground truth); [`ThesisPlant`] is the Kane + fuzzy model of the
//! thesis (§3). Both implement [`Plant`]: one RK4 step of at most `leg.step_ms` with the applied
//! (undelayed) stimulation input held; the plant delays the input itself. [`SimLeg`] bundles
//! the configured plant with the simulated sensor chain (angle → volts → ADC counts) and is
//! what the `sim` devices drive; [`analysis`] has the pendulum-test figures.
//!
//! Invariants: nothing allocates or does I/O after construction; the same configuration, seed
//! and inputs give bit-identical states on one build. Radians (`q_rad`) appear only in here;
//! everything leaving the room through [`SimLeg`] is in degrees.

pub mod analysis;
pub mod anthropometry;
mod core;
mod delay;
mod disturbance;
mod fatigue;
pub mod grid_fis;
mod history;
pub mod integrator;
pub mod riener;
pub mod rng;
mod sensor;
mod spasticity;
pub mod thesis;

pub use self::core::Core;
pub use delay::{DelayedInput, InputDelay, TIME_EPS_S};
pub use disturbance::{Disturbance, Pulse};
pub use fatigue::Fatigue;
pub use riener::{RienerModel, RienerPlant};
pub use sensor::{SensorReading, SimSensor};
pub use spasticity::Reflex;
pub use thesis::{ThesisModel, ThesisPlant};

use crate::config::{Calibration, LegConfig, PlantKind, SubjectConfig};

/// What the simulated leg is built from: the typed sections of a session's configuration
/// that describe the subject's leg (the session plan fills it; nothing here reads a file).
#[derive(Debug, Clone, PartialEq)]
pub struct LegPlan {
    /// `[leg]`: plant, parameters, fatigue, spasticity, sensor chain, seed.
    pub leg: LegConfig,
    /// `[subject]`: the anthropometry the plants are scaled to.
    pub subject: SubjectConfig,
    /// `stimulator.frequency_hz` [Hz]: the thesis plant's active-model collocation uses it.
    pub stimulator_frequency_hz: f64,
    /// `goniometer.calibration`: the simulated sensor inverts it (angle → volts).
    pub calibration: Calibration,
}

#[cfg(test)]
impl LegPlan {
    /// The leg of a whole configuration, as the session plan builds it (unit tests only).
    pub(crate) fn of_config(cfg: &crate::config::Config) -> Self {
        Self {
            leg: cfg.leg.clone(),
            subject: cfg.subject.clone(),
            stimulator_frequency_hz: cfg.stimulator.frequency_hz,
            calibration: cfg.goniometer.calibration.clone(),
        }
    }
}

/// Ground truth of the simulated leg (what a real session cannot know).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SimTruth {
    /// True knee angle [deg].
    pub angle_deg: f64,
    /// True knee velocity [deg/s].
    pub velocity_dps: f64,
    /// Quadriceps moment [N·m] (≤ 0, extension).
    pub active_moment_nm: f64,
    /// Spastic reflex moment [N·m].
    pub spastic_moment_nm: f64,
    /// External / voluntary disturbance moment [N·m].
    pub disturbance_nm: f64,
    /// Mean muscle fitness in [fit_min, 1].
    pub fitness: f64,
    /// Mean muscle activation in [0, 1].
    pub activation: f64,
}

/// Gravitational acceleration [m/s²] (models.md §2.5).
pub const GRAVITY_M_S2: f64 = 9.81;
/// Bracket of the passive-equilibrium bisection [rad] (models.md §1).
pub const EQUILIBRIUM_BRACKET_RAD: [f64; 2] = [1.0, 1.9];
/// Bisection halvings: the bracket shrinks below one ulp of q long before this.
const BISECTION_ITERATIONS: u32 = 200;
/// How long a pulse's artefact lasts on the goniometer signal [s]: a surface-stimulation
/// artefact and the amplifier's recovery last about a millisecond `[reconstructed]`.
pub const ARTEFACT_WINDOW_S: f64 = 1e-3;

/// The root of `f` on [`EQUILIBRIUM_BRACKET_RAD`] by bisection, or `None` when `f` does not
/// change sign there. Deterministic: the same `f` gives the same bits.
pub fn bisect_equilibrium(f: impl Fn(f64) -> f64) -> Option<f64> {
    let [mut lo, mut hi] = EQUILIBRIUM_BRACKET_RAD;
    let (f_lo, f_hi) = (f(lo), f(hi));
    if !(f_lo.is_finite() && f_hi.is_finite()) || f_lo.signum() == f_hi.signum() {
        return None;
    }
    for _ in 0..BISECTION_ITERATIONS {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if f(mid).signum() == f_lo.signum() {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Some(0.5 * (lo + hi))
}

/// Inputs held constant over a step (zero-order hold).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlantInput {
    /// Quadriceps pulse width applied after the supervisor [µs].
    pub pw_us: f64,
    /// Pulse frequency [Hz].
    pub frequency_hz: f64,
    /// Current [mA]; 0 means no stimulation.
    pub current_ma: f64,
}

/// The observable state of a plant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlantOutput {
    /// Knee angle [rad] (0 = full extension, positive = flexion).
    pub q_rad: f64,
    /// Knee angular velocity [rad/s].
    pub qd_rad_s: f64,
    /// Quadriceps moment [N·m] (≤ 0), fatigue included.
    pub active_moment_nm: f64,
    /// Passive elastic + viscous moment [N·m].
    pub passive_moment_nm: f64,
    /// Gravity moment [N·m].
    pub gravity_moment_nm: f64,
    /// Spastic reflex moment [N·m] (≤ 0).
    pub spastic_moment_nm: f64,
    /// External / voluntary disturbance moment [N·m].
    pub disturbance_nm: f64,
    /// Mean activation of the stimulated muscles in [0, 1].
    pub activation: f64,
    /// Mean force factor from fatigue in [0, 1] (fitness, or the exponential law's gain).
    pub fitness: f64,
    /// Activation per stimulated muscle (RF, VA; the thesis plant has one, reported twice).
    pub muscle_activation: [f64; 2],
    /// Force factor from fatigue per stimulated muscle (RF, VA).
    pub muscle_fitness: [f64; 2],
}

/// Why a plant could not be built.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum PlantBuildError {
    /// The passive equilibrium could not be bracketed on [1.0, 1.9] rad.
    #[error(
        "the {plant} plant has no passive equilibrium between 57 and 109 deg; check the [leg] parameters"
    )]
    NoEquilibrium {
        /// Plant name.
        plant: &'static str,
    },
    /// A parameter set the plant cannot use.
    #[error("the {plant} plant cannot use its {reason}; check [leg.{plant}]")]
    Degenerate {
        /// Plant name.
        plant: &'static str,
        /// What is wrong.
        reason: &'static str,
    },
}

/// A knee plant with a fixed-step integrator.
pub trait Plant: Send {
    /// Advance by one RK4 step of `h_s` with the applied input `u` held; the plant delays it
    /// by its activation delay and splits the step where the delayed input changes.
    fn step(&mut self, u: &PlantInput, h_s: f64);
    /// The current state.
    fn output(&self) -> PlantOutput;
    /// Simulated time [s].
    fn time_s(&self) -> f64;
    /// The passive equilibrium angle [rad], found at construction.
    fn passive_equilibrium_rad(&self) -> f64;
    /// Restart at time 0 from angle `q_rad` and velocity `qd_rad_s`, at rest otherwise
    /// (activations 0, fitness 1, nothing pending, disturbance source restarted).
    fn reset(&mut self, q_rad: f64, qd_rad_s: f64);
    /// Which plant this is.
    fn kind(&self) -> PlantKind;
    /// Inertia about the knee J [kg·m²].
    fn inertia_kgm2(&self) -> f64;

    /// Integrate over `dt_s` with `u` held, in n = ceil(dt / h_max) equal RK4 substeps
    /// (models.md §1): the way to step a plant by a loop tick or a recording's sample period.
    fn advance(&mut self, u: &PlantInput, dt_s: f64, h_max_s: f64) {
        if !(dt_s > 0.0 && dt_s.is_finite() && h_max_s > 0.0) {
            return;
        }
        let n = integrator::substeps(dt_s, h_max_s);
        let h = dt_s / n as f64;
        for _ in 0..n {
            self.step(u, h);
        }
    }
}

/// The configured plant, without dynamic dispatch.
// One long-lived value per leg: the size difference between the plants does not matter.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone)]
pub enum AnyPlant {
    /// `leg.plant = "riener"`.
    Riener(RienerPlant),
    /// `leg.plant = "thesis"`.
    Thesis(ThesisPlant),
}

impl AnyPlant {
    /// The plant of `plan.leg.plant`.
    pub fn new(plan: &LegPlan) -> Result<Self, PlantBuildError> {
        Ok(match plan.leg.plant {
            PlantKind::Riener => AnyPlant::Riener(RienerPlant::new(plan)?),
            PlantKind::Thesis => AnyPlant::Thesis(ThesisPlant::new(plan)?),
        })
    }

    /// The shared machinery (delay queue, disturbances).
    #[must_use]
    pub fn core(&self) -> &Core {
        match self {
            AnyPlant::Riener(p) => p.core(),
            AnyPlant::Thesis(p) => p.core(),
        }
    }

    /// Mutable shared machinery (to install a disturbance schedule in tests and tools).
    pub fn core_mut(&mut self) -> &mut Core {
        match self {
            AnyPlant::Riener(p) => p.core_mut(),
            AnyPlant::Thesis(p) => p.core_mut(),
        }
    }
}

macro_rules! dispatch {
    ($self:ident, $p:ident => $e:expr) => {
        match $self {
            AnyPlant::Riener($p) => $e,
            AnyPlant::Thesis($p) => $e,
        }
    };
}

impl Plant for AnyPlant {
    fn step(&mut self, u: &PlantInput, h_s: f64) {
        dispatch!(self, p => p.step(u, h_s));
    }
    fn output(&self) -> PlantOutput {
        dispatch!(self, p => p.output())
    }
    fn time_s(&self) -> f64 {
        dispatch!(self, p => p.time_s())
    }
    fn passive_equilibrium_rad(&self) -> f64 {
        dispatch!(self, p => p.passive_equilibrium_rad())
    }
    fn reset(&mut self, q_rad: f64, qd_rad_s: f64) {
        dispatch!(self, p => p.reset(q_rad, qd_rad_s));
    }
    fn kind(&self) -> PlantKind {
        dispatch!(self, p => p.kind())
    }
    fn inertia_kgm2(&self) -> f64 {
        dispatch!(self, p => p.inertia_kgm2())
    }
}

/// Tracks when the stimulator fires, for the artefact on coinciding goniometer samples: the
/// first pulse of a train at its onset, then one every 1/f.
#[derive(Debug, Clone, Copy)]
struct PulseClock {
    on: bool,
    period_s: f64,
    last_s: f64,
    next_s: f64,
}

impl PulseClock {
    fn new() -> Self {
        Self {
            on: false,
            period_s: 0.0,
            last_s: f64::NEG_INFINITY,
            next_s: f64::INFINITY,
        }
    }

    fn advance(&mut self, t0_s: f64, t1_s: f64, u: &PlantInput) {
        if !u.is_stimulating() {
            self.on = false;
            return;
        }
        let period_s = 1.0 / u.frequency_hz;
        if !self.on {
            self.on = true;
            self.last_s = t0_s;
            self.next_s = t0_s + period_s;
        } else if period_s != self.period_s {
            self.next_s = self.last_s + period_s;
        }
        self.period_s = period_s;
        if self.next_s <= t1_s + TIME_EPS_S {
            // Jump over every pulse in (next, t1] at once: the cost does not grow with f.
            let k = ((t1_s + TIME_EPS_S - self.next_s) / period_s).floor();
            self.last_s = self.next_s + k * period_s;
            self.next_s = self.last_s + period_s;
        }
    }

    fn coincides(&self, t_s: f64) -> bool {
        self.on && t_s - self.last_s < ARTEFACT_WINDOW_S - TIME_EPS_S
    }
}

/// The simulated leg: the configured plant and its sensor chain (models.md §10).
pub struct SimLeg {
    plant: AnyPlant,
    sensor: SimSensor,
    step_max_s: f64,
    pulses: PulseClock,
}

impl SimLeg {
    /// Build the leg of `plan`.
    pub fn new(plan: &LegPlan) -> Result<Self, PlantBuildError> {
        Ok(Self {
            plant: AnyPlant::new(plan)?,
            sensor: SimSensor::new(plan),
            step_max_s: plan.leg.step_ms * 1e-3,
            pulses: PulseClock::new(),
        })
    }

    /// Integrate over `dt_s` with `u` held, in n = ceil(dt / leg.step_ms) equal substeps.
    pub fn advance(&mut self, dt_s: f64, u: &PlantInput) {
        if !(dt_s > 0.0 && dt_s.is_finite()) {
            return;
        }
        let t0 = self.plant.time_s();
        self.plant.advance(u, dt_s, self.step_max_s);
        self.pulses.advance(t0, self.plant.time_s(), u);
    }

    /// Sample the simulated goniometer at the current time. `stimulating` says pulses are being
    /// delivered; the stimulation artefact is added only to a sample within
    /// [`ARTEFACT_WINDOW_S`] after a pulse of the train passed to [`SimLeg::advance`].
    pub fn read_sensor(&mut self, stimulating: bool) -> SensorReading {
        let t = self.plant.time_s();
        let on_pulse = stimulating && self.pulses.coincides(t);
        let out = self.plant.output();
        self.sensor.read(out.q_rad.to_degrees(), t, on_pulse)
    }

    /// Ground truth for telemetry and tests.
    #[must_use]
    pub fn truth(&self) -> SimTruth {
        let o = self.plant.output();
        SimTruth {
            angle_deg: o.q_rad.to_degrees(),
            velocity_dps: o.qd_rad_s.to_degrees(),
            active_moment_nm: o.active_moment_nm,
            spastic_moment_nm: o.spastic_moment_nm,
            disturbance_nm: o.disturbance_nm,
            fitness: o.fitness,
            activation: o.activation,
        }
    }

    /// Simulated time [s].
    #[must_use]
    pub fn time_s(&self) -> f64 {
        self.plant.time_s()
    }

    /// The plant (full state, for tests and analysis).
    #[must_use]
    pub fn plant(&self) -> &AnyPlant {
        &self.plant
    }

    /// The plant, mutable (to install a disturbance schedule in tests and tools).
    pub fn plant_mut(&mut self) -> &mut AnyPlant {
        &mut self.plant
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg(extra: &str) -> LegPlan {
        LegPlan::of_config(
            &crate::config::Config::from_text(
                &format!("[subject]\nid = \"t\"\n{extra}"),
                "t.toml",
                std::path::Path::new("."),
                &[],
            )
            .expect("valid"),
        )
    }

    #[test]
    fn bisection_finds_a_root_and_refuses_a_bracket_without_one() {
        let q = bisect_equilibrium(|q| q - 1.234).expect("root");
        assert!((q - 1.234).abs() < 1e-15);
        assert_eq!(bisect_equilibrium(|q| q + 1.0), None);
        assert_eq!(bisect_equilibrium(|_| f64::NAN), None);
    }

    #[test]
    fn both_plants_build_from_the_demo_and_start_where_configured() {
        for plant in ["riener", "thesis"] {
            let c = cfg(&format!(
                "[leg]\nplant = \"{plant}\"\ninitial_angle_deg = 10.0\n"
            ));
            let leg = SimLeg::new(&c).expect("leg");
            assert!((leg.truth().angle_deg - 10.0).abs() < 1e-12, "{plant}");
            assert_eq!(leg.plant().kind().name(), plant);
        }
    }

    #[test]
    fn a_tick_is_split_into_equal_substeps_that_end_exactly_on_the_tick() {
        let c = cfg("[leg]\nstep_ms = 1.0\n");
        let mut leg = SimLeg::new(&c).expect("leg");
        leg.advance(0.01, &PlantInput::default());
        assert!((leg.time_s() - 0.01).abs() < 1e-15);
        leg.advance(0.0, &PlantInput::default());
        leg.advance(f64::NAN, &PlantInput::default());
        assert!((leg.time_s() - 0.01).abs() < 1e-15);
    }

    #[test]
    fn the_artefact_appears_only_on_samples_that_coincide_with_a_pulse() {
        // 100 Hz sampling, 20 Hz pulses from the onset: every 5th sample coincides.
        let c = cfg("[leg]\nnoise_deg = 0.0\n[leg.sensor]\nartefact_deg = 10.0\n");
        let mut leg = SimLeg::new(&c).expect("leg");
        let u = PlantInput {
            pw_us: 50.0, // below threshold: no motion, only the artefact
            frequency_hz: 20.0,
            current_ma: 40.0,
        };
        let base = leg.read_sensor(false).counts;
        let mut hits = Vec::new();
        for k in 1..=20 {
            leg.advance(0.01, &u);
            let r = leg.read_sensor(true);
            if r.counts > base + 100 {
                hits.push(k);
            }
        }
        assert_eq!(hits, vec![5, 10, 15, 20]);
        // Without pulses nothing is added.
        leg.advance(0.01, &PlantInput::default());
        assert!(leg.read_sensor(false).counts <= base + 1);
    }
}
