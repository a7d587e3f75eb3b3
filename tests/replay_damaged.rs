//! Damaged and foreign files given to `fesd replay`: a cut at every chunk boundary and inside
//! every chunk replays the complete part bit for bit; flipped bits, random bytes, an MCAP
//! without fesd's metadata, an unknown format and a huge declared record length end in a clear
//! error or a shortened replay — never a panic, never a large allocation.

use std::collections::BTreeMap;
use std::io::Cursor;
use std::path::Path;
use std::process::Command;

use fesd::config::Config;
use fesd::replay::{RecordingEnd, ReplayError, VerifyOutcome, verify};
use fesd::session::{RecordTarget, RecordedAs, SessionPlan, open_recorder, simulate};
use fesd::telemetry::RecordSink;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// A 30 s demo session in 4 KiB chunks (many chunk boundaries), as bytes.
fn recording(dir: &Path) -> Vec<u8> {
    let cfg = Config::load(
        &Path::new(ROOT).join("config/subject.toml"),
        &["telemetry.chunk_kb=4".to_string()],
    )
    .expect("config");
    let mut plan = SessionPlan::new(&cfg).expect("plan");
    plan.set_duration_s(30.0).expect("duration");
    let path = dir.join("full.mcap");
    let how = RecordedAs {
        mode: "simulate",
        clock: "virtual",
        devices: ("sim", "sim"),
        sample_rate_hz: plan.devices.sim.sample_rate_hz,
        start_unix_ns: 1_700_000_000_000_000_000,
    };
    let target = RecordTarget {
        path: path.clone(),
        overwrite: true,
    };
    let mut rec = open_recorder(&plan, &target, &how).expect("recorder");
    let out = simulate(&plan, &mut rec).expect("simulation");
    rec.finish(&out.summary).expect("closes");
    std::fs::read(&path).expect("read back")
}

fn replay_bytes(dir: &Path, name: &str, bytes: &[u8]) -> Result<VerifyOutcome, ReplayError> {
    let p = dir.join(name);
    std::fs::write(&p, bytes).expect("write");
    verify(&p, &[])
}

/// (start, end) of every chunk record, from the summary's chunk indexes.
fn chunks(bytes: &[u8]) -> Vec<(usize, usize)> {
    let summary = mcap::Summary::read(bytes)
        .expect("summary reads")
        .expect("summary exists");
    summary
        .chunk_indexes
        .iter()
        .map(|c| {
            let start = c.chunk_start_offset as usize;
            (start, start + c.chunk_length as usize)
        })
        .collect()
}

/// A small xorshift generator: the damage is random but repeats run to run.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

#[test]
fn a_cut_at_every_chunk_boundary_and_inside_every_chunk_replays_the_complete_part() {
    let dir = tempfile::tempdir().expect("tempdir");
    let bytes = recording(dir.path());
    let full = replay_bytes(dir.path(), "whole.mcap", &bytes).expect("whole file");
    assert_eq!(full.end, RecordingEnd::Complete);
    let spans = chunks(&bytes);
    assert!(spans.len() > 20, "{} chunks", spans.len());
    let mut previous_ticks = 0u64;
    for (i, &(start, end)) in spans.iter().enumerate() {
        let mid = start + (end - start) / 2;
        let at_mid = replay_bytes(dir.path(), "cut.mcap", &bytes[..mid]);
        let at_end = replay_bytes(dir.path(), "cut.mcap", &bytes[..end]);
        let unreadable = |r: &Result<VerifyOutcome, ReplayError>| {
            matches!(r, Err(ReplayError::NoTicks { .. } | ReplayError::Open(_)))
        };
        match (at_mid, at_end) {
            // Chunk 0 holds the schemas and channels, the session metadata follows it: a cut
            // before the first tick is refused (exit 2 at the command line).
            (m, e) if previous_ticks == 0 && unreadable(&m) && unreadable(&e) => {}
            (mid_out, Ok(end_out)) => {
                let mid_ticks = match mid_out {
                    Ok(o) => {
                        assert_eq!(o.divergence, None, "cut inside chunk {i}");
                        assert!(matches!(o.end, RecordingEnd::Truncated { .. }));
                        o.ticks
                    }
                    Err(ReplayError::NoTicks { .. } | ReplayError::Open(_))
                        if previous_ticks == 0 =>
                    {
                        0
                    }
                    Err(e) => panic!("cut inside chunk {i}: {e}"),
                };
                // A partial chunk adds nothing: the replay stops at the last complete one.
                assert_eq!(mid_ticks, previous_ticks, "cut inside chunk {i}");
                assert_eq!(end_out.divergence, None, "cut after chunk {i}");
                assert!(matches!(end_out.end, RecordingEnd::Truncated { .. }));
                assert!(end_out.ticks >= previous_ticks && end_out.ticks <= full.ticks);
                previous_ticks = end_out.ticks;
            }
            (m, e) => panic!("chunk {i}: {:?} / {:?}", m.err(), e.err()),
        }
    }
    // After the last chunk only the closing records are missing: every tick replays.
    assert_eq!(previous_ticks, full.ticks);
}

#[test]
fn a_truncated_recording_replays_with_one_warning_line_and_exit_0() {
    let dir = tempfile::tempdir().expect("tempdir");
    let bytes = recording(dir.path());
    let spans = chunks(&bytes);
    let cut = spans[spans.len() / 2].1 + 10;
    let path = dir.path().join("crash.mcap");
    std::fs::write(&path, &bytes[..cut]).expect("write");
    let out = Command::new(env!("CARGO_BIN_EXE_fesd"))
        .arg("replay")
        .arg(&path)
        .output()
        .expect("fesd runs");
    let stderr = String::from_utf8_lossy(&out.stderr);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{stdout}{stderr}");
    let warnings: Vec<&str> = stderr
        .lines()
        .filter(|l| l.starts_with("warning:"))
        .collect();
    assert_eq!(warnings.len(), 1, "{stderr}");
    assert!(
        stdout
            .lines()
            .last()
            .is_some_and(|l| l.starts_with("identical: "))
    );
}

