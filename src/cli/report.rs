//! `fesd report RECORDING --out FILE.svg|FILE.png [--compare RECORDING2]`: the session page
//! ([`crate::report`]), with its summary also printed. Exit 0 with the figure written; 2 for a
//! file that is not a readable recording or an output name that is neither SVG nor PNG; 1 when
//! drawing or writing fails.

use std::path::{Path, PathBuf};

use clap::Args;

use super::{AppError, say, tell};
use crate::replay::Recording;
use crate::report;
use crate::session::Outcome;

/// Arguments of `report`.
#[derive(Debug, Args, Clone)]
pub struct ReportArgs {
    /// The recording (MCAP) of a session.
    #[arg(value_name = "RECORDING")]
    pub recording: PathBuf,
    /// The figure to write: FILE.svg or FILE.png (A4 portrait).
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// A second recording drawn over the first (replay against recorded, day 1 against day 5).
    #[arg(long, value_name = "RECORDING2")]
    pub compare: Option<PathBuf>,
}

fn open(path: &Path) -> Result<Recording, AppError> {
    let rec = Recording::open(path).map_err(|e| AppError::Input(e.to_string()))?;
    if !rec.is_complete() {
        tell(&format!("warning: {}: {}", path.display(), rec.end()));
    }
    Ok(rec)
}

pub(super) fn run(args: &ReportArgs) -> Result<Outcome, AppError> {
    // The output name is checked before any recording is read.
    report::Format::of(&args.out)?;
    let main = open(&args.recording)?;
    let other = args.compare.as_deref().map(open).transpose()?;
    let mut recordings = vec![&main];
    recordings.extend(other.as_ref());
    for trace in report::write(&recordings, &args.out)? {
        say(&trace.label);
        for line in &trace.summary {
            say(&format!("  {line}"));
        }
    }
    say(&format!("report: {}", args.out.display()));
    Ok(Outcome::Completed)
}
