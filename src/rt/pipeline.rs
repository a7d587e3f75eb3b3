//! The per-tick step shared by `run`, `simulate` and replay: goniometer → conditioning →
//! controller → supervisor → stimulator → record. Only the clock, the devices and where the
//! records go differ between the three; this function is the same.
//!
//! Invariants: `step` allocates nothing, takes no lock, logs nothing and never panics; every
//! stimulation command it sends was made by this pipeline's own supervisor on this tick (the
//! supervisor lives inside the pipeline, is built by it and is never handed out mutably).
//!
//! # What replay needs to reproduce a tick
//!
//! `step` is a deterministic function of the pipeline's state and of these inputs, and every
//! one of them is in the tick's [`TickRecord`] (and so in the recording):
//!
//! | input | where it comes from | recorded as |
//! |---|---|---|
//! | tick index and time | the loop's clock | `tick`, `t_ns` |
//! | operator command | signals, `fesd stop` | `operator` |
//! | the loop's own stop request | session end, ramp-down bound | `policy_stop` |
//! | fault bits found outside the step | heartbeat, recorder, loop stall | `external_faults` |
//! | goniometer samples, each with the adapter's status | `Goniometer::poll` | `samples` (`status`) |
//! | the goniometer's error, if any | `Goniometer::poll` | `gonio_fault` |
//! | the stimulator's answer to this tick | `Stimulator::poll` | `stim_healthy`, `stim_fault` |
//! | the conditioning's sample rate | `Goniometer::sample_rate_hz` at open | `fesd.session` |
//! | the configuration and every rule-base text | the session plan | `fesd.session` |
//!
//! Everything else the record holds (the conditioning's verdicts, angles, the controller's
//! request and phase, the approved output, faults, events, cycles) is an output that replay
//! recomputes and compares. The simulated leg's ground truth (`active_moment_nm`, ...) is
//! neither: it describes the plant, not the step.

use crate::config::{GoniometerConfig, MAX_CHANNELS};
use crate::control::{ControlInput, Controller, KneeState, PwRequest};
use crate::devices::{
    Conditioned, FrameLog, GonioFault, Goniometer, KneeSensor, LastResortStop, SampleBuf,
    StimFault, Stimulator,
};
use crate::safety::{
    FaultFlags, SafetyLimits, Sensed, StopKind, Supervisor, SupervisorState, TickTime,
};

use super::{OperatorCmd, TickRecord};

/// A tick is fresh when its newest valid sample is younger than this many of the adapter's
/// sample periods (plus one loop period of polling delay): one sample may be late or lost,
/// two in a row make the tick unhealthy for the deadman. In time, not ticks, so a goniometer
/// slower than the loop is not a fault by itself.
pub const FRESH_SAMPLE_PERIODS: f64 = 2.0;

/// The loop's own reason to stop, recorded as an input of the tick (`policy_stop`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[repr(u8)]
pub enum PolicyStop {
    /// None.
    #[default]
    None = 0,
    /// `session.duration_s` was reached: a normal stop.
    SessionEnd = 1,
    /// A normal stop took longer than its ramp can: escalated to an emergency stop.
    RampTimeout = 2,
}

impl PolicyStop {
    /// Every value with its snake_case name, in value order: the one table of these names.
    pub const ALL: [(PolicyStop, &'static str); 3] = [
        (PolicyStop::None, "none"),
        (PolicyStop::SessionEnd, "session_end"),
        (PolicyStop::RampTimeout, "ramp_timeout"),
    ];

    /// Decode a recorded value (unknown values read as none).
    #[must_use]
    pub fn from_u8(v: u8) -> Self {
        match v {
            1 => PolicyStop::SessionEnd,
            2 => PolicyStop::RampTimeout,
            _ => PolicyStop::None,
        }
    }
}

/// What reaches a tick from outside the devices: the replay inputs besides the samples and
/// the stimulator's answers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct StepInput {
    /// The operator's command seen on this tick.
    pub operator: OperatorCmd,
    /// The loop's own stop request on this tick.
    pub policy: PolicyStop,
    /// Fault bits found outside the step (heartbeat, recorder, loop stall) to latch before it.
    pub external_faults: u32,
}

