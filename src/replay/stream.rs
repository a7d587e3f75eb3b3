//! Streaming a recording tick by tick: the file is read chunk by chunk (the `mcap` crate's
//! sans-io linear reader over a plain `File`), so memory holds one chunk at a time whatever the
//! recording's length.
//!
//! A tick of the recording is what the recorder wrote for one `TickRecord`, in file order: its
//! goniometer samples (`/fesd/sensor/raw`), its state (`/fesd/state`), its stimulator frames
//! and, when a swing cycle completed, its cycle (`/fesd/cycle`). [`TickStream::next_tick`]
//! returns one such group; the next tick's first message ends it (kept for the next call).
//!
//! Damage: chunk CRCs are checked before any record of a chunk is handed out, and no record may
//! declare more than [`RECORD_LENGTH_LIMIT`] bytes, so a cut, a flipped bit or random bytes end
//! the readable part at the last complete, intact chunk, without a panic and without a large
//! allocation. [`TickStream::end`] then says why reading stopped.
//!
//! Must not: hold more than one chunk, allocate per message beyond the decoded values.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::Read;
use std::path::{Path, PathBuf};

use mcap::records::Record;
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};

use crate::devices::{RawSample, SampleBuf, SampleStatus};
use crate::telemetry::messages::{TOPIC_CYCLE, TOPIC_SENSOR_RAW, TOPIC_STATE};
use crate::telemetry::metadata::SESSION_METADATA;
use crate::telemetry::{CdrMessage, CycleMsg, SensorRawMsg, StateMsg};

use super::recording::{RecordingEnd, RecordingOpenError, SessionMeta};

/// Largest record the reader accepts [bytes]: the largest chunk the recorder writes
/// (`telemetry.chunk_kb` ≤ 65 536 KiB, src/config/session.rs) plus room for its header. A
/// larger declared length is damage, not a reason to allocate.
pub const RECORD_LENGTH_LIMIT: usize = 65_536 * 1024 + 64 * 1024;

/// How many bytes one read asks the file for when the reader's hint is small.
const READ_BYTES: usize = 64 * 1024;

/// One recorded tick: the inputs replay feeds back and the outputs it compares.
#[derive(Debug, Clone)]
pub struct RecordedTick {
    /// The state message.
    pub state: StateMsg,
    /// The goniometer samples the tick drained, as the adapter delivered them.
    pub samples: SampleBuf,
    /// What the conditioning made of each sample (`verdict`), in order.
    pub verdicts: [u8; crate::devices::SAMPLES_PER_TICK],
    /// The swing cycle that completed on this tick, if any.
    pub cycle: Option<CycleMsg>,
    /// False for the last tick before a cut or damage when it has no cycle: its cycle, written
    /// after its state, may be in the part that was lost.
    pub cycle_known: bool,
}

/// Why a recorded tick could not be read.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum TickReadError {
    /// A message does not decode.
    #[error("message on {topic} (tick {tick}) does not decode: {reason}")]
    Decode {
        /// The topic.
        topic: &'static str,
        /// The last tick read before it.
        tick: u64,
        /// The decoder's reason.
        reason: String,
    },
    /// A message holds a value no fesd writes.
    #[error("tick {tick}: {what}")]
    Invalid {
        /// The tick.
        tick: u64,
        /// What is wrong.
        what: String,
    },
}

/// A decoded message of one of the per-tick topics.
enum Msg {
    Sample(SensorRawMsg),
    State(StateMsg),
    Cycle(CycleMsg),
}

/// Which per-tick topic a channel carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Topic {
    Sample,
    State,
    Cycle,
    Other,
}

/// A recording read tick by tick (see the module doc).
pub struct TickStream {
    path: PathBuf,
    file: File,
    eof: bool,
    reader: LinearReader,
    channels: BTreeMap<u16, Topic>,
    session: Option<BTreeMap<String, String>>,
    end: Option<RecordingEnd>,
    messages: u64,
    bytes_read: u64,
    pending: Option<Msg>,
    last_tick: u64,
}

