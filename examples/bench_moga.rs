//! fesd's NSGA-II on ZDT1 (30 variables, population 100, 200 generations): one line per
//! seed with the hypervolume to (1.1, 1.1) and the wall time. Run by `scripts/bench-moga`,
//! which puts pymoo's figures beside these.
//!
//!     cargo run --release --example bench_moga -- 1 2 3 4 5

use std::time::Instant;

use fesd::optimize::zdt::Zdt1;
use fesd::optimize::{MogaSettings, hypervolume_2d, moga};

fn main() {
    let seeds: Vec<u64> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let seeds = if seeds.is_empty() { vec![1] } else { seeds };
    for seed in seeds {
        let settings = MogaSettings {
            population: 100,
            generations: 200,
            seed,
            ..MogaSettings::default()
        };
        let t0 = Instant::now();
        let r = moga(&Zdt1::new(30), &settings, &mut |_| {});
        let seconds = t0.elapsed().as_secs_f64();
        let pts: Vec<[f64; 2]> = r
            .front
            .iter()
            .map(|i| [i.objectives[0], i.objectives[1]])
            .collect();
        println!(
            "fesd seed={seed} hv={:.5} seconds={seconds:.4} evaluations={}",
            hypervolume_2d(&pts, [1.1, 1.1]),
            r.evaluations
        );
    }
}
