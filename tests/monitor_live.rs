//! `fesd monitor --plain` against live daemons on the simulated leg: it reports a session line
//! by line, follows a daemon that is stopped and started again (and one that is killed), waits
//! with a clear line when nothing runs, and refuses publishers of another payload layout.
//! Every wait is bounded; every test uses its own telemetry.instance.

#[path = "util/daemon.rs"]
mod daemon;

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{Receiver, channel};
use std::time::{Duration, Instant};

use daemon::{Daemon, fesd_bin, fesd_stop, unique_instance};
use fesd::telemetry::StateSample;
use iceoryx2::prelude::*;

/// A `fesd monitor --plain` child whose stdout lines arrive on a channel.
struct PlainMonitor {
    child: Child,
    lines: Receiver<String>,
    seen: Vec<String>,
}

impl PlainMonitor {
    fn start(instance: &str, extra: &[&str]) -> PlainMonitor {
        let mut child = Command::new(fesd_bin())
            .args(["monitor", "--plain", "--service", instance])
            .args(extra)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("fesd monitor starts");
        let out = child.stdout.take().expect("stdout");
        let (tx, lines) = channel();
        std::thread::spawn(move || {
            for line in BufReader::new(out).lines().map_while(Result::ok) {
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        PlainMonitor {
            child,
            lines,
            seen: Vec::new(),
        }
    }

    /// The next line matching `pred`, within `timeout`; fails the test with everything seen.
    fn wait_line(&mut self, timeout: Duration, what: &str, pred: impl Fn(&str) -> bool) -> String {
        let deadline = Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.lines.recv_timeout(left) {
                Ok(line) => {
                    self.seen.push(line.clone());
                    if pred(&line) {
                        return line;
                    }
                }
                Err(_) => panic!(
                    "no line with {what} within {timeout:?}; the monitor printed:\n{}",
                    self.seen.join("\n")
                ),
            }
        }
    }

    /// Wait up to `timeout` for the exit code.
    fn wait_exit(&mut self, timeout: Duration) -> Option<i32> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(st) = self.child.try_wait().expect("try_wait") {
                return st.code();
            }
            if Instant::now() >= deadline {
                let _ = self.child.kill();
                panic!("fesd monitor did not exit within {timeout:?}");
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    fn interrupt(&self) {
        let _ = nix::sys::signal::kill(
            nix::unistd::Pid::from_raw(self.child.id() as i32),
            nix::sys::signal::Signal::SIGINT,
        );
    }
}

impl Drop for PlainMonitor {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// The value after `name ` in a ` | `-separated status line.
fn field<'a>(line: &'a str, name: &str) -> Option<&'a str> {
    line.split(" | ")
        .find_map(|f| f.strip_prefix(name).and_then(|r| r.strip_prefix(' ')))
        .map(|v| v.split(' ').next().unwrap_or(v))
}

fn session_ns(line: &str) -> u64 {
    line.split("session_start_unix_ns ")
        .nth(1)
        .and_then(|r| r.split(')').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no session_start_unix_ns in {line}"))
}

const WAIT: Duration = Duration::from_secs(15);

#[test]
fn plain_mode_reports_a_live_session_line_by_line() {
    let d = Daemon::start(
        "mon_plain",
        &["--duration", "30", "--set", "loop.rate_hz=200"],
    );
    let mut m = PlainMonitor::start(&d.instance, &["--interval", "0.3", "--duration", "20"]);
    let started = m.wait_line(WAIT, "the session start", |l| l.contains("session started"));
    assert!(started.ends_with("200 Hz, 1 channel"), "{started}");
    let mut ticks = Vec::new();
    for _ in 0..3 {
        let line = m.wait_line(WAIT, "a live line", |l| l.contains(" live | "));
        assert!(
            line.starts_with(&format!("fesd/{} live | t ", d.instance)),
            "{line}"
        );
        assert!(line.contains(" | 200 Hz | "), "{line}");
        assert!(
            line.contains(" | supervisor running | no fault | "),
            "{line}"
        );
        // The demo's c2c controller: one of its phases, in words.
        let phase = field(&line, "phase").expect("phase");
        assert!(["idle", "flexion", "extension"].contains(&phase), "{line}");
        let knee: f64 = field(&line, "knee")
            .and_then(|v| v.parse().ok())
            .expect("knee");
        assert!((0.0..=180.0).contains(&knee), "{line}");
        ticks.push(
            field(&line, "tick")
                .and_then(|v| v.parse::<u64>().ok())
                .expect("tick"),
        );
    }
    assert!(ticks.windows(2).all(|w| w[1] > w[0]), "{ticks:?}");
    // 0.3 s apart at 200 Hz: about 60 ticks between lines.
    let step = ticks[2] - ticks[1];
    assert!((30..=120).contains(&step), "{ticks:?}");
    m.interrupt();
    assert_eq!(
        m.wait_exit(WAIT),
        Some(0),
        "SIGINT quits the monitor with 0"
    );
    let (code, _, err) = fesd_stop(&["--service", &d.instance]);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(
        d.wait(WAIT).code,
        Some(3),
        "quitting the monitor left the session running"
    );
}

#[test]
fn the_monitor_follows_a_daemon_that_is_stopped_and_started_again() {
    let a = Daemon::start("mon_restart", &["--duration", "30"]);
    let instance = a.instance.clone();
    let mut m = PlainMonitor::start(&instance, &["--interval", "0.2", "--duration", "60"]);
    let ns_a = session_ns(&m.wait_line(WAIT, "A's start", |l| l.contains("session started")));
    m.wait_line(WAIT, "a live line of A", |l| l.contains(" live | "));
    let (code, _, err) = fesd_stop(&["--service", &instance]);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(a.wait(WAIT).code, Some(3));
    let ended = m.wait_line(WAIT, "A's end", |l| l.contains(": session ended"));
    assert!(ended.contains("session ended (stopped)"), "{ended}");
    m.wait_line(WAIT, "waiting for the next session", |l| {
        l.contains(&format!("waiting for fesd/{instance}/state"))
    });
    let set = format!("telemetry.instance={instance}");
    let b = Daemon::start(
        "mon_restart_b",
        &[
            "--duration",
            "30",
            "--set",
            &set,
            "--set",
            "loop.rate_hz=250",
        ],
    );
    let started = m.wait_line(WAIT, "B's start", |l| l.contains("session started"));
    let ns_b = session_ns(&started);
    assert!(ns_b > ns_a, "B {ns_b} is not after A {ns_a}");
    assert!(started.ends_with("250 Hz, 1 channel"), "{started}");
    let live = m.wait_line(WAIT, "a live line of B", |l| l.contains(" live | "));
    assert!(live.contains(" | 250 Hz | "), "{live}");
    m.interrupt();
    assert_eq!(m.wait_exit(WAIT), Some(0));
    let (code, _, err) = fesd_stop(&["--service", &instance]);
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(b.wait(WAIT).code, Some(3));
}

#[test]
fn the_monitor_follows_a_successor_of_a_killed_daemon() {
    let a = Daemon::start("mon_killed", &["--duration", "30"]);
    let instance = a.instance.clone();
    let mut m = PlainMonitor::start(&instance, &["--interval", "0.2", "--duration", "60"]);
    let ns_a = session_ns(&m.wait_line(WAIT, "A's start", |l| l.contains("session started")));
    m.wait_line(WAIT, "a live line of A", |l| l.contains(" live | "));
    a.signal(nix::sys::signal::Signal::SIGKILL);
    let _ = a.wait(WAIT);
    // No final sample: the monitor must notice the silence by itself.
    m.wait_line(WAIT, "the stale line", |l| l.contains(": stale: no sample"));
    // Start B at once, while the monitor may still hold the dead daemon's service.
    let set = format!("telemetry.instance={instance}");
    let b = Daemon::start("mon_killed_b", &["--duration", "30", "--set", &set]);
    let ns_b = session_ns(&m.wait_line(WAIT, "B's start", |l| l.contains("session started")));
    assert!(ns_b > ns_a);
    m.wait_line(WAIT, "a live line of B", |l| l.contains(" live | "));
    let (code, _, err) = fesd_stop(&["--service", &instance]);
    assert_eq!(code, Some(0), "{err}");
    let exit = b.wait(WAIT);
    assert_eq!(exit.code, Some(3), "{exit:?}");
}

#[test]
fn without_a_session_the_monitor_says_what_it_waits_for() {
    let instance = unique_instance("mon_nobody");
    let mut m = PlainMonitor::start(&instance, &["--interval", "0.2", "--count", "2"]);
    let line = m.wait_line(WAIT, "a waiting line", |_| true);
    assert_eq!(
        line,
        format!("fesd/{instance} waiting for fesd/{instance}/state (no fesd session publishes it)")
    );
    assert_eq!(m.wait_exit(WAIT), Some(0), "--count ends it");
}

#[test]
fn without_a_terminal_the_monitor_says_so_and_exits_2() {
    let out = Command::new(fesd_bin())
        .args(["monitor", "--service", "nobody"])
        .stdin(Stdio::null())
        .output()
        .expect("fesd monitor runs");
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.contains("needs a terminal") && err.contains("--plain"),
        "{err}"
    );
}

/// A publisher on `fesd/<instance>/state` in the test process, publishing `payload` every
/// 20 ms from its own thread for `run_for`.
fn publish_for<T: ZeroCopySend + Copy + std::fmt::Debug + Send + 'static>(
    instance: &str,
    payload: T,
    run_for: Duration,
) -> std::thread::JoinHandle<()> {
    let name = format!("fesd/{instance}/state");
    let (ready_tx, ready_rx) = channel();
    let handle = std::thread::spawn(move || {
        set_log_level(LogLevel::Fatal);
        let node = NodeBuilder::new()
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .expect("node");
        let svc = node
            .service_builder(&ServiceName::new(&name).expect("name"))
            .publish_subscribe::<T>()
            .history_size(1)
            .subscriber_max_buffer_size(16)
            .create()
            .expect("service");
        let publisher = svc.publisher_builder().create().expect("publisher");
        let _ = ready_tx.send(());
        let end = Instant::now() + run_for;
        while Instant::now() < end {
            let _ = publisher.send_copy(payload);
            std::thread::sleep(Duration::from_millis(20));
        }
    });
    ready_rx.recv_timeout(WAIT).expect("test publisher ready");
    handle
}

#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("fesd::StateSample::v999")]
#[repr(C)]
struct FutureSample {
    tick: u64,
}

#[test]
fn a_publisher_of_another_payload_type_is_refused_with_a_clear_message() {
    let instance = unique_instance("mon_foreign");
    let publisher = publish_for(&instance, FutureSample { tick: 1 }, Duration::from_secs(4));
    let mut m = PlainMonitor::start(&instance, &["--interval", "0.5", "--count", "1"]);
    let line = m.wait_line(WAIT, "the refusal", |l| l.contains("refused"));
    assert_eq!(
        line,
        format!(
            "fesd/{instance}: refused fesd/{instance}/state: the session publishes fesd::StateSample::v999 (8 bytes), this monitor reads fesd::StateSample::v1 ({} bytes); use the fesd monitor of the running fesd version",
            std::mem::size_of::<StateSample>()
        )
    );
    let status = m.wait_line(WAIT, "the status line", |_| true);
    assert!(
        status.starts_with(&format!("fesd/{instance} refused fesd/{instance}/state")),
        "{status}"
    );
    assert_eq!(m.wait_exit(WAIT), Some(0));
    let _ = publisher.join();
}

#[test]
fn a_sample_of_another_layout_version_is_refused() {
    let instance = unique_instance("mon_layout");
    let sample = StateSample {
        layout_version: 7,
        session_start_unix_ns: 1,
        ..StateSample::default()
    };
    let publisher = publish_for(&instance, sample, Duration::from_secs(4));
    let mut m = PlainMonitor::start(&instance, &["--interval", "0.5", "--count", "1"]);
    let line = m.wait_line(WAIT, "the refusal", |l| l.contains("refused"));
    assert!(
        line.ends_with("the session publishes state layout version 7, this monitor reads 1; use the fesd monitor of the running fesd version"),
        "{line}"
    );
    assert!(
        !m.seen.iter().any(|l| l.contains("session started")),
        "{:?}",
        m.seen
    );
    assert_eq!(m.wait_exit(WAIT), Some(0));
    let _ = publisher.join();
}
