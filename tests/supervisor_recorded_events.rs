//! Every supervisor limit leaves its event in the recording (`/fesd/event` of the MCAP file,
//! read back through `replay::Recording`), as the issue asks: "a test per limit shows the
//! recorded event".
//!
//! Sessions run through `fesd simulate` on the simulated leg with configurations that trigger
//! each limit. The pulse-width cap cannot be reached through a validated configuration (a
//! request above `safety.pw_max_us` is a configuration error), so it is driven by a deliberately
//! broken controller through the same pipeline and recorder. The current cap has no run-time
//! path at all: the current comes from `[stimulator]`, which config validates against
//! `safety.current_max_ma` (tested in the config tests and the supervisor's unit tests).

use std::path::Path;
use std::process::Command;

use fesd::config::Config;
use fesd::control::{ControlInput, Controller, KneeState, PwRequest};
use fesd::devices::sim;
use fesd::replay::Recording;
use fesd::rt::{OperatorCmd, TickRecord};
use fesd::rt::{Pipeline, StepInput};
use fesd::safety::TickTime;
use fesd::telemetry::{McapRecorder, RecordSink, RecorderOptions, SessionInfo};

/// The leg hangs at 90° and is weak, so that stimulation never leaves the angle window unless a
/// test wants it to; no sensor noise.
const BASE: &str = "[subject]\nid = \"S01\"\n[session]\nrecord = \"\"\n[rt]\nrequired = false\n\
[leg]\nnoise_deg = 0.0\ninitial_angle_deg = 90.0\nfmax_scale = 0.2\n";

/// Run `fesd simulate` with `sets` for `duration_s` and return the recorded event kinds and the
/// exit code.
fn simulate_events(sets: &[&str], duration_s: f64) -> (Vec<String>, Option<i32>) {
    let dir = tempfile::tempdir().expect("tmp");
    let cfg = dir.path().join("s.toml");
    std::fs::write(&cfg, BASE).expect("cfg");
    let out = dir.path().join("s.mcap");
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_fesd"));
    cmd.args(["simulate", "--quiet", "--duration"])
        .arg(duration_s.to_string())
        .arg("--config")
        .arg(&cfg)
        .arg("--out")
        .arg(&out);
    for s in sets {
        cmd.arg("--set").arg(s);
    }
    let res = cmd.output().expect("run fesd");
    let rec = Recording::open(&out).expect("recording");
    (
        rec.events().iter().map(|e| e.kind.clone()).collect(),
        res.status.code(),
    )
}

fn has(kinds: &[String], kind: &str) -> bool {
    kinds.iter().any(|k| k == kind)
}

#[test]
fn charge_cap_is_recorded() {
    let (k, code) = simulate_events(
        &[
            "controller.kind=constant",
            "controller.pw_us=250",
            "safety.charge_max_uc=8",
        ],
        1.0,
    );
    assert!(has(&k, "safety.charge_clamped"), "{k:?}");
    assert_eq!(code, Some(0));
}

#[test]
fn slew_limit_and_ramp_down_before_the_normal_stop_are_recorded() {
    let (k, code) = simulate_events(&["controller.kind=constant", "controller.pw_us=250"], 1.0);
    assert!(has(&k, "safety.slew_limited"), "{k:?}");
    assert!(
        has(&k, "safety.stop_requested") && has(&k, "safety.stopped"),
        "{k:?}"
    );
    let stop = k
        .iter()
        .position(|x| x == "safety.stop_requested")
        .expect("stop");
    let stopped = k
        .iter()
        .position(|x| x == "safety.stopped")
        .expect("stopped");
    assert!(
        stop < stopped,
        "ramp-down starts before the stop completes: {k:?}"
    );
    assert_eq!(code, Some(0));
}

#[test]
fn max_burst_is_recorded_as_a_fault() {
    let (k, code) = simulate_events(
        &[
            "controller.kind=constant",
            "controller.pw_us=200",
            "safety.max_burst_s=1.0",
        ],
        3.0,
    );
    // The cut happens on the tick the fault latches; the fault event names it.
    assert!(has(&k, "fault.burst_too_long"), "{k:?}");
    assert_eq!(
        code,
        Some(1),
        "a latched fault ends the session with exit 1"
    );
}

#[test]
fn angle_window_is_recorded_as_a_fault() {
    // A strong leg extends past angle_min_deg = 40 while stimulated.
    let (k, code) = simulate_events(
        &[
            "controller.kind=constant",
            "controller.pw_us=300",
            "leg.fmax_scale=1.0",
            "safety.angle_min_deg=40",
        ],
        3.0,
    );
    assert!(has(&k, "safety.angle_inhibit"), "{k:?}");
    assert!(has(&k, "fault.angle_limit"), "{k:?}");
    assert_eq!(code, Some(1));
}

