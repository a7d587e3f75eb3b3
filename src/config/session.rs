//! `[subject]`, `[session]`, `[loop]`, `[rt]` and `[telemetry]`.

use serde::{Deserialize, Serialize};

use super::check::Checker;

/// Loop rates fesd accepts [Hz] (architecture.md §8).
pub const RATE_HZ_MIN: u32 = 10;
/// Loop rates fesd accepts [Hz] (architecture.md §8).
pub const RATE_HZ_MAX: u32 = 2000;
/// Shortest stall limit fesd accepts [ms]: below a millisecond ordinary scheduling noise of a
/// non-RT kernel would end sessions.
pub const STALL_FAULT_MIN_MS: f64 = 1.0;
/// Longest stall limit fesd accepts [ms]: the sensor timeout's hard cap; a loop that has not
/// run for longer has not watched the knee for longer than any sensor check allows.
pub const HARD_STALL_FAULT_MAX_MS: f64 = super::safety::HARD_SENSOR_TIMEOUT_MAX_MS;

/// Shortest rt → telemetry queue [records]: a few ticks of slack at the fastest rate.
pub const QUEUE_LEN_MIN: usize = 16;
/// Longest rt → telemetry queue [records]. Each of the two queues (recorder, live) allocates
/// its capacity up front, about 1.6 KiB a record (`rt::TickRecord` with its frame log), so
/// 65 536 records are about 100 MiB each: 65 s of backlog at 1 kHz, far more than a recorder
/// that keeps up needs, and far from the 1.6 GB per queue that 1 048 576 would allocate.
pub const QUEUE_LEN_MAX: usize = 65_536;

/// Which leg is stimulated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Side {
    /// Left leg.
    Left,
    /// Right leg.
    #[default]
    Right,
}

/// `[subject]`: who is on the other end. `id` is required: every recording names its subject.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SubjectConfig {
    /// Subject identifier (pseudonym); required.
    pub id: String,
    /// Body height [m]; drives the anthropometric prior of the `thesis` plant.
    #[serde(default = "default_height_m")]
    pub height_m: f64,
    /// Body mass [kg].
    #[serde(default = "default_mass_kg")]
    pub mass_kg: f64,
    /// Stimulated side.
    #[serde(default)]
    pub side: Side,
    /// Measured knee–ankle length [m]; overrides the height regression.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shank_length_m: Option<f64>,
    /// Measured foot length [m]; overrides the height regression.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub foot_length_m: Option<f64>,
}

fn default_height_m() -> f64 {
    1.75
}
fn default_mass_kg() -> f64 {
    75.0
}

impl SubjectConfig {
    pub(crate) fn check(&self, c: &mut Checker) {
        let id_ok = !self.id.trim().is_empty()
            && self.id.len() <= 64
            && self
                .id
                .chars()
                .all(|ch| ch.is_ascii_alphanumeric() || "-_.".contains(ch));
        if !id_ok {
            c.fail(
                "subject.id",
                "1 to 64 characters of A-Z, a-z, 0-9, '-', '_' or '.'",
                format!("{:?}", self.id),
            );
        }
        c.range("subject.height_m", self.height_m, 1.0, 2.3, " m");
        c.range("subject.mass_kg", self.mass_kg, 25.0, 250.0, " kg");
        if let Some(l) = self.shank_length_m {
            c.range("subject.shank_length_m", l, 0.25, 0.65, " m");
        }
        if let Some(l) = self.foot_length_m {
            c.range("subject.foot_length_m", l, 0.15, 0.35, " m");
        }
    }
}

/// `[session]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SessionConfig {
    /// Session length [s]; 0 = until stopped.
    pub duration_s: f64,
    /// Recording path (MCAP). `{subject}` and `{time}` expand; relative paths are relative to
    /// the working directory. An empty string disables recording.
    pub record: String,
}

impl Default for SessionConfig {
    fn default() -> Self {
        Self {
            duration_s: 0.0,
            record: "fesd-{subject}-{time}.mcap".to_string(),
        }
    }
}

impl SessionConfig {
    /// Longest session [s]: 24 h, longer than any FES session; guards against a unit slip
    /// (ms for s).
    pub const MAX_DURATION_S: f64 = 86_400.0;

    pub(crate) fn check(&self, c: &mut Checker) {
        c.range(
            "session.duration_s",
            self.duration_s,
            0.0,
            Self::MAX_DURATION_S,
            " s",
        );
    }
}

/// `[loop]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LoopConfig {
    /// Control loop rate [Hz], 10..=2000.
    pub rate_hz: u32,
}

impl Default for LoopConfig {
    fn default() -> Self {
        Self { rate_hz: 100 }
    }
}

impl LoopConfig {
    pub(crate) fn check(&self, c: &mut Checker) {
        c.range(
            "loop.rate_hz",
            f64::from(self.rate_hz),
            f64::from(RATE_HZ_MIN),
            f64::from(RATE_HZ_MAX),
            " Hz",
        );
    }

