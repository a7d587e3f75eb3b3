//! Unit tests of the supervisor: one per limit (event bit, counter, fault flag where it
//! latches), the stop paths, ramp timing and the device minimum at 100 Hz and 2 kHz.

use super::*;
use crate::config::Config;
use crate::safety::SafetyEvents as E;

fn cfg(overrides: &[&str]) -> Config {
    let ov: Vec<String> = overrides.iter().map(|s| (*s).to_string()).collect();
    Config::from_text(
        "[subject]\nid = \"S01\"\n",
        "t.toml",
        std::path::Path::new("."),
        &ov,
    )
    .expect("valid config")
}

/// Defaults of `[safety]` unless overridden: pw cap 300 µs, current cap 60 mA, 18 µC,
/// 5000 µs/s (50 µs per tick at 100 Hz), window 5..120°, 50 ms timeout, 2 s bursts; sim
/// stimulator (20 µs minimum, 1 mA step, 1..100 Hz).
fn limits(overrides: &[&str]) -> SafetyLimits {
    SafetyLimits::of_config(&cfg(overrides)).expect("limits")
}

const KNEE: Sensed = Sensed::fresh(60.0);

/// A supervisor and its tick counter.
struct H {
    sup: Supervisor,
    tick: u64,
}

impl H {
    fn new(overrides: &[&str]) -> Self {
        Self::with(limits(overrides))
    }

    fn with(l: SafetyLimits) -> Self {
        Self {
            sup: Supervisor::new(l),
            tick: 0,
        }
    }

    fn step(&mut self, req: &PwRequest, sensed: &Sensed) -> ApprovedPw {
        let at = TickTime {
            tick: self.tick,
            t_ns: self.tick * self.sup.d.period_ns,
        };
        let out = self.sup.apply(req, sensed, at);
        self.tick += 1;
        out
    }

    /// One tick whose output the test does not look at.
    fn tick(&mut self, req: &PwRequest, sensed: &Sensed) {
        let _ = self.step(req, sensed);
    }

    /// `n` ticks of `req` at a good knee; the pulse widths of channel slot 0.
    fn run(&mut self, req: &PwRequest, n: usize) -> Vec<f32> {
        (0..n).map(|_| self.step(req, &KNEE).pw_us()[0]).collect()
    }

    fn ev(&self) -> E {
        self.sup.events()
    }
}

fn on(pw_us: f32) -> PwRequest {
    on_at(pw_us, 40.0)
}

fn on_at(pw_us: f32, current_ma: f32) -> PwRequest {
    let mut r = PwRequest::zero();
    r.pw_us[0] = pw_us;
    r.current_ma[0] = current_ma;
    r.frequency_hz = 20.0;
    r
}

const OFF: PwRequest = PwRequest::zero();

fn assert_zero(out: &ApprovedPw) {
    assert_eq!(out.pw_us(), [0.0; MAX_CHANNELS]);
    assert_eq!(out.current_ma(), [0.0; MAX_CHANNELS]);
    assert_eq!(out.frequency_hz(), 0.0);
}

// ---- caps ---------------------------------------------------------------------------------

#[test]
fn pw_above_the_cap_is_clamped_counted_and_flagged() {
    let mut h = H::new(&[]);
    let pw = h.run(&on(10_000.0), 10);
    assert_eq!(
        pw,
        [
            50.0, 100.0, 150.0, 200.0, 250.0, 300.0, 300.0, 300.0, 300.0, 300.0
        ]
    );
    assert!(h.ev().contains(E::PW_CLAMPED));
    assert_eq!(
        h.sup.counters().pw_clamps,
        10,
        "every tick the request was above the cap"
    );
    assert!(!h.sup.faults().any(), "a clamp is not a fault");
}

#[test]
fn device_cap_applies_when_the_subject_cap_equals_it() {
    let mut h = H::new(&[
        "stimulator.kind=rehastim",
        "stimulator.port=/dev/null",
        "safety.pw_max_us=500",
        "safety.pw_slew_us_per_s=20000",
        "safety.charge_max_uc=63",
    ]);
    let pw = h.run(&on(600.0), 4);
    assert_eq!(pw[3], 500.0, "the RehaStim's 500 µs");
    assert!(h.ev().contains(E::PW_CLAMPED));
}

