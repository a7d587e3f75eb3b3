//! P2: the fuzzy active model with activation dynamics from a stimulation test (models.md
//! §8.4), by the multi-objective GA on (prediction error, normalised Σ rule weights).
//!
//! The complete thesis plant (with the passive model of the configuration, normally the P1
//! result) is driven by the **applied** pulse width, current and frequency of every recorded
//! tick and compared with the recorded raw angle. Genes: T_d, T_a, pw_thr, pw_sat, the
//! activation M centre, the three angle centres (each in its own interval, so they stay
//! ordered), the nine consequents, the nine rule weights and K_a. Weights are normalised so
//! that the largest is 1 (models.md §8.1) before the model is used, so f2 = Σ w_i over the
//! unpruned rules cannot be lowered by scaling. The prior (collocated) model seeds the
//! population. One solution is picked from the front by models.md §8.7.

use crate::model::grid_fis::{PRUNE_BELOW, Partition};
use crate::model::thesis::{ThesisModel, ThesisPlant};
use crate::model::{Plant, PlantInput};
use crate::optimize::{
    Gene, GenerationReport, Individual, MogaSettings, Problem, moga, pick_index,
};
use crate::replay::{Recording, RecordingReadError};

use super::passive::DIVERGED_DEG;

/// Bounds of T_d [s], T_a [s], pw_thr [µs], pw_sat [µs] and the activation M centre
/// (models.md §3.4); pw_thr stays below pw_sat by keeping the intervals apart.
const T_D_S: [f64; 2] = [0.01, 0.06];
const T_A_S: [f64; 2] = [0.03, 0.5];
const PW_THR_US: [f64; 2] = [50.0, 240.0];
const PW_SAT_US: [f64; 2] = [250.0, 600.0];
const ACT_M: [f64; 2] = [0.2, 0.8];
/// Angle centre intervals E, I, F [deg] (ordered within [0, 120], models.md §3.4).
const ANGLE_E: [f64; 2] = [0.0, 35.0];
const ANGLE_I: [f64; 2] = [35.0, 80.0];
const ANGLE_F: [f64; 2] = [80.0, 120.0];
/// K_a within this factor range of the prior (models.md §3.4: 0.3–3 × default).
const K_A_FACTOR: [f64; 2] = [0.3, 3.0];
/// Largest integration step of the fit's simulations [s]: a fifth of the cost of the default
/// 1 ms plant step; T_a ≥ 30 ms is resolved by RK4 at this step, and the plant splits a step
/// where the delayed input changes.
pub const FIT_STEP_S: f64 = 0.005;
/// Shortest usable stimulation test [s].
pub const MIN_TEST_S: f64 = 5.0;
const N_HEAD: usize = 8;

/// Why a recording is no usable stimulation test (bad input: exit 2).
#[derive(Debug, thiserror::Error)]
pub enum StimTestError {
    /// A message could not be read.
    #[error("{0}")]
    Read(#[from] RecordingReadError),
    /// Too short.
    #[error(
        "the recording is too short ({seconds:.1} s); a stimulation test needs at least {MIN_TEST_S} s"
    )]
    TooShort {
        /// Its length [s].
        seconds: f64,
    },
    /// Never stimulated.
    #[error("the leg was never stimulated in this recording (use a stim-test recording)")]
    NoStimulation,
    /// Missing angle samples.
    #[error(
        "ticks without a valid angle sample (first at tick {tick}); the recording is too broken to fit"
    )]
    Missing {
        /// The first such tick.
        tick: usize,
    },
}

/// A recorded stimulation test: the applied input and the raw angle of every tick.
#[derive(Debug, Clone, PartialEq)]
pub struct StimSeries {
    /// Tick spacing [s].
    pub dt_s: f64,
    /// Raw angle [deg].
    pub angle_deg: Vec<f64>,
    /// Applied quadriceps input held over each tick.
    pub inputs: Vec<PlantInput>,
}

