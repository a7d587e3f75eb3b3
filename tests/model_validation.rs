//! Validation of the simulated leg (models.md §11): an independent reference integration of the
//! `riener` plant against the production plant, and the derived figures of §11.2 pinned as
//! golden values.
//!
//! The reference below is its own transcription of models.md §2.1–2.4 and §9.1, §9.3, §9.4
//! (it calls nothing of `fesd::model` but the configuration loader), integrated by classical
//! RK4 at h = 10 µs with the delayed input read from the input schedule at t − τ_d and the
//! delayed reflex velocity from its own 10 µs history. The production side is `SimLeg` ticked at
//! 100 Hz (RK4 at 1 ms, input-delay queue). Tolerances: equilibrium 1e-6 rad, trajectories
//! 0.05° max.
//!
//! Run with the table printed (docs/model-validation.md):
//! `cargo test --release --test model_validation -- --nocapture --test-threads=1`

use std::f64::consts::PI;
use std::fmt::Write as _;

use fesd::config::Config;
use fesd::model::analysis::{
    BurstPattern, DropFigures, PendulumTest, simulate_pendulum_test, steady_angle_deg,
};
use fesd::model::{Disturbance, Plant, PlantInput, Pulse, SimLeg};
use fesd::session::leg_plan;

// ---------------------------------------------------------------------------------------------
// The independent reference (models.md §2, §9), transcribed from the spec text.
// ---------------------------------------------------------------------------------------------

const G: f64 = 9.81;
const QH: f64 = 0.45 * PI;

/// (F_max, l_opt, eps, v_max, T_Ca, l(q) = c0 + c1·q + c2·q_H, r(q) = ra·q·e^(−2q²) + rb).
struct M {
    fmax: f64,
    lopt: f64,
    eps: f64,
    vmax: f64,
    tca: f64,
    c0: f64,
    c1: f64,
    c2: f64,
    ra: f64,
    rb: f64,
}
const MRF: M = M {
    fmax: 1000.0,
    lopt: 0.086,
    eps: 0.40,
    vmax: 0.51,
    tca: 0.03,
    c0: 0.11,
    c1: 0.036,
    c2: -0.045,
    ra: -0.058,
    rb: -0.0284,
};
const MVA: M = M {
    fmax: 5200.0,
    lopt: 0.086,
    eps: 0.45,
    vmax: 0.48,
    tca: 0.04,
    c0: 0.04,
    c1: 0.034,
    c2: 0.0,
    ra: -0.070,
    rb: -0.025,
};

#[derive(Clone, Copy)]
struct RefParams {
    fmax_scale: f64,
    tau_d: f64,
    fatigue: bool,
    reflex: bool,
    /// Voluntary pulses [t0, moment, duration], edges 50 ms.
    pulses: &'static [[f64; 3]],
}

fn ref_ar(d: f64) -> f64 {
    // Schauer's published normalisation (k = 1/µs): c1 = 1/(π(d_sat − d_thr)), c2 = 1/2.
    let (thr, sat) = (100.0, 500.0);
    let n = (d - thr) * (d - thr).atan() - (d - sat) * (d - sat).atan();
    (n / (PI * (sat - thr)) + 0.5).clamp(0.0, 1.0)
}

fn ref_af(f: f64) -> f64 {
    (0.1 * f).powi(2) / (1.0 + (0.1 * f).powi(2))
}

fn ref_passive(q: f64, qd: f64) -> f64 {
    -3.1 * (-5.9 * (1.92 - q)).exp() + 10.5 * (-17.0 * (q - 0.05)).exp() - 0.6 * qd
}

fn ref_gravity(q: f64) -> f64 {
    4.3 * G * 0.28 * q.cos()
}

fn ref_j() -> f64 {
    0.05 + 4.3 * 0.28 * 0.28
}