#[test]
fn current_above_the_cap_is_clamped_counted_and_flagged() {
    let mut h = H::new(&["safety.charge_max_uc=65"]);
    let out = h.step(&on_at(100.0, 90.0), &KNEE);
    assert_eq!(out.current_ma()[0], 60.0);
    assert!(h.ev().contains(E::CURRENT_CLAMPED));
    assert_eq!(h.sup.counters().current_clamps, 1);
}

#[test]
fn current_rounds_down_to_the_step_of_each_device_profile() {
    for (kind, port, expect_41, cap) in [
        ("sim", None, 41.0, 130.0),
        ("rehastim", Some("/dev/null"), 40.0, 126.0),
        ("rehastim2", Some("/dev/null"), 40.0, 130.0),
        ("rehamove3", Some("/dev/null"), 41.0, 130.0),
    ] {
        let mut ov = vec![
            format!("stimulator.kind={kind}"),
            format!("safety.current_max_ma={cap}"),
            "safety.charge_max_uc=60".to_string(),
        ];
        if let Some(p) = port {
            ov.push(format!("stimulator.port={p}"));
        }
        let ov: Vec<&str> = ov.iter().map(String::as_str).collect();
        let mut h = H::new(&ov);
        assert_eq!(
            h.step(&on_at(100.0, 41.0), &KNEE).current_ma()[0],
            expect_41,
            "{kind}"
        );
        let mut h = H::new(&ov);
        let top = h.step(&on_at(100.0, 200.0), &KNEE).current_ma()[0];
        assert_eq!(top, cap, "{kind}: its device cap");
        assert!(h.ev().contains(E::CURRENT_CLAMPED));
    }
}

#[test]
fn charge_cap_lowers_pw_to_q_over_i() {
    // 12 µC at 60 mA: 200 µs.
    let mut h = H::new(&["safety.charge_max_uc=12"]);
    let pw = h.run(&on_at(300.0, 60.0), 8);
    assert_eq!(*pw.last().expect("ran"), 200.0);
    assert!(h.ev().contains(E::CHARGE_CLAMPED));
    assert_eq!(h.sup.counters().charge_clamps, 8);
    assert_eq!(h.sup.counters().pw_clamps, 0, "300 µs is within the pw cap");
    // At 48 mA: 250 µs; at 70 mA the current cap (60) applies first.
    let mut h = H::new(&["safety.charge_max_uc=12"]);
    assert_eq!(h.run(&on_at(300.0, 48.0), 8)[7], 250.0);
    let mut h = H::new(&["safety.charge_max_uc=12"]);
    let out = {
        h.run(&on_at(300.0, 70.0), 7);
        h.step(&on_at(300.0, 70.0), &KNEE)
    };
    assert_eq!((out.pw_us()[0], out.current_ma()[0]), (200.0, 60.0));
    assert!(f64::from(out.pw_us()[0]) * f64::from(out.current_ma()[0]) <= 12_000.0);
}

#[test]
fn charge_clamp_below_the_device_minimum_is_no_output() {
    // 1 µC at 60 mA would be 16.7 µs: under the 20 µs minimum.
    let mut l = limits(&[]);
    l.charge_max_uc = 1.0;
    let mut h = H::with(l);
    let out = h.step(&on_at(300.0, 60.0), &KNEE);
    assert_zero(&out);
    assert!(h.ev().contains(E::CHARGE_CLAMPED | E::BELOW_DEVICE_MIN));
    assert_eq!(h.sup.counters().below_device_min, 1);
}

// ---- slew and the device minimum ----------------------------------------------------------

