//! fesd's fuzzy engine against independent implementations (issue "Core", item 4): the fixture
//! systems under tests/fixtures/fis/ evaluated by `fesd fis eval` and by the fuzzylite 6 CLI,
//! pyfuzzylite 8 and scikit-fuzzy (scripts/interop/fuzzy_oracle.py) on the same rows: a grid,
//! the universe edges and beyond (clamping), and seeded random points.
//!
//! Tolerances, per engine and defuzzifier:
//! * Sugeno and Mamdani centroid against fuzzylite/pyfuzzylite: 1e-9 (of the output span for
//!   Mamdani). The oracle makes both sample exactly fesd's grid, so only rounding differs.
//! * fuzzylite 6 does not trigger a rule whose activation degree is within its `macheps`
//!   (1e-6) of 0 (`Rule::trigger`, `Op::isGt`); rows where fesd fires a rule with
//!   0 < w <= 1e-6 are left out of the fuzzylite comparison and counted.
//! * Bisector: fesd takes MATLAB's first sample reaching half the area; pyfuzzylite the sample
//!   nearest to half (1 grid step), fuzzylite 6 a two-sided sweep and scikit-fuzzy the exact
//!   piecewise-linear bisector (2 grid steps).
//! * Mean/smallest/largest of maximum: exact against pyfuzzylite (same samples, same
//!   formulas); 1 grid step against fuzzylite 6 (it treats values within 1e-6 of the maximum
//!   as maximal) and scikit-fuzzy (it inserts the exact cut points into the universe).
//! * Centroid against scikit-fuzzy: 1 grid step (it integrates the piecewise-linear
//!   interpolant exactly; fesd sums the samples, as MATLAB).
//!
//! Without FESD_TEST_PYTHON (and FESD_FUZZYLITE for the fuzzylite CLI and for every .fis,
//! which the oracle imports with fuzzylite's own FIS importer) the tests print SKIP and pass.

use std::path::{Path, PathBuf};
use std::process::Command;

use fesd::fuzzy::{Fis, FisScratch, OutputMethod, load_path};

const ENGINES: [&str; 3] = ["fuzzylite", "pyfuzzylite", "skfuzzy"];
/// fuzzylite 6's `fuzzylite::macheps`: rules at or below it are not triggered.
const FUZZYLITE_MACHEPS: f64 = 1e-6;
/// Grid samples per input of the regular part of the rows.
const GRID_PER_INPUT: usize = 9;
/// Seeded random rows per system.
const RANDOM_ROWS: usize = 100;
/// Tight tolerance (relative to the output span for Mamdani outputs).
const TIGHT: f64 = 1e-9;

#[derive(Clone, Copy, Debug)]
enum Tol {
    /// Absolute, scaled by the output span for Mamdani outputs.
    Tight,
    /// A number of output grid steps.
    Steps(f64),
}

