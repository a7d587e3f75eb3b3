//! `fesd replay --mode verify`: recordings of `simulate` and of `run`'s code path, replayed
//! through the same drive loop from their recorded inputs, reproduce every recorded output bit
//! for bit, for every controller kind and with every simulated disturbance; a changed
//! configuration is reported at the first tick it changes.

use std::path::{Path, PathBuf};
use std::process::Command;

use fesd::config::Config;
use fesd::replay::{RecordingEnd, VerifyOutcome, verify};
use fesd::rt::TickRecord;
use fesd::session::{
    RecordTarget, RecordedAs, RunClock, RunOptions, SessionPlan, open_recorder, simulate,
};
use fesd::telemetry::{RecordSink, RecordWriteError, SessionEventKind, SessionSummary, VecSink};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

fn config(file: &str, overrides: &[&str]) -> Config {
    let o: Vec<String> = overrides.iter().map(|s| (*s).to_string()).collect();
    Config::load(&Path::new(ROOT).join(file), &o).expect("config loads")
}

/// Writes to the recorder and keeps every record in memory.
struct Tee<'a> {
    mem: VecSink,
    rec: &'a mut dyn RecordSink,
}

impl RecordSink for Tee<'_> {
    fn write(&mut self, r: &TickRecord) -> Result<(), RecordWriteError> {
        self.mem.write(r)?;
        self.rec.write(r)
    }
    fn session_event(
        &mut self,
        t_ns: u64,
        kind: SessionEventKind,
        msg: &str,
    ) -> Result<(), RecordWriteError> {
        self.rec.session_event(t_ns, kind, msg)
    }
    fn finish(&mut self, s: &SessionSummary) -> Result<(), RecordWriteError> {
        self.rec.finish(s)
    }
}

/// `fesd simulate` of `cfg` for `duration_s`, in-process, recorded at `path`; the records.
fn record(cfg: &Config, duration_s: f64, path: &Path) -> Vec<TickRecord> {
    let mut plan = SessionPlan::new(cfg).expect("plan");
    plan.set_duration_s(duration_s).expect("duration");
    let target = RecordTarget {
        path: path.to_path_buf(),
        overwrite: true,
    };
    let how = RecordedAs {
        mode: "simulate",
        clock: "virtual",
        devices: ("sim", "sim"),
        sample_rate_hz: plan.devices.sim.sample_rate_hz,
        start_unix_ns: 1_700_000_000_000_000_000,
    };
    let mut rec = open_recorder(&plan, &target, &how).expect("recorder");
    let mut tee = Tee {
        mem: VecSink::default(),
        rec: &mut rec,
    };
    let out = simulate(&plan, &mut tee).expect("simulation runs");
    tee.finish(&out.summary).expect("recording closes");
    tee.mem.records
}

fn replayed(path: &Path, overrides: &[&str]) -> VerifyOutcome {
    let o: Vec<String> = overrides.iter().map(|s| (*s).to_string()).collect();
    verify(path, &o).expect("replay runs")
}

/// Record `cfg`, replay it unchanged, and demand identity over every recorded tick.
fn assert_bit_exact(name: &str, cfg: &Config, duration_s: f64) -> Vec<TickRecord> {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join(format!("{name}.mcap"));
    let records = record(cfg, duration_s, &path);
    let out = replayed(&path, &[]);
    assert_eq!(out.divergence, None, "{name}: replay diverged");
    assert_eq!(out.read_error, None, "{name}");
    assert_eq!(out.end, RecordingEnd::Complete, "{name}");
    assert_eq!(
        out.ticks,
        records.len() as u64,
        "{name}: every tick compared"
    );
    records
}

fn stimulated(records: &[TickRecord]) -> usize {
    records.iter().filter(|r| r.pw_us[0] > 0.0).count()
}

