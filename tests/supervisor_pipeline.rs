//! The supervisor's limits through the real pipeline: `session::simulate` on the simulated leg with
//! configurations that trigger each limit, checking the per-tick records (`pw_us`,
//! `current_ma`, `safety_events`, `fault_flags`, `supervisor_state`) and the outcome.
//!
//! Limits that a validated configuration cannot reach through the shipped controllers (a pulse
//! width or current above the cap: config rejects `controller.pw_us > safety.pw_max_us`, and
//! the pipeline sets the current from `[stimulator]`) are driven by a deliberately broken
//! controller through the same `Pipeline`.

use std::path::Path;

use fesd::config::Config;
use fesd::control::{ControlInput, Controller, KneeState, PwRequest};
use fesd::devices::sim;
use fesd::rt::{OperatorCmd, Pipeline, StepInput, TickRecord};
use fesd::safety::{FaultFlags, SafetyEvents as E, SupervisorState, TickTime};
use fesd::session::{SessionPlan, SimulateOutcome, simulate};
use fesd::telemetry::VecSink;

/// The simulated leg hangs at 90° and is weak (fmax_scale 0.2), so that 300 µs extends it to
/// about 20° and never out of the default window (5..120°); no sensor noise.
fn cfg(overrides: &[&str]) -> Config {
    let ov: Vec<String> = overrides.iter().map(|s| (*s).to_string()).collect();
    Config::from_text(
        "[subject]\nid = \"S01\"\n[leg]\nnoise_deg = 0.0\ninitial_angle_deg = 90.0\nfmax_scale = 0.2\n",
        "t.toml",
        Path::new("."),
        &ov,
    )
    .expect("valid config")
}

fn sim_run(overrides: &[&str], duration_s: f64) -> (Vec<TickRecord>, SimulateOutcome) {
    let mut sink = VecSink::default();
    let mut plan = SessionPlan::new(&cfg(overrides)).expect("plan");
    plan.set_duration_s(duration_s).expect("duration");
    let out = simulate(&plan, &mut sink).expect("simulation runs");
    (sink.records, out)
}

fn state_of(r: &TickRecord) -> u8 {
    r.supervisor_state
}

/// Index of the first record with event `bit`.
fn first_event(recs: &[TickRecord], bit: u32) -> Option<usize> {
    recs.iter().position(|r| r.safety_events & bit != 0)
}

fn pw0(r: &TickRecord) -> f32 {
    r.pw_us[0]
}

#[test]
fn session_end_ramps_down_at_the_slew_limit_and_completes() {
    let (recs, out) = sim_run(&["controller.kind=constant", "controller.pw_us=300"], 1.0);
    // Ramp up: 50 µs per tick at 5000 µs/s and 100 Hz.
    let up: Vec<f32> = recs[..7].iter().map(pw0).collect();
    assert_eq!(up, [50.0, 100.0, 150.0, 200.0, 250.0, 300.0, 300.0]);
    assert!(recs[0].safety_events & E::SLEW_LIMITED != 0);
    // The end: stop requested at tick 100, 6 ticks to zero, then Stopped.
    let stop = first_event(&recs, E::STOP_REQUESTED).expect("normal stop");
    assert_eq!(stop, 100);
    let down: Vec<f32> = recs[stop..].iter().map(pw0).collect();
    assert_eq!(down, [250.0, 200.0, 150.0, 100.0, 50.0, 0.0]);
    assert!(
        recs[stop..stop + 5].iter().all(|r| r.current_ma[0] == 40.0),
        "current held"
    );
    assert_eq!(
        recs.last().map(state_of),
        Some(SupervisorState::Stopped as u8)
    );
    assert!(recs.last().expect("records").safety_events & E::STOPPED != 0);
    assert_eq!(out.state(), SupervisorState::Stopped);
    assert_eq!(out.summary.fault_flags, 0);
}

