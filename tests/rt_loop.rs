//! The hard loop in-process, on the simulated leg: no allocation after start-up, deadline and
//! overrun accounting, stop paths, queue drops, and Stop as the last frame on a panic.
//!
//! Each test runs the loop on the calling thread, so the counting allocator (per thread)
//! sees exactly what the loop allocates.

#[path = "util/counting_alloc.rs"]
mod counting_alloc;

#[global_allocator]
static ALLOC: counting_alloc::Counting = counting_alloc::Counting;

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use crossbeam_channel::bounded;
use fesd::config::{Config, DEMO_TOML};
use fesd::devices::sim::{SimGoniometer, SimStimulator};
use fesd::devices::{
    FrameLog, GonioFault, Goniometer, SampleBuf, StimFault, StimStatus, Stimulator,
};
use fesd::rt::{
    LoopParams, LoopStats, MonotonicClock, Pipeline, RtShared, StopCause, TickQueues, VirtualClock,
    run_loop,
};
use fesd::rt::{OperatorCmd, TickRecord};
use fesd::safety::{ApprovedPw, FaultFlags, SupervisorState};

fn config(extra: &[&str]) -> Config {
    let overrides: Vec<String> = extra.iter().map(|s| (*s).to_string()).collect();
    Config::from_text(
        DEMO_TOML,
        "demo",
        std::path::Path::new("config"),
        &overrides,
    )
    .expect("demo configuration with test overrides is valid")
}

fn sim_pipeline(cfg: &Config) -> Pipeline<SimGoniometer, SimStimulator> {
    let (g, s) = fesd::devices::sim::pair(cfg).expect("simulated leg builds");
    let rate = g.sample_rate_hz();
    let controller = fesd::control::build(cfg).expect("controller builds");
    Pipeline::new(cfg, g, s, controller, rate).expect("pipeline builds")
}

fn params(cfg: &Config, duration_s: f64) -> LoopParams {
    LoopParams::from_config(
        cfg,
        duration_s,
        cfg.safety.pw_max_us as f32,
        cfg.safety.pw_slew_us_per_s as f32,
    )
}

/// A stimulating session that runs for a long time without a fault: a repeating staircase of
/// bursts at moderate pulse widths.
const STIMULATING: &[&str] = &[
    "controller.kind=stim-test",
    "controller.stim_test.repeat=true",
    "controller.stim_test.pw_max_us=150",
];

#[test]
fn the_loop_allocates_nothing_over_10000_ticks_on_the_virtual_clock() {
    let cfg = config(STIMULATING);
    let mut pipe = sim_pipeline(&cfg);
    let shared = RtShared::new();
    // A small recorder queue that fills up (drops must not allocate either) and a live
    // queue large enough for every tick.
    let (rec_tx, _rec_rx) = bounded::<TickRecord>(64);
    let (live_tx, live_rx) = bounded::<TickRecord>(20_000);
    let queues = TickQueues {
        recorder: Some(rec_tx),
        live: Some(live_tx),
    };
    // 10 000 ticks at 100 Hz = 100 s, then the normal stop's ramp-down.
    let p = params(&cfg, 100.0);
    let mut stats = LoopStats::new();
    let mut clock = VirtualClock::new(1_000_000_000);
    let (allocs, end) = counting_alloc::allocations_during(|| {
        run_loop(&mut clock, &mut pipe, &shared, &queues, &p, &mut stats)
    });
    assert_eq!(allocs, 0, "the loop allocated {allocs} times");
    assert!(stats.ticks >= 10_000, "only {} ticks ran", stats.ticks);
    assert_eq!(end.cause, StopCause::SessionEnd);
    assert_eq!(end.state, SupervisorState::Stopped);
    assert!(stats.stim_ticks > 1_000, "the session never stimulated");
    assert!(stats.recorder_drops > 0, "the small queue never filled");
    assert_eq!(stats.live_drops, 0);
    assert_eq!(live_rx.len() as u64, stats.ticks);
}

