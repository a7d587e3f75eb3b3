//! Recordings written by the recorder and `fesd simulate` read back through
//! `fesd::replay::Recording`: every tick, sample, cycle and event comes back as written; paths,
//! overwrite rules and errors of `fesd simulate`; files cut short open up to their last
//! complete chunk.

use std::path::{Path, PathBuf};
use std::process::Command;

use fesd::config::{Config, DEMO_TOML};
use fesd::replay::{Recording, RecordingEnd, RecordingOpenError};
use fesd::rt::TickRecord;
use fesd::telemetry::{
    CdrMessage, CycleMsg, McapRecorder, RecordSink, RecordWriteError, RecorderOptions,
    SensorRawMsg, SessionEventKind, SessionInfo, SessionSummary, StateMsg, VecSink,
};

const CONFIG: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/config/subject.toml");

fn fesd() -> Command {
    Command::new(env!("CARGO_BIN_EXE_fesd"))
}

fn demo(overrides: &[&str]) -> Config {
    let o: Vec<String> = overrides.iter().map(|s| (*s).to_string()).collect();
    Config::from_text(DEMO_TOML, "subject.toml", Path::new("config"), &o).expect("demo config")
}

/// Writes to the recorder and keeps a copy of everything in memory.
struct Tee<'a> {
    mem: VecSink,
    rec: &'a mut McapRecorder,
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

const START_NS: u64 = 1_700_000_000_123_456_789;

/// Simulate `cfg` for `duration_s` into `path`; returns the records written.
fn record(cfg: &Config, duration_s: f64, path: &Path) -> (Vec<TickRecord>, SessionSummary) {
    let plan = fesd::session::SessionPlan::new(cfg).expect("plan");
    let info = SessionInfo {
        provenance: &plan.provenance,
        start_unix_ns: START_NS,
        mode: "simulate",
        goniometer_kind: "sim",
        stimulator_kind: "sim",
        clock: "virtual",
        sample_rate_hz: f64::from(plan.rate_hz),
    };
    let opts = RecorderOptions::from_config(&cfg.telemetry, true).expect("options");
    let mut rec = McapRecorder::create(path, &info, &opts).expect("recording opens");
    let mut tee = Tee {
        mem: VecSink::default(),
        rec: &mut rec,
    };
    let mut plan = plan;
    plan.set_duration_s(duration_s).expect("duration");
    let out = fesd::session::simulate(&plan, &mut tee).expect("simulation runs");
    let last_t_ns = tee.mem.records.last().map_or(0, |r| r.t_ns);
    tee.session_event(last_t_ns, SessionEventKind::Stop, "test over")
        .expect("event");
    tee.finish(&out.summary).expect("recording closes");
    (tee.mem.records, out.summary)
}

fn encoded<T: CdrMessage>(m: &T) -> Vec<u8> {
    let mut b = Vec::new();
    m.encode_into(&mut b);
    b
}

#[test]
fn replayed_recording_equals_the_records_written() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("s.mcap");
    let cfg = demo(&["controller.kind=stim-test", "telemetry.chunk_kb=8"]);
    let (records, summary) = record(&cfg, 20.0, &path);

    let r = Recording::open(&path).expect("recording opens");
    assert!(r.is_complete(), "{}", r.end());
    let s = r.session();
    assert_eq!(s.subject_id, "demo");
    assert_eq!(s.loop_rate_hz, 100);
    assert_eq!(s.start_unix_ns, START_NS);
    assert_eq!(s.config_toml, DEMO_TOML);
    assert_eq!(
        s.overrides,
        ["controller.kind=stim-test", "telemetry.chunk_kb=8"]
    );
    assert_eq!(s.controller_kind, "stim-test");
    let again = r
        .effective_config(Path::new("config"), &[])
        .expect("the effective configuration reloads");
    assert_eq!(again.controller.kind, cfg.controller.kind);
    assert_eq!(again.telemetry.chunk_kb, 8);

    let states = r.collect_states().expect("every state decodes");
    assert_eq!(states.len(), records.len());
    for (got, want) in states.iter().zip(&records) {
        assert_eq!(
            encoded(got),
            encoded(&StateMsg::from_record(want)),
            "tick {}",
            want.tick
        );
    }
    assert!(
        states.iter().any(|st| st.pw_us[0] > 0.0),
        "stim-test stimulates"
    );

    let samples: Vec<SensorRawMsg> = r
        .samples()
        .collect::<Result<_, _>>()
        .expect("samples decode");
    let want: Vec<SensorRawMsg> = records
        .iter()
        .flat_map(|rec| {
            rec.samples
                .as_slice()
                .iter()
                .map(|smp| SensorRawMsg::from_sample(rec.tick, smp))
        })
        .collect();
    assert_eq!(samples, want);

    let cycles: Vec<CycleMsg> = records
        .iter()
        .filter_map(|rec| {
            rec.cycle
                .map(|c| CycleMsg::from_record(rec.tick, rec.t_ns, &c))
        })
        .collect();
    assert!(!cycles.is_empty());
    assert_eq!(
        r.cycles().iter().map(encoded).collect::<Vec<_>>(),
        cycles.iter().map(encoded).collect::<Vec<_>>()
    );

    let kinds: Vec<&str> = r.events().iter().map(|e| e.kind.as_str()).collect();
    assert_eq!(kinds.first(), Some(&"session.start"));
    assert_eq!(kinds.last(), Some(&"session.end"));
    assert!(kinds.contains(&"session.stop"), "{kinds:?}");
    assert!(kinds.iter().any(|k| k.starts_with("safety.")), "{kinds:?}");
    let t: Vec<u64> = r.events().iter().map(|e| e.t_ns).collect();
    assert!(t.windows(2).all(|w| w[0] <= w[1]), "{t:?}");

    let sum = r.summary().expect("summary written");
    assert_eq!(sum["ticks"], summary.ticks.to_string());
    assert_eq!(sum["messages./fesd/state"], records.len().to_string());
    assert_eq!(r.message_count("/fesd/stim/tx"), 0);
}