impl StimSeries {
    /// The series of `rec`, quadriceps in channel slot `slot`.
    pub fn read(rec: &Recording, slot: usize) -> Result<Self, StimTestError> {
        let mut angle_deg = Vec::new();
        let mut inputs = Vec::new();
        for s in rec.states() {
            let s = s?;
            if !s.raw_angle_deg.is_finite() {
                return Err(StimTestError::Missing {
                    tick: angle_deg.len(),
                });
            }
            angle_deg.push(s.raw_angle_deg);
            inputs.push(PlantInput {
                pw_us: f64::from(s.pw_us.get(slot).copied().unwrap_or(0.0)),
                frequency_hz: f64::from(s.frequency_hz),
                current_ma: f64::from(s.current_ma.get(slot).copied().unwrap_or(0.0)),
            });
        }
        let dt_s = 1.0 / f64::from(rec.session().loop_rate_hz.max(1));
        let seconds = angle_deg.len() as f64 * dt_s;
        if seconds < MIN_TEST_S {
            return Err(StimTestError::TooShort { seconds });
        }
        if !inputs.iter().any(|u| u.pw_us > 0.0 && u.current_ma > 0.0) {
            return Err(StimTestError::NoStimulation);
        }
        Ok(Self {
            dt_s,
            angle_deg,
            inputs,
        })
    }
}

/// The angle of `plant` (its model set to `model`) driven by `series` [deg] at every tick;
/// `None` when it diverges.
#[must_use]
pub fn simulate_series(
    plant: &ThesisPlant,
    model: &ThesisModel,
    series: &StimSeries,
    h_max_s: f64,
) -> Option<Vec<f64>> {
    let mut p = plant.clone();
    p.set_model(*model);
    p.reset(series.angle_deg[0].to_radians(), 0.0);
    let mut out = Vec::with_capacity(series.angle_deg.len());
    for u in &series.inputs {
        let q = p.output().q_rad.to_degrees();
        if !(q.is_finite() && (DIVERGED_DEG[0]..=DIVERGED_DEG[1]).contains(&q)) {
            return None;
        }
        out.push(q);
        p.advance(u, series.dt_s, h_max_s);
    }
    Some(out)
}

/// RMS and largest error [deg] of `model` on `series` (∞ when it diverges).
#[must_use]
pub fn active_errors(
    plant: &ThesisPlant,
    model: &ThesisModel,
    series: &StimSeries,
    h_max_s: f64,
) -> (f64, f64) {
    let Some(sim) = simulate_series(plant, model, series, h_max_s) else {
        return (f64::INFINITY, f64::INFINITY);
    };
    let (mut sq, mut max) = (0.0, 0.0f64);
    for (s, m) in sim.iter().zip(&series.angle_deg) {
        sq += (s - m).powi(2);
        max = max.max((s - m).abs());
    }
    ((sq / sim.len() as f64).sqrt(), max)
}

/// f2 of models.md §8.1: Σ of the max-normalised weights, pruned rules counting 0.
#[must_use]
pub fn normalised_weight_sum(w: &[[f64; 3]; 3]) -> f64 {
    w.iter().flatten().filter(|v| **v >= PRUNE_BELOW).sum()
}

/// The MOGA problem.
struct ActiveProblem<'a> {
    base: ThesisModel,
    plant: &'a ThesisPlant,
    series: &'a StimSeries,
    h_max_s: f64,
    genes: Vec<Gene>,
}

impl<'a> ActiveProblem<'a> {
    fn new(
        base: ThesisModel,
        plant: &'a ThesisPlant,
        series: &'a StimSeries,
        h_max_s: f64,
    ) -> Self {
        let k = base.active.k_a_nm;
        let mut genes: Vec<Gene> = [
            T_D_S, T_A_S, PW_THR_US, PW_SAT_US, ACT_M, ANGLE_E, ANGLE_I, ANGLE_F,
        ]
        .iter()
        .map(|b| Gene::real(b[0], b[1]))
        .collect();
        genes.extend(std::iter::repeat_n(Gene::real(0.0, 1.0), 18));
        genes.push(Gene::real(K_A_FACTOR[0] * k, K_A_FACTOR[1] * k));
        Self {
            base,
            plant,
            series,
            h_max_s,
            genes,
        }
    }

