//! `fesd run` as a live daemon on the simulated leg: operator stop paths (iceoryx2 STOP,
//! EMERGENCY_STOP, SIGTERM, a second SIGINT), refused commands, one daemon per instance, the
//! demo session, and what happens without real-time privileges. Every daemon uses its own
//! `telemetry.instance`, and every wait is bounded.
//!
//! The recording of `fesd run` (demo decodes, SIGKILL leaves a replayable file) is tested in
//! rt_recording.rs.

#[path = "util/daemon.rs"]
mod daemon;

use std::time::Duration;

use daemon::{Daemon, STIMULATING, StateWatcher, fesd_stop};
use fesd::safety::SupervisorState;
use fesd::telemetry::CommandClient;
use fesd::telemetry::live::{COMMAND_STOP, REPLY_ACCEPTED, REPLY_REFUSED_UNKNOWN};
use nix::sys::signal::Signal;

const START: Duration = Duration::from_secs(10);
const END: Duration = Duration::from_secs(20);

fn start_stimulating(test: &str) -> (Daemon, StateWatcher) {
    let d = Daemon::start(test, STIMULATING);
    let mut w = StateWatcher::connect(&d.instance, START);
    w.wait_until(START, "full stimulation", |s| s.pw_us[0] >= 150.0 - 1e-3);
    (d, w)
}

/// Samples from the first one that shows `pred` on, with the one before.
fn from_first(w: &StateWatcher, pred: impl Fn(&fesd::telemetry::StateSample) -> bool) -> usize {
    w.samples
        .iter()
        .position(pred)
        .expect("the expected sample arrived")
}

fn assert_ramped_down(w: &StateWatcher) {
    let i = from_first(w, |s| {
        s.supervisor_state == SupervisorState::RampingDown as u8
    });
    assert!(
        w.samples[i - 1].pw_us[0] >= 150.0 - 1e-3,
        "not stimulating before the stop"
    );
    let ramp: Vec<f32> = w.samples[i..].iter().map(|s| s.pw_us[0]).collect();
    assert!(
        ramp.len() >= 10,
        "ramp of only {} samples: {ramp:?}",
        ramp.len()
    );
    for pair in ramp.windows(2) {
        assert!(
            pair[1] <= pair[0],
            "pulse width rose during the ramp: {ramp:?}"
        );
    }
    let last = w.samples.last().expect("samples");
    assert_eq!(last.supervisor_state, SupervisorState::Stopped as u8);
    assert_eq!(last.pw_us, [0.0; 4]);
    assert_eq!(last.final_sample, 1);
}

#[test]
fn stop_via_iceoryx2_ramps_down_and_exits_3() {
    let (d, mut w) = start_stimulating("stop");
    let (code, out, err) = fesd_stop(&["--service", &d.instance, "--wait"]);
    assert_eq!(code, Some(0), "fesd stop failed: {out}{err}");
    assert!(out.contains("STOP accepted"), "{out}");
    assert!(out.contains("session ended"), "{out}");
    w.wait_final(END);
    let exit = d.wait(END);
    assert_eq!(exit.code, Some(3), "{exit:?}");
    assert!(
        exit.stdout.contains("ended: operator stop"),
        "{}",
        exit.stdout
    );
    assert_ramped_down(&w);
}

#[test]
fn sigterm_behaves_like_stop() {
    let (d, mut w) = start_stimulating("sigterm");
    d.signal(Signal::SIGTERM);
    w.wait_final(END);
    let exit = d.wait(END);
    assert_eq!(exit.code, Some(3), "{exit:?}");
    assert!(
        exit.stderr.contains("SIGTERM: normal stop"),
        "{}",
        exit.stderr
    );
    assert_ramped_down(&w);
}

#[test]
fn emergency_stop_zeroes_output_within_one_tick_and_exits_4() {
    let (d, mut w) = start_stimulating("estop");
    let (code, out, err) = fesd_stop(&["--service", &d.instance, "--emergency"]);
    assert_eq!(code, Some(0), "fesd stop --emergency failed: {out}{err}");
    w.wait_final(END);
    let exit = d.wait(END);
    assert_eq!(exit.code, Some(4), "{exit:?}");
    // The tick that saw the command already has zero output, and it is the tick right after
    // the last stimulating one.
    let i = from_first(&w, |s| {
        s.operator == fesd::rt::OperatorCmd::EmergencyStop as u8
    });
    let (before, at) = (&w.samples[i - 1], &w.samples[i]);
    assert!(before.pw_us[0] >= 150.0 - 1e-3);
    assert_eq!(at.tick, before.tick + 1);
    assert_eq!(at.pw_us, [0.0; 4]);
    assert_eq!(at.supervisor_state, SupervisorState::EmergencyStopped as u8);
    assert_eq!(at.final_sample, 1);
}

