//! `Fis::eval` allocates nothing once the scratch exists (architecture.md §1: the rt path
//! allocates nothing), proven with the counting global allocator for every kind of system
//! the fixtures hold: Sugeno order 0 and 1, Mamdani with every defuzzifier and operator, and
//! the fallback and NaN paths.

#[path = "util/counting_alloc.rs"]
mod counting_alloc;

#[global_allocator]
static ALLOC: counting_alloc::Counting = counting_alloc::Counting;

use std::path::Path;

use fesd::fuzzy::{FisScratch, load_path};

const FIXTURES: [&str; 8] = [
    "tipper.fis",
    "shapes.fis",
    "probor.fis",
    "maxima.fll",
    "sugeno0.fis",
    "sugeno1.fis",
    "c2c.fis",
    "trajectory.fll",
];

#[test]
fn the_counter_sees_an_allocation() {
    let (count, v) = counting_alloc::allocations_during(|| vec![0u8; 64]);
    assert!(count >= 1 && v.len() == 64);
}

#[test]
fn eval_allocates_nothing_for_any_fixture_system() {
    for name in FIXTURES {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/fixtures/fis")
            .join(name);
        let fis = load_path(&path).expect("fixture parses");
        let mut scratch = FisScratch::new(&fis);
        let n_in = fis.inputs().len();
        let mut outputs = vec![0.0; fis.outputs().len()];
        // Inside, at and beyond the universes, NaN (fallback path) and infinities.
        let mut rows: Vec<Vec<f64>> = Vec::new();
        for k in 0..50 {
            rows.push(
                fis.inputs()
                    .iter()
                    .map(|v| v.lo - 0.2 * (v.hi - v.lo) + 1.4 * (v.hi - v.lo) * f64::from(k) / 49.0)
                    .collect(),
            );
        }
        rows.push(vec![f64::NAN; n_in]);
        rows.push(vec![f64::INFINITY; n_in]);
        rows.push(vec![f64::NEG_INFINITY; n_in]);
        let (count, fallbacks) = counting_alloc::allocations_during(|| {
            let mut fallbacks = 0;
            for row in &rows {
                let status = fis
                    .eval(row, &mut outputs, &mut scratch)
                    .expect("buffers fit");
                fallbacks += u32::from(status.any_fallback());
            }
            // A buffer error is reported without allocating too.
            let _ = fis.eval(&[], &mut outputs, &mut scratch);
            fallbacks
        });
        assert_eq!(
            count,
            0,
            "{name}: {count} allocations in {} evaluations",
            rows.len()
        );
        assert!(
            fallbacks >= 1,
            "{name}: the NaN row must take the fallback path"
        );
    }
}
