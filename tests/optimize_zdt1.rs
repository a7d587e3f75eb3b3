//! The multi-objective engine cannot silently break: a seeded NSGA-II run on ZDT1 (30
//! variables, population 100, 200 generations) reaches the hypervolume of the reference
//! implementation (pymoo 0.6.2: 0.867–0.868 to (1.1, 1.1)), the Fonseca–Fleming option
//! approaches the true front, the GA minimises, integer genes stay whole, and a run is
//! bit-identical on one thread and on several.

use fesd::optimize::zdt::Zdt1;
use fesd::optimize::{
    GaSettings, Gene, MogaResult, MogaSettings, Problem, Ranking, ga, hypervolume_2d, moga,
};

fn hv(r: &MogaResult) -> f64 {
    let pts: Vec<[f64; 2]> = r
        .front
        .iter()
        .map(|i| [i.objectives[0], i.objectives[1]])
        .collect();
    hypervolume_2d(&pts, [1.1, 1.1])
}

fn zdt1_run(seed: u64, ranking: Ranking) -> MogaResult {
    let s = MogaSettings {
        population: 100,
        generations: 200,
        seed,
        ranking,
        ..MogaSettings::default()
    };
    moga(&Zdt1::new(30), &s, &mut |_| {})
}

#[test]
fn nsga2_on_zdt1_reaches_the_reference_hypervolume() {
    let r = zdt1_run(1, Ranking::Nsga2);
    assert_eq!(r.evaluations, 100 * 201);
    let h = hv(&r);
    assert!(h >= 0.86, "hypervolume {h:.4} < 0.86");
    // Never above the true front's 0.8767.
    assert!(h < 0.877, "hypervolume {h:.4} above the true front's");
}

#[test]
fn fonseca_fleming_ranking_approaches_the_zdt1_front() {
    let h = hv(&zdt1_run(2, Ranking::FonsecaFleming { sigma_share: 0.1 }));
    assert!(h >= 0.80, "hypervolume {h:.4}");
}

#[test]
fn a_run_is_identical_on_one_thread_and_on_several() {
    let s = MogaSettings {
        population: 40,
        generations: 30,
        seed: 7,
        ..MogaSettings::default()
    };
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("pool")
        .install(|| moga(&Zdt1::new(30), &s, &mut |_| {}));
    let four = rayon::ThreadPoolBuilder::new()
        .num_threads(4)
        .build()
        .expect("pool")
        .install(|| moga(&Zdt1::new(30), &s, &mut |_| {}));
    assert_eq!(one, four);
    let other_seed = moga(&Zdt1::new(30), &MogaSettings { seed: 8, ..s }, &mut |_| {});
    assert_ne!(one.front, other_seed.front);
}

/// Sphere around 0.3 with two integer genes that want 3 and −2.
struct Mixed {
    genes: Vec<Gene>,
}

impl Problem for Mixed {
    fn genes(&self) -> &[Gene] {
        &self.genes
    }
    fn objectives(&self) -> usize {
        1
    }
    fn evaluate(&self, x: &[f64], out: &mut [f64]) {
        out[0] = (x[0] - 0.3).powi(2)
            + (x[1] - 0.3).powi(2)
            + (x[2] - 3.0).powi(2)
            + (x[3] + 2.0).powi(2);
    }
}

#[test]
fn the_ga_minimises_with_integer_genes_and_keeps_them_whole() {
    let p = Mixed {
        genes: vec![
            Gene::real(-1.0, 1.0),
            Gene::real(-1.0, 1.0),
            Gene::integer(-10, 10),
            Gene::integer(-10, 10),
        ],
    };
    let mut generations = 0;
    let r = ga(&p, &GaSettings::default(), &mut |g| {
        generations = g.generation
    });
    assert_eq!(generations, 150);
    assert_eq!(r.best.genes[2], 3.0);
    assert_eq!(r.best.genes[3], -2.0);
    assert!(r.best.objectives[0] < 1e-4, "{:?}", r.best);
    assert_eq!(r, ga(&p, &GaSettings::default(), &mut |_| {}));
}

#[test]
fn nan_objectives_count_as_the_worst() {
    struct Nan(Vec<Gene>);
    impl Problem for Nan {
        fn genes(&self) -> &[Gene] {
            &self.0
        }
        fn objectives(&self) -> usize {
            2
        }
        fn evaluate(&self, x: &[f64], out: &mut [f64]) {
            if x[0] > 0.5 {
                out.fill(f64::NAN);
            } else {
                out[0] = x[0];
                out[1] = 1.0 - x[0];
            }
        }
    }
    let s = MogaSettings {
        population: 20,
        generations: 10,
        ..MogaSettings::default()
    };
    let r = moga(&Nan(vec![Gene::real(0.0, 1.0)]), &s, &mut |_| {});
    assert!(
        r.front
            .iter()
            .all(|i| i.genes[0] <= 0.5 && i.objectives[0].is_finite())
    );
}