#[test]
fn every_compression_reads_back() {
    let dir = tempfile::tempdir().expect("tempdir");
    for c in ["zstd", "lz4", "none"] {
        let path = dir.path().join(format!("{c}.mcap"));
        let comp = format!("telemetry.compression={c}");
        let (records, _) = record(&demo(&[&comp, "telemetry.chunk_kb=16"]), 15.0, &path);
        let r = Recording::open(&path).expect("opens");
        assert!(r.is_complete());
        assert_eq!(r.states().count(), records.len(), "{c}");
    }
}

#[test]
fn a_cut_recording_opens_up_to_its_last_complete_chunk() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("s.mcap");
    record(&demo(&["telemetry.chunk_kb=4"]), 30.0, &path);
    let bytes = std::fs::read(&path).expect("read");
    let summary = mcap::Summary::read(&bytes)
        .expect("summary")
        .expect("present");
    let state_id = summary
        .channels
        .values()
        .find(|c| c.topic == "/fesd/state")
        .expect("state channel")
        .id;
    let mut chunks: Vec<_> = summary.chunk_indexes.iter().collect();
    chunks.sort_by_key(|c| c.chunk_start_offset);
    let states_in = |ci: &mcap::records::ChunkIndex| {
        summary
            .stream_chunk(&bytes, ci)
            .expect("chunk")
            .filter(|m| m.as_ref().is_ok_and(|m| m.channel.id == state_id))
            .count() as u64
    };
    let session_end = summary
        .metadata_indexes
        .iter()
        .find(|m| m.name == "fesd.session")
        .map(|m| m.offset + m.length)
        .expect("session metadata");
    let data_end = chunks.last().map(|c| c.chunk_start_offset + c.chunk_length);
    let data_end = data_end.expect("chunks");
    assert!(chunks.len() > 10);
    for k in 1..=9u64 {
        let cut = session_end + (data_end - session_end) * k / 10;
        let want: u64 = chunks
            .iter()
            .filter(|c| c.chunk_start_offset + c.chunk_length <= cut)
            .map(|c| states_in(c))
            .sum();
        let r = Recording::from_bytes(&path, bytes[..cut as usize].to_vec())
            .expect("a cut recording opens");
        assert!(
            matches!(r.end(), RecordingEnd::Truncated { .. }),
            "cut {cut}"
        );
        assert_eq!(r.message_count("/fesd/state"), want, "cut {cut}");
        let states = r.collect_states().expect("states before the cut decode");
        assert_eq!(states.len() as u64, want);
        assert!(states.iter().enumerate().all(|(i, st)| st.tick == i as u64));
        assert!(r.summary().is_none());
    }
    // cut inside the session metadata: not usable as a fesd recording, said in one line
    let err = Recording::from_bytes(&path, bytes[..(session_end - 10) as usize].to_vec())
        .expect_err("no session metadata");
    assert!(matches!(err, RecordingOpenError::NotFesd { .. }), "{err}");
}

#[test]
fn a_file_that_is_not_mcap_is_refused_in_one_line() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("x.mcap");
    std::fs::write(&path, b"hello").expect("write");
    let err = Recording::open(&path).expect_err("not mcap");
    assert!(matches!(err, RecordingOpenError::NotMcap { .. }));
    assert!(!err.to_string().contains('\n'));
    let err = Recording::open(&dir.path().join("missing.mcap")).expect_err("missing");
    assert!(matches!(err, RecordingOpenError::Io { .. }));
}