/// Everything the pipeline needs besides its devices and controller: typed, checked, built
/// once by the session plan.
#[derive(Debug, Clone)]
pub struct PipelinePlan {
    /// Calibration, checks and filter of the knee angle.
    pub conditioning: GoniometerConfig,
    /// The supervisor's limits (device and subject caps already combined).
    pub limits: SafetyLimits,
    /// Configured channel slots (`stimulator.channels`).
    pub channels: usize,
    /// Stimulation current of every configured channel [mA] (`stimulator.current_ma`).
    pub current_ma: f32,
    /// Pulse frequency [Hz] (`stimulator.frequency_hz`).
    pub frequency_hz: f32,
    /// Loop period [ns].
    pub period_ns: u64,
}

/// The parts one tick works on, built once before the loop starts. The devices, the
/// supervisor and the controller are private: nothing reaches the stimulator except through
/// [`Pipeline::step`] and [`Pipeline::stop_device`].
///
/// ```compile_fail
/// fn bypass<G: fesd::devices::Goniometer, S: fesd::devices::Stimulator>(
///     p: &mut fesd::rt::Pipeline<G, S>,
/// ) -> &mut S {
///     &mut p.stim // private
/// }
/// ```
pub struct Pipeline<G: Goniometer, S: Stimulator> {
    gonio: G,
    stim: S,
    sensor: KneeSensor,
    controller: Box<dyn Controller>,
    supervisor: Supervisor,
    samples: SampleBuf,
    frames: FrameLog,
    channels: usize,
    current_ma: f32,
    frequency_hz: f32,
    dt_s: f64,
    period_ns: u64,
    fresh_ns: u64,
    last_applied_pw_us: [f32; MAX_CHANNELS],
    stim_healthy: bool,
    started: bool,
}

/// What the sensor half of a tick found.
struct SensorRead {
    cond: Conditioned,
    gonio_fault: Option<GonioFault>,
    fresh: bool,
}

impl<G: Goniometer, S: Stimulator> Pipeline<G, S> {
    /// Assemble the pipeline of `plan` around opened devices and a built controller. The
    /// conditioning's filters are designed for the goniometer's own sample rate.
    pub fn new(plan: &PipelinePlan, gonio: G, stim: S, controller: Box<dyn Controller>) -> Self {
        let sample_rate_hz = gonio.sample_rate_hz();
        let sample_period_ns = 1e9 / sample_rate_hz.max(1e-3);
        let fresh_ns = (FRESH_SAMPLE_PERIODS * sample_period_ns) as u64 + plan.period_ns;
        Self {
            gonio,
            stim,
            sensor: KneeSensor::new(&plan.conditioning, sample_rate_hz),
            controller,
            supervisor: Supervisor::new(plan.limits),
            samples: SampleBuf::default(),
            frames: FrameLog::default(),
            channels: plan.channels.min(MAX_CHANNELS),
            current_ma: plan.current_ma,
            frequency_hz: plan.frequency_hz,
            dt_s: plan.period_ns as f64 * 1e-9,
            period_ns: plan.period_ns,
            fresh_ns,
            last_applied_pw_us: [0.0; MAX_CHANNELS],
            stim_healthy: true,
            started: false,
        }
    }

    /// The loop period [ns].
    #[must_use]
    pub fn period_ns(&self) -> u64 {
        self.period_ns
    }

    /// The limits the supervisor enforces.
    #[must_use]
    pub fn limits(&self) -> &SafetyLimits {
        self.supervisor.limits()
    }

    /// Supervisor state after the last step.
    #[must_use]
    pub fn state(&self) -> SupervisorState {
        self.supervisor.state()
    }

    /// Latched faults.
    #[must_use]
    pub fn faults(&self) -> FaultFlags {
        self.supervisor.faults()
    }

