//! The MCAP recorder: one file per session with the channels of architecture.md §5.
//!
//! Layout of a recording, in file order:
//!
//! 1. header, then a chunk holding the schemas and the six channels (registered even when a
//!    channel will carry no message) and the `session.start` event;
//! 2. the `fesd.session` metadata record (configuration text, subject, start time, ...);
//! 3. data chunks of `telemetry.chunk_kb` KiB (uncompressed) each; per tick, in this order:
//!    the tick's goniometer samples, its state, its stimulator frames, its cycle, its events;
//! 4. at [`RecordSink::finish`]: the pending counter events, `session.end`, the `fesd.summary`
//!    metadata record, the MCAP summary section and footer; then the file is synced. A
//!    recorder dropped without `finish` closes the file the same way, minus `session.end` and
//!    `fesd.summary`.
//!
//! `log_time` = `publish_time` = session start (wall clock, ns since the Unix epoch) + the
//! message's own monotonic time (`t_ns`, or the sample's host time), so a simulated or replayed
//! session keeps the time axis of the session it models.
//!
//! **Crash safety.** Chunks are assembled in memory and handed to the operating system whole as
//! soon as they close (nothing else is buffered), so a crashed process leaves a file that ends
//! in complete chunks followed by at most one partial record.
//! Such a file has no summary or footer: a reader must read it *linearly* (not through the
//! summary/index), take every record up to the first one that ends early, and stop there
//! without treating that as fatal. The official readers do so when used as streaming readers
//! (Python `mcap.stream_reader.StreamReader` / `NonSeekingReader`, Rust `MessageStream`):
//! they yield every message of the complete chunks and then raise an end-of-file error, which
//! the caller catches. `crate::replay::Recording` does this and reports the truncation.
//!
//! **Cost.** Chunk compression runs inside `write` when a chunk closes (about 1 ms per
//! 256 KiB chunk, architecture.md §2): the recorder runs on its own thread in `fesd run` and
//! inline in `simulate`, never on the rt thread. Compression is single-threaded, in one call
//! per chunk (see [`super::mcap_writer`] for why the `mcap` crate's streaming writer is not
//! used), so it never competes with the rt core. Messages are encoded into reused buffers; in
//! steady state a tick allocates nothing (only a chunk close with lz4 allocates its encoder).
//!
//! Must not: run on the rt thread, block on anything but the file, or panic on an I/O error.

use std::fs::{File, OpenOptions};
use std::io::ErrorKind;
use std::os::unix::fs::OpenOptionsExt as _;
use std::path::{Path, PathBuf};

use super::events::SessionEventKind;
use super::events::{EVENT_JSON_SCHEMA, Event, EventDeriver, session_event};
use super::mcap_writer::{ChunkOptions, Compression, McapFileWriter};
use super::messages::{
    self, CdrMessage, CycleMsg, SensorRawMsg, StateMsg, StimFrameMsg, encode_frame,
};
use super::metadata::{
    SESSION_METADATA, SUMMARY_METADATA, SessionInfo, session_metadata, summary_metadata,
};
use super::{RecordSink, RecordWriteError, SessionSummary};
use crate::config::TelemetryConfig;
use crate::devices::FrameDir;
use crate::rt::TickRecord;

/// zstd level of the recorder: -1, zstd's first fast level. In `cargo bench --bench recorder`
/// it costs about 13 % less CPU per tick than level 1 (and 20 % less than the default level 3)
/// for a file about 5 % larger; at 1 kHz the recording is about 1 GB of records per hour, so
/// compression speed matters more than the last few percent of size (README "Performance").
pub const ZSTD_LEVEL: i32 = -1;

/// Permissions of a new recording (before the umask): owner read/write, group read, nothing
/// for others — a recording holds a subject's data.
pub const RECORDING_MODE: u32 = 0o640;

/// Number of channels of a recording.
const CHANNELS: usize = 6;

/// How a recording is written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RecorderOptions {
    /// Chunk compression.
    pub compression: Compression,
    /// zstd level when `compression` is zstd ([`ZSTD_LEVEL`] from the configuration).
    pub zstd_level: i32,
    /// Uncompressed chunk size [bytes]; a crash loses at most the chunk being filled.
    pub chunk_bytes: usize,
    /// Longest log time a chunk spans [ns] (`telemetry.chunk_max_s`): a crash loses at most
    /// about this much, whatever the loop rate.
    pub chunk_max_ns: u64,
    /// Replace an existing file (an explicit `--out`). When false, an existing file is never
    /// touched: the recording goes to the first free `NAME-2.mcap`, `NAME-3.mcap`, ...
    pub overwrite: bool,
}

