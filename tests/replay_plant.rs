//! `fesd replay --mode plant`: the simulated leg driven by the recorded stimulation reproduces
//! a same-plant recording, and tells a riener-plant session from the thesis plant.

use std::path::Path;
use std::process::Command;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

fn fesd() -> Command {
    Command::new(env!("CARGO_BIN_EXE_fesd"))
}

/// `fesd simulate` of the demo for 30 s with `set` into `path`.
fn simulate(path: &Path, set: &[&str]) {
    let mut c = fesd();
    c.arg("simulate")
        .arg("--config")
        .arg(Path::new(ROOT).join("config/subject.toml"))
        .args(["--duration", "30", "-q", "--out"])
        .arg(path);
    for s in set {
        c.args(["--set", s]);
    }
    let out = c.output().expect("fesd runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// `fesd replay --mode plant`: (stdout, rms_deg, max_abs_deg).
fn plant(path: &Path, set: &[&str]) -> (String, f64, f64) {
    let mut c = fesd();
    c.arg("replay").arg(path).args(["--mode", "plant"]);
    for s in set {
        c.args(["--set", s]);
    }
    let out = c.output().expect("fesd runs");
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let lines: Vec<&str> = stdout.lines().collect();
    let value = |line: &str, key: &str| -> f64 {
        line.strip_prefix(key)
            .and_then(|v| v.trim().parse().ok())
            .unwrap_or_else(|| panic!("{line:?} is not {key}"))
    };
    let n = lines.len();
    assert!(n >= 2, "{stdout}");
    let rms = value(lines[n - 2], "rms_deg:");
    let max = value(lines[n - 1], "max_abs_deg:");
    (stdout, rms, max)
}

#[test]
fn the_same_plant_reproduces_its_recording_within_a_tenth_of_a_degree() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("riener.mcap");
    simulate(&path, &[]);
    let (stdout, rms, max) = plant(&path, &[]);
    assert!(rms < 0.1, "rms {rms}\n{stdout}");
    assert!(max < 0.1, "max {max}");
    assert!(stdout.contains("cycle  recorded_ext_deg"), "{stdout}");
}

#[test]
fn riener_and_thesis_plants_are_compared_both_ways() {
    let dir = tempfile::tempdir().expect("tempdir");
    let riener = dir.path().join("riener.mcap");
    let thesis = dir.path().join("thesis.mcap");
    simulate(&riener, &[]);
    simulate(&thesis, &["leg.plant=thesis"]);
    let (out, rms_rt, max_rt) = plant(&riener, &["leg.plant=thesis"]);
    assert!(
        out.contains("(riener plant) vs simulated (thesis plant)"),
        "{out}"
    );
    let (_, rms_tr, _) = plant(&thesis, &["leg.plant=riener"]);
    let (_, rms_tt, _) = plant(&thesis, &[]);
    // A different plant is visibly different; the same one is not.
    assert!(rms_rt > 1.0 && rms_tr > 1.0, "{rms_rt} {rms_tr}");
    assert!(max_rt >= rms_rt);
    assert!(rms_tt < 0.1, "{rms_tt}");
}

#[test]
fn plant_summary_json_has_the_figures() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("r.mcap");
    simulate(&path, &[]);
    let json_path = dir.path().join("s.json");
    let out = fesd()
        .arg("replay")
        .arg(&path)
        .args(["--mode", "plant", "--summary-json"])
        .arg(&json_path)
        .output()
        .expect("fesd runs");
    assert!(out.status.success());
    let v: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&json_path).expect("json")).expect("parses");
    assert_eq!(v["mode"], "plant");
    assert_eq!(v["ticks"], 3001);
    assert_eq!(v["truncated"], false);
    assert!(v["rms_deg"].as_f64().is_some_and(|x| x < 0.1));
    assert!(v["max_abs_deg"].as_f64().is_some());
    assert!(
        v["cycle_peak_errors_deg"]
            .as_array()
            .is_some_and(|a| !a.is_empty())
    );
}
