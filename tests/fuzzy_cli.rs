//! `fesd fis` from the outside: the real binary in temp dirs. The stdout contract of `eval`
//! (architecture.md §8), one clear error line for malformed rows and malformed files
//! (tests/fixtures/fis/bad/, each naming the line it expects in an `expect-line:` comment),
//! surfaces, `show` with pruned rules, and `convert`.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

use fesd::fuzzy::{FisScratch, load_path};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/fis")
        .join(name)
}

fn fesd(args: &[&str], stdin: &str) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_fesd"))
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run fesd");
    // fesd may exit (bad file) before reading its input; a broken pipe here is expected.
    let _ = child
        .stdin
        .take()
        .expect("stdin")
        .write_all(stdin.as_bytes());
    child.wait_with_output().expect("fesd finishes")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn path_str(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

#[test]
fn eval_prints_only_the_outputs_at_full_precision_in_output_order() {
    let sys = fixture("maxima.fll");
    let input = "# load\tspeed\n\n1\t-2\n  \n5.5\t0.25\n# trailing comment\n9.75\t2.9\n";
    let out = fesd(&["fis", "eval", path_str(&sys)], input);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let stdout = text(&out.stdout);
    let lines: Vec<&str> = stdout.lines().collect();
    assert_eq!(lines.len(), 3, "{stdout}");
    // Bit-for-bit what the library computes: `{}` of f64 round-trips.
    let fis = load_path(&sys).expect("fixture");
    let mut scratch = FisScratch::new(&fis);
    let mut y = [0.0; 4];
    for (line, x) in lines.iter().zip([[1.0, -2.0], [5.5, 0.25], [9.75, 2.9]]) {
        let _ = fis.eval(&x, &mut y, &mut scratch).expect("fits");
        let got: Vec<f64> = line
            .split('\t')
            .map(|v| v.parse().expect("only numbers on stdout"))
            .collect();
        assert_eq!(got.len(), 4);
        for (g, e) in got.iter().zip(&y) {
            assert_eq!(g.to_bits(), e.to_bits(), "{line}");
        }
    }
}

#[test]
fn eval_reads_an_input_file_and_writes_notes_only_to_stderr() {
    let dir = tempfile::tempdir().expect("temp dir");
    let rows = dir.path().join("rows.tsv");
    // Out of range (clamped) and inside a gap where nothing fires (fallback).
    std::fs::write(&rows, "0.35\t5\n2\t5\n").expect("rows");
    let sys = fixture("sugeno0.fis");
    let out = fesd(
        &["fis", "eval", path_str(&sys), "--input", path_str(&rows)],
        "",
    );
    assert_eq!(out.status.code(), Some(0));
    assert_eq!(text(&out.stdout), "0.5\n0\n");
    let err = text(&out.stderr);
    assert!(err.contains("1 of 6 rules pruned"), "{err}");
    assert!(
        err.contains("no rule fired for output 'power' in 1 of 2 rows"),
        "{err}"
    );
    assert!(
        err.contains("1 of 2 rows had inputs outside their range"),
        "{err}"
    );
    let quiet = fesd(
        &[
            "fis",
            "eval",
            "-q",
            path_str(&sys),
            "--input",
            path_str(&rows),
        ],
        "",
    );
    assert_eq!(text(&quiet.stdout), "0.5\n0\n");
    assert!(quiet.stderr.is_empty());
}

#[test]
fn malformed_rows_give_one_error_line_with_the_line_number() {
    let sys = fixture("c2c.fis");
    for (input, line, found) in [
        ("0\t0\n0.5\n", 2, "1 fields"),
        ("# header\n0\t0\n\n0\tabc\n", 4, "'abc'"),
        ("0\t0\t0\n", 1, "3 fields"),
    ] {
        let out = fesd(&["fis", "eval", path_str(&sys)], input);
        assert_eq!(out.status.code(), Some(2));
        let err = text(&out.stderr);
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(
            err.starts_with(&format!("fesd: <stdin>:{line}: invalid input row (expected 2 tab-separated numbers for e, de, found {found})")),
            "{err}"
        );
    }
}

#[test]
fn every_bad_fis_and_fll_gives_one_clear_line_and_exit_2() {
    let dir = fixture("bad");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("bad fixtures")
        .map(|e| e.expect("entry").path())
        .collect();
    files.sort();
    let count = |ext: &str| {
        files
            .iter()
            .filter(|p| p.extension().is_some_and(|e| e == ext))
            .count()
    };
    assert!(count("fis") >= 12 && count("fll") >= 12, "a dozen of each");
    for f in &files {
        let head = std::fs::read(f).expect("read");
        let head = String::from_utf8_lossy(&head[..head.len().min(200)]).into_owned();
        let line: usize = head
            .split("expect-line: ")
            .nth(1)
            .and_then(|s| s.split(|c: char| !c.is_ascii_digit()).next())
            .and_then(|s| s.parse().ok())
            .unwrap_or(1);
        let out = fesd(&["fis", "eval", path_str(f)], "0\n");
        let err = text(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{}: {err}", f.display());
        assert_eq!(err.lines().count(), 1, "{}: {err}", f.display());
        assert!(!err.contains("panicked"), "{err}");
        assert!(
            err.starts_with(&format!("fesd: {}:{line}: ", f.display())),
            "{}: expected line {line}: {err}",
            f.display()
        );
        assert!(out.stdout.is_empty());
    }
}

#[test]
fn a_missing_file_is_one_line_and_exit_2() {
    let out = fesd(&["fis", "eval", "/nonexistent/c2c.fis"], "");
    assert_eq!(out.status.code(), Some(2));
    let err = text(&out.stderr);
    assert_eq!(err.lines().count(), 1);
    assert!(
        err.starts_with("fesd: /nonexistent/c2c.fis: cannot read"),
        "{err}"
    );
}

#[test]
fn files_without_a_known_extension_are_recognised_by_content() {
    let dir = tempfile::tempdir().expect("temp dir");
    for (name, copy) in [
        ("tipper.fis", "tipper.txt"),
        ("trajectory.fll", "trajectory"),
    ] {
        let p = dir.path().join(copy);
        std::fs::copy(fixture(name), &p).expect("copy");
        let a = fesd(&["fis", "eval", path_str(&fixture(name))], "0.3\t0.7\n");
        let b = fesd(&["fis", "eval", path_str(&p)], "0.3\t0.7\n");
        assert_eq!(b.status.code(), Some(0), "{}", text(&b.stderr));
        assert_eq!(a.stdout, b.stdout);
    }
}

#[test]
fn surface_writes_a_csv_table_with_a_header() {
    let dir = tempfile::tempdir().expect("temp dir");
    let csv = dir.path().join("tip.csv");
    let out = fesd(
        &[
            "fis",
            "surface",
            path_str(&fixture("tipper.fis")),
            "--out",
            path_str(&csv),
            "--points",
            "11",
        ],
        "",
    );
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let table = std::fs::read_to_string(&csv).expect("csv");
    let mut lines = table.lines();
    assert_eq!(lines.next(), Some("service,food,tip"));
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().expect("number")).collect())
        .collect();
    assert_eq!(rows.len(), 121);
    assert_eq!(&rows[0][..2], &[0.0, 0.0]);
    assert_eq!(&rows[120][..2], &[10.0, 10.0]);
    assert!(rows.iter().all(|r| (0.0..=30.0).contains(&r[2])));
    // A curve over one input with the other held.
    let curve = dir.path().join("curve.csv");
    let out = fesd(
        &[
            "fis",
            "surface",
            path_str(&fixture("tipper.fis")),
            "--out",
            path_str(&curve),
            "--x",
            "food",
            "--curve",
            "--hold",
            "service=2",
            "--points",
            "5",
        ],
        "",
    );
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    assert!(text(&out.stdout).contains("held service=2"));
    let table = std::fs::read_to_string(&curve).expect("csv");
    assert_eq!(table.lines().next(), Some("food,tip"));
    assert_eq!(table.lines().count(), 6);
}

