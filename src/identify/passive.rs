//! P1: the passive knee from a pendulum test (models.md §8.3): J, G and the fuzzy passive
//! viscoelastic model M_p(θ, θ̇) fitted by the GA to the free swing, θ_rest fixed to the
//! measured rest angle.
//!
//! Genes: J and G (±30 % around the prior), K_p, the four angle MF centres other than the
//! rest one (each in its own disjoint interval, so they stay ordered), the two velocity
//! centres (mirrored about 0) and 24 consequents; the rest cell's consequent is not a gene
//! but −G·cos θ_rest / K_p, so that θ_rest stays an exact equilibrium. The objective is the
//! mean squared error [deg²] between the measured raw angle and the thesis plant (M_a = 0)
//! simulated from the release state. The population is seeded (10 %) with ridge least-squares
//! tables from the passive moment balance M_p = J·θ̈ − G·cos θ at a few (J, G) around the prior.

use crate::model::grid_fis::Partition;
use crate::model::thesis::ThesisModel;
use crate::optimize::{GaSettings, Gene, GenerationReport, Problem, ga};

use super::swing::Swing;

/// Largest integration step of the fit's simulation [s] (RK4; the shank's gravity and
/// end-stop dynamics stay far inside its stability region at this step).
pub const FIT_STEP_S: f64 = 0.01;
/// A simulated angle outside this range has diverged (models.md §8.1) [deg].
pub const DIVERGED_DEG: [f64; 2] = [-30.0, 180.0];
/// J and G are searched within this fraction around the prior (models.md §8.3).
pub const PRIOR_SPAN: f64 = 0.3;
/// Bounds of the passive gain K_p [N·m] (models.md §8.3).
pub const K_P_BOUNDS_NM: [f64; 2] = [2.0, 40.0];
/// A fitted J, G or K_p closer than this share of its range to a bound is "at its bound".
pub const AT_BOUND_SHARE: f64 = 0.005;
/// Ridge weight pulling unvisited consequents towards the default table.
const RIDGE: f64 = 1.0;
/// Distance kept between the rest angle and its neighbouring angle centres [deg].
const CENTRE_GAP_DEG: f64 = 5.0;
/// Gene intervals of the outer angle centres NB and PB, and the inner ones' outer limits [deg].
const NB_DEG: [f64; 2] = [-5.0, 25.0];
const PB_DEG: [f64; 2] = [115.0, 138.0];
/// Velocity centre intervals NS and NB [deg/s] (inside the ±600 deg/s universe).
const VNS_DPS: [f64; 2] = [50.0, 300.0];
const VNB_DPS: [f64; 2] = [300.0, 590.0];
/// The range of rest angles this gene layout supports [deg].
pub const REST_RANGE_DEG: [f64; 2] = [
    NB_DEG[1] + CENTRE_GAP_DEG * 2.0,
    PB_DEG[0] - CENTRE_GAP_DEG * 2.0,
];
/// (J, G) scalings of the least-squares seeds.
const SEED_SCALES: [(f64, f64); 6] = [
    (1.0, 1.0),
    (0.85, 0.85),
    (1.15, 1.15),
    (0.85, 1.0),
    (1.15, 1.0),
    (1.0, 0.85),
];
/// Index of the rest cell (Z angle, Z velocity) in the 5 × 5 table.
const REST_CELL: (usize, usize) = (2, 2);
const N_FIXED: usize = 9;

/// Settings of a passive fit.
#[derive(Debug, Clone, PartialEq)]
pub struct PassiveSettings {
    /// GA population.
    pub population: usize,
    /// GA generations.
    pub generations: usize,
    /// Seed.
    pub seed: u64,
}

impl Default for PassiveSettings {
    fn default() -> Self {
        let ga = GaSettings::default();
        Self {
            population: ga.population,
            generations: ga.generations,
            seed: ga.seed,
        }
    }
}

/// A fitted passive model.
#[derive(Debug, Clone, PartialEq)]
pub struct PassiveFit {
    /// The model (the prior's active part untouched).
    pub model: ThesisModel,
    /// RMS error on the fitted swing [deg].
    pub rms_deg: f64,
    /// Largest error on the fitted swing [deg].
    pub max_abs_deg: f64,
    /// Objective evaluations spent.
    pub evaluations: usize,
    /// Names of the genes that ended at a bound (J, G, K_p).
    pub at_bound: Vec<&'static str>,
}

