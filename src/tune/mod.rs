//! Controller tuning in simulation (`fesd tune`, models.md §8.5 P3/P4): the trajectory
//! controller's rule base — the e and ce membership-function peaks, the output singletons, the
//! 25 rule weights — and its scaling (K_e, K_ce, pulse-width offset and span, u_min) searched
//! with the `optimize` engines on the configured simulated leg, fatigue included.
//!
//! Invariants:
//! * **A design is judged on several sessions.** Each evaluation simulates
//!   [`EVAL_DURATION_S`] from each of [`SCENARIOS`] (its own noise seed and initial angle) and
//!   averages the objectives, so a design cannot fit one noise sequence. The seeds are not the
//!   shipped examples' `leg.seed`, which stays held out for the comparison.
//! * **Objectives on the swing, not the ramp-in**: [3·T_n + 2 s, end] (models.md §8.5).
//! * **A faulted or diverged session is the worst design** (+∞), never an error.
//! * **Every gene is a config key.** A design is applied by setting those keys on the given
//!   configuration, so the chosen design is a configuration `fesd simulate` runs as it is and
//!   behaves exactly as evaluated.
//! * Reproducible: the engines are seeded and reduce in index order; the simulations are
//!   deterministic.

use crate::config::{Config, ControllerKind};
use crate::optimize::{self, Gene, GenerationReport, Individual, MogaSettings, Problem};
use crate::rt::TickRecord;
use crate::safety::SupervisorState;
use crate::session::{SessionPlan, leg_plan, natural_swing, simulate};
use crate::telemetry::{RecordSink, RecordWriteError};

/// Simulated length of one evaluation session [s] (models.md §8.5: 60 s).
pub const EVAL_DURATION_S: f64 = 60.0;

/// The sessions each design is evaluated on: (`leg.seed`, initial angle offset from rest
/// [deg]; `None` = the leg's own start). Seeds 101–103 are reserved for tuning; the shipped
/// examples and their check use `leg.seed = 1`.
pub const SCENARIOS: [(u64, Option<f64>); 3] = [(101, None), (102, Some(-15.0)), (103, Some(10.0))];

/// An objective of `fesd tune`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Objective {
    /// RMS tracking error θ_k − θ_ref [deg].
    Tracking,
    /// ∫|M_a| dt of the simulated active moment [N·m·s] (models.md §8.2).
    Energy,
}

impl Objective {
    /// The name on the command line and in the CSV header.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Objective::Tracking => "tracking",
            Objective::Energy => "energy",
        }
    }

    /// Unit of the value, for output lines.
    #[must_use]
    pub fn unit(self) -> &'static str {
        match self {
            Objective::Tracking => "deg",
            Objective::Energy => "N m s",
        }
    }
}

/// Why tuning could not start.
#[derive(Debug, thiserror::Error)]
pub enum TuneError {
    /// An objective list that is empty, repeats a name or names an unknown objective.
    #[error("--objectives: {0}")]
    Objectives(String),
    /// A configuration this tuner does not tune.
    #[error("{0}")]
    Controller(String),
    /// The configuration, as given, cannot be simulated.
    #[error("the configuration cannot be simulated: {0}")]
    Baseline(String),
    /// The search ended without one design that completes a clean session.
    #[error("no tuned design completed a clean simulated session")]
    NoDesign,
}

impl TuneError {
    /// Whether the user must change the input (exit 2) rather than a run failing.
    #[must_use]
    pub fn is_bad_input(&self) -> bool {
        !matches!(self, TuneError::NoDesign)
    }
}

/// Parse `tracking,energy` (comma-separated, each at most once, `tracking` first).
pub fn parse_objectives(list: &str) -> Result<Vec<Objective>, TuneError> {
    let mut out = Vec::new();
    for name in list.split(',').map(str::trim) {
        let o = match name {
            "tracking" => Objective::Tracking,
            "energy" => Objective::Energy,
            "effort" => {
                return Err(TuneError::Objectives(
                    "effort belongs to c2c tuning (models.md §8.6), which this fesd does not do yet; \
                     tune the trajectory controller with tracking or tracking,energy"
                        .to_string(),
                ));
            }
            other => {
                return Err(TuneError::Objectives(format!(
                    "unknown objective {other:?} (expected tracking, energy)"
                )));
            }
        };
        if out.contains(&o) {
            return Err(TuneError::Objectives(format!("{name} given twice")));
        }
        out.push(o);
    }
    if out.first() != Some(&Objective::Tracking) {
        return Err(TuneError::Objectives(
            "the list starts with tracking (the pick keeps tracking within 10 % of the best)"
                .to_string(),
        ));
    }
    Ok(out)
}

