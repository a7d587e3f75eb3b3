//! Property tests of the safety supervisor: for arbitrary limits, controller requests
//! (NaN, negative, infinite and huge values included), sensor sequences (NaN angles, stale and
//! missing samples, conditioning faults), stop requests and external latches, every output
//! obeys the invariants of the `fesd::safety` module doc.
//!
//! Invariants checked on every tick (channel slot i, output o, previous output p, step =
//! `pw_slew_us_per_s · dt_s`):
//! 1. caps: 0 ≤ pw ≤ pw cap, pw = 0 or ≥ the device minimum, current ≤ current cap and on the
//!    device step, I·PW ≤ charge cap (exact in f64), pw = 0 ⇔ current = 0, unconfigured slots
//!    off, frequency within the device range when on and 0 when off;
//! 2. slew: |o − p| ≤ step, except (a) a rise from 0 to below `pw_min + step`, (b) a fall to 0
//!    from below `pw_min + step`, (c) a fall to exactly 0 on a tick that is stale, implausible,
//!    out of the window, faulted (emergency stop included) or cut by the burst bound;
//! 3. output on ⇒ the sensor is fresh (age ≤ timeout), plausible and inside the window on
//!    that very tick;
//! 4. fault bits only ever grow; with any bit set the output is zero, on that tick and forever;
//!    stale/implausible sensors and leaving the window while on latch their bits;
//! 5. an emergency stop gives zero on the tick it is applied and forever after;
//! 6. after a normal stop every channel is non-increasing, reaches zero within
//!    `ceil(pw cap / step) + 1` ticks, and the state becomes `Stopped`;
//! 7. a current never rises while its channel stays on;
//! 8. in a run of consecutive non-zero ticks longer than `max_burst_s`, every later tick only
//!    ramps down (each channel 0 or strictly below its previous value), and the run ends within
//!    `ceil(pw cap / step) + 1` further ticks;
//! 9. counters equal the number of ticks each event bit was set; same input → same output.

//!
//! The tests live inside the crate because a supervisor can only be built here (the gate is
//! closed to code outside it), and the limits are drawn at random, field by field, beyond what
//! the device profiles offer.

use proptest::prelude::*;

use crate::config::MAX_CHANNELS;
use crate::control::PwRequest;
use crate::safety::{
    ApprovedPw, FaultFlags, SafetyCounters, SafetyEvents as E, SafetyLimits, Sensed, StopKind,
    Supervisor, SupervisorState, TickTime,
};

/// Float rounding of the per-tick ramp arithmetic in f32 [µs].
const SLEW_TOL_US: f32 = 1e-3;

#[derive(Debug, Clone, Copy)]
enum Action {
    None,
    Stop,
    EStop,
    Latch(u32),
}

#[derive(Debug, Clone)]
struct Segment {
    req: PwRequest,
    sensed: Sensed,
    len: usize,
    /// Angle drift per tick [deg], so windows are crossed gradually too.
    drift_deg: f64,
    action: Action,
}

fn pw_value() -> impl Strategy<Value = f32> {
    prop_oneof![
        8 => 0.0f32..600.0,
        3 => Just(0.0f32),
        2 => 0.0f32..30.0,
        1 => Just(f32::NAN),
        1 => Just(f32::INFINITY),
        1 => Just(f32::NEG_INFINITY),
        1 => -200.0f32..0.0,
        1 => 1e3f32..1e9,
    ]
}

fn current_value() -> impl Strategy<Value = f32> {
    prop_oneof![
        8 => 0.0f32..150.0,
        2 => Just(40.0f32),
        1 => Just(0.0f32),
        1 => Just(f32::NAN),
        1 => Just(1e7f32),
        1 => -10.0f32..0.0,
    ]
}

fn frequency_value() -> impl Strategy<Value = f32> {
    prop_oneof![
        10 => Just(20.0f32),
        3 => 0.5f32..600.0,
        1 => Just(f32::NAN),
        1 => Just(0.0f32),
        1 => Just(-20.0f32),
    ]
}

fn request() -> impl Strategy<Value = PwRequest> {
    (
        prop::array::uniform4(pw_value()),
        prop::array::uniform4(current_value()),
        frequency_value(),
    )
        .prop_map(|(pw_us, current_ma, frequency_hz)| {
            let mut r = PwRequest::zero();
            r.pw_us = pw_us;
            r.current_ma = current_ma;
            r.frequency_hz = frequency_hz;
            r
        })
}