/// The swing simulated by `model` from the swing's release state, at every sample [deg].
/// `None` when the simulation diverges.
#[must_use]
pub fn simulate_swing(model: &ThesisModel, swing: &Swing) -> Option<Vec<f64>> {
    let n = swing.angle_deg.len();
    let sub = (swing.dt_s / FIT_STEP_S).ceil().max(1.0);
    let h = swing.dt_s / sub;
    let f = |q: f64, qd: f64| (model.gravity_nm(q) + model.passive_nm(q, qd)) / model.j_kgm2;
    let (mut q, mut qd) = (swing.filtered_deg[0].to_radians(), 0.0);
    let (lo, hi) = (DIVERGED_DEG[0].to_radians(), DIVERGED_DEG[1].to_radians());
    let mut out = Vec::with_capacity(n);
    for _ in 0..n {
        out.push(q.to_degrees());
        for _ in 0..sub as usize {
            let (k1q, k1v) = (qd, f(q, qd));
            let (k2q, k2v) = (qd + 0.5 * h * k1v, f(q + 0.5 * h * k1q, qd + 0.5 * h * k1v));
            let (k3q, k3v) = (qd + 0.5 * h * k2v, f(q + 0.5 * h * k2q, qd + 0.5 * h * k2v));
            let (k4q, k4v) = (qd + h * k3v, f(q + h * k3q, qd + h * k3v));
            q += h / 6.0 * (k1q + 2.0 * k2q + 2.0 * k3q + k4q);
            qd += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
        }
        if !(q.is_finite() && (lo..=hi).contains(&q)) {
            return None;
        }
    }
    Some(out)
}

/// RMS and largest error of `model` on `swing` [deg] (∞ when it diverges).
#[must_use]
pub fn errors(model: &ThesisModel, swing: &Swing) -> (f64, f64) {
    let Some(sim) = simulate_swing(model, swing) else {
        return (f64::INFINITY, f64::INFINITY);
    };
    let (mut sq, mut max) = (0.0, 0.0f64);
    for (s, m) in sim.iter().zip(&swing.angle_deg) {
        let e = s - m;
        sq += e * e;
        max = max.max(e.abs());
    }
    ((sq / sim.len() as f64).sqrt(), max)
}

/// The GA problem of one swing.
struct PassiveProblem<'a> {
    base: ThesisModel,
    swing: &'a Swing,
    genes: Vec<Gene>,
}

impl<'a> PassiveProblem<'a> {
    fn new(base: ThesisModel, swing: &'a Swing) -> Self {
        let rest = swing.rest_deg;
        let span = |v: f64| Gene::real(v * (1.0 - PRIOR_SPAN), v * (1.0 + PRIOR_SPAN));
        let mut genes = vec![
            span(base.j_kgm2),
            span(base.g_nm),
            Gene::real(K_P_BOUNDS_NM[0], K_P_BOUNDS_NM[1]),
            Gene::real(NB_DEG[0], NB_DEG[1]),
            Gene::real(NB_DEG[1], rest - CENTRE_GAP_DEG),
            Gene::real(rest + CENTRE_GAP_DEG, PB_DEG[0]),
            Gene::real(PB_DEG[0], PB_DEG[1]),
            Gene::real(VNS_DPS[0], VNS_DPS[1]),
            Gene::real(VNB_DPS[0], VNB_DPS[1]),
        ];
        genes.extend(std::iter::repeat_n(Gene::real(-1.0, 1.0), 24));
        Self { base, swing, genes }
    }