#[test]
fn slew_limits_rises_and_falls_in_normal_running() {
    let mut h = H::new(&[]);
    assert_eq!(h.run(&on(200.0), 5), [50.0, 100.0, 150.0, 200.0, 200.0]);
    assert_eq!(
        h.sup.counters().slew_limits,
        3,
        "the last two ticks are on target"
    );
    assert_eq!(h.run(&on(60.0), 4), [150.0, 100.0, 60.0, 60.0]);
    assert_eq!(
        h.run(&OFF, 3),
        [0.0, 0.0, 0.0],
        "from 60 µs: 10 µs is below the minimum"
    );
    assert_eq!(h.sup.counters().slew_limits, 5);
}

#[test]
fn burst_end_ramps_down_with_the_current_held() {
    let mut h = H::new(&[]);
    h.run(&on(150.0), 5);
    // The pipeline asks for current 0 together with pw 0.
    let outs: Vec<(f32, f32)> = (0..4)
        .map(|_| {
            let o = h.step(&OFF, &KNEE);
            (o.pw_us()[0], o.current_ma()[0])
        })
        .collect();
    assert_eq!(outs, [(100.0, 40.0), (50.0, 40.0), (0.0, 0.0), (0.0, 0.0)]);
}

#[test]
fn below_the_device_minimum_is_sent_as_zero_at_100_hz() {
    let mut h = H::new(&[]);
    let out = h.step(&on(15.0), &KNEE);
    assert_zero(&out);
    assert!(h.ev().contains(E::BELOW_DEVICE_MIN));
    assert_eq!(h.sup.counters().below_device_min, 1);
    // A slow ramp (15 µs per tick) passes the 20 µs minimum on its second tick.
    let mut h = H::new(&["safety.pw_slew_us_per_s=1500"]);
    assert_eq!(
        h.run(&on(100.0), 8),
        [0.0, 30.0, 45.0, 60.0, 75.0, 90.0, 100.0, 100.0]
    );
    assert_eq!(
        h.sup.counters().below_device_min,
        0,
        "a ramp in transit is no refusal"
    );
}

#[test]
fn slow_ramp_at_2_khz_crosses_the_device_minimum_without_stalling() {
    // 1000 µs/s at 2 kHz = 0.5 µs per tick: the level needs 40 ticks to reach 20 µs.
    let mut h = H::new(&[
        "loop.rate_hz=2000",
        "safety.pw_slew_us_per_s=1000",
        "safety.sensor_timeout_ms=5",
    ]);
    let pw = h.run(&on(300.0), 700);
    assert!(pw[..39].iter().all(|&p| p == 0.0), "{:?}", &pw[..40]);
    assert_eq!(pw[39], 20.0);
    assert!(pw.iter().all(|&p| p == 0.0 || p >= 20.0));
    assert_eq!(
        pw[599], 300.0,
        "reaches the target when an ideal ramp would"
    );
    for w in pw[39..].windows(2) {
        assert!(w[1] - w[0] <= 0.5 + 1e-4, "{w:?}");
    }
}

// ---- stops --------------------------------------------------------------------------------

#[test]
fn normal_stop_ramps_down_at_the_slew_limit_then_stops() {
    let mut h = H::new(&[]);
    h.run(&on(300.0), 6);
    h.sup.request_stop(StopKind::Normal);
    let mut seen = Vec::new();
    while h.sup.state() != SupervisorState::Stopped && seen.len() < 20 {
        let o = h.step(&on(300.0), &KNEE); // requests are ignored while stopping
        seen.push((o.pw_us()[0], o.current_ma()[0]));
        if seen.len() == 1 {
            assert!(h.ev().contains(E::STOP_REQUESTED));
        }
    }
    assert_eq!(
        seen,
        [
            (250.0, 40.0),
            (200.0, 40.0),
            (150.0, 40.0),
            (100.0, 40.0),
            (50.0, 40.0),
            (0.0, 0.0)
        ],
        "ceil(300 / 50) = 6 ticks, current held"
    );
    assert!(h.ev().contains(E::STOPPED));
    assert!(h.sup.is_finished());
    assert!(!h.sup.faults().any(), "a normal stop is not a fault");
    for _ in 0..50 {
        assert_zero(&h.step(&on(300.0), &KNEE));
    }
    assert!(
        h.ev().contains(E::FAULT_INHIBIT),
        "requests after the end are refused"
    );
    assert_eq!(h.sup.state(), SupervisorState::Stopped);
}

