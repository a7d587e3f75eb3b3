//! The one loop (`session::drive`) in-process, on the simulated leg, with the rt thread's sink
//! (`rt::QueueSink`) and inputs (`RtShared`): no allocation after start-up, deadline and
//! overrun accounting, the time-based stall rule, stop paths, queue drops, and Stop as the
//! last frame on a panic.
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
    Clock, LoopStats, MonotonicClock, OperatorCmd, Pipeline, QueueSink, RtShared, TickRecord,
    VirtualClock,
};
use fesd::safety::{ApprovedPw, FaultFlags, SupervisorState};
use fesd::session::{LivePolicy, LoopEnd, SessionPlan, StopCause, drive};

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

/// The plan of `cfg` for a session of `duration_s` (0 = until stopped).
fn plan(cfg: &Config, duration_s: f64) -> SessionPlan {
    let mut plan = SessionPlan::new(cfg).expect("plan");
    plan.set_duration_s(duration_s).expect("duration");
    plan
}

fn sim_pipeline(plan: &SessionPlan) -> Pipeline<SimGoniometer, SimStimulator> {
    let (g, s) = fesd::devices::sim::pair(&plan.devices.sim).expect("simulated leg builds");
    Pipeline::new(&plan.pipeline, g, s, fesd::control::build(&plan.controller))
}

/// The rt thread's sink over the given queues.
fn sink(
    shared: &Arc<RtShared>,
    recorder: Option<crossbeam_channel::Sender<TickRecord>>,
    live: Option<crossbeam_channel::Sender<TickRecord>>,
) -> QueueSink {
    QueueSink {
        recorder,
        live,
        shared: Arc::clone(shared),
    }
}

