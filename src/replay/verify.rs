//! `fesd replay --mode verify`: the recorded session pulled again through the same
//! [`drive`] loop and `Pipeline::step`, one recorded tick per step, and every output compared
//! bit for bit with the recording (architecture.md §4, §9).
//!
//! What stands in for the outside world (each one hands back exactly what the recording says
//! the step read; see the table in `rt::pipeline`'s module doc):
//!
//! * [`ReplayClock`] — a mock clock: each `sleep_until` reads the next recorded tick from the
//!   [`TickStream`] and jumps to its `t_ns`; nothing is ever timed;
//! * `ReplayGoniometer` — the tick's recorded samples with the adapter's status, and the
//!   recorded goniometer error;
//! * `ReplayStimulator` — the recorded answer of the stimulator (healthy or its fault);
//! * `ReplayPolicy` — the recorded operator command, loop stop request and outside faults;
//! * `CompareSink` — compares each replayed record with the recorded one and stops the loop at
//!   the first difference.
//!
//! The configuration is the recorded effective one with `--set` overrides on top, and the rule
//! bases are the recorded texts (never the files on disk), so a replay runs what ran.
//!
//! Compared (outputs of the step): the knee angle, velocity, raw angle and value, sample age,
//! sample count, each sample's conditioning verdict, the controller's request, phase, flags and
//! reference, the applied pulse width, current and frequency, fault flags, supervisor state and
//! events, and every cycle record. Not compared: the simulated leg's ground truth (it describes
//! the plant, not the step) and the loop's timing figures (wake latency, work time, overruns,
//! queue drops), which a replay on a mock clock does not have. Stimulator frames are not
//! compared: the replayed stimulator is not a protocol driver.
//!
//! The parts share the current recorded tick through one `Arc<Mutex<_>>`: replay runs on one
//! thread, the lock is never contended, and `Goniometer`/`Stimulator` must be `Send`.

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};

use crate::config::{Config, ConfigError};
use crate::control;
use crate::devices::{
    FrameLog, GonioFault, Goniometer, SampleBuf, StimFault, StimStatus, Stimulator,
};
use crate::rt::{
    Clock, LoopStats, OperatorCmd, Pipeline, PolicyStop, StepInput, TickRecord, TickSink, Wake,
};
use crate::safety::{ApprovedPw, SupervisorState};
use crate::session::{PlanError, SessionPlan, StopCause, TickPolicy, drive};
use crate::telemetry::{CycleMsg, SensorRawMsg, StateMsg};

use super::recording::{RecordingEnd, RecordingOpenError, SessionMeta};
use super::stream::{RecordedTick, TickReadError, TickStream};

/// Why a replay could not run.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// The recording cannot be opened (not fesd, unknown format, unreadable).
    #[error("{0}")]
    Open(#[from] RecordingOpenError),
    /// The recorded configuration with the overrides is not valid.
    #[error("{0}")]
    Config(#[from] ConfigError),
    /// The recorded configuration cannot become a session.
    #[error("{0}")]
    Plan(#[from] PlanError),
    /// The simulated leg of the recorded configuration cannot be built.
    #[error("simulated leg: {0}")]
    Leg(crate::model::PlantBuildError),
    /// Not one complete tick could be read.
    #[error("{} holds no complete tick to replay: reading ended {end}", path.display())]
    NoTicks {
        /// The file.
        path: PathBuf,
        /// How reading ended.
        end: String,
    },
}

/// The first difference between the recording and its replay.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Divergence {
    /// Tick index.
    pub tick: u64,
    /// Time of the tick since session start [ns].
    pub t_ns: u64,
    /// The field (`pw_us[0]`, `cycle.burst_s`, `sample[2].verdict`, ...).
    pub field: String,
    /// The recorded value.
    pub recorded: String,
    /// The replayed value.
    pub replayed: String,
}

/// How a verify replay ended.
#[derive(Debug, Clone, PartialEq)]
pub struct VerifyOutcome {
    /// The recording's session metadata.
    pub session: SessionMeta,
    /// Ticks replayed and compared (up to and including a divergent one).
    pub ticks: u64,
    /// Recorded time covered [s].
    pub recorded_s: f64,
    /// The first difference, if any.
    pub divergence: Option<Divergence>,
    /// How the readable part of the recording ended.
    pub end: RecordingEnd,
    /// A recorded tick that could not be read, which ended the replay there.
    pub read_error: Option<TickReadError>,
}

impl VerifyOutcome {
    /// True when every replayed tick equals its recording.
    #[must_use]
    pub fn identical(&self) -> bool {
        self.divergence.is_none()
    }
}

/// The recorded tick being replayed, shared by the replay parts (see the module doc).
#[derive(Default)]
struct Shared {
    current: Option<RecordedTick>,
    ended: bool,
    stop: bool,
    read_error: Option<TickReadError>,
    divergence: Option<Divergence>,
    compared: u64,
}

type Slot = Arc<Mutex<Shared>>;

fn lock(slot: &Slot) -> MutexGuard<'_, Shared> {
    // Replay is single-threaded: a poisoned lock only means a panic already ended it.
    slot.lock().unwrap_or_else(PoisonError::into_inner)
}

