//! `fesd replay --mode closed --out FILE`: the recorded configuration, changed by `--set`, run
//! on the simulated leg and recorded; the new recording says what it replays and with which
//! changes, and replays bit for bit itself.

use std::path::Path;
use std::process::Command;

use fesd::replay::{Recording, verify};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

fn fesd() -> Command {
    Command::new(env!("CARGO_BIN_EXE_fesd"))
}

#[test]
fn a_what_if_recording_names_its_source_and_changes_and_verifies_itself() {
    let dir = tempfile::tempdir().expect("tempdir");
    let original = dir.path().join("day1.mcap");
    let status = fesd()
        .arg("simulate")
        .arg("--config")
        .arg(Path::new(ROOT).join("config/subject.toml"))
        .args(["--duration", "20", "-q", "--out"])
        .arg(&original)
        .status()
        .expect("fesd runs");
    assert!(status.success());
    let what_if = dir.path().join("what-if.mcap");
    let out = fesd()
        .arg("replay")
        .arg(&original)
        .args([
            "--mode",
            "closed",
            "--set",
            "controller.burst_pw_us=160",
            "--out",
        ])
        .arg(&what_if)
        .output()
        .expect("fesd runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout.contains("what-if: --set controller.burst_pw_us=160"),
        "{stdout}"
    );
    assert!(
        stdout.contains(&format!("recording: {}", what_if.display())),
        "{stdout}"
    );

    let rec = Recording::open(&what_if).expect("the what-if recording opens");
    let s = rec.session();
    assert_eq!(s.mode, "replay");
    assert_eq!(
        s.all.get("replay_of").map(String::as_str),
        original.to_str()
    );
    // The change, and the recorded session's length (it ran 20 s of a 60 s configuration).
    assert_eq!(
        s.overrides,
        vec![
            "controller.burst_pw_us=160".to_string(),
            "session.duration_s=20.0".to_string()
        ]
    );
    assert!(rec.is_complete());
    let base = Recording::open(&original).expect("original");
    assert_eq!(
        s.start_unix_ns,
        base.session().start_unix_ns,
        "one time axis"
    );
    let states = rec.collect_states().expect("states decode");
    assert_eq!(states.len(), 2001);
    assert!(
        states.iter().any(|st| st.pw_us[0] == 160.0),
        "the change took effect"
    );
    // The what-if is a recording like any other: it verifies bit for bit.
    let v = verify(&what_if, &[]).expect("verify runs");
    assert_eq!(v.divergence, None);
    assert_eq!(v.ticks, 2001);
}

#[test]
fn closed_mode_without_out_is_a_usage_error() {
    let out = fesd()
        .args(["replay", "nothing.mcap", "--mode", "closed"])
        .output()
        .expect("fesd runs");
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--out FILE"));
}
