//! A frozen process (SIGSTOP … SIGCONT) is caught on the first tick after the freeze: the
//! limits are times on the monotonic clock, not tick counts, so the loop's stall rule and the
//! burst limit see the frozen time at once. Checked in the recording, tick by tick.

#[path = "util/daemon.rs"]
mod daemon;

use std::time::Duration;

use daemon::{Daemon, StateWatcher};
use fesd::replay::Recording;
use fesd::safety::FaultFlags;
use nix::sys::signal::Signal;

const START: Duration = Duration::from_secs(10);
const END: Duration = Duration::from_secs(30);

/// Freeze the daemon for `freeze` once `ready` holds, then let it go on.
fn freeze(
    d: &Daemon,
    w: &mut StateWatcher,
    freeze: Duration,
    ready: impl Fn(&fesd::telemetry::StateSample) -> bool,
) {
    w.wait_until(START, "the moment to freeze", ready);
    d.signal(Signal::SIGSTOP);
    std::thread::sleep(freeze);
    d.signal(Signal::SIGCONT);
}

/// The states of the recording at `path`, split at the first gap longer than `gap_ns`:
/// (before, first after).
fn around_gap(
    path: &std::path::Path,
    gap_ns: u64,
) -> (Vec<fesd::telemetry::StateMsg>, fesd::telemetry::StateMsg) {
    let rec = Recording::open(path).expect("recording opens");
    assert!(rec.is_complete(), "{:?}", rec.end());
    let states = rec.collect_states().expect("states decode");
    let i = states
        .windows(2)
        .position(|p| p[1].t_ns - p[0].t_ns > gap_ns)
        .expect("the freeze is in the recording")
        + 1;
    (states[..i].to_vec(), states[i].clone())
}

#[test]
fn a_freeze_during_a_burst_faults_on_the_first_tick_after_it() {
    let dir = tempfile::tempdir().expect("tmp");
    let path = dir.path().join("burst.mcap");
    // Constant stimulation with the demo's 2 s burst limit; frozen 1.5 s after about 1 s of
    // stimulation: 2.5 s of burst by the clock, 1 s by the ticks.
    let d = Daemon::start(
        "freeze_burst",
        &[
            "--duration",
            "10",
            "--record",
            path.to_str().expect("utf-8"),
            "--set",
            "controller.kind=constant",
            "--set",
            "controller.pw_us=150",
            "--set",
            "safety.max_burst_s=2",
            "--set",
            "rt.stall_fault_ms=500",
        ],
    );
    let mut w = StateWatcher::connect(&d.instance, START);
    w.wait_until(START, "stimulation", |s| s.pw_us[0] > 0.0);
    let from = w.samples.last().map_or(0, |s| s.tick);
    freeze(&d, &mut w, Duration::from_millis(1500), |s| {
        s.tick >= from + 100
    });
    let exit = d.wait(END);
    assert_eq!(exit.code, Some(1), "a fault ends the session: {exit:?}");
    let (before, first) = around_gap(&path, 1_000_000_000);
    assert!(
        before.iter().all(|s| s.fault_flags == 0),
        "no fault before the freeze"
    );
    assert!(
        before.last().is_some_and(|s| s.pw_us[0] > 0.0),
        "stimulating into the freeze"
    );
    assert_ne!(
        first.fault_flags & FaultFlags::OVERRUN,
        0,
        "stall not seen on the first tick after the freeze: flags {:#x}",
        first.fault_flags
    );
    assert_eq!(first.pw_us, [0.0; 4], "output zero on that tick");
}

/// A freeze shorter than the stall limit that carries a burst past `safety.max_burst_s` by
/// the clock (but not by the ticks): the burst limit fires on the first tick after it.
#[test]
fn the_burst_limit_counts_the_frozen_time() {
    let dir = tempfile::tempdir().expect("tmp");
    let path = dir.path().join("burst_time.mcap");
    let d = Daemon::start(
        "freeze_burst_time",
        &[
            "--duration",
            "10",
            "--record",
            path.to_str().expect("utf-8"),
            "--set",
            "controller.kind=constant",
            "--set",
            "controller.pw_us=150",
            "--set",
            "safety.max_burst_s=2",
            "--set",
            "rt.stall_fault_ms=500",
        ],
    );
    let mut w = StateWatcher::connect(&d.instance, START);
    w.wait_until(START, "stimulation", |s| s.pw_us[0] > 0.0);
    let from = w.samples.last().map_or(0, |s| s.tick);
    // 1.7 s of burst by ticks (100 Hz), then 0.4 s frozen: 2.1 s by the clock.
    freeze(&d, &mut w, Duration::from_millis(400), |s| {
        s.tick >= from + 170
    });
    let exit = d.wait(END);
    assert_eq!(exit.code, Some(1), "a fault ends the session: {exit:?}");
    let (before, first) = around_gap(&path, 300_000_000);
    assert!(
        before.iter().all(|s| s.fault_flags == 0),
        "no fault before the freeze"
    );
    let stim_ticks = before.iter().filter(|s| s.pw_us[0] > 0.0).count();
    assert!(
        stim_ticks < 200,
        "{stim_ticks} ticks stimulated: the burst ended by ticks already"
    );
    assert_ne!(
        first.fault_flags & FaultFlags::BURST_TOO_LONG,
        0,
        "burst limit not seen on the first tick after the freeze: flags {:#x}",
        first.fault_flags
    );
    assert_eq!(first.pw_us, [0.0; 4], "output zero on that tick");
}

#[test]
fn a_freeze_during_a_c2c_session_faults_on_the_first_tick_after_it() {
    let dir = tempfile::tempdir().expect("tmp");
    let path = dir.path().join("c2c.mcap");
    // The demo's c2c controller; a 1 s freeze against the default stall limit (the 50 ms
    // sensor timeout).
    let d = Daemon::start(
        "freeze_c2c",
        &[
            "--duration",
            "10",
            "--record",
            path.to_str().expect("utf-8"),
        ],
    );
    let mut w = StateWatcher::connect(&d.instance, START);
    freeze(&d, &mut w, Duration::from_secs(1), |s| s.tick >= 200);
    let exit = d.wait(END);
    assert_eq!(exit.code, Some(1), "a fault ends the session: {exit:?}");
    let (before, first) = around_gap(&path, 500_000_000);
    assert!(
        before.iter().all(|s| s.fault_flags == 0),
        "no fault before the freeze"
    );
    assert_ne!(
        first.fault_flags & FaultFlags::OVERRUN,
        0,
        "stall not seen on the first tick after the freeze: flags {:#x}",
        first.fault_flags
    );
    assert_eq!(first.pw_us, [0.0; 4], "output zero on that tick");
}