impl RecorderOptions {
    /// The options of `[telemetry]`.
    pub fn from_config(t: &TelemetryConfig, overwrite: bool) -> Result<Self, RecorderOpenError> {
        let compression = Compression::from_name(&t.compression).ok_or_else(|| {
            RecorderOpenError::Compression {
                name: t.compression.clone(),
            }
        })?;
        Ok(Self {
            compression,
            zstd_level: ZSTD_LEVEL,
            chunk_bytes: usize::try_from(t.chunk_kb.saturating_mul(1024)).unwrap_or(usize::MAX),
            chunk_max_ns: (t.chunk_max_s * 1e9) as u64,
            overwrite,
        })
    }
}

/// Why a recording could not be started.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RecorderOpenError {
    /// The directory of the recording could not be created.
    #[error(
        "cannot create the recording directory {}: {reason}; check session.record or --out",
        dir.display()
    )]
    CreateDir {
        /// The directory.
        dir: PathBuf,
        /// The operating system's reason.
        reason: String,
    },
    /// The file could not be created.
    #[error("cannot create the recording {}: {reason}; check session.record or --out", path.display())]
    Create {
        /// The file.
        path: PathBuf,
        /// The operating system's reason.
        reason: String,
    },
    /// Every numbered alternative of an existing recording's name is taken too.
    #[error(
        "the recording {} and its numbered alternatives exist already, and fesd never overwrites a recording; put {{time}} in session.record or choose another path",
        path.display()
    )]
    Exists {
        /// The requested file.
        path: PathBuf,
    },
    /// The start of the file (header, schemas, channels, session metadata) could not be written.
    #[error("cannot write the start of the recording {}: {reason}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// What failed.
        reason: String,
    },
    /// `telemetry.compression` names no known compression.
    #[error("telemetry.compression = {name:?} is not one of \"zstd\", \"lz4\", \"none\"")]
    Compression {
        /// The configured value.
        name: String,
    },
}

/// Highest numbered alternative tried before giving up on a taken name.
const MAX_NAME_SUFFIX: u32 = 999;

/// Channel ids, by role.
#[derive(Debug, Clone, Copy)]
#[repr(usize)]
enum Ch {
    State = 0,
    Cycle = 1,
    StimTx = 2,
    StimRx = 3,
    SensorRaw = 4,
    Event = 5,
}

const TOPICS: [&str; CHANNELS] = [
    messages::TOPIC_STATE,
    messages::TOPIC_CYCLE,
    messages::TOPIC_STIM_TX,
    messages::TOPIC_STIM_RX,
    messages::TOPIC_SENSOR_RAW,
    messages::TOPIC_EVENT,
];

type McapWriter = McapFileWriter<File>;

/// Writes a session to an MCAP file (see the module doc).
pub struct McapRecorder {
    path: PathBuf,
    writer: Option<McapWriter>,
    channel_ids: [u16; CHANNELS],
    sequence: [u32; CHANNELS],
    counts: [u64; CHANNELS],
    start_unix_ns: u64,
    buf: Vec<u8>,
    events: Vec<Event>,
    deriver: EventDeriver,
    failed: Option<RecordWriteError>,
}

impl std::fmt::Debug for McapRecorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("McapRecorder")
            .field("path", &self.path)
            .field("counts", &self.counts)
            .field("failed", &self.failed)
            .finish_non_exhaustive()
    }
}

/// Capacity reserved up front for one encoded message [bytes]: larger than any fixed-size
/// message (the state is under 200 bytes; a frame at most `FRAME_MAX_BYTES` + 25).
const MESSAGE_BUF_BYTES: usize = 512;

