//! The simulated leg allocates nothing after construction (models.md §1; the rt rules of the
//! common brief): plant steps of both plants and `SimLeg::advance` + `read_sensor` over
//! thousands of steps with fatigue, the reflex, Poisson voluntary pulses, sensor noise,
//! dropouts and artefacts all switched on.

#[path = "util/counting_alloc.rs"]
mod counting_alloc;

#[global_allocator]
static ALLOC: counting_alloc::Counting = counting_alloc::Counting;

use fesd::config::Config;
use fesd::model::analysis::BurstPattern;
use fesd::model::{AnyPlant, Plant, PlantInput, SimLeg, ThesisPlant};
use fesd::session::leg_plan;

fn config(plant: &str, fatigue: &str) -> Config {
    let text = format!(
        "[subject]\nid = \"alloc\"\n[leg]\nplant = \"{plant}\"\nfmax_scale = 0.45\n\
         fatigue = {fatigue}\nnoise_deg = 0.2\n\
         spasticity = {{ voluntary = {{ enabled = true, pulse_rate_per_min = 60.0 }} }}\n\
         [leg.sensor]\ndropout_prob = 0.01\nartefact_deg = 2.0\n"
    );
    Config::from_text(&text, "alloc.toml", std::path::Path::new("."), &[]).expect("valid")
}

const BURSTS: BurstPattern = BurstPattern {
    pw_us: 350.0,
    frequency_hz: 20.0,
    current_ma: 40.0,
    period_s: 1.0,
    duty: 0.35,
};

/// What the run visited, to show the features were really exercised.
#[derive(Default)]
struct Seen {
    reflex: bool,
    pulse: bool,
    fatigued: bool,
}

fn note(seen: &mut Seen, p: &impl Plant) {
    let o = p.output();
    seen.reflex |= o.spastic_moment_nm < -0.1;
    seen.pulse |= o.disturbance_nm < -1.0;
    seen.fatigued |= o.fitness < 0.95;
}

#[test]
fn the_counter_sees_an_allocation() {
    let (n, v) = counting_alloc::allocations_during(|| vec![0u8; 64]);
    assert!(n > 0 && v.len() == 64);
}

#[test]
fn plant_steps_allocate_nothing_with_every_disturbance_on() {
    for (plant, fatigue) in [
        ("riener", "true"),
        ("thesis", "true"),
        ("riener", "{ model = \"exponential\" }"),
    ] {
        let cfg = config(plant, fatigue);
        let mut p = AnyPlant::new(&leg_plan(&cfg)).expect("plant");
        let mut seen = Seen::default();
        let (n, ()) = counting_alloc::allocations_during(|| {
            for k in 0..60_000u32 {
                let t = f64::from(k) * 0.001;
                p.step(&BURSTS.input_at(t), 0.001);
                note(&mut seen, &p);
            }
            p.reset(0.2, 0.0);
            for _ in 0..100 {
                p.step(&PlantInput::default(), 0.001);
            }
        });
        assert_eq!(
            n, 0,
            "{plant} / {fatigue}: {n} allocations in 60 s of steps"
        );
        assert!(
            seen.reflex && seen.pulse && seen.fatigued,
            "{plant}: features exercised"
        );
    }
}

#[test]
fn sim_leg_ticks_allocate_nothing_at_100_hz_and_1_khz() {
    for (plant, rate_hz) in [
        ("riener", 100u32),
        ("riener", 1000),
        ("thesis", 100),
        ("thesis", 1000),
    ] {
        let cfg = config(plant, "true");
        let mut leg = SimLeg::new(&leg_plan(&cfg)).expect("leg");
        let dt = 1.0 / f64::from(rate_hz);
        let ticks = 30 * rate_hz;
        let mut lost = 0u32;
        let mut sum = 0u64;
        let (n, ()) = counting_alloc::allocations_during(|| {
            for k in 0..ticks {
                let u = BURSTS.input_at(f64::from(k) * dt);
                leg.advance(dt, &u);
                let r = leg.read_sensor(u.pw_us > 0.0);
                lost += u32::from(r.lost);
                sum += u64::from(r.counts);
                let _ = leg.truth();
            }
        });
        assert_eq!(n, 0, "{plant} at {rate_hz} Hz: {n} allocations");
        assert!(lost > 0 && sum > 0, "dropouts and readings happened");
    }
}

#[test]
fn swapping_thesis_genes_and_resetting_allocates_nothing() {
    let cfg = config("thesis", "true");
    let mut p = ThesisPlant::new(&leg_plan(&cfg)).expect("plant");
    let base = *p.model();
    let (n, ()) = counting_alloc::allocations_during(|| {
        for i in 0..50u32 {
            let mut m = base;
            m.active.delay_s = 0.01 + 0.001 * f64::from(i);
            m.passive.table[2][2] += 0.001;
            p.set_model(m);
            p.reset(0.1, 0.0);
            for _ in 0..200 {
                p.step(&BURSTS.input_at(0.0), 0.001);
            }
        }
    });
    assert_eq!(n, 0, "{n} allocations");
}
