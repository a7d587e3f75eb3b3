//! `fesd run`: a real-time session — the threads of architecture.md §2 around the one
//! [`drive`] loop.
//!
//! In order: termination signals (so a Ctrl-C during start-up is a stop, not a kill); heap
//! tuning, locked memory and `/dev/cpu_dma_latency`; the devices; the rt thread (which sets
//! itself up and waits at the start gate); the real-time verdict, reported once (refusing when
//! `rt.required` and it is incomplete — nothing has been stimulated then); the live interface
//! (also the `fesd stop` path: no session without it); the recording; the gate opens and
//! systemd hears READY. Then main supervises (signals → operator commands, the rt heartbeat →
//! systemd's watchdog and a stall fault, the telemetry threads kept alive) until the loop
//! ends, joins everything and returns a [`RunReport`]. Printing and exit codes are the CLI's.
//!
//! Everything that could go wrong before the gate opens ends in the gate's abort: the rt
//! thread sends the device its Stop and runs no tick.

use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

use crossbeam_channel::bounded;

use crate::control;
use crate::devices::{self, AnyGoniometer, AnyStimulator, DeviceOpenError, LastResortStop};
use crate::rt::setup::{self, DmaLatencyGuard};
use crate::rt::{
    Clock, LoopStats, MonotonicClock, OperatorCmd, Pipeline, QueueSink, RtBody, RtExit,
    RtSetupError, RtShared, RtThread, StartGate, TickRecord, VirtualClock, spawn_rt,
};
use crate::safety::FaultFlags;
use crate::telemetry::{
    BridgeCreateError, BridgeSettings, BridgeThread, EventChannel, EventSender, NullSink,
    RecordSink, RecorderOpenError, RecorderThread, SessionEventKind, SessionSummary, spawn_bridge,
    spawn_recorder,
};

use super::drive::{LivePolicy, LoopEnd, StopPolicy, drive};
use super::plan::SessionPlan;
use super::recording::{RecordTarget, RecordedAs, open_recorder, unix_now_ns};
use super::report::{describe_rt, end_reason, loop_figures};
use super::signals::{SignalRequest, SignalState, TerminationSignals};

/// How often the main thread looks at signals, the heartbeat and the threads.
const MAIN_POLL: Duration = Duration::from_millis(10);
/// Longest wait for the rt thread's set-up report.
const RT_SETUP_TIMEOUT: Duration = Duration::from_secs(5);
/// Longest wait for the live interface to come up.
const BRIDGE_STARTUP_TIMEOUT: Duration = Duration::from_secs(5);
/// Longest wait for the bridge to end after the loop.
const BRIDGE_JOIN_TIMEOUT: Duration = Duration::from_secs(2);
/// Longest wait for the recorder to drain and close the recording after the loop.
const RECORDER_FINISH_TIMEOUT: Duration = Duration::from_secs(60);
/// Longest wait for the rt thread to reach its Stop when main unwinds.
const RT_STOP_TIMEOUT: Duration = Duration::from_secs(2);
/// A heartbeat that has not advanced for this many periods (and at least
/// [`HEARTBEAT_STALL_MIN`]) is a stall: the loop is hung, so the watchdog is no longer fed,
/// the device gets its Stop through main's own duplicate of the port, and the fault is latched
/// for when (if) the loop resumes.
const HEARTBEAT_STALL_PERIODS: u32 = 25;
/// See [`HEARTBEAT_STALL_PERIODS`].
const HEARTBEAT_STALL_MIN: Duration = Duration::from_millis(250);
/// How often the systemd status line is refreshed.
const STATUS_INTERVAL: Duration = Duration::from_secs(1);

/// Which clock the loop runs on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum RunClock {
    /// CLOCK_MONOTONIC with absolute sleeps: a real session.
    #[default]
    Monotonic,
    /// A virtual clock that jumps to each deadline: the same threads and code path as a real
    /// session, as fast as the CPU allows (tests compare it with `simulate`).
    Virtual,
}