#[test]
fn stale_sensor_is_recorded_as_a_fault() {
    let (k, code) = simulate_events(
        &[
            "controller.kind=constant",
            "controller.pw_us=150",
            "leg.sensor.dropout_prob=0.6",
        ],
        5.0,
    );
    // Three lost samples in a row trip the deadman (devices.md §5.2) before the 50 ms
    // staleness timeout does; either way the session stops on a recorded sensor fault.
    assert!(
        has(&k, "fault.sensor_stale") || has(&k, "fault.deadman"),
        "{k:?}"
    );
    assert!(has(&k, "safety.sensor_inhibit"), "{k:?}");
    assert_eq!(code, Some(1));
}

#[test]
fn implausible_sensor_is_recorded_as_a_fault() {
    // A bias of +50 deg puts the hanging leg (90 deg) at 140 deg: outside -10..130.
    let (k, code) = simulate_events(
        &[
            "controller.kind=constant",
            "controller.pw_us=150",
            "leg.sensor.bias_deg=50",
        ],
        1.0,
    );
    assert!(has(&k, "fault.sensor_fault"), "{k:?}");
    assert_eq!(code, Some(1));
}

/// Requests far above every cap, every tick.
struct Greedy;
impl Controller for Greedy {
    fn reset(&mut self, _init: &KneeState) {}
    fn update(&mut self, _x: &ControlInput, out: &mut PwRequest) {
        *out = PwRequest::zero();
        out.pw_us[0] = 10_000.0;
    }
    fn name(&self) -> &'static str {
        "greedy"
    }
}

/// The pipeline with `controller`, recorded by the real recorder, for `ticks` ticks, with an
/// optional operator command at a tick.
fn pipeline_events(
    cfg: &Config,
    controller: Box<dyn Controller>,
    ticks: u64,
    cmd_at: Option<(u64, OperatorCmd)>,
) -> Vec<String> {
    let dir = tempfile::tempdir().expect("tmp");
    let path = dir.path().join("p.mcap");
    let opts = RecorderOptions::from_config(&cfg.telemetry, true).expect("options");
    let plan = fesd::session::SessionPlan::new(cfg).expect("plan");
    let info = SessionInfo {
        provenance: &plan.provenance,
        start_unix_ns: 0,
        mode: "simulate",
        goniometer_kind: "sim",
        stimulator_kind: "sim",
        clock: "virtual",
        sample_rate_hz: f64::from(plan.rate_hz),
    };
    let mut recorder = McapRecorder::create(&path, &info, &opts).expect("recorder");
    let (gonio, stim) = sim::pair(&plan.devices.sim).expect("leg");
    let mut pipe = Pipeline::new(&plan.pipeline, gonio, stim, controller);
    let mut rec = TickRecord::default();
    let mut summary = fesd::telemetry::SessionSummary::new(cfg.loop_.period_s());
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
        summary.observe(&rec);
        recorder.write(&rec).expect("write");
        if pipe.finished() {
            break;
        }
    }
    recorder.finish(&summary).expect("finish");
    let rec = Recording::open(&path).expect("open");
    rec.events().iter().map(|e| e.kind.clone()).collect()
}

#[test]
fn pulse_width_cap_is_recorded() {
    let cfg = Config::from_text(
        BASE,
        "t.toml",
        Path::new("."),
        &["safety.max_burst_s=5".to_string()],
    )
    .expect("cfg");
    let k = pipeline_events(&cfg, Box::new(Greedy), 150, None);
    assert!(has(&k, "safety.pw_clamped"), "{k:?}");
}

#[test]
fn emergency_stop_is_recorded() {
    let cfg = Config::from_text(
        BASE,
        "t.toml",
        Path::new("."),
        &["safety.max_burst_s=5".to_string()],
    )
    .expect("cfg");
    let k = pipeline_events(
        &cfg,
        Box::new(Greedy),
        150,
        Some((50, OperatorCmd::EmergencyStop)),
    );
    assert!(has(&k, "operator.emergency_stop"), "{k:?}");
    assert!(has(&k, "safety.emergency_stop"), "{k:?}");
    assert!(has(&k, "fault.emergency_stop"), "{k:?}");
}

#[test]
fn a_stuck_sensor_is_recorded_as_a_fault() {
    // The goniometer freezes after 1 s: its repeated samples are stale (rejected), so the
    // deadman (3 ticks without a valid sample) latches before the 50 ms staleness timeout and
    // the session ends on the fault.
    let (k, code) = simulate_events(
        &[
            "controller.kind=constant",
            "controller.pw_us=150",
            "leg.sensor.stuck_after_s=1.0",
        ],
        5.0,
    );
    assert!(
        has(&k, "fault.sensor_stale") || has(&k, "fault.deadman"),
        "{k:?}"
    );
    assert!(
        has(&k, "counter.samples_stale"),
        "the stale samples are counted: {k:?}"
    );
    assert_eq!(code, Some(1));
}