/// Drive `pipe` on `clock` with the rt thread's inputs and sink.
fn run<C: Clock, G: Goniometer, S: Stimulator>(
    clock: &mut C,
    pipe: &mut Pipeline<G, S>,
    plan: &SessionPlan,
    shared: &Arc<RtShared>,
    sink: &mut QueueSink,
    stats: &mut LoopStats,
) -> LoopEnd {
    let inputs: &RtShared = shared;
    drive(
        clock,
        shared.origin_ns(),
        pipe,
        &mut LivePolicy::new(plan.stop, inputs),
        sink,
        stats,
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
    // 10 000 ticks at 100 Hz = 100 s, then the normal stop's ramp-down.
    let plan = plan(&config(STIMULATING), 100.0);
    let mut pipe = sim_pipeline(&plan);
    let shared = Arc::new(RtShared::new());
    // A small recorder queue that fills up (drops must not allocate either) and a live
    // queue large enough for every tick.
    let (rec_tx, _rec_rx) = bounded::<TickRecord>(64);
    let (live_tx, live_rx) = bounded::<TickRecord>(20_000);
    let mut sink = sink(&shared, Some(rec_tx), Some(live_tx));
    let mut stats = LoopStats::new();
    let mut clock = VirtualClock::new(1_000_000_000);
    let (allocs, end) = counting_alloc::allocations_during(|| {
        run(&mut clock, &mut pipe, &plan, &shared, &mut sink, &mut stats)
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
    // there, so the stall limit, the sensor timeout and the deadman are opened to their
    // widest; this test is about allocation on the real clock path, not about timing.
    let plan = plan(
        &config(&[
            "loop.rate_hz=2000",
            "rt.stall_fault_ms=500",
            "safety.sensor_timeout_ms=500",
            "safety.deadman_ms=500",
        ]),
        1.0,
    );
    let mut pipe = sim_pipeline(&plan);
    let shared = Arc::new(RtShared::new());
    let (live_tx, live_rx) = bounded::<TickRecord>(4_096);
    let mut sink = sink(&shared, None, Some(live_tx));
    let mut stats = LoopStats::new();
    let mut clock = MonotonicClock;
    let (allocs, end) = counting_alloc::allocations_during(|| {
        run(&mut clock, &mut pipe, &plan, &shared, &mut sink, &mut stats)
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
    let plan = plan(&config(&[]), 10.0);
    let mut pipe = sim_pipeline(&plan);
    let shared = Arc::new(RtShared::new());
    let mut sink = sink(&shared, None, None);
    let mut stats = LoopStats::new();
    let mut clock = VirtualClock::with_lateness(0, late_every_100th_by_2_5_periods);
    let end = run(&mut clock, &mut pipe, &plan, &shared, &mut sink, &mut stats);
    assert_eq!(end.cause, StopCause::SessionEnd);
    // Wake-ups 50, 150, ... 950 are late: 10 of them in 10 s.
    assert_eq!(stats.missed_deadlines, 10);
    assert_eq!(stats.overruns, 10);
    // 25 ms late from a 10 ms grid: the deadlines at +10 and +20 ms are skipped.
    assert_eq!(stats.skipped_periods, 20);
    // 35 ms without a tick, under the 50 ms stall limit (the sensor timeout): no fault.
    assert_eq!(stats.longest_stall_ns, 35_000_000);
    assert_eq!(end.fault_flags & FaultFlags::OVERRUN, 0);
    // Skipped periods are not made up for: 1000 periods minus 20 skipped, plus the stop tick.
    assert!((980..=982).contains(&stats.ticks), "{} ticks", stats.ticks);
}

fn always_late(_n: u64) -> u64 {
    15_000_000
}

#[test]
fn overruns_alone_are_no_fault_at_any_rate() {
    // Every wake-up 15 ms late at 100 Hz: every tick overruns, yet no tick is more than
    // 25 ms after the last one, under the 50 ms stall limit (a rule in time, not in ticks).
    let plan = plan(&config(&[]), 2.0);
    let mut pipe = sim_pipeline(&plan);
    let shared = Arc::new(RtShared::new());
    let mut stats = LoopStats::new();
    let mut clock = VirtualClock::with_lateness(0, always_late);
    let end = run(
        &mut clock,
        &mut pipe,
        &plan,
        &shared,
        &mut sink(&shared, None, None),
        &mut stats,
    );
    assert_eq!(
        end.cause,
        StopCause::SessionEnd,
        "faults {:#x}",
        end.fault_flags
    );
    assert!(stats.overruns >= 50, "{} overruns", stats.overruns);
}

fn one_stall_of_60_ms(n: u64) -> u64 {
    if n == 120 { 60_000_000 } else { 0 }
}

#[test]
fn a_stall_longer_than_the_limit_latches_the_fault_and_zeroes_output_on_the_next_tick() {
    // A stimulating session; wake-up 120 comes 60 ms late, over rt.stall_fault_ms = 50.
    let plan = plan(
        &config(&["controller.kind=constant", "controller.pw_us=150"]),
        5.0,
    );
    let mut pipe = sim_pipeline(&plan);
    let shared = Arc::new(RtShared::new());
    let (tx, rx) = bounded::<TickRecord>(10_000);
    let mut stats = LoopStats::new();
    let mut clock = VirtualClock::with_lateness(0, one_stall_of_60_ms);
    let end = run(
        &mut clock,
        &mut pipe,
        &plan,
        &shared,
        &mut sink(&shared, None, Some(tx)),
        &mut stats,
    );
    assert_eq!(end.cause, StopCause::Fault);
    assert_ne!(end.fault_flags & FaultFlags::OVERRUN, 0);
    assert!(end.stop_sent);
    let recs: Vec<TickRecord> = rx.try_iter().collect();
    let before = &recs[119];
    let after = &recs[120];
    assert!(before.pw_us[0] > 0.0, "stimulating before the stall");
    assert_eq!(before.fault_flags, 0);
    // The first tick after the stall carries the stall as an input and outputs zero.
    assert_eq!(after.external_faults, FaultFlags::OVERRUN);
    assert_eq!(after.pw_us, [0.0; 4]);
    assert_eq!(after.current_ma, [0.0; 4]);
    assert_eq!(after.t_ns - before.t_ns, 70_000_000);
    assert_eq!(recs.len(), 121, "the stall's tick is the last");
}

#[test]
fn a_stall_under_the_limit_keeps_stimulating() {
    let plan = plan(
        &config(&[
            "controller.kind=constant",
            "controller.pw_us=150",
            "rt.stall_fault_ms=80",
        ]),
        // Under safety.max_burst_s (2 s) of continuous stimulation.
        1.5,
    );
    let mut pipe = sim_pipeline(&plan);
    let shared = Arc::new(RtShared::new());
    let mut stats = LoopStats::new();
    let mut clock = VirtualClock::with_lateness(0, one_stall_of_60_ms);
    let end = run(
        &mut clock,
        &mut pipe,
        &plan,
        &shared,
        &mut sink(&shared, None, None),
        &mut stats,
    );
    assert_eq!(
        end.cause,
        StopCause::SessionEnd,
        "faults {:#x}",
        end.fault_flags
    );
    assert_eq!(stats.longest_stall_ns, 70_000_000);
}

#[test]
fn an_operator_stop_ramps_down_at_the_slew_limit_and_ends_as_operator_stop() {
    let plan = plan(
        &config(&[
            "controller.kind=constant",
            "controller.pw_us=150",
            "safety.pw_slew_us_per_s=1000",
        ]),
        0.0,
    );
    let mut pipe = sim_pipeline(&plan);
    let shared = Arc::new(RtShared::new());
    let (tx, rx) = bounded::<TickRecord>(10_000);
    let mut sink = sink(&shared, None, Some(tx));
    let mut stats = LoopStats::new();
    // Stop once the output has settled: the command cell is read at the start of each tick.
    struct StopAfter {
        inner: VirtualClock,
        shared: Arc<RtShared>,
        wakes: u64,
    }
    impl Clock for StopAfter {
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
    let end = run(&mut clock, &mut pipe, &plan, &shared, &mut sink, &mut stats);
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
    let pw_min_us = pipe.limits().pw_min_us();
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
    let plan = plan(
        &config(&["controller.kind=constant", "controller.pw_us=150"]),
        0.0,
    );
    let mut pipe = sim_pipeline(&plan);
    let shared = Arc::new(RtShared::new());
    let (tx, rx) = bounded::<TickRecord>(10_000);
    let mut sink = sink(&shared, None, Some(tx));
    let mut stats = LoopStats::new();
    shared.command(OperatorCmd::EmergencyStop);
    let mut clock = VirtualClock::new(0);
    let end = run(&mut clock, &mut pipe, &plan, &shared, &mut sink, &mut stats);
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
    let plan = plan(
        &config(&["controller.kind=constant", "controller.pw_us=150"]),
        0.0,
    );
    let (g, s) = fesd::devices::sim::pair(&plan.devices.sim).expect("simulated leg builds");
    let stopped_last = Arc::new(AtomicBool::new(false));
    let mut pipe = Pipeline::new(
        &plan.pipeline,
        PanickingGonio { inner: g, polls: 0 },
        WatchedStim {
            inner: s,
            stopped_last: Arc::clone(&stopped_last),
        },
        fesd::control::build(&plan.controller),
    );
    let shared = Arc::new(RtShared::new());
    let mut stats = LoopStats::new();
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        let mut clock = VirtualClock::new(0);
        run(
            &mut clock,
            &mut pipe,
            &plan,
            &shared,
            &mut sink(&shared, None, None),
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
    let plan = plan(&config(&[]), 0.05);
    let mut pipe = sim_pipeline(&plan);
    let shared = Arc::new(RtShared::new());
    shared.set_origin(500, 1);
    let (tx, rx) = bounded::<TickRecord>(1_000);
    let mut sink = sink(&shared, Some(tx), None);
    let mut stats = LoopStats::new();
    let mut clock = VirtualClock::new(2_500);
    let _ = run(&mut clock, &mut pipe, &plan, &shared, &mut sink, &mut stats);
    let recs: Vec<TickRecord> = rx.try_iter().collect();
    assert_eq!(recs[0].t_ns, 2_000);
    assert_eq!(recs[1].t_ns, 2_000 + 10_000_000);
}
