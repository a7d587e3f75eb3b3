//! The simulated leg is deterministic (models.md §1, §10): the same configuration, seed and
//! inputs give bit-identical states and readings; `reset` replays a run bit for bit; another
//! seed gives other noise and other voluntary pulses but the same noiseless plant.

use fesd::config::Config;
use fesd::model::analysis::BurstPattern;
use fesd::model::{AnyPlant, Plant, PlantInput, SimLeg};
use fesd::session::leg_plan;
use proptest::prelude::*;

fn config(plant: &str, seed: u64) -> Config {
    let text = format!(
        "[subject]\nid = \"det\"\n[leg]\nplant = \"{plant}\"\nfmax_scale = 0.45\nseed = {seed}\n\
         fatigue = true\nnoise_deg = 0.3\n\
         spasticity = {{ voluntary = {{ enabled = true, pulse_rate_per_min = 30.0 }} }}\n\
         [leg.sensor]\ndropout_prob = 0.02\nartefact_deg = 1.5\n"
    );
    Config::from_text(&text, "det.toml", std::path::Path::new("."), &[]).expect("valid")
}

/// Every tick's state and reading as bits.
fn run(cfg: &Config, pattern: BurstPattern, rate_hz: u32, seconds: u32) -> Vec<[u64; 8]> {
    let mut leg = SimLeg::new(&leg_plan(cfg)).expect("leg");
    let dt = 1.0 / f64::from(rate_hz);
    (0..seconds * rate_hz)
        .map(|k| {
            let u = pattern.input_at(f64::from(k) * dt);
            leg.advance(dt, &u);
            let r = leg.read_sensor(u.pw_us > 0.0);
            let t = leg.truth();
            [
                t.angle_deg.to_bits(),
                t.velocity_dps.to_bits(),
                t.active_moment_nm.to_bits(),
                t.spastic_moment_nm.to_bits(),
                t.disturbance_nm.to_bits(),
                t.fitness.to_bits(),
                u64::from(r.counts),
                u64::from(r.lost),
            ]
        })
        .collect()
}

const BURSTS: BurstPattern = BurstPattern {
    pw_us: 320.0,
    frequency_hz: 20.0,
    current_ma: 40.0,
    period_s: 1.1,
    duty: 0.35,
};

#[test]
fn repeat_runs_are_bit_identical_for_both_plants() {
    for plant in ["riener", "thesis"] {
        let cfg = config(plant, 7);
        let a = run(&cfg, BURSTS, 100, 60);
        let b = run(&cfg, BURSTS, 100, 60);
        assert!(a == b, "{plant}: runs differ");
        assert!(
            a.iter().any(|s| f64::from_bits(s[4]) < -1.0),
            "pulses happened"
        );
    }
}

#[test]
fn reset_replays_the_plant_bit_for_bit() {
    let cfg = config("riener", 3);
    let mut p = AnyPlant::new(&leg_plan(&cfg)).expect("plant");
    let q0 = p.output().q_rad;
    let trace = |p: &mut AnyPlant| -> Vec<u64> {
        (0..20_000u32)
            .map(|k| {
                p.step(&BURSTS.input_at(f64::from(k) * 0.001), 0.001);
                p.output().q_rad.to_bits() ^ p.output().disturbance_nm.to_bits()
            })
            .collect()
    };
    let first = trace(&mut p);
    p.reset(q0, 0.0);
    assert!(trace(&mut p) == first);
}

#[test]
fn the_seed_changes_noise_and_pulses_but_not_the_noiseless_plant() {
    let a = run(&config("riener", 1), BURSTS, 100, 30);
    let b = run(&config("riener", 2), BURSTS, 100, 30);
    assert!(
        a.iter().zip(&b).any(|(x, y)| x[6] != y[6]),
        "readings differ"
    );
    assert!(a.iter().zip(&b).any(|(x, y)| x[4] != y[4]), "pulses differ");
    // Without random features the seed is irrelevant.
    let quiet = |seed: u64| {
        let text = format!("[subject]\nid = \"q\"\n[leg]\nseed = {seed}\nnoise_deg = 0.0\n");
        Config::from_text(&text, "q.toml", std::path::Path::new("."), &[]).expect("valid")
    };
    assert!(run(&quiet(1), BURSTS, 100, 10) == run(&quiet(99), BURSTS, 100, 10));
}

#[test]
fn changing_the_sensor_noise_does_not_move_the_voluntary_pulses() {
    let noisy = config("riener", 5);
    let mut calm = noisy.clone();
    calm.leg.noise_deg = 0.0;
    calm.leg.sensor.dropout_prob = 0.0;
    let a = run(&noisy, BURSTS, 100, 30);
    let b = run(&calm, BURSTS, 100, 30);
    assert!(
        a.iter().zip(&b).all(|(x, y)| x[..6] == y[..6]),
        "same plant trajectory"
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(12))]

    #[test]
    fn any_input_sequence_repeats_bit_for_bit(
        pws in prop::collection::vec(0.0f64..600.0, 50),
        rate in prop::sample::select(vec![50u32, 100, 250, 1000]),
        plant in prop::sample::select(vec!["riener", "thesis"]),
    ) {
        let cfg = config(plant, 11);
        let go = || {
            let mut leg = SimLeg::new(&leg_plan(&cfg)).expect("leg");
            let dt = 1.0 / f64::from(rate);
            let mut out = Vec::new();
            for (i, &pw) in pws.iter().cycle().take(500).enumerate() {
                let u = PlantInput { pw_us: pw, frequency_hz: 20.0 + (i % 7) as f64, current_ma: 40.0 };
                leg.advance(dt, &u);
                out.push((leg.truth().angle_deg.to_bits(), leg.read_sensor(true).counts));
            }
            out
        };
        prop_assert!(go() == go());
    }
}
