//! A session killed mid-recording (SIGKILL: no finish, no summary) leaves a file that both
//! fesd's reader and, when FESD_TEST_PYTHON is set, the official Python streaming reader read
//! up to its last complete chunk, every tick in sequence.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use fesd::replay::{Recording, RecordingEnd};

const CONFIG: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/config/subject.toml");
const SCRIPT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/scripts/interop/check_mcap.py");

/// Bytes the recording must reach before the process is killed.
const KILL_AT_BYTES: u64 = 2_000_000;
/// Longest wait for the recording to grow that far (a watchdog, not a timing assertion).
const WAIT_LIMIT: Duration = Duration::from_secs(120);

#[test]
fn a_killed_session_leaves_a_recording_readable_to_its_last_chunk() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("crash.mcap");
    // A simulated day at 1 kHz: it cannot finish before the kill.
    let mut child = Command::new(env!("CARGO_BIN_EXE_fesd"))
        .args(["simulate", "-q", "--config", CONFIG, "--duration", "86400"])
        .args([
            "--set",
            "loop.rate_hz=1000",
            "--set",
            "telemetry.chunk_kb=64",
        ])
        .arg("--out")
        .arg(&path)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("fesd starts");
    let started = Instant::now();
    loop {
        let len = std::fs::metadata(&path).map_or(0, |m| m.len());
        if len >= KILL_AT_BYTES {
            break;
        }
        if let Ok(Some(status)) = child.try_wait() {
            panic!("fesd simulate ended before it was killed: {status}");
        }
        assert!(started.elapsed() < WAIT_LIMIT, "the recording did not grow");
        std::thread::sleep(Duration::from_millis(20));
    }
    child.kill().expect("kill");
    child.wait().expect("reaped");

    let r = Recording::open(&path).expect("a crashed recording opens");
    let RecordingEnd::Truncated { messages, .. } = r.end() else {
        panic!("a killed session cannot be complete: {}", r.end());
    };
    assert!(*messages > 0);
    assert!(r.summary().is_none());
    let states = r.collect_states().expect("every readable state decodes");
    assert!(states.len() > 1000, "{} states", states.len());
    assert!(states.iter().enumerate().all(|(i, s)| s.tick == i as u64));
    assert_eq!(
        r.events().first().map(|e| e.kind.as_str()),
        Some("session.start")
    );

    check_with_python(&path, states.len() as u64);
}

fn check_with_python(path: &Path, states: u64) {
    let Ok(python) = std::env::var("FESD_TEST_PYTHON") else {
        eprintln!(
            "SKIP: FESD_TEST_PYTHON is not set; the Python reader check of a crashed recording is skipped"
        );
        return;
    };
    let out = Command::new(python)
        .arg(SCRIPT)
        .arg(path)
        .arg("--partial")
        .output()
        .expect("python runs");
    let report = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{report}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_str(&report).expect("JSON report");
    assert_eq!(
        v["messages"]["/fesd/state"].as_u64(),
        Some(states),
        "{report}"
    );
    assert!(v["stopped_with"].is_string(), "{report}");
}