#[test]
fn random_bit_flips_never_panic_and_damage_inside_chunks_never_diverges() {
    let dir = tempfile::tempdir().expect("tempdir");
    let bytes = recording(dir.path());
    let spans = chunks(&bytes);
    let (chunks_start, chunks_end) = (spans[0].0, spans[spans.len() - 1].1);
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    for n in 0..150 {
        let mut damaged = bytes.clone();
        let at = rng.below(damaged.len());
        damaged[at] ^= 1 << rng.below(8);
        match replay_bytes(dir.path(), "flip.mcap", &damaged) {
            Ok(out) if (chunks_start..chunks_end).contains(&at) => {
                assert_eq!(out.divergence, None, "flip {n} at byte {at}");
            }
            // A flip in the metadata may change the configuration (a legitimate divergence)
            // or make it unreadable (an error); either way no panic.
            Ok(_) | Err(_) => {}
        }
    }
}

#[test]
fn random_bytes_are_refused_with_an_error() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut rng = Rng(12345);
    for n in 0..40 {
        let len = rng.below(200_000);
        let mut bytes: Vec<u8> = (0..len).map(|_| rng.next() as u8).collect();
        if n % 2 == 1 {
            // Past the magic, so the record layer sees the garbage.
            bytes.splice(0..0, mcap::MAGIC.iter().copied());
        }
        let r = replay_bytes(dir.path(), "noise.mcap", &bytes);
        assert!(
            matches!(r, Err(ReplayError::Open(_) | ReplayError::NoTicks { .. })),
            "file {n}: {:?}",
            r.map(|o| o.ticks)
        );
    }
}

fn foreign_mcap(metadata: Option<BTreeMap<String, String>>) -> Vec<u8> {
    let mut w = mcap::Writer::new(Cursor::new(Vec::new())).expect("writer");
    let ch = w
        .add_channel(0, "/camera/image", "raw", &BTreeMap::new())
        .expect("channel");
    for i in 0..100u64 {
        let header = mcap::records::MessageHeader {
            channel_id: ch,
            sequence: i as u32,
            log_time: i,
            publish_time: i,
        };
        w.write_to_known_channel(&header, &[0u8; 64])
            .expect("message");
    }
    if let Some(m) = metadata {
        w.write_metadata(&mcap::records::Metadata {
            name: "fesd.session".to_string(),
            metadata: m,
        })
        .expect("metadata");
    }
    w.finish().expect("finish");
    w.into_inner().into_inner()
}

fn cli_refuses(dir: &Path, name: &str, bytes: &[u8], says: &str) {
    let path = dir.join(name);
    std::fs::write(&path, bytes).expect("write");
    let out = Command::new(env!("CARGO_BIN_EXE_fesd"))
        .arg("replay")
        .arg(&path)
        .output()
        .expect("fesd runs");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert_eq!(stderr.lines().count(), 1, "one line: {stderr}");
    assert!(stderr.contains(says), "{stderr}");
}

#[test]
fn an_mcap_without_fesd_metadata_or_of_an_unknown_format_exits_2_with_one_line() {
    let dir = tempfile::tempdir().expect("tempdir");
    cli_refuses(
        dir.path(),
        "camera.mcap",
        &foreign_mcap(None),
        "not a fesd recording",
    );
    let future = BTreeMap::from([("format".to_string(), "fesd-recording/9".to_string())]);
    cli_refuses(
        dir.path(),
        "future.mcap",
        &foreign_mcap(Some(future)),
        "fesd-recording/9",
    );
    cli_refuses(
        dir.path(),
        "text.mcap",
        b"hello, not a recording\n",
        "not an MCAP",
    );
}

#[test]
fn a_huge_declared_record_length_ends_reading_without_allocating_it() {
    let dir = tempfile::tempdir().expect("tempdir");
    let bytes = recording(dir.path());
    let spans = chunks(&bytes);
    let huge = |prefix: &[u8]| {
        let mut b = prefix.to_vec();
        b.push(0x06); // a chunk record
        b.extend_from_slice(&(u64::MAX - 8).to_le_bytes());
        b.extend_from_slice(&[0u8; 64]);
        b
    };
    // Before the session metadata, and after it before any tick: nothing to replay, exit 2.
    let r = replay_bytes(dir.path(), "huge0.mcap", &huge(&bytes[..spans[0].0]));
    assert!(matches!(r, Err(ReplayError::Open(_))), "{:?}", r.err());
    let r = replay_bytes(dir.path(), "huge1.mcap", &huge(&bytes[..spans[1].0]));
    assert!(
        matches!(r, Err(ReplayError::NoTicks { .. })),
        "{:?}",
        r.err()
    );
    cli_refuses(
        dir.path(),
        "huge1-cli.mcap",
        &huge(&bytes[..spans[1].0]),
        "no complete tick",
    );
    // After some chunks: the complete part replays and the reading ends at the bad record.
    let cut = spans[5].1;
    let whole = replay_bytes(dir.path(), "cut.mcap", &bytes[..cut]).expect("cut replays");
    let out = replay_bytes(dir.path(), "huge5.mcap", &huge(&bytes[..cut])).expect("replays");
    assert_eq!(out.divergence, None);
    assert_eq!(out.ticks, whole.ticks);
    assert!(matches!(out.end, RecordingEnd::Truncated { .. }));
}