/// Sensor readings for limits `l`: mostly fresh and inside the window (so that stimulation
/// happens), with NaN and out-of-window angles, stale and missing samples and conditioning
/// faults mixed in.
fn sensed(l: &SafetyLimits) -> impl Strategy<Value = Sensed> + use<> {
    let angle = prop_oneof![
        20 => l.angle_min_deg..=l.angle_max_deg,
        2 => -60.0f64..200.0,
        1 => Just(f64::NAN),
    ];
    let timeout = l.sensor_timeout_ns;
    let age = prop_oneof![
        20 => Just(0u64),
        8 => 0u64..=timeout,
        1 => timeout..2_000_000_000,
        1 => Just(u64::MAX),
    ];
    (
        angle,
        age,
        prop::bool::weighted(0.01),
        prop::bool::weighted(0.98),
    )
        .prop_map(|(angle_deg, sample_age_ns, sensor_fault, healthy)| Sensed {
            angle_deg,
            sample_age_ns,
            sensor_fault,
            healthy,
        })
}

fn action() -> impl Strategy<Value = Action> {
    prop_oneof![
        40 => Just(Action::None),
        2 => Just(Action::Stop),
        1 => Just(Action::EStop),
        1 => prop::sample::select(FaultFlags::ALL.map(|f| f.0).to_vec()).prop_map(Action::Latch),
    ]
}

fn segment(l: &SafetyLimits) -> impl Strategy<Value = Segment> + use<> {
    (
        request(),
        sensed(l),
        1usize..120,
        prop_oneof![4 => Just(0.0f64), 1 => -0.5f64..0.5],
        action(),
    )
        .prop_map(|(req, sensed, len, drift_deg, action)| Segment {
            req,
            sensed,
            len,
            drift_deg,
            action,
        })
}

fn limits() -> impl Strategy<Value = SafetyLimits> {
    (
        (
            prop_oneof![Just(20.0f32), Just(0.5f32), Just(1e-3f32)],
            20.0f32..500.0,
            1.0f32..130.0,
            prop_oneof![Just(1.0f32), Just(2.0f32), Just(0.5f32)],
            0.5f32..65.0,
            300.0f32..20_000.0,
        ),
        (
            -10.0f64..60.0,
            5.0f64..70.0,
            10_000_000u64..500_000_000,
            0.02f64..3.0,
            prop_oneof![
                Just(100.0f32),
                Just(125.0f32),
                Just(333.0f32),
                Just(500.0f32)
            ],
            prop_oneof![
                Just(0.01f64),
                Just(0.001),
                Just(0.0005),
                Just(0.02),
                Just(1.0 / 333.0)
            ],
            1usize..=MAX_CHANNELS,
        ),
    )
        .prop_map(
            |(
                (pw_min_us, pw_max_us, current_max_ma, current_step_ma, charge_max_uc, slew),
                (angle_min_deg, width_deg, sensor_timeout_ns, max_burst_s, fmax, dt_s, channels),
            )| SafetyLimits {
                pw_max_us: pw_max_us.max(20.0),
                pw_min_us,
                current_max_ma,
                current_step_ma,
                charge_max_uc,
                pw_slew_us_per_s: slew,
                angle_min_deg,
                angle_max_deg: (angle_min_deg + width_deg).min(130.0),
                sensor_timeout_ns,
                max_burst_s,
                deadman_ns: 3 * (dt_s * 1e9).round() as u64,
                frequency_min_hz: 1.0,
                frequency_max_hz: fmax,
                dt_s,
                channels,
            },
        )
}

/// The values of an approved command (an `ApprovedPw` cannot be kept past its tick).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Out {
    pw_us: [f32; MAX_CHANNELS],
    current_ma: [f32; MAX_CHANNELS],
    frequency_hz: f32,
}

impl Out {
    const ZERO: Out = Out {
        pw_us: [0.0; MAX_CHANNELS],
        current_ma: [0.0; MAX_CHANNELS],
        frequency_hz: 0.0,
    };