#[test]
fn a_recording_rebuilds_the_steps_inputs_and_gets_the_recorded_outputs_bit_for_bit() {
    // Issue 7's criterion: the demo session (c2c, fatigue, sensor noise) from its recording.
    let records = assert_bit_exact("demo", &config("config/subject.toml", &[]), 30.0);
    assert!(stimulated(&records) > 100, "the session stimulated");
    assert!(
        records.iter().any(|r| r.cycle.is_some()),
        "cycles completed"
    );
}

#[test]
fn verify_is_bit_exact_for_c2c_with_fatigue_and_spasticity() {
    let cfg = config("config/examples/c2c-65-fatigue-spasticity.toml", &[]);
    assert!(cfg.leg.spasticity.is_on() && cfg.leg.fatigue.is_on());
    let records = assert_bit_exact("c2c-spastic", &cfg, 40.0);
    assert!(records.iter().filter(|r| r.cycle.is_some()).count() >= 5);
}

#[test]
fn verify_is_bit_exact_for_the_trajectory_controller() {
    for file in [
        "config/examples/trajectory-plain.toml",
        "config/examples/trajectory-energy.toml",
    ] {
        let records = assert_bit_exact("trajectory", &config(file, &[]), 20.0);
        assert!(stimulated(&records) > 100, "{file}");
    }
}

#[test]
fn verify_is_bit_exact_for_constant_stim_test_and_pendulum_test() {
    for kind in ["constant", "stim-test", "pendulum-test"] {
        let set = format!("controller.kind=\"{kind}\"");
        let cfg = config("config/subject.toml", &[&set]);
        assert_bit_exact(kind, &cfg, 15.0);
    }
}

#[test]
fn verify_is_bit_exact_with_sensor_noise_and_dropouts() {
    let cfg = config(
        "config/subject.toml",
        &["leg.noise_deg=1.0", "leg.sensor.dropout_prob=0.2"],
    );
    let records = assert_bit_exact("dropouts", &cfg, 30.0);
    assert!(
        records.iter().any(|r| r.samples.is_empty()),
        "some ticks lost their sample"
    );
}

#[test]
fn verify_is_bit_exact_through_a_stuck_sensor_fault() {
    let cfg = config("config/subject.toml", &["leg.sensor.stuck_after_s=8.0"]);
    let records = assert_bit_exact("stuck", &cfg, 30.0);
    let last = records.last().expect("records");
    assert_ne!(last.fault_flags, 0, "the stuck sensor latched a fault");
    assert!(
        last.t_ns < 29_000_000_000,
        "the fault ended the session early"
    );
}

#[test]
fn verify_is_bit_exact_at_1000_hz() {
    let cfg = config("config/subject.toml", &["loop.rate_hz=1000"]);
    assert_bit_exact("khz", &cfg, 10.0);
}

#[test]
fn verify_is_bit_exact_on_a_recording_from_the_run_path() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("run.mcap");
    let cfg = config(
        "config/subject.toml",
        &[
            "telemetry.live=false",
            "rt.required=false",
            "rt.dma_latency=false",
            "telemetry.queue_len=65536",
        ],
    );
    let mut plan = SessionPlan::new(&cfg).expect("plan");
    plan.set_duration_s(20.0).expect("duration");
    let report = fesd::session::run(
        &plan,
        &RunOptions {
            record: Some(RecordTarget {
                path: path.clone(),
                overwrite: true,
            }),
            clock: RunClock::Virtual,
        },
    )
    .expect("session runs");
    assert_eq!(report.record_error, None);
    assert_eq!(report.summary.ticks, 2001);
    let out = replayed(&path, &[]);
    assert_eq!(out.divergence, None);
    assert_eq!(out.read_error, None, "no records dropped");
    assert_eq!(out.ticks, report.summary.ticks);
    assert_eq!(out.session.mode, "run");
}