#[test]
fn the_loop_allocates_nothing_on_the_monotonic_clock_either() {
    // The real sleep path (clock_nanosleep, clock_gettime) at the top rate: 2000 ticks, 1 s.
    // A loaded test machine is not real-time: a stall of tens of milliseconds is ordinary
    // there, so the overrun streak, the sensor timeout and the deadman are opened to their
    // widest; this test is about allocation on the real clock path, not about timing.
    let cfg = config(&[
        "loop.rate_hz=2000",
        "rt.overrun_fault_streak=1000",
        "safety.sensor_timeout_ms=500",
        "safety.deadman_ticks=100",
    ]);
    let mut pipe = sim_pipeline(&cfg);
    let shared = RtShared::new();
    let (live_tx, live_rx) = bounded::<TickRecord>(4_096);
    let queues = TickQueues {
        recorder: None,
        live: Some(live_tx),
    };
    let p = params(&cfg, 1.0);
    let mut stats = LoopStats::new();
    let mut clock = MonotonicClock;
    let (allocs, end) = counting_alloc::allocations_during(|| {
        run_loop(&mut clock, &mut pipe, &shared, &queues, &p, &mut stats)
    });
    assert_eq!(allocs, 0, "the loop allocated {allocs} times");
    assert_eq!(
        end.cause,
        StopCause::SessionEnd,
        "faults {:#x}",
        end.fault_flags
    );
    assert!(
        stats.ticks >= 500,
        "only {} ticks in 1 s at 2000 Hz",
        stats.ticks
    );
    assert_eq!(stats.latency.count(), stats.ticks);
    assert_eq!(live_rx.len() as u64, stats.ticks);
}

fn late_every_100th_by_2_5_periods(n: u64) -> u64 {
    // 100 Hz: 25 ms late on every 100th wake-up.
    if n % 100 == 50 { 25_000_000 } else { 0 }
}

#[test]
fn a_late_wake_up_is_a_missed_deadline_and_an_overrun_that_skips_whole_periods() {
    let cfg = config(&[]);
    let mut pipe = sim_pipeline(&cfg);
    let shared = RtShared::new();
    let queues = TickQueues::default();
    let p = params(&cfg, 10.0);
    let mut stats = LoopStats::new();
    let mut clock = VirtualClock::with_lateness(0, late_every_100th_by_2_5_periods);
    let end = run_loop(&mut clock, &mut pipe, &shared, &queues, &p, &mut stats);
    assert_eq!(end.cause, StopCause::SessionEnd);
    // Wake-ups 50, 150, ... 950 are late: 10 of them in 10 s.
    assert_eq!(stats.missed_deadlines, 10);
    assert_eq!(stats.overruns, 10);
    // 25 ms late from a 10 ms grid: the deadlines at +10 and +20 ms are skipped.
    assert_eq!(stats.skipped_periods, 20);
    assert_eq!(stats.longest_overrun_streak, 1);
    assert_eq!(end.fault_flags & FaultFlags::OVERRUN, 0);
    // Skipped periods are not made up for: 1000 periods minus 20 skipped, plus the stop tick.
    assert!((980..=982).contains(&stats.ticks), "{} ticks", stats.ticks);
}

fn always_late(_n: u64) -> u64 {
    15_000_000
}

#[test]
fn a_streak_of_overruns_latches_the_overrun_fault_and_stops() {
    let cfg = config(&["rt.overrun_fault_streak=3"]);
    let mut pipe = sim_pipeline(&cfg);
    let shared = RtShared::new();
    let p = params(&cfg, 0.0);
    let mut stats = LoopStats::new();
    let mut clock = VirtualClock::with_lateness(0, always_late);
    let end = run_loop(
        &mut clock,
        &mut pipe,
        &shared,
        &TickQueues::default(),
        &p,
        &mut stats,
    );
    assert_eq!(end.cause, StopCause::Fault);
    assert_eq!(end.state, SupervisorState::Faulted);
    assert_ne!(end.fault_flags & FaultFlags::OVERRUN, 0);
    // Three overrunning ticks latch; the fourth tick zeroes output and sends Stop.
    assert_eq!(stats.ticks, 4);
    assert!(end.stop_sent);
}