    /// True once the supervisor holds output at zero for good.
    #[must_use]
    pub fn finished(&self) -> bool {
        self.supervisor.is_finished()
    }

    /// The goniometer's and the stimulator's driver names.
    #[must_use]
    pub fn device_names(&self) -> (&'static str, &'static str) {
        (self.gonio.name(), self.stim.name())
    }

    /// The goniometer's sample rate [Hz], which the conditioning was designed for.
    #[must_use]
    pub fn sample_rate_hz(&self) -> f64 {
        self.gonio.sample_rate_hz()
    }

    /// The stimulator's last-resort Stop, for the main thread (once, before the loop).
    #[must_use]
    pub fn last_resort_stop(&self) -> Option<LastResortStop> {
        self.stim.last_resort_stop()
    }

    /// Run one tick and fill `rec` with everything it read and did.
    pub fn step(&mut self, at: TickTime, input: &StepInput, rec: &mut TickRecord) {
        self.take_input(input);
        let read = self.read_sensor(at.t_ns);
        let req = self.control(at, &read);
        let sensed = Sensed {
            angle_deg: read.cond.raw_angle_deg,
            sample_age_ns: read.cond.sample_age_ns,
            sensor_fault: read.cond.fault.is_some(),
            healthy: read.fresh && read.gonio_fault.is_none() && self.stim_healthy,
        };
        let approved = self.supervisor.apply(&req, &sensed, at);
        rec.pw_us = approved.pw_us();
        rec.current_ma = approved.current_ma();
        rec.frequency_hz = approved.frequency_hz();
        self.last_applied_pw_us = rec.pw_us;

        self.frames.clear();
        self.stim.set_target(approved);
        let loop_healthy = sensed.healthy && !self.supervisor.faults().any();
        let stim = self.stim.poll(at.t_ns, loop_healthy, &mut self.frames);
        self.take_stim_answer(stim);

        self.record(at, input, &read, &req, stim, rec);
    }

    /// Stops and faults from outside the devices, before anything else on this tick.
    fn take_input(&mut self, input: &StepInput) {
        match input.operator {
            OperatorCmd::Stop => self.supervisor.request_stop(StopKind::Normal),
            OperatorCmd::EmergencyStop => self.supervisor.request_stop(StopKind::Emergency),
            OperatorCmd::None => {}
        }
        match input.policy {
            PolicyStop::SessionEnd => self.supervisor.request_stop(StopKind::Normal),
            PolicyStop::RampTimeout => self.supervisor.request_stop(StopKind::Emergency),
            PolicyStop::None => {}
        }
        if input.external_faults != 0 {
            self.supervisor.latch(input.external_faults);
        }
    }

    /// Drain the goniometer and condition its samples.
    fn read_sensor(&mut self, t_ns: u64) -> SensorRead {
        self.samples.clear();
        let gonio_fault = self.gonio.poll(t_ns, &mut self.samples).err();
        if gonio_fault.is_some() {
            self.supervisor.latch(FaultFlags::GONIOMETER);
        }
        let cond = self.sensor.update(t_ns, self.samples.as_mut_slice());
        let fresh = cond.fault.is_none() && cond.sample_age_ns <= self.fresh_ns;
        SensorRead {
            cond,
            gonio_fault,
            fresh,
        }
    }