#[test]
fn a_second_sigint_is_an_emergency_stop() {
    // The slowest ramp config accepts (a stop from safety.pw_max_us = 300 µs within 1 s:
    // 300 µs/s, so 0.5 s from 150 µs) so that the second signal lands during it; the leg starts
    // hanging so the slow ramp-up never leaves the angle window.
    let d = Daemon::start(
        "sigint2",
        &[
            "--set",
            "rt.stall_fault_ms=500",
            "--set",
            "leg.initial_angle_deg=90",
            "--duration",
            "10",
            "--set",
            "controller.kind=constant",
            "--set",
            "controller.pw_us=150",
            "--set",
            "safety.pw_slew_us_per_s=300",
            "--set",
            "safety.max_burst_s=10",
        ],
    );
    let mut w = StateWatcher::connect(&d.instance, START);
    w.wait_until(Duration::from_secs(10), "full stimulation", |s| {
        s.pw_us[0] >= 150.0 - 1e-3
    });
    d.signal(Signal::SIGINT);
    w.wait_until(END, "the ramp-down", |s| {
        s.supervisor_state == SupervisorState::RampingDown as u8
    });
    d.signal(Signal::SIGINT);
    w.wait_final(END);
    let exit = d.wait(END);
    assert_eq!(exit.code, Some(4), "{exit:?}");
    let last = w.samples.last().expect("samples");
    assert_eq!(
        last.supervisor_state,
        SupervisorState::EmergencyStopped as u8
    );
    assert_eq!(last.pw_us, [0.0; 4]);
    assert!(
        exit.stderr.contains("SIGINT: emergency stop"),
        "{}",
        exit.stderr
    );
}

#[test]
fn a_command_other_than_stop_is_refused_and_the_session_goes_on() {
    let (d, mut w) = start_stimulating("refused");
    let client = CommandClient::connect(&d.instance).expect("command service");
    let reply = client.send(7, Duration::from_secs(5)).expect("reply");
    assert_eq!(reply.status, REPLY_REFUSED_UNKNOWN);
    let n = w.samples.len();
    w.wait_until(Duration::from_secs(5), "more samples", |s| {
        s.supervisor_state == 0
    });
    std::thread::sleep(Duration::from_millis(200));
    w.poll();
    assert!(
        w.samples.len() > n + 5,
        "the session stopped after a refused command"
    );
    assert!(
        w.samples
            .iter()
            .all(|s| s.supervisor_state == 0 && s.operator == 0)
    );
    let reply = client
        .send(COMMAND_STOP, Duration::from_secs(5))
        .expect("reply");
    assert_eq!(reply.status, REPLY_ACCEPTED);
    let exit = d.wait(END);
    assert_eq!(exit.code, Some(3), "{exit:?}");
}

#[test]
fn a_second_daemon_on_the_same_instance_is_refused() {
    let (a, mut w) = start_stimulating("twice");
    let b = std::process::Command::new(daemon::fesd_bin())
        .args([
            "run",
            "--config",
            daemon::demo_config().to_str().expect("utf-8"),
            "--duration",
            "5",
            "--set",
            &format!("telemetry.instance={}", a.instance),
        ])
        .current_dir(a.dir())
        .output()
        .expect("second fesd runs");
    assert_eq!(b.status.code(), Some(1));
    let err = String::from_utf8_lossy(&b.stderr);
    assert!(err.contains("another fesd session already runs"), "{err}");
    assert!(err.contains("nothing was stimulated"), "{err}");
    // The first one is unaffected.
    let n = w.samples.len();
    std::thread::sleep(Duration::from_millis(200));
    w.poll();
    assert!(w.samples.len() > n);
    assert!(w.samples.iter().all(|s| s.fault_flags == 0));
    a.signal(Signal::SIGTERM);
    assert_eq!(a.wait(END).code, Some(3));
}

#[test]
fn fesd_stop_without_a_session_says_so_and_exits_1() {
    let instance = daemon::unique_instance("nobody");
    let (code, _out, err) = fesd_stop(&["--service", &instance]);
    assert_eq!(code, Some(1));
    assert!(err.contains("no fesd session is running"), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
}

#[test]
fn the_demo_session_runs_20_s_exits_0_and_prints_latency_percentiles() {
    let d = Daemon::start("demo20", &["--duration", "20"]);
    let exit = d.wait(Duration::from_secs(60));
    assert_eq!(exit.code, Some(0), "{exit:?}");
    let line = exit
        .stdout
        .lines()
        .find(|l| l.starts_with("wake-up latency [us]:"))
        .unwrap_or_else(|| panic!("no latency line in:\n{}", exit.stdout));
    for field in ["p50", "p99", "p99.9", "max"] {
        assert!(line.contains(field), "{line}");
    }
    assert!(
        exit.stdout.contains("ended: session.duration_s reached"),
        "{}",
        exit.stdout
    );
    // 20 s at 100 Hz.
    let ticks: u64 = exit
        .stdout
        .lines()
        .find_map(|l| l.strip_prefix("session: "))
        .and_then(|l| l.split(", ").nth(1))
        .and_then(|t| t.split(' ').next())
        .and_then(|t| t.parse().ok())
        .expect("tick count in the summary");
    assert!((1_990..=2_010).contains(&ticks), "{ticks} ticks");
}

/// How to run fesd without CAP_SYS_NICE and CAP_IPC_LOCK here, if at all.
fn unprivileged_wrapper() -> Option<Vec<&'static str>> {
    if !fesd::rt::setup::may_use_fifo(80) {
        return Some(Vec::new()); // already unprivileged
    }
    let setpriv = ["/usr/bin/setpriv", "/bin/setpriv"]
        .into_iter()
        .find(|p| std::path::Path::new(p).exists())?;
    // Dropping both from the bounding set removes them from root's capabilities after exec;
    // RLIMIT_RTPRIO 0 leaves no other way to SCHED_FIFO.
    Some(vec![
        setpriv,
        "--bounding-set=-sys_nice,-ipc_lock",
        "--inh-caps=-all",
        "prlimit",
        "--rtprio=0",
        "--memlock=8388608",
        "--",
    ])
}