#[test]
fn an_operator_stop_ramps_down_at_the_slew_limit_and_ends_as_operator_stop() {
    let cfg = config(&[
        "controller.kind=constant",
        "controller.pw_us=150",
        "safety.pw_slew_us_per_s=1000",
    ]);
    let mut pipe = sim_pipeline(&cfg);
    let shared = Arc::new(RtShared::new());
    let (tx, rx) = bounded::<TickRecord>(10_000);
    let queues = TickQueues {
        recorder: None,
        live: Some(tx),
    };
    let p = params(&cfg, 0.0);
    let mut stats = LoopStats::new();
    // Stop once the output has settled: the command cell is read at the start of each tick.
    struct StopAfter {
        inner: VirtualClock,
        shared: Arc<RtShared>,
        wakes: u64,
    }
    impl fesd::rt::Clock for StopAfter {
        fn now_ns(&self) -> u64 {
            self.inner.now_ns()
        }
        fn sleep_until(&mut self, d: u64) {
            self.wakes += 1;
            if self.wakes == 100 {
                self.shared.command(OperatorCmd::Stop);
            }
            self.inner.sleep_until(d);
        }
        fn is_wall_clock(&self) -> bool {
            false
        }
    }
    let mut clock = StopAfter {
        inner: VirtualClock::new(0),
        shared: Arc::clone(&shared),
        wakes: 0,
    };
    let end = run_loop(&mut clock, &mut pipe, &shared, &queues, &p, &mut stats);
    assert_eq!(end.cause, StopCause::Operator);
    assert_eq!(end.state, SupervisorState::Stopped);
    let recs: Vec<TickRecord> = rx.try_iter().collect();
    let first_stop = recs
        .iter()
        .position(|r| r.operator == OperatorCmd::Stop)
        .expect("the stop reached the loop");
    assert!(recs[first_stop - 1].pw_us[0] >= 150.0 - 1e-3);
    // 1000 µs/s at 100 Hz: at most 10 µs less per tick, down to the device minimum, below
    // which a pulse is sent as none.
    let pw_min_us = pipe.supervisor().limits().pw_min_us;
    let ramp: Vec<f32> = recs[first_stop..].iter().map(|r| r.pw_us[0]).collect();
    for w in ramp.windows(2) {
        let step_ok = w[0] - w[1] <= 10.0 + 1e-3 || (w[1] == 0.0 && w[0] < pw_min_us + 10.0);
        assert!(w[1] <= w[0] && step_ok, "ramp step {w:?}");
    }
    assert_eq!(*ramp.last().expect("ramp"), 0.0);
    assert!(
        ramp.len() >= 14,
        "ramp of {} ticks is too short",
        ramp.len()
    );
}

#[test]
fn an_emergency_stop_zeroes_output_on_the_tick_that_sees_it() {
    let cfg = config(&["controller.kind=constant", "controller.pw_us=150"]);
    let mut pipe = sim_pipeline(&cfg);
    let shared = RtShared::new();
    let (tx, rx) = bounded::<TickRecord>(10_000);
    let queues = TickQueues {
        recorder: None,
        live: Some(tx),
    };
    let p = params(&cfg, 0.0);
    let mut stats = LoopStats::new();
    shared.command(OperatorCmd::EmergencyStop);
    let mut clock = VirtualClock::new(0);
    let end = run_loop(&mut clock, &mut pipe, &shared, &queues, &p, &mut stats);
    assert_eq!(end.cause, StopCause::Emergency);
    assert_eq!(end.state, SupervisorState::EmergencyStopped);
    let recs: Vec<TickRecord> = rx.try_iter().collect();
    assert_eq!(recs.len(), 1);
    assert_eq!(recs[0].pw_us, [0.0; 4]);
    assert!(end.stop_sent);
}

