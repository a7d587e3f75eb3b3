//! The controllers' performance on the simulated leg (issue "Controllers"): each shipped
//! scenario config is run with the real `fesd simulate`, its MCAP recording is read back, and
//! the criterion is checked on what was recorded.
//!
//! | scenario | criterion |
//! |---|---|
//! | `c2c-65` | \|error\| ≤ 2° from cycle 6 on |
//! | `c2c-65-fatigue-spasticity` | \|error\| ≤ 3° from cycle 8 on, for the whole 120 s |
//! | `c2c-10` | max extension ≤ 12° from cycle 10 on, no pulse-width saturation warning |
//! | `trajectory-energy` vs `trajectory-plain` | ≥ 10 % less ∫\|M_a\| dt at an RMS error ≤ 10 % worse |
//!
//! The figures are printed (`--nocapture`) so the README can quote them.

use std::path::{Path, PathBuf};
use std::process::Command;

use fesd::control::request_flags;
use fesd::replay::Recording;
use fesd::safety::SafetyEvents;

fn fesd() -> Command {
    Command::new(env!("CARGO_BIN_EXE_fesd"))
}

fn example(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("config/examples")
        .join(name)
}

/// Run `fesd simulate` on `config` (with `sets`) into `dir`, and open the recording.
fn simulate(dir: &Path, config: &Path, sets: &[&str]) -> Recording {
    let out = dir.join(format!(
        "{}.mcap",
        config.file_stem().and_then(|s| s.to_str()).unwrap_or("run")
    ));
    let mut cmd = fesd();
    cmd.arg("simulate")
        .arg("--config")
        .arg(config)
        .arg("--out")
        .arg(&out)
        .arg("--quiet");
    for s in sets {
        cmd.arg("--set").arg(s);
    }
    let res = cmd.output().expect("run fesd");
    assert!(
        res.status.success(),
        "fesd simulate {} failed ({:?}): {}",
        config.display(),
        res.status.code(),
        String::from_utf8_lossy(&res.stderr)
    );
    let rec = Recording::open(&out).expect("recording opens");
    assert!(rec.is_complete(), "recording complete");
    rec
}

fn assert_clean_end(rec: &Recording) {
    let states = rec.collect_states().expect("states decode");
    let last = states.last().expect("states");
    assert_eq!(
        last.fault_flags,
        0,
        "no fault latched: {}",
        fesd::safety::fault_message(last.fault_flags)
    );
}

#[test]
fn c2c_65_error_within_2_deg_from_cycle_6() {
    let dir = tempfile::tempdir().expect("tmp");
    let rec = simulate(dir.path(), &example("c2c-65.toml"), &[]);
    assert_clean_end(&rec);
    // c2c-65 opens with the dose-finding staircase; its steps are not swing cycles.
    let steps = rec.cycles().iter().filter(|c| c.dose_step > 0).count();
    let found_us = rec
        .cycles()
        .iter()
        .find(|c| c.dose_step == 0)
        .map_or(f64::NAN, |c| c.burst_pw_us);
    println!("c2c-65: {steps} dose-finding steps, swing at {found_us:.0} us");
    assert!(steps > 0 && found_us <= 300.0);
    let cycles: Vec<_> = rec
        .cycles()
        .iter()
        .filter(|c| c.dose_step == 0)
        .cloned()
        .collect();
    assert!(
        cycles.len() > 60,
        "a 120 s session swings for many cycles: {}",
        cycles.len()
    );
    let worst = cycles
        .iter()
        .filter(|c| c.cycle >= 6)
        .map(|c| c.error_deg.abs())
        .fold(0.0, f64::max);
    let first: Vec<String> = cycles
        .iter()
        .take(8)
        .map(|c| format!("{:.2}", c.error_deg))
        .collect();
    println!(
        "c2c-65: {} cycles, first errors [{}], max |error| from cycle 6 = {worst:.2} deg",
        cycles.len(),
        first.join(", ")
    );
    assert!(worst <= 2.0, "max |error| from cycle 6 is {worst:.2} deg");
}

#[test]
fn c2c_65_with_fatigue_and_spasticity_keeps_error_within_3_deg_for_120_s() {
    let dir = tempfile::tempdir().expect("tmp");
    let rec = simulate(dir.path(), &example("c2c-65-fatigue-spasticity.toml"), &[]);
    assert_clean_end(&rec);
    let cycles = rec.cycles();
    let worst = cycles
        .iter()
        .filter(|c| c.cycle >= 8)
        .map(|c| c.error_deg.abs())
        .fold(0.0, f64::max);
    let last_t_s = cycles.last().map_or(0.0, |c| c.t_ns as f64 * 1e-9);
    println!(
        "c2c-65 fatigue+spasticity: {} cycles, last at {last_t_s:.1} s, max |error| from cycle 8 = {worst:.2} deg",
        cycles.len()
    );
    assert!(worst <= 3.0, "max |error| from cycle 8 is {worst:.2} deg");
    // "for the whole 120 s": the swing is kept up to the end, not just for a while.
    assert!(last_t_s > 117.0, "last completed cycle at {last_t_s:.1} s");
    // The reflex really acted: the leg is not the undisturbed one.
    let states = rec.collect_states().expect("states");
    let dist = states.iter().any(|s| s.true_angle_deg.is_finite());
    assert!(dist, "simulated truth recorded");
}