fn run(args: &[&str], cwd: &Path) -> (i32, String, String) {
    let out = fesd()
        .args(args)
        .current_dir(cwd)
        .output()
        .expect("fesd runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// One `/fesd/state` per tick of the summary, and the ticks cover `duration_s` at the demo's
/// 100 Hz (tick 0 included) plus at most the normal stop's ramp-down (≤ 1 s, a config rule).
fn assert_one_state_per_tick_for(r: &Recording, duration_s: f64) {
    let ticks: u64 = r
        .summary()
        .and_then(|m| m.get("ticks"))
        .and_then(|t| t.parse().ok())
        .expect("fesd.summary has ticks");
    assert_eq!(r.message_count("/fesd/state"), ticks);
    let at_duration = (duration_s * 100.0) as u64 + 1;
    assert!(
        (at_duration..=at_duration + 100).contains(&ticks),
        "{ticks} ticks for {duration_s} s"
    );
}

#[test]
fn fesd_simulate_writes_the_recording_and_prints_its_path() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("new/sub/dir/run.mcap");
    let out_s = out.to_str().expect("utf-8 path");
    let (code, stdout, stderr) = run(
        &[
            "simulate",
            "--config",
            CONFIG,
            "--duration",
            "10",
            "--out",
            out_s,
        ],
        dir.path(),
    );
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("cycles: "), "{stdout}");
    assert!(stdout.contains("stimulation: "), "{stdout}");
    assert!(
        stdout.contains(&format!("recording: {out_s} (")),
        "{stdout}"
    );
    let r = Recording::open(&out).expect("opens");
    assert!(r.is_complete());
    assert_eq!(r.session().mode, "simulate");
    assert_one_state_per_tick_for(&r, 10.0);
    let stop = r
        .events()
        .iter()
        .find(|e| e.kind == "session.stop")
        .expect("stop reason recorded");
    assert!(stop.message.contains("duration"), "{}", stop.message);

    // --out replaces the file it names
    let (code, _, stderr) = run(
        &[
            "simulate",
            "--config",
            CONFIG,
            "--duration",
            "2",
            "--out",
            out_s,
        ],
        dir.path(),
    );
    assert_eq!(code, 0, "{stderr}");
    assert_one_state_per_tick_for(&Recording::open(&out).expect("opens"), 2.0);
}

#[test]
fn session_record_expands_and_never_replaces_a_recording() {
    let dir = tempfile::tempdir().expect("tempdir");
    let set = "session.record=recs/{subject}-fixed.mcap";
    let args = [
        "simulate",
        "--config",
        CONFIG,
        "--duration",
        "1",
        "--set",
        set,
    ];
    let (code, first, stderr) = run(&args, dir.path());
    assert_eq!(code, 0, "{stderr}");
    let (code, second, stderr) = run(&args, dir.path());
    assert_eq!(code, 0, "{stderr}");
    assert!(
        first.contains("recording: recs/demo-fixed.mcap ("),
        "{first}"
    );
    assert!(
        second.contains("recording: recs/demo-fixed-2.mcap ("),
        "{second}"
    );
    for name in ["demo-fixed.mcap", "demo-fixed-2.mcap"] {
        let p: PathBuf = dir.path().join("recs").join(name);
        assert!(Recording::open(&p).expect("opens").is_complete(), "{name}");
    }
}

#[test]
fn an_empty_session_record_records_nothing() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (code, stdout, stderr) = run(
        &[
            "simulate",
            "--config",
            CONFIG,
            "--duration",
            "1",
            "--set",
            "session.record=",
        ],
        dir.path(),
    );
    assert_eq!(code, 0, "{stderr}");
    assert!(stdout.contains("recording: off"), "{stdout}");
    assert_eq!(
        std::fs::read_dir(dir.path()).expect("dir").count(),
        0,
        "nothing written"
    );
}

#[test]
fn an_unusable_recording_path_is_a_usage_error_in_one_line() {
    let dir = tempfile::tempdir().expect("tempdir");
    let file = dir.path().join("plain-file");
    std::fs::write(&file, b"x").expect("write");
    let bad = file.join("run.mcap");
    let (code, stdout, stderr) = run(
        &[
            "simulate",
            "--config",
            CONFIG,
            "--duration",
            "1",
            "--out",
            bad.to_str().expect("utf-8"),
        ],
        dir.path(),
    );
    assert_eq!(code, 2, "{stdout}{stderr}");
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
    assert!(stderr.contains("cannot create the recording"), "{stderr}");
}

