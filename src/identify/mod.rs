//! Identification of the subject's knee from recorded tests (models.md §8.3–8.4, §12):
//! `fesd identify passive` fits J, G, θ_rest and the fuzzy passive viscoelastic model to the
//! free swing of a pendulum-test recording (GA); `fesd identify active` fits the fuzzy active
//! model with activation dynamics to a stimulation test (MOGA on prediction error and rule
//! weights), with the passive model of the configuration fixed.
//!
//! Invariants:
//! * Inputs are judged before any fitting: a recording of another subject, without a free
//!   swing, too short or with too many missing samples is refused ([`PassiveError::is_bad_input`]).
//! * A fit that fails its own checks (RMS above its bound, a parameter at its bound, the
//!   held-out RMS above its bound) yields an error and no output text.
//! * The output is the given configuration with `leg.plant = "thesis"` and the identified
//!   `[leg.thesis]` values, checked to load as a configuration before it is returned; writing
//!   goes through a temporary file and a rename ([`write_atomic`]), so an interrupted run
//!   leaves no half-written file.
//! * Reproducible: the GA is seeded and its result does not depend on the thread count.

pub mod active;
mod output;
pub mod passive;
pub mod signal;
pub mod swing;

use std::path::{Path, PathBuf};
use std::time::Instant;

pub use active::{ActiveFit, StimSeries, StimTestError, fit_active, gene_names};
pub use output::{recording_crc32, write_atomic};
pub use passive::{PassiveFit, PassiveFitError, PassiveSettings, fit_passive};
pub use swing::{Swing, SwingError};

use crate::config::Config;
use crate::model::PlantBuildError;
use crate::model::thesis::ThesisModel;
use crate::model::thesis::ThesisPlant;
use crate::optimize::{GenerationReport, MogaSettings};
use crate::replay::{Recording, RecordingOpenError};
use crate::session::leg_plan;

/// Longest stretch of swing fitted after the release [s] (models.md §8.3: record ≥ 10 s).
pub const DEFAULT_FIT_S: f64 = 10.0;
/// Default bound on the fit RMS [deg] (issue 10).
pub const DEFAULT_MAX_RMS_DEG: f64 = 1.0;
/// Default bound on the held-out RMS [deg] (issue 10).
pub const DEFAULT_MAX_VALIDATION_RMS_DEG: f64 = 1.5;

