//! Reading a fesd recording (MCAP, architecture.md §5): the session metadata, and the decoded
//! messages of each channel in file order.
//!
//! The file is read linearly (never through its summary), so a recording cut short by a crash
//! opens too: everything up to the last complete chunk is available and
//! [`Recording::end`] says where and why reading stopped. Chunk CRCs are checked; a damaged
//! chunk ends the readable part like a cut does.
//!
//! [`Recording::open`] reads the file into memory once, keeps the rare messages (cycles,
//! events) decoded, and counts the rest; the per-tick channels are decoded on demand by
//! [`Recording::states`], [`Recording::samples`] and [`Recording::frames`], so a long
//! recording is not held in memory as decoded structs.

use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};

use mcap::read::{ChunkFlattener, Options};
use mcap::records::Record;

use crate::config::{Config, ConfigError};
use crate::telemetry::RuleBaseText;
use crate::telemetry::cdr::CdrError;
use crate::telemetry::messages::{
    TOPIC_CYCLE, TOPIC_EVENT, TOPIC_SENSOR_RAW, TOPIC_STATE, TOPIC_STIM_RX, TOPIC_STIM_TX,
};
use crate::telemetry::metadata::{RECORDING_FORMAT, SESSION_METADATA, SUMMARY_METADATA, keys};
use crate::telemetry::{CdrMessage, CycleMsg, Event, SensorRawMsg, StateMsg, StimFrameMsg};

/// The topics a fesd recording has, in the order [`Recording::message_counts`] reports them.
pub const TOPICS: [&str; 6] = [
    TOPIC_STATE,
    TOPIC_CYCLE,
    TOPIC_STIM_TX,
    TOPIC_STIM_RX,
    TOPIC_SENSOR_RAW,
    TOPIC_EVENT,
];

/// Why a recording could not be opened.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RecordingOpenError {
    /// The file could not be read.
    #[error("cannot read the recording {}: {reason}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's reason.
        reason: String,
    },
    /// The file is not MCAP.
    #[error("{} is not an MCAP recording (it does not start with the MCAP magic bytes)", path.display())]
    NotMcap {
        /// The file.
        path: PathBuf,
    },
    /// The file is MCAP but carries no `fesd.session` metadata in its readable part.
    #[error(
        "{} is not a fesd recording, or is cut short before its session metadata ({reason})",
        path.display()
    )]
    NotFesd {
        /// The file.
        path: PathBuf,
        /// What was found instead.
        reason: String,
    },
    /// The recording was written in a layout this fesd does not read.
    #[error(
        "{} is a fesd recording of format {found:?}, and this fesd reads {RECORDING_FORMAT} only (format 1 lacks the per-tick inputs replay needs, format 2 the adaptive-gain and dose-finding fields of /fesd/cycle; re-record the session with this fesd)",
        path.display()
    )]
    UnknownFormat {
        /// The file.
        path: PathBuf,
        /// Its `format` key.
        found: String,
    },
    /// The `fesd.session` metadata lacks a key or has a value of the wrong form.
    #[error("the recording {} has unusable session metadata: {key}: {reason}", path.display())]
    BadMetadata {
        /// The file.
        path: PathBuf,
        /// The key.
        key: String,
        /// What is wrong.
        reason: String,
    },
}

/// Why a message of an opened recording could not be decoded.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RecordingReadError {
    /// A CDR message does not match its schema.
    #[error("message {index} on {topic} does not decode: {reason}")]
    Decode {
        /// The topic.
        topic: &'static str,
        /// Index of the message on its topic (0-based).
        index: u64,
        /// The decoder's reason.
        reason: String,
    },
    /// The file became unreadable at a place the open scan had read without error.
    #[error("the recording became unreadable while reading {topic}: {reason}")]
    Damaged {
        /// The topic being read.
        topic: &'static str,
        /// The reader's reason.
        reason: String,
    },
}

/// How the readable part of a recording ends.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RecordingEnd {
    /// The recording was closed properly (data end record reached).
    Complete,
    /// The file ends early or is damaged: everything before `reason` was read.
    Truncated {
        /// Messages read before the damage.
        messages: u64,
        /// What the reader found.
        reason: String,
    },
}

impl fmt::Display for RecordingEnd {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RecordingEnd::Complete => write!(f, "complete"),
            RecordingEnd::Truncated { messages, reason } => write!(
                f,
                "cut short after {messages} messages ({reason}); the rest is lost"
            ),
        }
    }
}

