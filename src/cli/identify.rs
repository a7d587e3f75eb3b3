//! `fesd identify passive RECORDING --config FILE --out OUT.toml` (architecture.md §9,
//! models.md §8.3): parse, run [`crate::identify::identify_passive`], print, write.
//!
//! Exit codes: 2 for input the user must change (another subject, no free swing, too short,
//! unreadable), 1 for a fit that failed its checks (nothing is written) or an output that
//! cannot be written. The output is written through a temporary file and a rename, so an
//! interrupted run leaves either no file or the complete one.

use std::path::{Path, PathBuf};

use clap::{Args, Subcommand};

use super::identify_progress::Progress;
use super::{AppError, ConfigArgs, Outcome, load_config, say};
use crate::config::utc_stamp;
use crate::identify::{ActiveRequest, DEFAULT_MAX_ACTIVE_RMS_DEG, gene_names, identify_active};
use crate::identify::{
    DEFAULT_FIT_S, DEFAULT_MAX_RMS_DEG, DEFAULT_MAX_VALIDATION_RMS_DEG, PassiveRequest,
    PassiveSettings, identify_passive, write_atomic,
};
use crate::optimize::{MogaSettings, Ranking, front_svg, write_front_csv};

/// `fesd identify …`.
#[derive(Debug, Args, Clone)]
pub struct IdentifyArgs {
    /// What to identify.
    #[command(subcommand)]
    pub what: IdentifyWhat,
}

/// The identification problems.
#[derive(Debug, Subcommand, Clone)]
pub enum IdentifyWhat {
    /// J, G, the rest angle and the fuzzy passive model from a pendulum-test recording.
    Passive(PassiveArgs),
    /// The fuzzy active model with activation dynamics from a stim-test recording.
    Active(ActiveArgs),
}

/// Arguments of `identify active`.
#[derive(Debug, Args, Clone)]
pub struct ActiveArgs {
    /// The stimulation-test recording (MCAP), e.g. the `staircase` pattern.
    #[arg(value_name = "RECORDING")]
    pub recording: PathBuf,
    /// Configuration (its subject and passive model, normally `identify passive`'s output).
    #[command(flatten)]
    pub cfg: ConfigArgs,
    /// Output configuration (the given one with the identified `[leg.thesis.active]`).
    #[arg(long, value_name = "OUT.toml")]
    pub out: PathBuf,
    /// The Pareto front as CSV (default: OUT with `.pareto.csv`; the plot beside it, `.svg`).
    #[arg(long, value_name = "FILE")]
    pub front: Option<PathBuf>,
    /// A held-out stimulation test (another pattern) to validate the fit on.
    #[arg(long, value_name = "RECORDING")]
    pub validate: Option<PathBuf>,
    /// Also write `rms_deg`, `validation_rms_deg`, `seconds`, `evaluations` as JSON.
    #[arg(long, value_name = "FILE")]
    pub summary_json: Option<PathBuf>,
    /// MOGA seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// MOGA population.
    #[arg(long, default_value_t = 80)]
    pub population: usize,
    /// MOGA generations.
    #[arg(long, default_value_t = 100)]
    pub generations: usize,
    /// Fonseca–Fleming ranking instead of NSGA-II.
    #[arg(long)]
    pub fonseca_fleming: bool,
    /// A fit or held-out RMS above this fails [deg].
    #[arg(long = "max-rms-deg", value_name = "DEG", default_value_t = DEFAULT_MAX_ACTIVE_RMS_DEG)]
    pub max_rms_deg: f64,
    /// No progress output.
    #[arg(long, short = 'q')]
    pub quiet: bool,
}