    /// The model of chromosome `x` (`None` if its partitions are degenerate).
    fn decode(&self, x: &[f64]) -> Option<ThesisModel> {
        let rest = self.swing.rest_deg;
        let mut m = self.base;
        (m.j_kgm2, m.g_nm, m.k_p_nm, m.rest_deg) = (x[0], x[1], x[2], rest);
        let (ulo, uhi) = m.passive.x.universe();
        m.passive.x = Partition::new([x[3], x[4], rest, x[5], x[6]], ulo, uhi).ok()?;
        let (vlo, vhi) = m.passive.y.universe();
        m.passive.y = Partition::new([-x[8], -x[7], 0.0, x[7], x[8]], vlo, vhi).ok()?;
        let mut cells = x[N_FIXED..].iter();
        for (i, row) in m.passive.table.iter_mut().enumerate() {
            for (j, y) in row.iter_mut().enumerate() {
                *y = if (i, j) == REST_CELL {
                    rest_consequent(m.g_nm, m.g_a_nm, rest, m.k_p_nm)
                } else {
                    *cells.next()?
                };
            }
        }
        m.passive.weights = [[1.0; 5]; 5];
        Some(m)
    }

    /// The chromosome of `m` (inverse of [`Self::decode`] for the genes).
    fn encode(m: &ThesisModel) -> Vec<f64> {
        let a = m.passive.x.centres();
        let v = m.passive.y.centres();
        let mut x = vec![
            m.j_kgm2, m.g_nm, m.k_p_nm, a[0], a[1], a[3], a[4], v[3], v[4],
        ];
        for (i, row) in m.passive.table.iter().enumerate() {
            for (j, y) in row.iter().enumerate() {
                if (i, j) != REST_CELL {
                    x.push(*y);
                }
            }
        }
        x
    }
}

impl Problem for PassiveProblem<'_> {
    fn genes(&self) -> &[Gene] {
        &self.genes
    }

    fn objectives(&self) -> usize {
        1
    }

    fn evaluate(&self, x: &[f64], out: &mut [f64]) {
        out[0] = self
            .decode(x)
            .map_or(f64::INFINITY, |m| errors(&m, self.swing).0.powi(2));
    }
}

/// The consequent of the rest cell that makes θ_rest an equilibrium (clamped to [−1, 1]).
fn rest_consequent(g_nm: f64, g_a_nm: f64, rest_deg: f64, k_p_nm: f64) -> f64 {
    let q = rest_deg.to_radians();
    (-(g_nm * q.cos() + g_a_nm * q.sin()) / k_p_nm).clamp(-1.0, 1.0)
}

/// The default model placed on the swing: the base with Z = θ_rest and its table.
fn placed(base: &ThesisModel, swing: &Swing) -> Option<ThesisModel> {
    let mut m = *base;
    let mut c = *m.passive.x.centres();
    c[2] = swing.rest_deg;
    c[1] = c[1].clamp(NB_DEG[1], swing.rest_deg - CENTRE_GAP_DEG);
    c[3] = c[3].clamp(swing.rest_deg + CENTRE_GAP_DEG, PB_DEG[0]);
    let (lo, hi) = m.passive.x.universe();
    m.passive.x = Partition::new(c, lo, hi).ok()?;
    m.rest_deg = swing.rest_deg;
    Some(m)
}

/// Ridge least squares of the consequents on the passive moment balance (models.md §8.3).
fn least_squares_table(m: &ThesisModel, swing: &Swing) -> [[f64; 5]; 5] {
    const K: usize = 25;
    let mut a = [[0.0; K]; K];
    let mut b = [0.0; K];
    for k in 0..swing.filtered_deg.len() {
        let q = swing.filtered_deg[k].to_radians();
        let m_p = m.j_kgm2 * swing.accel_dps2[k].to_radians() - m.gravity_nm(q);
        let (i, x0, x1) = m.passive.x.fire(swing.filtered_deg[k]);
        let (j, y0, y1) = m.passive.y.fire(swing.velocity_dps[k]);
        let basis = [
            (i, j, x0 * y0),
            (i + 1, j, x1 * y0),
            (i, j + 1, x0 * y1),
            (i + 1, j + 1, x1 * y1),
        ];
        let cells: Vec<(usize, f64)> = basis
            .iter()
            .filter(|(ii, jj, w)| *w > 0.0 && *ii < 5 && *jj < 5)
            .map(|(ii, jj, w)| (ii * 5 + jj, *w))
            .collect();
        for &(r, wr) in &cells {
            b[r] += wr * m_p / m.k_p_nm;
            for &(c, wc) in &cells {
                a[r][c] += wr * wc;
            }
        }
    }
    for r in 0..K {
        a[r][r] += RIDGE;
        b[r] += RIDGE * m.passive.table[r / 5][r % 5];
    }
    let y = solve(a, b).unwrap_or([0.0; K]);
    let mut t = m.passive.table;
    if y.iter().all(|v| v.is_finite()) {
        for (r, v) in y.iter().enumerate() {
            t[r / 5][r % 5] = v.clamp(-1.0, 1.0);
        }
    }
    t[REST_CELL.0][REST_CELL.1] = rest_consequent(m.g_nm, m.g_a_nm, m.rest_deg, m.k_p_nm);
    t
}

