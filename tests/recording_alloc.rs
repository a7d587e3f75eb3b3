//! The recorder's steady state allocates nothing per tick: messages are encoded into reused
//! buffers and appended to a reused chunk buffer; only closing a chunk may allocate (its index
//! entry, the lz4 encoder).

#[path = "util/counting_alloc.rs"]
mod counting_alloc;

#[global_allocator]
static ALLOC: counting_alloc::Counting = counting_alloc::Counting;

use std::path::Path;

use fesd::config::{Config, DEMO_TOML};
use fesd::devices::RawSample;
use fesd::rt::TickRecord;
use fesd::telemetry::{McapRecorder, RecordSink, RecorderOptions, SessionInfo};

fn recorder(dir: &Path, overrides: &[&str]) -> McapRecorder {
    let o: Vec<String> = overrides.iter().map(|s| (*s).to_string()).collect();
    let cfg = Config::from_text(DEMO_TOML, "subject.toml", Path::new("config"), &o).expect("cfg");
    let plan = fesd::session::SessionPlan::new(&cfg).expect("plan");
    let info = SessionInfo {
        provenance: &plan.provenance,
        start_unix_ns: 1,
        mode: "simulate",
        goniometer_kind: "sim",
        stimulator_kind: "sim",
        clock: "virtual",
        sample_rate_hz: f64::from(plan.rate_hz),
    };
    let opts = RecorderOptions::from_config(&cfg.telemetry, true).expect("options");
    McapRecorder::create(&dir.join("a.mcap"), &info, &opts).expect("opens")
}

/// A tick that looks like a running session: one sample, changing angle, stimulation.
fn tick(i: u64) -> TickRecord {
    let mut r = TickRecord {
        tick: i,
        t_ns: i * 1_000_000,
        knee_angle_deg: 60.0 + (i as f64 * 0.01).sin() * 30.0,
        knee_velocity_dps: (i as f64 * 0.01).cos() * 300.0,
        pw_us: [150.0, 0.0, 0.0, 0.0],
        current_ma: [40.0, 0.0, 0.0, 0.0],
        ..TickRecord::default()
    };
    r.samples.push(RawSample {
        t_host_ns: r.t_ns,
        raw: 2000.0 + (i % 17) as f64,
        volts: 1.6,
        seq: i as u32,
        ..RawSample::default()
    });
    r
}

#[test]
fn ticks_between_chunk_closes_allocate_nothing() {
    let dir = tempfile::tempdir().expect("tempdir");
    // A 4 MiB chunk open for up to a minute: the measured window never closes a chunk.
    let mut rec = recorder(
        dir.path(),
        &["telemetry.chunk_kb=4096", "telemetry.chunk_max_s=60"],
    );
    for i in 0..1_000 {
        rec.write(&tick(i)).expect("write");
    }
    let (n, result) = counting_alloc::allocations_during(|| {
        for i in 1_000..6_000 {
            rec.write(&tick(i))?;
        }
        Ok::<_, fesd::telemetry::RecordWriteError>(())
    });
    result.expect("writes");
    assert_eq!(n, 0, "{n} allocations in 5000 ticks");
}

#[test]
fn chunk_closes_allocate_a_bounded_amount() {
    for compression in ["zstd", "lz4", "none"] {
        let dir = tempfile::tempdir().expect("tempdir");
        let c = format!("telemetry.compression={compression}");
        // 16 KiB chunks close about every 55 ticks.
        let mut rec = recorder(dir.path(), &[&c, "telemetry.chunk_kb=16"]);
        for i in 0..2_000 {
            rec.write(&tick(i)).expect("write");
        }
        let ticks = 20_000u64;
        let (n, result) = counting_alloc::allocations_during(|| {
            for i in 2_000..2_000 + ticks {
                rec.write(&tick(i))?;
            }
            Ok::<_, fesd::telemetry::RecordWriteError>(())
        });
        result.expect("writes");
        // about 360 chunk closes; a few allocations each, never one per tick
        assert!(
            n < ticks / 10,
            "{compression}: {n} allocations in {ticks} ticks"
        );
    }
}