impl TickStream {
    /// Open `path` and read up to its `fesd.session` metadata.
    pub fn open(path: &Path) -> Result<(Self, SessionMeta), RecordingOpenError> {
        let io = |e: std::io::Error| RecordingOpenError::Io {
            path: path.to_path_buf(),
            reason: e.to_string(),
        };
        let mut file = File::open(path).map_err(io)?;
        let mut magic = [0u8; 8];
        let n = read_full(&mut file, &mut magic).map_err(io)?;
        if n < magic.len() || magic[..] != mcap::MAGIC[..] {
            return Err(RecordingOpenError::NotMcap {
                path: path.to_path_buf(),
            });
        }
        let options = LinearReaderOptions::default()
            .with_skip_start_magic(true)
            .with_prevalidate_chunk_crcs(true)
            .with_record_length_limit(RECORD_LENGTH_LIMIT);
        let mut s = Self {
            path: path.to_path_buf(),
            file,
            eof: false,
            reader: LinearReader::new_with_options(options),
            channels: BTreeMap::new(),
            session: None,
            end: None,
            messages: 0,
            bytes_read: magic.len() as u64,
            pending: None,
            last_tick: 0,
        };
        while s.session.is_none() && s.end.is_none() {
            // Messages before the metadata are not expected; anything read is dropped.
            if let Ok(None) = s.next_msg() {
                break;
            }
        }
        let Some(meta) = s.session.take() else {
            let end = s.end.clone().unwrap_or(RecordingEnd::Complete);
            return Err(RecordingOpenError::NotFesd {
                path: path.to_path_buf(),
                reason: format!("no {SESSION_METADATA} metadata; reading ended {end}"),
            });
        };
        let meta = SessionMeta::parse(path, meta)?;
        Ok((s, meta))
    }

    /// The file being read.
    #[must_use]
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// How the readable part ended (`None` while ticks remain).
    #[must_use]
    pub fn end(&self) -> Option<&RecordingEnd> {
        self.end.as_ref()
    }

    /// Bytes of the file read so far.
    #[must_use]
    pub fn bytes_read(&self) -> u64 {
        self.bytes_read
    }

    /// The next complete tick; `Ok(None)` at the end of the readable part.
    pub fn next_tick(&mut self) -> Result<Option<RecordedTick>, TickReadError> {
        let mut samples = SampleBuf::default();
        let mut verdicts = [0u8; crate::devices::SAMPLES_PER_TICK];
        let mut state: Option<StateMsg> = None;
        let mut cycle = None;
        let mut at_end = false;
        loop {
            let msg = match self.pending.take() {
                Some(m) => m,
                None => match self.next_msg()? {
                    Some(m) => m,
                    None => {
                        at_end = true;
                        break;
                    }
                },
            };
            match msg {
                Msg::Sample(s) if state.is_none() => {
                    if let Some(v) = verdicts.get_mut(samples.len()) {
                        *v = s.verdict;
                    }
                    samples.push(raw_sample(&s, self.last_tick)?);
                }
                Msg::State(st) if state.is_none() => {
                    self.last_tick = st.tick;
                    state = Some(st);
                }
                Msg::Cycle(c) if state.is_some() && cycle.is_none() => cycle = Some(c),
                other => {
                    // The next tick's first message (or a stray cycle): it starts the next group.
                    if state.is_none() {
                        return Err(TickReadError::Invalid {
                            tick: self.last_tick,
                            what: "a cycle message before its tick's state".to_string(),
                        });
                    }
                    self.pending = Some(other);
                    break;
                }
            }
        }
        let cut = at_end && !matches!(self.end, Some(RecordingEnd::Complete));
        Ok(state.map(|state| RecordedTick {
            state,
            samples,
            verdicts,
            cycle_known: cycle.is_some() || !cut,
            cycle,
        }))
    }