/// The first tick whose controller output differs between two runs of the same session.
fn first_output_difference(a: &[TickRecord], b: &[TickRecord]) -> Option<u64> {
    a.iter().zip(b).find_map(|(x, y)| {
        let same = x.pw_cmd_us.map(f32::to_bits) == y.pw_cmd_us.map(f32::to_bits)
            && x.controller_flags == y.controller_flags
            && x.controller_phase == y.controller_phase
            && x.reference_deg.to_bits() == y.reference_deg.to_bits()
            && x.cycle.map(|c| c.next_burst_s.to_bits())
                == y.cycle.map(|c| c.next_burst_s.to_bits());
        (!same).then_some(x.tick)
    })
}

#[test]
fn a_changed_gain_is_reported_as_a_divergence_at_the_first_tick_it_changes() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("gain.mcap");
    let base = config("config/subject.toml", &[]);
    let changed = config("config/subject.toml", &["controller.c2c.k_e_per_deg=0.03"]);
    let a = record(&base, 30.0, &path);
    let b = record(&changed, 30.0, &dir.path().join("other.mcap"));
    let expected = first_output_difference(&a, &b).expect("the gain changes the session");
    let out = replayed(&path, &["controller.c2c.k_e_per_deg=0.03"]);
    let d = out.divergence.expect("the replay diverges");
    assert_eq!(d.tick, expected, "diverged on {d:?}");
    assert_eq!(
        out.ticks,
        expected + 1,
        "the replay stops at the divergence"
    );
    // The same file replayed unchanged is identical.
    assert_eq!(replayed(&path, &[]).divergence, None);
}

#[test]
fn the_command_prints_identical_or_the_first_divergence_with_the_exit_code() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("cli.mcap");
    record(&config("config/subject.toml", &[]), 20.0, &path);
    let summary = dir.path().join("s.json");
    let ok = Command::new(env!("CARGO_BIN_EXE_fesd"))
        .arg("replay")
        .arg(&path)
        .arg("--summary-json")
        .arg(&summary)
        .output()
        .expect("fesd runs");
    let stdout = String::from_utf8_lossy(&ok.stdout);
    assert_eq!(ok.status.code(), Some(0), "{stdout}");
    assert_eq!(stdout.lines().last(), Some("identical: 2001 ticks"));
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&summary).expect("summary")).expect("json");
    assert_eq!(json["mode"], "verify");
    assert_eq!(json["ticks"], 2001);
    assert_eq!(json["identical"], true);
    assert_eq!(json["truncated"], false);
    assert!(json["first_divergence"].is_null());
    assert!(json["speed_x"].as_f64().is_some_and(|x| x > 1.0));

    let bad = Command::new(env!("CARGO_BIN_EXE_fesd"))
        .arg("replay")
        .arg(&path)
        .args(["--set", "controller.burst_pw_us=150"])
        .output()
        .expect("fesd runs");
    let stdout = String::from_utf8_lossy(&bad.stdout);
    assert_eq!(bad.status.code(), Some(1), "{stdout}");
    let last = stdout.lines().last().unwrap_or_default();
    assert!(
        last.starts_with("diverged at tick ")
            && last.contains(" recorded ")
            && last.contains(", replayed "),
        "{last}"
    );
}

#[test]
fn the_recorded_rule_base_is_used_not_the_file_on_disk() {
    let dir = tempfile::tempdir().expect("tempdir");
    let fis = dir.path().join("rules.fis");
    std::fs::copy(Path::new(ROOT).join("config/fis/c2c-default.fis"), &fis).expect("copy");
    let set = format!("controller.fis=\"{}\"", fis.display());
    let path: PathBuf = dir.path().join("fis.mcap");
    record(&config("config/subject.toml", &[&set]), 20.0, &path);
    // The file changes after the session (here: it is gone); the replay runs what ran.
    std::fs::remove_file(&fis).expect("remove");
    let out = replayed(&path, &[]);
    assert_eq!(out.divergence, None);
    assert_eq!(out.ticks, 2001);
}
