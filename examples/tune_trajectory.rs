//! Provisional tuning of the natural-trajectory controller in simulation, until `fesd tune`
//! (MOGA, models.md §8.5) exists. This is how the two shipped tunings were found:
//!
//! ```text
//! # P4-like, no energy criterion: minimise the RMS tracking error. The start (pw_offset 92,
//! # span 105, k_ce 0.0188, k_e 0.0223, u_min 0.065, weights 1) was the best point of an
//! # earlier random search over the same genes.
//! cargo run --release --example tune_trajectory -- config/examples/trajectory-plain.toml 400 rms 92 105 0.0188 0.0223 0.065
//! # P3-like, with the energy criterion: minimise ∫|M_a| dt with RMS ≤ 5.15° (1.08 × the plain
//! # design's 4.76°), starting from the genes the first run prints.
//! cargo run --release --example tune_trajectory -- config/examples/trajectory-plain.toml 1500 5.15 GENES...
//! ```
//!
//! Both runs are deterministic; they reproduce the weights and gains shipped in
//! config/examples/trajectory-plain.toml and trajectory-energy.toml (to the printed digits).
//!
//! Genes: pw_offset_us, pw_span_us, k_ce_per_dps, k_e_per_deg, u_min, then the 25 rule weights
//! (rows e NB..PB, columns ce NB..PB). A (1+1) evolution strategy with a 1/5-style step-size
//! rule and a fixed seed, so a run repeats exactly. The objectives are evaluated on
//! [3·T_n + 2 s, end] of a session on the configured simulated leg, as models.md §8.5 says.

use std::path::Path;

use fesd::config::Config;
use fesd::safety::SupervisorState;
use fesd::telemetry::VecSink;
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{Rng, SeedableRng};

/// Gene bounds of the five scalar genes; weights are in [0, 1].
const LO: [f64; 5] = [60.0, 60.0, 0.0, 0.005, 0.0];
const HI: [f64; 5] = [140.0, 220.0, 0.05, 0.1, 0.4];
/// The default tuning of models.md §7.3 with all weights 1.
const START: [f64; 5] = [100.0, 200.0, 0.01, 1.0 / 30.0, 0.02];
/// Largest pulse width the genes may ask for: the scenario's safety.pw_max_us.
const PW_CAP_US: f64 = 300.0;

/// ∫|M_a| dt [N·m·s] and RMS error [deg] of the session with genes `x`, or `None` if it
/// faulted or could not be evaluated.
fn evaluate(path: &Path, x: &[f64], seed: u64) -> Option<(f64, f64)> {
    let rows: Vec<String> = (0..5)
        .map(|i| {
            format!(
                "[{}]",
                (0..5)
                    .map(|j| format!("{:.4}", x[5 + i * 5 + j]))
                    .collect::<Vec<_>>()
                    .join(",")
            )
        })
        .collect();
    let sets = vec![
        format!("controller.trajectory.pw_offset_us={:.2}", x[0]),
        format!("controller.trajectory.pw_span_us={:.2}", x[1]),
        format!("controller.trajectory.k_ce_per_dps={:.5}", x[2]),
        format!("controller.trajectory.k_e_per_deg={:.5}", x[3]),
        format!("controller.trajectory.u_min={:.4}", x[4]),
        format!("controller.trajectory.weights=[{}]", rows.join(",")),
        format!("leg.seed={seed}"),
    ];
    let cfg = Config::load(path, &sets).ok()?;
    let mut sink = VecSink::default();
    let plan = fesd::session::SessionPlan::new(&cfg).ok()?;
    let out = fesd::session::simulate(&plan, &mut sink).ok()?;
    if out.state() != SupervisorState::Stopped {
        return None;
    }
    let leg = fesd::session::leg_plan(&cfg);
    let t0 = 3.0 * fesd::session::natural_swing(&cfg, &leg).ok()?.period_s + 2.0;
    let (mut energy, mut sq, mut n) = (0.0, 0.0, 0.0);
    for r in &sink.records {
        let t = r.t_ns as f64 * 1e-9;
        if t >= t0 && t <= cfg.session.duration_s {
            energy += r.active_moment_nm.abs() * cfg.loop_.period_s();
            sq += (r.knee_angle_deg - r.reference_deg).powi(2);
            n += 1.0;
        }
    }
    (n > 0.0).then(|| (energy, (sq / n).sqrt()))
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 4 {
        eprintln!("usage: tune_trajectory CONFIG ITERATIONS rms|R_MAX_DEG [GENES...]");
        std::process::exit(2);
    }
    let path = Path::new(&args[1]);
    let Ok(iterations) = args[2].parse::<usize>() else {
        eprintln!(
            "tune_trajectory: ITERATIONS must be a whole number, found {:?}",
            args[2]
        );
        std::process::exit(2);
    };
    let r_max: Option<f64> = if args[3] == "rms" {
        None
    } else {
        args[3].parse().ok()
    };
    let mut x: Vec<f64> = START
        .iter()
        .copied()
        .chain(std::iter::repeat_n(1.0, 25))
        .collect();
    for (slot, g) in x.iter_mut().zip(args.iter().skip(4)) {
        match g.parse() {
            Ok(v) => *slot = v,
            Err(_) => {
                eprintln!("tune_trajectory: a gene is not a number: {g:?}");
                std::process::exit(2);
            }
        }
    }
    // Minimise RMS, or energy with a steep penalty above the RMS bound.
    let score = |m: (f64, f64)| match r_max {
        None => m.1,
        Some(r) => m.0 + 50.0 * (m.1 - r).max(0.0),
    };
    let Some(mut best) = evaluate(path, &x, 1) else {
        eprintln!("tune_trajectory: the starting genes do not give a clean session");
        std::process::exit(1);
    };
    println!("start: energy {:.2} N m s, RMS {:.3} deg", best.0, best.1);
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut uniform = || (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
    let mut sigma = 0.15;
    for it in 0..iterations {
        let mut y = x.clone();
        for (k, gene) in y.iter_mut().enumerate() {
            if uniform() < 0.3 {
                let (lo, hi) = if k < 5 { (LO[k], HI[k]) } else { (0.0, 1.0) };
                // Irwin–Hall approximation of a unit normal.
                let g = (uniform() + uniform() + uniform() + uniform() - 2.0) * 1.7;
                *gene = (*gene + sigma * (hi - lo) * g).clamp(lo, hi);
            }
        }
        y[1] = y[1].min(PW_CAP_US - y[0]);
        match evaluate(path, &y, 1) {
            Some(m) if score(m) <= score(best) => {
                best = m;
                x = y;
                sigma = (sigma * 1.2).min(0.3);
                println!("it {it}: energy {:.2} N m s, RMS {:.3} deg", m.0, m.1);
            }
            _ => sigma = (sigma * 0.97).max(0.02),
        }
    }
    println!("best: energy {:.2} N m s, RMS {:.3} deg", best.0, best.1);
    println!(
        "genes: {}",
        x.iter()
            .map(|v| format!("{v:.4}"))
            .collect::<Vec<_>>()
            .join(" ")
    );
    for seed in 2..6 {
        if let Some(m) = evaluate(path, &x, seed) {
            println!(
                "leg.seed {seed}: energy {:.2} N m s, RMS {:.3} deg",
                m.0, m.1
            );
        }
    }
}