#[test]
fn ramp_down_takes_the_documented_number_of_ticks() {
    for slew in [5000.0_f64, 4800.0, 4000.0, 3500.0, 3000.0, 7000.0, 1500.0] {
        let step = slew * 0.01;
        let mut h = H::new(&[&format!("safety.pw_slew_us_per_s={slew}")]);
        assert_eq!(h.run(&on(300.0), 100).last(), Some(&300.0));
        h.sup.request_stop(StopKind::Normal);
        let mut n = 0u32;
        while !h.step(&OFF, &KNEE).is_zero() {
            n += 1;
        }
        n += 1;
        let expect = ((300.0 - 20.0) / step).floor() as u32 + 1;
        assert_eq!(n, expect, "slew {slew}");
        assert!(n <= (300.0 / step).ceil() as u32);
        assert_eq!(h.sup.state(), SupervisorState::Stopped);
    }
    // Without a device minimum (a tiny one) the ramp takes exactly ceil(pw / step).
    for slew in [5000.0_f32, 4800.0, 7000.0] {
        let mut l = limits(&[]);
        l.pw_min_us = 1e-3;
        l.pw_slew_us_per_s = slew;
        let mut h = H::with(l);
        h.run(&on(300.0), 100);
        h.sup.request_stop(StopKind::Normal);
        let mut n = 1u32;
        while !h.step(&OFF, &KNEE).is_zero() {
            n += 1;
        }
        assert_eq!(
            n,
            (300.0 / (f64::from(slew) * 0.01)).ceil() as u32,
            "slew {slew}"
        );
    }
}

#[test]
fn normal_stop_with_zero_output_stops_on_that_tick() {
    let mut h = H::new(&[]);
    h.run(&OFF, 3);
    h.sup.request_stop(StopKind::Normal);
    assert_zero(&h.step(&OFF, &KNEE));
    assert!(h.ev().contains(E::STOP_REQUESTED | E::STOPPED));
    assert_eq!(h.sup.state(), SupervisorState::Stopped);
}

#[test]
fn normal_stop_completes_while_an_inhibit_holds_the_output_at_zero() {
    // Found by the property test: outside the window with nothing delivered, the stop used
    // to wait for an unblocked tick that never came.
    let mut h = H::new(&[]);
    h.sup.request_stop(StopKind::Normal);
    h.tick(&OFF, &Sensed::fresh(125.0));
    assert_eq!(h.sup.state(), SupervisorState::Stopped);
    assert!(!h.sup.faults().any());
    let none = Sensed {
        angle_deg: f64::NAN,
        sample_age_ns: u64::MAX,
        sensor_fault: false,
        healthy: true,
    };
    let mut h = H::new(&[]);
    h.sup.request_stop(StopKind::Normal);
    h.tick(&OFF, &none);
    assert_eq!(
        h.sup.state(),
        SupervisorState::Stopped,
        "before the first sample"
    );
}

#[test]
fn emergency_stop_zeroes_at_once_and_forever() {
    let mut h = H::new(&[]);
    h.run(&on(300.0), 10);
    h.sup.request_stop(StopKind::Emergency);
    assert_zero(&h.step(&on(300.0), &KNEE));
    assert!(h.ev().contains(E::EMERGENCY_STOP | E::FAULT_LATCHED));
    assert_eq!(h.sup.state(), SupervisorState::EmergencyStopped);
    assert!(h.sup.faults().contains(FaultFlags::EMERGENCY_STOP));
    assert_eq!(h.sup.counters().emergency_stops, 1);
    h.sup.request_stop(StopKind::Normal);
    for _ in 0..100 {
        assert_zero(&h.step(&on(300.0), &KNEE));
        assert_eq!(h.sup.state(), SupervisorState::EmergencyStopped);
    }
}

