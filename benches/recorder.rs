//! Recorder throughput: the cost per tick of turning simulated tick records into an MCAP file,
//! per compression setting and zstd level, without the simulation itself.
//!
//!     cargo bench --bench recorder [-- --seconds 60 --runs 5]
//!
//! Records `--seconds` of the demo session at 1 kHz once (in memory), then writes them with
//! each setting `--runs` times to a temporary file and prints the median thread CPU time per
//! tick of the writes (chunk compression included), the projected CPU seconds per simulated
//! hour at 1 kHz, the bytes per tick, and the median wall time of closing the file (summary and
//! fsync, once per session). CPU time, not wall time, so that other load on the shared machine
//! counts less; run it pinned (`taskset -c 0`) and compare medians.
//!
//! The rows `mcap::Writer ...` write the same state and sample messages through the `mcap`
//! crate's own streaming writer (single-threaded compression, no message indexes, chunks
//! buffered), for comparison with fesd's chunk layer (src/telemetry/mcap_writer.rs).

#[path = "util/args.rs"]
mod args;
use args::arg;

use std::path::Path;
use std::time::Instant;

use nix::time::{ClockId, clock_gettime};

use fesd::config::{Config, DEMO_TOML};
use fesd::rt::TickRecord;
use fesd::telemetry::{
    CdrMessage, Compression, McapRecorder, RecordSink, RecorderOptions, SensorRawMsg, SessionInfo,
    StateMsg, VecSink, ZSTD_LEVEL,
};

/// CPU time of this thread [s].
fn thread_cpu_s() -> f64 {
    clock_gettime(ClockId::CLOCK_THREAD_CPUTIME_ID)
        .map_or(f64::NAN, |t| t.tv_sec() as f64 + t.tv_nsec() as f64 * 1e-9)
}

/// The state and sample messages of `records` through `mcap::Writer`; returns CPU seconds.
fn mcap_crate(records: &[TickRecord], path: &Path, compression: mcap::Compression) -> f64 {
    let file = std::io::BufWriter::new(std::fs::File::create(path).expect("create"));
    let mut w = mcap::WriteOptions::new()
        .compression(Some(compression))
        .compression_level(1)
        .compression_threads(0)
        .chunk_size(Some(256 * 1024))
        .disable_seeking(true)
        .emit_message_indexes(false)
        .create(file)
        .expect("mcap writer");
    let none = std::collections::BTreeMap::new();
    let s = w
        .add_schema(
            StateMsg::SCHEMA_NAME,
            "ros2msg",
            StateMsg::schema_text().as_bytes(),
        )
        .expect("schema");
    let state = w
        .add_channel(s, "/fesd/state", "cdr", &none)
        .expect("channel");
    let s = w
        .add_schema(
            SensorRawMsg::SCHEMA_NAME,
            "ros2msg",
            SensorRawMsg::schema_text().as_bytes(),
        )
        .expect("schema");
    let raw = w
        .add_channel(s, "/fesd/sensor/raw", "cdr", &none)
        .expect("channel");
    let mut buf = Vec::with_capacity(512);
    let c0 = thread_cpu_s();
    for r in records {
        for smp in r.samples.as_slice() {
            SensorRawMsg::from_sample(r.tick, smp).encode_into(&mut buf);
            let h = mcap::records::MessageHeader {
                channel_id: raw,
                sequence: r.tick as u32,
                log_time: smp.t_host_ns,
                publish_time: smp.t_host_ns,
            };
            w.write_to_known_channel(&h, &buf).expect("write");
        }
        StateMsg::from_record(r).encode_into(&mut buf);
        let h = mcap::records::MessageHeader {
            channel_id: state,
            sequence: r.tick as u32,
            log_time: r.t_ns,
            publish_time: r.t_ns,
        };
        w.write_to_known_channel(&h, &buf).expect("write");
    }
    let cpu = thread_cpu_s() - c0;
    w.finish().expect("finish");
    cpu
}

fn main() {
    let seconds = arg("--seconds", 60.0);
    let runs = arg("--runs", 5.0) as usize;
    let cfg = Config::from_text(
        DEMO_TOML,
        "subject.toml",
        Path::new("config"),
        &["loop.rate_hz=1000".to_string()],
    )
    .expect("demo config");
    let mut mem = VecSink::default();
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let mut plan = fesd::session::SessionPlan::new(&cfg).expect("plan");
    plan.set_duration_s(seconds).expect("duration");
    let out = fesd::session::simulate(&plan, &mut mem).expect("simulation");
    let ticks = mem.records.len() as f64;
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("bench.mcap");
    let info = SessionInfo {
        provenance: &plan.provenance,
        start_unix_ns: 0,
        mode: "simulate",
        goniometer_kind: "sim",
        stimulator_kind: "sim",
        clock: "virtual",
        sample_rate_hz: f64::from(plan.rate_hz),
    };
    let base = RecorderOptions::from_config(&cfg.telemetry, true).expect("options");
    let settings = [
        ("zstd 1", Compression::Zstd, 1),
        ("zstd -1", Compression::Zstd, -1),
        ("zstd -3", Compression::Zstd, -3),
        ("zstd 3", Compression::Zstd, 3),
        ("lz4", Compression::Lz4, 0),
        ("none", Compression::None, 0),
    ];
    println!(
        "recorder: {ticks} ticks of the demo at 1 kHz, {runs} runs each, medians (default zstd level {ZSTD_LEVEL})"
    );
    println!(
        "{:20} {:>12} {:>16} {:>11} {:>9}",
        "setting", "CPU ns/tick", "CPU s/h at 1kHz", "bytes/tick", "close ms"
    );
    for (name, compression, level) in settings {
        let opts = RecorderOptions {
            compression,
            zstd_level: level,
            ..base
        };
        let mut cpu = Vec::with_capacity(runs);
        let mut close = Vec::with_capacity(runs);
        for _ in 0..runs {
            let mut rec = McapRecorder::create(&path, &info, &opts).expect("recording opens");
            let c0 = thread_cpu_s();
            for r in &mem.records {
                rec.write(r).expect("write");
            }
            cpu.push(thread_cpu_s() - c0);
            let t0 = Instant::now();
            rec.finish(&out.summary).expect("finish");
            close.push(t0.elapsed().as_secs_f64());
        }
        let cpu_s = median(&mut cpu);
        let bytes = std::fs::metadata(&path).map_or(0, |m| m.len()) as f64;
        println!(
            "{name:20} {:12.0} {:16.2} {:11.1} {:9.1}",
            cpu_s / ticks * 1e9,
            cpu_s / ticks * 3.6e6,
            bytes / ticks,
            median(&mut close) * 1e3
        );
    }
    for (name, compression) in [
        ("mcap::Writer zstd 1", mcap::Compression::Zstd),
        ("mcap::Writer lz4", mcap::Compression::Lz4),
    ] {
        let mut cpu: Vec<f64> = (0..runs)
            .map(|_| mcap_crate(&mem.records, &path, compression))
            .collect();
        let cpu_s = median(&mut cpu);
        let bytes = std::fs::metadata(&path).map_or(0, |m| m.len()) as f64;
        println!(
            "{name:20} {:12.0} {:16.2} {:11.1}",
            cpu_s / ticks * 1e9,
            cpu_s / ticks * 3.6e6,
            bytes / ticks
        );
    }
}