#[test]
fn charge_cap_lowers_the_pulse_width_in_the_pipeline() {
    let (recs, out) = sim_run(
        &[
            "controller.kind=constant",
            "controller.pw_us=300",
            "stimulator.current_ma=60",
            "safety.charge_max_uc=12",
        ],
        1.0,
    );
    assert!(
        recs.iter().all(|r| pw0(r) <= 200.0),
        "12 µC at 60 mA = 200 µs"
    );
    assert_eq!(pw0(&recs[50]), 200.0);
    assert!(recs[50].safety_events & E::CHARGE_CLAMPED != 0);
    assert_eq!(
        recs[50].pw_cmd_us[0], 300.0,
        "the request is recorded unclamped"
    );
    assert_eq!(out.state(), SupervisorState::Stopped);
}

#[test]
fn current_is_rounded_down_to_the_device_step() {
    let (recs, _) = sim_run(
        &[
            "stimulator.kind=rehastim",
            "stimulator.port=/dev/null",
            "stimulator.current_ma=41",
            "controller.kind=constant",
            "controller.pw_us=200",
        ],
        0.3,
    );
    assert_eq!(
        recs[10].current_ma[0], 40.0,
        "RehaStim: 2 mA steps, odd values down"
    );
    let (recs, _) = sim_run(
        &[
            "stimulator.current_ma=41",
            "controller.kind=constant",
            "controller.pw_us=200",
        ],
        0.3,
    );
    assert_eq!(recs[10].current_ma[0], 41.0, "sim: 1 mA steps");
}

#[test]
fn constant_stimulation_longer_than_max_burst_is_cut_and_faults() {
    let (recs, out) = sim_run(
        &[
            "controller.kind=constant",
            "controller.pw_us=200",
            "safety.max_burst_s=1.0",
        ],
        3.0,
    );
    // 1 s at 100 Hz: ticks 0..=99 stimulate, tick 100 is cut to zero at once.
    assert!(recs[..100].iter().all(|r| pw0(r) > 0.0));
    let cut = first_event(&recs, E::BURST_LIMIT).expect("burst limit event");
    assert_eq!(cut, 100);
    assert_eq!(pw0(&recs[99]), 200.0);
    assert_eq!(pw0(&recs[cut]), 0.0, "no ramp on a latched fault");
    assert_eq!(recs[cut].current_ma[0], 0.0);
    assert!(recs[cut].safety_events & E::FAULT_LATCHED != 0);
    assert_eq!(recs[cut].fault_flags, FaultFlags::BURST_TOO_LONG);
    assert_eq!(state_of(&recs[cut]), SupervisorState::Faulted as u8);
    assert_eq!(recs.len(), cut + 1, "the session ends on the faulting tick");
    assert_eq!(out.state(), SupervisorState::Faulted);
    assert!((out.summary.stim_time_s - 1.0).abs() < 1e-9);
    assert!(fesd::safety::fault_message(out.summary.fault_flags).contains("max_burst_s"));
}

#[test]
fn stim_test_burst_longer_than_max_burst_faults() {
    // Default staircase: 0.2 s ramp + 1.5 s hold + 0.2 s ramp per burst, after 1 s.
    let (recs, out) = sim_run(
        &["controller.kind=stim-test", "safety.max_burst_s=1.5"],
        10.0,
    );
    let cut = first_event(&recs, E::BURST_LIMIT).expect("burst limit");
    assert!(recs[cut].fault_flags & FaultFlags::BURST_TOO_LONG != 0);
    assert_eq!(pw0(&recs[cut]), 0.0);
    let on_before = recs[..cut]
        .iter()
        .rev()
        .take_while(|r| pw0(r) > 0.0)
        .count();
    assert_eq!(
        on_before, 150,
        "exactly max_burst_s of stimulation before the cut"
    );
    assert_eq!(out.state(), SupervisorState::Faulted);
    // The same pattern within the default 2 s completes.
    let (_, out) = sim_run(&["controller.kind=stim-test"], 6.0);
    assert_eq!(out.summary.fault_flags, 0);
}

