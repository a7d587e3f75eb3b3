//! The multi-objective GA: NSGA-II (Deb et al. 2002) by default, the thesis's Fonseca &
//! Fleming (1993) ranking as an option (models.md §8.1).
//!
//! NSGA-II: binary tournament on (front, crowding), SBX and polynomial mutation, (μ+λ)
//! survival by fronts and crowding distance. Fonseca–Fleming: rank-based shared fitness,
//! stochastic universal sampling from population ∪ archive, the same variation, generational
//! replacement, and an archive of non-dominated solutions (elitism) truncated by crowding.

use super::rng::{SELECTION_SLOT, Stream};
use super::sort::{crowding, fonseca_fleming_fitness, non_dominated_fronts};
use super::{
    GenerationReport, Individual, Problem, evaluate_all, initial_population, make_feasible, ops,
};

/// How individuals are ranked.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Ranking {
    /// Non-dominated sorting and crowding distance.
    Nsga2,
    /// Fonseca–Fleming rank with fitness sharing of radius `sigma_share` (normalised).
    FonsecaFleming {
        /// Niche radius in normalised objective space (models.md §8.1: 0.1).
        sigma_share: f64,
    },
}

/// Settings of [`moga`] (defaults: models.md §8.1).
#[derive(Debug, Clone, PartialEq)]
pub struct MogaSettings {
    /// Population size (even; rounded up).
    pub population: usize,
    /// Generations after the initial population.
    pub generations: usize,
    /// Run seed.
    pub seed: u64,
    /// Ranking scheme.
    pub ranking: Ranking,
    /// SBX probability per pair.
    pub crossover_p: f64,
    /// SBX distribution index.
    pub crossover_eta: f64,
    /// Polynomial-mutation distribution index.
    pub mutation_eta: f64,
    /// Mutation probability per gene (`None`: 1/n).
    pub mutation_p: Option<f64>,
    /// Chromosomes placed in the initial population (the rest is random).
    pub seeds: Vec<Vec<f64>>,
}

impl Default for MogaSettings {
    fn default() -> Self {
        Self {
            population: 100,
            generations: 150,
            seed: 1,
            ranking: Ranking::Nsga2,
            crossover_p: 0.9,
            crossover_eta: 15.0,
            mutation_eta: 20.0,
            mutation_p: None,
            seeds: Vec::new(),
        }
    }
}

/// What [`moga`] found.
#[derive(Debug, Clone, PartialEq)]
pub struct MogaResult {
    /// The non-dominated solutions, sorted by the first objective then index.
    pub front: Vec<Individual>,
    /// The final population.
    pub population: Vec<Individual>,
    /// Objective evaluations spent.
    pub evaluations: usize,
}

/// Minimise the objectives of `problem`; `observe` hears of every generation.
pub fn moga<P: Problem + ?Sized>(
    problem: &P,
    s: &MogaSettings,
    observe: &mut dyn FnMut(GenerationReport),
) -> MogaResult {
    let n = s.population.max(2).div_ceil(2) * 2;
    let mut pop = evaluate_all(problem, initial_population(problem, s.seed, n, &s.seeds));
    let mut evaluations = n;
    let mut archive: Vec<Individual> = Vec::new();
    for g in 1..=s.generations {
        let offspring = match s.ranking {
            Ranking::Nsga2 => {
                let (front_of, crowd) = front_and_crowding(&pop);
                let better = |a: usize, b: usize| {
                    front_of[a] < front_of[b] || (front_of[a] == front_of[b] && crowd[a] > crowd[b])
                };
                breed(problem, s, g, &pop, n, &mut |rng| {
                    let (a, b) = (rng.index(pop.len()), rng.index(pop.len()));
                    if better(b, a) { b } else { a }
                })
            }
            Ranking::FonsecaFleming { sigma_share } => {
                archive = update_archive(std::mem::take(&mut archive), &pop, n);
                let pool: Vec<Individual> = pop.iter().chain(&archive).cloned().collect();
                let parents = sus(&fonseca_fleming_fitness(&pool, sigma_share), n, s.seed, g);
                let mut next = parents.into_iter();
                breed(problem, s, g, &pool, n, &mut |_| next.next().unwrap_or(0))
            }
        };
        let offspring = evaluate_all(problem, offspring);
        evaluations += offspring.len();
        pop = match s.ranking {
            Ranking::Nsga2 => survive(pop, offspring, n),
            Ranking::FonsecaFleming { .. } => offspring,
        };
        observe(report(g, s.generations, evaluations, &pop));
    }
    if let Ranking::FonsecaFleming { .. } = s.ranking {
        archive = update_archive(archive, &pop, n);
        pop.extend(archive);
    }
    MogaResult {
        front: first_front(&pop),
        population: pop,
        evaluations,
    }
}

fn report(g: usize, gens: usize, evaluations: usize, pop: &[Individual]) -> GenerationReport {
    GenerationReport {
        generation: g,
        generations: gens,
        evaluations,
        best_first: pop
            .iter()
            .map(|i| i.objectives[0])
            .fold(f64::INFINITY, f64::min),
    }
}

