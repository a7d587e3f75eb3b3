//! `fesd identify passive` end to end (issue 10, P1): a simulated `riener` pendulum test with
//! sensor noise → identify → the identified `thesis` leg simulated from another initial angle
//! follows the `riener` leg; bad input is one line and exit 2; a fit failing its checks
//! writes nothing and exits 1.

use std::path::{Path, PathBuf};
use std::process::Command;

use fesd::replay::Recording;

const DROP: &str = "tests/fixtures/identify/drop.toml";

fn fesd(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_fesd"))
        .args(args)
        .output()
        .expect("run fesd");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Simulate `config` with `sets` into DIR/NAME.mcap.
fn simulate(dir: &Path, name: &str, config: &str, sets: &[&str]) -> PathBuf {
    let out = dir.join(format!("{name}.mcap"));
    let mut args = vec!["simulate", "--config", config, "-q", "--out"];
    let out_s = out.to_str().expect("utf-8 path").to_string();
    args.push(&out_s);
    for s in sets {
        args.extend(["--set", s]);
    }
    let (code, _, err) = fesd(&args);
    assert_eq!(code, 0, "simulate {name}: {err}");
    out
}

fn raw_angles(path: &Path) -> Vec<f64> {
    Recording::open(path)
        .expect("recording")
        .collect_states()
        .expect("states")
        .iter()
        .map(|s| s.raw_angle_deg)
        .collect()
}

fn last_value(stdout: &str, key: &str) -> f64 {
    stdout
        .lines()
        .rev()
        .find_map(|l| l.strip_prefix(&format!("{key}: ")))
        .and_then(|v| v.trim().parse().ok())
        .unwrap_or_else(|| panic!("no {key} in {stdout}"))
}

#[test]
fn a_simulated_drop_round_trips_through_identify_passive() {
    let dir = tempfile::tempdir().expect("tempdir");
    let fit = simulate(dir.path(), "fit", DROP, &[]);
    let held = simulate(
        dir.path(),
        "held",
        DROP,
        &["leg.initial_angle_deg=30", "leg.seed=2"],
    );
    let out = dir.path().join("identified.toml");
    let summary = dir.path().join("summary.json");
    let (code, stdout, stderr) = fesd(&[
        "identify",
        "passive",
        fit.to_str().expect("path"),
        "--config",
        DROP,
        "--validate",
        held.to_str().expect("path"),
        "--out",
        out.to_str().expect("path"),
        "--summary-json",
        summary.to_str().expect("path"),
        "-q",
    ]);
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    let rms = last_value(&stdout, "rms_deg");
    assert!(stdout.trim_end().ends_with(&format!("rms_deg: {rms:.3}")));
    assert!(rms <= 1.0, "fit RMS {rms}");
    let held_rms = last_value(&stdout, "validation_rms_deg");
    assert!(held_rms <= 1.5, "held-out RMS {held_rms}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&summary).expect("summary")).expect("json");
    for key in ["rms_deg", "validation_rms_deg", "seconds", "evaluations"] {
        assert!(json[key].is_number(), "{key} in {json}");
    }
    let text = std::fs::read_to_string(&out).expect("output");
    assert!(text.starts_with("# fesd identify passive"), "{text}");
    assert!(text.contains("plant = \"thesis\""));

    // The identified leg, simulated from a third angle without noise, against the riener leg.
    let sets = ["leg.initial_angle_deg=20", "leg.noise_deg=0"];
    let thesis = simulate(dir.path(), "thesis", out.to_str().expect("path"), &sets);
    let riener = simulate(dir.path(), "riener", DROP, &sets);
    let (a, b) = (raw_angles(&thesis), raw_angles(&riener));
    assert_eq!(a.len(), b.len());
    let n = 1000.min(a.len()); // the first 10 s, where the swing is
    let rms: f64 = (a[..n]
        .iter()
        .zip(&b[..n])
        .map(|(x, y)| (x - y).powi(2))
        .sum::<f64>()
        / n as f64)
        .sqrt();
    assert!(rms <= 1.5, "identified vs riener from 20 deg: RMS {rms:.3}");
}

fn identify_exit(dir: &Path, recording: &Path, extra: &[&str]) -> (i32, String, PathBuf) {
    let out = dir.join("bad-out.toml");
    let mut args = vec![
        "identify",
        "passive",
        recording.to_str().expect("path"),
        "--config",
        DROP,
        "--out",
        out.to_str().expect("path"),
        "-q",
    ];
    args.extend_from_slice(extra);
    let (code, _, stderr) = fesd(&args);
    (code, stderr, out)
}

#[test]
fn bad_input_is_one_line_and_exit_2_and_a_failed_check_writes_nothing() {
    let dir = tempfile::tempdir().expect("tempdir");
    // Started at rest: no free swing.
    let still = simulate(dir.path(), "still", DROP, &["leg.initial_angle_deg=82"]);
    let (code, err, out) = identify_exit(dir.path(), &still, &[]);
    assert_eq!((code, err.lines().count()), (2, 1), "{err}");
    assert!(err.contains("no free swing"), "{err}");
    assert!(!out.exists());
    // Too short.
    let short = simulate(dir.path(), "short", DROP, &["session.duration_s=2"]);
    let (code, err, _) = identify_exit(dir.path(), &short, &[]);
    assert_eq!((code, err.lines().count()), (2, 1), "{err}");
    assert!(err.contains("too short"), "{err}");
    // Another subject.
    let other = simulate(dir.path(), "other", DROP, &["subject.id=\"someone\""]);
    let (code, err, _) = identify_exit(dir.path(), &other, &[]);
    assert_eq!((code, err.lines().count()), (2, 1), "{err}");
    assert!(err.contains("someone"), "{err}");
    // Not a recording at all.
    let (code, err, _) = identify_exit(dir.path(), Path::new(DROP), &[]);
    assert_eq!((code, err.lines().count()), (2, 1), "{err}");
    // A fit that cannot meet its bound: exit 1, nothing written.
    let fit = simulate(dir.path(), "fit", DROP, &[]);
    let (code, err, out) = identify_exit(
        dir.path(),
        &fit,
        &["--max-rms-deg", "0.01", "--generations", "5"],
    );
    assert_eq!((code, err.lines().count()), (1, 1), "{err}");
    assert!(err.contains("fit check failed"), "{err}");
    assert!(!out.exists());
    let leftovers: Vec<_> = std::fs::read_dir(dir.path())
        .expect("dir")
        .filter_map(Result::ok)
        .filter(|e| e.file_name().to_string_lossy().ends_with(".tmp"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}
