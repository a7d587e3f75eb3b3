//! Wrong inputs are refused in one line with exit 2 before anything runs: sections that are
//! not tables, floats that are not finite, sizes beyond their caps, input files that are not
//! regular files (a FIFO, `/dev/zero`), numbers TOML cannot hold, times that are not finite or
//! bounded, and command-line usage errors — every one through the binary.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn fesd_bin() -> &'static str {
    env!("CARGO_BIN_EXE_fesd")
}

fn demo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("config/subject.toml")
}

/// Run fesd with `args` (killed after 10 s: nothing here may block), returning (exit code,
/// stderr).
fn fesd(args: &[&str], dir: &Path) -> (Option<i32>, String) {
    let mut child = Command::new(fesd_bin())
        .args(args)
        .current_dir(dir)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("fesd starts");
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        if child.try_wait().expect("try_wait").is_some() {
            break;
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            let _ = child.wait();
            panic!("fesd {args:?} did not end within 10 s (blocked?)");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let out = child.wait_with_output().expect("output");
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// `fesd check --config demo --set <set>` is refused with one line containing `want`.
fn set_refused(set: &str, want: &str) {
    let dir = tempfile::tempdir().expect("tmp");
    let demo = demo();
    let (code, err) = fesd(
        &[
            "check",
            "--config",
            demo.to_str().expect("utf-8"),
            "--set",
            set,
        ],
        dir.path(),
    );
    assert_eq!(code, Some(2), "--set {set}: {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
    assert!(err.contains(want), "--set {set}: wanted {want:?} in {err}");
}

#[test]
fn a_section_given_as_an_array_is_refused() {
    set_refused(
        "safety=[]",
        "safety: expected a table ([safety]), found an array",
    );
    set_refused("safety=[200,40]", "expected a table ([safety])");
    set_refused(
        "controller.trajectory=[1]",
        "expected a table ([controller.trajectory])",
    );
}

#[test]
fn an_array_section_in_the_file_is_refused() {
    let dir = tempfile::tempdir().expect("tmp");
    let p = dir.path().join("arr.toml");
    std::fs::write(&p, "safety = [200, 40]\n[subject]\nid = \"S01\"\n").expect("write");
    let (code, err) = fesd(&["check", "--config", "arr.toml"], dir.path());
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("arr.toml:1:1: safety: expected a table"),
        "{err}"
    );
}

#[test]
fn nan_and_infinity_are_refused() {
    set_refused(
        "goniometer.rail_high_v=nan",
        "expected a finite number, found NaN",
    );
    set_refused(
        "goniometer.rail_high_v=inf",
        "expected a finite number, found inf",
    );
    set_refused("safety.pw_max_us=-inf", "expected a finite number");
}

#[test]
fn a_number_toml_cannot_hold_is_out_of_range_not_a_string() {
    set_refused(
        "controller.pw_us=1e309",
        "`1e309` is out of range for a number",
    );
    set_refused(
        "loop.rate_hz=99999999999999999999",
        "is out of range for a number",
    );
}

#[test]
fn numbers_are_printed_with_sensible_precision() {
    set_refused("safety.pw_max_us=1e300", "found 1e300 us");
}

#[test]
fn the_queue_length_has_a_hard_cap() {
    set_refused(
        "telemetry.queue_len=1048576",
        "expected a value from 16 records to 65536 records",
    );
    // The cap in memory: two queues of that many tick records stay far below a gigabyte.
    let bytes = std::mem::size_of::<fesd::rt::TickRecord>() * fesd::config::session::QUEUE_LEN_MAX;
    assert!(bytes <= 128 << 20, "{bytes} bytes per queue");
}

#[test]
fn a_fifo_as_configuration_is_refused_without_blocking() {
    let dir = tempfile::tempdir().expect("tmp");
    let fifo = dir.path().join("fifo.toml");
    nix::unistd::mkfifo(&fifo, nix::sys::stat::Mode::S_IRWXU).expect("mkfifo");
    let (code, err) = fesd(&["check", "--config", "fifo.toml"], dir.path());
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("not a regular file (a FIFO)"), "{err}");
}

#[test]
fn dev_zero_as_configuration_or_rule_base_is_refused() {
    let dir = tempfile::tempdir().expect("tmp");
    let (code, err) = fesd(&["check", "--config", "/dev/zero"], dir.path());
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("not a regular file (a character device)"),
        "{err}"
    );
    set_refused(
        "controller.fis=/dev/zero",
        "not a regular file (a character device)",
    );
}

#[test]
fn a_configuration_over_the_size_cap_is_refused() {
    let dir = tempfile::tempdir().expect("tmp");
    let p = dir.path().join("big.toml");
    let mut text = String::from("[subject]\nid = \"S01\"\n");
    while text.len() as u64 <= fesd::config::MAX_CONFIG_BYTES {
        text.push_str("# padding padding padding padding padding padding padding\n");
    }
    std::fs::write(&p, &text).expect("write");
    let (code, err) = fesd(&["check", "--config", "big.toml"], dir.path());
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("too large"), "{err}");
}

#[test]
fn durations_must_be_finite_and_bounded() {
    let dir = tempfile::tempdir().expect("tmp");
    let demo = demo();
    let demo = demo.to_str().expect("utf-8");
    for (d, shown) in [
        ("-1", "-1 s"),
        ("inf", "inf s"),
        ("1e17", "1e17 s"),
        ("nan", "NaN s"),
    ] {
        let (code, err) = fesd(&["simulate", "--config", demo, "--duration", d], dir.path());
        assert_eq!(code, Some(2), "--duration {d}: {err}");
        assert!(
            err.contains(&format!("the session length {shown} is not usable")),
            "--duration {d}: {err}"
        );
    }
    let (code, err) = fesd(&["stop", "--timeout", "-1"], dir.path());
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("--timeout -1: give a number of seconds"),
        "{err}"
    );
    let (code, err) = fesd(&["stop", "--timeout", "1e17"], dir.path());
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("--timeout 1e17"), "{err}");
}

#[test]
fn usage_errors_are_one_line_with_a_hint() {
    let dir = tempfile::tempdir().expect("tmp");
    let (code, err) = fesd(&["simulat"], dir.path());
    assert_eq!(code, Some(2), "{err}");
    assert_eq!(
        err.trim_end(),
        "fesd: unrecognized subcommand 'simulat' (a similar subcommand exists: 'simulate'); see 'fesd --help'"
    );
    let (code, err) = fesd(&["run", "--bogus"], dir.path());
    assert_eq!(code, Some(2), "{err}");
    assert_eq!(
        err.trim_end(),
        "fesd: unexpected argument '--bogus' found; see 'fesd run --help'"
    );
}
