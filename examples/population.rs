//! The c2c controller on a simulated subject population (issue 12): prints, per subject class
//! (plant, `leg.fmax_scale`, fatigue, spasticity; seeds and initial angles pooled), the worst
//! |max extension − target| from cycle 10 on, for each target's shipped configuration.
//!
//! ```text
//! cargo run --release --example population                    # the shipped configurations
//! cargo run --release --example population -- --set controller.c2c.adaptive=false
//! cargo run --release --example population -- --duration 120 --threads 2 --detail
//! ```
//!
//! `--set K=V` applies to every run (after the subject's keys); `--detail` also prints every
//! subject whose error is above the target's bound, `--all` every subject, `--trace TEXT`
//! the cycles of the subjects whose label contains TEXT, `--dir DIR` takes the four files from
//! DIR instead of config/examples. Deterministic: the same arguments print
//! the same table.

#[path = "../tests/util/population.rs"]
mod population;

use std::path::{Path, PathBuf};

/// The shipped configuration of each target, and the issue's bound for it [deg].
const TARGETS: [(&str, f64); 4] = [
    ("c2c-30.toml", 2.0),
    ("c2c-50.toml", 2.0),
    ("c2c-65.toml", 2.0),
    ("c2c-10.toml", 12.0),
];

fn main() {
    let mut duration_s = 120.0;
    let mut threads = population::default_threads();
    let mut extra: Vec<String> = Vec::new();
    let mut detail = false;
    let mut all = false;
    let mut trace: Option<String> = None;
    let mut dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/examples");
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--duration" => duration_s = args.next().and_then(|v| v.parse().ok()).unwrap_or(120.0),
            "--threads" => threads = args.next().and_then(|v| v.parse().ok()).unwrap_or(1),
            "--set" => extra.extend(args.next()),
            "--detail" => detail = true,
            "--all" => all = true,
            "--trace" => trace = args.next(),
            "--dir" => dir = args.next().map(PathBuf::from).unwrap_or(dir),
            other => {
                eprintln!("unknown argument {other}; see the module doc");
                std::process::exit(2);
            }
        }
    }
    let subjects = population::population();
    let mut columns = Vec::new();
    let mut results = Vec::new();
    for (file, bound) in TARGETS {
        let path: PathBuf = dir.join(file);
        let out = population::run_all(&path, &subjects, duration_s, &extra, threads);
        let target = out.first().map_or(f64::NAN, |o| o.target_deg);
        let over: Vec<_> = out.iter().filter(|o| o.worst_error_deg > bound).collect();
        eprintln!(
            "{file}: target {target:.0} deg, {} subjects, {} above {bound} deg",
            out.len(),
            over.len()
        );
        if detail || all {
            for o in out.iter().filter(|o| all || o.worst_error_deg > bound) {
                let last = o.records.last();
                eprintln!(
                    "  {}: worst {:.2} deg, extension {:.1}..{:.1} deg, {} cycles, faults {:#x}, \
                     last estimate {:.0} deg/s gain {:.2} burst {:.3} s at {:.0} us ({} dose steps)",
                    o.subject.label(),
                    o.worst_error_deg,
                    o.best_extension_deg,
                    o.worst_extension_deg,
                    o.cycles,
                    o.fault_flags,
                    last.map_or(f64::NAN, |c| c.sensitivity_deg_per_s),
                    last.map_or(f64::NAN, |c| c.output_gain),
                    last.map_or(f64::NAN, |c| c.next_burst_s),
                    last.map_or(f64::NAN, |c| c.burst_pw_us),
                    o.dose_steps.len(),
                );
            }
        }
        for o in out.iter().filter(|o| {
            trace
                .as_ref()
                .is_some_and(|t| o.subject.label().contains(t.as_str()))
        }) {
            eprintln!("  trace {} ({file}):", o.subject.label());
            for c in &o.records {
                eprintln!(
                    "    cycle {:>3} flex {:6.1} ext {:6.1} burst {:.3} next {:.3} s est {:6.0} gain {:.2}",
                    c.cycle,
                    c.max_flexion_deg,
                    c.max_extension_deg,
                    c.burst_s,
                    c.next_burst_s,
                    c.sensitivity_deg_per_s,
                    c.output_gain
                );
            }
        }
        columns.push(format!("{target:.0}° (`{file}`)"));
        results.push(out);
    }
    print!("{}", population::table(&columns, &results));
}
