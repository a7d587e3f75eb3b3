//! `fesd tune --config FILE --objectives LIST --out DIR [--budget N] [--seed S]`
//! (architecture.md §9, models.md §8.5): run [`crate::tune::tune`], write DIR/pareto.csv (and
//! its plot, DIR/pareto.svg, for two objectives) and DIR/tuned.toml, print the choice.
//!
//! Exit codes: 2 for input the user must change (objective list, controller, a configuration
//! that does not simulate), 1 when no design completed or an output cannot be written. Every
//! output goes through a temporary file and a rename, so an interrupted run leaves no
//! half-written file.

use std::path::PathBuf;

use clap::Args;

use super::identify_progress::Progress;
use super::{AppError, ConfigArgs, Outcome, load_config, say};
use crate::config::utc_stamp;
use crate::identify::write_atomic;
use crate::optimize::{front_svg, write_front_csv};
use crate::tune::{TuneRequest, engine_size, gene_names, parse_objectives, tune};

/// Arguments of `tune`.
#[derive(Debug, Args, Clone)]
pub struct TuneArgs {
    /// Configuration to tune (a `trajectory` controller on the simulated leg).
    #[command(flatten)]
    pub cfg: ConfigArgs,
    /// Objectives, comma-separated: `tracking` or `tracking,energy`.
    #[arg(long, value_name = "LIST")]
    pub objectives: String,
    /// Output directory (pareto.csv, tuned.toml), created if missing.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Designs to evaluate (each on every tuning scenario).
    #[arg(long, value_name = "N", default_value_t = 2000)]
    pub budget: usize,
    /// Engine seed.
    #[arg(long, value_name = "S", default_value_t = 1)]
    pub seed: u64,
    /// No progress output.
    #[arg(long, short = 'q')]
    pub quiet: bool,
}

pub(super) fn run(a: &TuneArgs) -> Result<Outcome, AppError> {
    let objectives = parse_objectives(&a.objectives)?;
    if a.budget < 8 {
        return Err(AppError::Usage("--budget must be at least 8".to_string()));
    }
    let cfg = load_config(&a.cfg, &[])?;
    let req = TuneRequest {
        objectives: objectives.clone(),
        budget: a.budget,
        seed: a.seed,
    };
    let started = std::time::Instant::now();
    let mut progress = Progress::new("tune", engine_size(a.budget).1, a.quiet);
    let result = tune(&cfg, &req, &mut |g| progress.update(&g));
    progress.finish();
    let mut r = result?;
    r.tuned.controller.trajectory.tuning = format!(
        "fesd tune --objectives {} --budget {} --seed {}",
        a.objectives, a.budget, a.seed
    );
    let seconds = started.elapsed().as_secs_f64();
    std::fs::create_dir_all(&a.out)
        .map_err(|e| AppError::Runtime(format!("cannot create {}: {e}", a.out.display())))?;
    let names: Vec<&str> = objectives.iter().map(|o| o.name()).collect();
    let mut csv = Vec::new();
    write_front_csv(&mut csv, &names, &gene_names(), &r.front)
        .map_err(|e| AppError::Runtime(format!("cannot format the front: {e}")))?;
    let write = |name: &str, text: &str| {
        let path = a.out.join(name);
        write_atomic(&path, text)
            .map_err(|e| AppError::Runtime(format!("cannot write {}: {e}", path.display())))
    };
    write("pareto.csv", &String::from_utf8_lossy(&csv))?;
    if let [n1, n2] = names[..] {
        write("pareto.svg", &front_svg([n1, n2], &r.front, Some(r.chosen)))?;
    }
    let command = std::env::args().collect::<Vec<_>>().join(" ");
    let header = format!(
        "# Tuned by fesd tune {} ({}): {command}\n# objectives {}; {} designs in {seconds:.0} s; \
         engine seed {}; the chosen design of {} non-dominated (pareto.csv).\n",
        env!("CARGO_PKG_VERSION"),
        utc_stamp(
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_secs())
        ),
        a.objectives,
        r.evaluations,
        a.seed,
        r.front.len()
    );
    write(
        "tuned.toml",
        &format!("{header}{}", r.tuned.effective_toml()),
    )?;
    say(&format!(
        "tuned {} designs in {seconds:.1} s; {} non-dominated; wrote {}",
        r.evaluations,
        r.front.len(),
        a.out.display()
    ));
    for (o, v) in objectives.iter().zip(&r.front[r.chosen].objectives) {
        say(&format!("{}: {v:.4} {}", o.name(), o.unit()));
    }
    Ok(Outcome::Completed)
}