impl McapRecorder {
    /// Create the recording at `path` (parent directories included) and write its start.
    pub fn create(
        path: &Path,
        info: &SessionInfo<'_>,
        opts: &RecorderOptions,
    ) -> Result<Self, RecorderOpenError> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| RecorderOpenError::CreateDir {
                dir: dir.to_path_buf(),
                reason: e.to_string(),
            })?;
        }
        let (file, path) = open_file(path, opts.overwrite)?;
        let fail = |e: std::io::Error| RecorderOpenError::Write {
            path: path.clone(),
            reason: e.to_string(),
        };
        let chunk = ChunkOptions {
            compression: opts.compression,
            zstd_level: opts.zstd_level,
            chunk_bytes: opts.chunk_bytes.max(1),
            chunk_max_ns: opts.chunk_max_ns,
        };
        let library = format!("fesd/{}", env!("CARGO_PKG_VERSION"));
        let mut w = McapFileWriter::new(file, &library, chunk).map_err(fail)?;
        let channel_ids = register_channels(&mut w).map_err(fail)?;
        let mut rec = Self {
            path: path.clone(),
            writer: Some(w),
            channel_ids,
            sequence: [0; CHANNELS],
            counts: [0; CHANNELS],
            start_unix_ns: info.start_unix_ns,
            buf: Vec::with_capacity(MESSAGE_BUF_BYTES),
            events: Vec::with_capacity(16),
            deriver: EventDeriver::new(),
            failed: None,
        };
        let start = session_event(
            0,
            0,
            SessionEventKind::Start,
            &format!(
                "session started: subject {}, {} at {} Hz, controller {}, goniometer {}, stimulator {}",
                info.provenance.subject_id,
                info.mode,
                info.provenance.rate_hz,
                info.provenance.controller_kind,
                info.goniometer_kind,
                info.stimulator_kind
            ),
        );
        rec.write_event(&start)
            .map_err(|e| RecorderOpenError::Write {
                path: path.clone(),
                reason: e.to_string(),
            })?;
        // Closes the first chunk (schemas, channels, start event) and puts it on disk.
        rec.writer
            .as_mut()
            .ok_or_else(|| fail(std::io::Error::other("the writer is gone")))?
            .metadata(SESSION_METADATA, session_metadata(info))
            .map_err(fail)?;
        Ok(rec)
    }

    /// Where the recording is written (may differ from the requested path by a `-N` suffix).
    #[must_use]
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Abandon the recording and delete its file (for a session that never ran a tick).
    pub fn discard(mut self) {
        self.writer = None;
        // Best effort: the file is a stub; failing to delete it harms nobody.
        let _ = std::fs::remove_file(&self.path);
    }

    /// Messages written so far per topic.
    #[must_use]
    pub fn message_counts(&self) -> Vec<(&'static str, u64)> {
        TOPICS.iter().copied().zip(self.counts).collect()
    }

    fn io_error(&mut self, action: &'static str, e: &std::io::Error) -> RecordWriteError {
        let err = RecordWriteError::io(action, &self.path, e);
        self.failed = Some(err.clone());
        err
    }

    fn check_usable(&self) -> Result<(), RecordWriteError> {
        if let Some(first) = &self.failed {
            return Err(RecordWriteError::FailedEarlier {
                path: self.path.clone(),
                first: first.to_string(),
            });
        }
        if self.writer.is_none() {
            return Err(RecordWriteError::Closed {
                path: self.path.clone(),
            });
        }
        Ok(())
    }

    /// Write `self.buf` on channel `ch` at `t_ns` after the session start.
    #[inline]
    fn put(&mut self, ch: Ch, t_ns: u64) -> Result<(), RecordWriteError> {
        let i = ch as usize;
        let log_time = self.start_unix_ns.saturating_add(t_ns);
        let result = match self.writer.as_mut() {
            Some(w) => w.message(self.channel_ids[i], self.sequence[i], log_time, &self.buf),
            None => return self.check_usable(),
        };
        if let Err(e) = result {
            return Err(self.io_error("writing", &e));
        }
        self.sequence[i] = self.sequence[i].wrapping_add(1);
        self.counts[i] += 1;
        Ok(())
    }

    fn write_event(&mut self, e: &Event) -> Result<(), RecordWriteError> {
        self.buf.clear();
        if let Err(err) = serde_json::to_writer(&mut self.buf, e) {
            return Err(RecordWriteError::EventEncoding {
                kind: e.kind.clone(),
                reason: err.to_string(),
            });
        }
        self.put(Ch::Event, e.t_ns)
    }

    fn write_pending_events(&mut self) -> Result<(), RecordWriteError> {
        if self.events.is_empty() {
            return Ok(());
        }
        let events = std::mem::take(&mut self.events);
        let mut result = Ok(());
        for e in &events {
            result = self.write_event(e);
            if result.is_err() {
                break;
            }
        }
        self.events = events;
        self.events.clear();
        result
    }

    fn close(&mut self, summary: &SessionSummary) -> Result<(), RecordWriteError> {
        self.deriver.flush(&mut self.events);
        self.write_pending_events()?;
        let (tick, t_ns) = self.deriver.last_seen();
        let end = session_event(
            tick,
            t_ns,
            SessionEventKind::End,
            &format!(
                "session ended after {:.2} s: {} cycles, supervisor {}, {}",
                summary.duration_s,
                summary.cycles.len(),
                super::events::name_of(
                    super::events::supervisor_state_names(),
                    u32::from(summary.supervisor_state)
                ),
                crate::safety::fault_message(summary.fault_flags)
            ),
        );
        self.write_event(&end)?;
        let mut extra: Vec<(String, String)> = Vec::new();
        for (topic, n) in self.message_counts() {
            extra.push((format!("messages.{topic}"), n.to_string()));
        }
        for (kind, n, ticks) in self.deriver.totals() {
            if kind.starts_with("counter.") {
                extra.push((format!("totals.{kind}"), n.to_string()));
            } else {
                extra.push((format!("totals.{kind}.episodes"), n.to_string()));
                extra.push((format!("totals.{kind}.ticks"), ticks.to_string()));
            }
        }
        let Some(mut w) = self.writer.take() else {
            return self.check_usable();
        };
        let result = w
            .metadata(SUMMARY_METADATA, summary_metadata(summary, &extra))
            .and_then(|()| w.finish())
            .and_then(|f| f.sync_all())
            .and_then(|()| sync_dir(&self.path));
        result.map_err(|e| self.io_error("closing", &e))
    }
}

