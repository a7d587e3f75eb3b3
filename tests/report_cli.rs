//! `fesd report` through the binary: SVG and PNG pages of a c2c session with fatigue, a
//! compared pair, and one clear line with exit 2 for what is not a report's input.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn fesd(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_fesd"))
        .args(args)
        .output()
        .expect("fesd runs")
}

fn repo(path: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join(path)
        .display()
        .to_string()
}

/// A 30 s c2c session at full extension with fatigue (the burst grows as the muscle tires).
fn simulated(dir: &Path, name: &str, extra: &[&str]) -> PathBuf {
    let out = dir.join(name);
    let config = repo("config/examples/c2c-10.toml");
    let mut args = vec!["simulate", "-q", "--config", &config, "--duration", "30"];
    for e in extra {
        args.extend(["--set", e]);
    }
    let out_s = out.display().to_string();
    args.extend(["--out", &out_s]);
    let o = fesd(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    out
}

fn png_size(bytes: &[u8]) -> (u32, u32) {
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "a PNG file");
    let be = |i: usize| u32::from_be_bytes([bytes[i], bytes[i + 1], bytes[i + 2], bytes[i + 3]]);
    (be(16), be(20))
}

fn no_temporaries_left(dir: &Path) {
    for e in std::fs::read_dir(dir).expect("readable") {
        let name = e.expect("entry").file_name().to_string_lossy().into_owned();
        assert!(!name.contains(".tmp-"), "left behind: {name}");
    }
}

#[test]
fn a_fatigue_session_makes_an_svg_and_a_png_page_with_its_summary() {
    let dir = tempfile::tempdir().expect("temporary directory");
    let rec = simulated(dir.path(), "day1.mcap", &[]);
    let svg = dir.path().join("day1.svg");
    let o = fesd(&[
        "report",
        rec.to_str().expect("UTF-8 path"),
        "--out",
        svg.to_str().expect("UTF-8 path"),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("cycle error from cycle 6"), "{stdout}");
    assert!(
        stdout.contains(&format!("report: {}", svg.display())),
        "{stdout}"
    );
    let text = std::fs::read_to_string(&svg).expect("the SVG exists");
    for label in [
        "knee flexion [deg]",
        "pulse width [µs]",
        "time [s]",
        "Per cycle: burst duration [s]",
        "Per cycle: cycle error [deg]",
        "max extension per cycle",
        "subject sim-c2c-10",
    ] {
        assert!(text.contains(label), "the page lacks {label:?}");
    }
    let png = dir.path().join("day1.png");
    let o = fesd(&[
        "report",
        rec.to_str().expect("UTF-8 path"),
        "--out",
        png.to_str().expect("UTF-8 path"),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let bytes = std::fs::read(&png).expect("the PNG exists");
    assert_eq!(png_size(&bytes), fesd::report::PAGE_PX);
    no_temporaries_left(dir.path());
}

#[test]
fn a_compared_pair_names_both_sessions_on_one_page() {
    let dir = tempfile::tempdir().expect("temporary directory");
    let day1 = simulated(dir.path(), "day1.mcap", &[]);
    let day5 = simulated(dir.path(), "day5.mcap", &["leg.fmax_scale=0.6"]);
    for out in ["pair.svg", "pair.png"] {
        let out = dir.path().join(out);
        let o = fesd(&[
            "report",
            day1.to_str().expect("UTF-8 path"),
            "--compare",
            day5.to_str().expect("UTF-8 path"),
            "--out",
            out.to_str().expect("UTF-8 path"),
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let stdout = String::from_utf8_lossy(&o.stdout);
        assert!(
            stdout.contains("day1.mcap") && stdout.contains("day5.mcap"),
            "{stdout}"
        );
    }
    let text = std::fs::read_to_string(dir.path().join("pair.svg")).expect("SVG");
    assert!(text.contains("day1.mcap") && text.contains("day5.mcap"));
    assert!(text.contains("(compared)"));
}

#[test]
fn what_is_not_a_report_input_or_output_is_one_line_and_exit_2() {
    let dir = tempfile::tempdir().expect("temporary directory");
    let rec = simulated(dir.path(), "s.mcap", &[]);
    let not_mcap = dir.path().join("notes.mcap");
    std::fs::write(&not_mcap, "not a recording").expect("write");
    let svg = dir.path().join("x.svg").display().to_string();
    let cases: [(Vec<String>, &str); 3] = [
        (
            vec![
                rec.display().to_string(),
                "--out".into(),
                dir.path().join("x.pdf").display().to_string(),
            ],
            "name the file *.svg or *.png",
        ),
        (
            vec![not_mcap.display().to_string(), "--out".into(), svg.clone()],
            "is not an MCAP recording",
        ),
        (
            vec![
                dir.path().join("missing.mcap").display().to_string(),
                "--out".into(),
                svg,
            ],
            "cannot read the recording",
        ),
    ];
    for (args, expected) in cases {
        let mut all = vec!["report"];
        all.extend(args.iter().map(String::as_str));
        let o = fesd(&all);
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{all:?}: {stderr}");
        assert_eq!(stderr.lines().count(), 1, "one line: {stderr}");
        assert!(stderr.contains(expected), "{stderr}");
    }
    assert!(!dir.path().join("x.svg").exists());
    let o = fesd(&[
        "report",
        rec.to_str().expect("UTF-8 path"),
        "--out",
        dir.path()
            .join("no/such/dir/x.svg")
            .to_str()
            .expect("UTF-8 path"),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("does not exist"));
    no_temporaries_left(dir.path());
}