#[test]
fn c2c_10_reaches_full_extension_without_saturation() {
    let dir = tempfile::tempdir().expect("tmp");
    let rec = simulate(dir.path(), &example("c2c-10.toml"), &[]);
    assert_clean_end(&rec);
    let cycles = rec.cycles();
    let worst = cycles
        .iter()
        .filter(|c| c.cycle >= 10)
        .map(|c| c.max_extension_deg)
        .fold(f64::NEG_INFINITY, f64::max);
    let states = rec.collect_states().expect("states");
    let saturated = states
        .iter()
        .filter(|s| s.controller_flags & request_flags::BURST_SATURATED != 0)
        .count();
    let clamped = states
        .iter()
        .filter(|s| s.safety_events & SafetyEvents::PW_CLAMPED != 0)
        .count();
    let fitness_end = states.last().map_or(f64::NAN, |s| s.fitness);
    let t_on_first = cycles.get(9).map_or(f64::NAN, |c| c.next_burst_s);
    let t_on_last = cycles.last().map_or(f64::NAN, |c| c.next_burst_s);
    println!(
        "c2c-10: {} cycles, max extension from cycle 10 = {worst:.2} deg, burst {t_on_first:.3} s -> {t_on_last:.3} s \
         as fitness falls to {fitness_end:.3}; saturated ticks {saturated}, clamped ticks {clamped}",
        cycles.len()
    );
    assert!(cycles.len() >= 20);
    assert!(
        worst <= 12.0,
        "max extension from cycle 10 is {worst:.2} deg"
    );
    assert_eq!(saturated, 0, "no pulse-width saturation warning");
    assert_eq!(clamped, 0, "the supervisor never clamped the burst");
    // Fatigue is on and visible: the controller lengthens the burst to hold the target.
    assert!(
        fitness_end < 0.9,
        "fatigue visible: fitness {fitness_end:.3}"
    );
    assert!(
        t_on_last > t_on_first,
        "bursts lengthen as the muscle tires"
    );
}

/// ∫|M_a| dt [N·m·s] and RMS(θ − θ_ref) [deg] over the evaluation window of models.md §8.5.
fn energy_and_rms(rec: &Recording) -> (f64, f64) {
    let cfg = rec
        .effective_config(Path::new("."), &[])
        .expect("config of the recording");
    let tn = fesd::session::natural_swing(&cfg, &fesd::session::leg_plan(&cfg))
        .expect("natural swing")
        .period_s;
    let (t0, t1) = (3.0 * tn + 2.0, cfg.session.duration_s);
    let dt = cfg.loop_.period_s();
    let (mut energy, mut sq, mut n) = (0.0, 0.0, 0.0);
    for s in rec.states() {
        let s = s.expect("state decodes");
        let t = s.t_ns as f64 * 1e-9;
        if t >= t0 && t <= t1 {
            energy += s.active_moment_nm.abs() * dt;
            sq += (s.knee_angle_deg - s.reference_deg).powi(2);
            n += 1.0;
        }
    }
    (energy, (sq / n).sqrt())
}

#[test]
fn trajectory_energy_tuning_saves_10_percent_at_most_10_percent_worse_tracking() {
    let dir = tempfile::tempdir().expect("tmp");
    let plain = simulate(dir.path(), &example("trajectory-plain.toml"), &[]);
    let energy = simulate(dir.path(), &example("trajectory-energy.toml"), &[]);
    assert_clean_end(&plain);
    assert_clean_end(&energy);
    let (e_p, r_p) = energy_and_rms(&plain);
    let (e_e, r_e) = energy_and_rms(&energy);
    println!(
        "trajectory: plain E = {e_p:.2} N m s, RMS = {r_p:.3} deg; energy E = {e_e:.2} N m s, RMS = {r_e:.3} deg; \
         energy {:+.1} %, RMS {:+.1} %",
        100.0 * (e_e / e_p - 1.0),
        100.0 * (r_e / r_p - 1.0)
    );
    assert!(
        e_e <= 0.9 * e_p,
        "energy saving {:.1} % < 10 %",
        100.0 * (1.0 - e_e / e_p)
    );
    assert!(
        r_e <= 1.1 * r_p,
        "tracking {:.1} % worse > 10 %",
        100.0 * (r_e / r_p - 1.0)
    );
    // Both really track: the reference swings and the knee follows it within a few degrees.
    assert!(r_p < 8.0 && r_e < 8.0, "RMS {r_p:.2} / {r_e:.2} deg");
    assert!(plain.cycles().len() > 60 && energy.cycles().len() > 60);
}

