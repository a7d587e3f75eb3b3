//! `scripts/plot_session.py`, the Python plotting example shipped for users, draws a figure of
//! a fresh recording with matplotlib. Skips (with a SKIP line) when FESD_TEST_PYTHON is not set.

use std::path::Path;
use std::process::Command;

#[test]
fn the_python_plotting_example_draws_a_recording() {
    let Ok(py) = std::env::var("FESD_TEST_PYTHON") else {
        eprintln!("SKIP: FESD_TEST_PYTHON is not set; the Python plotting example is not tested");
        return;
    };
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = tempfile::tempdir().expect("tempdir");
    let rec = dir.path().join("s.mcap");
    let status = Command::new(env!("CARGO_BIN_EXE_fesd"))
        .args(["simulate", "-q", "--duration", "20", "--config"])
        .arg(root.join("config/subject.toml"))
        .arg("--out")
        .arg(&rec)
        .status()
        .expect("fesd runs");
    assert!(status.success());
    let png = dir.path().join("s.png");
    let out = Command::new(&py)
        .arg(root.join("scripts/plot_session.py"))
        .arg(&rec)
        .arg("--out")
        .arg(&png)
        .output()
        .expect("python runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let bytes = std::fs::read(&png).expect("the figure exists");
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    assert!(
        bytes.len() > 20_000,
        "a figure with content: {} bytes",
        bytes.len()
    );
}
