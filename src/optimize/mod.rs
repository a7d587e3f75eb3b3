//! Optimisation engines (models.md §8.1): a real-coded single-objective GA and a
//! multi-objective GA (NSGA-II by default, the Fonseca–Fleming ranking of the thesis as an
//! option), over box-bounded genes, some of them integer.
//!
//! This room knows nothing of knees: a caller describes a [`Problem`] (genes, objective count,
//! evaluation) and gets back the population, the non-dominated front and the evaluation count.
//! It is the lowest layer and imports no other room.
//!
//! Invariants:
//! * **Reproducible whatever the thread count.** Every random decision comes from a stream
//!   named by (seed, generation, slot) ([`rng::Stream`]); evaluations run in parallel (rayon)
//!   into their own slots and every reduction (sorting, selection, survival) runs afterwards
//!   in index order with stable tie-breaks. The same seed gives bit-identical results on one
//!   core or many.
//! * **Genes stay feasible.** After initialisation and every variation a gene is clamped to
//!   its bounds, an integer gene is rounded, then [`Problem::repair`] runs (e.g. sorting
//!   ordered membership-function centres).
//! * **A failed evaluation is the worst, not an error.** A NaN objective counts as +∞
//!   (models.md §8.1: a diverging simulation gets +∞ objectives).
//! * All objectives are minimised.
//!
//! Progress goes to a caller-supplied observer once per generation; this room prints nothing.

mod ga;
mod moga;
mod ops;
mod sort;

pub mod front;
pub mod rng;
pub mod zdt;

pub use front::{front_svg, hypervolume_2d, pick_index, write_front_csv};
pub use ga::{GaResult, GaSettings, ga};
pub use moga::{MogaResult, MogaSettings, Ranking, moga};
pub use sort::{dominates, non_dominated_fronts};

/// One gene: its bounds and whether it takes whole values only.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gene {
    /// Lower bound (inclusive).
    pub lo: f64,
    /// Upper bound (inclusive), ≥ `lo`.
    pub hi: f64,
    /// Whole values only (rounded after every variation).
    pub integer: bool,
}

impl Gene {
    /// A real gene on `[lo, hi]`.
    #[must_use]
    pub const fn real(lo: f64, hi: f64) -> Self {
        Self {
            lo,
            hi,
            integer: false,
        }
    }

    /// An integer gene on `[lo, hi]`.
    #[must_use]
    pub const fn integer(lo: i64, hi: i64) -> Self {
        Self {
            lo: lo as f64,
            hi: hi as f64,
            integer: true,
        }
    }

    /// `x` made feasible: clamped to the bounds (NaN becomes `lo`), rounded if integer.
    #[must_use]
    pub fn feasible(&self, x: f64) -> f64 {
        let x = if x.is_nan() {
            self.lo
        } else {
            x.clamp(self.lo, self.hi)
        };
        if self.integer {
            x.round().clamp(self.lo, self.hi)
        } else {
            x
        }
    }
}

/// What the engines optimise. Evaluations run concurrently, hence `Sync`.
pub trait Problem: Sync {
    /// The genes, in chromosome order.
    fn genes(&self) -> &[Gene];
    /// The number of objectives (1 for [`ga`]).
    fn objectives(&self) -> usize;
    /// Write the objectives of chromosome `x` into `out` (length [`Problem::objectives`]).
    fn evaluate(&self, x: &[f64], out: &mut [f64]);
    /// Restore structural constraints after variation (default: nothing).
    fn repair(&self, _x: &mut [f64]) {}
}

/// One evaluated chromosome.
#[derive(Debug, Clone, PartialEq)]
pub struct Individual {
    /// Gene values.
    pub genes: Vec<f64>,
    /// Objective values (NaN already replaced by +∞).
    pub objectives: Vec<f64>,
}

/// Reported to the observer after each generation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GenerationReport {
    /// Generations done (1-based).
    pub generation: usize,
    /// Generations planned.
    pub generations: usize,
    /// Evaluations so far.
    pub evaluations: usize,
    /// The best value of the first objective in the population.
    pub best_first: f64,
}

/// Make `x` feasible for `problem` (bounds, integers, repair).
pub(crate) fn make_feasible<P: Problem + ?Sized>(problem: &P, x: &mut [f64]) {
    for (v, g) in x.iter_mut().zip(problem.genes()) {
        *v = g.feasible(*v);
    }
    problem.repair(x);
    for (v, g) in x.iter_mut().zip(problem.genes()) {
        *v = g.feasible(*v);
    }
}

/// Evaluate every chromosome in parallel; objectives come back in chromosome order.
pub(crate) fn evaluate_all<P: Problem + ?Sized>(
    problem: &P,
    chromosomes: Vec<Vec<f64>>,
) -> Vec<Individual> {
    use rayon::prelude::*;
    let m = problem.objectives();
    chromosomes
        .into_par_iter()
        .map(|genes| {
            let mut objectives = vec![f64::INFINITY; m];
            problem.evaluate(&genes, &mut objectives);
            for o in &mut objectives {
                if o.is_nan() {
                    *o = f64::INFINITY;
                }
            }
            Individual { genes, objectives }
        })
        .collect()
}

/// A uniformly random feasible chromosome from `rng`.
pub(crate) fn random_chromosome<P: Problem + ?Sized>(
    problem: &P,
    rng: &mut rng::Stream,
) -> Vec<f64> {
    let mut x: Vec<f64> = problem
        .genes()
        .iter()
        .map(|g| g.lo + rng.uniform() * (g.hi - g.lo))
        .collect();
    make_feasible(problem, &mut x);
    x
}

/// The initial population: the caller's seeds (made feasible, at most `size`) then random
/// chromosomes, each from its own stream of generation 0.
pub(crate) fn initial_population<P: Problem + ?Sized>(
    problem: &P,
    seed: u64,
    size: usize,
    seeds: &[Vec<f64>],
) -> Vec<Vec<f64>> {
    (0..size)
        .map(|i| match seeds.get(i) {
            Some(s) if s.len() == problem.genes().len() => {
                let mut x = s.clone();
                make_feasible(problem, &mut x);
                x
            }
            _ => random_chromosome(problem, &mut rng::Stream::new(seed, 0, i as u64)),
        })
        .collect()
}
