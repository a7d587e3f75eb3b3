//! The default rule tables of models.md §6.3 (c2c) and §7.2 (trajectory), written with the
//! builder the controllers will use, equal the hand-written fixtures (which the oracle test
//! checks against fuzzylite), and have the properties the spec asks of them.

use std::path::Path;

use fesd::fuzzy::{Fis, FisBuilder, FisScratch, WeightedDefuzz, load_path};

const IN_NAMES: [&str; 5] = ["NB", "NS", "Z", "PS", "PB"];
const CENTRES: [f64; 5] = [-1.0, -0.5, 0.0, 0.5, 1.0];

/// models.md §6.3, rows e = NB..PB, columns de = NB..PB, entries index NB..PB.
const C2C_TABLE: [usize; 25] = [
    0, 0, 0, 1, 2, //
    0, 1, 1, 2, 3, //
    1, 1, 2, 3, 3, //
    1, 2, 3, 3, 4, //
    2, 3, 4, 4, 4, //
];

/// models.md §7.2, rows e, columns ce, entries index Z, S, M, L, VL.
const TRAJECTORY_TABLE: [usize; 25] = [
    0, 0, 0, 0, 0, //
    0, 0, 0, 0, 1, //
    0, 0, 0, 1, 2, //
    0, 0, 1, 2, 3, //
    0, 1, 2, 3, 4, //
];

/// The weights of tests/fixtures/fis/trajectory.fll.
const TRAJECTORY_WEIGHTS: [f64; 25] = [
    1.0, 1.0, 1.0, 1.0, 1.0, //
    1.0, 0.9, 0.8, 0.03, 0.7, //
    1.0, 0.8, 1.0, 0.6, 0.9, //
    0.0, 0.7, 0.5, 1.0, 0.8, //
    1.0, 0.04, 0.9, 0.85, 1.0, //
];

fn fixture(name: &str) -> Fis {
    load_path(
        &Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/fixtures/fis")
            .join(name),
    )
    .expect("fixture parses")
}

fn c2c() -> Fis {
    let mut b = FisBuilder::new("c2c");
    let e = b.input_partition("e", (-1.0, 1.0), &IN_NAMES, &CENTRES);
    let de = b.input_partition("de", (-1.0, 1.0), &IN_NAMES, &CENTRES);
    let du = b.singleton_output(
        "du",
        (-1.0, 1.0),
        &IN_NAMES,
        &CENTRES,
        WeightedDefuzz::WtAver,
    );
    b.fallback(du, 0.0);
    b.grid_rules(e, de, du, &C2C_TABLE, None);
    b.build().expect("valid")
}

fn trajectory(weights: Option<&[f64]>) -> Fis {
    let mut b = FisBuilder::new("trajectory");
    let e = b.input_partition("e", (-1.0, 1.0), &IN_NAMES, &CENTRES);
    let ce = b.input_partition("ce", (-1.0, 1.0), &IN_NAMES, &CENTRES);
    let u = b.singleton_output(
        "u",
        (0.0, 1.0),
        &["Z", "S", "M", "L", "VL"],
        &[0.0, 0.25, 0.5, 0.75, 1.0],
        WeightedDefuzz::WtAver,
    );
    b.fallback(u, 0.0);
    b.grid_rules(e, ce, u, &TRAJECTORY_TABLE, weights);
    b.build().expect("valid")
}

fn eval(fis: &Fis, s: &mut FisScratch, x: f64, y: f64) -> f64 {
    let mut out = [0.0];
    let _ = fis.eval(&[x, y], &mut out, s).expect("fits");
    out[0]
}

fn grid() -> impl Iterator<Item = (f64, f64)> {
    (0..=40)
        .flat_map(|i| (0..=40).map(move |j| (f64::from(i) / 20.0 - 1.0, f64::from(j) / 20.0 - 1.0)))
}

fn same_system(built: &Fis, parsed: &Fis) {
    assert_eq!(built.inputs(), parsed.inputs());
    assert_eq!(built.outputs(), parsed.outputs());
    assert_eq!(built.rules(), parsed.rules());
    let (mut s1, mut s2) = (FisScratch::new(built), FisScratch::new(parsed));
    for (x, y) in grid() {
        let (a, b) = (eval(built, &mut s1, x, y), eval(parsed, &mut s2, x, y));
        assert_eq!(a.to_bits(), b.to_bits(), "at ({x}, {y})");
    }
}

#[test]
fn c2c_table_built_in_code_equals_the_fis_fixture() {
    same_system(&c2c(), &fixture("c2c.fis"));
}

#[test]
fn trajectory_table_built_in_code_equals_the_fll_fixture() {
    same_system(
        &trajectory(Some(&TRAJECTORY_WEIGHTS)),
        &fixture("trajectory.fll"),
    );
}

#[test]
fn c2c_default_is_zero_at_zero_and_antisymmetric() {
    let fis = c2c();
    let mut s = FisScratch::new(&fis);
    assert_eq!(eval(&fis, &mut s, 0.0, 0.0), 0.0);
    for (x, y) in grid() {
        let a = eval(&fis, &mut s, x, y);
        let b = eval(&fis, &mut s, -x, -y);
        assert!(
            (a + b).abs() < 1e-15,
            "du({x}, {y}) = {a}, du(-x, -y) = {b}"
        );
        assert!((-1.0..=1.0).contains(&a));
    }
    // Under-extended and still extending too little: more burst.
    assert_eq!(eval(&fis, &mut s, 1.0, 1.0), 1.0);
}

#[test]
fn trajectory_default_is_one_sided_monotone_and_zero_at_zero() {
    let fis = trajectory(None);
    let mut s = FisScratch::new(&fis);
    assert_eq!(eval(&fis, &mut s, 0.0, 0.0), 0.0);
    for (x, y) in grid() {
        let u = eval(&fis, &mut s, x, y);
        assert!((0.0..=1.0).contains(&u));
        let right = eval(&fis, &mut s, (x + 0.05).min(1.0), y);
        let up = eval(&fis, &mut s, x, (y + 0.05).min(1.0));
        assert!(
            right >= u - 1e-15 && up >= u - 1e-15,
            "not monotone at ({x}, {y})"
        );
    }
}
