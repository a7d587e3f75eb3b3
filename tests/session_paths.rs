//! `fesd simulate` and `fesd run` go through the same `drive`: the same session on the
//! simulated leg, simulated in-process and run through `run`'s own code path (rt thread,
//! recorder thread, live bridge, signals, heartbeat) on a virtual clock, records the same
//! `/fesd/state`, `/fesd/cycle` and `/fesd/sensor/raw` messages, byte for byte.

use std::path::{Path, PathBuf};

use fesd::config::Config;
use fesd::replay::Recording;
use fesd::session::{
    self, RecordTarget, RecordedAs, RunClock, RunOptions, SessionPlan, open_recorder,
};
use fesd::telemetry::{CdrMessage, RecordSink};

fn repo(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(path)
}

/// An instance name no other test (or test run) uses.
fn unique_instance(test: &str) -> String {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.subsec_nanos());
    format!("p{}-{nanos}-{test}", std::process::id())
}

fn plan_of(config: &str, extra: &[String], duration_s: f64) -> SessionPlan {
    let mut overrides = vec!["rt.required=false".to_string()];
    overrides.extend_from_slice(extra);
    let cfg = Config::load(&repo(config), &overrides).expect("configuration loads");
    let mut plan = SessionPlan::new(&cfg).expect("plan");
    plan.set_duration_s(duration_s).expect("duration");
    plan
}

/// `fesd simulate`'s path, recorded to `path`.
fn simulated(plan: &SessionPlan, path: &Path) {
    let target = RecordTarget {
        path: path.to_path_buf(),
        overwrite: true,
    };
    let how = RecordedAs {
        mode: "simulate",
        clock: "virtual",
        devices: ("sim", "sim"),
        sample_rate_hz: plan.devices.sim.sample_rate_hz,
        start_unix_ns: 0,
    };
    let mut rec = open_recorder(plan, &target, &how).expect("recorder opens");
    let out = session::simulate(plan, &mut rec).expect("simulation runs");
    assert!(out.record_error.is_none(), "{:?}", out.record_error);
    rec.finish(&out.summary).expect("recording closes");
}

/// `fesd run`'s path on a virtual clock, recorded to `path`.
fn ran(plan: &SessionPlan, path: &Path) {
    let opts = RunOptions {
        record: Some(RecordTarget {
            path: path.to_path_buf(),
            overwrite: true,
        }),
        clock: RunClock::Virtual,
    };
    let report = session::run(plan, &opts).expect("session starts");
    assert!(report.end.is_some(), "the rt thread ended: {report:?}");
    assert!(report.record_error.is_none(), "{:?}", report.record_error);
    assert!(
        report.thread_failure.is_none(),
        "{:?}",
        report.thread_failure
    );
}

/// Every message of `topic` in the recording, encoded again: CDR bytes compare NaN fields
/// (a c2c session has no reference during rest) and signed zeros exactly.
fn encoded<M: CdrMessage>(
    msgs: impl Iterator<Item = Result<M, fesd::replay::RecordingReadError>>,
) -> Vec<Vec<u8>> {
    msgs.map(|m| {
        let mut buf = Vec::new();
        m.expect("message decodes").encode_into(&mut buf);
        buf
    })
    .collect()
}

fn assert_same_records(config: &str, extra: &[&str], duration_s: f64) {
    let dir = tempfile::tempdir().expect("temporary directory");
    let name = Path::new(config)
        .file_stem()
        .expect("a file name")
        .to_string_lossy();
    let mut overrides: Vec<String> = extra.iter().map(|s| (*s).to_string()).collect();
    overrides.push(format!("telemetry.instance={}", unique_instance(&name)));
    let plan = plan_of(config, &overrides, duration_s);
    let (sim_path, run_path) = (dir.path().join("sim.mcap"), dir.path().join("run.mcap"));
    simulated(&plan, &sim_path);
    ran(&plan, &run_path);
    let sim = Recording::open(&sim_path).expect("simulate's recording opens");
    let run = Recording::open(&run_path).expect("run's recording opens");
    let (sim_states, run_states) = (encoded(sim.states()), encoded(run.states()));
    let ticks = (duration_s * f64::from(plan.rate_hz)).round() as usize;
    // The session runs for its duration, then ramps down.
    assert!(sim_states.len() >= ticks, "simulate recorded every tick");
    assert_eq!(run_states.len(), sim_states.len(), "same number of ticks");
    if let Some(i) = (0..sim_states.len()).find(|&i| sim_states[i] != run_states[i]) {
        let s = sim.collect_states().expect("states decode");
        let r = run.collect_states().expect("states decode");
        panic!(
            "first different /fesd/state at tick {i}:\nsimulate {:?}\nrun      {:?}",
            s[i], r[i]
        );
    }
    let cycles = |r: &Recording| encoded(r.cycles().iter().cloned().map(Ok));
    assert_eq!(cycles(&sim), cycles(&run), "/fesd/cycle");
    assert!(!sim.cycles().is_empty() || config.contains("trajectory"));
    assert_eq!(
        encoded(sim.samples()),
        encoded(run.samples()),
        "/fesd/sensor/raw"
    );
}

#[test]
fn c2c_with_fatigue_and_spasticity_records_the_same_states_through_run_and_simulate() {
    assert_same_records("config/examples/c2c-65-fatigue-spasticity.toml", &[], 20.0);
}

#[test]
fn trajectory_with_sensor_noise_records_the_same_states_through_run_and_simulate() {
    assert_same_records(
        "config/examples/trajectory-energy.toml",
        &["leg.noise_deg=0.3", "leg.sensor.dropout_prob=0.01"],
        10.0,
    );
}