/// Solve `a·x = b` by Gaussian elimination with partial pivoting (`None` if singular).
fn solve<const K: usize>(mut a: [[f64; K]; K], mut b: [f64; K]) -> Option<[f64; K]> {
    for col in 0..K {
        let p = (col..K).max_by(|&r, &s| a[r][col].abs().total_cmp(&a[s][col].abs()))?;
        if a[p][col].abs() < 1e-12 {
            return None;
        }
        a.swap(col, p);
        b.swap(col, p);
        let pivot = a[col];
        for r in col + 1..K {
            let f = a[r][col] / pivot[col];
            for (x, p) in a[r][col..].iter_mut().zip(&pivot[col..]) {
                *x -= f * p;
            }
            b[r] -= f * b[col];
        }
    }
    let mut x = [0.0; K];
    for r in (0..K).rev() {
        let s: f64 = (r + 1..K).map(|c| a[r][c] * x[c]).sum();
        x[r] = (b[r] - s) / a[r][r];
    }
    Some(x)
}

/// Why a passive fit could not run.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum PassiveFitError {
    /// The rest angle leaves no room for the angle partition.
    #[error("the measured rest angle {rest_deg:.1} deg is outside {lo}..{hi} deg; is this a seated pendulum test?", lo = REST_RANGE_DEG[0], hi = REST_RANGE_DEG[1])]
    RestOutOfRange {
        /// Measured rest angle [deg].
        rest_deg: f64,
    },
}

/// Fit the passive model of `base` (the prior) to `swing`.
pub fn fit_passive(
    base: &ThesisModel,
    swing: &Swing,
    s: &PassiveSettings,
    observe: &mut dyn FnMut(GenerationReport),
) -> Result<PassiveFit, PassiveFitError> {
    let rest_deg = swing.rest_deg;
    let placed = placed(base, swing)
        .filter(|_| (REST_RANGE_DEG[0]..=REST_RANGE_DEG[1]).contains(&rest_deg))
        .ok_or(PassiveFitError::RestOutOfRange { rest_deg })?;
    let problem = PassiveProblem::new(placed, swing);
    let seeds: Vec<Vec<f64>> = SEED_SCALES
        .iter()
        .take((s.population / 10).max(1))
        .map(|&(sj, sg)| {
            let mut m = placed;
            m.j_kgm2 *= sj;
            m.g_nm *= sg;
            m.passive.table = least_squares_table(&m, swing);
            PassiveProblem::encode(&m)
        })
        .collect();
    let settings = GaSettings {
        population: s.population,
        generations: s.generations,
        seed: s.seed,
        seeds,
        ..GaSettings::default()
    };
    let r = ga(&problem, &settings, observe);
    let model = problem.decode(&r.best.genes).unwrap_or(placed);
    let (rms_deg, max_abs_deg) = errors(&model, swing);
    let at_bound = ["J", "G", "K_p"]
        .iter()
        .zip(&problem.genes)
        .zip(&r.best.genes)
        .filter(|((_, g), v)| {
            let tol = AT_BOUND_SHARE * (g.hi - g.lo);
            **v <= g.lo + tol || **v >= g.hi - tol
        })
        .map(|((n, _), _)| *n)
        .collect();
    Ok(PassiveFit {
        model,
        rms_deg,
        max_abs_deg,
        evaluations: r.evaluations,
        at_bound,
    })
}
