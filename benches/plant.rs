//! Cost of the simulated leg (run: `cargo bench --bench plant`).
//!
//! Measures one plant step (RK4 at 1 ms, input-delay queue) of the `riener` and `thesis`
//! plants with fatigue and spasticity off and on (on = default fatigue set, default reflex and
//! Poisson voluntary pulses at 60/min), and one `SimLeg` tick (advance + sensor read) at 100 Hz
//! (ten substeps) and 1 kHz (one). Inputs follow a burst pattern so input changes and split
//! steps are included. Each case runs 31 batches; the report gives the median cost and the
//! interquartile range over batches, in ns. The machine is shared: compare medians and ratios,
//! never single numbers, and never assert on them.

use std::hint::black_box;
use std::time::Instant;

use fesd::config::Config;
use fesd::model::analysis::BurstPattern;
use fesd::model::{AnyPlant, Plant, SimLeg};

const BATCHES: usize = 31;
const BURSTS: BurstPattern = BurstPattern {
    pw_us: 350.0,
    frequency_hz: 20.0,
    current_ma: 40.0,
    period_s: 1.0,
    duty: 0.35,
};

fn config(plant: &str, disturbances: bool) -> Config {
    let extra = if disturbances {
        "fatigue = true\nspasticity = { voluntary = { enabled = true, pulse_rate_per_min = 60.0 } }\n"
    } else {
        "fatigue = false\nspasticity = false\n"
    };
    let text = format!(
        "[subject]\nid = \"bench\"\n[leg]\nplant = \"{plant}\"\nfmax_scale = 0.45\n{extra}"
    );
    Config::from_text(&text, "bench.toml", std::path::Path::new("."), &[]).expect("valid")
}

/// Median and interquartile range of per-item costs [ns] over the batches.
fn stats(mut per_item_ns: Vec<f64>) -> (f64, f64, f64) {
    per_item_ns.sort_by(f64::total_cmp);
    let q = |p: f64| per_item_ns[((per_item_ns.len() - 1) as f64 * p).round() as usize];
    (q(0.5), q(0.25), q(0.75))
}

fn report(name: &str, per_item_ns: Vec<f64>) -> f64 {
    let (med, q1, q3) = stats(per_item_ns);
    println!("{name:<44} median {med:>9.1} ns   (IQR {q1:.1}–{q3:.1})");
    med
}

fn bench_step(plant: &str, disturbances: bool) -> f64 {
    let cfg = config(plant, disturbances);
    let mut p = AnyPlant::new(&fesd::session::leg_plan(&cfg)).expect("plant");
    let steps = 20_000u32;
    let mut t_step = 0u64;
    let mut samples = Vec::with_capacity(BATCHES);
    for _ in 0..BATCHES {
        let start = Instant::now();
        for _ in 0..steps {
            let u = BURSTS.input_at(t_step as f64 * 1e-3);
            p.step(black_box(&u), 0.001);
            t_step += 1;
        }
        black_box(p.output());
        samples.push(start.elapsed().as_nanos() as f64 / f64::from(steps));
    }
    let label = format!(
        "{plant} step, fatigue+spasticity {}",
        if disturbances { "on" } else { "off" }
    );
    report(&label, samples)
}

fn bench_tick(plant: &str, rate_hz: u32) -> f64 {
    let mut cfg = config(plant, true);
    cfg.leg.noise_deg = 0.2;
    let mut leg = SimLeg::new(&fesd::session::leg_plan(&cfg)).expect("leg");
    let dt = 1.0 / f64::from(rate_hz);
    let ticks = 20 * rate_hz;
    let mut k = 0u64;
    let mut samples = Vec::with_capacity(BATCHES);
    for _ in 0..BATCHES {
        let start = Instant::now();
        for _ in 0..ticks {
            let u = BURSTS.input_at(k as f64 * dt);
            leg.advance(dt, black_box(&u));
            black_box(leg.read_sensor(u.pw_us > 0.0));
            k += 1;
        }
        samples.push(start.elapsed().as_nanos() as f64 / f64::from(ticks));
    }
    report(
        &format!("SimLeg tick ({plant}, all on) at {rate_hz} Hz"),
        samples,
    )
}

fn main() {
    // `cargo test` runs benches with --bench absent; keep that quick.
    if !std::env::args().any(|a| a == "--bench") {
        println!("plant bench: run with `cargo bench --bench plant`");
        return;
    }
    println!("fesd simulated leg, {BATCHES} batches per case");
    let r0 = bench_step("riener", false);
    let r1 = bench_step("riener", true);
    let t0 = bench_step("thesis", false);
    let t1 = bench_step("thesis", true);
    let l100 = bench_tick("riener", 100);
    let l1k = bench_tick("riener", 1000);
    bench_tick("thesis", 100);
    bench_tick("thesis", 1000);
    println!(
        "ratios: riener on/off {:.2}, thesis on/off {:.2}, thesis/riener (off) {:.2}",
        r1 / r0,
        t1 / t0,
        t0 / r0
    );
    println!(
        "SimLeg riener at 100 Hz: {:.1} us per tick = {:.3} % of the 10 ms period; at 1 kHz {:.2} % of 1 ms",
        l100 / 1e3,
        l100 / 1e7 * 100.0,
        l1k / 1e6 * 100.0
    );
}
