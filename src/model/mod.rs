//! The simulated knee: plants, disturbances, the simulated goniometer, the integrator.
//!
//! Both plants share one equation of motion in radians (models.md §1):
//! `J·q̈ = M_g(q) + M_p(q, q̇) + M_a + M_sp + M_dist`, moments positive in flexion, so the
//! quadriceps moment `M_a` is ≤ 0. [`SimLeg`] bundles a plant with the seeded PRNG and the
//! simulated sensor chain (angle → volts → ADC counts) and is what the `sim` devices drive.
//!
//! Invariants: nothing allocates or does I/O after construction; the same configuration, seed
//! and inputs give bit-identical states on one build. Radians (`q_rad`) appear only in here;
//! everything leaving the room is in degrees.

mod riener;
mod sensor;

pub use riener::RienerPlant;
pub use sensor::{SensorReading, SimSensor};

use crate::config::{Config, PlantKind};
use crate::devices::SimTruth;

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
    /// Quadriceps moment [N·m] (≤ 0).
    pub active_moment_nm: f64,
    /// Passive elastic + viscous moment [N·m].
    pub passive_moment_nm: f64,
    /// Spastic reflex moment [N·m].
    pub spastic_moment_nm: f64,
    /// External / voluntary disturbance moment [N·m].
    pub disturbance_nm: f64,
    /// Mean activation of the stimulated muscles.
    pub activation: f64,
    /// Mean fitness of the stimulated muscles.
    pub fitness: f64,
}

/// Why a plant could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlantBuildError {
    /// The passive equilibrium could not be bracketed on [1.0, 1.9] rad.
    #[error(
        "the {plant} plant has no passive equilibrium between 57 and 109 deg; check the [leg] parameters"
    )]
    NoEquilibrium {
        /// Plant name.
        plant: &'static str,
    },
    /// A plant kind this build does not provide.
    #[error("leg.plant = \"{0}\" is not available in this build")]
    Unavailable(&'static str),
}

/// A knee plant with a fixed-step integrator.
pub trait Plant: Send {
    /// Advance by one step of `h_s` with inputs held constant.
    fn step(&mut self, u: &PlantInput, h_s: f64);
    /// The current state.
    fn output(&self) -> PlantOutput;
    /// Simulated time [s].
    fn time_s(&self) -> f64;
}

/// The simulated leg: a plant, its sensor chain and the one PRNG (models.md §10).
pub struct SimLeg {
    plant: Box<dyn Plant>,
    sensor: SimSensor,
    step_max_s: f64,
}

impl SimLeg {
    /// Build the leg of `cfg` (`[leg]`, `[subject]`, `[stimulator]`).
    pub fn new(cfg: &Config) -> Result<Self, PlantBuildError> {
        let plant: Box<dyn Plant> = match cfg.leg.plant {
            PlantKind::Riener => Box::new(RienerPlant::new(cfg)?),
            PlantKind::Thesis => return Err(PlantBuildError::Unavailable("thesis")),
        };
        Ok(Self {
            plant,
            sensor: SimSensor::new(cfg),
            step_max_s: cfg.leg.step_ms * 1e-3,
        })
    }

    /// Integrate over `dt_s` with `u` held, in equal sub-steps no longer than `leg.step_ms`.
    pub fn advance(&mut self, dt_s: f64, u: &PlantInput) {
        if dt_s.is_nan() || dt_s <= 0.0 {
            return;
        }
        let n = (dt_s / self.step_max_s).ceil().max(1.0);
        let h = dt_s / n;
        for _ in 0..(n as u64) {
            self.plant.step(u, h);
        }
    }

    /// Sample the simulated goniometer at the current time.
    pub fn read_sensor(&mut self, stimulating: bool) -> SensorReading {
        let out = self.plant.output();
        self.sensor
            .read(out.q_rad.to_degrees(), self.plant.time_s(), stimulating)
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
}