    fn of(a: &ApprovedPw) -> Self {
        Self {
            pw_us: a.pw_us(),
            current_ma: a.current_ma(),
            frequency_hz: a.frequency_hz(),
        }
    }
    fn pw_us(&self) -> [f32; MAX_CHANNELS] {
        self.pw_us
    }
    fn current_ma(&self) -> [f32; MAX_CHANNELS] {
        self.current_ma
    }
    fn frequency_hz(&self) -> f32 {
        self.frequency_hz
    }
    fn is_zero(&self) -> bool {
        self.pw_us.iter().all(|&p| p == 0.0)
    }
}

/// One tick as the test saw it.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Seen {
    out: Out,
    events: u32,
    faults: u32,
    state: SupervisorState,
}

/// Run `segments` through a fresh supervisor; the actions of a segment apply on its first tick
/// (stops before `apply`, latches after it, i.e. between ticks).
fn run(
    l: &SafetyLimits,
    segments: &[Segment],
) -> (Vec<(Sensed, u32, Seen, Action)>, SafetyCounters) {
    let mut sup = Supervisor::new(*l);
    let mut log = Vec::new();
    let mut tick = 0u64;
    for seg in segments {
        for k in 0..seg.len {
            let mut s = seg.sensed;
            s.angle_deg += seg.drift_deg * k as f64;
            let act = if k == 0 { seg.action } else { Action::None };
            let faults_before = sup.faults().0;
            match act {
                Action::Stop => sup.request_stop(StopKind::Normal),
                Action::EStop => sup.request_stop(StopKind::Emergency),
                Action::None | Action::Latch(_) => {}
            }
            let at = TickTime {
                tick,
                t_ns: tick * period_ns(l),
            };
            let out = Out::of(&sup.apply(&seg.req, &s, at));
            let seen_apply = Seen {
                out,
                events: sup.events().0,
                faults: sup.faults().0,
                state: sup.state(),
            };
            if let Action::Latch(bits) = act {
                sup.latch(bits);
            }
            // Events as recorded: after this tick's latches.
            let seen = Seen {
                events: sup.events().0,
                ..seen_apply
            };
            log.push((s, faults_before, seen, act));
            tick += 1;
        }
    }
    (log, *sup.counters())
}

/// The loop period as the supervisor counts it [ns] (whole nanoseconds).
fn period_ns(l: &SafetyLimits) -> u64 {
    (l.dt_s * 1e9).round() as u64
}

/// Ticks of continuous output `max_burst_s` allows on a regular clock: the burst bound is a
/// time, `n` ticks last `n · period_ns`, and a microsecond of rounding is allowed.
fn max_burst_ticks(l: &SafetyLimits) -> usize {
    let max_ns = (l.max_burst_s * 1e9).round() as u64;
    ((max_ns + 1_000) / period_ns(l)) as usize
}

fn step_us(l: &SafetyLimits) -> f32 {
    (f64::from(l.pw_slew_us_per_s) * l.dt_s) as f32
}

fn ramp_bound_ticks(l: &SafetyLimits) -> usize {
    (f64::from(l.pw_max_us) / f64::from(step_us(l))).ceil() as usize + 1
}