/// How to run.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Where to record (`None`: no recording).
    pub record: Option<RecordTarget>,
    /// The loop's clock.
    pub clock: RunClock,
}

/// Why a session could not start (nothing was stimulated).
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The signal handlers could not be installed.
    #[error("cannot install signal handlers: {0}")]
    Signals(std::io::Error),
    /// The devices could not be opened.
    #[error("{0}")]
    Devices(#[from] DeviceOpenError),
    /// The rt thread could not be started.
    #[error("cannot start the rt thread: {0}")]
    RtThread(std::io::Error),
    /// The rt thread did not report its set-up in time.
    #[error("the rt thread did not finish its set-up; nothing was stimulated")]
    RtSetupTimeout,
    /// Real time was required and is not available.
    #[error(
        "cannot run in real time: {problems}. Refusing because rt.required = true: run fesd as the fesd systemd service (LimitRTPRIO, LimitMEMLOCK=infinity) or as root, or pass --set rt.required=false to run best-effort"
    )]
    RtRequired {
        /// The set-up problems, in one line.
        problems: String,
    },
    /// The live interface could not be created.
    #[error("{0}; nothing was stimulated")]
    Bridge(#[from] BridgeCreateError),
    /// The recording could not be created.
    #[error("{0}; nothing was stimulated")]
    Recorder(#[from] RecorderOpenError),
    /// The recorder thread could not be started.
    #[error("cannot start the recorder thread: {0}; nothing was stimulated")]
    RecorderThread(std::io::Error),
}

impl RunError {
    /// True when the user can fix it by changing the command or the configuration (exit 2);
    /// false for a failure of the machine or a device (exit 1).
    #[must_use]
    pub fn is_usage(&self) -> bool {
        match self {
            RunError::RtRequired { .. } | RunError::Devices(_) => true,
            RunError::Recorder(e) => !matches!(e, RecorderOpenError::Write { .. }),
            _ => false,
        }
    }
}

/// What a session did.
#[derive(Debug)]
pub struct RunReport {
    /// How the loop ended; `None` when the rt thread failed (a bug; Stop was sent).
    pub end: Option<LoopEnd>,
    /// The session summary (the loop's figures merged with the recorder's).
    pub summary: SessionSummary,
    /// The loop's statistics, histograms included.
    pub stats: Box<LoopStats>,
    /// Real-time set-up problems (empty when fully real-time).
    pub rt_problems: Vec<RtSetupError>,
    /// Memory was locked.
    pub memory_locked: bool,
    /// The recording, if one was made.
    pub record_path: Option<PathBuf>,
    /// The recording's first write error, if any.
    pub record_error: Option<String>,
    /// A telemetry thread that ended during the session (a bug), in words.
    pub thread_failure: Option<String>,
    /// Live samples that could not be published.
    pub publish_errors: u64,
}

/// Run `plan` as a real-time session.
pub fn run(plan: &SessionPlan, opts: &RunOptions) -> Result<RunReport, RunError> {
    let signals = TerminationSignals::install().map_err(RunError::Signals)?;
    let process = setup_process(plan);
    let (gonio, stim) = devices::open(&plan.devices)?;
    let pipe = Pipeline::new(
        &plan.pipeline,
        gonio,
        stim,
        control::build(&plan.controller),
    );
    let devices = pipe.device_names();
    let sample_rate_hz = pipe.sample_rate_hz();
    let last_resort = pipe.last_resort_stop();

    let shared = Arc::new(RtShared::new());
    let guard = RtGuard {
        shared: Arc::clone(&shared),
    };
    let (rec_tx, rec_rx) = bounded(plan.telemetry.queue_len);
    let (live_tx, live_rx) = bounded(plan.telemetry.queue_len);
    let body = RtSession {
        pipe,
        policy: plan.stop,
        sink: QueueSink {
            recorder: Some(rec_tx),
            live: Some(live_tx),
            shared: Arc::clone(&shared),
        },
        clock: opts.clock,
    };
    let rt = spawn_rt(body, plan.rt_thread, Arc::clone(&shared)).map_err(RunError::RtThread)?;
    let thread_errors = rt
        .setup_report(RT_SETUP_TIMEOUT)
        .ok_or(RunError::RtSetupTimeout)?;
    setup::keep_off_cpu(plan.rt_thread.cpu);
    let mut rt_problems = process.errors.clone();
    rt_problems.extend(thread_errors);
    let warnings = rt_verdict(plan, &rt_problems)?;

    let event_channel = EventChannel::new();
    let events = event_channel.sender();
    let bridge = spawn_bridge(
        bridge_settings(plan),
        live_rx,
        Arc::clone(&shared),
        events.clone(),
        BRIDGE_STARTUP_TIMEOUT,
    )?;
    let bridge = BridgeGuard(Some(bridge));

    // The session's time origin, paired with the wall clock, right before the recorder opens
    // and the loop starts (t_ns of the first tick is the recorder's opening time, < 1 ms).
    let origin_unix_ns = unix_now_ns();
    if opts.clock == RunClock::Monotonic {
        shared.set_origin(MonotonicClock.now_ns(), origin_unix_ns);
    }
    let how = RecordedAs {
        mode: "run",
        clock: match opts.clock {
            RunClock::Monotonic => "monotonic",
            RunClock::Virtual => "virtual",
        },
        devices,
        sample_rate_hz,
        start_unix_ns: origin_unix_ns,
    };
    let (sink, record_path) = recording_sink(plan, opts.record.as_ref(), &how)?;
    let recorder = spawn_recorder(
        sink,
        rec_rx,
        event_channel,
        Arc::clone(&shared),
        plan.period_s(),
        plan.rt_thread.cpu,
    )
    .map_err(RunError::RecorderThread)?;
    for w in &warnings {
        events.send(0, SessionEventKind::RtSetup, w.clone());
    }
    let rt_line = describe_rt(plan, &rt_problems, process.memory_locked);
    events.send(0, SessionEventKind::SessionStart, rt_line.clone());
    announce(plan, devices, &rt_line);

    // Devices are open, memory is locked: go.
    shared.set_gate(StartGate::Go);
    let _ = sd_notify::notify(&[sd_notify::NotifyState::Ready]);
    let watch = Watch {
        plan,
        shared: &shared,
        signals: &signals,
        events: &events,
        last_resort: last_resort.as_ref(),
    };
    let thread_failure = watch.supervise(&rt, &recorder, bridge.get());
    let _ = sd_notify::notify(&[sd_notify::NotifyState::Stopping]);
    let exit = rt.join();
    drop(guard);
    let publish_errors = bridge.stop().map_or(0, |b| b.publish_errors);
    Ok(finish(
        plan,
        exit,
        recorder,
        Finished {
            rt_problems,
            memory_locked: process.memory_locked,
            record_path,
            thread_failure,
            publish_errors,
        },
    ))
}

/// The loop on the rt thread: the pipeline, the policy and the queues, moved in before the
/// gate opens.
struct RtSession {
    pipe: Pipeline<AnyGoniometer, AnyStimulator>,
    policy: StopPolicy,
    sink: QueueSink,
    clock: RunClock,
}

impl RtBody for RtSession {
    type Output = (LoopEnd, Box<LoopStats>);

    fn run(mut self, shared: &RtShared) -> Self::Output {
        let mut stats = Box::new(LoopStats::new());
        let mut policy = LivePolicy::new(self.policy, shared);
        let end = match self.clock {
            RunClock::Monotonic => drive(
                &mut MonotonicClock,
                shared.origin_ns(),
                &mut self.pipe,
                &mut policy,
                &mut self.sink,
                &mut stats,
            ),
            RunClock::Virtual => drive(
                &mut VirtualClock::new(0),
                None,
                &mut self.pipe,
                &mut policy,
                &mut self.sink,
                &mut stats,
            ),
        };
        // IMPORTANT: finished before the queue senders drop (see `RtBody::run`).
        shared.set_finished();
        drop(self.sink);
        (end, stats)
    }

    fn abort(mut self) {
        let mut rec = TickRecord::default();
        let _ = self.pipe.stop_device(0, &mut rec);
    }
}

/// The process-wide real-time state that lives as long as the session.
struct ProcessRt {
    memory_locked: bool,
    _dma: Option<DmaLatencyGuard>,
    errors: Vec<RtSetupError>,
}

fn setup_process(plan: &SessionPlan) -> ProcessRt {
    let mut errors = Vec::new();
    // Heap tuning first: it decides where the allocations below come from.
    setup::tune_malloc();
    let memory_locked = match setup::lock_memory() {
        Ok(()) => true,
        Err(e) => {
            errors.push(e);
            false
        }
    };
    let dma = if plan.rt_dma_latency {
        setup::hold_dma_latency().map_err(|e| errors.push(e)).ok()
    } else {
        None
    };
    ProcessRt {
        memory_locked,
        _dma: dma,
        errors,
    }
}

/// The real-time verdict: refuse when required and incomplete, else the warnings to log and
/// record.
fn rt_verdict(plan: &SessionPlan, problems: &[RtSetupError]) -> Result<Vec<String>, RunError> {
    let required_missing = problems.iter().any(RtSetupError::is_required);
    let joined = problems
        .iter()
        .map(ToString::to_string)
        .collect::<Vec<_>>()
        .join("; ");
    if required_missing && plan.rt_required {
        return Err(RunError::RtRequired { problems: joined });
    }
    if required_missing {
        let line = format!("running best-effort (rt.required = false): {joined}");
        tracing::warn!("{line}");
        return Ok(vec![line]);
    }
    if !problems.is_empty() {
        tracing::info!("note: {joined}");
        return Ok(vec![joined]);
    }
    Ok(Vec::new())
}

fn bridge_settings(plan: &SessionPlan) -> BridgeSettings {
    BridgeSettings {
        instance: plan.telemetry.instance.clone(),
        publish_state: plan.telemetry.live,
        rate_hz: plan.rate_hz,
        channels: u8::try_from(plan.pipeline.channels).unwrap_or(u8::MAX),
        rt_cpu: plan.rt_thread.cpu,
    }
}

/// The recorder's sink: the MCAP recorder at `target`, or nothing.
fn recording_sink(
    plan: &SessionPlan,
    target: Option<&RecordTarget>,
    how: &RecordedAs,
) -> Result<(Box<dyn RecordSink + Send>, Option<PathBuf>), RunError> {
    let Some(target) = target else {
        return Ok((Box::new(NullSink), None));
    };
    let recorder = open_recorder(plan, target, how)?;
    let path = recorder.path().to_path_buf();
    Ok((Box::new(recorder), Some(path)))
}

/// The one line that says what runs.
fn announce(plan: &SessionPlan, devices: (&str, &str), rt_line: &str) {
    let what = if devices == ("sim", "sim") {
        "on the simulated leg".to_string()
    } else {
        format!("with goniometer {} and stimulator {}", devices.0, devices.1)
    };
    let length = match plan.duration_s() {
        d if d > 0.0 => format!("{d} s (Ctrl-C stops)"),
        _ => "until stopped (Ctrl-C)".to_string(),
    };
    tracing::info!(
        "session {} {what}, {} Hz, {rt_line}; live fesd/{}/*; {length}",
        plan.subject_id,
        plan.rate_hz,
        plan.telemetry.instance
    );
}

/// Makes sure the rt thread reaches its Stop even when main unwinds (a panic, an early return):
/// an unopened gate is aborted, a running loop gets an emergency stop.
struct RtGuard {
    shared: Arc<RtShared>,
}

impl Drop for RtGuard {
    fn drop(&mut self) {
        if self.shared.is_finished() {
            return;
        }
        if self.shared.gate() == StartGate::Wait {
            self.shared.set_gate(StartGate::Abort);
        } else {
            self.shared.command(OperatorCmd::EmergencyStop);
        }
        let deadline = Instant::now() + RT_STOP_TIMEOUT;
        while !self.shared.is_finished() && Instant::now() < deadline {
            std::thread::sleep(MAIN_POLL);
        }
    }
}

/// Stops the live bridge on every way out of [`run`].
struct BridgeGuard(Option<BridgeThread>);

impl BridgeGuard {
    fn get(&self) -> Option<&BridgeThread> {
        self.0.as_ref()
    }

    fn stop(mut self) -> Option<crate::telemetry::BridgeReport> {
        let b = self.0.take()?;
        let r = b.stop_and_join(BRIDGE_JOIN_TIMEOUT);
        if r.is_none() {
            tracing::info!("note: the live bridge did not end in time");
        }
        r
    }
}

impl Drop for BridgeGuard {
    fn drop(&mut self) {
        if let Some(b) = self.0.take() {
            let _ = b.stop_and_join(BRIDGE_JOIN_TIMEOUT);
        }
    }
}

/// What main watches while the loop runs.
struct Watch<'a> {
    plan: &'a SessionPlan,
    shared: &'a RtShared,
    signals: &'a TerminationSignals,
    events: &'a EventSender,
    last_resort: Option<&'a LastResortStop>,
}

