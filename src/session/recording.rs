//! Where a session's recording goes: THE place a session's recorder is constructed, for
//! `run`, `simulate` and replay alike.
//!
//! `--record FILE` / `--out FILE` replace that file (the user named it); a `session.record`
//! name never replaces one (a `-2`, `-3`, ... suffix is added). A path that cannot be used is
//! found before anything is stimulated.

use std::path::PathBuf;

use crate::telemetry::{McapRecorder, RecorderOpenError, SessionInfo};

use super::plan::SessionPlan;

/// Where to record.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RecordTarget {
    /// The file.
    pub path: PathBuf,
    /// Replace an existing file (an explicit `--record` / `--out`).
    pub overwrite: bool,
}

impl RecordTarget {
    /// The explicit path if given (replaced when it exists), else `session.record` expanded
    /// at `unix_time_s` (never replacing); `None` when recording is off.
    #[must_use]
    pub fn choose(plan: &SessionPlan, explicit: Option<PathBuf>, unix_time_s: u64) -> Option<Self> {
        match explicit {
            Some(path) => Some(Self {
                path,
                overwrite: true,
            }),
            None => plan.record_path(unix_time_s).map(|path| Self {
                path,
                overwrite: false,
            }),
        }
    }
}

/// How the recorded session ran.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RecordedAs {
    /// `run`, `simulate` or `replay`.
    pub mode: &'static str,
    /// `monotonic` or `virtual`.
    pub clock: &'static str,
    /// The drivers actually used (goniometer, stimulator).
    pub devices: (&'static str, &'static str),
    /// The goniometer's sample rate the conditioning was designed for [Hz].
    pub sample_rate_hz: f64,
    /// Session start, wall clock [ns since the Unix epoch].
    pub start_unix_ns: u64,
}

/// Create the MCAP recorder of `plan` at `target`.
pub fn open_recorder(
    plan: &SessionPlan,
    target: &RecordTarget,
    how: &RecordedAs,
) -> Result<McapRecorder, RecorderOpenError> {
    let mut opts = plan.telemetry.recorder;
    opts.overwrite = target.overwrite;
    let info = SessionInfo {
        provenance: &plan.provenance,
        start_unix_ns: how.start_unix_ns,
        mode: how.mode,
        goniometer_kind: how.devices.0,
        stimulator_kind: how.devices.1,
        clock: how.clock,
        sample_rate_hz: how.sample_rate_hz,
    };
    McapRecorder::create(&target.path, &info, &opts)
}

/// Wall-clock now [ns since the Unix epoch] (0 before 1970, saturating far in the future): the
/// origin a session pairs with its monotonic time.
#[must_use]
pub fn unix_now_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX))
}