/// A goniometer that panics on its 50th poll (a driver bug), and a stimulator that records
/// whether Stop was its last call.
struct PanickingGonio {
    inner: SimGoniometer,
    polls: u32,
}

impl Goniometer for PanickingGonio {
    fn poll(&mut self, now_ns: u64, out: &mut SampleBuf) -> Result<usize, GonioFault> {
        self.polls += 1;
        assert!(self.polls < 50, "simulated driver bug");
        self.inner.poll(now_ns, out)
    }
    fn sample_rate_hz(&self) -> f64 {
        self.inner.sample_rate_hz()
    }
    fn name(&self) -> &'static str {
        "panicking"
    }
}

struct WatchedStim {
    inner: SimStimulator,
    stopped_last: Arc<AtomicBool>,
}

impl Stimulator for WatchedStim {
    fn set_target(&mut self, pw: ApprovedPw) {
        self.stopped_last.store(false, Ordering::SeqCst);
        self.inner.set_target(pw);
    }
    fn poll(
        &mut self,
        now_ns: u64,
        loop_healthy: bool,
        frames: &mut FrameLog,
    ) -> Result<StimStatus, StimFault> {
        self.inner.poll(now_ns, loop_healthy, frames)
    }
    fn stop(&mut self, now_ns: u64, frames: &mut FrameLog) -> Result<(), StimFault> {
        self.stopped_last.store(true, Ordering::SeqCst);
        self.inner.stop(now_ns, frames)
    }
    fn name(&self) -> &'static str {
        "watched"
    }
}

#[test]
fn a_panic_in_the_loop_still_sends_stop_as_the_last_frame() {
    let cfg = config(&["controller.kind=constant", "controller.pw_us=150"]);
    let (g, s) = fesd::devices::sim::pair(&cfg).expect("simulated leg builds");
    let stopped_last = Arc::new(AtomicBool::new(false));
    let controller = fesd::control::build(&cfg).expect("controller builds");
    let mut pipe = Pipeline::new(
        &cfg,
        PanickingGonio { inner: g, polls: 0 },
        WatchedStim {
            inner: s,
            stopped_last: Arc::clone(&stopped_last),
        },
        controller,
        100.0,
    )
    .expect("pipeline builds");
    let shared = RtShared::new();
    let p = params(&cfg, 0.0);
    let mut stats = LoopStats::new();
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        let mut clock = VirtualClock::new(0);
        run_loop(
            &mut clock,
            &mut pipe,
            &shared,
            &TickQueues::default(),
            &p,
            &mut stats,
        )
    }));
    assert!(result.is_err(), "the driver bug did not panic");
    assert!(
        stopped_last.load(Ordering::SeqCst),
        "Stop was not the last call"
    );
}

#[test]
fn the_first_tick_counts_from_the_origin_main_paired_with_the_wall_clock() {
    let cfg = config(&[]);
    let mut pipe = sim_pipeline(&cfg);
    let shared = RtShared::new();
    shared.set_origin(500, 1);
    let (tx, rx) = bounded::<TickRecord>(1_000);
    let queues = TickQueues {
        recorder: Some(tx),
        live: None,
    };
    let p = params(&cfg, 0.05);
    let mut stats = LoopStats::new();
    let mut clock = VirtualClock::new(2_500);
    let _ = run_loop(&mut clock, &mut pipe, &shared, &queues, &p, &mut stats);
    let recs: Vec<TickRecord> = rx.try_iter().collect();
    assert_eq!(recs[0].t_ns, 2_000);
    assert_eq!(recs[1].t_ns, 2_000 + 10_000_000);
}