fn ref_muscle(m: &M, q: f64, qd: f64, a: f64, fit: f64, fmax_scale: f64) -> f64 {
    let l = m.c0 + m.c1 * q + m.c2 * QH;
    let fl = (-((l / m.lopt - 1.0) / m.eps).powi(2)).exp();
    let r = m.ra * q * (-2.0 * q * q).exp() + m.rb;
    let v = -r * qd;
    let fv = (0.54 * (5.69 * v / m.vmax + 0.51).atan() + 0.745).max(0.0);
    r * fmax_scale * m.fmax * a.clamp(0.0, 1.0) * fit * fl * fv
}

fn ref_pulse_moment(pulses: &[[f64; 3]], t: f64) -> f64 {
    let e: f64 = 0.05;
    pulses
        .iter()
        .map(|&[t0, m, d]| {
            let e = e.min(d / 2.0);
            let x = t - t0;
            if x <= 0.0 || x >= d {
                0.0
            } else if x < e {
                m * 0.5 * (1.0 - (PI * x / e).cos())
            } else if x > d - e {
                m * 0.5 * (1.0 + (PI * (x - (d - e)) / e).cos())
            } else {
                m
            }
        })
        .sum()
}

/// The state: q, qd, a_rf, ad_rf, a_va, ad_va, fit_rf, fit_va, m_sp.
type S = [f64; 9];

/// Reference integrator with its own delay handling.
struct Reference {
    p: RefParams,
    h: f64,
    x: S,
    k: u64,
    /// Ring of qd at every step for the reflex delay.
    qd_hist: Vec<f64>,
}

impl Reference {
    const H: f64 = 1e-5;

    fn new(p: RefParams, q0: f64) -> Self {
        let mut x = [0.0; 9];
        x[0] = q0;
        x[6] = 1.0;
        x[7] = 1.0;
        Self {
            p,
            h: Self::H,
            x,
            k: 0,
            qd_hist: vec![0.0; 10_000],
        }
    }

    fn t(&self) -> f64 {
        self.k as f64 * self.h
    }

    /// qd at time `tq` (≤ now), linear between stored steps; constant before t = 0.
    fn qd_at(&self, tq: f64, qd_now: f64, t_now: f64) -> f64 {
        if tq <= 0.0 {
            return self.qd_hist[0];
        }
        let pos = tq / self.h;
        let i = pos.floor() as u64;
        if i >= self.k {
            // Inside the current step: towards the stage value.
            let t_last = self.k as f64 * self.h;
            let v_last = self.qd_hist[(self.k % self.qd_hist.len() as u64) as usize];
            return v_last + (qd_now - v_last) * (tq - t_last) / (t_now - t_last);
        }
        let n = self.qd_hist.len() as u64;
        let v0 = self.qd_hist[(i % n) as usize];
        let v1 = self.qd_hist[((i + 1) % n) as usize];
        v0 + (v1 - v0) * (pos - i as f64)
    }

    fn deriv(&self, t: f64, x: &S, drive: f64, lambda: f64) -> S {
        let (q, qd) = (x[0], x[1]);
        let ma = ref_muscle(&MRF, q, qd, x[2], x[6].clamp(0.0, 1.0), self.p.fmax_scale)
            + ref_muscle(&MVA, q, qd, x[4], x[7].clamp(0.0, 1.0), self.p.fmax_scale);
        let mdist = ref_pulse_moment(self.p.pulses, t);
        let qdd = (ref_gravity(q) + ref_passive(q, qd) + ma + x[8] + mdist) / ref_j();
        let ca = |a: f64, ad: f64, tc: f64| (drive - a - 2.0 * tc * ad) / (tc * tc);
        // Riener fitness, default set: fit_min 0.2, T_fat 5 s, T_rec 40 s.
        let fit = |f: f64, a: f64| {
            if !self.p.fatigue {
                return 0.0;
            }
            let al = a.clamp(0.0, 1.0) * lambda;
            (0.2 - f) * al / 5.0 + (1.0 - f) * (1.0 - al) / 40.0
        };
        let msp_rate = if self.p.reflex {
            // K = 3 N·m·s/rad, v_th = 90 deg/s, τ_r = 50 ms, τ_sp = 50 ms, cap 10 N·m.
            let qd_del = self.qd_at(t - 0.05, qd, t);
            let s = (qd_del - 90f64.to_radians()).max(0.0);
            let target = -(3.0 * s).min(10.0);
            (target - x[8]) / 0.05
        } else {
            0.0
        };
        [
            qd,
            qdd,
            x[3],
            ca(x[2], x[3], MRF.tca),
            x[5],
            ca(x[4], x[5], MVA.tca),
            fit(x[6], x[2]),
            fit(x[7], x[4]),
            msp_rate,
        ]
    }