/// Arguments of `identify passive`.
#[derive(Debug, Args, Clone)]
pub struct PassiveArgs {
    /// The pendulum-test recording (MCAP).
    #[arg(value_name = "RECORDING")]
    pub recording: PathBuf,
    /// Configuration (its subject and prior).
    #[command(flatten)]
    pub cfg: ConfigArgs,
    /// Output configuration (the given one with the identified `[leg.thesis]`).
    #[arg(long, value_name = "OUT.toml")]
    pub out: PathBuf,
    /// A held-out pendulum test to validate the fit on.
    #[arg(long, value_name = "RECORDING")]
    pub validate: Option<PathBuf>,
    /// Also write `rms_deg`, `validation_rms_deg`, `seconds`, `evaluations` as JSON.
    #[arg(long, value_name = "FILE")]
    pub summary_json: Option<PathBuf>,
    /// GA seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// GA population.
    #[arg(long, default_value_t = PassiveSettings::default().population)]
    pub population: usize,
    /// GA generations.
    #[arg(long, default_value_t = PassiveSettings::default().generations)]
    pub generations: usize,
    /// Longest stretch fitted after the release [s].
    #[arg(long = "fit-s", value_name = "S", default_value_t = DEFAULT_FIT_S)]
    pub fit_s: f64,
    /// A fit with a larger RMS fails [deg].
    #[arg(long = "max-rms-deg", value_name = "DEG", default_value_t = DEFAULT_MAX_RMS_DEG)]
    pub max_rms_deg: f64,
    /// A held-out RMS above this fails [deg].
    #[arg(long = "max-validation-rms-deg", value_name = "DEG", default_value_t = DEFAULT_MAX_VALIDATION_RMS_DEG)]
    pub max_validation_rms_deg: f64,
    /// No progress output.
    #[arg(long, short = 'q')]
    pub quiet: bool,
}

pub(super) fn run(args: &IdentifyArgs) -> Result<Outcome, AppError> {
    match &args.what {
        IdentifyWhat::Passive(a) => passive(a),
        IdentifyWhat::Active(a) => active(a),
    }
}

fn passive(a: &PassiveArgs) -> Result<Outcome, AppError> {
    if !(a.fit_s.is_finite() && a.fit_s > 0.0) || a.population < 2 {
        return Err(AppError::Usage(
            "--fit-s must be positive and --population at least 2".to_string(),
        ));
    }
    let cfg = load_config(&a.cfg, &[])?;
    let req = PassiveRequest {
        config: &cfg,
        recording: &a.recording,
        validate: a.validate.as_deref(),
        settings: PassiveSettings {
            population: a.population,
            generations: a.generations,
            seed: a.seed,
        },
        fit_s: a.fit_s,
        max_rms_deg: a.max_rms_deg,
        max_validation_rms_deg: a.max_validation_rms_deg,
        date: now_stamp(),
    };
    let mut progress = Progress::new("identify passive", a.generations, a.quiet);
    let result = identify_passive(&req, &mut |g| progress.update(&g));
    progress.finish();
    let r = result?;
    write_atomic(&a.out, &r.toml)
        .map_err(|e| AppError::Runtime(format!("cannot write {}: {e}", a.out.display())))?;
    if let Some(path) = &a.summary_json {
        let json = serde_json::json!({
            "rms_deg": r.fit.rms_deg,
            "validation_rms_deg": r.validation.map(|v| v.0),
            "seconds": r.seconds,
            "evaluations": r.fit.evaluations,
        });
        write_atomic(path, &format!("{json}\n"))
            .map_err(|e| AppError::Runtime(format!("cannot write {}: {e}", path.display())))?;
    }
    let m = &r.fit.model;
    say(&format!("release_s: {:.3}", r.swing.release_s));
    say(&format!("fitted_s: {:.2}", r.swing.seconds()));
    say(&format!("rest_deg: {:.3}", m.rest_deg));
    say(&format!("j_kgm2: {:.4}", m.j_kgm2));
    say(&format!("g_nm: {:.3}", m.g_nm));
    say(&format!("k_p_nm: {:.3}", m.k_p_nm));
    say(&format!("evaluations: {}", r.fit.evaluations));
    say(&format!("seconds: {:.2}", r.seconds));
    say(&format!("max_abs_deg: {:.3}", r.fit.max_abs_deg));
    if let Some((rms, max)) = r.validation {
        say(&format!("validation_max_abs_deg: {max:.3}"));
        say(&format!("validation_rms_deg: {rms:.3}"));
    }
    say(&format!("wrote: {}", a.out.display()));
    say(&format!("rms_deg: {:.3}", r.fit.rms_deg));
    Ok(Outcome::Completed)
}