#[test]
fn emergency_stop_overrides_a_normal_stop_and_its_ramp() {
    let mut h = H::new(&[]);
    h.run(&on(300.0), 10);
    h.sup.request_stop(StopKind::Normal);
    assert_eq!(h.step(&on(300.0), &KNEE).pw_us()[0], 250.0);
    h.sup.request_stop(StopKind::Emergency);
    h.sup.request_stop(StopKind::Normal); // cannot downgrade the pending emergency stop
    assert_zero(&h.step(&on(300.0), &KNEE));
    assert_eq!(h.sup.state(), SupervisorState::EmergencyStopped);
}

#[test]
fn emergency_stop_after_a_completed_stop_still_records() {
    let mut h = H::new(&[]);
    h.sup.request_stop(StopKind::Normal);
    h.tick(&OFF, &KNEE);
    assert_eq!(h.sup.state(), SupervisorState::Stopped);
    h.sup.request_stop(StopKind::Emergency);
    h.tick(&OFF, &KNEE);
    assert_eq!(h.sup.state(), SupervisorState::EmergencyStopped);
}

// ---- sensor -------------------------------------------------------------------------------

#[test]
fn stale_sensor_gives_zero_on_that_tick_and_latches() {
    let mut h = H::new(&[]);
    h.run(&on(300.0), 10);
    let at_limit = Sensed {
        sample_age_ns: 50_000_000,
        ..KNEE
    };
    assert_eq!(
        h.step(&on(300.0), &at_limit).pw_us()[0],
        300.0,
        "50 ms is not > 50 ms"
    );
    let stale = Sensed {
        sample_age_ns: 50_000_001,
        ..KNEE
    };
    assert_zero(&h.step(&on(300.0), &stale));
    assert!(h.ev().contains(E::SENSOR_INHIBIT | E::FAULT_LATCHED));
    assert!(h.sup.faults().contains(FaultFlags::SENSOR_STALE));
    assert_eq!(h.sup.state(), SupervisorState::Faulted);
    assert_eq!(h.sup.counters().sensor_inhibits, 1);
    for _ in 0..100 {
        assert_zero(&h.step(&on(300.0), &KNEE));
    }
    assert!(h.ev().contains(E::FAULT_INHIBIT));
    assert!(
        !h.ev().contains(E::SENSOR_INHIBIT),
        "the sensor is fine again"
    );
    assert_eq!(h.sup.counters().fault_inhibits, 100);
    assert!(
        h.sup.faults().contains(FaultFlags::SENSOR_STALE),
        "never clears by itself"
    );
}

#[test]
fn no_sample_yet_inhibits_until_the_timeout_then_latches() {
    let none = Sensed {
        angle_deg: f64::NAN,
        sample_age_ns: u64::MAX,
        sensor_fault: false,
        healthy: true,
    };
    // 50 ms at 100 Hz: ticks 0..=5 wait (0..50 ms), tick 6 (60 ms) is stale.
    let mut h = H::new(&[]);
    for k in 0..=5 {
        assert_zero(&h.step(&on(300.0), &none));
        assert!(h.ev().contains(E::SENSOR_INHIBIT), "tick {k}");
        assert!(!h.sup.faults().any(), "tick {k}: start-up grace");
    }
    h.tick(&on(300.0), &none);
    assert!(h.sup.faults().contains(FaultFlags::SENSOR_STALE));
    // A first sample within the grace: stimulation starts, ramping from zero.
    let mut h = H::new(&[]);
    h.tick = 1000; // the grace counts from the supervisor's first tick, not from tick 0
    h.tick(&on(300.0), &none);
    h.tick(&on(300.0), &none);
    assert_eq!(h.run(&on(300.0), 2), [50.0, 100.0]);
    assert!(!h.sup.faults().any());
}

#[test]
fn a_sensor_that_vanishes_after_delivering_is_stale_at_once() {
    let mut h = H::new(&[]);
    h.run(&OFF, 2);
    let none = Sensed {
        angle_deg: 60.0,
        sample_age_ns: u64::MAX,
        sensor_fault: false,
        healthy: true,
    };
    h.tick(&OFF, &none);
    assert!(h.sup.faults().contains(FaultFlags::SENSOR_STALE));
}

