//! One 1000 Hz `fesd run` session with a misbehaving subscriber beside a healthy one, shared by
//! `tests/rt_subscribers.rs` (what must hold: the session ends normally, the bridge keeps up,
//! the healthy subscriber gets every sample) and `benches/subscribers.rs` (what the loop's
//! timing does, compared side by side with a session without the misbehaving subscriber).
//!
//! Needs `util/daemon.rs` included as `mod daemon` next to it.

#![allow(dead_code)]

use std::io::BufRead;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use iceoryx2::prelude::*;

use super::daemon::{self, Daemon, StateWatcher, fesd_bin, read_summary};

/// Length of one session [s].
pub const SESSION_S: &str = "3";
/// Longest wait for a session to end (a watchdog, not a timing figure).
pub const END: Duration = Duration::from_secs(30);
/// How long the killed subscriber reads before it is killed.
const KILL_AFTER: Duration = Duration::from_millis(500);

/// What sits beside the healthy subscriber.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Beside {
    /// Nothing: the reference session.
    Nothing,
    /// A subscriber with the smallest buffer that never reads.
    Stalled,
    /// A real `fesd monitor --plain`, SIGKILLed mid-session.
    Killed,
}

impl Beside {
    pub fn name(self) -> &'static str {
        match self {
            Beside::Nothing => "reference",
            Beside::Stalled => "stalled",
            Beside::Killed => "killed",
        }
    }
}

/// The session summary's figures.
#[derive(Debug, Clone, Copy)]
pub struct Figures {
    pub p50_us: f64,
    pub p99_us: f64,
    pub missed: u64,
    pub ticks: u64,
    pub live_drops: u64,
}

/// How one session went.
#[derive(Debug)]
pub struct Outcome {
    pub exit: daemon::Exit,
    pub figures: Figures,
    /// Samples the healthy subscriber received.
    pub healthy_seen: u64,
    /// Samples the healthy subscriber received after the misbehaving one was killed.
    pub seen_after_kill: u64,
    /// The killed monitor had printed live state before it was killed.
    pub killed_was_live: bool,
}

fn figures(v: &serde_json::Value) -> Figures {
    let s = &v["summary"];
    Figures {
        p50_us: s["latency"]["p50_us"].as_f64().expect("p50"),
        p99_us: s["latency"]["p99_us"].as_f64().expect("p99"),
        missed: s["missed_deadlines"].as_u64().expect("missed"),
        ticks: s["ticks"].as_u64().expect("ticks"),
        live_drops: s["live_dropped_records"].as_u64().expect("live drops"),
    }
}

/// Poll `w` until the daemon exits, so the healthy subscriber never falls behind.
fn watch_until_exit(d: Daemon, w: &mut StateWatcher) -> daemon::Exit {
    let pid = nix::unistd::Pid::from_raw(d.pid());
    let deadline = Instant::now() + END;
    while nix::sys::signal::kill(pid, None).is_ok() && Instant::now() < deadline {
        w.poll();
        // A zombie still answers kill(0): stop once the final sample is in.
        if w.samples.last().is_some_and(|s| s.final_sample == 1) {
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let exit = d.wait(END);
    w.poll();
    exit
}

/// Run one session named `name` with `beside` next to a healthy subscriber.
pub fn run(name: &str, beside: Beside) -> Outcome {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("summary.json");
    let summary = path.to_str().expect("utf-8").to_string();
    let args = [
        "--duration",
        SESSION_S,
        "--set",
        "loop.rate_hz=1000",
        "--set",
        "rt.stall_fault_ms=500",
        "--summary-json",
        &summary,
    ];
    let d = Daemon::start(name, &args);
    let mut healthy = StateWatcher::connect(&d.instance, Duration::from_secs(10));
    let mut seen_at_kill = None;
    let mut killed_was_live = false;
    let mut stalled = None;
    match beside {
        Beside::Nothing => {}
        Beside::Stalled => {
            let node = NodeBuilder::new()
                .signal_handling_mode(SignalHandlingMode::Disabled)
                .create::<ipc::Service>()
                .expect("node");
            let svc = node
                .service_builder(
                    &ServiceName::new(&format!("fesd/{}/state", d.instance)).expect("name"),
                )
                .publish_subscribe::<fesd::telemetry::StateSample>()
                .open()
                .expect("state service");
            let sub = svc
                .subscriber_builder()
                .buffer_size(1)
                .create()
                .expect("subscriber");
            stalled = Some((sub, svc, node));
        }
        Beside::Killed => {
            let mut child = Command::new(fesd_bin())
                .args([
                    "monitor",
                    "--plain",
                    "--service",
                    &d.instance,
                    "--interval",
                    "0.05",
                ])
                .stdout(Stdio::piped())
                .stderr(Stdio::null())
                .spawn()
                .expect("fesd monitor starts");
            let stdout = child.stdout.take().expect("monitor stdout");
            let (tx, rx) = std::sync::mpsc::channel();
            std::thread::spawn(move || {
                for line in std::io::BufReader::new(stdout)
                    .lines()
                    .map_while(Result::ok)
                {
                    if line.contains(" live | ") {
                        let _ = tx.send(());
                    }
                }
            });
            let deadline = Instant::now() + Duration::from_secs(10);
            while Instant::now() < deadline && !killed_was_live {
                healthy.poll();
                killed_was_live = rx.try_recv().is_ok();
                std::thread::sleep(Duration::from_millis(5));
            }
            let t_kill = Instant::now() + KILL_AFTER;
            while Instant::now() < t_kill {
                healthy.poll();
                std::thread::sleep(Duration::from_millis(5));
            }
            let _ = child.kill(); // SIGKILL
            let _ = child.wait();
            healthy.poll();
            seen_at_kill = Some(healthy.samples.len() as u64);
        }
    }
    let exit = watch_until_exit(d, &mut healthy);
    drop(stalled);
    let healthy_seen = healthy.samples.len() as u64;
    Outcome {
        figures: figures(&read_summary(&path)),
        exit,
        healthy_seen,
        seen_after_kill: seen_at_kill.map_or(0, |n| healthy_seen - n),
        killed_was_live,
    }
}