/// The mock clock of a replay: each wake-up is the next recorded tick's time.
pub struct ReplayClock {
    stream: TickStream,
    slot: Slot,
    now_ns: u64,
}

impl Clock for ReplayClock {
    fn now_ns(&self) -> u64 {
        self.now_ns
    }

    fn sleep_until(&mut self, _deadline_ns: u64) {
        let mut s = lock(&self.slot);
        if s.stop || s.ended {
            s.current = None;
            return;
        }
        match self.stream.next_tick() {
            Ok(Some(t)) => {
                self.now_ns = t.state.t_ns;
                s.current = Some(t);
            }
            Ok(None) => {
                s.ended = true;
                s.current = None;
            }
            Err(e) => {
                s.read_error = Some(e);
                s.ended = true;
                s.current = None;
            }
        }
    }

    fn is_wall_clock(&self) -> bool {
        false
    }
}

/// The recorded goniometer.
struct ReplayGoniometer {
    slot: Slot,
    sample_rate_hz: f64,
}

impl Goniometer for ReplayGoniometer {
    fn poll(&mut self, _now_ns: u64, out: &mut SampleBuf) -> Result<usize, GonioFault> {
        let s = lock(&self.slot);
        let Some(t) = &s.current else { return Ok(0) };
        for smp in t.samples.as_slice() {
            out.push(*smp);
        }
        match GonioFault::from_code(t.state.gonio_fault) {
            Some(f) => Err(f),
            None => Ok(t.samples.len()),
        }
    }

    fn sample_rate_hz(&self) -> f64 {
        self.sample_rate_hz
    }

    fn name(&self) -> &'static str {
        "replay"
    }
}

/// The recorded stimulator's answers.
struct ReplayStimulator {
    slot: Slot,
}

impl Stimulator for ReplayStimulator {
    fn set_target(&mut self, _pw: ApprovedPw) {
        // The recorded answer does not depend on the command: nothing to keep.
    }

    fn poll(
        &mut self,
        _now_ns: u64,
        _loop_healthy: bool,
        _frames: &mut FrameLog,
    ) -> Result<StimStatus, StimFault> {
        let s = lock(&self.slot);
        let Some(t) = &s.current else {
            return Ok(StimStatus { healthy: true });
        };
        match StimFault::from_code(t.state.stim_fault) {
            Some(f) => Err(f),
            None => Ok(StimStatus {
                healthy: t.state.stim_healthy,
            }),
        }
    }

    fn stop(&mut self, _now_ns: u64, _frames: &mut FrameLog) -> Result<(), StimFault> {
        Ok(())
    }

    fn name(&self) -> &'static str {
        "replay"
    }
}

/// The recorded inputs from outside the devices.
struct ReplayPolicy {
    slot: Slot,
    next_tick: u64,
}

impl TickPolicy for ReplayPolicy {
    fn input(&mut self, _wake: &Wake, _state: SupervisorState, _sink: u32) -> Option<StepInput> {
        let mut s = lock(&self.slot);
        let t = s.current.as_ref()?;
        if t.state.tick != self.next_tick {
            let what = format!(
                "the recording skips from tick {} to tick {} (records were dropped while recording); replay cannot go past the gap",
                self.next_tick, t.state.tick
            );
            s.read_error = Some(TickReadError::Invalid {
                tick: self.next_tick,
                what,
            });
            return None;
        }
        self.next_tick += 1;
        Some(StepInput {
            operator: OperatorCmd::from_u8(t.state.operator_cmd),
            policy: PolicyStop::from_u8(t.state.policy_stop),
            external_faults: t.state.external_faults,
        })
    }

    fn cause(&self, state: SupervisorState) -> StopCause {
        match state {
            SupervisorState::Faulted => StopCause::Fault,
            SupervisorState::EmergencyStopped => StopCause::Emergency,
            _ => StopCause::SessionEnd,
        }
    }
}

/// Compares each replayed record with the recorded tick.
struct CompareSink {
    slot: Slot,
}