#[test]
fn a_faulted_session_is_recorded_completely_and_exits_1() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("fault.mcap");
    let (code, _, stderr) = run(
        &[
            "simulate",
            "--config",
            CONFIG,
            "--duration",
            "5",
            "--set",
            "controller.kind=constant",
            "--set",
            "controller.pw_us=100",
            "--out",
            out.to_str().expect("utf-8"),
        ],
        dir.path(),
    );
    assert_eq!(code, 1, "{stderr}");
    let r = Recording::open(&out).expect("opens");
    assert!(r.is_complete());
    let fault = r
        .events()
        .iter()
        .find(|e| e.kind.starts_with("fault."))
        .expect("the fault is an event");
    assert_eq!(fault.severity, fesd::telemetry::Severity::Error);
    let last = r.collect_states().expect("states").pop().expect("some");
    assert_ne!(last.fault_flags, 0);
    assert_eq!(
        r.summary().expect("summary")["supervisor_state_name"],
        "faulted"
    );
}

#[test]
fn a_recording_that_cannot_be_written_ends_the_session_with_exit_1() {
    let dir = tempfile::tempdir().expect("tempdir");
    // A full disk at the very start.
    let (code, _, stderr) = run(
        &[
            "simulate",
            "--config",
            CONFIG,
            "--duration",
            "1",
            "--out",
            "/dev/full",
        ],
        dir.path(),
    );
    assert_eq!(code, 1, "{stderr}");
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
    assert!(stderr.contains("No space left"), "{stderr}");

    // A file size limit of 200 KiB reached during the session (SIGXFSZ ignored, so the write
    // fails with EFBIG as a full disk would).
    let out = dir.path().join("limited.mcap");
    let script = format!(
        "ulimit -f 400; trap '' XFSZ; exec '{}' simulate --config '{CONFIG}' --duration 60 \
         --set loop.rate_hz=1000 --set telemetry.chunk_kb=16 --out '{}'",
        env!("CARGO_BIN_EXE_fesd"),
        out.display()
    );
    let res = Command::new("sh")
        .args(["-c", &script])
        .output()
        .expect("sh runs");
    let stderr = String::from_utf8_lossy(&res.stderr);
    assert_eq!(res.status.code(), Some(1), "{stderr}");
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
    assert!(stderr.contains("writing the recording"), "{stderr}");
    // what reached the disk is a readable, cut-short recording
    let r = Recording::open(&out).expect("opens");
    assert!(!r.is_complete());
    assert!(r.message_count("/fesd/state") > 100);
}

#[test]
fn a_recorder_dropped_without_finish_still_closes_its_file() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("dropped.mcap");
    let cfg = demo(&[]);
    let plan = fesd::session::SessionPlan::new(&cfg).expect("plan");
    let info = SessionInfo {
        provenance: &plan.provenance,
        start_unix_ns: START_NS,
        mode: "simulate",
        goniometer_kind: "sim",
        stimulator_kind: "sim",
        clock: "virtual",
        sample_rate_hz: f64::from(plan.rate_hz),
    };
    let opts = RecorderOptions::from_config(&cfg.telemetry, true).expect("options");
    {
        let mut rec = McapRecorder::create(&path, &info, &opts).expect("opens");
        let mut plan = plan.clone();
        plan.set_duration_s(3.0).expect("duration");
        fesd::session::simulate(&plan, &mut rec).expect("runs");
        // dropped here: no finish
    }
    let r = Recording::open(&path).expect("opens");
    assert!(r.is_complete(), "{}", r.end());
    assert_eq!(
        r.message_count("/fesd/state"),
        301,
        "the open chunk was not lost"
    );
    assert!(r.summary().is_none());
}

#[test]
fn a_damaged_chunk_ends_the_readable_part_at_that_chunk() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("s.mcap");
    record(
        &demo(&["telemetry.compression=none", "telemetry.chunk_kb=8"]),
        20.0,
        &path,
    );
    let mut bytes = std::fs::read(&path).expect("read");
    let complete = Recording::from_bytes(&path, bytes.clone()).expect("opens");
    let all = complete.message_count("/fesd/state");
    let mid = bytes.len() / 2;
    bytes[mid] ^= 0x55;
    let r = Recording::from_bytes(&path, bytes).expect("a damaged recording still opens");
    let RecordingEnd::Truncated { reason, .. } = r.end() else {
        panic!("damage not noticed");
    };
    assert!(reason.to_lowercase().contains("crc"), "{reason}");
    let n = r.message_count("/fesd/state");
    assert!(n > 0 && n < all, "{n} of {all}");
    assert_eq!(r.collect_states().expect("decodes").len() as u64, n);
}
