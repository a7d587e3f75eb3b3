//! Progress of a long optimisation: a bar on a terminal (indicatif), a plain line every
//! tenth of the run otherwise (logs, CI), nothing with `--quiet`. Always on stderr.

use std::io::IsTerminal as _;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use crate::optimize::GenerationReport;

/// Plain lines: one per this share of the run.
const PLAIN_STEPS: usize = 10;

/// The progress of one run.
pub(super) enum Progress {
    /// Nothing shown.
    Quiet,
    /// A bar on a terminal.
    Bar(ProgressBar),
    /// Plain lines.
    Lines {
        /// What runs.
        label: &'static str,
        /// Generations between two lines.
        every: usize,
    },
}

impl Progress {
    /// Progress for `generations` generations of `label`.
    pub(super) fn new(label: &'static str, generations: usize, quiet: bool) -> Self {
        if quiet {
            return Self::Quiet;
        }
        if std::io::stderr().is_terminal() {
            let bar = ProgressBar::with_draw_target(
                Some(generations as u64),
                ProgressDrawTarget::stderr(),
            );
            if let Ok(style) = ProgressStyle::with_template(
                "{prefix} [{bar:30}] {pos}/{len} gen {msg} ({elapsed})",
            ) {
                bar.set_style(style.progress_chars("=> "));
            }
            bar.set_prefix(label);
            return Self::Bar(bar);
        }
        Self::Lines {
            label,
            every: generations.div_ceil(PLAIN_STEPS).max(1),
        }
    }

    /// One generation done.
    pub(super) fn update(&mut self, g: &GenerationReport) {
        match self {
            Self::Quiet => {}
            Self::Bar(bar) => {
                bar.set_position(g.generation as u64);
                bar.set_message(format!("best {:.4}", g.best_first));
            }
            Self::Lines { label, every } => {
                if g.generation.is_multiple_of(*every) || g.generation == g.generations {
                    super::tell(&format!(
                        "{label}: generation {}/{}, {} evaluations, best {:.4}",
                        g.generation, g.generations, g.evaluations, g.best_first
                    ));
                }
            }
        }
    }

    /// The run ended.
    pub(super) fn finish(&self) {
        if let Self::Bar(bar) = self {
            bar.finish_and_clear();
        }
    }
}