    /// Nominal tick period [ns].
    #[must_use]
    pub fn period_ns(&self) -> u64 {
        1_000_000_000 / u64::from(self.rate_hz.max(1))
    }

    /// Nominal tick period [s].
    #[must_use]
    pub fn period_s(&self) -> f64 {
        1.0 / f64::from(self.rate_hz.max(1))
    }
}

/// `[rt]`: real-time thread set-up of `fesd run`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RtConfig {
    /// Refuse to run without SCHED_FIFO and locked memory (true) or run best-effort (false).
    pub required: bool,
    /// SCHED_FIFO priority, 1..=98.
    pub priority: u8,
    /// CPU core the rt thread is pinned to; default: the highest-numbered online core.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cpu: Option<usize>,
    /// The loop latches a fault when it has not completed a tick for longer than this [ms];
    /// stimulation keeps the last approved command through a shorter stall. Unset: the sensor
    /// timeout (`safety.sensor_timeout_ms`). A time, not a tick count, so it means the same at
    /// every loop rate.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stall_fault_ms: Option<f64>,
    /// Hold `/dev/cpu_dma_latency` at 0 while the loop runs.
    pub dma_latency: bool,
    /// Stack the rt thread prefaults and locks [KiB].
    pub stack_kb: usize,
}

impl Default for RtConfig {
    fn default() -> Self {
        Self {
            required: true,
            priority: 80,
            cpu: None,
            stall_fault_ms: None,
            dma_latency: true,
            stack_kb: 512,
        }
    }
}

impl RtConfig {
    pub(crate) fn check(&self, c: &mut Checker) {
        c.range("rt.priority", f64::from(self.priority), 1.0, 98.0, "");
        if let Some(ms) = self.stall_fault_ms {
            c.range(
                "rt.stall_fault_ms",
                ms,
                STALL_FAULT_MIN_MS,
                HARD_STALL_FAULT_MAX_MS,
                " ms",
            );
        }
        c.range("rt.stack_kb", self.stack_kb as f64, 64.0, 16_384.0, " KiB");
        if let Some(cpu) = self.cpu {
            c.range("rt.cpu", cpu as f64, 0.0, 1023.0, "");
        }
    }
}

/// `[telemetry]`: live publishing and recording settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TelemetryConfig {
    /// iceoryx2 instance name: services are `fesd/<instance>/...`.
    pub instance: String,
    /// Publish live state over iceoryx2.
    pub live: bool,
    /// Capacity of each rt → telemetry queue [records].
    pub queue_len: usize,
    /// MCAP chunk compression: `zstd`, `lz4` or `none`.
    pub compression: String,
    /// MCAP chunk size [KiB]; a crash loses at most the chunk being written.
    pub chunk_kb: u64,
    /// Longest time a chunk spans [s]: it closes at this age or at `chunk_kb`, whichever comes
    /// first, so a crash (SIGKILL, power loss after the write-back) loses at most about this
    /// much of the recording at any loop rate.
    pub chunk_max_s: f64,
}

/// Shortest `telemetry.chunk_max_s` [s]: shorter chunks compress poorly and cost a chunk
/// header and index entry every few ticks.
pub const CHUNK_MAX_S_MIN: f64 = 0.05;
/// Longest `telemetry.chunk_max_s` [s].
pub const CHUNK_MAX_S_MAX: f64 = 60.0;

impl Default for TelemetryConfig {
    fn default() -> Self {
        Self {
            instance: "default".to_string(),
            live: true,
            queue_len: 8192,
            compression: "zstd".to_string(),
            chunk_kb: 256,
            chunk_max_s: 1.0,
        }
    }
}

impl TelemetryConfig {
    pub(crate) fn check(&self, c: &mut Checker) {
        let ok = !self.instance.is_empty()
            && self.instance.len() <= 48
            && self
                .instance
                .chars()
                .all(|ch| ch.is_ascii_alphanumeric() || "-_".contains(ch));
        if !ok {
            c.fail(
                "telemetry.instance",
                "1 to 48 characters of A-Z, a-z, 0-9, '-' or '_'",
                format!("{:?}", self.instance),
            );
        }
        c.range(
            "telemetry.queue_len",
            self.queue_len as f64,
            QUEUE_LEN_MIN as f64,
            QUEUE_LEN_MAX as f64,
            " records",
        );
        if !matches!(self.compression.as_str(), "zstd" | "lz4" | "none") {
            c.fail(
                "telemetry.compression",
                "one of \"zstd\", \"lz4\", \"none\"",
                format!("{:?}", self.compression),
            );
        }
        c.range(
            "telemetry.chunk_kb",
            self.chunk_kb as f64,
            4.0,
            65_536.0,
            " KiB",
        );
        c.range(
            "telemetry.chunk_max_s",
            self.chunk_max_s,
            CHUNK_MAX_S_MIN,
            CHUNK_MAX_S_MAX,
            " s",
        );
    }
}