/// The `fesd.session` metadata, typed.
#[derive(Debug, Clone, PartialEq)]
pub struct SessionMeta {
    /// Recording layout version (`fesd-recording/N`).
    pub format: String,
    /// fesd version that wrote the recording.
    pub fesd_version: String,
    /// `run`, `simulate` or `replay`.
    pub mode: String,
    /// The configuration file as the user named it.
    pub config_name: String,
    /// The configuration file's text as read.
    pub config_toml: String,
    /// The effective configuration (file, overrides, defaults) as TOML.
    pub effective_toml: String,
    /// The `--set` overrides, in order.
    pub overrides: Vec<String>,
    /// `subject.id`.
    pub subject_id: String,
    /// Session start, wall clock [ns since the Unix epoch].
    pub start_unix_ns: u64,
    /// Loop rate [Hz].
    pub loop_rate_hz: u32,
    /// Goniometer driver.
    pub goniometer_kind: String,
    /// Stimulator driver.
    pub stimulator_kind: String,
    /// `controller.kind`.
    pub controller_kind: String,
    /// `leg.plant`.
    pub plant: String,
    /// `leg.seed`.
    pub seed: u64,
    /// `monotonic` or `virtual`.
    pub clock: String,
    /// The goniometer sample rate the conditioning was designed for [Hz].
    pub sample_rate_hz: f64,
    /// Every rule base the session used.
    pub rule_bases: Vec<RuleBaseText>,
    /// Every key as stored (including keys this version does not know).
    pub all: BTreeMap<String, String>,
}

impl SessionMeta {
    pub(super) fn parse(
        path: &Path,
        m: BTreeMap<String, String>,
    ) -> Result<Self, RecordingOpenError> {
        let bad = |key: &str, reason: String| RecordingOpenError::BadMetadata {
            path: path.to_path_buf(),
            key: key.to_string(),
            reason,
        };
        let get = |key: &str| -> Result<String, RecordingOpenError> {
            m.get(key)
                .cloned()
                .ok_or_else(|| bad(key, "missing".to_string()))
        };
        let num = |key: &str| -> Result<u64, RecordingOpenError> {
            let v = get(key)?;
            v.parse::<u64>()
                .map_err(|e| bad(key, format!("{v:?} is not a whole number ({e})")))
        };
        let format = get(keys::FORMAT)?;
        let family = RECORDING_FORMAT
            .split('/')
            .next()
            .unwrap_or(RECORDING_FORMAT);
        if format.split('/').next() != Some(family) {
            return Err(bad(
                keys::FORMAT,
                format!("{format:?} is not a fesd recording format ({RECORDING_FORMAT})"),
            ));
        }
        if format != RECORDING_FORMAT {
            return Err(RecordingOpenError::UnknownFormat {
                path: path.to_path_buf(),
                found: format,
            });
        }
        let overrides_json = get(keys::OVERRIDES)?;
        let overrides: Vec<String> = serde_json::from_str(&overrides_json)
            .map_err(|e| bad(keys::OVERRIDES, format!("not a JSON list of strings ({e})")))?;
        let rate = num(keys::LOOP_RATE_HZ)?;
        Ok(Self {
            format,
            fesd_version: get(keys::FESD_VERSION)?,
            mode: get(keys::MODE)?,
            config_name: get(keys::CONFIG_NAME)?,
            config_toml: get(keys::CONFIG_TOML)?,
            effective_toml: get(keys::EFFECTIVE_TOML)?,
            overrides,
            subject_id: get(keys::SUBJECT_ID)?,
            start_unix_ns: num(keys::START_TIME_NS)?,
            loop_rate_hz: u32::try_from(rate)
                .map_err(|_| bad(keys::LOOP_RATE_HZ, format!("{rate} is too large")))?,
            goniometer_kind: get(keys::GONIOMETER)?,
            stimulator_kind: get(keys::STIMULATOR)?,
            controller_kind: get(keys::CONTROLLER)?,
            plant: get(keys::PLANT)?,
            seed: num(keys::SEED)?,
            clock: get(keys::CLOCK)?,
            sample_rate_hz: sample_rate(&get(keys::SAMPLE_RATE_HZ)?)
                .ok_or_else(|| bad(keys::SAMPLE_RATE_HZ, "not a positive rate".to_string()))?,
            rule_bases: serde_json::from_str(&get(keys::RULE_BASES)?).map_err(|e| {
                bad(
                    keys::RULE_BASES,
                    format!("not a JSON list of rule bases ({e})"),
                )
            })?,
            all: m,
        })
    }
}

