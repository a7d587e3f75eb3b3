//! The single-objective real-coded GA of models.md §8.1 (thesis Ch. 3, Fig. 3.5): tournament
//! selection, elitism, BLX-α crossover and Gaussian mutation.

use super::rng::Stream;
use super::{
    GenerationReport, Individual, Problem, evaluate_all, initial_population, make_feasible, ops,
};

/// Settings of [`ga`] (defaults: models.md §8.1).
#[derive(Debug, Clone, PartialEq)]
pub struct GaSettings {
    /// Population size.
    pub population: usize,
    /// Generations after the initial population.
    pub generations: usize,
    /// Run seed.
    pub seed: u64,
    /// Tournament size.
    pub tournament: usize,
    /// The best this many pass unchanged to the next generation.
    pub elitism: usize,
    /// BLX crossover probability per pair.
    pub crossover_p: f64,
    /// BLX α.
    pub blx_alpha: f64,
    /// Gaussian mutation σ as a fraction of each gene's range.
    pub mutation_sigma: f64,
    /// Mutation probability per gene (`None`: 1/n).
    pub mutation_p: Option<f64>,
    /// Chromosomes placed in the initial population (the rest is random).
    pub seeds: Vec<Vec<f64>>,
}

impl Default for GaSettings {
    fn default() -> Self {
        Self {
            population: 60,
            generations: 150,
            seed: 1,
            tournament: 2,
            elitism: 2,
            crossover_p: 0.8,
            blx_alpha: 0.5,
            mutation_sigma: 0.1,
            mutation_p: None,
            seeds: Vec::new(),
        }
    }
}

/// What [`ga`] found.
#[derive(Debug, Clone, PartialEq)]
pub struct GaResult {
    /// The best individual seen.
    pub best: Individual,
    /// Objective evaluations spent.
    pub evaluations: usize,
}

/// Minimise the first objective of `problem`.
pub fn ga<P: Problem + ?Sized>(
    problem: &P,
    s: &GaSettings,
    observe: &mut dyn FnMut(GenerationReport),
) -> GaResult {
    let n = s.population.max(2);
    let mut pop = evaluate_all(problem, initial_population(problem, s.seed, n, &s.seeds));
    let mut evaluations = n;
    sort_by_fitness(&mut pop);
    for g in 1..=s.generations {
        let elite = s.elitism.min(n);
        let children = breed(problem, s, g, &pop, n - elite);
        let mut next: Vec<Individual> = pop[..elite].to_vec();
        evaluations += children.len();
        next.extend(evaluate_all(problem, children));
        sort_by_fitness(&mut next);
        pop = next;
        observe(GenerationReport {
            generation: g,
            generations: s.generations,
            evaluations,
            best_first: pop[0].objectives[0],
        });
    }
    GaResult {
        best: pop.swap_remove(0),
        evaluations,
    }
}

/// Stable sort by the first objective (index order breaks ties).
fn sort_by_fitness(pop: &mut [Individual]) {
    pop.sort_by(|a, b| a.objectives[0].total_cmp(&b.objectives[0]));
}

/// `count` children; pair k draws from the stream (seed, g, k). `pop` is sorted best first,
/// so a tournament is the smallest of its random indices.
fn breed<P: Problem + ?Sized>(
    problem: &P,
    s: &GaSettings,
    g: usize,
    pop: &[Individual],
    count: usize,
) -> Vec<Vec<f64>> {
    let genes = problem.genes();
    let pm = s.mutation_p.unwrap_or(1.0 / genes.len().max(1) as f64);
    let tournament = |rng: &mut Stream| {
        (0..s.tournament.max(1))
            .map(|_| rng.index(pop.len()))
            .min()
            .unwrap_or(0)
    };
    let mut out = Vec::with_capacity(count + 1);
    let mut k = 0u64;
    while out.len() < count {
        let mut rng = Stream::new(s.seed, g as u64, k);
        k += 1;
        let mut a = pop[tournament(&mut rng)].genes.clone();
        let mut b = pop[tournament(&mut rng)].genes.clone();
        if rng.uniform() < s.crossover_p {
            ops::blx(&mut a, &mut b, genes, s.blx_alpha, &mut rng);
        }
        for c in [&mut a, &mut b] {
            ops::gaussian_mutation(c, genes, s.mutation_sigma, pm, &mut rng);
            make_feasible(problem, c);
        }
        out.push(a);
        out.push(b);
    }
    out.truncate(count);
    out
}