/// A recorder dropped without [`RecordSink::finish`] (an error path, a panic unwinding) still
/// closes its file properly — open chunk, pending counter events, summary section — so nothing
/// written so far is lost; only the `fesd.summary` metadata is missing. Errors cannot be
/// reported from here and are ignored: the file then reads like a crashed one.
impl Drop for McapRecorder {
    fn drop(&mut self) {
        if self.failed.is_some() || self.writer.is_none() {
            return;
        }
        self.deriver.flush(&mut self.events);
        if self.write_pending_events().is_err() {
            return;
        }
        if let Some(w) = self.writer.take() {
            let _ = w.finish().and_then(|f| f.sync_all());
        }
    }
}

impl RecordSink for McapRecorder {
    fn write(&mut self, r: &TickRecord) -> Result<(), RecordWriteError> {
        if self.failed.is_some() {
            return self.check_usable();
        }
        for s in r.samples.as_slice() {
            SensorRawMsg::from_sample(r.tick, s).encode_into(&mut self.buf);
            self.put(Ch::SensorRaw, s.t_host_ns)?;
        }
        StateMsg::from_record(r).encode_into(&mut self.buf);
        self.put(Ch::State, r.t_ns)?;
        for f in r.frames.as_slice() {
            encode_frame(r.tick, f, &mut self.buf);
            let ch = match f.dir {
                FrameDir::Tx => Ch::StimTx,
                FrameDir::Rx => Ch::StimRx,
            };
            self.put(ch, f.t_ns)?;
        }
        if let Some(c) = &r.cycle {
            CycleMsg::from_record(r.tick, r.t_ns, c).encode_into(&mut self.buf);
            self.put(Ch::Cycle, r.t_ns)?;
        }
        self.deriver.observe(r, &mut self.events);
        self.write_pending_events()
    }

    fn session_event(
        &mut self,
        t_ns: u64,
        kind: SessionEventKind,
        message: &str,
    ) -> Result<(), RecordWriteError> {
        self.check_usable()?;
        let (tick, _) = self.deriver.last_seen();
        let e = session_event(tick, t_ns, kind, message);
        self.write_event(&e)
    }

    fn finish(&mut self, summary: &SessionSummary) -> Result<(), RecordWriteError> {
        self.check_usable()?;
        self.close(summary)
    }
}

