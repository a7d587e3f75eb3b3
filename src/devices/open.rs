//! Opening the session's devices: the seam every driver plugs into (ros2_control's
//! `on_configure`/`on_activate`, split from the cyclic `read`/`write`).
//!
//! [`open`] takes a typed [`DevicePlan`] and returns the goniometer and the stimulator as
//! enums over every driver this build has ([`AnyGoniometer`], [`AnyStimulator`]): static
//! dispatch in the loop, one `match` per call, no allocation. Opening may block (ports,
//! handshakes); the cyclic calls never do. A kind this build has no driver for is a typed
//! [`DeviceOpenError`], said in one line.

use std::path::PathBuf;

use super::rehastim2::{Rehastim2, Rehastim2OpenError, Rehastim2Plan};
use super::serial_line::LineSettings;
use super::serial_line_gonio::{SerialLineGoniometer, SerialLineOpenError};
use super::sim::{self, SimGoniometer, SimPlan, SimStimulator};
use super::{
    FrameLog, GonioFault, Goniometer, LastResortStop, SampleBuf, SimTruth, StimFault, StimStatus,
    Stimulator,
};
use crate::config::{
    GoniometerConfig, GoniometerKind, MAX_CHANNELS, StimulatorConfig, StimulatorKind,
};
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
    /// Ports and settings of the hardware drivers.
    pub hardware: HardwarePlan,
}

/// What the hardware drivers need from `[goniometer]` and `[stimulator]`.
#[derive(Debug, Clone, PartialEq)]
pub struct HardwarePlan {
    /// `stimulator.port`.
    pub stim_port: Option<PathBuf>,
    /// `stimulator.channels`, one per record slot (0 = unused slot).
    pub stim_channels: [u8; MAX_CHANNELS],
    /// `stimulator.frequency_hz`.
    pub frequency_hz: f64,
    /// `goniometer.port`.
    pub gonio_port: Option<PathBuf>,
    /// `goniometer.baud`.
    pub gonio_baud: u32,
    /// The serial-line adapter's settings.
    pub gonio_line: LineSettings,
}

impl HardwarePlan {
    /// Take the hardware settings from a checked configuration.
    #[must_use]
    pub fn from_config(g: &GoniometerConfig, s: &StimulatorConfig) -> Self {
        let mut stim_channels = [0u8; MAX_CHANNELS];
        for (slot, &ch) in stim_channels.iter_mut().zip(&s.channels) {
            *slot = ch;
        }
        Self {
            stim_port: s.port.clone(),
            stim_channels,
            frequency_hz: s.frequency_hz,
            gonio_port: g.port.clone(),
            gonio_baud: g.baud,
            gonio_line: LineSettings {
                signal: g.signal,
                adc_bits: g.adc_bits,
                adc_vref_v: g.adc_vref_v,
                sample_rate_hz: g.sample_rate_hz,
            },
        }
    }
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
    /// A hardware device has no port configured.
    #[error("{0}.port is not set")]
    NoPort(&'static str),
    /// The goniometer did not open.
    #[error("goniometer.kind = \"serial-line\": {0}")]
    SerialLine(#[from] SerialLineOpenError),
    /// The stimulator did not open.
    #[error("stimulator.kind = \"rehastim2\": {0}")]
    Rehastim2(#[from] Rehastim2OpenError),
}

/// The session's goniometer, whichever driver it is. Variants stay inline (no heap pointer on
/// the rt path); the enum is built once per session, so its size does not matter.
#[allow(clippy::large_enum_variant)]
pub enum AnyGoniometer {
    /// The simulated leg's goniometer.
    Sim(SimGoniometer),
    /// Labelled lines on a serial port.
    SerialLine(SerialLineGoniometer),
}

/// The session's stimulator, whichever driver it is.
pub enum AnyStimulator {
    /// The simulated leg's stimulator.
    Sim(SimStimulator),
    /// Hasomed RehaStim2 (ScienceMode2).
    Rehastim2(Box<Rehastim2>),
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
        (G::SerialLine, S::Rehastim2) => {
            // The goniometer first: its open takes over a second (reset skip, rate
            // measurement), longer than the RehaStim2's 1.2 s watchdog, which would stop and
            // reset a stimulator opened before it. The stimulator's handshake comes last, right
            // before the loop feeds it.
            let h = &plan.hardware;
            let gonio = SerialLineGoniometer::open(
                h.gonio_port
                    .as_deref()
                    .ok_or(DeviceOpenError::NoPort("goniometer"))?,
                h.gonio_baud,
                h.gonio_line,
            )?;
            let stim = Rehastim2::open(
                h.stim_port
                    .as_deref()
                    .ok_or(DeviceOpenError::NoPort("stimulator"))?,
                Rehastim2Plan {
                    channels: h.stim_channels,
                    frequency_hz: h.frequency_hz,
                },
            )?;
            Ok((
                AnyGoniometer::SerialLine(gonio),
                AnyStimulator::Rehastim2(Box::new(stim)),
            ))
        }
        (G::SerialLine, s) => Err(DeviceOpenError::NoStimulatorDriver(s)),
        (g, _) => Err(DeviceOpenError::NoGoniometerDriver(g)),
    }
}

impl Goniometer for AnyGoniometer {
    fn poll(&mut self, now_ns: u64, out: &mut SampleBuf) -> Result<usize, GonioFault> {
        match self {
            AnyGoniometer::Sim(g) => g.poll(now_ns, out),
            AnyGoniometer::SerialLine(g) => g.poll(now_ns, out),
        }
    }

    fn sample_rate_hz(&self) -> f64 {
        match self {
            AnyGoniometer::Sim(g) => g.sample_rate_hz(),
            AnyGoniometer::SerialLine(g) => g.sample_rate_hz(),
        }
    }

    fn sim_truth(&self) -> Option<SimTruth> {
        match self {
            AnyGoniometer::Sim(g) => g.sim_truth(),
            AnyGoniometer::SerialLine(g) => g.sim_truth(),
        }
    }

    fn name(&self) -> &'static str {
        match self {
            AnyGoniometer::Sim(g) => g.name(),
            AnyGoniometer::SerialLine(g) => g.name(),
        }
    }
}

impl Stimulator for AnyStimulator {
    fn set_target(&mut self, pw: ApprovedPw) {
        match self {
            AnyStimulator::Sim(s) => s.set_target(pw),
            AnyStimulator::Rehastim2(s) => s.set_target(pw),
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
            AnyStimulator::Rehastim2(s) => s.poll(now_ns, loop_healthy, frames),
        }
    }

    fn stop(&mut self, now_ns: u64, frames: &mut FrameLog) -> Result<(), StimFault> {
        match self {
            AnyStimulator::Sim(s) => s.stop(now_ns, frames),
            AnyStimulator::Rehastim2(s) => s.stop(now_ns, frames),
        }
    }

    fn last_resort_stop(&self) -> Option<LastResortStop> {
        match self {
            AnyStimulator::Sim(s) => s.last_resort_stop(),
            AnyStimulator::Rehastim2(s) => s.last_resort_stop(),
        }
    }

    fn name(&self) -> &'static str {
        match self {
            AnyStimulator::Sim(s) => s.name(),
            AnyStimulator::Rehastim2(s) => s.name(),
        }
    }
}
