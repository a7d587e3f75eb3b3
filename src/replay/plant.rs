//! `fesd replay --mode plant`: the simulated leg driven by the recorded stimulation, its knee
//! angle compared with the recorded one (architecture.md §4; the thesis's model validation,
//! its figures 4.18 and 4.24).
//!
//! The leg is the recorded configuration's (`leg.*`, changed by `--set`, e.g.
//! `--set leg.plant=thesis`). Each recorded tick, as `fesd simulate` does it: the leg is
//! integrated from the previous tick to this one with the previous tick's applied command held
//! (zero-order hold, as the simulated stimulator applies it), its simulated goniometer is read
//! and conditioned by the recorded `[goniometer]` settings, and that filtered angle is compared
//! with the recorded filtered angle (`knee_angle_deg`): like with like, the sensor chain
//! included. The same plant with the same parameters and seed gives the recorded angle back.
//!
//! Figures: RMS and largest absolute difference over every tick where both angles exist, and
//! per recorded swing cycle the peak extension (smallest angle) of each.
//!
//! Must not: hold the recording in memory (it is streamed; only one row per cycle is kept).

use std::path::Path;

use crate::devices::{KneeSensor, RawSample, SampleBuf, SampleStatus};
use crate::model::{PlantInput, SimLeg};

use super::recording::{RecordingEnd, SessionMeta};
use super::stream::{TickReadError, TickStream};
use super::verify::{ReplayError, replay_config, replay_plan};

/// Peak extension of one recorded swing cycle, recorded and simulated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CyclePeak {
    /// Cycle index (as recorded).
    pub cycle: u32,
    /// Smallest recorded angle in the cycle [deg].
    pub recorded_deg: f64,
    /// Smallest simulated angle in the same ticks [deg].
    pub simulated_deg: f64,
}

impl CyclePeak {
    /// Simulated minus recorded peak [deg].
    #[must_use]
    pub fn error_deg(&self) -> f64 {
        self.simulated_deg - self.recorded_deg
    }
}

/// What a plant replay found.
#[derive(Debug, Clone, PartialEq)]
pub struct PlantOutcome {
    /// The recording's session metadata.
    pub session: SessionMeta,
    /// The plant simulated (`leg.plant` after overrides).
    pub plant: &'static str,
    /// Ticks replayed.
    pub ticks: u64,
    /// Ticks where both angles exist (the RMS is over these).
    pub compared: u64,
    /// Recorded time covered [s].
    pub recorded_s: f64,
    /// RMS of simulated minus recorded angle [deg].
    pub rms_deg: f64,
    /// Largest absolute difference [deg].
    pub max_abs_deg: f64,
    /// Per recorded cycle, the peak extensions.
    pub cycles: Vec<CyclePeak>,
    /// How the readable part of the recording ended.
    pub end: RecordingEnd,
    /// A recorded tick that could not be read, which ended the replay there.
    pub read_error: Option<TickReadError>,
}

/// The simulated goniometer's sample, as `devices::sim` makes it.
struct SimSampler {
    seq: u32,
}

impl SimSampler {
    fn sample(&mut self, leg: &mut SimLeg, t_ns: u64, stimulating: bool, out: &mut SampleBuf) {
        let r = leg.read_sensor(stimulating);
        if r.lost {
            return;
        }
        if !r.stuck {
            self.seq = self.seq.wrapping_add(1);
        }
        out.push(RawSample {
            t_host_ns: t_ns,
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
    }
}

/// Replay the recorded stimulation at `path` on the simulated leg (see the module doc).
pub fn plant(path: &Path, overrides: &[String]) -> Result<PlantOutcome, ReplayError> {
    let (mut stream, session) = TickStream::open(path)?;
    let cfg = replay_config(path, &session, overrides)?;
    let plan = replay_plan(&cfg, &session, overrides)?;
    let sim = &plan.devices.sim;
    let mut leg = SimLeg::new(&sim.leg).map_err(ReplayError::Leg)?;
    let mut sensor = KneeSensor::new(&plan.pipeline.conditioning, sim.sample_rate_hz);
    let mut sampler = SimSampler { seq: 0 };
    let slot = sim.quadriceps_slot;

    let mut held = PlantInput::default();
    let mut last_t_ns: Option<u64> = None;
    let (mut ticks, mut compared) = (0u64, 0u64);
    let (mut sum_sq, mut max_abs) = (0.0f64, 0.0f64);
    let (mut rec_min, mut sim_min) = (f64::INFINITY, f64::INFINITY);
    let mut cycles = Vec::new();
    let mut read_error = None;
    let mut buf = SampleBuf::default();
    loop {
        let t = match stream.next_tick() {
            Ok(Some(t)) => t,
            Ok(None) => break,
            Err(e) => {
                read_error = Some(e);
                break;
            }
        };
        let st = &t.state;
        if let Some(last) = last_t_ns {
            leg.advance(st.t_ns.saturating_sub(last) as f64 * 1e-9, &held);
        }
        last_t_ns = Some(st.t_ns);
        buf.clear();
        let stimulating = held.pw_us > 0.0 && held.current_ma > 0.0;
        sampler.sample(&mut leg, st.t_ns, stimulating, &mut buf);
        let simulated = sensor.update(st.t_ns, buf.as_mut_slice()).angle_deg;
        let recorded = st.knee_angle_deg;
        if simulated.is_finite() && recorded.is_finite() {
            let e = simulated - recorded;
            sum_sq += e * e;
            max_abs = max_abs.max(e.abs());
            compared += 1;
            rec_min = rec_min.min(recorded);
            sim_min = sim_min.min(simulated);
        }
        if let Some(c) = &t.cycle {
            cycles.push(CyclePeak {
                cycle: c.cycle,
                recorded_deg: rec_min,
                simulated_deg: sim_min,
            });
            (rec_min, sim_min) = (f64::INFINITY, f64::INFINITY);
        }
        held = PlantInput {
            pw_us: f64::from(st.pw_us.get(slot).copied().unwrap_or(0.0)),
            current_ma: f64::from(st.current_ma.get(slot).copied().unwrap_or(0.0)),
            frequency_hz: f64::from(st.frequency_hz),
        };
        ticks += 1;
    }
    if ticks == 0 {
        let end = stream.end().map_or_else(String::new, ToString::to_string);
        return Err(ReplayError::NoTicks {
            path: path.to_path_buf(),
            end: read_error.map_or(end, |e| e.to_string()),
        });
    }
    let rms_deg = if compared > 0 {
        (sum_sq / compared as f64).sqrt()
    } else {
        f64::NAN
    };
    Ok(PlantOutcome {
        session,
        plant: cfg.leg.plant.name(),
        ticks,
        compared,
        recorded_s: last_t_ns.unwrap_or(0) as f64 * 1e-9 + plan.period_s(),
        rms_deg,
        max_abs_deg: if compared > 0 { max_abs } else { f64::NAN },
        cycles,
        end: stream.end().cloned().unwrap_or(RecordingEnd::Complete),
        read_error,
    })
}