/// The heartbeat as main sees it.
struct Heartbeat {
    last: u64,
    at: Instant,
    stalled: bool,
}

impl Watch<'_> {
    /// Until the loop ends: signals → commands, heartbeat → watchdog, telemetry threads kept
    /// alive. Returns a message when a telemetry thread died before the loop ended (a bug):
    /// the recorder's death latches the recorder fault, the bridge's (the live view and the
    /// `fesd stop` path are gone) a normal stop.
    fn supervise(
        &self,
        rt: &RtThread<(LoopEnd, Box<LoopStats>)>,
        recorder: &RecorderThread,
        bridge: Option<&BridgeThread>,
    ) -> Option<String> {
        let mut failure = None;
        let watchdog_every = sd_notify::watchdog_enabled().map(|d| d / 2);
        let mut handled_signals = SignalState::default();
        let mut beat = Heartbeat {
            last: self.shared.heartbeat(),
            at: Instant::now(),
            stalled: false,
        };
        let mut last_feed = Instant::now();
        let mut last_status = Instant::now();
        while !rt.is_finished() {
            std::thread::sleep(MAIN_POLL);
            self.take_signals(&mut handled_signals);
            let now = Instant::now();
            self.watch_heartbeat(&mut beat, now);
            if let Some(every) = watchdog_every
                && !beat.stalled
                && now - last_feed >= every
            {
                let _ = sd_notify::notify(&[sd_notify::NotifyState::Watchdog]);
                last_feed = now;
            }
            if now - last_status >= STATUS_INTERVAL {
                let status = format!("running: {} ticks", beat.last);
                let _ = sd_notify::notify(&[sd_notify::NotifyState::Status(&status)]);
                last_status = now;
            }
            if failure.is_none() && !self.shared.is_finished() {
                failure = self.telemetry_failure(recorder, bridge);
            }
        }
        failure
    }

    /// Turn new signals into operator commands (see [`super::signals`]); a signal after the
    /// loop ended is only acknowledged.
    fn take_signals(&self, handled: &mut SignalState) {
        let finished = self.shared.is_finished();
        let Some(req) = self.signals.take(handled, finished) else {
            return;
        };
        match req {
            SignalRequest::Stop => self.shared.command(OperatorCmd::Stop),
            SignalRequest::EmergencyStop => self.shared.command(OperatorCmd::EmergencyStop),
            SignalRequest::AlreadyStopped => {}
        }
        let name = self.signals.last_name();
        let what = req.describe();
        tracing::info!("{name}: {what}");
        self.events
            .send(0, SessionEventKind::Signal, format!("{name}: {what}"));
    }

    /// A heartbeat that stops advancing: latch the fault, stop feeding the watchdog, write the
    /// device's Stop through main's own duplicate of the port.
    fn watch_heartbeat(&self, beat: &mut Heartbeat, now: Instant) {
        let stall_after = HEARTBEAT_STALL_MIN.max(Duration::from_nanos(
            self.plan.period_ns * u64::from(HEARTBEAT_STALL_PERIODS),
        ));
        let current = self.shared.heartbeat();
        if current != beat.last {
            beat.last = current;
            beat.at = now;
            if beat.stalled {
                beat.stalled = false;
                self.events.send(
                    0,
                    SessionEventKind::HeartbeatResumed,
                    "the rt heartbeat advances again",
                );
            }
            return;
        }
        if beat.stalled
            || self.shared.gate() != StartGate::Go
            || self.shared.is_finished()
            || now - beat.at <= stall_after
        {
            return;
        }
        beat.stalled = true;
        self.shared.latch_fault(FaultFlags::HEARTBEAT);
        let stop = match self.last_resort.map(LastResortStop::fire) {
            Some(Ok(_)) => "; Stop written to the stimulator by the main thread",
            Some(Err(_)) => "; the main thread could not write Stop to the stimulator",
            None => "",
        };
        let msg = format!(
            "the rt heartbeat has not advanced for {:?}; watchdog no longer fed, fault latched{stop}",
            now - beat.at
        );
        tracing::error!("{msg}");
        self.events.send(0, SessionEventKind::Heartbeat, msg);
    }

    fn telemetry_failure(
        &self,
        recorder: &RecorderThread,
        bridge: Option<&BridgeThread>,
    ) -> Option<String> {
        if recorder.is_finished() {
            self.shared.latch_fault(FaultFlags::RECORDER);
            let msg = "the recorder thread ended during the session (internal error); stimulation stopped";
            tracing::error!("{msg}");
            return Some(msg.to_string());
        }
        if bridge.is_some_and(BridgeThread::is_finished) {
            self.shared.command(OperatorCmd::Stop);
            let msg = "the live interface thread ended during the session (internal error); the session was stopped";
            tracing::error!("{msg}");
            self.events.send(0, SessionEventKind::BridgeFailed, msg);
            return Some(msg.to_string());
        }
        None
    }
}

