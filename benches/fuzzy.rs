//! Fuzzy engine timings (plain harness, `cargo bench --bench fuzzy`): the c2c 5x5 Sugeno
//! evaluation every c2c/trajectory tick runs, a 201-point Mamdani centroid evaluation, and
//! parse times. Each figure is the median (with p10..p90) of repeated timed batches; the
//! machine is shared, so compare medians and ratios, never a single run.

use std::hint::black_box;
use std::path::Path;
use std::time::Instant;

use fesd::fuzzy::{
    Aggregation, Fis, FisBuilder, FisScratch, Grid, IntegralDefuzz, Term, WeightedDefuzz,
    load_path, parse_fis, parse_fll, triangular_partition,
};

/// Timed batches per figure.
const SAMPLES: usize = 101;
/// Wall time aimed at per batch, so that timer resolution does not matter.
const BATCH_TARGET_NS: f64 = 5e5;

const NAMES: [&str; 5] = ["NB", "NS", "Z", "PS", "PB"];
const CENTRES: [f64; 5] = [-1.0, -0.5, 0.0, 0.5, 1.0];
const C2C_TABLE: [usize; 25] = [
    0, 0, 0, 1, 2, 0, 1, 1, 2, 3, 1, 1, 2, 3, 3, 1, 2, 3, 3, 4, 2, 3, 4, 4, 4,
];

/// Median, 10th and 90th percentile of `f`'s time per call, in ns.
fn measure(mut f: impl FnMut(usize)) -> (f64, f64, f64) {
    // Warm up and size the batch.
    let mut n = 1usize;
    loop {
        let t = Instant::now();
        for i in 0..n {
            f(i);
        }
        let ns = t.elapsed().as_nanos() as f64;
        if ns > BATCH_TARGET_NS / 4.0 || n > 1 << 26 {
            n = ((n as f64) * BATCH_TARGET_NS / ns.max(1.0)).ceil().max(1.0) as usize;
            break;
        }
        n *= 4;
    }
    let mut per: Vec<f64> = (0..SAMPLES)
        .map(|_| {
            let t = Instant::now();
            for i in 0..n {
                f(i);
            }
            t.elapsed().as_nanos() as f64 / n as f64
        })
        .collect();
    per.sort_by(f64::total_cmp);
    (per[SAMPLES / 2], per[SAMPLES / 10], per[SAMPLES * 9 / 10])
}

fn report(name: &str, (median, p10, p90): (f64, f64, f64)) {
    let (scale, unit) = if median >= 1e4 {
        (1e-3, "us")
    } else {
        (1.0, "ns")
    };
    println!(
        "{name:<52} median {:>9.2} {unit}  (p10 {:.2}, p90 {:.2})",
        median * scale,
        p10 * scale,
        p90 * scale
    );
}

fn fixture(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/fis")
        .join(name)
}

/// A sweep of inputs over the universes, so branches and firing patterns vary as in use.
fn inputs(fis: &Fis, count: usize) -> Vec<Vec<f64>> {
    (0..count)
        .map(|k| {
            fis.inputs()
                .iter()
                .enumerate()
                .map(|(i, v)| {
                    let t = ((k * (7 + 5 * i)) % count) as f64 / count as f64;
                    v.lo + (v.hi - v.lo) * t
                })
                .collect()
        })
        .collect()
}

fn bench_eval(name: &str, fis: &Fis) {
    let rows = inputs(fis, 997);
    let mut scratch = FisScratch::new(fis);
    let mut out = vec![0.0; fis.outputs().len()];
    report(
        name,
        measure(|i| {
            let st = fis
                .eval(black_box(&rows[i % rows.len()]), &mut out, &mut scratch)
                .expect("fits");
            let _ = black_box((&out, st));
        }),
    );
}

fn c2c() -> Fis {
    let mut b = FisBuilder::new("c2c");
    let e = b.input_partition("e", (-1.0, 1.0), &NAMES, &CENTRES);
    let de = b.input_partition("de", (-1.0, 1.0), &NAMES, &CENTRES);
    let du = b.singleton_output("du", (-1.0, 1.0), &NAMES, &CENTRES, WeightedDefuzz::WtAver);
    b.fallback(du, 0.0);
    b.grid_rules(e, de, du, &C2C_TABLE, None);
    b.build().expect("valid")
}

/// The c2c table as a Mamdani system: triangular output terms, 201-point centroid.
fn c2c_mamdani() -> Fis {
    let mut b = FisBuilder::new("c2c-mamdani");
    let e = b.input_partition("e", (-1.0, 1.0), &NAMES, &CENTRES);
    let de = b.input_partition("de", (-1.0, 1.0), &NAMES, &CENTRES);
    let terms = triangular_partition(&CENTRES)
        .expect("ordered")
        .into_iter()
        .zip(NAMES)
        .map(|(m, n)| Term::new(n, m))
        .collect();
    let du = b.mamdani_output(
        "du",
        (-1.0, 1.0),
        terms,
        Aggregation::Max,
        IntegralDefuzz::Centroid,
        Grid::default(),
    );
    b.grid_rules(e, de, du, &C2C_TABLE, None);
    b.build().expect("valid")
}

fn main() {
    // `cargo bench` passes `--bench`; a filter argument is accepted and ignored.
    println!(
        "fuzzy engine ({SAMPLES} batches of ~{} ms each)",
        BATCH_TARGET_NS / 1e6
    );
    bench_eval("eval c2c 5x5 Sugeno, min AND, wtaver", &c2c());
    bench_eval(
        "eval trajectory.fll 5x5 Sugeno with weights",
        &load_path(&fixture("trajectory.fll")).expect("fixture"),
    );
    bench_eval("eval c2c 5x5 Mamdani, 201-point centroid", &c2c_mamdani());
    bench_eval(
        "eval tipper.fis Mamdani, 201-point centroid",
        &load_path(&fixture("tipper.fis")).expect("fixture"),
    );
    bench_eval(
        "eval maxima.fll Mamdani, 4 outputs x 300 points",
        &load_path(&fixture("maxima.fll")).expect("fixture"),
    );
    for name in ["c2c.fis", "tipper.fis"] {
        let text = std::fs::read_to_string(fixture(name)).expect("fixture");
        report(
            &format!("parse {name} (build included)"),
            measure(|_| {
                black_box(parse_fis(black_box(&text), name).expect("valid"));
            }),
        );
    }
    let text = std::fs::read_to_string(fixture("trajectory.fll")).expect("fixture");
    report(
        "parse trajectory.fll (build included)",
        measure(|_| {
            black_box(parse_fll(black_box(&text), "trajectory.fll").expect("valid"));
        }),
    );
    report(
        "build c2c with FisBuilder",
        measure(|_| {
            black_box(c2c());
        }),
    );
}