struct System {
    file: &'static str,
    kind: &'static str,
    /// Per engine (ENGINES order): the tolerance of each output, or `None` when the engine
    /// cannot express the system.
    tol: [Option<&'static [Tol]>; 3],
}

const SYSTEMS: &[System] = &[
    System {
        file: "tipper.fis",
        kind: "Mamdani centroid; gaussmf/trapmf/trimf; min/max, OR rules",
        tol: [
            Some(&[Tol::Tight]),
            Some(&[Tol::Tight]),
            Some(&[Tol::Steps(1.0)]),
        ],
    },
    System {
        file: "shapes.fis",
        kind: "Mamdani bisector; trapmf shoulders/gbellmf/zmf/smf/pimf; prod imp, sum agg, weights",
        tol: [Some(&[Tol::Steps(2.0)]), Some(&[Tol::Steps(1.0)]), None],
    },
    System {
        file: "probor.fis",
        kind: "Mamdani centroid; sigmf/gauss2mf/dsigmf/psigmf/gbellmf; prod AND, probor OR+agg, NOT",
        tol: [Some(&[Tol::Tight]), Some(&[Tol::Tight]), None],
    },
    System {
        file: "maxima.fll",
        kind: "Mamdani (FLL) bisector/mom/som/lom; zmf/pimf/smf/gaussmf; weights",
        tol: [
            Some(&[
                Tol::Steps(2.0),
                Tol::Steps(1.0),
                Tol::Steps(1.0),
                Tol::Steps(1.0),
            ]),
            Some(&[Tol::Steps(1.0), Tol::Tight, Tol::Tight, Tol::Tight]),
            Some(&[
                Tol::Steps(2.0),
                Tol::Steps(1.0),
                Tol::Steps(1.0),
                Tol::Steps(1.0),
            ]),
        ],
    },
    System {
        file: "sugeno0.fis",
        kind: "Sugeno 0 wtaver; trimf/gaussmf; weights, one pruned, gaps (fallback)",
        tol: [Some(&[Tol::Tight]), Some(&[Tol::Tight]), None],
    },
    System {
        file: "sugeno1.fis",
        kind: "Sugeno 1 wtsum; linear; prod AND, probor OR, NOT",
        tol: [Some(&[Tol::Tight]), Some(&[Tol::Tight]), None],
    },
    System {
        file: "c2c.fis",
        kind: "Sugeno 0 wtaver; c2c 5x5 table (models.md 6.3), min AND",
        tol: [Some(&[Tol::Tight]), Some(&[Tol::Tight]), None],
    },
    System {
        file: "trajectory.fll",
        kind: "Sugeno 0 (FLL) wtaver; trajectory 5x5 table with weights (models.md 7.2)",
        tol: [Some(&[Tol::Tight]), Some(&[Tol::Tight]), None],
    },
];

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/fis")
        .join(name)
}

fn oracle_script() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/interop/fuzzy_oracle.py")
}

struct Env {
    python: String,
    fuzzylite: Option<String>,
}

fn env_or_skip(test: &str) -> Option<Env> {
    let Ok(python) = std::env::var("FESD_TEST_PYTHON") else {
        eprintln!(
            "SKIP: {test}: FESD_TEST_PYTHON is not set (the oracles need the Python venv of scripts/test-env)"
        );
        return None;
    };
    let fuzzylite = std::env::var("FESD_FUZZYLITE").ok();
    if fuzzylite.is_none() {
        eprintln!(
            "SKIP: {test}: FESD_FUZZYLITE is not set; the fuzzylite CLI comparisons and every .fis system are skipped"
        );
    }
    Some(Env { python, fuzzylite })
}

/// xorshift64*: a fixed, dependency-free sequence for the random rows.
struct Rng(u64);

