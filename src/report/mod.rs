//! `fesd report`: the page a clinician prints after a session — knee angle with the target or
//! reference and the per-cycle extension peaks, pulse width and burst timing, the fatigue trend,
//! the supervisor's events on the time axis, and the session summary in words; with a second
//! recording, both overlaid (replay against recorded, day 1 against day 5).
//!
//! SVG or PNG by the output's extension, from one drawing code. No system library is needed:
//! the text is set with the embedded DejaVu Sans (licence in `src/report/fonts/LICENSE`). The
//! recording is read once and reduced while it streams by ([`data`]), so a long session costs
//! no more memory than a short one. The output is written to a temporary file beside the
//! target and renamed into place: an interrupted report leaves no half-written figure.

mod data;
mod draw;

use std::path::{Path, PathBuf};

use plotters::prelude::*;

use crate::replay::Recording;

pub use data::{MAX_BUCKETS, SETTLING_CYCLES, Trace};
pub use draw::PAGE_PX;

/// The embedded font (DejaVu Sans, Bitstream Vera licence).
static FONT_TTF: &[u8] = include_bytes!("fonts/DejaVuSans.ttf");

/// Why a report could not be made.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// The output's extension is neither `.svg` nor `.png`.
    #[error("{}: the report is SVG or PNG; name the file *.svg or *.png", path.display())]
    Format {
        /// The output path.
        path: PathBuf,
    },
    /// A recording's per-tick messages could not be read.
    #[error("cannot read {}: {reason}", path.display())]
    Read {
        /// The recording.
        path: PathBuf,
        /// What went wrong.
        reason: String,
    },
    /// A recording holds no tick.
    #[error("{} holds no tick of a session; nothing to plot", path.display())]
    NoTicks {
        /// The recording.
        path: PathBuf,
    },
    /// Drawing failed.
    #[error("cannot draw the report: {0}")]
    Draw(String),
    /// The figure could not be written.
    #[error("cannot write {}: {reason}", path.display())]
    Write {
        /// The output path.
        path: PathBuf,
        /// The operating system's reason.
        reason: String,
    },
}

/// The figure formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// Scalable vector graphics.
    Svg,
    /// Portable network graphics, A4 at 150 dpi.
    Png,
}

impl Format {
    /// The format `path`'s extension names.
    pub fn of(path: &Path) -> Result<Self, ReportError> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        match ext.as_deref() {
            Some("svg") => Ok(Format::Svg),
            Some("png") => Ok(Format::Png),
            _ => Err(ReportError::Format {
                path: path.to_path_buf(),
            }),
        }
    }
}

fn register_font() -> Result<(), ReportError> {
    plotters::style::register_font(draw::FONT, FontStyle::Normal, FONT_TTF)
        .map_err(|_| ReportError::Draw("the embedded font does not load".to_string()))
}

/// The label of a recording in legends: its file name.
#[must_use]
pub fn label_of(rec: &Recording) -> String {
    rec.path().file_name().map_or_else(
        || rec.path().display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    )
}

/// Draw the report of `recordings` (the session, then optionally the one to compare it with)
/// into `out`.
pub fn write(recordings: &[&Recording], out: &Path) -> Result<Vec<Trace>, ReportError> {
    let format = Format::of(out)?;
    register_font()?;
    let traces = recordings
        .iter()
        .map(|r| Trace::read(r, &label_of(r)))
        .collect::<Result<Vec<_>, _>>()?;
    let dir = out
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    if !dir.is_dir() {
        return Err(ReportError::Write {
            path: out.to_path_buf(),
            reason: format!("the directory {} does not exist", dir.display()),
        });
    }
    let tmp = temporary_beside(out);
    let drawn = match format {
        Format::Svg => {
            let root = SVGBackend::new(&tmp, PAGE_PX).into_drawing_area();
            draw::page(&root, &traces)
        }
        Format::Png => {
            let root = BitMapBackend::new(&tmp, PAGE_PX).into_drawing_area();
            draw::page(&root, &traces)
        }
    };
    if let Err(e) = drawn {
        let _ = std::fs::remove_file(&tmp);
        return Err(ReportError::Draw(e));
    }
    std::fs::rename(&tmp, out).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        ReportError::Write {
            path: out.to_path_buf(),
            reason: e.to_string(),
        }
    })?;
    Ok(traces)
}

/// `DIR/.NAME.tmp-PID` for `DIR/NAME`: same directory, so the rename is atomic.
fn temporary_beside(out: &Path) -> PathBuf {
    let name = out
        .file_name()
        .map_or_else(|| "report".into(), |n| n.to_string_lossy().into_owned());
    let ext = out.extension().and_then(|e| e.to_str()).unwrap_or("svg");
    out.with_file_name(format!(".{name}.tmp-{}.{ext}", std::process::id()))
}