/// One tuned parameter: its config key and bounds.
struct GeneKey {
    key: String,
    gene: Gene,
}

/// Bounds of the scalar genes `[lo, hi]`: around the built-in default of models.md §7.3 and the
/// range where the (1+1)-ES of the provisional tuning found its designs.
const K_E_PER_DEG: [f64; 2] = [0.005, 0.1];
const K_CE_PER_DPS: [f64; 2] = [0.0, 0.05];
const PW_OFFSET_US: [f64; 2] = [40.0, 140.0];
const PW_SPAN_US: [f64; 2] = [40.0, 220.0];
const U_MIN: [f64; 2] = [0.0, 0.4];
/// Disjoint bounds per MF peak NB..PB, so the peaks stay strictly ascending without repair.
const CENTRE_BOUNDS: [[f64; 2]; 5] = [
    [-1.0, -0.75],
    [-0.7, -0.2],
    [-0.15, 0.15],
    [0.2, 0.7],
    [0.75, 1.0],
];
/// Disjoint bounds per output singleton Z..VL.
const OUTPUT_BOUNDS: [[f64; 2]; 5] = [
    [0.0, 0.15],
    [0.17, 0.4],
    [0.42, 0.6],
    [0.62, 0.85],
    [0.87, 1.0],
];

/// Index of the first weight gene; genes before it: 5 scalars, 5 + 5 peaks, 5 outputs.
const FIRST_WEIGHT: usize = 20;

fn gene_keys() -> Vec<GeneKey> {
    let k = |key: String, b: [f64; 2]| GeneKey {
        key,
        gene: Gene::real(b[0], b[1]),
    };
    let p = "controller.trajectory";
    let mut v = vec![
        k(format!("{p}.k_e_per_deg"), K_E_PER_DEG),
        k(format!("{p}.k_ce_per_dps"), K_CE_PER_DPS),
        k(format!("{p}.pw_offset_us"), PW_OFFSET_US),
        k(format!("{p}.pw_span_us"), PW_SPAN_US),
        k(format!("{p}.u_min"), U_MIN),
    ];
    for name in ["e_centres", "ce_centres"] {
        for (i, b) in CENTRE_BOUNDS.iter().enumerate() {
            v.push(k(format!("{p}.{name}[{i}]"), *b));
        }
    }
    for (i, b) in OUTPUT_BOUNDS.iter().enumerate() {
        v.push(k(format!("{p}.outputs[{i}]"), *b));
    }
    for r in 0..5 {
        for c in 0..5 {
            v.push(k(format!("{p}.weights[{r}][{c}]"), [0.0, 1.0]));
        }
    }
    v
}

/// The config keys of the tuned parameters, in chromosome order (the CSV header's tail).
#[must_use]
pub fn gene_names() -> Vec<String> {
    gene_keys().into_iter().map(|g| g.key).collect()
}

/// `cfg` with design `x` applied.
#[must_use]
pub fn apply(cfg: &Config, x: &[f64]) -> Config {
    let mut c = cfg.clone();
    let t = &mut c.controller.trajectory;
    t.k_e_per_deg = x[0];
    t.k_ce_per_dps = x[1];
    t.pw_offset_us = x[2];
    t.pw_span_us = x[3];
    t.u_min = x[4];
    t.e_centres = Some(x[5..10].to_vec());
    t.ce_centres = Some(x[10..15].to_vec());
    t.outputs = Some(x[15..20].to_vec());
    t.weights = Some(x[FIRST_WEIGHT..].chunks(5).map(<[f64]>::to_vec).collect());
    c
}

/// The design `cfg` already holds (absent centres, outputs, weights: the built-in's).
fn current_design(cfg: &Config) -> Vec<f64> {
    let t = &cfg.controller.trajectory;
    let centres = [-1.0, -0.5, 0.0, 0.5, 1.0];
    let outputs = [0.0, 0.25, 0.5, 0.75, 1.0];
    let mut x = vec![
        t.k_e_per_deg,
        t.k_ce_per_dps,
        t.pw_offset_us,
        t.pw_span_us,
        t.u_min,
    ];
    x.extend(t.e_centres.clone().unwrap_or(centres.to_vec()));
    x.extend(t.ce_centres.clone().unwrap_or(centres.to_vec()));
    x.extend(t.outputs.clone().unwrap_or(outputs.to_vec()));
    match &t.weights {
        Some(w) => x.extend(w.iter().flatten()),
        None => x.extend([1.0; 25]),
    }
    x
}

