//! Python reads the live interface with ctypes and the `iceoryx2` package (scripts/fesd_live.py):
//! the ctypes mirrors have exactly the Rust layout, a Python subscriber receives the state of a
//! live daemon, and a Python STOP stops it. Skips (with a line saying so) when FESD_TEST_PYTHON
//! is not set.

#[path = "util/daemon.rs"]
mod daemon;

use std::mem::{align_of, offset_of, size_of};
use std::process::Command;
use std::time::Duration;

use daemon::Daemon;
use fesd::telemetry::StateSample;
use fesd::telemetry::live::{CommandReply, CommandRequest};

fn python() -> Option<String> {
    match std::env::var("FESD_TEST_PYTHON") {
        Ok(p) if !p.is_empty() => Some(p),
        _ => {
            eprintln!("SKIP: FESD_TEST_PYTHON is not set (scripts/test-env sets it up)");
            None
        }
    }
}

fn script() -> String {
    format!("{}/scripts/fesd_live.py", env!("CARGO_MANIFEST_DIR"))
}

fn run_py(py: &str, args: &[&str]) -> (Option<i32>, String, String) {
    let out = Command::new(py)
        .arg(script())
        .args(args)
        .output()
        .expect("python runs");
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

macro_rules! offsets {
    ($t:ty; $($f:ident),* $(,)?) => {
        vec![$((stringify!($f), offset_of!($t, $f))),*]
    };
}

#[test]
fn the_python_ctypes_mirror_has_the_rust_layout() {
    let Some(py) = python() else { return };
    let (code, out, err) = run_py(&py, &["layout"]);
    assert_eq!(code, Some(0), "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).expect("layout json");
    let state = &v["fesd::StateSample::v1"];
    assert_eq!(
        state["size"].as_u64(),
        Some(size_of::<StateSample>() as u64)
    );
    assert_eq!(
        state["align"].as_u64(),
        Some(align_of::<StateSample>() as u64)
    );
    let fields = offsets!(StateSample;
        tick, t_ns, session_start_unix_ns, knee_angle_deg, knee_velocity_dps, raw_angle_deg,
        reference_deg, active_moment_nm, true_angle_deg, cycle_max_flexion_deg,
        cycle_max_extension_deg, cycle_error_deg, cycle_burst_s, pw_us, pw_cmd_us, current_ma,
        frequency_hz, wake_latency_us, exec_us, latency_p99_us, latency_max_us, sensor_age_ms,
        fault_flags, safety_events, controller_flags, overruns, missed_deadlines,
        dropped_records, live_drops, cycle, rate_hz, layout_version, controller_phase,
        supervisor_state, operator, channels, final_sample, _pad);
    let py_offsets = state["offsets"].as_object().expect("offsets");
    assert_eq!(py_offsets.len(), fields.len(), "field count differs");
    for (name, off) in fields {
        assert_eq!(
            py_offsets[name].as_u64(),
            Some(off as u64),
            "offset of {name}"
        );
    }
    let req = &v["fesd::CommandRequest::v1"];
    assert_eq!(
        req["size"].as_u64(),
        Some(size_of::<CommandRequest>() as u64)
    );
    let rep = &v["fesd::CommandReply::v1"];
    assert_eq!(rep["size"].as_u64(), Some(size_of::<CommandReply>() as u64));
    assert_eq!(
        rep["offsets"]["tick"].as_u64(),
        Some(offset_of!(CommandReply, tick) as u64)
    );
}

#[test]
fn a_python_subscriber_reads_live_state_and_its_stop_is_obeyed() {
    let Some(py) = python() else { return };
    let d = Daemon::start(
        "python",
        &[
            "--duration",
            "10",
            "--set",
            "controller.kind=constant",
            "--set",
            "controller.pw_us=150",
            "--set",
            "safety.max_burst_s=10",
        ],
    );
    let (code, out, err) = run_py(
        &py,
        &[
            "state",
            "--service",
            &d.instance,
            "--count",
            "30",
            "--json",
            "--timeout",
            "10",
        ],
    );
    assert_eq!(code, Some(0), "python subscriber failed: {err}");
    let samples: Vec<serde_json::Value> = out
        .lines()
        .map(|l| serde_json::from_str(l).expect("one JSON sample per line"))
        .collect();
    assert_eq!(samples.len(), 30);
    let now_ns = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .expect("clock")
        .as_nanos() as u64;
    for s in &samples {
        assert_eq!(s["layout_version"], 1);
        assert_eq!(s["rate_hz"], 100);
        assert_eq!(s["channels"], 1);
        let start = s["session_start_unix_ns"].as_u64().expect("start");
        assert!(
            start <= now_ns && now_ns - start < 60_000_000_000,
            "start {start}"
        );
        let angle = s["knee_angle_deg"].as_f64().expect("angle");
        assert!((0.0..=180.0).contains(&angle), "angle {angle}");
    }
    // Consecutive ticks, monotonic time (the first may be the history sample).
    for w in samples[1..].windows(2) {
        assert_eq!(w[1]["tick"].as_u64(), w[0]["tick"].as_u64().map(|t| t + 1));
        assert!(w[1]["t_ns"].as_u64() > w[0]["t_ns"].as_u64());
    }
    let (code, out, err) = run_py(&py, &["stop", "--service", &d.instance]);
    assert_eq!(code, Some(0), "python stop failed: {out}{err}");
    assert!(out.contains("STOP accepted"), "{out}");
    let exit = d.wait(Duration::from_secs(20));
    assert_eq!(exit.code, Some(3), "{exit:?}");
}