/// Front number and crowding distance of every member.
fn front_and_crowding(pop: &[Individual]) -> (Vec<usize>, Vec<f64>) {
    let mut front_of = vec![0; pop.len()];
    let mut crowd = vec![0.0; pop.len()];
    for (k, f) in non_dominated_fronts(pop).iter().enumerate() {
        for (&i, d) in f.iter().zip(crowding(pop, f)) {
            front_of[i] = k;
            crowd[i] = d;
        }
    }
    (front_of, crowd)
}

/// `n` offspring: pair k uses the stream (seed, g, k) for choosing its parents (through
/// `pick`, which the NSGA-II tournament draws from that stream) and for variation.
fn breed<P: Problem + ?Sized>(
    problem: &P,
    s: &MogaSettings,
    g: usize,
    pool: &[Individual],
    n: usize,
    pick: &mut dyn FnMut(&mut Stream) -> usize,
) -> Vec<Vec<f64>> {
    let genes = problem.genes();
    let pm = s.mutation_p.unwrap_or(1.0 / genes.len().max(1) as f64);
    let mut out = Vec::with_capacity(n);
    for k in 0..n / 2 {
        let mut rng = Stream::new(s.seed, g as u64, k as u64);
        let mut a = pool[pick(&mut rng)].genes.clone();
        let mut b = pool[pick(&mut rng)].genes.clone();
        if rng.uniform() < s.crossover_p {
            ops::sbx(&mut a, &mut b, genes, s.crossover_eta, &mut rng);
        }
        for c in [&mut a, &mut b] {
            ops::polynomial_mutation(c, genes, s.mutation_eta, pm, &mut rng);
            make_feasible(problem, c);
        }
        out.push(a);
        out.push(b);
    }
    out
}

/// (μ+λ) survival: whole fronts while they fit, then the most crowded-apart of the next.
fn survive(mut pop: Vec<Individual>, offspring: Vec<Individual>, n: usize) -> Vec<Individual> {
    pop.extend(offspring);
    let mut keep: Vec<usize> = Vec::with_capacity(n);
    for f in non_dominated_fronts(&pop) {
        if keep.len() + f.len() <= n {
            keep.extend(&f);
            continue;
        }
        let d = crowding(&pop, &f);
        let mut order: Vec<usize> = (0..f.len()).collect();
        order.sort_by(|&a, &b| d[b].total_cmp(&d[a]).then(a.cmp(&b)));
        keep.extend(order.iter().take(n - keep.len()).map(|&i| f[i]));
        break;
    }
    let mut slots: Vec<Option<Individual>> = pop.into_iter().map(Some).collect();
    keep.iter().filter_map(|&i| slots[i].take()).collect()
}

/// The non-dominated members of `pop` (duplicates removed), sorted by objectives.
fn first_front(pop: &[Individual]) -> Vec<Individual> {
    let mut front: Vec<Individual> = non_dominated_fronts(pop)
        .first()
        .map(|f| f.iter().map(|&i| pop[i].clone()).collect())
        .unwrap_or_default();
    front.sort_by(|a, b| {
        a.objectives
            .iter()
            .zip(&b.objectives)
            .map(|(x, y)| x.total_cmp(y))
            .find(|o| o.is_ne())
            .unwrap_or(std::cmp::Ordering::Equal)
    });
    front.dedup_by(|a, b| a.objectives == b.objectives);
    front
}

/// The non-dominated solutions of archive ∪ `pop`, at most `cap`, truncated by crowding.
fn update_archive(archive: Vec<Individual>, pop: &[Individual], cap: usize) -> Vec<Individual> {
    let all: Vec<Individual> = archive.into_iter().chain(pop.iter().cloned()).collect();
    let mut front = first_front(&all);
    if front.len() > cap {
        let idx: Vec<usize> = (0..front.len()).collect();
        let d = crowding(&front, &idx);
        let mut order = idx;
        order.sort_by(|&a, &b| d[b].total_cmp(&d[a]).then(a.cmp(&b)));
        order.truncate(cap);
        order.sort_unstable();
        front = order.into_iter().map(|i| front[i].clone()).collect();
    }
    front
}

/// Stochastic universal sampling of `n` indices by `fitness` (one stream per generation).
fn sus(fitness: &[f64], n: usize, seed: u64, g: usize) -> Vec<usize> {
    let total: f64 = fitness.iter().sum();
    let mut rng = Stream::new(seed, g as u64, SELECTION_SLOT);
    if !(total.is_finite() && total > 0.0) {
        return (0..n).map(|_| rng.index(fitness.len())).collect();
    }
    let step = total / n as f64;
    let mut pointer = rng.uniform() * step;
    let (mut i, mut acc) = (0, fitness[0]);
    let mut out = Vec::with_capacity(n);
    for _ in 0..n {
        while pointer > acc && i + 1 < fitness.len() {
            i += 1;
            acc += fitness[i];
        }
        out.push(i);
        pointer += step;
    }
    // Pairs are formed in order; shuffle so that neighbours in fitness order do not always mate.
    for k in (1..out.len()).rev() {
        out.swap(k, rng.index(k + 1));
    }
    out
}