/// Sums the objectives' integrands over the evaluation window, storing nothing.
struct Accumulator {
    t0_ns: u64,
    dt_s: f64,
    energy_nms: f64,
    sq_err: f64,
    n: u64,
    diverged: bool,
}

/// Knee angles outside this band mean the simulation diverged (models.md §8.1).
const DIVERGED_DEG: [f64; 2] = [-30.0, 180.0];

impl RecordSink for Accumulator {
    fn write(&mut self, r: &TickRecord) -> Result<(), RecordWriteError> {
        let a = r.knee_angle_deg;
        if !(a.is_finite() && (DIVERGED_DEG[0]..=DIVERGED_DEG[1]).contains(&a)) {
            self.diverged = true;
        }
        if r.t_ns >= self.t0_ns {
            self.energy_nms += r.active_moment_nm.abs() * self.dt_s;
            self.sq_err += (a - r.reference_deg).powi(2);
            self.n += 1;
        }
        Ok(())
    }
}

/// (RMS tracking error [deg], ∫|M_a| dt [N·m·s]) of one simulated session of `cfg`, or
/// `None` if it did not end cleanly.
#[must_use]
pub fn session_figures(cfg: &Config) -> Option<(f64, f64)> {
    let plan = SessionPlan::new(cfg).ok()?;
    let leg = leg_plan(cfg);
    let period_s = natural_swing(cfg, &leg).ok()?.period_s;
    let mut acc = Accumulator {
        t0_ns: ((3.0 * period_s + 2.0) * 1e9) as u64,
        dt_s: cfg.loop_.period_s(),
        energy_nms: 0.0,
        sq_err: 0.0,
        n: 0,
        diverged: false,
    };
    let out = simulate(&plan, &mut acc).ok()?;
    if out.state() != SupervisorState::Stopped || acc.diverged || acc.n == 0 {
        return None;
    }
    Some(((acc.sq_err / acc.n as f64).sqrt(), acc.energy_nms))
}

/// The tuning problem on one configuration.
pub struct TrajectoryProblem {
    /// One configuration per scenario, rest angle and period fixed (computed once).
    scenarios: Vec<Config>,
    genes: Vec<Gene>,
    objectives: Vec<Objective>,
    pw_max_us: f64,
}

impl TrajectoryProblem {
    /// The problem for `cfg` (a trajectory controller on the simulated leg).
    pub fn new(cfg: &Config, objectives: Vec<Objective>) -> Result<Self, TuneError> {
        if cfg.controller.kind != ControllerKind::Trajectory {
            return Err(TuneError::Controller(format!(
                "fesd tune tunes controller.kind = \"trajectory\"; this configuration has {:?}",
                cfg.controller.kind.name()
            )));
        }
        if cfg.controller.fis.is_some() {
            return Err(TuneError::Controller(
                "controller.fis replaces the rule base fesd tune shapes; remove it to tune"
                    .to_string(),
            ));
        }
        let leg = leg_plan(cfg);
        let swing = natural_swing(cfg, &leg).map_err(|e| TuneError::Baseline(e.to_string()))?;
        let scenarios = SCENARIOS
            .iter()
            .map(|&(seed, offset)| {
                let mut c = cfg.clone();
                c.session.duration_s = EVAL_DURATION_S;
                c.leg.seed = seed;
                if let Some(d) = offset {
                    c.leg.initial_angle_deg = Some(swing.rest_deg + d);
                }
                c.controller.trajectory.rest_deg = Some(swing.rest_deg);
                c.controller.trajectory.period_s = Some(swing.period_s);
                c
            })
            .collect();
        Ok(Self {
            scenarios,
            genes: gene_keys().into_iter().map(|g| g.gene).collect(),
            objectives,
            pw_max_us: cfg.safety.pw_max_us,
        })
    }

    /// The mean objectives of design `x` over the scenarios (+∞ if any session failed).
    #[must_use]
    pub fn figures(&self, x: &[f64]) -> Option<(f64, f64)> {
        let (mut rms, mut energy) = (0.0, 0.0);
        for c in &self.scenarios {
            let (r, e) = session_figures(&apply(c, x))?;
            rms += r;
            energy += e;
        }
        let n = self.scenarios.len() as f64;
        Some((rms / n, energy / n))
    }
}

impl Problem for TrajectoryProblem {
    fn genes(&self) -> &[Gene] {
        &self.genes
    }

    fn objectives(&self) -> usize {
        self.objectives.len()
    }

