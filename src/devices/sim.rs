//! The simulated leg behind the device traits (ros2_control's mock `GenericSystem`).
//!
//! [`SimStimulator`] stores the newest approved command in a [`SimLink`] (atomics, no lock);
//! [`SimGoniometer`] owns the [`SimLeg`]: on each poll it integrates the leg from its last poll
//! to `now_ns` with the command held (zero-order hold), then samples the simulated goniometer.
//! On a virtual clock this makes `simulate` exact and deterministic; on the wall clock of
//! `fesd run` the leg simply follows real time.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};

use super::{
    FrameLog, GonioFault, Goniometer, RawSample, SampleBuf, SampleStatus, SimTruth, StimFault,
    StimStatus, Stimulator,
};
use crate::config::MAX_CHANNELS;
use crate::model::{LegPlan, PlantBuildError, PlantInput, SimLeg};
use crate::safety::ApprovedPw;

/// The command the simulated stimulator applies, shared with the simulated leg.
#[derive(Debug, Default)]
pub struct SimLink {
    pw_us: [AtomicU32; MAX_CHANNELS],
    current_ma: [AtomicU32; MAX_CHANNELS],
    frequency_hz: AtomicU32,
    stopped: AtomicBool,
}

impl SimLink {
    fn store(&self, pw: &ApprovedPw) {
        for i in 0..MAX_CHANNELS {
            self.pw_us[i].store(pw.pw_us()[i].to_bits(), Ordering::Relaxed);
            self.current_ma[i].store(pw.current_ma()[i].to_bits(), Ordering::Relaxed);
        }
        self.frequency_hz
            .store(pw.frequency_hz().to_bits(), Ordering::Relaxed);
    }

    fn input(&self, slot: usize) -> PlantInput {
        if self.stopped.load(Ordering::Relaxed) {
            return PlantInput::default();
        }
        PlantInput {
            pw_us: f64::from(f32::from_bits(self.pw_us[slot].load(Ordering::Relaxed))),
            current_ma: f64::from(f32::from_bits(
                self.current_ma[slot].load(Ordering::Relaxed),
            )),
            frequency_hz: f64::from(f32::from_bits(self.frequency_hz.load(Ordering::Relaxed))),
        }
    }
}

/// The simulated goniometer: owns the leg.
pub struct SimGoniometer {
    leg: SimLeg,
    link: Arc<SimLink>,
    quad_slot: usize,
    last_ns: Option<u64>,
    seq: u32,
    rate_hz: f64,
}

/// The simulated stimulator: hands the approved command to the leg.
pub struct SimStimulator {
    link: Arc<SimLink>,
}

/// What the simulated devices are built from.
#[derive(Debug, Clone, PartialEq)]
pub struct SimPlan {
    /// The leg.
    pub leg: LegPlan,
    /// The channel slot whose stimulation reaches the quadriceps (`leg.quadriceps_channel`).
    pub quadriceps_slot: usize,
    /// The simulated adapter samples once per poll, i.e. per tick: the loop rate [Hz].
    pub sample_rate_hz: f64,
}

/// Build the simulated leg's goniometer and stimulator pair of `plan`.
pub fn pair(plan: &SimPlan) -> Result<(SimGoniometer, SimStimulator), PlantBuildError> {
    let link = Arc::new(SimLink::default());
    let leg = SimLeg::new(&plan.leg)?;
    let gonio = SimGoniometer {
        leg,
        link: Arc::clone(&link),
        quad_slot: plan.quadriceps_slot,
        last_ns: None,
        seq: 0,
        rate_hz: plan.sample_rate_hz,
    };
    Ok((gonio, SimStimulator { link }))
}

impl SimGoniometer {}

impl Goniometer for SimGoniometer {
    fn poll(&mut self, now_ns: u64, out: &mut SampleBuf) -> Result<usize, GonioFault> {
        let input = self.link.input(self.quad_slot);
        if let Some(last) = self.last_ns {
            let dt_s = now_ns.saturating_sub(last) as f64 * 1e-9;
            self.leg.advance(dt_s, &input);
        }
        // A late wake-up in wall-clock mode still yields one sample: the adapter samples at
        // the poll instant, like a DAQ read.
        self.last_ns = Some(now_ns);
        let stimulating = input.pw_us > 0.0 && input.current_ma > 0.0;
        let r = self.leg.read_sensor(stimulating);
        if r.lost {
            return Ok(0);
        }
        // A frozen sensor repeats its last sample, device counter and time included, which
        // every adapter rejects as stale (devices.md §4.2): the supervisor then sees no valid
        // sample and stops stimulation when safety.sensor_timeout_ms runs out.
        if !r.stuck {
            self.seq = self.seq.wrapping_add(1);
        }
        out.push(RawSample {
            t_host_ns: now_ns,
            raw: f64::from(r.counts),
            volts: r.volts,
            seq: self.seq,
            t_dev_us: 0,
            status: if r.stuck {
                SampleStatus::Stale
            } else {
                SampleStatus::Ok
            },
            ..RawSample::default()
        });
        Ok(1)
    }

    /// One sample per poll, and the loop polls once per tick.
    fn sample_rate_hz(&self) -> f64 {
        self.rate_hz
    }

    fn sim_truth(&self) -> Option<SimTruth> {
        Some(self.leg.truth())
    }

    fn name(&self) -> &'static str {
        "sim"
    }
}

impl Stimulator for SimStimulator {
    fn set_target(&mut self, pw: ApprovedPw) {
        self.link.store(&pw);
    }

    fn poll(
        &mut self,
        _now_ns: u64,
        _loop_healthy: bool,
        _frames: &mut FrameLog,
    ) -> Result<StimStatus, StimFault> {
        Ok(StimStatus { healthy: true })
    }

    fn stop(&mut self, _now_ns: u64, _frames: &mut FrameLog) -> Result<(), StimFault> {
        self.link.store(&ApprovedPw::zero(0));
        self.link.stopped.store(true, Ordering::Relaxed);
        Ok(())
    }

    fn name(&self) -> &'static str {
        "sim"
    }
}
