//! `fesd run` (the default command): a real-time session.
//!
//! The main thread (architecture.md §2): load the configuration, tune and lock memory, hold
//! `/dev/cpu_dma_latency`, open the devices, start the rt, bridge and recorder threads, report
//! the real-time set-up once (refusing when `rt.required` and it is incomplete), tell systemd
//! READY, then poll: termination signals become operator commands, the rt heartbeat gates the
//! systemd watchdog, a stalled heartbeat latches a fault. At the end it joins the threads,
//! prints the session summary and maps how the session ended to the exit code.
//!
//! Exit codes: 0 the session ran its `session.duration_s`; 1 a latched fault (device, sensor,
//! overrun streak, heartbeat, recorder) or a thread that failed; 2 usage or configuration,
//! including real-time privileges missing while `rt.required = true` (nothing has been
//! stimulated when that is reported); 3 normal stop by the operator (SIGINT, SIGTERM, SIGHUP,
//! `fesd stop`); 4 emergency stop (a second signal, `fesd stop --emergency`, the device).

use std::path::Path;
use std::sync::Arc;
use std::time::{Duration, Instant};

use crossbeam_channel::bounded;

use super::run_report::{describe_rt, end_reason, loop_figures, write_summary_json};
use super::signals::TerminationSignals;
use super::{AppError, Outcome, RunArgs, load_config, unix_now_ns};
use crate::config::{Config, GoniometerKind, StimulatorKind};
use crate::devices::{Goniometer, Stimulator, sim};
use crate::fault_message;
use crate::rt::OperatorCmd;
use crate::rt::setup::{self, DmaLatencyGuard};
use crate::rt::{
    Clock, LoopParams, LoopStats, MonotonicClock, Pipeline, RtExit, RtSetupError, RtShared,
    RtThreadConfig, StartGate, StopCause, TickQueues, spawn_rt,
};
use crate::safety::FaultFlags;
use crate::telemetry::{
    BridgeSettings, BridgeThread, EventChannel, EventSender, McapRecorder, NullSink, RecordSink,
    RecorderOpenError, RecorderOptions, SessionInfo, spawn_bridge, spawn_recorder,
};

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
/// [`HEARTBEAT_STALL_MIN`]) is a stall: the loop is hung, so the watchdog is no longer fed and
/// the fault is latched for when (if) the loop resumes.
const HEARTBEAT_STALL_PERIODS: u32 = 25;
/// See [`HEARTBEAT_STALL_PERIODS`].
const HEARTBEAT_STALL_MIN: Duration = Duration::from_millis(250);
/// How often the systemd status line is refreshed.
const STATUS_INTERVAL: Duration = Duration::from_secs(1);

pub(super) fn run(args: &RunArgs) -> Result<Outcome, AppError> {
    let cfg = load_config(&args.cfg, &[])?;
    let duration_s = args.duration.unwrap_or(cfg.session.duration_s);
    if !duration_s.is_finite() || duration_s < 0.0 {
        return Err(AppError::Usage(format!(
            "--duration {duration_s} is not a session length; give seconds >= 0 (0 = until stopped)"
        )));
    }
    let record = match &args.record {
        Some(p) => Some(p.clone()),
        None => cfg.record_path(unix_now_ns() / 1_000_000_000),
    };
    match (cfg.goniometer.kind, cfg.stimulator.kind) {
        (GoniometerKind::Sim, StimulatorKind::Sim) => {
            let (gonio, stim) = sim::pair(&cfg)
                .map_err(|e| AppError::Runtime(format!("cannot build the simulated leg: {e}")))?;
            let rate_hz = gonio.sample_rate_hz();
            session(
                &cfg,
                gonio,
                stim,
                rate_hz,
                duration_s,
                record.as_deref(),
                args,
            )
        }
        (g, s) => Err(AppError::Usage(format!(
            "goniometer.kind = \"{}\" with stimulator.kind = \"{}\": this build of fesd run drives only the simulated leg (both kinds \"sim\"); hardware drivers come with a later release",
            g.name(),
            s.name()
        ))),
    }
}

/// The process-wide real-time state that lives as long as the session.
struct ProcessRt {
    memory_locked: bool,
    _dma: Option<DmaLatencyGuard>,
    errors: Vec<RtSetupError>,
}

