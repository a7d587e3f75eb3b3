//! `fesd tune` end to end with a tiny budget (architecture.md §9): the output files exist,
//! pareto.csv has the specified header (objectives by name, then each tuned parameter by its
//! config key) and rows of that width, tuned.toml simulates as it is, and stdout ends with the
//! chosen design's objective values. A bad objective list is exit 2.

use std::path::Path;
use std::process::Command;

fn fesd() -> Command {
    Command::new(env!("CARGO_BIN_EXE_fesd"))
}

fn untuned() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("config/tune/trajectory-untuned.toml")
}

#[test]
fn tune_writes_the_front_and_a_runnable_configuration() {
    let dir = tempfile::tempdir().expect("tmp");
    let out_dir = dir.path().join("out");
    let res = fesd()
        .args([
            "tune",
            "--objectives",
            "tracking,energy",
            "--budget",
            "8",
            "--quiet",
        ])
        .arg("--config")
        .arg(untuned())
        .arg("--out")
        .arg(&out_dir)
        .output()
        .expect("run fesd");
    let stdout = String::from_utf8_lossy(&res.stdout);
    assert!(
        res.status.success(),
        "fesd tune failed ({:?}): {}",
        res.status.code(),
        String::from_utf8_lossy(&res.stderr)
    );
    let lines: Vec<&str> = stdout.lines().collect();
    let n = lines.len();
    assert!(n >= 2, "stdout: {stdout}");
    assert!(lines[n - 2].starts_with("tracking: "), "stdout: {stdout}");
    assert!(lines[n - 1].starts_with("energy: "), "stdout: {stdout}");

    let csv = std::fs::read_to_string(out_dir.join("pareto.csv")).expect("pareto.csv");
    let mut rows = csv.lines();
    let header: Vec<&str> = rows.next().expect("header").split(',').collect();
    assert_eq!(header[..2], ["tracking", "energy"]);
    assert_eq!(header[2], "controller.trajectory.k_e_per_deg");
    assert!(header.contains(&"controller.trajectory.e_centres[2]"));
    assert!(header.contains(&"controller.trajectory.outputs[4]"));
    assert_eq!(header.last(), Some(&"controller.trajectory.weights[4][4]"));
    let rows: Vec<Vec<f64>> = rows
        .map(|r| r.split(',').map(|v| v.parse().expect("number")).collect())
        .collect();
    assert!(!rows.is_empty(), "no design in pareto.csv");
    for r in &rows {
        assert_eq!(r.len(), header.len());
    }
    assert!(out_dir.join("pareto.svg").is_file());

    let tuned = out_dir.join("tuned.toml");
    let res = fesd()
        .args(["simulate", "--duration", "5", "--quiet"])
        .arg("--config")
        .arg(&tuned)
        .arg("--set")
        .arg("session.record=")
        .output()
        .expect("run fesd simulate");
    assert!(
        res.status.success(),
        "tuned.toml does not simulate ({:?}): {}",
        res.status.code(),
        String::from_utf8_lossy(&res.stderr)
    );
    let text = std::fs::read_to_string(&tuned).expect("tuned.toml");
    assert!(text.contains("e_centres") && text.contains("weights"));
}

#[test]
fn an_unknown_objective_is_a_usage_error() {
    let dir = tempfile::tempdir().expect("tmp");
    let res = fesd()
        .args(["tune", "--objectives", "tracking,comfort", "--quiet"])
        .arg("--config")
        .arg(untuned())
        .arg("--out")
        .arg(dir.path().join("out"))
        .output()
        .expect("run fesd");
    assert_eq!(res.status.code(), Some(2));
    assert!(!dir.path().join("out").exists());
}

#[test]
fn unordered_or_out_of_range_centres_are_configuration_errors() {
    for set in [
        "controller.trajectory.e_centres=[-1, 0, -0.5, 0.5, 1]",
        "controller.trajectory.ce_centres=[-1, -0.5, 0, 0.5]",
        "controller.trajectory.outputs=[-0.1, 0.25, 0.5, 0.75, 1]",
    ] {
        let res = fesd()
            .arg("check")
            .arg("--config")
            .arg(untuned())
            .arg("--set")
            .arg(set)
            .output()
            .expect("run fesd");
        assert_eq!(res.status.code(), Some(2), "{set}");
        let stderr = String::from_utf8_lossy(&res.stderr);
        assert!(stderr.contains("strictly ascending"), "{set}: {stderr}");
    }
}
