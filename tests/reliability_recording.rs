//! A crash loses at most about `telemetry.chunk_max_s` (1 s) of the recording at any loop
//! rate: chunks close at that age even when they are far from `telemetry.chunk_kb`. And a
//! recording is created 0640 (a subject's data is not world-readable).

#[path = "util/daemon.rs"]
mod daemon;

use std::os::unix::fs::PermissionsExt as _;
use std::time::Duration;

use daemon::{Daemon, StateWatcher};
use fesd::replay::Recording;
use nix::sys::signal::Signal;

/// SIGKILL a daemon at `rate_hz` after `run_s` seconds; the recording must hold every tick up
/// to about a second before the last one the live view saw.
fn killed_loses_at_most_a_second(rate_hz: u32, test: &str) {
    let dir = tempfile::tempdir().expect("tmp");
    let path = dir.path().join("killed.mcap");
    // Default chunk_kb (256 KiB): by size alone a chunk would span tens of seconds at 100 Hz.
    let d = Daemon::start(
        test,
        &[
            "--duration",
            "60",
            "--record",
            path.to_str().expect("utf-8"),
            "--set",
            &format!("loop.rate_hz={rate_hz}"),
            "--set",
            "rt.stall_fault_ms=500",
        ],
    );
    let mut w = StateWatcher::connect(&d.instance, Duration::from_secs(10));
    let ticks = u64::from(rate_hz) * 4;
    w.wait_until(Duration::from_secs(20), "4 s of ticks", |s| s.tick >= ticks);
    let seen = w.samples.last().map_or(0, |s| s.tick);
    d.signal(Signal::SIGKILL);
    let exit = d.wait(Duration::from_secs(10));
    assert_eq!(exit.code, None, "killed: {exit:?}");
    let mode = std::fs::metadata(&path).expect("file").permissions().mode() & 0o777;
    assert_eq!(mode & 0o007, 0, "recording readable by others: {mode:o}");
    let rec = Recording::open(&path).expect("a cut recording opens");
    let states = rec.collect_states().expect("complete chunks decode");
    let last = states.last().map_or(0, |s| s.tick);
    // One chunk of at most chunk_max_s (1 s) is lost, plus what was still in the queue and
    // the chunk's compression when the kill came: allow 0.5 s more.
    let allowed = u64::from(rate_hz) * 3 / 2;
    assert!(
        last + allowed >= seen,
        "recording ends at tick {last}, the live view saw {seen}: more than 1.5 s lost at {rate_hz} Hz"
    );
    assert!(
        states.windows(2).all(|p| p[1].tick == p[0].tick + 1),
        "ticks without gaps"
    );
}

#[test]
fn sigkill_at_100_hz_loses_at_most_about_a_second() {
    killed_loses_at_most_a_second(100, "kill100");
}

#[test]
fn sigkill_at_500_hz_loses_at_most_about_a_second() {
    killed_loses_at_most_a_second(500, "kill500");
}

#[test]
fn a_finished_recording_is_0640() {
    let dir = tempfile::tempdir().expect("tmp");
    let path = dir.path().join("done.mcap");
    let d = Daemon::start(
        "mode0640",
        &["--duration", "1", "--record", path.to_str().expect("utf-8")],
    );
    let exit = d.wait(Duration::from_secs(20));
    assert_eq!(exit.code, Some(0), "{exit:?}");
    let mode = std::fs::metadata(&path).expect("file").permissions().mode() & 0o777;
    assert_eq!(mode & !0o640, 0, "mode {mode:o} beyond 0640");
}