/// Why `identify passive` produced no model.
#[derive(Debug, thiserror::Error)]
pub enum PassiveError {
    /// The recording could not be opened.
    #[error("{0}")]
    Open(#[from] RecordingOpenError),
    /// The recording is of another subject than the configuration.
    #[error("{path}: recorded subject {recorded:?}, but the configuration names {configured:?}")]
    WrongSubject {
        /// Recording.
        path: PathBuf,
        /// Its subject id.
        recorded: String,
        /// The configuration's.
        configured: String,
    },
    /// No usable free swing.
    #[error("{path}: {source}")]
    Swing {
        /// Recording.
        path: PathBuf,
        /// Why.
        source: SwingError,
    },
    /// The fit could not be set up on this swing.
    #[error("{path}: {source}")]
    Setup {
        /// Recording.
        path: PathBuf,
        /// Why.
        source: PassiveFitError,
    },
    /// The configuration's prior model cannot be built.
    #[error("prior model: {0}")]
    Prior(#[from] PlantBuildError),
    /// The fit failed one of its checks; nothing is written.
    #[error("fit check failed: {0}; nothing written")]
    Check(String),
}

impl PassiveError {
    /// True for input the user must change (exit 2); false for a fit that failed (exit 1).
    #[must_use]
    pub fn is_bad_input(&self) -> bool {
        !matches!(self, Self::Check(_))
    }
}

/// What `identify passive` is asked to do.
#[derive(Debug, Clone)]
pub struct PassiveRequest<'a> {
    /// The loaded configuration (its subject and prior; the output is its file's text with
    /// the identified values).
    pub config: &'a Config,
    /// The pendulum-test recording to fit.
    pub recording: &'a Path,
    /// A held-out pendulum test to validate on.
    pub validate: Option<&'a Path>,
    /// GA settings.
    pub settings: PassiveSettings,
    /// Longest fitted stretch after the release [s].
    pub fit_s: f64,
    /// Bound on the fit RMS [deg].
    pub max_rms_deg: f64,
    /// Bound on the held-out RMS [deg].
    pub max_validation_rms_deg: f64,
    /// Wall-clock date for the provenance comment (`YYYY-MM-DDTHH:MM:SSZ`).
    pub date: String,
}

/// What `identify passive` found.
#[derive(Debug, Clone)]
pub struct PassiveReport {
    /// The fit.
    pub fit: PassiveFit,
    /// The fitted swing.
    pub swing: Swing,
    /// RMS and largest error on the held-out swing [deg].
    pub validation: Option<(f64, f64)>,
    /// Wall time of the fit [s].
    pub seconds: f64,
    /// The output configuration text.
    pub toml: String,
}

/// Open `path` and find its free swing, refusing another subject's recording.
fn swing_of(path: &Path, subject: &str, fit_s: f64) -> Result<Swing, PassiveError> {
    let rec = Recording::open(path)?;
    if rec.session().subject_id != subject {
        return Err(PassiveError::WrongSubject {
            path: path.to_path_buf(),
            recorded: rec.session().subject_id.clone(),
            configured: subject.to_string(),
        });
    }
    Swing::find(&rec, fit_s).map_err(|source| PassiveError::Swing {
        path: path.to_path_buf(),
        source,
    })
}

/// Identify the passive model (P1) and compose the output configuration.
pub fn identify_passive(
    req: &PassiveRequest<'_>,
    observe: &mut dyn FnMut(GenerationReport),
) -> Result<PassiveReport, PassiveError> {
    let subject = &req.config.subject.id;
    let swing = swing_of(req.recording, subject, req.fit_s)?;
    let held_out = match req.validate {
        Some(p) => Some(swing_of(p, subject, req.fit_s)?),
        None => None,
    };
    let prior = ThesisModel::from_plan(&leg_plan(req.config))?;
    let t0 = Instant::now();
    let fit = fit_passive(&prior, &swing, &req.settings, observe).map_err(|source| {
        PassiveError::Setup {
            path: req.recording.to_path_buf(),
            source,
        }
    })?;
    let seconds = t0.elapsed().as_secs_f64();
    let validation = held_out.as_ref().map(|h| passive::errors(&fit.model, h));
    check(req, &fit, validation)?;
    let toml = output::passive_toml(req, &fit, &swing, validation)
        .map_err(|e| PassiveError::Check(format!("the output configuration does not load: {e}")))?;
    Ok(PassiveReport {
        fit,
        swing,
        validation,
        seconds,
        toml,
    })
}

/// `value` ≤ `bound`, false for NaN (a fit that produced NaN fails its check).
fn within(value: f64, bound: f64) -> bool {
    value
        .partial_cmp(&bound)
        .is_some_and(std::cmp::Ordering::is_le)
}

/// The fit's own checks (issue 10: RMS bounds, parameters at their bounds).
fn check(
    req: &PassiveRequest<'_>,
    fit: &PassiveFit,
    validation: Option<(f64, f64)>,
) -> Result<(), PassiveError> {
    if !within(fit.rms_deg, req.max_rms_deg) {
        return Err(PassiveError::Check(format!(
            "fit RMS {:.3} deg above the bound {} deg",
            fit.rms_deg, req.max_rms_deg
        )));
    }
    if !fit.at_bound.is_empty() {
        return Err(PassiveError::Check(format!(
            "{} at the bound of its search range (the prior may be wrong for this leg)",
            fit.at_bound.join(", ")
        )));
    }
    if let Some((rms, _)) = validation
        && !within(rms, req.max_validation_rms_deg)
    {
        return Err(PassiveError::Check(format!(
            "held-out RMS {rms:.3} deg above the bound {} deg",
            req.max_validation_rms_deg
        )));
    }
    Ok(())
}

/// Default bound on the held-out RMS of the active model [deg] (issue 10).
pub const DEFAULT_MAX_ACTIVE_RMS_DEG: f64 = 3.0;

/// Why `identify active` produced no model.
#[derive(Debug, thiserror::Error)]
pub enum ActiveError {
    /// The recording could not be opened.
    #[error("{0}")]
    Open(#[from] RecordingOpenError),
    /// The recording is of another subject than the configuration.
    #[error("{path}: recorded subject {recorded:?}, but the configuration names {configured:?}")]
    WrongSubject {
        /// Recording.
        path: PathBuf,
        /// Its subject id.
        recorded: String,
        /// The configuration's.
        configured: String,
    },
    /// No usable stimulation test.
    #[error("{path}: {source}")]
    Series {
        /// Recording.
        path: PathBuf,
        /// Why.
        source: StimTestError,
    },
    /// The configuration's model cannot be built.
    #[error("prior model: {0}")]
    Prior(#[from] PlantBuildError),
    /// The fit failed one of its checks; nothing is written.
    #[error("fit check failed: {0}; nothing written")]
    Check(String),
}

impl ActiveError {
    /// True for input the user must change (exit 2); false for a fit that failed (exit 1).
    #[must_use]
    pub fn is_bad_input(&self) -> bool {
        !matches!(self, Self::Check(_))
    }
}

/// What `identify active` is asked to do.
#[derive(Debug, Clone)]
pub struct ActiveRequest<'a> {
    /// The loaded configuration (its subject, passive model and prior).
    pub config: &'a Config,
    /// The stimulation-test recording to fit.
    pub recording: &'a Path,
    /// A held-out stimulation test (another pattern) to validate on.
    pub validate: Option<&'a Path>,
    /// MOGA settings.
    pub settings: MogaSettings,
    /// Bound on the fit and held-out RMS [deg].
    pub max_rms_deg: f64,
    /// Wall-clock date for the provenance comment.
    pub date: String,
}

/// What `identify active` found.
#[derive(Debug, Clone)]
pub struct ActiveReport {
    /// The fit and its front.
    pub fit: ActiveFit,
    /// RMS and largest error on the held-out test [deg].
    pub validation: Option<(f64, f64)>,
    /// Wall time of the fit [s].
    pub seconds: f64,
    /// The output configuration text.
    pub toml: String,
}

fn series_of(path: &Path, cfg: &Config) -> Result<StimSeries, ActiveError> {
    let rec = Recording::open(path)?;
    if rec.session().subject_id != cfg.subject.id {
        return Err(ActiveError::WrongSubject {
            path: path.to_path_buf(),
            recorded: rec.session().subject_id.clone(),
            configured: cfg.subject.id.clone(),
        });
    }
    StimSeries::read(&rec, cfg.quadriceps_slot()).map_err(|source| ActiveError::Series {
        path: path.to_path_buf(),
        source,
    })
}

/// Identify the active model (P2) and compose the output configuration.
pub fn identify_active(
    req: &ActiveRequest<'_>,
    observe: &mut dyn FnMut(GenerationReport),
) -> Result<ActiveReport, ActiveError> {
    let series = series_of(req.recording, req.config)?;
    let held_out = match req.validate {
        Some(p) => Some(series_of(p, req.config)?),
        None => None,
    };
    let plan = leg_plan(req.config);
    let plant = ThesisPlant::new(&plan)?;
    let base = *plant.model();
    let h_max_s = (plan.leg.step_ms * 1e-3).max(active::FIT_STEP_S);
    let t0 = Instant::now();
    let fit = fit_active(&plant, &base, &series, h_max_s, &req.settings, observe)
        .ok_or_else(|| ActiveError::Check("no solution simulated without diverging".into()))?;
    let seconds = t0.elapsed().as_secs_f64();
    let validation = held_out
        .as_ref()
        .map(|h| active::active_errors(&plant, &fit.model, h, h_max_s));
    if !within(fit.rms_deg, req.max_rms_deg) {
        return Err(ActiveError::Check(format!(
            "fit RMS {:.3} deg above the bound {} deg",
            fit.rms_deg, req.max_rms_deg
        )));
    }
    if let Some((rms, _)) = validation
        && !within(rms, req.max_rms_deg)
    {
        return Err(ActiveError::Check(format!(
            "held-out RMS {rms:.3} deg above the bound {} deg",
            req.max_rms_deg
        )));
    }
    let toml = output::active_toml(req, &fit, validation)
        .map_err(|e| ActiveError::Check(format!("the output configuration does not load: {e}")))?;
    Ok(ActiveReport {
        fit,
        validation,
        seconds,
        toml,
    })
}