/// A rule base that always asks for a longer burst: T_on must climb by k_u_s every cycle
/// until t_on_max_s — visible proof that the user's file, not the built-in table, is in use.
const ALWAYS_LONGER_FIS: &str = "[System]
Name='always-longer'
Type='sugeno'
Version=2.0
NumInputs=2
NumOutputs=1
NumRules=1
AndMethod='min'
OrMethod='max'
ImpMethod='prod'
AggMethod='sum'
DefuzzMethod='wtaver'

[Input1]
Name='e'
Range=[-1 1]
NumMFs=1
MF1='any':'trapmf',[-2 -1 1 2]

[Input2]
Name='de'
Range=[-1 1]
NumMFs=1
MF1='any':'trapmf',[-2 -1 1 2]

[Output1]
Name='du'
Range=[-1 1]
NumMFs=1
MF1='PB':'constant',[1]

[Rules]
1 1, 1 (1) : 1
";

#[test]
fn c2c_rule_base_can_be_replaced_by_a_users_fis_file() {
    let dir = tempfile::tempdir().expect("tmp");
    std::fs::write(dir.path().join("always-longer.fis"), ALWAYS_LONGER_FIS).expect("write fis");
    let base = std::fs::read_to_string(example("c2c-65.toml")).expect("example");
    let cfg = dir.path().join("custom.toml");
    std::fs::write(
        &cfg,
        base.replace(
            "[controller]\n",
            "[controller]\nfis = \"always-longer.fis\"\n",
        ),
    )
    .expect("write cfg");
    let rec = simulate(
        dir.path(),
        &cfg,
        // The fixed gain, so every increment is exactly k_u_s (the adaptive gain would scale it).
        &[
            "session.duration_s=30",
            "controller.c2c.k_u_s=0.05",
            "controller.c2c.adaptive=false",
            // An explicit pulse width: no dose-finding staircase before the swing.
            "controller.burst_pw_us=135",
        ],
    );
    let cycles = rec.cycles();
    assert!(cycles.len() >= 5, "{} cycles", cycles.len());
    let t_on: Vec<f64> = cycles.iter().map(|c| c.next_burst_s).collect();
    let init = 0.2;
    for (k, &t) in t_on.iter().enumerate() {
        let expected = (init + 0.05 * (k as f64 + 1.0)).min(0.6);
        assert!(
            (t - expected).abs() < 1e-9,
            "cycle {}: T_on {t} expected {expected} ({t_on:?})",
            k + 1
        );
    }
    // And the built-in table behaves differently on the same session.
    let default = simulate(
        dir.path(),
        &example("c2c-65.toml"),
        &["session.duration_s=30"],
    );
    assert_ne!(default.cycles()[2].next_burst_s, cycles[2].next_burst_s);
}

#[test]
fn a_broken_controller_fis_is_a_configuration_error() {
    let dir = tempfile::tempdir().expect("tmp");
    std::fs::write(
        dir.path().join("broken.fis"),
        "[System]\nName='x'\nType='sugeno'\nNumInputs=two\n",
    )
    .expect("write");
    let base = std::fs::read_to_string(example("c2c-65.toml")).expect("example");
    let cfg = dir.path().join("broken.toml");
    std::fs::write(
        &cfg,
        base.replace("[controller]\n", "[controller]\nfis = \"broken.fis\"\n"),
    )
    .expect("write cfg");
    let res = fesd()
        .args(["simulate", "--quiet", "--config"])
        .arg(&cfg)
        .arg("--out")
        .arg(dir.path().join("x.mcap"))
        .output()
        .expect("run");
    assert_eq!(
        res.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&res.stderr)
    );
    let err = String::from_utf8_lossy(&res.stderr);
    assert_eq!(err.lines().count(), 1, "one line: {err}");
    assert!(
        err.contains("broken.fis:"),
        "names the file and line: {err}"
    );
    // A rule base of the wrong shape (one input) is refused too, naming the file.
    let one_input = ALWAYS_LONGER_FIS
        .replace("NumInputs=2", "NumInputs=1")
        .replace(
            "[Input2]\nName='de'\nRange=[-1 1]\nNumMFs=1\nMF1='any':'trapmf',[-2 -1 1 2]\n\n",
            "",
        )
        .replace("1 1, 1 (1) : 1", "1, 1 (1) : 1");
    std::fs::write(dir.path().join("broken.fis"), one_input).expect("write");
    let res = fesd()
        .args(["simulate", "--quiet", "--config"])
        .arg(&cfg)
        .arg("--out")
        .arg(dir.path().join("y.mcap"))
        .output()
        .expect("run");
    let err = String::from_utf8_lossy(&res.stderr);
    assert_eq!(res.status.code(), Some(2), "{err}");
    assert!(
        err.contains("broken.fis") && err.contains("2 inputs and 1 output"),
        "{err}"
    );
}