fn check(l: &SafetyLimits, segments: &[Segment]) -> Result<(), TestCaseError> {
    let (log, counters) = run(l, segments);
    let step = step_us(l);
    let charge_nc = f64::from(l.charge_max_uc) * 1e3;
    let max_burst_ticks = max_burst_ticks(l);
    let ramp_bound = ramp_bound_ticks(l);
    let mut prev = Out::ZERO;
    let mut prev_faults = 0u32;
    let mut estopped = false;
    let mut stop_at: Option<usize> = None;
    let mut run_len = 0usize;
    let mut event_ticks = [0u64; 16];

    for (t, (s, faults_before, seen, act)) in log.iter().enumerate() {
        let o = seen.out;
        let (pw, cur) = (o.pw_us(), o.current_ma());
        let on = !o.is_zero();

        // 1. caps
        for i in 0..MAX_CHANNELS {
            prop_assert!(pw[i].is_finite() && pw[i] >= 0.0, "t{t} ch{i} pw {}", pw[i]);
            prop_assert!(
                cur[i].is_finite() && cur[i] >= 0.0,
                "t{t} ch{i} cur {}",
                cur[i]
            );
            prop_assert_eq!(
                pw[i] == 0.0,
                cur[i] == 0.0,
                "t{} ch{}: pw {} cur {}",
                t,
                i,
                pw[i],
                cur[i]
            );
            if i >= l.channels {
                prop_assert_eq!(pw[i], 0.0, "unconfigured slot {} on", i);
                continue;
            }
            prop_assert!(
                pw[i] <= l.pw_max_us,
                "t{t} ch{i} pw {} > cap {}",
                pw[i],
                l.pw_max_us
            );
            prop_assert!(
                pw[i] == 0.0 || pw[i] >= l.pw_min_us,
                "t{t} ch{i} pw {} under min",
                pw[i]
            );
            prop_assert!(
                cur[i] <= l.current_max_ma,
                "t{t} ch{i} cur {} > cap",
                cur[i]
            );
            let steps = cur[i] / l.current_step_ma;
            prop_assert!(
                (steps - steps.round()).abs() < 1e-4,
                "t{t} ch{i} cur {} off-grid",
                cur[i]
            );
            prop_assert!(
                f64::from(pw[i]) * f64::from(cur[i]) <= charge_nc,
                "t{t} ch{i} charge {} nC > {charge_nc}",
                f64::from(pw[i]) * f64::from(cur[i])
            );
        }
        if on {
            prop_assert!(
                o.frequency_hz() >= l.frequency_min_hz && o.frequency_hz() <= l.frequency_max_hz,
                "t{t} frequency {}",
                o.frequency_hz()
            );
        } else {
            prop_assert_eq!(o.frequency_hz(), 0.0);
        }

        // 3. output on only with a fresh, plausible, in-window sensor on this very tick
        let fresh = s.sample_age_ns != u64::MAX && s.sample_age_ns <= l.sensor_timeout_ns;
        let plausible = !s.sensor_fault && s.angle_deg.is_finite();
        let inside = s.angle_deg >= l.angle_min_deg && s.angle_deg <= l.angle_max_deg;
        if on {
            prop_assert!(fresh && plausible && inside, "t{t} on with sensor {s:?}");
        }
        // ... and the bad ones latch
        if s.sample_age_ns != u64::MAX && s.sample_age_ns > l.sensor_timeout_ns {
            prop_assert!(
                seen.faults & FaultFlags::SENSOR_STALE != 0,
                "t{t} stale not latched"
            );
        }
        if s.sensor_fault || (s.sample_age_ns != u64::MAX && !s.angle_deg.is_finite()) {
            prop_assert!(
                seen.faults & FaultFlags::SENSOR_FAULT != 0,
                "t{t} implausible not latched"
            );
        }
        let sensor_good = fresh && plausible;
        if sensor_good && !inside && !prev.is_zero() {
            prop_assert!(
                seen.faults & FaultFlags::ANGLE_LIMIT != 0,
                "t{t} left window while on"
            );
        }

        // 4. faults only grow; any fault ⇒ zero
        prop_assert_eq!(
            *faults_before & prev_faults,
            prev_faults,
            "t{} fault bits cleared",
            t
        );
        prop_assert_eq!(
            seen.faults & faults_before,
            *faults_before,
            "t{} fault bits cleared",
            t
        );
        if seen.faults != 0 {
            prop_assert!(!on, "t{t} output with faults {:#x}", seen.faults);
            prop_assert!(
                matches!(
                    seen.state,
                    SupervisorState::Faulted | SupervisorState::EmergencyStopped
                ),
                "t{t} faulted in state {:?}",
                seen.state
            );
        }
        if seen.faults & !faults_before != 0 {
            prop_assert!(
                seen.events & E::FAULT_LATCHED != 0,
                "t{t} latch without event"
            );
        }

        // 5. emergency stop
        if matches!(act, Action::EStop) {
            estopped = true;
        }
        if estopped {
            prop_assert!(!on, "t{t} output after emergency stop");
            prop_assert!(seen.faults & FaultFlags::EMERGENCY_STOP != 0);
        }

        // 2. slew, with the documented exemptions
        let exempt = !fresh
            || !plausible
            || (sensor_good && !inside)
            || seen.faults != 0
            || seen.events & E::BURST_LIMIT != 0;
        for i in 0..l.channels {
            let (a, b) = (prev.pw_us()[i], pw[i]);
            if b - a > step + SLEW_TOL_US {
                prop_assert!(
                    a == 0.0 && b < l.pw_min_us + step + SLEW_TOL_US,
                    "t{t} ch{i} rise {a} -> {b} (step {step})"
                );
            }
            if a - b > step + SLEW_TOL_US {
                prop_assert!(
                    b == 0.0 && (exempt || a < l.pw_min_us + step + SLEW_TOL_US),
                    "t{t} ch{i} fall {a} -> {b} (step {step}, exempt {exempt})"
                );
            }
            // 7. current never rises within a burst
            if a > 0.0 && b > 0.0 {
                prop_assert!(
                    cur[i] <= prev.current_ma()[i],
                    "t{t} ch{i} current rose in a burst"
                );
            }
        }

        // 6. normal stop
        if matches!(act, Action::Stop) && stop_at.is_none() && seen.faults == 0 {
            stop_at = Some(t);
        }
        if let Some(t0) = stop_at
            && seen.faults == 0
        {
            for (i, (now, before)) in pw.iter().zip(prev.pw_us()).enumerate() {
                prop_assert!(*now <= before, "t{t} ch{i} rose while stopping");
            }
            if t >= t0 + ramp_bound {
                prop_assert!(!on, "t{t} still on {} ticks after the stop", t - t0);
                prop_assert_eq!(seen.state, SupervisorState::Stopped);
            }
            if seen.state == SupervisorState::Stopped {
                prop_assert!(!on);
            }
        }

        // 8. burst runs
        run_len = if on { run_len + 1 } else { 0 };
        if run_len > max_burst_ticks {
            for (i, (now, before)) in pw.iter().zip(prev.pw_us()).enumerate() {
                prop_assert!(
                    *now == 0.0 || *now < before,
                    "t{t} ch{i} not ramping down after {run_len} ticks of burst"
                );
            }
            prop_assert!(
                run_len <= max_burst_ticks + ramp_bound,
                "t{t} burst of {run_len} ticks"
            );
        }

        for (k, (bit, _, _)) in E::ALL.iter().enumerate() {
            if seen.events & bit != 0 {
                event_ticks[k] += 1;
            }
        }
        prev = o;
        prev_faults = seen.faults;
    }

    // 9. counters and determinism
    for (k, (bit, name, _)) in E::ALL.iter().enumerate() {
        prop_assert_eq!(counters.get(*bit), event_ticks[k], "counter {}", name);
    }
    let (again, _) = run(l, segments);
    prop_assert!(
        again.iter().zip(&log).all(|(a, b)| a.2 == b.2),
        "same input, different output"
    );
    Ok(())
}

