//! Opening the session's devices: the seam every driver plugs into (ros2_control's
//! `on_configure`/`on_activate`, split from the cyclic `read`/`write`).
//!
//! [`open`] takes a typed [`DevicePlan`] and returns the goniometer and the stimulator as
//! enums over every driver this build has ([`AnyGoniometer`], [`AnyStimulator`]): static
//! dispatch in the loop, one `match` per call, no allocation. Opening may block (ports,
//! handshakes); the cyclic calls never do. A kind this build has no driver for is a typed
//! [`DeviceOpenError`], said in one line.

use super::sim::{self, SimGoniometer, SimPlan, SimStimulator};
use super::{
    FrameLog, GonioFault, Goniometer, LastResortStop, SampleBuf, SimTruth, StimFault, StimStatus,
    Stimulator,
};
use crate::config::{GoniometerKind, StimulatorKind};
use crate::model::PlantBuildError;
use crate::safety::ApprovedPw;

/// Which devices a session drives, with what they need to open.
#[derive(Debug, Clone, PartialEq)]
pub struct DevicePlan {
    /// `goniometer.kind`.
    pub goniometer: GoniometerKind,
    /// `stimulator.kind`.
    pub stimulator: StimulatorKind,
    /// The simulated leg, when either device is simulated (and for `simulate`).
    pub sim: SimPlan,
}

/// Why the devices could not be opened.
#[derive(Debug, thiserror::Error)]
pub enum DeviceOpenError {
    /// The simulated leg could not be built.
    #[error("the simulated leg cannot be built: {0}")]
    SimLeg(#[from] PlantBuildError),
    /// This build has no driver for the configured goniometer.
    #[error(
        "goniometer.kind = \"{}\": this build of fesd has no driver for it yet",
        .0.name()
    )]
    NoGoniometerDriver(GoniometerKind),
    /// This build has no driver for the configured stimulator.
    #[error(
        "stimulator.kind = \"{}\": this build of fesd has no driver for it yet",
        .0.name()
    )]
    NoStimulatorDriver(StimulatorKind),
    /// A real device paired with the simulated leg: a stimulator would drive nobody's knee
    /// while the controller watched a simulated one.
    #[error(
        "goniometer.kind = \"{}\" with stimulator.kind = \"{}\": a real device cannot be paired with the simulated leg in a session",
        .0.name(), .1.name()
    )]
    MixedWithSimulation(GoniometerKind, StimulatorKind),
}

/// The session's goniometer, whichever driver it is.
pub enum AnyGoniometer {
    /// The simulated leg's goniometer.
    Sim(SimGoniometer),
}

/// The session's stimulator, whichever driver it is.
pub enum AnyStimulator {
    /// The simulated leg's stimulator.
    Sim(SimStimulator),
}

/// Open the devices of `plan`.
pub fn open(plan: &DevicePlan) -> Result<(AnyGoniometer, AnyStimulator), DeviceOpenError> {
    use GoniometerKind as G;
    use StimulatorKind as S;
    match (plan.goniometer, plan.stimulator) {
        (G::Sim, S::Sim) => {
            let (g, s) = sim::pair(&plan.sim)?;
            Ok((AnyGoniometer::Sim(g), AnyStimulator::Sim(s)))
        }
        (g @ G::Sim, s) | (g, s @ S::Sim) => Err(DeviceOpenError::MixedWithSimulation(g, s)),
        (g, _) => Err(DeviceOpenError::NoGoniometerDriver(g)),
    }
}

impl Goniometer for AnyGoniometer {
    fn poll(&mut self, now_ns: u64, out: &mut SampleBuf) -> Result<usize, GonioFault> {
        match self {
            AnyGoniometer::Sim(g) => g.poll(now_ns, out),
        }
    }

    fn sample_rate_hz(&self) -> f64 {
        match self {
            AnyGoniometer::Sim(g) => g.sample_rate_hz(),
        }
    }

    fn sim_truth(&self) -> Option<SimTruth> {
        match self {
            AnyGoniometer::Sim(g) => g.sim_truth(),
        }
    }

    fn name(&self) -> &'static str {
        match self {
            AnyGoniometer::Sim(g) => g.name(),
        }
    }
}

impl Stimulator for AnyStimulator {
    fn set_target(&mut self, pw: ApprovedPw) {
        match self {
            AnyStimulator::Sim(s) => s.set_target(pw),
        }
    }

    fn poll(
        &mut self,
        now_ns: u64,
        loop_healthy: bool,
        frames: &mut FrameLog,
    ) -> Result<StimStatus, StimFault> {
        match self {
            AnyStimulator::Sim(s) => s.poll(now_ns, loop_healthy, frames),
        }
    }

    fn stop(&mut self, now_ns: u64, frames: &mut FrameLog) -> Result<(), StimFault> {
        match self {
            AnyStimulator::Sim(s) => s.stop(now_ns, frames),
        }
    }

    fn last_resort_stop(&self) -> Option<LastResortStop> {
        match self {
            AnyStimulator::Sim(s) => s.last_resort_stop(),
        }
    }

    fn name(&self) -> &'static str {
        match self {
            AnyStimulator::Sim(s) => s.name(),
        }
    }
}
