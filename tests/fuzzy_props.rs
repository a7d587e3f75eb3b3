//! Properties of the fuzzy engine (style.md §3): random and mutated bytes never panic either
//! importer; Mamdani outputs stay within their range; a rule base of one constant gives that
//! constant; systems survive export to MATLAB `.fis` and to TOML unchanged.

use std::path::Path;

use fesd::fuzzy::{
    Aggregation, AndMethod, Clause, Connective, Fis, FisBuilder, FisFormat, FisScratch, FisSpec,
    Grid, GridPlacement, Implication, IntegralDefuzz, Mf, OrMethod, OutputShape, Rule, Term,
    WeightedDefuzz, parse_as, parse_fis, parse_toml, to_matlab_fis, triangular_partition,
};
use proptest::prelude::*;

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

fn fixture_text(name: &str) -> Vec<u8> {
    std::fs::read(
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/fixtures/fis")
            .join(name),
    )
    .expect("fixture")
}

/// Tokens that steer mutations into the grammar's corners.
const TOKENS: &[&str] = &[
    "[",
    "]",
    "'",
    ":",
    ",",
    "=",
    "(",
    ")",
    "\n",
    "-",
    "0",
    "1e308",
    "-inf",
    "NaN",
    "99999999999",
    "[System]",
    "[Input1]",
    "[Rules]",
    "NumMFs=",
    "MF1=",
    "Engine:",
    "InputVariable:",
    "OutputVariable:",
    "RuleBlock:",
    "rule: if",
    " is ",
    " not ",
    " and ",
    " or ",
    " then ",
    " with ",
    "term:",
    "range:",
    "\u{feff}",
    "\r",
    "\0",
    "é",
];

#[derive(Debug, Clone)]
enum Mutation {
    Delete(usize, usize),
    Insert(usize, usize),
    Flip(usize, u8),
    DuplicateLine(usize),
    Truncate(usize),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        (any::<usize>(), 0usize..40).prop_map(|(a, n)| Mutation::Delete(a, n)),
        (any::<usize>(), 0..TOKENS.len()).prop_map(|(a, t)| Mutation::Insert(a, t)),
        (any::<usize>(), any::<u8>()).prop_map(|(a, b)| Mutation::Flip(a, b)),
        any::<usize>().prop_map(Mutation::DuplicateLine),
        any::<usize>().prop_map(Mutation::Truncate),
    ]
}

fn mutate(mut bytes: Vec<u8>, muts: &[Mutation]) -> Vec<u8> {
    for m in muts {
        let len = bytes.len().max(1);
        match m {
            Mutation::Delete(at, n) => {
                let a = at % len;
                let b = (a + n).min(bytes.len());
                if a < b {
                    bytes.drain(a..b);
                }
            }
            Mutation::Insert(at, t) => {
                let a = (at % len).min(bytes.len());
                let tok = TOKENS[*t].as_bytes();
                bytes.splice(a..a, tok.iter().copied());
            }
            Mutation::Flip(at, b) => {
                if !bytes.is_empty() {
                    let a = at % bytes.len();
                    bytes[a] = *b;
                }
            }
            Mutation::DuplicateLine(k) => {
                let text = bytes.clone();
                let lines: Vec<&[u8]> = text.split(|b| *b == b'\n').collect();
                let i = k % lines.len();
                let mut out = Vec::new();
                for (j, l) in lines.iter().enumerate() {
                    out.extend_from_slice(l);
                    out.push(b'\n');
                    if j == i {
                        out.extend_from_slice(l);
                        out.push(b'\n');
                    }
                }
                bytes = out;
            }
            Mutation::Truncate(at) => bytes.truncate(at % len),
        }
    }
    bytes
}