/// Arbitrary limits with arbitrary sessions for them.
fn arbitrary_case() -> impl Strategy<Value = (SafetyLimits, Vec<Segment>)> {
    limits().prop_flat_map(|l| (Just(l), prop::collection::vec(segment(&l), 1..30)))
}

/// Valid requests on every channel with a good sensor, held for up to 2 s each, optionally
/// ending with a normal stop: long bursts, ramps and stops are reached often. Optionally the
/// session opens with a burst whose request ends right at `max_burst_s` (0..3 ticks after),
/// so that the allowed overrun by the final ramp-down is exercised too.
fn healthy_case() -> impl Strategy<Value = (SafetyLimits, Vec<Segment>)> {
    (
        limits(),
        prop::collection::vec((0.0f32..600.0, 0.0f32..150.0, 1usize..200), 1..25),
        any::<bool>(),
        prop::option::of(0usize..3),
    )
        .prop_map(|(l, reqs, with_stop, burst_edge)| {
            let sensed = Sensed::fresh((l.angle_min_deg + l.angle_max_deg) / 2.0);
            let seg = |pw: f32, cur: f32, len: usize| {
                let mut req = PwRequest::zero();
                for i in 0..MAX_CHANNELS {
                    req.pw_us[i] = pw * (1.0 - 0.2 * i as f32);
                    req.current_ma[i] = cur;
                }
                req.frequency_hz = 20.0;
                Segment {
                    req,
                    sensed,
                    len,
                    drift_deg: 0.0,
                    action: Action::None,
                }
            };
            let mut segments = Vec::new();
            if let Some(extra) = burst_edge {
                let max_burst_ticks = max_burst_ticks(&l);
                segments.push(seg(l.pw_max_us, 10.0, max_burst_ticks + extra));
                segments.push(seg(0.0, 0.0, ramp_bound_ticks(&l) + 5));
            }
            segments.extend(reqs.into_iter().map(|(pw, cur, len)| seg(pw, cur, len)));
            if with_stop && let Some(last) = segments.last() {
                let mut tail = last.clone();
                tail.action = Action::Stop;
                tail.len = ramp_bound_ticks(&l) + 2;
                segments.push(tail);
            }
            (l, segments)
        })
}

