//! `Supervisor::apply` allocates nothing (architecture.md §1: the rt path allocates nothing
//! after start-up), over 10 000 ticks of varied input: ramps, clamps, invalid numbers, stale
//! and implausible sensors, the angle window, stops and latches.

//! (A unit test: only the crate can build a supervisor; the library's test binary counts
//! allocations per thread, `crate::test_alloc`.)

use crate::config::Config;
use crate::control::PwRequest;
use crate::safety::{FaultFlags, SafetyLimits, Sensed, StopKind, Supervisor, TickTime};
use crate::test_alloc as counting_alloc;

const TICKS: usize = 10_000;

/// Inputs of tick `k`, built before the measurement: a mix that walks every branch.
fn inputs() -> Vec<(PwRequest, Sensed)> {
    (0..TICKS)
        .map(|k| {
            let mut r = PwRequest::zero();
            let phase = k % 97;
            r.pw_us = [
                (phase as f32) * 7.0,
                if k % 13 == 0 { f32::NAN } else { 120.0 },
                if k % 17 == 0 { -3.0 } else { 1e6 },
                if phase < 40 { 15.0 } else { 0.0 },
            ];
            r.current_ma = [
                40.0,
                90.0,
                if k % 29 == 0 { f32::INFINITY } else { 20.0 },
                41.0,
            ];
            r.frequency_hz = if k % 211 == 0 { f32::NAN } else { 20.0 };
            let angle_deg = match k % 389 {
                0 => f64::NAN,
                1..=3 => 2.0,
                _ => 60.0 + 30.0 * ((k as f64) * 0.01).sin(),
            };
            let sensed = Sensed {
                angle_deg,
                sample_age_ns: match k % 503 {
                    0 => 80_000_000,
                    1 => u64::MAX,
                    _ => 1_000_000,
                },
                sensor_fault: k % 701 == 0,
                healthy: k % 613 != 0,
            };
            (r, sensed)
        })
        .collect()
}

#[test]
fn apply_allocates_nothing_over_ten_thousand_varied_ticks() {
    let cfg = Config::from_text(
        "[subject]\nid = \"S01\"\n[stimulator]\nchannels = [1, 2, 3, 4]\n",
        "t.toml",
        std::path::Path::new("."),
        &[],
    )
    .expect("config");
    let limits = SafetyLimits::of_config(&cfg).expect("limits");
    let inputs = inputs();
    // Many short sessions, so that faults, stops and fresh starts all recur in the run.
    let mut sups: Vec<Supervisor> = (0..TICKS / 250).map(|_| Supervisor::new(limits)).collect();
    let mut on_ticks = 0usize;
    let (allocs, ()) = counting_alloc::allocations_during(|| {
        for (k, (req, sensed)) in inputs.iter().enumerate() {
            let sup = &mut sups[k / 250];
            match k % 250 {
                200 => sup.request_stop(StopKind::Normal),
                240 if k % 500 == 240 => sup.request_stop(StopKind::Emergency),
                _ => {}
            }
            let at = TickTime {
                tick: k as u64,
                t_ns: k as u64 * 10_000_000,
            };
            let out = sup.apply(req, sensed, at);
            if !out.is_zero() {
                on_ticks += 1;
            }
            if k % 1000 == 123 {
                sup.latch(FaultFlags::STIMULATOR);
            }
        }
    });
    assert_eq!(allocs, 0, "Supervisor::apply allocated");
    assert!(
        on_ticks > 1000,
        "the run must stimulate to mean anything: {on_ticks}"
    );
    let latched = sups.iter().filter(|s| s.faults().any()).count();
    assert!(
        latched > 0 && latched < sups.len(),
        "{latched} of {} faulted",
        sups.len()
    );
}