/// Whatever parses must also evaluate without panicking.
fn parse_and_poke(format: FisFormat, bytes: &[u8]) {
    if let Ok(fis) = parse_as(format, bytes, "fuzz") {
        let mut scratch = FisScratch::new(&fis);
        let mut out = vec![0.0; fis.outputs().len()];
        for x in [-1e300, -1.0, 0.0, 0.5, 1.0, 1e300, f64::NAN] {
            let inputs = vec![x; fis.inputs().len()];
            let _ = fis.eval(&inputs, &mut out, &mut scratch).expect("fits");
        }
        let _ = to_matlab_fis(&fis);
        let _ = fis.rule_text(0);
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn random_bytes_never_panic_any_importer(bytes in prop::collection::vec(any::<u8>(), 0..600)) {
        for f in [FisFormat::Matlab, FisFormat::Fll, FisFormat::Toml] {
            parse_and_poke(f, &bytes);
        }
    }

    #[test]
    fn mutated_fixtures_never_panic(which in 0..FIXTURES.len(),
                                    muts in prop::collection::vec(mutation(), 1..6)) {
        let bytes = mutate(fixture_text(FIXTURES[which]), &muts);
        let format = if FIXTURES[which].ends_with(".fis") { FisFormat::Matlab } else { FisFormat::Fll };
        parse_and_poke(format, &bytes);
        // And the other grammar on the same bytes.
        let other = if format == FisFormat::Matlab { FisFormat::Fll } else { FisFormat::Matlab };
        parse_and_poke(other, &bytes);
    }
}

/// A small deterministic generator: proptest draws the seed and the sizes.
struct Gen(u64);

impl Gen {
    fn next(&mut self) -> u64 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        self.0 >> 11
    }
    fn unit(&mut self) -> f64 {
        self.next() as f64 / (1u64 << 53) as f64
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }
}

fn random_mf(g: &mut Gen, lo: f64, hi: f64) -> Mf {
    let span = hi - lo;
    let mut pts: Vec<f64> = (0..4)
        .map(|_| g.range(lo - 0.2 * span, hi + 0.2 * span))
        .collect();
    pts.sort_by(f64::total_cmp);
    let c = g.range(lo, hi);
    let w = g.range(0.05, 0.5) * span;
    match g.below(11) {
        0 => Mf::Tri {
            a: pts[0],
            b: pts[1],
            c: pts[2],
        },
        1 => Mf::Trap {
            a: pts[0],
            b: pts[1],
            c: pts[2],
            d: pts[3],
        },
        2 => Mf::Gauss { sigma: w, c },
        3 => Mf::Gauss2 {
            sigma1: w,
            c1: pts[1],
            sigma2: 0.5 * w,
            c2: pts[2],
        },
        4 => Mf::Bell {
            a: w,
            b: g.range(0.5, 4.0),
            c,
        },
        5 => Mf::Sig {
            a: g.range(-10.0, 10.0) / span,
            c,
        },
        6 => Mf::DSig {
            a1: 8.0 / span,
            c1: pts[1],
            a2: 8.0 / span,
            c2: pts[2],
        },
        7 => Mf::PSig {
            a1: 8.0 / span,
            c1: pts[1],
            a2: -8.0 / span,
            c2: pts[2],
        },
        8 => Mf::Z {
            a: pts[1],
            b: pts[2],
        },
        9 => Mf::S {
            a: pts[1],
            b: pts[2],
        },
        _ => Mf::Pi {
            a: pts[0],
            b: pts[1],
            c: pts[2],
            d: pts[3],
        },
    }
}

/// Add `n_in` random inputs; their term counts.
fn random_inputs(g: &mut Gen, b: &mut FisBuilder, n_in: usize) -> Vec<usize> {
    let mut counts = Vec::new();
    for i in 0..n_in {
        let lo = g.range(-10.0, 10.0);
        let hi = lo + g.range(0.5, 20.0);
        let n_terms = 2 + g.below(4);
        let terms: Vec<Term<Mf>> = if g.below(2) == 0 {
            let mut c: Vec<f64> = (0..n_terms).map(|_| g.range(lo, hi)).collect();
            c.sort_by(f64::total_cmp);
            c.dedup();
            if c.len() < 2 {
                c = vec![lo, hi];
            }
            triangular_partition(&c)
                .expect("ordered")
                .into_iter()
                .enumerate()
                .map(|(k, m)| Term::new(format!("t{k}"), m))
                .collect()
        } else {
            (0..n_terms)
                .map(|k| Term::new(format!("t{k}"), random_mf(g, lo, hi)))
                .collect()
        };
        counts.push(terms.len());
        b.input(format!("in{i}"), (lo, hi), terms);
    }
    counts
}

