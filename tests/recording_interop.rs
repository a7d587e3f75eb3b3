//! Done-criterion of the recording: `fesd simulate` recordings read with the official Python
//! `mcap` + `mcap-ros2-support` packages (scripts/interop/check_mcap.py), which decode every
//! message of every channel and check the fixed names and types of architecture.md §5 and §8,
//! the time axis and the metadata; a finished file cut at several places inside its data
//! section yields, through the streaming reader, every message of its complete chunks.
//! Skips (with a SKIP line) when FESD_TEST_PYTHON is not set.

use std::path::Path;
use std::process::Command;

const CONFIG: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/config/subject.toml");
const SCRIPT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/scripts/interop/check_mcap.py");

fn python() -> Option<String> {
    let p = std::env::var("FESD_TEST_PYTHON").ok();
    if p.is_none() {
        eprintln!(
            "SKIP: FESD_TEST_PYTHON is not set; MCAP interop checks with the Python reader are skipped"
        );
    }
    p
}

/// Run `fesd simulate` into `out` with `sets`; it must exit with `code`.
fn simulate(out: &Path, duration_s: &str, sets: &[&str], code: i32) {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_fesd"));
    cmd.args([
        "simulate",
        "-q",
        "--config",
        CONFIG,
        "--duration",
        duration_s,
    ]);
    for s in sets {
        cmd.args(["--set", s]);
    }
    let run = cmd.arg("--out").arg(out).output().expect("fesd runs");
    assert_eq!(
        run.status.code(),
        Some(code),
        "fesd simulate {sets:?}: {}",
        String::from_utf8_lossy(&run.stderr)
    );
}

/// Run the checker; returns its JSON report (panics with the report when a check failed).
fn check(python: &str, file: &Path, flags: &[&str]) -> serde_json::Value {
    let out = Command::new(python)
        .arg(SCRIPT)
        .arg(file)
        .args(flags)
        .output()
        .expect("python runs");
    let report = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "check_mcap.py {flags:?} failed on {}:\n{report}\n{}",
        file.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_str(&report).expect("the report is JSON")
}

fn count(v: &serde_json::Value, topic: &str) -> u64 {
    v["channels"][topic]["messages"]
        .as_u64()
        .unwrap_or(u64::MAX)
}

#[test]
fn the_demo_session_decodes_in_the_official_reader() {
    let Some(py) = python() else { return };
    let dir = tempfile::tempdir().expect("tempdir");
    let f = dir.path().join("demo.mcap");
    simulate(&f, "10", &[], 0);
    let v = check(&py, &f, &[]);
    assert_eq!(count(&v, "/fesd/state"), 1001);
    assert_eq!(count(&v, "/fesd/sensor/raw"), 1001);
    for topic in ["/fesd/stim/tx", "/fesd/stim/rx"] {
        assert_eq!(count(&v, topic), 0, "{topic} is registered and empty");
    }
    assert_eq!(v["metadata"]["fesd.session"]["subject_id"], "demo");
    assert_eq!(v["metadata"]["fesd.session"]["loop_rate_hz"], "100");
}

#[test]
fn a_1_khz_session_decodes_in_the_official_reader() {
    let Some(py) = python() else { return };
    let dir = tempfile::tempdir().expect("tempdir");
    let f = dir.path().join("khz.mcap");
    simulate(&f, "10", &["loop.rate_hz=1000"], 0);
    let v = check(&py, &f, &[]);
    assert_eq!(count(&v, "/fesd/state"), 10_001);
    assert!(count(&v, "/fesd/cycle") > 0);
    assert_eq!(v["metadata"]["fesd.session"]["loop_rate_hz"], "1000");
}

#[test]
fn a_stimulating_session_with_events_decodes_in_the_official_reader() {
    let Some(py) = python() else { return };
    let dir = tempfile::tempdir().expect("tempdir");
    for (name, comp) in [("zstd", "zstd"), ("lz4", "lz4"), ("none", "none")] {
        let f = dir.path().join(format!("stim-{name}.mcap"));
        let c = format!("telemetry.compression={comp}");
        simulate(&f, "20", &["controller.kind=stim-test", &c], 0);
        let v = check(&py, &f, &["--expect-stim", "--expect-events"]);
        assert!(v["pw_max_us"].as_f64().unwrap_or(0.0) > 0.0);
        assert!(count(&v, "/fesd/event") > 3, "{name}");
    }
    // a latched fault ends the session (exit 1) and is recorded as an error event
    let f = dir.path().join("fault.mcap");
    let sets = ["controller.kind=constant", "controller.pw_us=100"];
    simulate(&f, "5", &sets, 1);
    let v = check(&py, &f, &["--expect-events"]);
    assert_eq!(v["events"]["fault.angle_limit"], 1);
    assert!(v["event_severities"]["error"].as_u64().unwrap_or(0) >= 1);
}

#[test]
fn a_cut_recording_yields_every_message_of_its_complete_chunks() {
    let Some(py) = python() else { return };
    let dir = tempfile::tempdir().expect("tempdir");
    let f = dir.path().join("cut.mcap");
    let sets = [
        "loop.rate_hz=1000",
        "telemetry.chunk_kb=32",
        "controller.kind=stim-test",
    ];
    simulate(&f, "20", &sets, 0);
    let v = check(&py, &f, &["--truncation", "--cuts", "9"]);
    let cuts = v["cuts"].as_array().expect("cuts");
    assert!(cuts.len() >= 9);
    assert!(cuts.iter().all(|c| c["read"] == c["expected"]), "{v}");
    assert!(cuts.iter().any(|c| c["read"].as_u64().unwrap_or(0) > 0));
}