#[test]
fn without_privileges_rt_required_refuses_in_one_line_with_exit_2() {
    let Some(wrapper) = unprivileged_wrapper() else {
        eprintln!("SKIP: cannot run fesd without real-time privileges here (no setpriv)");
        return;
    };
    let d = Daemon::start_with(
        "noprivreq",
        &["--duration", "2", "--set", "rt.required=true"],
        Some(&wrapper),
    );
    let exit = d.wait(END);
    assert_eq!(exit.code, Some(2), "{exit:?}");
    let lines: Vec<&str> = exit.stderr.lines().collect();
    assert_eq!(lines.len(), 1, "not one line: {}", exit.stderr);
    assert!(lines[0].contains("cannot run in real time"), "{}", lines[0]);
    assert!(lines[0].contains("SCHED_FIFO priority 80"), "{}", lines[0]);
    assert!(lines[0].contains("rt.required = true"), "{}", lines[0]);
    assert!(exit.stdout.is_empty(), "{}", exit.stdout);
}

#[test]
fn without_privileges_best_effort_runs_and_says_so() {
    let Some(wrapper) = unprivileged_wrapper() else {
        eprintln!("SKIP: cannot run fesd without real-time privileges here (no setpriv)");
        return;
    };
    let d = Daemon::start_with(
        "noprivbe",
        &["--duration", "2", "--set", "rt.required=false"],
        Some(&wrapper),
    );
    let exit = d.wait(END);
    assert_eq!(exit.code, Some(0), "{exit:?}");
    let warnings: Vec<&str> = exit
        .stderr
        .lines()
        .filter(|l| l.contains("running best-effort"))
        .collect();
    assert_eq!(warnings.len(), 1, "{}", exit.stderr);
    assert!(warnings[0].contains("SCHED_FIFO"), "{}", warnings[0]);
    assert!(exit.stdout.contains("wake-up latency"), "{}", exit.stdout);
}

#[test]
fn systemd_gets_ready_then_watchdog_pings_while_the_loop_runs_then_stopping() {
    use std::os::unix::net::UnixDatagram;
    let dir = tempfile::tempdir().expect("tempdir");
    let sock_path = dir.path().join("notify.sock");
    let sock = UnixDatagram::bind(&sock_path).expect("notify socket");
    sock.set_read_timeout(Some(Duration::from_millis(100)))
        .expect("timeout");
    let d = Daemon::start_env(
        "notify",
        &["--duration", "10"],
        &[
            ("NOTIFY_SOCKET", sock_path.to_str().expect("utf-8")),
            // 200 ms: fed every 100 ms while the heartbeat advances.
            ("WATCHDOG_USEC", "200000"),
        ],
    );
    let mut messages: Vec<String> = Vec::new();
    let mut buf = [0u8; 4096];
    let t0 = std::time::Instant::now();
    let mut stopped_at = None;
    while t0.elapsed() < Duration::from_secs(15) {
        if let Ok(n) = sock.recv(&mut buf) {
            messages.push(String::from_utf8_lossy(&buf[..n]).into_owned());
        }
        let pings = messages.iter().filter(|m| m.contains("WATCHDOG=1")).count();
        if stopped_at.is_none() && pings >= 5 {
            d.signal(Signal::SIGTERM);
            stopped_at = Some(messages.len());
        }
        if messages.iter().any(|m| m.contains("STOPPING=1")) {
            break;
        }
    }
    let exit = d.wait(END);
    assert_eq!(exit.code, Some(3), "{exit:?}");
    let ready = messages
        .iter()
        .position(|m| m.contains("READY=1"))
        .unwrap_or_else(|| panic!("no READY=1 in {messages:?}"));
    let first_ping = messages
        .iter()
        .position(|m| m.contains("WATCHDOG=1"))
        .unwrap_or_else(|| panic!("no watchdog ping in {messages:?}"));
    assert!(
        ready < first_ping,
        "watchdog fed before READY: {messages:?}"
    );
    assert!(stopped_at.is_some(), "too few watchdog pings: {messages:?}");
    assert!(
        messages.last().is_some_and(|m| m.contains("STOPPING=1")),
        "{messages:?}"
    );
}