#[test]
fn sensor_dropouts_longer_than_the_timeout_zero_that_tick_and_fault() {
    let (recs, out) = sim_run(
        &[
            "controller.kind=constant",
            "controller.pw_us=200",
            "leg.sensor.dropout_prob=0.7",
            "safety.deadman_ms=500", // let the sensor timeout, not the deadman, trip
        ],
        5.0,
    );
    let stale = recs
        .iter()
        .position(|r| r.fault_flags & FaultFlags::SENSOR_STALE != 0)
        .expect("stale sensor latched");
    let r = &recs[stale];
    assert!(r.sensor_age_ms > 50.0, "age {} ms", r.sensor_age_ms);
    assert!(
        recs[stale - 1].sensor_age_ms <= 50.0,
        "latched on the first stale tick"
    );
    assert_eq!((r.pw_us, r.current_ma), ([0.0; 4], [0.0; 4]));
    assert!(
        r.safety_events & (E::SENSOR_INHIBIT | E::FAULT_LATCHED)
            == E::SENSOR_INHIBIT | E::FAULT_LATCHED
    );
    assert!(
        recs.iter()
            .all(|r| r.sensor_age_ms <= 50.0 || pw0(r) == 0.0)
    );
    assert_eq!(out.state(), SupervisorState::Faulted);
}

#[test]
fn implausible_sensor_faults_the_session() {
    // A 30° bias puts the reading of a knee at 10° at −20°, outside the plausible range.
    let (recs, out) = sim_run(
        &["leg.initial_angle_deg=10", "leg.sensor.bias_deg=-30"],
        1.0,
    );
    assert!(recs[0].safety_events & E::SENSOR_IMPLAUSIBLE != 0);
    assert!(recs[0].fault_flags & FaultFlags::SENSOR_FAULT != 0);
    assert_eq!(out.state(), SupervisorState::Faulted);
}

#[test]
fn leaving_the_angle_window_while_stimulating_zeroes_that_tick_and_faults() {
    // The hanging leg (90°) extends under 300 µs to about 20°; the window ends at 50°.
    let (recs, out) = sim_run(
        &[
            "controller.kind=constant",
            "controller.pw_us=300",
            "leg.initial_angle_deg=90",
            "safety.angle_min_deg=50",
        ],
        2.0,
    );
    let at = first_event(&recs, E::ANGLE_INHIBIT).expect("left the window");
    // Judged on the measured angle; the low-pass filtered one lags behind it.
    assert!(recs[at].raw_angle_deg < 50.0);
    assert!(recs[at - 1].raw_angle_deg >= 50.0);
    assert!(pw0(&recs[at - 1]) > 0.0, "it was stimulating");
    assert_eq!(pw0(&recs[at]), 0.0, "zero on that very tick");
    assert!(recs[at].fault_flags & FaultFlags::ANGLE_LIMIT != 0);
    assert_eq!(out.state(), SupervisorState::Faulted);
}

#[test]
fn pendulum_swinging_out_of_the_window_is_inhibited_not_faulted() {
    // Released at 10° with the window starting at 15°: outside at once, but nothing is
    // delivered, so the session completes.
    let (recs, out) = sim_run(
        &["leg.initial_angle_deg=10", "safety.angle_min_deg=15"],
        3.0,
    );
    assert!(recs[0].safety_events & E::ANGLE_INHIBIT != 0);
    assert!(recs.iter().all(|r| r.fault_flags == 0));
    assert!(
        recs.iter().any(|r| r.safety_events & E::ANGLE_INHIBIT == 0),
        "swings back in"
    );
    assert_eq!(out.state(), SupervisorState::Stopped);
}

#[test]
fn slow_ramp_at_2_khz_reaches_its_target_through_the_device_minimum() {
    let (recs, _) = sim_run(
        &[
            "loop.rate_hz=2000",
            "safety.pw_slew_us_per_s=1000",
            "controller.kind=constant",
            "controller.pw_us=100",
        ],
        0.5,
    );
    // 0.5 µs per tick: 0 for 39 ticks, 20 µs on the 40th, 100 µs after 200 ticks.
    assert!(recs[..39].iter().all(|r| pw0(r) == 0.0));
    assert_eq!(pw0(&recs[39]), 20.0);
    assert_eq!(pw0(&recs[199]), 100.0);
    assert!(
        recs[..39]
            .iter()
            .all(|r| r.safety_events & E::BELOW_DEVICE_MIN == 0)
    );
}