#[test]
fn implausible_sensor_gives_zero_on_that_tick_and_latches() {
    for bad in [
        Sensed {
            sensor_fault: true,
            ..KNEE
        },
        Sensed {
            angle_deg: f64::NAN,
            ..KNEE
        },
        Sensed {
            angle_deg: f64::INFINITY,
            ..KNEE
        },
    ] {
        let mut h = H::new(&[]);
        h.run(&on(300.0), 10);
        assert_zero(&h.step(&on(300.0), &bad));
        assert!(
            h.ev().contains(E::SENSOR_IMPLAUSIBLE | E::FAULT_LATCHED),
            "{bad:?}"
        );
        assert!(
            !h.ev().contains(E::ANGLE_INHIBIT),
            "no angle judged on a bad sensor"
        );
        assert!(h.sup.faults().contains(FaultFlags::SENSOR_FAULT));
        assert_eq!(h.sup.counters().sensor_implausible, 1);
        assert_zero(&h.step(&on(300.0), &KNEE));
    }
}

#[test]
fn sensor_faults_latch_even_without_stimulation() {
    let mut h = H::new(&[]);
    h.tick(
        &OFF,
        &Sensed {
            sensor_fault: true,
            ..KNEE
        },
    );
    assert_eq!(h.sup.state(), SupervisorState::Faulted);
}

// ---- angle window -------------------------------------------------------------------------

#[test]
fn leaving_the_window_while_stimulating_zeroes_that_tick_and_latches() {
    let mut h = H::new(&[]);
    h.run(&on(300.0), 10);
    let edge = Sensed::fresh(5.0);
    assert_eq!(
        h.step(&on(300.0), &edge).pw_us()[0],
        300.0,
        "the window is inclusive"
    );
    assert_zero(&h.step(&on(300.0), &Sensed::fresh(4.9)));
    assert!(h.ev().contains(E::ANGLE_INHIBIT | E::FAULT_LATCHED));
    assert!(h.sup.faults().contains(FaultFlags::ANGLE_LIMIT));
    assert_eq!(h.sup.counters().angle_inhibits, 1);
    assert_zero(&h.step(&on(300.0), &KNEE));
    // And above the window.
    let mut h = H::new(&[]);
    h.run(&on(300.0), 3);
    assert_zero(&h.step(&on(300.0), &Sensed::fresh(120.5)));
    assert!(h.sup.faults().contains(FaultFlags::ANGLE_LIMIT));
}

#[test]
fn outside_the_window_without_stimulation_only_inhibits() {
    // A pendulum test released near full extension swings past angle_min_deg.
    let mut h = H::new(&[]);
    for a in [10.0, 6.0, 3.0, 2.5, 4.0, 8.0] {
        assert_zero(&h.step(&OFF, &Sensed::fresh(a)));
    }
    assert!(!h.sup.faults().any());
    assert_eq!(h.sup.state(), SupervisorState::Running);
    assert_eq!(h.sup.counters().angle_inhibits, 3);
    // Back inside, stimulation starts normally (from zero).
    assert_eq!(h.run(&on(300.0), 2), [50.0, 100.0]);
}

#[test]
fn asking_for_stimulation_outside_the_window_latches() {
    let mut h = H::new(&[]);
    assert_zero(&h.step(&on(300.0), &Sensed::fresh(2.0)));
    assert!(h.sup.faults().contains(FaultFlags::ANGLE_LIMIT));
}

#[test]
fn a_ramp_down_that_leaves_the_window_latches() {
    let mut h = H::new(&[]);
    h.run(&on(300.0), 10);
    h.sup.request_stop(StopKind::Normal);
    h.tick(&OFF, &KNEE);
    assert_zero(&h.step(&OFF, &Sensed::fresh(125.0)));
    assert!(h.sup.faults().contains(FaultFlags::ANGLE_LIMIT));
    assert_eq!(h.sup.state(), SupervisorState::Faulted);
}