#[test]
fn surface_writes_a_heat_map_svg_with_axes_and_a_colour_scale() {
    let dir = tempfile::tempdir().expect("temp dir");
    let svg = dir.path().join("c2c.svg");
    let out = fesd(
        &[
            "fis",
            "surface",
            path_str(&fixture("c2c.fis")),
            "--out",
            path_str(&svg),
            "--points",
            "21",
        ],
        "",
    );
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let doc = std::fs::read_to_string(&svg).expect("svg");
    assert!(doc.starts_with("<svg xmlns=\"http://www.w3.org/2000/svg\""));
    assert!(doc.trim_end().ends_with("</svg>"));
    // 21 x 21 cells, the colour scale and the axis labels.
    assert!(doc.matches("<rect").count() >= 441 + 64);
    for label in [">e<", ">de<", ">du<", ">-1<", ">1<", ">0.5<"] {
        assert!(doc.contains(label), "missing {label}");
    }
}

#[test]
fn surface_rejects_unknown_inputs_and_formats() {
    let sys = fixture("c2c.fis");
    let out = fesd(&["fis", "surface", path_str(&sys), "--out", "x.png"], "");
    assert_eq!(out.status.code(), Some(2));
    let out = fesd(
        &[
            "fis",
            "surface",
            path_str(&sys),
            "--out",
            "x.csv",
            "--x",
            "speed",
        ],
        "",
    );
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out.stderr).contains("no input 'speed' (expected one of e, de or 1..=2)"));
}

#[test]
fn show_lists_every_rule_with_its_weight_and_marks_pruned_ones() {
    let out = fesd(&["fis", "show", path_str(&fixture("trajectory.fll"))], "");
    assert_eq!(out.status.code(), Some(0));
    let s = text(&out.stdout);
    assert!(
        s.contains("rules: 25 (22 active, 3 pruned: weight < 0.05)"),
        "{s}"
    );
    let pruned: Vec<&str> = s.lines().filter(|l| l.contains("PRUNED")).collect();
    assert_eq!(pruned.len(), 3, "{s}");
    assert!(pruned.iter().any(|l| l.contains("w=0.03")));
    assert!(s.contains("if e is PB and ce is PB then u is VL"));
    assert!(s.contains("fallback 0"));
}

#[test]
fn convert_round_trips_through_matlab_and_toml() {
    let dir = tempfile::tempdir().expect("temp dir");
    let rows = "0.1\t0.2\n-0.7\t0.9\n1\t-1\n0.33\t0.5\n";
    for (src, out_name) in [
        ("c2c.fis", "c2c_again.fis"),
        ("trajectory.fll", "trajectory.toml"),
        ("sugeno1.fis", "sugeno1.toml"),
    ] {
        let src = fixture(src);
        let dst = dir.path().join(out_name);
        let out = fesd(
            &["fis", "convert", path_str(&src), "--out", path_str(&dst)],
            "",
        );
        assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
        let a = fesd(&["fis", "eval", "-q", path_str(&src)], rows);
        let b = fesd(&["fis", "eval", "-q", path_str(&dst)], rows);
        assert_eq!(text(&b.stderr), "");
        assert_eq!(a.stdout, b.stdout, "{out_name}");
    }
}