impl Rng {
    fn next_f64(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let x = self.0.wrapping_mul(0x2545_F491_4F6C_DD1D);
        (x >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn rows_for(fis: &Fis, seed: u64) -> Vec<Vec<f64>> {
    let ranges: Vec<(f64, f64)> = fis.inputs().iter().map(|v| (v.lo, v.hi)).collect();
    let n = ranges.len();
    let mid: Vec<f64> = ranges.iter().map(|(lo, hi)| 0.5 * (lo + hi)).collect();
    let mut rows = Vec::new();
    // A grid over all inputs.
    let per = if n <= 2 { GRID_PER_INPUT } else { 4 };
    let total = per.pow(n as u32);
    for k in 0..total {
        let mut idx = k;
        let row: Vec<f64> = ranges
            .iter()
            .map(|(lo, hi)| {
                let i = idx % per;
                idx /= per;
                lo + (hi - lo) * i as f64 / (per - 1) as f64
            })
            .collect();
        rows.push(row);
    }
    // Edges and beyond, one input at a time.
    for (i, (lo, hi)) in ranges.iter().enumerate() {
        let span = hi - lo;
        for x in [*lo, *hi, lo - 0.25 * span, hi + 0.25 * span] {
            let mut row = mid.clone();
            row[i] = x;
            rows.push(row);
        }
    }
    // Random points, some outside the universes.
    let mut rng = Rng(seed | 1);
    for _ in 0..RANDOM_ROWS {
        rows.push(
            ranges
                .iter()
                .map(|(lo, hi)| {
                    let span = hi - lo;
                    lo - 0.1 * span + 1.2 * span * rng.next_f64()
                })
                .collect(),
        );
    }
    rows
}

fn write_rows(dir: &Path, rows: &[Vec<f64>]) -> PathBuf {
    let path = dir.join("rows.tsv");
    let text: String = rows
        .iter()
        .map(|r| {
            let cells: Vec<String> = r.iter().map(|v| format!("{v}")).collect();
            cells.join("\t") + "\n"
        })
        .collect();
    std::fs::write(&path, format!("# oracle rows\n{text}")).expect("write rows");
    path
}

fn parse_table(text: &str) -> Vec<Vec<f64>> {
    text.lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            l.split('\t')
                .map(|v| v.trim().parse::<f64>().expect("a number"))
                .collect()
        })
        .collect()
}

fn fesd_eval(system: &Path, rows: &Path) -> Vec<Vec<f64>> {
    let out = Command::new(env!("CARGO_BIN_EXE_fesd"))
        .args(["fis", "eval", "-q"])
        .arg(system)
        .arg("--input")
        .arg(rows)
        .output()
        .expect("run fesd");
    assert!(
        out.status.success(),
        "fesd fis eval {}: {}",
        system.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    parse_table(&String::from_utf8_lossy(&out.stdout))
}

/// The oracle's outputs, or `None` when the engine cannot express the system (exit 3).
fn oracle_eval(env: &Env, engine: &str, system: &Path, rows: &Path) -> Option<Vec<Vec<f64>>> {
    let mut cmd = Command::new(&env.python);
    cmd.arg(oracle_script())
        .args(["--engine", engine])
        .arg(system);
    if let Some(f) = &env.fuzzylite {
        cmd.env("FESD_FUZZYLITE", f);
    }
    let out = cmd
        .stdin(std::fs::File::open(rows).expect("rows"))
        .output()
        .expect("run the oracle");
    if out.status.code() == Some(3) {
        return None;
    }
    assert!(
        out.status.success(),
        "oracle {engine} on {}: {}",
        system.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    Some(parse_table(&String::from_utf8_lossy(&out.stdout)))
}

fn tolerance(fis: &Fis, o: usize, tol: Tol) -> f64 {
    let v = &fis.outputs()[o];
    match (tol, v.method) {
        (Tol::Tight, OutputMethod::Mamdani { .. }) => TIGHT * (v.hi - v.lo),
        (Tol::Tight, OutputMethod::Sugeno { .. }) => TIGHT,
        (Tol::Steps(k), OutputMethod::Mamdani { grid, .. }) => {
            // A hair above k steps: a sample k steps away differs by rounding too.
            k * grid.step(v.lo, v.hi) * (1.0 + 1e-9)
        }
        (Tol::Steps(_), OutputMethod::Sugeno { .. }) => TIGHT,
    }
}

/// Rows where fesd fires some rule with `0 < w <= macheps`, which fuzzylite 6 does not trigger.
fn below_fuzzylite_macheps(fis: &Fis, rows: &[Vec<f64>]) -> Vec<bool> {
    let mut scratch = FisScratch::new(fis);
    let mut out = vec![0.0; fis.outputs().len()];
    rows.iter()
        .map(|r| {
            let _ = fis.eval(r, &mut out, &mut scratch).expect("fits");
            scratch
                .firing()
                .iter()
                .any(|w| *w > 0.0 && *w <= FUZZYLITE_MACHEPS)
        })
        .collect()
}

struct Cmp {
    /// Largest difference per output.
    max_diff: Vec<f64>,
    worst_excess: f64,
    compared: usize,
    excluded: usize,
}

fn compare(fis: &Fis, ours: &[Vec<f64>], theirs: &[Vec<f64>], tols: &[Tol], skip: &[bool]) -> Cmp {
    assert_eq!(
        ours.len(),
        theirs.len(),
        "the oracle returned a different number of rows"
    );
    let mut c = Cmp {
        max_diff: vec![0.0; fis.outputs().len()],
        worst_excess: f64::NEG_INFINITY,
        compared: 0,
        excluded: 0,
    };
    for (k, (a, b)) in ours.iter().zip(theirs).enumerate() {
        assert_eq!(a.len(), b.len(), "row {k}: output counts differ");
        if skip.get(k).copied().unwrap_or(false) {
            c.excluded += 1;
            continue;
        }
        c.compared += 1;
        for (o, (x, y)) in a.iter().zip(b).enumerate() {
            let d = if x.is_nan() && y.is_nan() {
                0.0
            } else if x.is_nan() || y.is_nan() {
                f64::INFINITY
            } else {
                (x - y).abs()
            };
            c.max_diff[o] = c.max_diff[o].max(d);
            c.worst_excess = c.worst_excess.max(d - tolerance(fis, o, tols[o]));
        }
    }
    c
}

#[test]
fn fixture_systems_agree_with_fuzzylite_pyfuzzylite_and_scikit_fuzzy() {
    let Some(env) = env_or_skip("fuzzy oracle agreement") else {
        return;
    };
    let dir = tempfile::tempdir().expect("temp dir");
    let mut table = Vec::new();
    let mut failures = Vec::new();
    let mut systems_compared = 0;
    for (s_index, sys) in SYSTEMS.iter().enumerate() {
        let path = fixture(sys.file);
        let is_fis = sys.file.ends_with(".fis");
        let fis = load_path(&path).expect("fixture parses");
        let rows = rows_for(&fis, 0x9E37_79B9_7F4A_7C15 ^ (s_index as u64 + 1));
        let rows_path = write_rows(dir.path(), &rows);
        let ours = fesd_eval(&path, &rows_path);
        assert_eq!(ours.len(), rows.len(), "{}: fesd rows", sys.file);
        // The comparison must be about something: the outputs vary over the rows.
        for o in 0..fis.outputs().len() {
            let first = ours[0][o];
            assert!(
                ours.iter().any(|r| (r[o] - first).abs() > 1e-6),
                "{}: output {o} is constant over the rows",
                sys.file
            );
        }
        let mut engines_used = 0;
        for (e, engine) in ENGINES.iter().enumerate() {
            let Some(tols) = sys.tol[e] else {
                continue;
            };
            if env.fuzzylite.is_none() && (is_fis || *engine == "fuzzylite") {
                continue;
            }
            let Some(theirs) = oracle_eval(&env, engine, &path, &rows_path) else {
                failures.push(format!(
                    "{}: {engine} refused a system it should support",
                    sys.file
                ));
                continue;
            };
            let skip = if *engine == "fuzzylite" {
                below_fuzzylite_macheps(&fis, &rows)
            } else {
                vec![false; rows.len()]
            };
            let c = compare(&fis, &ours, &theirs, tols, &skip);
            assert!(
                c.compared * 2 >= rows.len(),
                "{} vs {engine}: only {} of {} rows compared",
                sys.file,
                c.compared,
                rows.len()
            );
            engines_used += 1;
            let diffs: Vec<String> = fis
                .outputs()
                .iter()
                .zip(&c.max_diff)
                .map(|(v, d)| {
                    if fis.outputs().len() > 1 {
                        format!("{} {d:.3e}", v.name)
                    } else {
                        format!("{d:.3e}")
                    }
                })
                .collect();
            table.push(format!(
                "{:<15} {:<8} {:<12} {:>4} rows{} max|diff| {}  ({})",
                sys.file,
                if fis.kind() == fesd::fuzzy::FisKind::Sugeno {
                    "sugeno"
                } else {
                    "mamdani"
                },
                engine,
                c.compared,
                if c.excluded > 0 {
                    format!(" (+{} below macheps)", c.excluded)
                } else {
                    String::new()
                },
                diffs.join(", "),
                sys.kind
            ));
            if c.worst_excess > 0.0 {
                failures.push(format!(
                    "{} vs {engine}: a difference exceeds its tolerance by {:.3e} (max |diff| {:?})",
                    sys.file, c.worst_excess, c.max_diff
                ));
            }
        }
        if engines_used >= 2 {
            systems_compared += 1;
        }
    }
    eprintln!("fuzzy oracle comparison:\n  {}", table.join("\n  "));
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    if env.fuzzylite.is_some() {
        assert!(
            systems_compared >= 5,
            "only {systems_compared} systems were compared against two oracles"
        );
    }
}

/// A system that differs from the fixture in one place: the oracle must disagree with fesd by
/// more than the tolerance, or the comparison above proves nothing.
#[test]
fn oracles_detect_a_deliberately_wrong_system() {
    let Some(env) = env_or_skip("fuzzy oracle negative control") else {
        return;
    };
    let Some(_) = &env.fuzzylite else {
        return;
    };
    let dir = tempfile::tempdir().expect("temp dir");
    let cases: [(&str, &str, &str, &[&str], Tol); 2] = [
        (
            "tipper.fis",
            "MF3='generous':'trimf',[20 25 30]",
            "MF3='generous':'trimf',[18 25 30]",
            &["fuzzylite", "pyfuzzylite", "skfuzzy"],
            Tol::Steps(1.0),
        ),
        (
            "c2c.fis",
            "5 5, 5 (1) : 1",
            "5 5, 4 (1) : 1",
            &["fuzzylite", "pyfuzzylite"],
            Tol::Tight,
        ),
    ];
    for (file, from, to, engines, tol) in cases {
        let path = fixture(file);
        let fis = load_path(&path).expect("fixture parses");
        let rows = rows_for(&fis, 7);
        let rows_path = write_rows(dir.path(), &rows);
        let ours = fesd_eval(&path, &rows_path);
        let text = std::fs::read_to_string(&path).expect("fixture");
        assert!(text.contains(from), "{file}: mutation anchor missing");
        let wrong = dir.path().join(file);
        std::fs::write(&wrong, text.replace(from, to)).expect("write mutant");
        for engine in engines {
            let theirs = oracle_eval(&env, engine, &wrong, &rows_path).expect("supported");
            let c = compare(&fis, &ours, &theirs, &[tol], &vec![false; rows.len()]);
            assert!(
                c.worst_excess > 0.0,
                "{file} with '{to}': {engine} still agrees (max |diff| {:?})",
                c.max_diff
            );
        }
    }
}

/// The fuzzylite Debian package ships reference outputs (.fld) for its examples; every example
/// fesd supports must reproduce them (inputs there are printed with 9 decimals, hence 1e-6).
#[test]
fn fuzzylite_examples_reproduce_their_shipped_results() {
    const EXAMPLES: &str = "/usr/share/doc/fuzzylite/examples";
    const SUPPORTED: [&str; 10] = [
        "hybrid/ObstacleAvoidance",
        "hybrid/tipper",
        "mamdani/ObstacleAvoidance",
        "mamdani/SimpleDimmer",
        "mamdani/octave/mamdani_tip_calculator",
        "takagi-sugeno/ObstacleAvoidance",
        "takagi-sugeno/SimpleDimmer",
        "takagi-sugeno/octave/cubic_approximator",
        "takagi-sugeno/octave/heart_disease_risk",
        "takagi-sugeno/octave/linear_tip_calculator",
    ];
    const ROUNDED_INPUTS_TOL: f64 = 1e-6;
    if std::env::var("FESD_FUZZYLITE").is_err() || !Path::new(EXAMPLES).is_dir() {
        eprintln!("SKIP: fuzzylite examples: FESD_FUZZYLITE unset or {EXAMPLES} absent");
        return;
    }
    let dir = tempfile::tempdir().expect("temp dir");
    for name in SUPPORTED {
        let fll = Path::new(EXAMPLES).join(format!("{name}.fll"));
        let fld = std::fs::read_to_string(Path::new(EXAMPLES).join(format!("{name}.fld")))
            .expect("reference data");
        let fis = load_path(&fll).unwrap_or_else(|e| panic!("{name}: {e}"));
        let n_in = fis.inputs().len();
        let data: Vec<Vec<f64>> = fld
            .lines()
            .skip(1)
            .filter(|l| !l.trim().is_empty())
            .map(|l| {
                l.split_whitespace()
                    .map(|v| v.parse().expect("number"))
                    .collect()
            })
            .collect();
        let rows: Vec<Vec<f64>> = data.iter().map(|r| r[..n_in].to_vec()).collect();
        let rows_path = write_rows(dir.path(), &rows);
        let ours = fesd_eval(&fll, &rows_path);
        assert_eq!(ours.len(), data.len(), "{name}");
        let mut worst: f64 = 0.0;
        for (a, r) in ours.iter().zip(&data) {
            for (x, y) in a.iter().zip(&r[n_in..]) {
                if x.is_nan() && y.is_nan() {
                    continue;
                }
                worst = worst.max((x - y).abs());
            }
        }
        assert!(worst <= ROUNDED_INPUTS_TOL, "{name}: max |diff| {worst:e}");
        eprintln!(
            "fuzzylite example {name}: {} rows, max |diff| {worst:.2e}",
            data.len()
        );
    }
}