    /// The controller's request, with the session's current and frequency filled in.
    fn control(&mut self, at: TickTime, read: &SensorRead) -> PwRequest {
        let cond = &read.cond;
        if !self.started && cond.angle_deg.is_finite() {
            self.controller.reset(&KneeState {
                angle_deg: cond.angle_deg,
                velocity_dps: cond.velocity_dps,
            });
            self.started = true;
        }
        let mut req = PwRequest::zero();
        if self.started {
            let input = ControlInput {
                tick: at.tick,
                t_ns: at.t_ns,
                dt_s: self.dt_s,
                angle_deg: cond.angle_deg,
                velocity_dps: cond.velocity_dps,
                sensor_ok: read.gonio_fault.is_none() && cond.accepted > 0 && cond.fault.is_none(),
                applied_pw_us: self.last_applied_pw_us,
            };
            self.controller.update(&input, &mut req);
            // A pulse width that is not a number is the controller failing, not a request for
            // "off": latch it so that the session ends and says why (the supervisor also
            // refuses the slot, so this tick's output is zero either way).
            if req.pw_us.iter().any(|p| !p.is_finite()) {
                self.supervisor.latch(FaultFlags::CONTROLLER);
            }
        }
        for i in 0..MAX_CHANNELS {
            // Current and frequency are session settings (`[stimulator]`), not controller outputs.
            if i >= self.channels {
                req.pw_us[i] = 0.0;
            }
            req.current_ma[i] = if req.pw_us[i] > 0.0 {
                self.current_ma
            } else {
                0.0
            };
        }
        req.frequency_hz = self.frequency_hz;
        req
    }

    /// The stimulator's answer: a fault latches (the emergency switch is an emergency stop),
    /// and an unhealthy answer counts towards the deadman on the next tick.
    fn take_stim_answer(&mut self, answer: Result<crate::devices::StimStatus, StimFault>) {
        self.stim_healthy = match answer {
            Ok(st) => st.healthy,
            Err(f) if f.is_emergency() => {
                self.supervisor.latch(FaultFlags::EMERGENCY_STOP);
                false
            }
            Err(_) => {
                self.supervisor.latch(FaultFlags::STIMULATOR);
                false
            }
        };
    }

    /// Fill the record: the tick's inputs, then its outputs (see the module doc).
    fn record(
        &self,
        at: TickTime,
        input: &StepInput,
        read: &SensorRead,
        req: &PwRequest,
        stim: Result<crate::devices::StimStatus, StimFault>,
        rec: &mut TickRecord,
    ) {
        let cond = &read.cond;
        rec.tick = at.tick;
        rec.t_ns = at.t_ns;
        rec.operator = input.operator;
        rec.policy_stop = input.policy;
        rec.external_faults = input.external_faults;
        rec.gonio_fault = read.gonio_fault.map_or(0, GonioFault::code);
        rec.stim_healthy = stim.is_ok_and(|s| s.healthy);
        rec.stim_fault = stim.err().map_or(0, StimFault::code);
        rec.samples = self.samples;
        rec.frames = self.frames;

        rec.knee_angle_deg = cond.angle_deg;
        rec.knee_velocity_dps = cond.velocity_dps;
        rec.raw_angle_deg = cond.raw_angle_deg;
        rec.sensor_raw = cond.raw_value;
        rec.sensor_age_ms = if cond.sample_age_ns == u64::MAX {
            f32::INFINITY
        } else {
            cond.sample_age_ns as f32 * 1e-6
        };
        rec.pw_cmd_us = req.pw_us;
        rec.reference_deg = req.reference_deg;
        rec.controller_flags = req.flags;
        rec.controller_phase = req.phase as u8;
        rec.cycle = req.cycle;
        rec.fault_flags = self.supervisor.faults().0;
        rec.safety_events = self.supervisor.events().0;
        rec.supervisor_state = self.supervisor.state() as u8;

        let truth = self.gonio.sim_truth();
        rec.active_moment_nm = truth.map_or(f64::NAN, |t| t.active_moment_nm);
        rec.true_angle_deg = truth.map_or(f64::NAN, |t| t.angle_deg);
        rec.fitness = truth.map_or(f64::NAN, |t| t.fitness);
    }

    /// Send the device's Stop (the last frame of every exit path) and log it into `rec`.
    /// Returns true when the device took it.
    pub fn stop_device(&mut self, t_ns: u64, rec: &mut TickRecord) -> bool {
        // IMPORTANT: append, do not replace: this tick's zero-output frame is already in
        // `rec.frames` and must stay in `/fesd/stim/tx` before the Stop.
        self.frames.clear();
        let ok = self.stim.stop(t_ns, &mut self.frames).is_ok();
        rec.frames.append(&self.frames);
        ok
    }
}