    /// One 10 µs step with `applied(t)` the undelayed input schedule.
    fn step(&mut self, applied: &dyn Fn(f64) -> PlantInput) {
        let t = self.t();
        // The input is piecewise constant on a 10 ms tick grid: the step midpoint picks the
        // right piece (changes fall on step boundaries).
        let u = applied(t + 0.5 * self.h - self.p.tau_d);
        let stim = u.pw_us > 0.0 && u.current_ma > 0.0 && u.frequency_hz > 0.0;
        let drive = if stim {
            ref_ar(u.pw_us) * ref_af(u.frequency_hz)
        } else {
            0.0
        };
        // λ(f) = 1 − β + β(f/100)², β = 0.6 (the schedules keep the frequency between bursts).
        let lambda = 1.0 - 0.6 + 0.6 * (u.frequency_hz.min(100.0) / 100.0).powi(2);
        let h = self.h;
        let add = |a: &S, b: &S, s: f64| {
            let mut o = *a;
            for i in 0..9 {
                o[i] += s * b[i];
            }
            o
        };
        let x = self.x;
        let k1 = self.deriv(t, &x, drive, lambda);
        let k2 = self.deriv(t + h / 2.0, &add(&x, &k1, h / 2.0), drive, lambda);
        let k3 = self.deriv(t + h / 2.0, &add(&x, &k2, h / 2.0), drive, lambda);
        let k4 = self.deriv(t + h, &add(&x, &k3, h), drive, lambda);
        for i in 0..9 {
            self.x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        self.k += 1;
        let n = self.qd_hist.len() as u64;
        self.qd_hist[(self.k % n) as usize] = self.x[1];
    }
}

/// The reference passive equilibrium by Newton's method on its own transcription.
fn ref_equilibrium() -> f64 {
    let f = |q: f64| ref_gravity(q) + ref_passive(q, 0.0);
    let mut q = 1.5;
    for _ in 0..50 {
        let d = (f(q + 1e-7) - f(q - 1e-7)) / 2e-7;
        q -= f(q) / d;
    }
    q
}

// ---------------------------------------------------------------------------------------------
// Harness.
// ---------------------------------------------------------------------------------------------

fn config(extra: &str) -> Config {
    Config::from_text(
        &format!("[subject]\nid = \"validation\"\n[leg]\nnoise_deg = 0.0\n{extra}"),
        "validation.toml",
        std::path::Path::new("."),
        &[],
    )
    .expect("valid configuration")
}

const TICK_S: f64 = 0.01;

/// Tick-aligned input schedule: the input applied at time t is that of the tick at or before t.
fn ticked(pattern: BurstPattern) -> impl Fn(f64) -> PlantInput {
    move |t: f64| {
        if t < 0.0 {
            return PlantInput::default();
        }
        let tick = (t / TICK_S + 1e-9).floor() * TICK_S;
        pattern.input_at(tick)
    }
}

/// Max |θ_prod − θ_ref| [deg] over every tick of `duration_s`, and the final angles.
fn compare(
    cfg: &Config,
    p: RefParams,
    q0: f64,
    duration_s: f64,
    applied: &dyn Fn(f64) -> PlantInput,
) -> (f64, f64, f64) {
    let mut leg = SimLeg::new(&leg_plan(cfg)).expect("leg");
    if !p.pulses.is_empty() {
        let pulses = p
            .pulses
            .iter()
            .map(|&[t, m, d]| Pulse {
                start_s: t,
                duration_s: d,
                edge_s: 0.05f64.min(d / 2.0),
                moment_nm: m,
            })
            .collect();
        leg.plant_mut()
            .core_mut()
            .set_disturbance(Disturbance::schedule(pulses));
    }
    assert!((leg.truth().angle_deg.to_radians() - q0).abs() < 1e-12);
    let mut r = Reference::new(p, q0);
    let steps_per_tick = (TICK_S / Reference::H).round() as u64;
    let ticks = (duration_s / TICK_S).round() as u64;
    let mut max_err: f64 = 0.0;
    for k in 0..ticks {
        let t = k as f64 * TICK_S;
        leg.advance(TICK_S, &applied(t));
        for _ in 0..steps_per_tick {
            r.step(applied);
        }
        let err = (leg.truth().angle_deg - r.x[0].to_degrees()).abs();
        max_err = max_err.max(err);
    }
    (max_err, leg.truth().angle_deg, r.x[0].to_degrees())
}

fn off() -> BurstPattern {
    BurstPattern {
        pw_us: 0.0,
        frequency_hz: 20.0,
        current_ma: 40.0,
        period_s: 1.0,
        duty: 0.0,
    }
}

/// The PW whose steady activation a_r(PW)·a_f(f) is `a` (bisection on the reference curve).
fn pw_for_activation(a: f64, f: f64) -> f64 {
    let (mut lo, mut hi) = (100.0, 500.0);
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if ref_ar(mid) * ref_af(f) < a {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// The reference burst pattern of models.md §11.2: activation 0.6, 35 % duty, 1 s, 20 Hz.
fn reference_bursts() -> BurstPattern {
    BurstPattern {
        pw_us: pw_for_activation(0.6, 20.0),
        frequency_hz: 20.0,
        current_ma: 40.0,
        period_s: 1.0,
        duty: 0.35,
    }
}

const TRAJECTORY_TOL_DEG: f64 = 0.05;

// ---------------------------------------------------------------------------------------------
// Reference versus production.
// ---------------------------------------------------------------------------------------------

#[test]
fn production_equilibrium_matches_the_reference_within_1e_6_rad() {
    let cfg = config("");
    let leg = SimLeg::new(&leg_plan(&cfg)).expect("leg");
    let q_prod = leg.plant().passive_equilibrium_rad();
    let q_ref = ref_equilibrium();
    eprintln!(
        "equilibrium: production {q_prod:.12} rad, reference {q_ref:.12} rad, difference {:.1e} rad",
        q_prod - q_ref
    );
    assert!((q_prod - q_ref).abs() < 1e-6, "{:.3e}", q_prod - q_ref);
    assert!(
        (leg.truth().angle_deg.to_radians() - q_prod).abs() < 1e-12,
        "starts at rest"
    );
}

#[test]
fn production_matches_the_reference_on_a_passive_drop() {
    let cfg = config("initial_angle_deg = 3.0\n");
    let p = RefParams {
        fmax_scale: 1.0,
        tau_d: 0.025,
        fatigue: false,
        reflex: false,
        pulses: &[],
    };
    let (err, prod, refr) = compare(&cfg, p, 3f64.to_radians(), 30.0, &ticked(off()));
    eprintln!(
        "passive drop from 3 deg, 30 s: max |error| {err:.2e} deg; final {prod:.9} / {refr:.9}"
    );
    assert!(err < TRAJECTORY_TOL_DEG, "{err}");
    // After 30 s the drop has come to rest at the equilibrium.
    assert!((prod.to_radians() - ref_equilibrium()).abs() < 1e-6);
}

#[test]
fn production_matches_the_reference_on_a_burst_train() {
    let cfg = config("fmax_scale = 0.45\n");
    let bursts = BurstPattern {
        pw_us: 250.0,
        frequency_hz: 20.0,
        current_ma: 40.0,
        period_s: 1.2,
        duty: 0.4,
    };
    let p = RefParams {
        fmax_scale: 0.45,
        tau_d: 0.025,
        fatigue: false,
        reflex: false,
        pulses: &[],
    };
    let q0 = ref_equilibrium();
    let (err, _, _) = compare(&cfg, p, q0, 15.0, &ticked(bursts));
    eprintln!("burst train 250 us, 40 % of 1.2 s, 15 s: max |error| {err:.2e} deg");
    assert!(err < TRAJECTORY_TOL_DEG, "{err}");
}

#[test]
fn the_comparison_detects_an_activation_delay_off_by_5_ms() {
    // The check above can fail: a reference with τ_d = 20 ms instead of 25 ms is far outside
    // the tolerance on the same burst train.
    let cfg = config("fmax_scale = 0.45\n");
    let bursts = BurstPattern {
        pw_us: 250.0,
        frequency_hz: 20.0,
        current_ma: 40.0,
        period_s: 1.2,
        duty: 0.4,
    };
    let p = RefParams {
        fmax_scale: 0.45,
        tau_d: 0.020,
        fatigue: false,
        reflex: false,
        pulses: &[],
    };
    let (err, _, _) = compare(&cfg, p, ref_equilibrium(), 3.0, &ticked(bursts));
    eprintln!("reference with a 20 ms delay: max |error| {err:.2} deg");
    assert!(err > 10.0 * TRAJECTORY_TOL_DEG, "{err}");
}

const PULSES: [[f64; 3]; 3] = [[12.3, -8.0, 0.4], [31.72, -6.0, 0.3], [47.05, -10.0, 0.5]];

#[test]
fn production_matches_the_reference_over_60_s_with_fatigue_spasticity_and_pulses() {
    for reflex in [true, false] {
        let spasticity = if reflex { "true" } else { "false" };
        let cfg = config(&format!(
            "fmax_scale = 0.45\nfatigue = true\nspasticity = {spasticity}\n"
        ));
        let p = RefParams {
            fmax_scale: 0.45,
            tau_d: 0.025,
            fatigue: true,
            reflex,
            pulses: &PULSES,
        };
        let q0 = ref_equilibrium();
        let (err, _, _) = compare(&cfg, p, q0, 60.0, &ticked(reference_bursts()));
        eprintln!(
            "60 s reference bursts, fatigue, 3 voluntary pulses, reflex {spasticity}: max |error| {err:.2e} deg"
        );
        assert!(err < TRAJECTORY_TOL_DEG, "{err}");
    }
}

// ---------------------------------------------------------------------------------------------
// Derived figures (models.md §11.2), pinned.
// ---------------------------------------------------------------------------------------------

fn close(what: &str, got: f64, golden: f64, tol: f64) {
    assert!(
        (got - golden).abs() <= tol,
        "{what}: got {got:.6}, golden {golden:.6} (tolerance {tol}); re-derive the figures in \
         docs/model-validation.md if a model equation or default changed on purpose"
    );
}

fn drop_table(out: &mut String, f: &DropFigures) {
    let _ = writeln!(out, "  rest angle            {:.4} deg", f.rest_deg);
    for (i, (fl, ex)) in f
        .flexion_peaks
        .iter()
        .zip(f.extension_peaks.iter())
        .take(4)
        .enumerate()
    {
        let _ = writeln!(
            out,
            "  cycle {}: flexion peak {:.2} deg at {:.3} s, extension peak {:.2} deg at {:.3} s",
            i + 1,
            fl.angle_deg,
            fl.t_s,
            ex.angle_deg,
            ex.t_s
        );
    }
    let _ = writeln!(
        out,
        "  damped period         {:.4} s (mean of {} cycles)",
        f.period_s.unwrap_or(f64::NAN),
        f.periods_used
    );
    let _ = writeln!(out, "  oscillations > 1 deg  {}", f.oscillations);
    let _ = writeln!(
        out,
        "  settling time (1 deg) {:.3} s",
        f.settling_time_s.unwrap_or(f64::NAN)
    );
    let _ = writeln!(
        out,
        "  relaxation index R2   {:.3} (R2n {:.3})",
        f.relaxation_index.unwrap_or(f64::NAN),
        f.relaxation_index_normalised().unwrap_or(f64::NAN)
    );
}

/// Fitness (RF, VA) at `at_s` under `pattern` at 100 Hz ticks from rest.
fn fitness_at(cfg: &Config, pattern: BurstPattern, at_s: &[f64]) -> Vec<[f64; 2]> {
    let mut leg = SimLeg::new(&leg_plan(cfg)).expect("leg");
    let mut out = Vec::new();
    let mut k = 0u64;
    for &t_end in at_s {
        while (k as f64) * TICK_S < t_end - 1e-9 {
            leg.advance(TICK_S, &pattern.input_at(k as f64 * TICK_S));
            k += 1;
        }
        out.push(leg.plant().output().muscle_fitness);
    }
    out
}

const PW_MAP_US: [f64; 9] = [
    100.0, 150.0, 200.0, 250.0, 300.0, 350.0, 400.0, 450.0, 500.0,
];

fn pw_map(cfg: &Config) -> Vec<(f64, f64)> {
    PW_MAP_US
        .iter()
        .map(|&pw| {
            let u = PlantInput {
                pw_us: pw,
                frequency_hz: 20.0,
                current_ma: 40.0,
            };
            steady_angle_deg(&leg_plan(cfg), &u, 10.0).expect("plant")
        })
        .collect()
}

#[test]
fn riener_figures_are_pinned() {
    let mut out = String::from("\n== riener plant (defaults; figures of models.md §11.2) ==\n");
    let cfg = config("");
    let drop = simulate_pendulum_test(&leg_plan(&cfg), &PendulumTest::default()).expect("drop");
    let f = &drop.figures;
    let _ = writeln!(
        out,
        "passive equilibrium     {:.6} deg ({:.9} rad)",
        drop.equilibrium_deg,
        drop.equilibrium_deg.to_radians()
    );
    let _ = writeln!(out, "drop from 3 deg, released at rest (30 s at 1 kHz):");
    drop_table(&mut out, f);
    let spastic = simulate_pendulum_test(
        &leg_plan(&config("fmax_scale = 0.45\nspasticity = true\n")),
        &PendulumTest::default(),
    )
    .expect("drop");
    let _ = writeln!(
        out,
        "the same drop with the default reflex (spasticity = true):"
    );
    drop_table(&mut out, &spastic.figures);

    let map_1 = pw_map(&cfg);
    let map_045 = pw_map(&config("fmax_scale = 0.45\n"));
    let _ = writeln!(
        out,
        "static PW -> steady angle, 20 Hz, 10 s from rest [deg]:"
    );
    let _ = writeln!(out, "  PW [us]   fmax 1.0   fmax 0.45");
    for (i, pw) in PW_MAP_US.iter().enumerate() {
        let _ = writeln!(
            out,
            "  {pw:6.0}   {:8.2}   {:8.2}   (final speeds {:.1e}, {:.1e} deg/s)",
            map_1[i].0, map_045[i].0, map_1[i].1, map_045[i].1
        );
    }

    let pattern = reference_bursts();
    let fit = fitness_at(&config("fatigue = true\n"), pattern, &[30.0, 60.0, 120.0]);
    let _ = writeln!(
        out,
        "fitness, default fatigue set, bursts of PW {:.2} us (activation 0.6), 35 % of 1 s, 20 Hz:",
        pattern.pw_us
    );
    for (t, v) in [30.0, 60.0, 120.0].iter().zip(&fit) {
        let _ = writeln!(out, "  t = {t:5.0} s   RF {:.4}   VA {:.4}", v[0], v[1]);
    }
    eprint!("{out}");

    // Golden values (measured with this code; see docs/model-validation.md).
    close("equilibrium [deg]", drop.equilibrium_deg, 88.378382, 1e-5);
    close("rest [deg]", f.rest_deg, drop.equilibrium_deg, 1e-6);
    let fl = &f.flexion_peaks;
    let ex = &f.extension_peaks;
    close("1st flexion peak [deg]", fl[0].angle_deg, 126.6222, 1e-3);
    close("1st flexion peak [s]", fl[0].t_s, 0.5001, 1e-3);
    close("1st extension peak [deg]", ex[0].angle_deg, 52.0813, 1e-3);
    close("1st extension peak [s]", ex[0].t_s, 0.9589, 1e-3);
    close("2nd flexion peak [deg]", fl[1].angle_deg, 109.0794, 1e-3);
    close("2nd flexion peak [s]", fl[1].t_s, 1.4901, 1e-3);
    close(
        "damped period [s]",
        f.period_s.expect("period"),
        1.0296,
        1e-3,
    );
    assert_eq!(f.oscillations, 5);
    close(
        "settling [s]",
        f.settling_time_s.expect("settles"),
        5.298,
        2e-3,
    );
    close("R2", f.relaxation_index.expect("R2"), 1.4479, 1e-3);
    let sf = &spastic.figures;
    assert_eq!(sf.oscillations, 3);
    close("spastic R2", sf.relaxation_index.expect("R2"), 1.0735, 1e-3);
    close(
        "spastic 1st flexion peak [deg]",
        sf.flexion_peaks[0].angle_deg,
        94.6558,
        1e-3,
    );
    // Literature plausibility (§11.4): period within 0.8–1.4 s, at least 3 oscillations.
    assert!((0.8..1.4).contains(&f.period_s.unwrap_or(0.0)) && f.oscillations >= 3);

    let golden_1 = [87.97, 17.04, 7.92, 5.01, 3.45, 2.41, 1.65, 1.04, 0.54];
    let golden_045 = [88.19, 40.52, 19.12, 12.21, 8.89, 6.96, 5.67, 4.73, 3.99];
    for i in 0..PW_MAP_US.len() {
        close("map fmax 1.0 [deg]", map_1[i].0, golden_1[i], 0.01);
        close("map fmax 0.45 [deg]", map_045[i].0, golden_045[i], 0.01);
        assert!(
            map_1[i].1.abs() < 0.01 && map_045[i].1.abs() < 0.01,
            "steady"
        );
    }
    close("activation-0.6 PW [us]", pattern.pw_us, 400.0, 1e-4);
    let golden_fit = [[0.7543, 0.7542], [0.6816, 0.6815], [0.6537, 0.6536]];
    for (got, want) in fit.iter().zip(golden_fit) {
        close("fitness RF", got[0], want[0], 2e-4);
        close("fitness VA", got[1], want[1], 2e-4);
    }
}

#[test]
fn thesis_figures_are_pinned() {
    let mut out = String::from(
        "\n== thesis plant (prior for 1.75 m / 75 kg, collocated rule bases; models.md §3) ==\n",
    );
    let cfg = config("plant = \"thesis\"\n");
    let drop = simulate_pendulum_test(&leg_plan(&cfg), &PendulumTest::default()).expect("drop");
    let f = &drop.figures;
    let _ = writeln!(
        out,
        "passive equilibrium     {:.6} deg",
        drop.equilibrium_deg
    );
    let _ = writeln!(out, "drop from 3 deg, released at rest (30 s at 1 kHz):");
    drop_table(&mut out, f);
    let map_1 = pw_map(&cfg);
    let map_045 = pw_map(&config("plant = \"thesis\"\nfmax_scale = 0.45\n"));
    let _ = writeln!(
        out,
        "static PW -> angle after 10 s, 20 Hz, from rest [deg]:"
    );
    let _ = writeln!(out, "  PW [us]   fmax 1.0   fmax 0.45");
    for (i, pw) in PW_MAP_US.iter().enumerate() {
        let _ = writeln!(
            out,
            "  {pw:6.0}   {:8.2}   {:8.2}   (final speeds {:.1e}, {:.1e} deg/s)",
            map_1[i].0, map_045[i].0, map_1[i].1, map_045[i].1
        );
    }
    // Activation 0.6 of the thesis model: u_n = 0.6 at PW = 100 + 0.6·400 us.
    let pattern = BurstPattern {
        pw_us: 340.0,
        ..reference_bursts()
    };
    let fit = fitness_at(
        &config("plant = \"thesis\"\nfatigue = true\n"),
        pattern,
        &[30.0, 60.0, 120.0],
    );
    let _ = writeln!(
        out,
        "fitness, default fatigue set, bursts of PW 340 us (activation 0.6), 35 % of 1 s, 20 Hz:"
    );
    for (t, v) in [30.0, 60.0, 120.0].iter().zip(&fit) {
        let _ = writeln!(out, "  t = {t:5.0} s   fit {:.4}", v[0]);
    }
    eprint!("{out}");

    close("equilibrium [deg]", drop.equilibrium_deg, 88.320208, 1e-5);
    close("rest [deg]", f.rest_deg, drop.equilibrium_deg, 1e-6);
    let fl = &f.flexion_peaks;
    let ex = &f.extension_peaks;
    close("1st flexion peak [deg]", fl[0].angle_deg, 127.3224, 1e-3);
    close("1st flexion peak [s]", fl[0].t_s, 0.5114, 1e-3);
    close("1st extension peak [deg]", ex[0].angle_deg, 46.3456, 1e-3);
    close("1st extension peak [s]", ex[0].t_s, 1.0000, 1e-3);
    close(
        "damped period [s]",
        f.period_s.expect("period"),
        1.0866,
        1e-3,
    );
    assert_eq!(f.oscillations, 6);
    close(
        "settling [s]",
        f.settling_time_s.expect("settles"),
        6.058,
        2e-3,
    );
    close("R2", f.relaxation_index.expect("R2"), 1.4571, 1e-3);
    // The thesis active model has no force-velocity term, so under stimulation it is far less
    // damped than the riener plant: after 10 s some maps are still settling (within 0.1 deg).
    let golden_1 = [
        88.32, 28.06, 12.16, -10.03, -10.36, -10.69, -11.03, -11.36, -11.69,
    ];
    let golden_045 = [
        88.32, 45.92, 30.50, 20.95, 14.45, 9.82, 6.38, -10.08, -10.23,
    ];
    for i in 0..PW_MAP_US.len() {
        close("map fmax 1.0 [deg]", map_1[i].0, golden_1[i], 0.1);
        close("map fmax 0.45 [deg]", map_045[i].0, golden_045[i], 0.1);
    }
    for (got, want) in fit.iter().zip([0.7542, 0.6815, 0.6536]) {
        close("fitness", got[0], want, 2e-4);
    }
}

#[test]
fn the_demo_release_from_10_deg_swings_visibly_inside_the_plausible_range() {
    for plant in ["riener", "thesis"] {
        let mut cfg = Config::demo().expect("demo config");
        cfg.leg.plant = match plant {
            "riener" => fesd::config::PlantKind::Riener,
            _ => fesd::config::PlantKind::Thesis,
        };
        let mut leg = SimLeg::new(&leg_plan(&cfg)).expect("leg");
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        let (mut v_lo, mut v_hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for _ in 0..2000 {
            leg.advance(TICK_S, &PlantInput::default());
            let a = leg.truth().angle_deg;
            lo = lo.min(a);
            hi = hi.max(a);
            let r = leg.read_sensor(false);
            if !r.lost {
                v_lo = v_lo.min(r.volts);
                v_hi = v_hi.max(r.volts);
            }
        }
        eprintln!(
            "demo release ({plant}): angle {lo:.1}..{hi:.1} deg, sensor {v_lo:.3}..{v_hi:.3} V"
        );
        assert!(hi - lo > 60.0, "{plant}: a visible swing");
        assert!(
            lo >= -10.0 && hi <= 130.0,
            "{plant}: inside the plausible range"
        );
        assert!(
            v_lo > 0.05 && v_hi < 3.95,
            "{plant}: never at a sensor rail"
        );
    }
}
