//! The per-tick step shared by `run`, `simulate` and replay: goniometer → conditioning →
//! controller → supervisor → stimulator → record. Only the clock and the devices differ
//! between the three; this function is the same.
//!
//! Invariants: `step` allocates nothing, takes no lock, logs nothing and never panics; every
//! stimulation command it sends was made by the supervisor.

use super::{OperatorCmd, TickRecord};
use crate::config::MAX_CHANNELS;
use crate::config::{Config, ConfigError};
use crate::control::{ControlInput, Controller, KneeState, PwRequest};
use crate::devices::{FrameLog, Goniometer, KneeSensor, SampleBuf, Stimulator};
use crate::safety::{FaultFlags, SafetyLimits, Sensed, StopKind, Supervisor, SupervisorState};

/// The parts one tick works on, built once before the loop starts.
pub struct Pipeline<G: Goniometer, S: Stimulator> {
    /// The goniometer adapter.
    pub gonio: G,
    /// The stimulator driver.
    pub stim: S,
    sensor: KneeSensor,
    controller: Box<dyn Controller>,
    supervisor: Supervisor,
    samples: SampleBuf,
    frames: FrameLog,
    channels: usize,
    current_ma: f32,
    frequency_hz: f32,
    dt_s: f64,
    deadman_ticks: u32,
    failed_ticks: u32,
    last_applied_pw_us: [f32; MAX_CHANNELS],
    started: bool,
}

impl<G: Goniometer, S: Stimulator> Pipeline<G, S> {
    /// Assemble the pipeline of `cfg` around opened devices and a built controller.
    pub fn new(
        cfg: &Config,
        gonio: G,
        stim: S,
        controller: Box<dyn Controller>,
        sample_rate_hz: f64,
    ) -> Result<Self, ConfigError> {
        let limits = SafetyLimits::from_config(cfg).map_err(|message| {
            ConfigError::new(
                crate::config::Location::WholeFile {
                    path: cfg.source.name.clone(),
                },
                Some("stimulator.kind".to_string()),
                crate::config::ConfigErrorKind::Referenced {
                    message: message.to_string(),
                },
            )
        })?;
        Ok(Self {
            gonio,
            stim,
            sensor: KneeSensor::new(&cfg.goniometer, sample_rate_hz),
            controller,
            supervisor: Supervisor::new(limits),
            samples: SampleBuf::default(),
            frames: FrameLog::default(),
            channels: cfg.stimulator.channels.len().min(MAX_CHANNELS),
            current_ma: cfg.stimulator.current_ma as f32,
            frequency_hz: cfg.stimulator.frequency_hz as f32,
            dt_s: cfg.loop_.period_s(),
            deadman_ticks: cfg.safety.deadman_ticks,
            failed_ticks: 0,
            last_applied_pw_us: [0.0; MAX_CHANNELS],
            started: false,
        })
    }

    /// The supervisor (state, faults, counters).
    #[must_use]
    pub fn supervisor(&self) -> &Supervisor {
        &self.supervisor
    }

    /// Latch a fault found outside the pipeline (loop overruns, heartbeat, recorder).
    pub fn latch(&mut self, fault_bits: u32) {
        self.supervisor.latch(fault_bits);
    }

    /// Ask for a stop; effective on the next step.
    pub fn request_stop(&mut self, kind: StopKind) {
        self.supervisor.request_stop(kind);
    }

    /// True once the supervisor holds output at zero for good.
    #[must_use]
    pub fn finished(&self) -> bool {
        self.supervisor.is_finished()
    }