fn random_rules(
    g: &mut Gen,
    b: &mut FisBuilder,
    terms_in: &[usize],
    n_out_terms: usize,
    sugeno: bool,
) {
    for _ in 0..(1 + g.below(12)) {
        let when = terms_in
            .iter()
            .map(|n| match g.below(5) {
                0 => Clause::Any,
                1 => Clause::IsNot(g.below(*n)),
                _ => Clause::Is(g.below(*n)),
            })
            .collect();
        let k = g.below(n_out_terms);
        let then = vec![if !sugeno && g.below(6) == 0 {
            Clause::IsNot(k)
        } else {
            Clause::Is(k)
        }];
        let weight = if g.below(8) == 0 {
            g.range(0.0, 0.06)
        } else {
            g.range(0.05, 1.0)
        };
        let connective = if g.below(3) == 0 {
            Connective::Or
        } else {
            Connective::And
        };
        b.rule(Rule {
            when,
            then,
            weight,
            connective,
        });
    }
}

fn random_mamdani(seed: u64) -> Fis {
    let mut g = Gen(seed);
    let mut b = FisBuilder::new("random");
    b.and_method(if g.below(2) == 0 {
        AndMethod::Min
    } else {
        AndMethod::Prod
    })
    .or_method(if g.below(2) == 0 {
        OrMethod::Max
    } else {
        OrMethod::ProbOr
    })
    .implication(if g.below(2) == 0 {
        Implication::Min
    } else {
        Implication::Prod
    });
    let n_in = 1 + g.below(3);
    let counts = random_inputs(&mut g, &mut b, n_in);
    let lo = g.range(-5.0, 5.0);
    let hi = lo + g.range(1.0, 10.0);
    let n_terms = 2 + g.below(4);
    let terms = (0..n_terms)
        .map(|k| Term::new(format!("o{k}"), random_mf(&mut g, lo, hi)))
        .collect();
    let aggregation = [Aggregation::Max, Aggregation::Sum, Aggregation::ProbOr][g.below(3)];
    let defuzz = [
        IntegralDefuzz::Centroid,
        IntegralDefuzz::Bisector,
        IntegralDefuzz::Mom,
        IntegralDefuzz::Som,
        IntegralDefuzz::Lom,
    ][g.below(5)];
    let grid = Grid {
        points: 2 + g.below(300),
        placement: if g.below(2) == 0 {
            GridPlacement::Endpoints
        } else {
            GridPlacement::Midpoints
        },
    };
    let o = b.mamdani_output("out", (lo, hi), terms, aggregation, defuzz, grid);
    b.fallback(o, g.range(lo, hi));
    random_rules(&mut g, &mut b, &counts, n_terms, false);
    b.build().expect("generated systems are valid")
}

fn random_sugeno(seed: u64, constant: Option<f64>) -> Fis {
    let mut g = Gen(seed);
    let mut b = FisBuilder::new("random");
    b.and_method(if g.below(2) == 0 {
        AndMethod::Min
    } else {
        AndMethod::Prod
    })
    .or_method(if g.below(2) == 0 {
        OrMethod::Max
    } else {
        OrMethod::ProbOr
    });
    let n_in = 1 + g.below(3);
    let counts = random_inputs(&mut g, &mut b, n_in);
    let n_terms = 1 + g.below(4);
    let terms = (0..n_terms)
        .map(|k| {
            let shape = match constant {
                Some(c) => OutputShape::Constant(c),
                None if g.below(2) == 0 => OutputShape::Constant(g.range(-5.0, 5.0)),
                None => OutputShape::Linear((0..=n_in).map(|_| g.range(-2.0, 2.0)).collect()),
            };
            Term::new(format!("o{k}"), shape)
        })
        .collect();
    let defuzz = if constant.is_some() || g.below(2) == 0 {
        WeightedDefuzz::WtAver
    } else {
        WeightedDefuzz::WtSum
    };
    let o = b.sugeno_output("out", (-100.0, 100.0), terms, defuzz);
    b.fallback(o, -99.0);
    random_rules(&mut g, &mut b, &counts, n_terms, true);
    b.build().expect("generated systems are valid")
}

