//! One configuration across subjects (issue 12): each target's shipped c2c configuration,
//! unchanged apart from the subject keys under `[leg]`, on the simulated population of
//! `tests/util/population.rs` — `leg.fmax_scale` 0.3 to 1.0, both plants, fatigue and
//! spasticity on and off, two (seed, initial angle) variants: 96 subjects per target, each a
//! 120 s session simulated in process at the shipped 100 Hz loop rate.
//!
//! | target | file | required from cycle 10 on |
//! |---|---|---|
//! | 30° | `c2c-30.toml` | \|max extension − target\| ≤ 2° on every subject |
//! | 50° | `c2c-50.toml` | ≤ 2° on every subject |
//! | 65° | `c2c-65.toml` | ≤ 2° on every subject |
//! | 10° | `c2c-10.toml` | max extension ≤ 12° on every riener-plant subject that can reach it |
//!
//! "Can reach it": the controller never needed the longest burst allowed (`t_on_max_s` =
//! 0.6 s at the 300 µs cap) from cycle 10 on. A subject that did is at the limit of its
//! muscle at the caps (too weak, or too tired) and is excused; the test prints which.
//!
//! The 10° row excludes the thesis plant: there the shipped full-extension configuration
//! (300 µs, the thesis scenario) ends with a latched supervisor fault on 46 of 48 subjects
//! within the first cycles, so no cycle from the 10th on exists to judge; the test checks that
//! a faulted session stops there and prints the two that run (weak, spastic legs).
//!
//! The worst errors are printed (`--nocapture`); `cargo run --release --example population`
//! prints the whole table the README quotes.

#[path = "util/population.rs"]
mod population;

use std::path::{Path, PathBuf};

use population::Outcome;

const DURATION_S: f64 = 120.0;
/// `controller.c2c.t_on_max_s` and `safety.pw_max_us` of the shipped files.
const T_ON_MAX_S: f64 = 0.6;
const PW_CAP_US: f64 = 300.0;

fn example(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("config/examples")
        .join(name)
}

fn run(file: &str) -> Vec<Outcome> {
    population::run_all(
        &example(file),
        &population::population(),
        DURATION_S,
        &[],
        population::default_threads(),
    )
}

fn report(file: &str, out: &[Outcome]) {
    let worst = out
        .iter()
        .max_by(|a, b| a.worst_error_deg.total_cmp(&b.worst_error_deg));
    if let Some(w) = worst {
        println!(
            "{file}: {} subjects, worst {:.2} deg ({})",
            out.len(),
            w.worst_error_deg,
            w.subject.label()
        );
    }
}

fn assert_within(file: &str, bound_deg: f64) {
    let out = run(file);
    report(file, &out);
    assert_eq!(out.len(), population::population().len());
    let bad: Vec<String> = out
        .iter()
        .filter(|o| o.worst_error_deg.is_nan() || o.worst_error_deg > bound_deg)
        .map(|o| {
            format!(
                "{}: {:.2} deg over {} cycles, faults {:#x}",
                o.subject.label(),
                o.worst_error_deg,
                o.cycles,
                o.fault_flags
            )
        })
        .collect();
    assert!(
        bad.is_empty(),
        "{file}: {} subjects above {bound_deg} deg:\n{}",
        bad.len(),
        bad.join("\n")
    );
    // The adaptation never asked for more than the cap: the supervisor clamps anyway, but the
    // controller itself stays inside it.
    for o in &out {
        assert!(
            f64::from(o.pw_max_us) <= PW_CAP_US,
            "{}: {} us",
            o.subject.label(),
            o.pw_max_us
        );
        assert_eq!(o.fault_flags, 0, "{}: no fault", o.subject.label());
        assert!(
            o.records
                .iter()
                .all(|c| c.next_burst_s <= T_ON_MAX_S && c.output_gain <= 2.0),
            "{}: burst and gain within their caps",
            o.subject.label()
        );
    }
}

#[test]
fn c2c_30_holds_every_subject_within_2_deg() {
    assert_within("c2c-30.toml", 2.0);
}

#[test]
fn c2c_50_holds_every_subject_within_2_deg() {
    assert_within("c2c-50.toml", 2.0);
}

#[test]
fn c2c_65_holds_every_subject_within_2_deg() {
    assert_within("c2c-65.toml", 2.0);
}

#[test]
fn c2c_10_reaches_full_extension_on_every_riener_subject() {
    let out = run("c2c-10.toml");
    let (riener, thesis): (Vec<Outcome>, Vec<Outcome>) =
        out.into_iter().partition(|o| o.subject.plant == "riener");
    report("c2c-10.toml (riener)", &riener);
    let mut cannot = Vec::new();
    for o in &riener {
        assert_eq!(o.fault_flags, 0, "{}", o.subject.label());
        // A subject whose controller needed the longest burst allowed (t_on_max_s, at the
        // 300 us cap) on some cycle from the 10th on is at the limit of its muscle at the caps:
        // it is excused and listed. Every other subject must stay at or below 12 deg.
        let saturated = o.records.windows(2).any(|w| {
            w[1].cycle >= population::FROM_CYCLE && w[0].next_burst_s >= T_ON_MAX_S - 1e-9
        });
        if saturated {
            assert!(o.records.iter().all(|c| c.burst_pw_us >= PW_CAP_US));
            cannot.push(o.subject.label());
            continue;
        }
        assert!(
            o.worst_extension_deg <= 12.0,
            "{}: max extension {:.2} deg from cycle 10, burst never at its cap",
            o.subject.label(),
            o.worst_extension_deg
        );
    }
    println!(
        "c2c-10.toml: {} riener subjects cannot reach 12 deg at the caps (0.6 s at 300 us): {cannot:?}",
        cannot.len()
    );
    assert!(cannot.len() < riener.len() / 4, "most subjects reach it");
    // The thesis plant: most sessions are stopped by the supervisor in the first cycles (a
    // latched fault stops stimulation for good: no cycle runs on after it).
    let stopped = thesis.iter().filter(|o| o.fault_flags != 0).count();
    for o in thesis.iter().filter(|o| o.fault_flags != 0) {
        assert!(
            o.cycles < population::FROM_CYCLE as usize,
            "{}",
            o.subject.label()
        );
    }
    println!(
        "c2c-10.toml (thesis): {stopped} of {} sessions stopped by a latched fault; the others: {:?}",
        thesis.len(),
        thesis
            .iter()
            .filter(|o| o.fault_flags == 0)
            .map(|o| format!(
                "{} max extension {:.2} deg",
                o.subject.label(),
                o.worst_extension_deg
            ))
            .collect::<Vec<_>>()
    );
}

#[test]
fn adaptation_and_dose_finding_are_deterministic() {
    // Same subject twice: the same staircase, estimates and gains to the last bit (no clock,
    // no randomness beyond the seeded leg).
    let subject = population::population()[population::population().len() - 3];
    let a = population::run(&example("c2c-30.toml"), subject, 60.0, &[]);
    let b = population::run(&example("c2c-30.toml"), subject, 60.0, &[]);
    let bits = |o: &Outcome| -> Vec<u64> {
        o.records
            .iter()
            .chain(&o.dose_steps)
            .flat_map(|c| {
                [
                    c.max_extension_deg.to_bits(),
                    c.next_burst_s.to_bits(),
                    c.sensitivity_deg_per_s.to_bits(),
                    c.output_gain.to_bits(),
                    c.burst_pw_us.to_bits(),
                ]
            })
            .collect()
    };
    assert!(!a.dose_steps.is_empty() && a.records.len() > 10);
    assert_eq!(bits(&a), bits(&b));
}
