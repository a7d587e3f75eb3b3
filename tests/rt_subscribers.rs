//! Slow and dead subscribers never affect the loop (architecture.md §6): a subscriber that
//! never reads, and one whose process is killed mid-session, leave the loop's timing as it is
//! without them, the bridge keeps up (no live drops), and a healthy subscriber keeps getting
//! every sample.
//!
//! Timing is compared, never asserted in absolute microseconds: each test runs the same 1000 Hz
//! session once without and once with the misbehaving subscriber, and the figures must stay
//! within generous ratios (the machine is shared and noisy).

#[path = "util/daemon.rs"]
mod daemon;

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use daemon::{Daemon, StateWatcher, read_summary};
use fesd::telemetry::StateSample;
use iceoryx2::prelude::*;

const SESSION_S: &str = "3";
const END: Duration = Duration::from_secs(30);

struct Figures {
    p50_us: f64,
    p99_us: f64,
    missed: u64,
    ticks: u64,
    live_drops: u64,
}

fn session_args(summary: &std::path::Path) -> Vec<String> {
    [
        "--duration",
        SESSION_S,
        "--set",
        "loop.rate_hz=1000",
        "--set",
        "rt.overrun_fault_streak=1000",
        "--summary-json",
        summary.to_str().expect("utf-8"),
    ]
    .iter()
    .map(|s| (*s).to_string())
    .collect()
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

/// One session with nothing but a healthy subscriber: the reference figures.
fn baseline(test: &str) -> Figures {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("summary.json");
    let args = session_args(&path);
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    let d = Daemon::start(test, &refs);
    let mut healthy = StateWatcher::connect(&d.instance, Duration::from_secs(10));
    let exit = d.wait(END);
    assert_eq!(exit.code, Some(0), "{exit:?}");
    healthy.poll();
    figures(&read_summary(&path))
}

fn assert_unaffected(without: &Figures, with: &Figures, healthy: &[StateSample]) {
    // The bridge kept up and the healthy subscriber saw (nearly) every tick.
    assert_eq!(with.live_drops, 0, "the live queue overflowed");
    let seen = healthy.len() as u64;
    assert!(
        seen * 100 >= with.ticks * 95,
        "the healthy subscriber got {seen} of {} samples",
        with.ticks
    );
    // Timing: generous ratios against the run without the misbehaving subscriber.
    let p50_ref = without.p50_us.max(1.0);
    let p99_ref = without.p99_us.max(2.0 * p50_ref);
    assert!(
        with.p50_us <= 3.0 * p50_ref,
        "median wake-up latency {} us vs {} us without",
        with.p50_us,
        without.p50_us
    );
    assert!(
        with.p99_us <= 5.0 * p99_ref,
        "p99 wake-up latency {} us vs {} us without",
        with.p99_us,
        without.p99_us
    );
    assert!(
        with.missed <= without.missed + with.ticks / 100,
        "{} missed deadlines vs {} without",
        with.missed,
        without.missed
    );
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

#[test]
fn a_stalled_subscriber_does_not_change_the_loops_timing() {
    let without = baseline("stall-ref");

    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("summary.json");
    let args = session_args(&path);
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    let d = Daemon::start("stall", &refs);
    let mut healthy = StateWatcher::connect(&d.instance, Duration::from_secs(10));
    // The stalled one: subscribed with the smallest buffer, never reads.
    let node = NodeBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .expect("node");
    let svc = node
        .service_builder(&ServiceName::new(&format!("fesd/{}/state", d.instance)).expect("name"))
        .publish_subscribe::<StateSample>()
        .open()
        .expect("state service");
    let stalled = svc
        .subscriber_builder()
        .buffer_size(1)
        .create()
        .expect("subscriber");
    let exit = watch_until_exit(d, &mut healthy);
    assert_eq!(exit.code, Some(0), "{exit:?}");
    drop(stalled);
    let with = figures(&read_summary(&path));
    assert_unaffected(&without, &with, &healthy.samples);
}

/// Re-run of this test binary as a separate subscriber process (see the test below).
const CHILD_ENV: &str = "FESD_TEST_CHILD_SUBSCRIBER";

#[test]
#[ignore = "helper: runs only as the child process of a_killed_subscriber_..."]
fn child_subscriber_process() {
    let Ok(instance) = std::env::var(CHILD_ENV) else {
        return;
    };
    let mut w = StateWatcher::connect(&instance, Duration::from_secs(10));
    println!("subscribed");
    // Read for ever (until killed), as a live monitor would.
    let give_up = Instant::now() + Duration::from_secs(60);
    while Instant::now() < give_up {
        w.poll();
        w.samples.clear();
        std::thread::sleep(Duration::from_millis(2));
    }
}

#[test]
fn a_killed_subscriber_does_not_change_the_loops_timing() {
    let without = baseline("kill-ref");

    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("summary.json");
    let args = session_args(&path);
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    let d = Daemon::start("kill", &refs);
    let mut healthy = StateWatcher::connect(&d.instance, Duration::from_secs(10));
    let mut child = Command::new(std::env::current_exe().expect("test binary"))
        .args([
            "child_subscriber_process",
            "--exact",
            "--ignored",
            "--nocapture",
        ])
        .env(CHILD_ENV, &d.instance)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("child subscriber starts");
    // Wait until it is subscribed, then let it read for a while and kill it mid-session.
    let stdout = child.stdout.take().expect("child stdout");
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        use std::io::BufRead;
        for line in std::io::BufReader::new(stdout)
            .lines()
            .map_while(Result::ok)
        {
            if line.contains("subscribed") {
                let _ = tx.send(());
            }
        }
    });
    let subscribed = rx.recv_timeout(Duration::from_secs(10)).is_ok();
    let t_kill = Instant::now() + Duration::from_millis(500);
    while Instant::now() < t_kill {
        healthy.poll();
        std::thread::sleep(Duration::from_millis(5));
    }
    let _ = child.kill(); // SIGKILL
    let _ = child.wait();
    assert!(subscribed, "the child subscriber never subscribed");
    let exit = watch_until_exit(d, &mut healthy);
    assert_eq!(exit.code, Some(0), "{exit:?}");
    let with = figures(&read_summary(&path));
    assert_unaffected(&without, &with, &healthy.samples);
}
