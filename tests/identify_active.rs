//! `fesd identify active` machinery end to end (issue 10, P2): the passive model identified
//! from a simulated `riener` drop, then the active model from a simulated staircase
//! stimulation test on a small MOGA budget, validated on a held-out random pattern: the
//! front is printed and written, one solution chosen, the output runs; a recording without
//! stimulation is refused. The 3° held-out target is NOT met yet (README,
//! "Identification"): this test checks the machinery with a bound it states, not that target.

use std::path::{Path, PathBuf};
use std::process::Command;

const DROP: &str = "tests/fixtures/identify/drop.toml";
const STIM: &str = "tests/fixtures/identify/stim.toml";

fn fesd(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_fesd"))
        .args(args)
        .output()
        .expect("run fesd");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn simulate(dir: &Path, name: &str, config: &str, sets: &[&str]) -> PathBuf {
    let out = dir.join(format!("{name}.mcap"));
    let out_s = out.to_str().expect("utf-8 path").to_string();
    let mut args = vec!["simulate", "--config", config, "-q", "--out", &out_s];
    for s in sets {
        args.extend(["--set", s]);
    }
    let (code, _, err) = fesd(&args);
    assert_eq!(code, 0, "simulate {name}: {err}");
    out
}

fn value(stdout: &str, key: &str) -> f64 {
    stdout
        .lines()
        .rev()
        .find_map(|l| l.strip_prefix(&format!("{key}: ")))
        .and_then(|v| v.trim().parse().ok())
        .unwrap_or_else(|| panic!("no {key} in {stdout}"))
}

fn p(path: &Path) -> &str {
    path.to_str().expect("utf-8 path")
}

#[test]
fn identify_active_writes_a_front_and_a_runnable_model_and_refuses_a_test_without_stimulation() {
    let dir = tempfile::tempdir().expect("tempdir");
    let drop = simulate(dir.path(), "drop", DROP, &[]);
    let passive = dir.path().join("passive.toml");
    let (code, out, err) = fesd(&[
        "identify",
        "passive",
        p(&drop),
        "--config",
        DROP,
        "--out",
        p(&passive),
        "-q",
    ]);
    assert_eq!(code, 0, "{out}\n{err}");
    let stair = simulate(dir.path(), "stair", STIM, &[]);
    let random = simulate(
        dir.path(),
        "random",
        STIM,
        &["controller.stim_test.pattern=\"random\"", "leg.seed=4"],
    );
    let active = dir.path().join("active.toml");
    let (code, out, err) = fesd(&[
        "identify",
        "active",
        p(&stair),
        "--config",
        p(&passive),
        "--validate",
        p(&random),
        "--out",
        p(&active),
        "--population",
        "16",
        "--generations",
        "6",
        // The collocated prior alone is about 8 deg off on this leg (README).
        "--max-rms-deg",
        "12",
        "-q",
    ]);
    assert_eq!(code, 0, "{out}\n{err}");
    assert!(value(&out, "rms_deg") <= 12.0, "{out}");
    assert!(value(&out, "validation_rms_deg") <= 12.0, "{out}");
    assert_eq!(value(&out, "evaluations"), 16.0 * 7.0);
    assert!(out.contains("(chosen)"), "{out}");
    let front = std::fs::read_to_string(dir.path().join("active.pareto.csv")).expect("front");
    assert!(front.starts_with("mse_deg2,weights,delay_s"), "{front}");
    assert!(front.lines().count() >= 2);
    let plot = std::fs::read_to_string(dir.path().join("active.pareto.svg")).expect("plot");
    assert!(
        plot.starts_with("<svg") && plot.contains("fill=\"red\""),
        "{plot}"
    );
    // The output runs as it is.
    let (code, _, err) = fesd(&["simulate", "--config", p(&active), "-q", "--duration", "2"]);
    assert_eq!(code, 0, "{err}");

    // A pendulum test has no stimulation: refused, exit 2, one line.
    let out2 = dir.path().join("never.toml");
    let (code, _, err) = fesd(&[
        "identify",
        "active",
        p(&drop),
        "--config",
        p(&passive),
        "--out",
        p(&out2),
        "-q",
    ]);
    assert_eq!((code, err.lines().count()), (2, 1), "{err}");
    assert!(err.contains("never stimulated"), "{err}");
    assert!(!out2.exists());
}