/// What `run` knows besides the loop's end when it closes the session.
struct Finished {
    rt_problems: Vec<RtSetupError>,
    memory_locked: bool,
    record_path: Option<PathBuf>,
    thread_failure: Option<String>,
    publish_errors: u64,
}

/// Join the loop's result with the recorder's and make the report.
fn finish(
    plan: &SessionPlan,
    exit: RtExit<(LoopEnd, Box<LoopStats>)>,
    recorder: RecorderThread,
    f: Finished,
) -> RunReport {
    let (end, stats) = match exit {
        RtExit::Ran((end, stats)) => (Some(end), stats),
        RtExit::Aborted | RtExit::Panicked => (None, Box::new(LoopStats::new())),
    };
    let mut loop_summary = loop_figures(plan, &stats);
    loop_summary.end_reason = match end {
        Some(e) => end_reason(e.cause, e.fault_flags),
        None => "the rt thread failed (internal error); Stop was sent".to_string(),
    };
    if let Some(e) = end {
        loop_summary.fault_flags = e.fault_flags;
        loop_summary.supervisor_state = e.state as u8;
        loop_summary.stop_sent = e.stop_sent;
    }
    let (summary, record_error) =
        match recorder.finish(loop_summary.clone(), RECORDER_FINISH_TIMEOUT) {
            Ok(r) => (r.summary, r.error.map(|e| e.to_string())),
            Err(e) => (loop_summary, Some(e.to_string())),
        };
    RunReport {
        end,
        summary,
        stats,
        rt_problems: f.rt_problems,
        memory_locked: f.memory_locked,
        record_path: f.record_path,
        record_error,
        thread_failure: f.thread_failure,
        publish_errors: f.publish_errors,
    }
}
