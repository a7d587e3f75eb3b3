//! Malformed configurations: every file under tests/fixtures/config/bad/ must give exactly one
//! clear error line (file:line:column where there is a position, the key, expected and found),
//! exit code 2, and never a panic — from `fesd check`, `fesd simulate` and `fesd run` alike.
//!
//! Each fixture's first line says what the error must contain: `# expect: TEXT`.

use std::path::{Path, PathBuf};
use std::process::Command;

fn fixtures() -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/config/bad");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("fixture dir")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    files
}

fn expectation(path: &Path) -> String {
    let bytes = std::fs::read(path).expect("fixture");
    let text = String::from_utf8_lossy(&bytes);
    match text
        .lines()
        .next()
        .and_then(|l| l.strip_prefix("# expect: "))
    {
        Some(e) => e.trim().to_string(),
        // Not even text: the error must say the file cannot be read as configuration.
        None => "cannot read the configuration".to_string(),
    }
}

fn check_one(args: &[&str], path: &Path) {
    let out = Command::new(env!("CARGO_BIN_EXE_fesd"))
        .args(args)
        .arg("--config")
        .arg(path)
        .output()
        .expect("run fesd");
    let stderr = String::from_utf8_lossy(&out.stderr);
    let name = path.display().to_string();
    assert_eq!(
        out.status.code(),
        Some(2),
        "{args:?} {name}: exit {:?}, stderr: {stderr}",
        out.status.code()
    );
    assert!(
        !stderr.contains("panicked") && !stderr.contains("internal error"),
        "{name}: {stderr}"
    );
    assert_eq!(
        stderr.lines().count(),
        1,
        "{name}: exactly one line, got: {stderr}"
    );
    let want = expectation(path);
    assert!(
        stderr.contains(&want),
        "{name}: expected the error to contain {want:?}, got: {stderr}"
    );
    assert!(
        stderr.contains(&name),
        "{name}: the error names the file: {stderr}"
    );
    assert!(
        out.stdout.is_empty(),
        "{name}: nothing on stdout: {}",
        String::from_utf8_lossy(&out.stdout)
    );
}

#[test]
fn there_are_at_least_a_dozen_bad_configs() {
    assert!(fixtures().len() >= 12, "{} fixtures", fixtures().len());
}

#[test]
fn fesd_check_rejects_every_bad_config_with_one_line() {
    for f in fixtures() {
        check_one(&["check"], &f);
    }
}

#[test]
fn fesd_simulate_rejects_every_bad_config_with_one_line() {
    for f in fixtures() {
        check_one(&["simulate", "--duration", "1"], &f);
    }
}

#[test]
fn a_missing_file_is_one_line_and_exit_2() {
    let out = Command::new(env!("CARGO_BIN_EXE_fesd"))
        .args(["check", "--config", "/nonexistent/subject.toml"])
        .output()
        .expect("run");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2));
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(
        stderr.contains("/nonexistent/subject.toml: cannot read the configuration"),
        "{stderr}"
    );
}

#[test]
fn a_bad_set_override_is_one_line_and_exit_2() {
    let demo = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/subject.toml");
    for (set, want) in [
        (
            "loop.rate_hz=99999",
            "--set loop.rate_hz=99999: loop.rate_hz: expected a value from 10 Hz to 2000 Hz",
        ),
        (
            "leg.plant=banana",
            "--set leg.plant=banana: leg.plant: expected `riener` or `thesis`, found \"banana\"",
        ),
        (
            "nokey",
            "--set nokey: cannot apply override: expected key=value",
        ),
        (
            "safety.pw_max_us=9000",
            "--set safety.pw_max_us=9000: safety.pw_max_us: expected at most 500 us",
        ),
    ] {
        let out = Command::new(env!("CARGO_BIN_EXE_fesd"))
            .arg("check")
            .arg("--config")
            .arg(&demo)
            .args(["--set", set])
            .output()
            .expect("run");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{set}: {stderr}");
        assert_eq!(stderr.lines().count(), 1, "{set}: {stderr}");
        assert!(
            stderr.contains(want),
            "{set}: expected {want:?} in {stderr}"
        );
    }
}