// ---- burst length -------------------------------------------------------------------------

#[test]
fn burst_longer_than_max_burst_is_cut_and_latched() {
    // 2 s at 100 Hz: 200 ticks of output allowed.
    let mut h = H::new(&[]);
    let pw = h.run(&on(300.0), 201);
    assert!(pw[..200].iter().all(|&p| p > 0.0));
    assert_eq!(pw[200], 0.0, "cut at once, no ramp");
    assert!(h.ev().contains(E::BURST_LIMIT | E::FAULT_LATCHED));
    assert!(h.sup.faults().contains(FaultFlags::BURST_TOO_LONG));
    assert_eq!(h.sup.counters().burst_limits, 1);
    assert_eq!(h.sup.state(), SupervisorState::Faulted);
}

#[test]
fn a_burst_of_exactly_max_burst_keeps_its_soft_end() {
    let mut h = H::new(&[]);
    h.run(&on(300.0), 200);
    let down = h.run(&OFF, 8);
    assert_eq!(down, [250.0, 200.0, 150.0, 100.0, 50.0, 0.0, 0.0, 0.0]);
    assert!(!h.sup.faults().any());
}

#[test]
fn a_gap_shorter_than_a_pulse_period_does_not_reset_the_burst() {
    // 20 Hz: a rest is 50 ms = 5 zero ticks. Off 8 ticks = 5 ramping + 3 zero: no rest.
    let mut h = H::new(&[]);
    h.run(&on(300.0), 150);
    h.run(&OFF, 8);
    let pw = h.run(&on(300.0), 60);
    assert!(h.sup.faults().contains(FaultFlags::BURST_TOO_LONG));
    // 150 + 8 ticks elapsed; the 201st tick of the burst is the 43rd of the second part.
    assert!(pw[41] > 0.0 && pw[42] == 0.0, "{:?}", &pw[38..45]);
    // Off 10 ticks = 5 ramping + 5 zero: a rest, the burst clock starts again.
    let mut h = H::new(&[]);
    h.run(&on(300.0), 150);
    h.run(&OFF, 10);
    h.run(&on(300.0), 200);
    assert!(!h.sup.faults().any());
}

// ---- invalid requests, held changes, channels ---------------------------------------------

#[test]
fn invalid_requests_are_treated_as_off_and_counted() {
    for (pw, cur) in [
        (f32::NAN, 40.0),
        (f32::INFINITY, 40.0),
        (-1.0, 40.0),
        (300.0, f32::NAN),
        (300.0, -5.0),
        (300.0, f32::NEG_INFINITY),
    ] {
        let mut h = H::new(&[]);
        h.run(&on(300.0), 10);
        let out = h.step(&on_at(pw, cur), &KNEE);
        assert_eq!(
            out.pw_us()[0],
            250.0,
            "({pw}, {cur}) ramps down like a 0 request"
        );
        assert!(h.ev().contains(E::INVALID_REQUEST));
        assert_eq!(h.sup.counters().invalid_requests, 1);
        assert!(!h.sup.faults().any());
    }
    let mut h = H::new(&[]);
    let mut bad = on(300.0);
    bad.frequency_hz = f32::NAN;
    assert_zero(&h.step(&bad, &KNEE));
    assert!(h.ev().contains(E::INVALID_REQUEST));
    bad.frequency_hz = 150.0; // above the sim device's 100 Hz
    assert_zero(&h.step(&bad, &KNEE));
}

#[test]
fn unconfigured_channel_slots_stay_off() {
    let mut h = H::new(&[]); // one channel
    let mut r = on(300.0);
    r.pw_us[2] = 200.0;
    r.current_ma[2] = 40.0;
    let out = h.step(&r, &KNEE);
    assert_eq!(out.pw_us(), [50.0, 0.0, 0.0, 0.0]);
    assert_eq!(out.current_ma(), [40.0, 0.0, 0.0, 0.0]);
    assert!(h.ev().contains(E::INVALID_REQUEST));
}

