//! scripts/monitor.py, the Python live view: it receives the state of a live daemon on the
//! simulated leg (ticks advance, angles are finite, the loop rate is the configured one), its
//! `--stop` is obeyed, it exits 1 when nothing publishes, and the names it prints for faults,
//! supervisor states and controller phases are fesd's. Skips (with a line saying so) when
//! FESD_TEST_PYTHON is not set.

#[path = "util/daemon.rs"]
mod daemon;

use std::process::Command;
use std::time::Duration;

use daemon::{Daemon, unique_instance};
use fesd::monitor::view::{controller_phase_name, supervisor_state_name};

fn python() -> Option<String> {
    match std::env::var("FESD_TEST_PYTHON") {
        Ok(p) if !p.is_empty() => Some(p),
        _ => {
            eprintln!("SKIP: FESD_TEST_PYTHON is not set (scripts/test-env sets it up)");
            None
        }
    }
}

fn run_script(py: &str, script: &str, args: &[&str]) -> (Option<i32>, String, String) {
    let out = Command::new(py)
        .arg(format!("{}/scripts/{script}", env!("CARGO_MANIFEST_DIR")))
        .args(args)
        .output()
        .expect("python runs");
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn the_python_monitor_receives_live_state_and_its_stop_is_obeyed() {
    let Some(py) = python() else { return };
    let d = Daemon::start(
        "py_monitor",
        &["--duration", "30", "--set", "loop.rate_hz=250"],
    );
    let (code, out, err) = run_script(
        &py,
        "monitor.py",
        &[
            "--service",
            &d.instance,
            "--json",
            "--interval",
            "0.3",
            "--count",
            "4",
            "--timeout",
            "10",
        ],
    );
    assert_eq!(code, Some(0), "monitor.py failed: {err}");
    let lines: Vec<serde_json::Value> = out
        .lines()
        .map(|l| serde_json::from_str(l).expect("one JSON object per line"))
        .collect();
    assert_eq!(lines.len(), 4, "{out}");
    // The first line may come before the first sample; the rest are live.
    let live: Vec<&serde_json::Value> = lines.iter().filter(|l| l["link"] == "live").collect();
    assert!(live.len() >= 3, "{out}");
    let mut last_tick = 0;
    for l in &live {
        assert_eq!(l["rate_hz"], 250, "{l}");
        assert_eq!(l["layout_version"], 1, "{l}");
        assert_eq!(l["supervisor_state"], 0, "{l}");
        let tick = l["tick"].as_u64().expect("tick");
        assert!(tick > last_tick, "ticks do not advance: {out}");
        last_tick = tick;
        let angle = l["knee_angle_deg"].as_f64().expect("a finite knee angle");
        assert!((0.0..=180.0).contains(&angle), "{l}");
        // About 75 samples per 0.3 s interval at 250 Hz, every one of them received.
        assert!(l["received"].as_u64().is_some_and(|n| n > 10), "{l}");
        assert_eq!(l["monitor_missed"], 0, "{l}");
    }
    let (code, out, err) = run_script(&py, "monitor.py", &["--service", &d.instance, "--stop"]);
    assert_eq!(code, Some(0), "{out}{err}");
    assert!(out.contains("STOP accepted after tick"), "{out}");
    assert_eq!(d.wait(Duration::from_secs(15)).code, Some(3));
}

#[test]
fn the_python_monitor_prints_key_figures_in_text_mode() {
    let Some(py) = python() else { return };
    let d = Daemon::start("py_text", &["--duration", "30"]);
    let (code, out, err) = run_script(
        &py,
        "monitor.py",
        &[
            "--service",
            &d.instance,
            "--interval",
            "0.3",
            "--count",
            "3",
        ],
    );
    assert_eq!(code, Some(0), "{err}");
    assert!(
        out.contains("session started, session_start_unix_ns"),
        "{out}"
    );
    let line = out
        .lines()
        .rfind(|l| l.contains(" live | "))
        .unwrap_or_else(|| panic!("no live line in {out}"));
    for want in [" | 100 Hz | ", " | supervisor running | ", " | no fault | "] {
        assert!(line.contains(want), "missing {want:?} in {line}");
    }
    // The demo's c2c controller: one of its phases, in words.
    assert!(
        [
            " | phase idle | ",
            " | phase flexion | ",
            " | phase extension | "
        ]
        .iter()
        .any(|p| line.contains(p)),
        "no c2c phase in {line}"
    );
    let (code, _, err) = run_script(
        &py,
        "monitor.py",
        &["--service", &d.instance, "--emergency"],
    );
    assert_eq!(code, Some(0), "{err}");
    assert_eq!(d.wait(Duration::from_secs(15)).code, Some(4));
}

#[test]
fn the_python_monitor_exits_1_when_nothing_publishes() {
    let Some(py) = python() else { return };
    let instance = unique_instance("py_nobody");
    let (code, out, err) = run_script(
        &py,
        "monitor.py",
        &["--service", &instance, "--timeout", "0.5"],
    );
    assert_eq!(code, Some(1), "{out}{err}");
    assert!(
        err.contains(&format!(
            "no sample on fesd/{instance}/state within 0.5 s (no fesd session publishes it)"
        )),
        "{err}"
    );
    let (code, _, err) = run_script(&py, "monitor.py", &["--interval", "-1"]);
    assert_eq!(code, Some(2), "{err}");
}

#[test]
fn the_python_names_are_fesds() {
    let Some(py) = python() else { return };
    let (code, out, err) = run_script(&py, "fesd_live.py", &["names"]);
    assert_eq!(code, Some(0), "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).expect("names json");
    let faults = v["faults"].as_object().expect("faults");
    for bit in 0..u32::BITS {
        let rust = fesd::safety::FaultFlags::ALL
            .iter()
            .find(|(b, _, _)| *b == 1 << bit)
            .map(|(_, _, words)| *words);
        let py_name = faults.get(&bit.to_string()).and_then(|n| n.as_str());
        assert_eq!(py_name, rust, "fault bit {bit}");
    }
    let states: Vec<String> = v["supervisor_states"]
        .as_array()
        .expect("states")
        .iter()
        .map(|s| s.as_str().unwrap_or_default().replace('-', " "))
        .collect();
    let rust_states: Vec<String> = (0..=u8::MAX)
        .map(supervisor_state_name)
        .take_while(|n| *n != "unknown state")
        .map(|n| n.to_lowercase())
        .collect();
    assert_eq!(states, rust_states);
    let phases: Vec<&str> = v["controller_phases"]
        .as_array()
        .expect("phases")
        .iter()
        .map(|s| s.as_str().unwrap_or_default())
        .collect();
    let rust_phases: Vec<&str> = (0..=u8::MAX)
        .map(controller_phase_name)
        .take_while(|n| *n != "unknown phase")
        .collect();
    assert_eq!(phases, rust_phases);
}