    fn evaluate(&self, x: &[f64], out: &mut [f64]) {
        let figures = self.figures(x);
        for (o, which) in out.iter_mut().zip(&self.objectives) {
            *o = match (figures, which) {
                (Some((rms, _)), Objective::Tracking) => rms,
                (Some((_, e)), Objective::Energy) => e,
                (None, _) => f64::INFINITY,
            };
        }
    }

    /// The largest pulse width a design can ask for stays within `safety.pw_max_us`.
    fn repair(&self, x: &mut [f64]) {
        x[3] = x[3].min(self.pw_max_us - x[2]);
    }
}

/// What [`tune`] is asked.
#[derive(Debug, Clone, PartialEq)]
pub struct TuneRequest {
    /// Objectives, `tracking` first.
    pub objectives: Vec<Objective>,
    /// Designs to evaluate (each on every scenario).
    pub budget: usize,
    /// Engine seed.
    pub seed: u64,
}

/// What [`tune`] found.
#[derive(Debug, Clone)]
pub struct TuneResult {
    /// The non-dominated designs (one for a single objective), by the first objective.
    pub front: Vec<Individual>,
    /// Index of the chosen design in `front` (models.md §8.7).
    pub chosen: usize,
    /// The given configuration with the chosen design.
    pub tuned: Config,
    /// Designs evaluated.
    pub evaluations: usize,
}

/// Population of the engines; fewer when the budget is small (two generations at least).
const POPULATION: usize = 40;

/// (population, generations) that spend about `budget` designs.
#[must_use]
pub fn engine_size(budget: usize) -> (usize, usize) {
    let population = POPULATION.min(budget / 2).max(4);
    (population, (budget / population).saturating_sub(1).max(1))
}

/// Tune `cfg`'s trajectory controller; `observe` hears of every generation.
pub fn tune(
    cfg: &Config,
    req: &TuneRequest,
    observe: &mut dyn FnMut(GenerationReport),
) -> Result<TuneResult, TuneError> {
    let problem = TrajectoryProblem::new(cfg, req.objectives.clone())?;
    let start = current_design(cfg);
    if problem.figures(&start).is_none() {
        return Err(TuneError::Baseline(
            "the configured design does not complete a clean simulated session".to_string(),
        ));
    }
    let (population, generations) = engine_size(req.budget);
    let (front, evaluations) = if req.objectives.len() == 1 {
        let s = optimize::GaSettings {
            population,
            generations,
            seed: req.seed,
            seeds: vec![start],
            ..optimize::GaSettings::default()
        };
        let r = optimize::ga(&problem, &s, observe);
        (vec![r.best], r.evaluations)
    } else {
        let s = MogaSettings {
            population,
            generations,
            seed: req.seed,
            seeds: vec![start],
            ..MogaSettings::default()
        };
        let r = optimize::moga(&problem, &s, observe);
        (r.front, r.evaluations)
    };
    let by = req.objectives.len().saturating_sub(1);
    let chosen = optimize::pick_index(&front, by).ok_or(TuneError::NoDesign)?;
    let tuned = apply(cfg, &front[chosen].genes);
    Ok(TuneResult {
        front,
        chosen,
        tuned,
        evaluations,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn untuned() -> Config {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("config/tune/trajectory-untuned.toml");
        Config::load(&path, &["session.duration_s=20".to_string()]).expect("config loads")
    }

    /// The rule base shaped from the built-in's own peaks and singletons is the built-in one:
    /// the same session, bit for bit.
    #[test]
    fn the_default_design_as_genes_is_the_built_in_controller() {
        let cfg = untuned();
        let as_genes = apply(&cfg, &current_design(&cfg));
        assert!(as_genes.controller.trajectory.e_centres.is_some());
        let a = session_figures(&cfg).expect("clean session");
        let b = session_figures(&as_genes).expect("clean session");
        assert_eq!(a, b);
    }

    /// Moving a peak changes the controller (the shaped rule base is really used).
    #[test]
    fn a_moved_peak_changes_the_session() {
        let cfg = untuned();
        let mut x = current_design(&cfg);
        x[7] = 0.1; // the e Z peak
        x[17] = 0.6; // the M singleton
        let a = session_figures(&cfg).expect("clean session");
        let b = session_figures(&apply(&cfg, &x)).expect("clean session");
        assert_ne!(a, b);
    }

    #[test]
    fn objective_lists() {
        assert_eq!(
            parse_objectives("tracking,energy").expect("valid"),
            [Objective::Tracking, Objective::Energy]
        );
        assert!(parse_objectives("energy").is_err());
        assert!(parse_objectives("tracking,tracking").is_err());
        assert!(parse_objectives("tracking,effort").is_err());
        assert_eq!(gene_names().len(), FIRST_WEIGHT + 25);
    }
}