    fn decode(&self, x: &[f64]) -> Option<ThesisModel> {
        let mut m = self.base;
        let a = &mut m.active;
        (a.delay_s, a.t_a_s, a.pw_thr_us, a.pw_sat_us) = (x[0], x[1], x[2], x[3]);
        let (alo, ahi) = a.fis.x.universe();
        a.fis.x = Partition::new([0.0, x[4], 1.0], alo, ahi).ok()?;
        let (qlo, qhi) = a.fis.y.universe();
        a.fis.y = Partition::new([x[5], x[6], x[7]], qlo, qhi).ok()?;
        let w_max = x[N_HEAD + 9..N_HEAD + 18]
            .iter()
            .copied()
            .fold(0.0, f64::max);
        if w_max < PRUNE_BELOW {
            return None;
        }
        for r in 0..9 {
            a.fis.table[r / 3][r % 3] = x[N_HEAD + r];
            a.fis.weights[r / 3][r % 3] = x[N_HEAD + 9 + r] / w_max;
        }
        a.k_a_nm = x[N_HEAD + 18];
        Some(m)
    }

    fn encode(m: &ThesisModel) -> Vec<f64> {
        let a = &m.active;
        let mut x = vec![
            a.delay_s,
            a.t_a_s,
            a.pw_thr_us,
            a.pw_sat_us,
            a.fis.x.centres()[1],
        ];
        x.extend(a.fis.y.centres());
        x.extend(a.fis.table.iter().flatten());
        x.extend(a.fis.weights.iter().flatten());
        x.push(a.k_a_nm);
        x
    }
}

impl Problem for ActiveProblem<'_> {
    fn genes(&self) -> &[Gene] {
        &self.genes
    }

    fn objectives(&self) -> usize {
        2
    }

    fn evaluate(&self, x: &[f64], out: &mut [f64]) {
        match self.decode(x) {
            Some(m) => {
                out[0] = active_errors(self.plant, &m, self.series, self.h_max_s)
                    .0
                    .powi(2);
                out[1] = normalised_weight_sum(&m.active.fis.weights);
            }
            None => out.fill(f64::INFINITY),
        }
    }
}

/// A fitted active model.
#[derive(Debug, Clone, PartialEq)]
pub struct ActiveFit {
    /// The model (passive part from the configuration).
    pub model: ThesisModel,
    /// RMS and largest error on the identification set [deg].
    pub rms_deg: f64,
    /// Largest error [deg].
    pub max_abs_deg: f64,
    /// The Pareto front (objectives: MSE [deg²], normalised Σw).
    pub front: Vec<Individual>,
    /// Index of the chosen solution in `front`.
    pub chosen: usize,
    /// Evaluations spent.
    pub evaluations: usize,
    /// Rules left unpruned.
    pub rules: usize,
}

/// Names of the genes, for the front CSV (config keys where one exists).
#[must_use]
pub fn gene_names() -> Vec<String> {
    let mut n: Vec<String> = [
        "delay_s",
        "t_a_s",
        "pw_thr_us",
        "pw_sat_us",
        "activation_centre_m",
        "angle_centre_e_deg",
        "angle_centre_i_deg",
        "angle_centre_f_deg",
    ]
    .iter()
    .map(|s| (*s).to_string())
    .collect();
    n.extend((0..9).map(|r| format!("table_{}_{}", r / 3, r % 3)));
    n.extend((0..9).map(|r| format!("weight_{}_{}", r / 3, r % 3)));
    n.push("k_a_nm".into());
    n
}

/// Fit the active model of `base` on `plant` to `series`; `None` when no solution is finite.
pub fn fit_active(
    plant: &ThesisPlant,
    base: &ThesisModel,
    series: &StimSeries,
    h_max_s: f64,
    settings: &MogaSettings,
    observe: &mut dyn FnMut(GenerationReport),
) -> Option<ActiveFit> {
    let problem = ActiveProblem::new(*base, plant, series, h_max_s);
    let s = MogaSettings {
        seeds: vec![ActiveProblem::encode(base)],
        ..settings.clone()
    };
    let r = moga(&problem, &s, observe);
    let chosen = pick_index(&r.front, 1)?;
    let model = problem.decode(&r.front[chosen].genes)?;
    let (rms_deg, max_abs_deg) = active_errors(plant, &model, series, h_max_s);
    let rules = model
        .active
        .fis
        .weights
        .iter()
        .flatten()
        .filter(|w| **w >= PRUNE_BELOW)
        .count();
    Some(ActiveFit {
        model,
        rms_deg,
        max_abs_deg,
        front: r.front,
        chosen,
        evaluations: r.evaluations,
        rules,
    })
}
