//! `fesd run` records its session like `fesd simulate` does: the demo's recording decodes with
//! the official Python MCAP readers, and a daemon killed with SIGKILL mid-session leaves a file
//! that replays up to its last complete chunk (Rust `replay::Recording` and the Python
//! streaming reader). Python checks SKIP when FESD_TEST_PYTHON is unset; the Rust checks always
//! run.

#[path = "util/daemon.rs"]
mod daemon;

use std::path::Path;
use std::process::Command;
use std::time::Duration;

use daemon::{Daemon, StateWatcher};
use fesd::replay::{Recording, RecordingEnd};
use nix::sys::signal::Signal;

const CHECK_MCAP: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/scripts/interop/check_mcap.py");

/// Run check_mcap.py on `path` with `args`; `None` (after a SKIP line) without Python.
fn python_check(path: &Path, args: &[&str]) -> Option<serde_json::Value> {
    let Ok(python) = std::env::var("FESD_TEST_PYTHON") else {
        eprintln!(
            "SKIP: FESD_TEST_PYTHON is not set; the Python MCAP reader check of {} is skipped",
            path.display()
        );
        return None;
    };
    let out = Command::new(python)
        .arg(CHECK_MCAP)
        .arg(path)
        .args(args)
        .output()
        .expect("run check_mcap.py");
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "check_mcap.py printed no JSON ({e}): {}",
            String::from_utf8_lossy(&out.stderr)
        )
    });
    assert!(
        out.status.success(),
        "check_mcap.py failed: {report:#}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    Some(report)
}

#[test]
fn the_demo_runs_recording_and_the_recording_decodes() {
    let out_dir = tempfile::tempdir().expect("tmp");
    let path = out_dir.path().join("demo.mcap");
    let path_s = path.to_str().expect("utf-8");
    let d = Daemon::start("rec_demo", &["--duration", "5", "--record", path_s]);
    let exit = d.wait(Duration::from_secs(40));
    assert_eq!(exit.code, Some(0), "{exit:?}");
    let rec = Recording::open(&path).expect("recording opens");
    assert!(
        rec.is_complete(),
        "a finished session closes its file: {:?}",
        rec.end()
    );
    assert_eq!(rec.session().mode, "run");
    let states = rec.message_count("/fesd/state");
    assert!(
        (490..=510).contains(&states),
        "5 s at 100 Hz: {states} states"
    );
    assert!(rec.summary().is_some(), "fesd.summary written");
    if let Some(report) = python_check(&path, &[]) {
        let n = report["channels"]["/fesd/state"]["messages"]
            .as_u64()
            .unwrap_or(0);
        assert_eq!(n, states, "{report:#}");
    }
}

#[test]
fn a_sigkilled_daemon_leaves_a_recording_that_replays_to_its_last_chunk() {
    let out_dir = tempfile::tempdir().expect("tmp");
    let path = out_dir.path().join("killed.mcap");
    let path_s = path.to_str().expect("utf-8");
    // Small chunks so that a few seconds make several complete ones; stimulating, so that the
    // file holds pulse widths and events, not just a hanging leg.
    let d = Daemon::start(
        "rec_kill",
        &[
            "--duration",
            "60",
            "--record",
            path_s,
            "--set",
            "telemetry.chunk_kb=8",
            "--set",
            "controller.kind=constant",
            "--set",
            "controller.pw_us=150",
            "--set",
            "safety.max_burst_s=10",
            "--set",
            "rt.stall_fault_ms=500",
        ],
    );
    let mut watch = StateWatcher::connect(&d.instance, Duration::from_secs(10));
    watch.wait_until(Duration::from_secs(20), "300 ticks", |s| s.tick >= 300);
    d.signal(Signal::SIGKILL);
    let exit = d.wait(Duration::from_secs(10));
    assert_eq!(exit.code, None, "killed by a signal: {exit:?}");
    let rec = Recording::open(&path).expect("a cut recording still opens");
    assert!(!rec.is_complete(), "no summary after SIGKILL");
    assert!(
        matches!(rec.end(), RecordingEnd::Truncated { .. }),
        "{:?}",
        rec.end()
    );
    let states = rec.collect_states().expect("every complete chunk decodes");
    assert!(
        states.len() >= 100,
        "{} states before the kill",
        states.len()
    );
    assert!(
        states.windows(2).all(|w| w[1].tick == w[0].tick + 1),
        "ticks in order without gaps"
    );
    assert!(
        states.iter().any(|s| s.pw_us[0] > 0.0),
        "the stimulation is in the file"
    );
    if let Some(report) = python_check(&path, &["--partial"]) {
        let n = report["messages"]["/fesd/state"].as_u64().unwrap_or(0);
        assert_eq!(
            n,
            states.len() as u64,
            "Python and Rust read the same complete chunks: {report:#}"
        );
    }
}