fn sample_inputs(fis: &Fis, g: &mut Gen) -> Vec<f64> {
    fis.inputs()
        .iter()
        .map(|v| {
            let span = v.hi - v.lo;
            g.range(v.lo - 0.3 * span, v.hi + 0.3 * span)
        })
        .collect()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    #[test]
    fn mamdani_outputs_stay_within_the_output_range(seed in any::<u64>()) {
        let fis = random_mamdani(seed);
        let v = &fis.outputs()[0];
        let (lo, hi) = (v.lo, v.hi);
        let mut scratch = FisScratch::new(&fis);
        let mut out = [0.0];
        let mut g = Gen(seed ^ 0xABCD);
        for _ in 0..40 {
            let x = sample_inputs(&fis, &mut g);
            let st = fis.eval(&x, &mut out, &mut scratch).expect("fits");
            prop_assert!(out[0].is_finite());
            prop_assert!((lo..=hi).contains(&out[0]), "{} outside [{lo}, {hi}] ({st:?})", out[0]);
        }
    }

    #[test]
    fn a_rule_base_of_one_constant_gives_that_constant(seed in any::<u64>(), c in -50.0f64..50.0) {
        let fis = random_sugeno(seed, Some(c));
        let mut scratch = FisScratch::new(&fis);
        let mut out = [0.0];
        let mut g = Gen(seed ^ 0x1234);
        for _ in 0..40 {
            let x = sample_inputs(&fis, &mut g);
            let st = fis.eval(&x, &mut out, &mut scratch).expect("fits");
            if st.fallback_used(0) {
                prop_assert_eq!(out[0], -99.0);
                prop_assert!(scratch.firing().iter().all(|w| *w == 0.0));
            } else {
                prop_assert!((out[0] - c).abs() <= 1e-12 * c.abs().max(1.0), "{} != {c}", out[0]);
            }
        }
    }

    #[test]
    fn systems_survive_export_to_matlab_and_toml(seed in any::<u64>(), sugeno in any::<bool>()) {
        let fis = if sugeno { random_sugeno(seed, None) } else { random_mamdani(seed) };
        let text = to_matlab_fis(&fis).expect("exportable");
        let back = parse_fis(&text, "export.fis").expect("re-imports");
        prop_assert_eq!(to_matlab_fis(&back).expect("again"), text);
        let spec = FisSpec::from_fis(&fis).expect("uniform");
        let toml_text = toml::to_string(&spec).expect("serialises");
        let from_toml = parse_toml(&toml_text, "export.toml").expect("re-parses");
        prop_assert_eq!(&from_toml, &fis);
        // The .fis drops the grid and the fallback (not in the format); evaluation agrees
        // wherever the grids agree, i.e. for the default grid and any Sugeno output.
        let same_grid = match fis.outputs()[0].method {
            fesd::fuzzy::OutputMethod::Mamdani { grid, .. } => grid == Grid::default(),
            fesd::fuzzy::OutputMethod::Sugeno { .. } => true,
        };
        let mut g = Gen(seed ^ 0x5555);
        let (mut s1, mut s2, mut s3) = (FisScratch::new(&fis), FisScratch::new(&back), FisScratch::new(&from_toml));
        let (mut a, mut b, mut c) = ([0.0], [0.0], [0.0]);
        for _ in 0..20 {
            let x = sample_inputs(&fis, &mut g);
            let st = fis.eval(&x, &mut a, &mut s1).expect("fits");
            let _ = back.eval(&x, &mut b, &mut s2).expect("fits");
            let _ = from_toml.eval(&x, &mut c, &mut s3).expect("fits");
            prop_assert_eq!(a[0].to_bits(), c[0].to_bits());
            if same_grid && !st.any_fallback() {
                prop_assert_eq!(a[0].to_bits(), b[0].to_bits());
            }
        }
    }
}
