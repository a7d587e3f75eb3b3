//! The thesis plant's fast grid FIS (src/model/grid_fis.rs) against the general fuzzy engine
//! (src/fuzzy): the same partitions, consequents and weights built with `FisBuilder` (product
//! AND, Sugeno order 0, weighted average, shoulders at the ends, inputs clamped, pruning below
//! 0.05, fallback 0) must give the same output everywhere — for the thesis plant's own passive
//! (5 × 5) and active (3 × 3) rule bases and for seeded random systems.

use std::path::Path;

use fesd::config::Config;
use fesd::fuzzy::{AndMethod, Fis, FisBuilder, FisScratch, WeightedDefuzz};
use fesd::model::ThesisModel;
use fesd::model::grid_fis::{GridFis, Partition};
use fesd::session::leg_plan;
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{Rng, SeedableRng};

/// The general-engine twin of `g`.
fn twin<const NX: usize, const NY: usize>(g: &GridFis<NX, NY>) -> Fis {
    let names_x: Vec<String> = (0..NX).map(|i| format!("x{i}")).collect();
    let names_y: Vec<String> = (0..NY).map(|j| format!("y{j}")).collect();
    let names_z: Vec<String> = (0..NX * NY).map(|k| format!("z{k}")).collect();
    let nx: Vec<&str> = names_x.iter().map(String::as_str).collect();
    let ny: Vec<&str> = names_y.iter().map(String::as_str).collect();
    let nz: Vec<&str> = names_z.iter().map(String::as_str).collect();
    let values: Vec<f64> = g.table.iter().flatten().copied().collect();
    let (lo, hi) = values
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    let mut b = FisBuilder::new("twin");
    b.and_method(AndMethod::Prod);
    let x = b.input_partition("x", g.x.universe(), &nx, g.x.centres());
    let y = b.input_partition("y", g.y.universe(), &ny, g.y.centres());
    let z = b.singleton_output(
        "z",
        (lo - 1.0, hi + 1.0),
        &nz,
        &values,
        WeightedDefuzz::WtAver,
    );
    b.fallback(z, 0.0);
    let terms: Vec<usize> = (0..NX * NY).collect();
    let weights: Vec<f64> = g.weights.iter().flatten().copied().collect();
    b.grid_rules(x, y, z, &terms, Some(&weights));
    b.build().expect("twin builds")
}

fn compare<const NX: usize, const NY: usize>(
    g: &GridFis<NX, NY>,
    rng: &mut ChaCha8Rng,
    points: usize,
) -> f64 {
    let fis = twin(g);
    let mut scratch = FisScratch::new(&fis);
    let mut out = [0.0];
    let (x0, x1) = g.x.universe();
    let (y0, y1) = g.y.universe();
    let mut worst: f64 = 0.0;
    let mut uniform =
        |lo: f64, hi: f64| lo + (hi - lo) * (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
    for k in 0..points {
        // Random points, 20 % beyond the universes (clamping), and the MF centres exactly.
        let (x, y) = if k < NX * NY {
            (g.x.centres()[k / NY], g.y.centres()[k % NY])
        } else {
            let wx = 0.2 * (x1 - x0);
            let wy = 0.2 * (y1 - y0);
            (uniform(x0 - wx, x1 + wx), uniform(y0 - wy, y1 + wy))
        };
        let fast = g.eval(x, y);
        let status = fis.eval(&[x, y], &mut out, &mut scratch).expect("eval");
        assert_eq!(
            fast.fired,
            !status.any_fallback(),
            "fired flag at ({x}, {y})"
        );
        worst = worst.max((fast.value - out[0]).abs());
    }
    worst
}

#[test]
fn thesis_plant_rule_bases_match_the_general_engine() {
    let cfg = Config::from_text(
        "[subject]\nid = \"S01\"\n[leg]\nplant = \"thesis\"\nfmax_scale = 0.45\n",
        "t.toml",
        Path::new("."),
        &[],
    )
    .expect("cfg");
    let model = ThesisModel::from_plan(&leg_plan(&cfg)).expect("thesis model");
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let passive = compare(&model.passive, &mut rng, 5000);
    let active = compare(&model.active.fis, &mut rng, 5000);
    println!("max |grid - engine|: passive {passive:.3e}, active {active:.3e}");
    assert!(
        passive < 1e-12 && active < 1e-12,
        "passive {passive:e}, active {active:e}"
    );
}

#[test]
fn random_grids_with_pruned_rules_match_the_general_engine() {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let mut worst: f64 = 0.0;
    for _ in 0..200 {
        let mut u = || (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
        let mut cx = [0.0; 5];
        let mut cy = [0.0; 5];
        let (mut ax, mut ay) = (-10.0, -600.0);
        for i in 0..5 {
            ax += 1.0 + 40.0 * u();
            ay += 10.0 + 300.0 * u();
            cx[i] = ax;
            cy[i] = ay;
        }
        let px = Partition::new(cx, cx[0] - 5.0, cx[4] + 5.0).expect("px");
        let py = Partition::new(cy, cy[0] - 50.0, cy[4] + 50.0).expect("py");
        let mut table = [[0.0; 5]; 5];
        let mut weights = [[1.0; 5]; 5];
        for i in 0..5 {
            for j in 0..5 {
                table[i][j] = 2.0 * u() - 1.0;
                // About a fifth of the rules pruned, some weights just above the threshold.
                weights[i][j] = if u() < 0.2 {
                    0.04 * u()
                } else {
                    0.05 + 0.95 * u()
                };
            }
        }
        let g = GridFis {
            x: px,
            y: py,
            table,
            weights,
        };
        worst = worst.max(compare(&g, &mut rng, 300));
    }
    assert!(worst < 1e-12, "max difference {worst:e}");
}
