//! `scripts/fesd_mcap.py` (the Python loader shipped for users) reads fesd recordings with the
//! official `mcap` / `mcap-ros2-support` readers into NumPy arrays, whole or cut short.
//! Skips (with a SKIP line) when FESD_TEST_PYTHON is not set.

use std::path::Path;
use std::process::Command;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

fn python() -> Option<String> {
    let p = std::env::var("FESD_TEST_PYTHON").ok();
    if p.is_none() {
        eprintln!("SKIP: FESD_TEST_PYTHON is not set; the Python loader is not tested");
    }
    p
}

fn load(py: &str, path: &Path) -> serde_json::Value {
    let out = Command::new(py)
        .arg(Path::new(ROOT).join("scripts/fesd_mcap.py"))
        .arg(path)
        .arg("--json")
        .output()
        .expect("python runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("json")
}

#[test]
fn the_python_loader_reads_whole_and_cut_recordings_into_arrays() {
    let Some(py) = python() else { return };
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("s.mcap");
    let status = Command::new(env!("CARGO_BIN_EXE_fesd"))
        .arg("simulate")
        .arg("--config")
        .arg(Path::new(ROOT).join("config/subject.toml"))
        .args(["--duration", "20", "-q", "--out"])
        .arg(&path)
        .status()
        .expect("fesd runs");
    assert!(status.success());
    let v = load(&py, &path);
    assert_eq!(v["messages"]["/fesd/state"], 2001);
    assert_eq!(v["messages"]["/fesd/sensor/raw"], 2001);
    assert_eq!(v["pw_us_shape"], serde_json::json!([2001, 4]));
    assert_eq!(v["truncated"], false);
    assert_eq!(v["subject_id"], "demo");
    let fields = v["state_fields"].as_array().expect("fields");
    for f in [
        "tick",
        "t_ns",
        "knee_angle_deg",
        "pw_us",
        "reference_deg",
        "fault_flags",
    ] {
        assert!(fields.iter().any(|x| x == f), "{f}");
    }
    let cycles = fesd::replay::Recording::open(&path)
        .expect("opens")
        .cycles()
        .len();
    assert_eq!(v["messages"]["/fesd/cycle"], cycles as u64);

    let bytes = std::fs::read(&path).expect("read");
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).expect("write");
    let c = load(&py, &cut);
    assert_eq!(c["truncated"], true);
    let states = c["messages"]["/fesd/state"].as_u64().expect("count");
    assert!(states > 0 && states < 2001, "{states}");
}