impl TickSink for CompareSink {
    fn tick(&mut self, rec: &mut TickRecord, _stats: &mut LoopStats) -> u32 {
        let mut s = lock(&self.slot);
        let Some(t) = s.current.take() else { return 0 };
        s.compared += 1;
        if let Some(d) = compare(&t, rec) {
            s.divergence = Some(d);
            s.stop = true;
        }
        s.current = Some(t);
        0
    }
}

/// A value compared bit for bit, printed in full.
trait Exact {
    fn bits(&self) -> u64;
    fn show(&self) -> String;
}

macro_rules! exact_int {
    ($($t:ty),*) => {$(
        impl Exact for $t {
            fn bits(&self) -> u64 { u64::from(*self) }
            fn show(&self) -> String { self.to_string() }
        }
    )*};
}
exact_int!(u8, u32, u64, bool);

impl Exact for f64 {
    fn bits(&self) -> u64 {
        self.to_bits()
    }
    fn show(&self) -> String {
        format!("{self:?}")
    }
}

impl Exact for f32 {
    fn bits(&self) -> u64 {
        u64::from(self.to_bits())
    }
    fn show(&self) -> String {
        format!("{self:?}")
    }
}

/// Collects the first difference of one tick.
struct Diff<'a> {
    tick: u64,
    t_ns: u64,
    first: &'a mut Option<Divergence>,
}

impl Diff<'_> {
    fn check<T: Exact>(&mut self, field: &str, recorded: T, replayed: T) {
        if self.first.is_none() && recorded.bits() != replayed.bits() {
            *self.first = Some(Divergence {
                tick: self.tick,
                t_ns: self.t_ns,
                field: field.to_string(),
                recorded: recorded.show(),
                replayed: replayed.show(),
            });
        }
    }

    fn check_all<T: Exact + Copy>(&mut self, field: &str, recorded: &[T], replayed: &[T]) {
        for (i, (a, b)) in recorded.iter().zip(replayed).enumerate() {
            if self.first.is_none() && a.bits() != b.bits() {
                self.check(&format!("{field}[{i}]"), *a, *b);
            }
        }
    }
}

/// The first output of the replayed `rec` that differs from the recorded tick `t`.
fn compare(t: &RecordedTick, rec: &TickRecord) -> Option<Divergence> {
    let r = &t.state;
    let p = StateMsg::from_record(rec);
    let mut first = None;
    let mut d = Diff {
        tick: r.tick,
        t_ns: r.t_ns,
        first: &mut first,
    };
    d.check("tick", r.tick, p.tick);
    d.check("t_ns", r.t_ns, p.t_ns);
    d.check("sensor_samples", r.sensor_samples, p.sensor_samples);
    for (i, smp) in rec.samples.as_slice().iter().enumerate() {
        let replayed = SensorRawMsg::from_sample(rec.tick, smp).verdict;
        let recorded = t.verdicts.get(i).copied().unwrap_or(u8::MAX);
        d.check(&format!("sample[{i}].verdict"), recorded, replayed);
    }
    d.check("raw_angle_deg", r.raw_angle_deg, p.raw_angle_deg);
    d.check("sensor_raw", r.sensor_raw, p.sensor_raw);
    d.check("sensor_age_ms", r.sensor_age_ms, p.sensor_age_ms);
    d.check("knee_angle_deg", r.knee_angle_deg, p.knee_angle_deg);
    d.check(
        "knee_velocity_dps",
        r.knee_velocity_dps,
        p.knee_velocity_dps,
    );
    d.check("controller_phase", r.controller_phase, p.controller_phase);
    d.check("reference_deg", r.reference_deg, p.reference_deg);
    d.check("controller_flags", r.controller_flags, p.controller_flags);
    d.check_all("pw_cmd_us", &r.pw_cmd_us, &p.pw_cmd_us);
    d.check_all("pw_us", &r.pw_us, &p.pw_us);
    d.check_all("current_ma", &r.current_ma, &p.current_ma);
    d.check("frequency_hz", r.frequency_hz, p.frequency_hz);
    d.check("fault_flags", r.fault_flags, p.fault_flags);
    d.check("safety_events", r.safety_events, p.safety_events);
    d.check("supervisor_state", r.supervisor_state, p.supervisor_state);
    let replayed_cycle = rec
        .cycle
        .as_ref()
        .map(|c| CycleMsg::from_record(rec.tick, rec.t_ns, c));
    match (&t.cycle, &replayed_cycle) {
        (Some(a), Some(b)) => compare_cycles(&mut d, a, b),
        (None, None) => {}
        // The recording was cut right after this tick's state: its cycle may be lost.
        (None, Some(_)) if !t.cycle_known => {}
        (a, b) => {
            let show = |c: &Option<CycleMsg>| {
                c.as_ref()
                    .map_or("none".to_string(), |c| c.cycle.to_string())
            };
            if d.first.is_none() {
                *d.first = Some(Divergence {
                    tick: r.tick,
                    t_ns: r.t_ns,
                    field: "cycle".to_string(),
                    recorded: show(a),
                    replayed: show(b),
                });
            }
        }
    }
    first
}