proptest! {
    // Failures print the minimal input; nothing is persisted (a tests/ binary has no
    // lib.rs beside it for proptest's default regression file).
    #![proptest_config(ProptestConfig {
        cases: 512,
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    #[test]
    fn supervisor_invariants_hold_for_arbitrary_inputs((l, segments) in arbitrary_case()) {
        check(&l, &segments)?;
    }

    #[test]
    fn supervisor_invariants_hold_in_long_healthy_sessions((l, segments) in healthy_case()) {
        check(&l, &segments)?;
    }
}

fn fault_label(name: &str) -> &'static str {
    match name {
        "angle_limit" => "fault angle_limit",
        "sensor_stale" => "fault sensor_stale",
        "sensor_fault" => "fault sensor_fault",
        "emergency_stop" => "fault emergency_stop",
        "burst_too_long" => "fault burst_too_long",
        _ => "fault external latch",
    }
}

/// The properties above would hold vacuously if the generated sessions never stimulated or
/// never reached the interesting transitions. Sample the same strategies with a fixed seed
/// and require that each situation occurs (512 cases: with 256, which rare external latch the
/// seed happens to draw depends on how many fault bits exist).
#[test]
fn generated_sessions_reach_every_situation_the_properties_talk_about() {
    use proptest::strategy::ValueTree;
    use proptest::test_runner::TestRunner;

    let mut runner = TestRunner::deterministic();
    let arbitrary = arbitrary_case();
    let healthy = healthy_case();
    let mut seen = std::collections::BTreeMap::<&str, u64>::new();
    for k in 0..512 {
        let (l, segments) = if k % 2 == 0 {
            arbitrary.new_tree(&mut runner).map(|t| t.current())
        } else {
            healthy.new_tree(&mut runner).map(|t| t.current())
        }
        .expect("strategy samples");
        let (log, _) = run(&l, &segments);
        let mut prev = Out::ZERO;
        let mut run_len = 0usize;
        let mut on_faults = 0u32;
        let max_burst_ticks = max_burst_ticks(&l);
        for (_, _, s, _) in &log {
            let on = !s.out.is_zero();
            run_len = if on { run_len + 1 } else { 0 };
            let mut bump = |k| *seen.entry(k).or_default() += 1;
            if on {
                bump("output on");
            }
            if !prev.is_zero() && !on {
                if s.faults != 0 {
                    bump("on -> zero by a fault");
                } else {
                    bump("on -> zero by a ramp");
                }
            }
            if run_len > max_burst_ticks {
                bump("burst beyond max_burst_s");
            }
            for (bit, name, _) in E::ALL {
                if s.events & bit != 0 {
                    bump(name);
                }
            }
            // Faults that latched while stimulation was on.
            for (bit, name, _) in FaultFlags::ALL {
                if s.faults & bit != 0 && !prev.is_zero() && on_faults & bit == 0 {
                    bump(fault_label(name));
                }
            }
            on_faults |= s.faults;
            if s.state == SupervisorState::Stopped {
                bump("stopped");
            }
            prev = s.out;
        }
    }
    for situation in [
        "output on",
        "on -> zero by a fault",
        "on -> zero by a ramp",
        "pw_clamped",
        "current_clamped",
        "charge_clamped",
        "slew_limited",
        "below_device_min",
        "invalid_request",
        "change_held",
        "burst_limit",
        "stopped",
        "burst beyond max_burst_s",
        "fault angle_limit",
        "fault sensor_stale",
        "fault sensor_fault",
        "fault emergency_stop",
        "fault burst_too_long",
        "fault external latch",
        "fault_inhibit",
    ] {
        assert!(
            seen.get(situation).copied().unwrap_or(0) > 0,
            "never reached: {situation}; seen {seen:?}"
        );
    }
    eprintln!("situations reached in 256 sampled sessions (ticks): {seen:?}");
}