/// fsync the directory holding `path`, so that the recording's directory entry survives a
/// power loss along with its data.
fn sync_dir(path: &Path) -> std::io::Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    File::open(dir)?.sync_all()
}

/// Open `path` for a new recording: replace it when `overwrite`, otherwise take the first
/// name of `path`, `stem-2.ext`, `stem-3.ext`, ... that does not exist.
fn open_file(path: &Path, overwrite: bool) -> Result<(File, PathBuf), RecorderOpenError> {
    let create_err = |p: &Path, e: std::io::Error| RecorderOpenError::Create {
        path: p.to_path_buf(),
        reason: e.to_string(),
    };
    if overwrite {
        return OpenOptions::new()
            .write(true)
            .create(true)
            .truncate(true)
            .mode(RECORDING_MODE)
            .open(path)
            .map(|f| (f, path.to_path_buf()))
            .map_err(|e| create_err(path, e));
    }
    for n in 1..=MAX_NAME_SUFFIX {
        let candidate = if n == 1 {
            path.to_path_buf()
        } else {
            numbered(path, n)
        };
        match OpenOptions::new()
            .write(true)
            .create_new(true)
            .mode(RECORDING_MODE)
            .open(&candidate)
        {
            Ok(f) => return Ok((f, candidate)),
            Err(e) if e.kind() == ErrorKind::AlreadyExists => {}
            Err(e) => return Err(create_err(&candidate, e)),
        }
    }
    Err(RecorderOpenError::Exists {
        path: path.to_path_buf(),
    })
}

/// `dir/stem-N.ext`.
fn numbered(path: &Path, n: u32) -> PathBuf {
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let name = match path.extension() {
        Some(ext) => format!("{stem}-{n}.{}", ext.to_string_lossy()),
        None => format!("{stem}-{n}"),
    };
    path.with_file_name(name)
}

/// Add the schemas and the six channels; returns the channel ids in [`Ch`] order.
fn register_channels(w: &mut McapWriter) -> std::io::Result<[u16; CHANNELS]> {
    let cdr = |w: &mut McapWriter, name: &str, text: String, topic: &str| {
        let schema = w.add_schema(name, "ros2msg", text.as_bytes())?;
        w.add_channel(schema, topic, "cdr")
    };
    let state = cdr(
        w,
        StateMsg::SCHEMA_NAME,
        StateMsg::schema_text(),
        messages::TOPIC_STATE,
    )?;
    let cycle = cdr(
        w,
        CycleMsg::SCHEMA_NAME,
        CycleMsg::schema_text(),
        messages::TOPIC_CYCLE,
    )?;
    let frame_schema = w.add_schema(
        StimFrameMsg::SCHEMA_NAME,
        "ros2msg",
        StimFrameMsg::schema_text().as_bytes(),
    )?;
    let tx = w.add_channel(frame_schema, messages::TOPIC_STIM_TX, "cdr")?;
    let rx = w.add_channel(frame_schema, messages::TOPIC_STIM_RX, "cdr")?;
    let raw = cdr(
        w,
        SensorRawMsg::SCHEMA_NAME,
        SensorRawMsg::schema_text(),
        messages::TOPIC_SENSOR_RAW,
    )?;
    let ev_schema = w.add_schema("fesd.Event", "jsonschema", EVENT_JSON_SCHEMA.as_bytes())?;
    let event = w.add_channel(ev_schema, messages::TOPIC_EVENT, "json")?;
    Ok([state, cycle, tx, rx, raw, event])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbered_names_keep_the_extension() {
        assert_eq!(
            numbered(Path::new("rec/demo-x.mcap"), 2),
            PathBuf::from("rec/demo-x-2.mcap")
        );
        assert_eq!(
            numbered(Path::new("rec/demo"), 3),
            PathBuf::from("rec/demo-3")
        );
    }

    #[test]
    fn compression_names_round_trip() {
        for c in [Compression::Zstd, Compression::Lz4, Compression::None] {
            assert_eq!(Compression::from_name(c.name()), Some(c));
        }
        assert_eq!(Compression::from_name("gzip"), None);
    }

    #[test]
    fn the_recorder_can_move_to_its_thread() {
        fn is_send<T: Send>() {}
        is_send::<McapRecorder>();
    }
}