/// A positive, finite sample rate [Hz].
fn sample_rate(text: &str) -> Option<f64> {
    text.parse::<f64>()
        .ok()
        .filter(|r| r.is_finite() && *r > 0.0)
}

/// An opened recording (see the module doc).
#[derive(Debug, Clone)]
pub struct Recording {
    path: PathBuf,
    bytes: Vec<u8>,
    session: SessionMeta,
    summary: Option<BTreeMap<String, String>>,
    /// Channel id → index into [`TOPICS`].
    channels: BTreeMap<u16, usize>,
    counts: [u64; 6],
    cycles: Vec<CycleMsg>,
    events: Vec<Event>,
    end: RecordingEnd,
}

fn topic_index(topic: &str) -> Option<usize> {
    TOPICS.iter().position(|t| *t == topic)
}

impl Recording {
    /// Read and scan the recording at `path`.
    pub fn open(path: &Path) -> Result<Self, RecordingOpenError> {
        let bytes = std::fs::read(path).map_err(|e| RecordingOpenError::Io {
            path: path.to_path_buf(),
            reason: e.to_string(),
        })?;
        Self::from_bytes(path, bytes)
    }

    /// Scan a recording already in memory; `path` names it in errors.
    pub fn from_bytes(path: &Path, bytes: Vec<u8>) -> Result<Self, RecordingOpenError> {
        if !bytes.starts_with(mcap::MAGIC) {
            return Err(RecordingOpenError::NotMcap {
                path: path.to_path_buf(),
            });
        }
        let mut channels = BTreeMap::new();
        let mut counts = [0u64; 6];
        let mut session = None;
        let mut summary = None;
        let mut cycles = Vec::new();
        let mut events = Vec::new();
        let mut end = None;
        let mut messages = 0u64;
        let decode_err =
            |topic: &'static str, index: u64, reason: String| RecordingEnd::Truncated {
                messages: 0,
                reason: format!("message {index} on {topic} does not decode: {reason}"),
            };
        let flattener = ChunkFlattener::new_with_options(&bytes, Options::ValidateChunkCrcs.into())
            .map_err(|e| RecordingOpenError::NotFesd {
                path: path.to_path_buf(),
                reason: e.to_string(),
            })?;
        for record in flattener {
            let record = match record {
                Ok(r) => r,
                Err(e) => {
                    end = Some(RecordingEnd::Truncated {
                        messages,
                        reason: e.to_string(),
                    });
                    break;
                }
            };
            match record {
                Record::Channel(c) => {
                    if let Some(i) = topic_index(&c.topic) {
                        channels.insert(c.id, i);
                    }
                }
                Record::Metadata(m) if m.name == SESSION_METADATA => {
                    session = Some(SessionMeta::parse(path, m.metadata)?);
                }
                Record::Metadata(m) if m.name == SUMMARY_METADATA => summary = Some(m.metadata),
                Record::Message { header, data } => {
                    messages += 1;
                    let Some(&i) = channels.get(&header.channel_id) else {
                        continue;
                    };
                    let index = counts[i];
                    counts[i] += 1;
                    match TOPICS[i] {
                        TOPIC_CYCLE => match CycleMsg::decode(&data) {
                            Ok(c) => cycles.push(c),
                            Err(e) => {
                                end = Some(decode_err(TOPIC_CYCLE, index, e.to_string()));
                                break;
                            }
                        },
                        TOPIC_EVENT => match serde_json::from_slice::<Event>(&data) {
                            Ok(ev) => events.push(ev),
                            Err(e) => {
                                end = Some(decode_err(TOPIC_EVENT, index, e.to_string()));
                                break;
                            }
                        },
                        _ => {}
                    }
                }
                Record::DataEnd(_) => {
                    end = Some(RecordingEnd::Complete);
                    break;
                }
                _ => {}
            }
        }
        let end = match end {
            Some(RecordingEnd::Truncated { reason, .. }) => {
                RecordingEnd::Truncated { messages, reason }
            }
            Some(RecordingEnd::Complete) => RecordingEnd::Complete,
            None => RecordingEnd::Truncated {
                messages,
                reason: "the file ends without a data end record".to_string(),
            },
        };
        let Some(session) = session else {
            return Err(RecordingOpenError::NotFesd {
                path: path.to_path_buf(),
                reason: format!("no {SESSION_METADATA} metadata; reading ended {end}"),
            });
        };
        Ok(Self {
            path: path.to_path_buf(),
            bytes,
            session,
            summary,
            channels,
            counts,
            cycles,
            events,
            end,
        })
    }

    /// The file the recording was read from.
    #[must_use]
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The session metadata.
    #[must_use]
    pub fn session(&self) -> &SessionMeta {
        &self.session
    }

    /// The `fesd.summary` metadata (absent when the session did not finish).
    #[must_use]
    pub fn summary(&self) -> Option<&BTreeMap<String, String>> {
        self.summary.as_ref()
    }

    /// How the readable part ends.
    #[must_use]
    pub fn end(&self) -> &RecordingEnd {
        &self.end
    }

    /// True when the recording was closed properly.
    #[must_use]
    pub fn is_complete(&self) -> bool {
        self.end == RecordingEnd::Complete
    }

    /// Readable messages per topic, in [`TOPICS`] order.
    #[must_use]
    pub fn message_counts(&self) -> [(&'static str, u64); 6] {
        std::array::from_fn(|i| (TOPICS[i], self.counts[i]))
    }

    /// Readable messages on `topic` (0 for a topic a recording does not have).
    #[must_use]
    pub fn message_count(&self, topic: &str) -> u64 {
        topic_index(topic).map_or(0, |i| self.counts[i])
    }

    /// The completed swing cycles, in order.
    #[must_use]
    pub fn cycles(&self) -> &[CycleMsg] {
        &self.cycles
    }

    /// The events, in order.
    #[must_use]
    pub fn events(&self) -> &[Event] {
        &self.events
    }

    /// The effective configuration of the session, with `overrides` on top; relative paths
    /// (`controller.fis`) resolve against `base_dir`.
    pub fn effective_config(
        &self,
        base_dir: &Path,
        overrides: &[String],
    ) -> Result<Config, ConfigError> {
        let name = format!("{} (effective configuration)", self.path.display());
        Config::from_text(&self.session.effective_toml, &name, base_dir, overrides)
    }

    /// The `/fesd/state` messages, one per tick, in order.
    pub fn states(&self) -> Messages<'_, StateMsg> {
        self.messages(TOPIC_STATE)
    }

    /// The `/fesd/sensor/raw` messages, one per goniometer sample, in order.
    pub fn samples(&self) -> Messages<'_, SensorRawMsg> {
        self.messages(TOPIC_SENSOR_RAW)
    }

    /// The stimulator frames sent (`/fesd/stim/tx`) or received (`/fesd/stim/rx`), in order.
    pub fn frames(&self, received: bool) -> Messages<'_, StimFrameMsg> {
        self.messages(if received {
            TOPIC_STIM_RX
        } else {
            TOPIC_STIM_TX
        })
    }

    /// All `/fesd/state` messages in a `Vec` (for tests and short sessions).
    pub fn collect_states(&self) -> Result<Vec<StateMsg>, RecordingReadError> {
        self.states().collect()
    }

    fn messages<T: CdrMessage>(&self, topic: &'static str) -> Messages<'_, T> {
        let ids = self
            .channels
            .iter()
            .filter(|(_, i)| TOPICS[**i] == topic)
            .map(|(id, _)| *id)
            .collect();
        Messages {
            records: ChunkFlattener::new_with_options(
                &self.bytes,
                Options::ValidateChunkCrcs.into(),
            )
            .ok(),
            topic,
            ids,
            remaining: self.message_count(topic),
            index: 0,
            _t: std::marker::PhantomData,
        }
    }
}

/// The decoded messages of one topic, in file order (see [`Recording::states`]).
pub struct Messages<'a, T> {
    records: Option<ChunkFlattener<'a>>,
    topic: &'static str,
    ids: Vec<u16>,
    /// Messages the open scan found readable; iteration ends there, before any damage.
    remaining: u64,
    index: u64,
    _t: std::marker::PhantomData<T>,
}

impl<T: CdrMessage> Iterator for Messages<'_, T> {
    type Item = Result<T, RecordingReadError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.remaining == 0 {
            return None;
        }
        let records = self.records.as_mut()?;
        for record in records.by_ref() {
            match record {
                Ok(Record::Message { header, data }) if self.ids.contains(&header.channel_id) => {
                    self.remaining -= 1;
                    let index = self.index;
                    self.index += 1;
                    return Some(T::decode(&data).map_err(|e: CdrError| {
                        RecordingReadError::Decode {
                            topic: self.topic,
                            index,
                            reason: e.to_string(),
                        }
                    }));
                }
                Ok(_) => {}
                Err(e) => {
                    self.records = None;
                    return Some(Err(RecordingReadError::Damaged {
                        topic: self.topic,
                        reason: e.to_string(),
                    }));
                }
            }
        }
        self.records = None;
        None
    }
}