fn now_stamp() -> String {
    let now_s = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    utc_stamp(now_s)
}

fn write(path: &Path, text: &str) -> Result<(), AppError> {
    write_atomic(path, text)
        .map_err(|e| AppError::Runtime(format!("cannot write {}: {e}", path.display())))
}

/// The `--summary-json` object of architecture.md §9.
fn summary_json(
    path: Option<&Path>,
    rms_deg: f64,
    validation: Option<(f64, f64)>,
    seconds: f64,
    evaluations: usize,
) -> Result<(), AppError> {
    let Some(path) = path else { return Ok(()) };
    let json = serde_json::json!({
        "rms_deg": rms_deg,
        "validation_rms_deg": validation.map(|v| v.0),
        "seconds": seconds,
        "evaluations": evaluations,
    });
    write(path, &format!("{json}\n"))
}

fn active(a: &ActiveArgs) -> Result<Outcome, AppError> {
    if a.population < 4 {
        return Err(AppError::Usage(
            "--population must be at least 4".to_string(),
        ));
    }
    let cfg = load_config(&a.cfg, &[])?;
    let ranking = if a.fonseca_fleming {
        Ranking::FonsecaFleming { sigma_share: 0.1 }
    } else {
        Ranking::Nsga2
    };
    let req = ActiveRequest {
        config: &cfg,
        recording: &a.recording,
        validate: a.validate.as_deref(),
        settings: MogaSettings {
            population: a.population,
            generations: a.generations,
            seed: a.seed,
            ranking,
            ..MogaSettings::default()
        },
        max_rms_deg: a.max_rms_deg,
        date: now_stamp(),
    };
    let mut progress = Progress::new("identify active", a.generations, a.quiet);
    let result = identify_active(&req, &mut |g| progress.update(&g));
    progress.finish();
    let r = result?;
    let mut csv = Vec::new();
    write_front_csv(
        &mut csv,
        &["mse_deg2", "weights"],
        &gene_names(),
        &r.fit.front,
    )
    .map_err(|e| AppError::Runtime(format!("Pareto front: {e}")))?;
    let front = a
        .front
        .clone()
        .unwrap_or_else(|| a.out.with_extension("pareto.csv"));
    write(&front, &String::from_utf8_lossy(&csv))?;
    let plot = front.with_extension("svg");
    write(
        &plot,
        &front_svg(["mse_deg2", "weights"], &r.fit.front, Some(r.fit.chosen)),
    )?;
    write(&a.out, &r.toml)?;
    summary_json(
        a.summary_json.as_deref(),
        r.fit.rms_deg,
        r.validation,
        r.seconds,
        r.fit.evaluations,
    )?;
    let act = &r.fit.model.active;
    for (i, ind) in r.fit.front.iter().enumerate() {
        let mark = if i == r.fit.chosen { " (chosen)" } else { "" };
        say(&format!(
            "front {i}: mse_deg2 {:.4}, weights {:.3}{mark}",
            ind.objectives[0], ind.objectives[1]
        ));
    }
    say(&format!("delay_ms: {:.1}", act.delay_s * 1e3));
    say(&format!("t_a_ms: {:.1}", act.t_a_s * 1e3));
    say(&format!("pw_thr_us: {:.1}", act.pw_thr_us));
    say(&format!("pw_sat_us: {:.1}", act.pw_sat_us));
    say(&format!("k_a_nm: {:.2}", act.k_a_nm));
    say(&format!("rules: {}", r.fit.rules));
    say(&format!("evaluations: {}", r.fit.evaluations));
    say(&format!("seconds: {:.2}", r.seconds));
    say(&format!("max_abs_deg: {:.3}", r.fit.max_abs_deg));
    if let Some((rms, max)) = r.validation {
        say(&format!("validation_max_abs_deg: {max:.3}"));
        say(&format!("validation_rms_deg: {rms:.3}"));
    }
    say(&format!("pareto: {}", front.display()));
    say(&format!("pareto_plot: {}", plot.display()));
    say(&format!("wrote: {}", a.out.display()));
    say(&format!("rms_deg: {:.3}", r.fit.rms_deg));
    Ok(Outcome::Completed)
}