/// A broken controller: far above every cap, with NaN, on two slots.
struct Rogue;

impl Controller for Rogue {
    fn reset(&mut self, _init: &KneeState) {}

    fn update(&mut self, x: &ControlInput, out: &mut PwRequest) {
        *out = PwRequest::zero();
        out.pw_us[0] = if x.tick % 50 == 49 {
            f32::NAN
        } else {
            10_000.0
        };
        out.pw_us[1] = 400.0; // slot 1 is not configured
    }

    fn name(&self) -> &'static str {
        "rogue"
    }
}

fn pipeline_run(
    cfg: &Config,
    ticks: u64,
    cmd_at: Option<(u64, OperatorCmd)>,
) -> (Vec<TickRecord>, SupervisorState) {
    let plan = SessionPlan::new(cfg).expect("plan");
    let (gonio, stim) = sim::pair(&plan.devices.sim).expect("simulated leg");
    let mut pipe = Pipeline::new(&plan.pipeline, gonio, stim, Box::new(Rogue));
    let mut recs = Vec::new();
    let mut rec = TickRecord::default();
    for tick in 0..ticks {
        let cmd = match cmd_at {
            Some((at, c)) if at == tick => c,
            _ => OperatorCmd::None,
        };
        let at = TickTime {
            tick,
            t_ns: tick * cfg.loop_.period_ns(),
        };
        let input = StepInput {
            operator: cmd,
            ..StepInput::default()
        };
        pipe.step(at, &input, &mut rec);
        recs.push(rec);
        if pipe.finished() {
            break;
        }
    }
    (recs, pipe.state())
}

#[test]
fn a_broken_controller_is_clamped_and_its_nan_latches_the_controller_fault() {
    let c = cfg(&["safety.max_burst_s=5"]);
    let (recs, state) = pipeline_run(&c, 200, None);
    assert!(recs.iter().all(|r| pw0(r) <= 300.0 && r.pw_us[1] == 0.0));
    assert_eq!(pw0(&recs[10]), 300.0);
    assert!(recs[10].safety_events & E::PW_CLAMPED != 0);
    assert!(recs[..49].iter().all(|r| r.fault_flags == 0));
    // The NaN tick is the controller failing, not a request for "off": the fault latches and
    // the output is zero on that very tick (issue 11: never silence).
    let r = &recs[49];
    assert_ne!(
        r.fault_flags & FaultFlags::CONTROLLER,
        0,
        "{:#x}",
        r.fault_flags
    );
    assert_eq!(r.pw_us, [0.0; 4]);
    assert_eq!(state, SupervisorState::Faulted);
    assert_eq!(recs.len(), 50, "the session ends on that tick");
}

#[test]
fn operator_emergency_stop_zeroes_that_tick_without_a_ramp() {
    let c = cfg(&[]);
    let (recs, state) = pipeline_run(&c, 200, Some((30, OperatorCmd::EmergencyStop)));
    assert_eq!(pw0(&recs[29]), 300.0);
    let r = &recs[30];
    assert_eq!((r.pw_us, r.current_ma), ([0.0; 4], [0.0; 4]));
    assert!(r.safety_events & E::EMERGENCY_STOP != 0);
    assert!(r.fault_flags & FaultFlags::EMERGENCY_STOP != 0);
    assert_eq!(state, SupervisorState::EmergencyStopped);
    assert_eq!(recs.len(), 31);
}

#[test]
fn operator_stop_ramps_down_then_stops() {
    let c = cfg(&[]);
    let (recs, state) = pipeline_run(&c, 200, Some((30, OperatorCmd::Stop)));
    let down: Vec<f32> = recs[30..].iter().map(pw0).collect();
    assert_eq!(down, [250.0, 200.0, 150.0, 100.0, 50.0, 0.0]);
    assert_eq!(state, SupervisorState::Stopped);
}