    /// The next message of a per-tick topic; `Ok(None)` once the readable part has ended.
    fn next_msg(&mut self) -> Result<Option<Msg>, TickReadError> {
        loop {
            if self.end.is_some() {
                return Ok(None);
            }
            let event = match self.reader.next_event() {
                None => {
                    self.end = Some(self.truncated("the file ends without a data end record"));
                    return Ok(None);
                }
                Some(Err(e)) => {
                    let reason = match e {
                        mcap::McapError::UnexpectedEof => {
                            "the file ends inside a record".to_string()
                        }
                        e => format!("a damaged record ({e})"),
                    };
                    self.end = Some(self.truncated(&reason));
                    return Ok(None);
                }
                Some(Ok(ev)) => ev,
            };
            match event {
                LinearReadEvent::ReadRequest(need) => {
                    if self.eof {
                        self.end = Some(self.truncated("the file ends inside a record"));
                        return Ok(None);
                    }
                    let want = need.clamp(READ_BYTES, RECORD_LENGTH_LIMIT);
                    let buf = self.reader.insert(want);
                    let n = match read_full(&mut self.file, buf) {
                        Ok(n) => n,
                        Err(e) => {
                            self.reader.notify_read(0);
                            self.end = Some(self.truncated(&format!("read error: {e}")));
                            return Ok(None);
                        }
                    };
                    if n < want {
                        self.eof = true;
                    }
                    self.bytes_read += n as u64;
                    self.reader.notify_read(n);
                }
                LinearReadEvent::Record { data, opcode } => {
                    let record = match mcap::parse_record(opcode, data) {
                        Ok(r) => r,
                        Err(e) => {
                            let reason = format!("an unreadable record ({e})");
                            self.end = Some(self.truncated(&reason));
                            return Ok(None);
                        }
                    };
                    let topic_of = |t: &str| match t {
                        TOPIC_SENSOR_RAW => Topic::Sample,
                        TOPIC_STATE => Topic::State,
                        TOPIC_CYCLE => Topic::Cycle,
                        _ => Topic::Other,
                    };
                    match record {
                        Record::Channel(c) => {
                            self.channels.insert(c.id, topic_of(&c.topic));
                        }
                        Record::Metadata(m) if m.name == SESSION_METADATA => {
                            self.session = Some(m.metadata);
                            return Ok(None);
                        }
                        Record::DataEnd(_) => {
                            self.end = Some(RecordingEnd::Complete);
                            return Ok(None);
                        }
                        Record::Message { header, data } => {
                            self.messages += 1;
                            let topic = self.channels.get(&header.channel_id).copied();
                            let tick = self.last_tick;
                            let err = |topic: &'static str, e: crate::telemetry::cdr::CdrError| {
                                TickReadError::Decode {
                                    topic,
                                    tick,
                                    reason: e.to_string(),
                                }
                            };
                            match topic {
                                Some(Topic::Sample) => {
                                    let m = SensorRawMsg::decode(&data)
                                        .map_err(|e| err(TOPIC_SENSOR_RAW, e))?;
                                    return Ok(Some(Msg::Sample(m)));
                                }
                                Some(Topic::State) => {
                                    let m =
                                        StateMsg::decode(&data).map_err(|e| err(TOPIC_STATE, e))?;
                                    return Ok(Some(Msg::State(m)));
                                }
                                Some(Topic::Cycle) => {
                                    let m =
                                        CycleMsg::decode(&data).map_err(|e| err(TOPIC_CYCLE, e))?;
                                    return Ok(Some(Msg::Cycle(m)));
                                }
                                Some(Topic::Other) | None => {}
                            }
                        }
                        _ => {}
                    }
                }
            }
        }
    }

    fn truncated(&self, reason: &str) -> RecordingEnd {
        RecordingEnd::Truncated {
            messages: self.messages,
            reason: format!("{reason}, {} bytes into the file", self.bytes_read),
        }
    }
}

/// Fill `buf` as far as the file allows; fewer bytes only at the end of the file.
fn read_full(file: &mut File, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match file.read(&mut buf[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(n)
}

/// The adapter's sample as the step consumed it (the verdict left at its default, as an adapter
/// leaves it).
fn raw_sample(m: &SensorRawMsg, tick: u64) -> Result<RawSample, TickReadError> {
    let status = match m.status {
        0 => SampleStatus::Ok,
        1 => SampleStatus::Rail,
        2 => SampleStatus::Implausible,
        3 => SampleStatus::Stale,
        4 => SampleStatus::Gap,
        5 => SampleStatus::ParseError,
        v => {
            return Err(TickReadError::Invalid {
                tick,
                what: format!("sample status {v} is not one fesd writes"),
            });
        }
    };
    Ok(RawSample {
        t_host_ns: m.t_host_ns,
        raw: m.raw,
        volts: m.volts,
        seq: m.seq,
        t_dev_us: m.t_dev_us,
        status,
        verdict: Default::default(),
    })
}