    /// Run one tick at `now_ns` (time since session start) and fill `rec`.
    pub fn step(&mut self, tick: u64, now_ns: u64, cmd: OperatorCmd, rec: &mut TickRecord) {
        match cmd {
            OperatorCmd::Stop => self.supervisor.request_stop(StopKind::Normal),
            OperatorCmd::EmergencyStop => self.supervisor.request_stop(StopKind::Emergency),
            OperatorCmd::None => {}
        }

        // read
        self.samples.clear();
        let gonio_ok = match self.gonio.poll(now_ns, &mut self.samples) {
            Ok(_) => true,
            Err(_) => {
                self.supervisor.latch(FaultFlags::GONIOMETER);
                false
            }
        };
        let cond = self.sensor.update(now_ns, self.samples.as_mut_slice());

        // update
        let sensor_ok = gonio_ok && cond.accepted > 0 && cond.fault.is_none();
        let input = ControlInput {
            tick,
            t_ns: now_ns,
            dt_s: self.dt_s,
            angle_deg: cond.angle_deg,
            velocity_dps: cond.velocity_dps,
            sensor_ok,
            applied_pw_us: self.last_applied_pw_us,
        };
        if !self.started && cond.angle_deg.is_finite() {
            self.controller.reset(&KneeState {
                angle_deg: cond.angle_deg,
                velocity_dps: cond.velocity_dps,
            });
            self.started = true;
        }
        let mut req = PwRequest::zero();
        if self.started {
            self.controller.update(&input, &mut req);
        }
        for i in 0..MAX_CHANNELS {
            // Current and frequency are session settings (`[stimulator]`), not controller outputs.
            req.current_ma[i] = if i < self.channels && req.pw_us[i] > 0.0 {
                self.current_ma
            } else {
                0.0
            };
            if i >= self.channels {
                req.pw_us[i] = 0.0;
            }
        }
        req.frequency_hz = self.frequency_hz;

        // limit
        let sensed = Sensed {
            angle_deg: cond.angle_deg,
            sample_age_ns: cond.sample_age_ns,
            sensor_fault: cond.fault.is_some(),
        };
        let approved = self.supervisor.apply(&req, &sensed, tick);
        let applied_pw_us = approved.pw_us();
        let applied_current_ma = approved.current_ma();
        let applied_frequency_hz = approved.frequency_hz();

        // write
        self.frames.clear();
        self.stim.set_target(approved);
        let loop_healthy = sensor_ok && !self.supervisor.faults().any();
        let stim_ok = match self.stim.poll(now_ns, loop_healthy, &mut self.frames) {
            Ok(st) => st.healthy,
            Err(f) if f.is_emergency() => {
                self.supervisor.request_stop(StopKind::Emergency);
                false
            }
            Err(_) => {
                self.supervisor.latch(FaultFlags::STIMULATOR);
                false
            }
        };

        // deadman: fresh angle, healthy device, every tick (devices.md §5.2)
        if sensor_ok && stim_ok {
            self.failed_ticks = 0;
        } else {
            self.failed_ticks = self.failed_ticks.saturating_add(1);
            if self.failed_ticks >= self.deadman_ticks {
                self.supervisor.latch(FaultFlags::DEADMAN);
            }
        }
        self.last_applied_pw_us = applied_pw_us;

        // record
        let truth = self.gonio.sim_truth();
        rec.tick = tick;
        rec.t_ns = now_ns;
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
        rec.pw_us = applied_pw_us;
        rec.current_ma = applied_current_ma;
        rec.frequency_hz = applied_frequency_hz;
        rec.reference_deg = req.reference_deg;
        rec.active_moment_nm = truth.map_or(f64::NAN, |t| t.active_moment_nm);
        rec.true_angle_deg = truth.map_or(f64::NAN, |t| t.angle_deg);
        rec.fitness = truth.map_or(f64::NAN, |t| t.fitness);
        rec.fault_flags = self.supervisor.faults().0;
        rec.safety_events = self.supervisor.events().0;
        rec.controller_flags = req.flags;
        rec.controller_phase = req.phase as u8;
        rec.supervisor_state = self.supervisor.state() as u8;
        rec.operator = cmd;
        rec.samples = self.samples;
        rec.frames = self.frames;
        rec.cycle = req.cycle;
    }

    /// Send the device's Stop (the last frame of every exit path) and log it into `rec`.
    pub fn stop_device(&mut self, now_ns: u64, rec: &mut TickRecord) -> bool {
        // IMPORTANT: append, do not replace: this tick's zero-output frame is already in
        // `rec.frames` and must stay in `/fesd/stim/tx` before the Stop.
        self.frames.clear();
        let ok = self.stim.stop(now_ns, &mut self.frames).is_ok();
        rec.frames.append(&self.frames);
        ok
    }

    /// Supervisor state after the last step.
    #[must_use]
    pub fn state(&self) -> SupervisorState {
        self.supervisor.state()
    }
}