fn compare_cycles(d: &mut Diff<'_>, a: &CycleMsg, b: &CycleMsg) {
    d.check("cycle.cycle", a.cycle, b.cycle);
    d.check(
        "cycle.max_flexion_deg",
        a.max_flexion_deg,
        b.max_flexion_deg,
    );
    d.check(
        "cycle.max_extension_deg",
        a.max_extension_deg,
        b.max_extension_deg,
    );
    d.check("cycle.error_deg", a.error_deg, b.error_deg);
    d.check("cycle.burst_s", a.burst_s, b.burst_s);
    d.check("cycle.next_burst_s", a.next_burst_s, b.next_burst_s);
    d.check(
        "cycle.t_on_trend_s_per_cycle",
        a.t_on_trend_s_per_cycle,
        b.t_on_trend_s_per_cycle,
    );
}

/// The configuration a replay runs: the recorded effective one with `overrides` on top
/// (relative paths in overrides resolve against the working directory).
pub fn replay_config(
    path: &Path,
    meta: &SessionMeta,
    overrides: &[String],
) -> Result<Config, ConfigError> {
    let name = format!("{} (recorded configuration)", path.display());
    Config::from_text(&meta.effective_toml, &name, &PathBuf::from("."), overrides)
}

/// The plan of a replay: the recorded rule-base texts, unless `--set` names another file.
pub fn replay_plan(
    cfg: &Config,
    meta: &SessionMeta,
    overrides: &[String],
) -> Result<SessionPlan, PlanError> {
    let new_rules = overrides
        .iter()
        .any(|o| o.trim_start().starts_with("controller.fis"));
    let recorded = if new_rules {
        &[][..]
    } else {
        &meta.rule_bases[..]
    };
    SessionPlan::with_recorded_rule_bases(cfg, recorded)
}

/// Replay the recording at `path` with `overrides` and compare every tick (see the module doc).
pub fn verify(path: &Path, overrides: &[String]) -> Result<VerifyOutcome, ReplayError> {
    let (stream, session) = TickStream::open(path)?;
    let cfg = replay_config(path, &session, overrides)?;
    let plan = replay_plan(&cfg, &session, overrides)?;
    let slot: Slot = Arc::new(Mutex::new(Shared::default()));
    let gonio = ReplayGoniometer {
        slot: Arc::clone(&slot),
        sample_rate_hz: session.sample_rate_hz,
    };
    let stim = ReplayStimulator {
        slot: Arc::clone(&slot),
    };
    let mut pipe = Pipeline::new(
        &plan.pipeline,
        gonio,
        stim,
        control::build(&plan.controller),
    );
    let mut clock = ReplayClock {
        stream,
        slot: Arc::clone(&slot),
        now_ns: 0,
    };
    let mut policy = ReplayPolicy {
        slot: Arc::clone(&slot),
        next_tick: 0,
    };
    let mut sink = CompareSink {
        slot: Arc::clone(&slot),
    };
    let mut stats = LoopStats::new();
    let end = drive(
        &mut clock,
        None,
        &mut pipe,
        &mut policy,
        &mut sink,
        &mut stats,
    );
    let mut s = lock(&slot);
    if s.divergence.is_none() && end.cause != StopCause::EndOfInputs && !s.ended {
        // The replayed session ended by itself: the recording must end there too.
        match clock.stream.next_tick() {
            Ok(Some(t)) => {
                s.divergence = Some(Divergence {
                    tick: t.state.tick,
                    t_ns: t.state.t_ns,
                    field: "session end".to_string(),
                    recorded: "running".to_string(),
                    replayed: "ended".to_string(),
                });
            }
            Ok(None) => {}
            Err(e) => s.read_error = Some(e),
        }
    }
    let end = clock
        .stream
        .end()
        .cloned()
        .unwrap_or(RecordingEnd::Complete);
    if s.compared == 0 {
        let end = match &s.read_error {
            Some(e) => e.to_string(),
            None => end.to_string(),
        };
        return Err(ReplayError::NoTicks {
            path: path.to_path_buf(),
            end,
        });
    }
    let recorded_s = clock.now_ns as f64 * 1e-9 + plan.period_s();
    Ok(VerifyOutcome {
        session,
        ticks: s.compared,
        recorded_s,
        divergence: s.divergence.take(),
        end,
        read_error: s.read_error.take(),
    })
}