fn setup_process(cfg: &Config) -> ProcessRt {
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
    let dma = if cfg.rt.dma_latency {
        match setup::hold_dma_latency() {
            Ok(g) => Some(g),
            Err(e) => {
                errors.push(e);
                None
            }
        }
    } else {
        None
    };
    ProcessRt {
        memory_locked,
        _dma: dma,
        errors,
    }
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

/// THE place where the session's recorder is constructed: the MCAP recorder on `path` (none
/// when recording is off), with the session's wall-clock origin and the devices actually driven
/// for the `fesd.session` metadata. A path that cannot be used is a usage error (nothing has
/// been stimulated yet); `--record FILE` replaces that file, a `session.record` name never
/// replaces one (a `-2`, `-3`, ... suffix is added).
fn open_recorder(
    cfg: &Config,
    path: Option<&Path>,
    overwrite: bool,
    origin_unix_ns: u64,
    devices: (&'static str, &'static str),
) -> Result<Box<dyn RecordSink + Send>, AppError> {
    let Some(path) = path else {
        return Ok(Box::new(NullSink));
    };
    let usage = |e: RecorderOpenError| match e {
        RecorderOpenError::Write { .. } => {
            AppError::Runtime(format!("{e}; nothing was stimulated"))
        }
        _ => AppError::Usage(format!("{e}; nothing was stimulated")),
    };
    let opts = RecorderOptions::from_config(&cfg.telemetry, overwrite).map_err(usage)?;
    let info = SessionInfo {
        cfg,
        start_unix_ns: origin_unix_ns,
        mode: "run",
        goniometer_kind: devices.0,
        stimulator_kind: devices.1,
        clock: "monotonic",
    };
    Ok(Box::new(
        McapRecorder::create(path, &info, &opts).map_err(usage)?,
    ))
}

fn join_errors(errors: &[RtSetupError]) -> String {
    errors
        .iter()
        .map(ToString::to_string)
        .collect::<Vec<_>>()
        .join("; ")
}

fn session<G, S>(
    cfg: &Config,
    gonio: G,
    stim: S,
    sample_rate_hz: f64,
    duration_s: f64,
    record: Option<&Path>,
    args: &RunArgs,
) -> Result<Outcome, AppError>
where
    G: Goniometer + 'static,
    S: Stimulator + 'static,
{
    // Signals first, so that a Ctrl-C during start-up is a stop, not a kill.
    let signals = TerminationSignals::install()
        .map_err(|e| AppError::Runtime(format!("cannot install signal handlers: {e}")))?;
    let process = setup_process(cfg);

    let controller = crate::control::build(cfg).map_err(|e| AppError::Input(e.to_string()))?;
    let pipe = Pipeline::new(cfg, gonio, stim, controller, sample_rate_hz)?;
    let devices = (pipe.gonio.name(), pipe.stim.name());
    let limits = *pipe.supervisor().limits();
    let params =
        LoopParams::from_config(cfg, duration_s, limits.pw_max_us, limits.pw_slew_us_per_s);
    let rt_cpu = cfg.rt.cpu.unwrap_or_else(setup::default_rt_cpu);
    let shared = Arc::new(RtShared::new());
    let guard = RtGuard {
        shared: Arc::clone(&shared),
    };
    let (rec_tx, rec_rx) = bounded(cfg.telemetry.queue_len);
    let (live_tx, live_rx) = bounded(cfg.telemetry.queue_len);
    let rt = spawn_rt(
        pipe,
        params,
        RtThreadConfig {
            priority: cfg.rt.priority,
            cpu: rt_cpu,
            stack_kb: cfg.rt.stack_kb,
        },
        Arc::clone(&shared),
        TickQueues {
            recorder: Some(rec_tx),
            live: Some(live_tx),
        },
    )
    .map_err(|e| AppError::Runtime(format!("cannot start the rt thread: {e}")))?;
    let Some(thread_errors) = rt.setup_report(RT_SETUP_TIMEOUT) else {
        return Err(AppError::Runtime(
            "the rt thread did not finish its set-up; nothing was stimulated".to_string(),
        ));
    };
    setup::keep_off_cpu(rt_cpu);

    // The real-time verdict, reported once.
    let mut rt_errors = process.errors.clone();
    rt_errors.extend(thread_errors);
    let required_missing = rt_errors.iter().any(RtSetupError::is_required);
    let mut warnings = Vec::new();
    if required_missing && cfg.rt.required {
        drop(guard); // aborts the gate: Stop to the device, no tick runs
        let _ = rt.join();
        return Err(AppError::Usage(format!(
            "cannot run in real time: {}. Refusing because rt.required = true: run fesd as the fesd systemd service (LimitRTPRIO, LimitMEMLOCK=infinity) or as root, or pass --set rt.required=false to run best-effort",
            join_errors(&rt_errors)
        )));
    }
    if required_missing {
        let line = format!(
            "running best-effort (rt.required = false): {}",
            join_errors(&rt_errors)
        );
        eprintln!("fesd: warning: {line}");
        warnings.push(line);
    } else if !rt_errors.is_empty() {
        let line = join_errors(&rt_errors);
        eprintln!("fesd: note: {line}");
        warnings.push(line);
    }

    // The live interface (also the `fesd stop` path): refuse to start without it.
    let channels = u8::try_from(cfg.stimulator.channels.len()).unwrap_or(u8::MAX);
    let event_channel = EventChannel::new();
    let events = event_channel.sender();
    let bridge = match spawn_bridge(
        BridgeSettings {
            instance: cfg.telemetry.instance.clone(),
            publish_state: cfg.telemetry.live,
            rate_hz: cfg.loop_.rate_hz,
            channels,
            rt_cpu,
        },
        live_rx,
        Arc::clone(&shared),
        events.clone(),
        BRIDGE_STARTUP_TIMEOUT,
    ) {
        Ok(b) => b,
        Err(e) => {
            drop(guard);
            let _ = rt.join();
            return Err(AppError::Runtime(format!("{e}; nothing was stimulated")));
        }
    };

    // The session's time origin, paired with the wall clock, right before the recorder opens
    // and the loop starts (t_ns of the first tick is the recorder's opening time, < 1 ms).
    let clock = MonotonicClock;
    let origin_mono_ns = clock.now_ns();
    let origin_unix_ns = unix_now_ns();
    shared.set_origin(origin_mono_ns, origin_unix_ns);
    let sink = match open_recorder(cfg, record, args.record.is_some(), origin_unix_ns, devices) {
        Ok(s) => s,
        Err(e) => {
            drop(guard);
            let _ = rt.join();
            let _ = bridge.stop_and_join(BRIDGE_JOIN_TIMEOUT);
            return Err(e);
        }
    };
    let recorder = spawn_recorder(
        sink,
        rec_rx,
        event_channel,
        Arc::clone(&shared),
        cfg.loop_.period_s(),
        rt_cpu,
    )
    .map_err(|e| AppError::Runtime(format!("cannot start the recorder thread: {e}")))?;
    for w in &warnings {
        events.send(0, "rt_setup", w.clone());
    }
    let rt_line = describe_rt(cfg, rt_cpu, &rt_errors, process.memory_locked);
    events.send(0, "session_start", rt_line.clone());
    eprintln!(
        "fesd: session {} on the simulated leg, {} Hz, {}; live fesd/{}/*; {}",
        cfg.subject.id,
        cfg.loop_.rate_hz,
        rt_line,
        cfg.telemetry.instance,
        if duration_s > 0.0 {
            format!("{duration_s} s (Ctrl-C stops)")
        } else {
            "until stopped (Ctrl-C)".to_string()
        }
    );

    // Devices are open, memory is locked: go.
    shared.set_gate(StartGate::Go);
    let _ = sd_notify::notify(&[sd_notify::NotifyState::Ready]);

    let thread_failure = supervise(cfg, &shared, &signals, &events, &rt, &recorder, &bridge);

    let _ = sd_notify::notify(&[sd_notify::NotifyState::Stopping]);
    let exit = rt.join();
    drop(guard);
    let bridge_report = stop_bridge(bridge);
    let (end, stats) = match exit {
        RtExit::Ran { end, stats } => (Some(end), stats),
        RtExit::Aborted | RtExit::Panicked => (None, Box::new(LoopStats::new())),
    };
    let mut loop_summary = loop_figures(cfg, &stats);
    loop_summary.end_reason = match end {
        Some(e) => end_reason(e.cause, e.fault_flags),
        None => "the rt thread failed (internal error); Stop was sent".to_string(),
    };
    if let Some(e) = end {
        loop_summary.fault_flags = e.fault_flags;
        loop_summary.supervisor_state = e.state as u8;
    }
    let report = recorder.finish(loop_summary.clone(), RECORDER_FINISH_TIMEOUT);
    let (summary, record_error) = match report {
        Ok(r) => (r.summary, r.error.map(|e| e.to_string())),
        Err(e) => (loop_summary, Some(e.to_string())),
    };
    println!("{summary}");
    if let Some(b) = bridge_report
        && b.publish_errors > 0
    {
        eprintln!(
            "fesd: note: {} live samples could not be published",
            b.publish_errors
        );
    }
    if let Some(path) = &args.summary_json {
        write_summary_json(
            path,
            &summary,
            &stats,
            cfg,
            rt_cpu,
            &rt_errors,
            process.memory_locked,
        )?;
    }
    if let Some(msg) = thread_failure {
        return Ok(Outcome::Faulted(msg));
    }
    let Some(end) = end else {
        return Ok(Outcome::Faulted(
            "the rt thread failed (internal error); Stop was sent to the stimulator".to_string(),
        ));
    };
    Ok(match end.cause {
        StopCause::Fault => {
            let mut msg = fault_message(end.fault_flags);
            if end.fault_flags & FaultFlags::RECORDER != 0
                && let Some(e) = &record_error
            {
                msg.push_str(&format!(" ({e})"));
            }
            Outcome::Faulted(msg)
        }
        StopCause::RampTimeout => Outcome::Faulted(
            "the normal stop did not finish its ramp-down in time; output was zeroed at once (this is a bug)".to_string(),
        ),
        StopCause::Emergency => Outcome::EmergencyStopped,
        StopCause::Operator => Outcome::Stopped,
        StopCause::SessionEnd => match record_error {
            Some(e) => Outcome::Faulted(format!("the session ran, but the recording failed: {e}")),
            None => Outcome::Completed,
        },
    })
}

/// The main thread's duty while the loop runs: signals → commands, heartbeat → watchdog, and
/// the telemetry threads kept alive. Returns a message when a telemetry thread died before the
/// loop ended (a bug): the recorder's death latches the recorder fault, the bridge's (the live
/// view and the `fesd stop` path are gone) a normal stop.
fn supervise(
    cfg: &Config,
    shared: &RtShared,
    signals: &TerminationSignals,
    events: &EventSender,
    rt: &crate::rt::RtThread,
    recorder: &crate::telemetry::RecorderThread,
    bridge: &BridgeThread,
) -> Option<String> {
    let mut failure: Option<String> = None;
    let watchdog_every = sd_notify::watchdog_enabled().map(|d| d / 2);
    let stall_after = HEARTBEAT_STALL_MIN.max(Duration::from_nanos(
        cfg.loop_.period_ns() * u64::from(HEARTBEAT_STALL_PERIODS),
    ));
    let mut handled_signals = 0usize;
    let mut last_beat = shared.heartbeat();
    let mut last_beat_at = Instant::now();
    let mut last_feed = Instant::now();
    let mut last_status = Instant::now();
    let mut stalled = false;
    while !rt.is_finished() {
        std::thread::sleep(MAIN_POLL);
        let n = signals.count();
        if n > handled_signals {
            let name = signals.last_name();
            let (cmd, what) = if handled_signals == 0 && n == 1 {
                (
                    OperatorCmd::Stop,
                    "normal stop (ramp down); send it again for an emergency stop",
                )
            } else {
                (
                    OperatorCmd::EmergencyStop,
                    "emergency stop (output zero at once)",
                )
            };
            shared.command(cmd);
            handled_signals = n;
            eprintln!("fesd: {name}: {what}");
            events.send(0, "signal", format!("{name}: {what}"));
        }
        let beat = shared.heartbeat();
        let now = Instant::now();
        if beat != last_beat {
            last_beat = beat;
            last_beat_at = now;
            if stalled {
                stalled = false;
                events.send(
                    0,
                    "heartbeat",
                    "the rt heartbeat advances again".to_string(),
                );
            }
        } else if !stalled
            && shared.gate() == StartGate::Go
            && !shared.is_finished()
            && now - last_beat_at > stall_after
        {
            stalled = true;
            shared.latch_fault(FaultFlags::HEARTBEAT);
            let msg = format!(
                "the rt heartbeat has not advanced for {:?}; watchdog no longer fed, fault latched",
                now - last_beat_at
            );
            eprintln!("fesd: {msg}");
            events.send(0, "heartbeat", msg);
        }
        if let Some(every) = watchdog_every
            && !stalled
            && now - last_feed >= every
        {
            let _ = sd_notify::notify(&[sd_notify::NotifyState::Watchdog]);
            last_feed = now;
        }
        if now - last_status >= STATUS_INTERVAL {
            let status = format!("running: {beat} ticks");
            let _ = sd_notify::notify(&[sd_notify::NotifyState::Status(&status)]);
            last_status = now;
        }
        if failure.is_none() && !shared.is_finished() {
            if recorder.is_finished() {
                shared.latch_fault(FaultFlags::RECORDER);
                let msg = "the recorder thread ended during the session (internal error); stimulation stopped".to_string();
                eprintln!("fesd: {msg}");
                failure = Some(msg);
            } else if bridge.is_finished() {
                shared.command(OperatorCmd::Stop);
                let msg = "the live interface thread ended during the session (internal error); the session was stopped".to_string();
                eprintln!("fesd: {msg}");
                events.send(0, "bridge_failed", msg.clone());
                failure = Some(msg);
            }
        }
    }
    failure
}

fn stop_bridge(bridge: BridgeThread) -> Option<crate::telemetry::BridgeReport> {
    let r = bridge.stop_and_join(BRIDGE_JOIN_TIMEOUT);
    if r.is_none() {
        eprintln!("fesd: note: the live bridge did not end in time");
    }
    r
}