#[test]
fn every_configured_channel_is_limited_independently() {
    let mut h = H::new(&["stimulator.channels=[1, 2]"]);
    let mut r = on(300.0);
    r.pw_us[1] = 100.0;
    r.current_ma[1] = 30.0;
    let mut out = ApprovedPw::zero(0);
    for _ in 0..8 {
        out = h.step(&r, &KNEE);
    }
    assert_eq!(out.pw_us(), [300.0, 100.0, 0.0, 0.0]);
    assert_eq!(out.current_ma(), [40.0, 30.0, 0.0, 0.0]);
}

#[test]
fn current_rise_and_frequency_change_wait_for_the_next_burst() {
    let mut h = H::new(&["safety.charge_max_uc=60"]);
    h.run(&on_at(200.0, 30.0), 5);
    let mut r = on_at(200.0, 50.0);
    r.frequency_hz = 40.0;
    let out = h.step(&r, &KNEE);
    assert_eq!((out.current_ma()[0], out.frequency_hz()), (30.0, 20.0));
    assert!(h.ev().contains(E::CHANGE_HELD));
    assert_eq!(h.sup.counters().changes_held, 1);
    // After a rest both apply.
    h.run(&OFF, 20);
    let out = h.step(&r, &KNEE);
    assert_eq!((out.current_ma()[0], out.frequency_hz()), (50.0, 40.0));
}

// ---- latched faults -----------------------------------------------------------------------

#[test]
fn external_latch_takes_effect_at_once_and_never_clears() {
    let mut h = H::new(&[]);
    h.run(&on(300.0), 10);
    h.sup.latch(FaultFlags::STIMULATOR);
    assert!(h.sup.is_finished(), "state changes at once");
    assert!(
        h.ev().contains(E::FAULT_LATCHED),
        "shown on the tick just applied"
    );
    assert_eq!(h.sup.counters().faults_latched, 1);
    for _ in 0..10_000 {
        assert_zero(&h.step(&on(300.0), &KNEE));
    }
    assert_eq!(h.sup.faults().0, FaultFlags::STIMULATOR);
    assert_eq!(h.sup.state(), SupervisorState::Faulted);
}

#[test]
fn the_first_final_state_wins() {
    let mut h = H::new(&[]);
    h.sup.latch(FaultFlags::DEADMAN);
    h.sup.request_stop(StopKind::Emergency);
    h.tick(&OFF, &KNEE);
    assert_eq!(h.sup.state(), SupervisorState::Faulted);
    assert!(
        h.sup
            .faults()
            .contains(FaultFlags::DEADMAN | FaultFlags::EMERGENCY_STOP)
    );
    let mut h = H::new(&[]);
    h.sup.request_stop(StopKind::Emergency);
    h.tick(&OFF, &KNEE);
    h.sup.latch(FaultFlags::STIMULATOR);
    assert_eq!(h.sup.state(), SupervisorState::EmergencyStopped);
}

#[test]
fn a_fault_after_a_completed_stop_is_still_a_fault() {
    let mut h = H::new(&[]);
    h.sup.request_stop(StopKind::Normal);
    h.tick(&OFF, &KNEE);
    h.sup.latch(FaultFlags::STIMULATOR);
    assert_eq!(h.sup.state(), SupervisorState::Faulted);
}

#[test]
fn unusable_limits_allow_no_output() {
    let mut l = limits(&[]);
    l.pw_max_us = f32::NAN;
    let mut h = H::with(l);
    for _ in 0..50 {
        assert_zero(&h.step(&on(300.0), &KNEE));
    }
    let mut l = limits(&[]);
    l.angle_min_deg = f64::NAN;
    let mut h = H::with(l);
    assert_zero(&h.step(&on(300.0), &KNEE));
}

#[test]
fn zero_output_is_zero_pw_and_zero_current_on_every_channel() {
    let mut h = H::new(&["stimulator.channels=[1, 2, 3, 4]"]);
    let mut r = PwRequest::zero();
    r.current_ma = [40.0; 4]; // current without pulse width
    r.frequency_hz = 20.0;
    assert_zero(&h.step(&r, &KNEE));
}
