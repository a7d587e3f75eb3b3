//! The thesis-style knee plant (models.md §3): Kane segment dynamics
//! `J·q̈ = G·cos q + G_a·sin q + M_p(θ, θ̇) + M_a + M_sp + M_dist`, a fuzzy passive
//! viscoelastic model (5 × 5 grid, §3.3) and a fuzzy active model with input delay, linear
//! recruitment, first-order activation and a 3 × 3 grid over (a, θ) (§3.4), with the fatigue,
//! spasticity and disturbances of §9.
//!
//! Before identification the prior comes from anthropometry (§3.2) and both rule bases are set
//! by collocation of the `riener` moments at the MF centres, so the plant stands in for the
//! `riener` plant out of the box; identified values in `[leg.thesis]` override each piece.
//! θ_rest defaults to the passive equilibrium of the `riener` elastic law under this plant's
//! own gravity terms, so the collocated table keeps that rest angle an exact equilibrium.
//!
//! The FIS clamps θ to its universe [−10°, 140°] and is flat beyond its outermost centres, so
//! nothing in it resists hyperextension or deep flexion: a strong contraction would turn the
//! shank through full extension without bound. Beyond the universe the plant therefore adds
//! a linear spring-damper end stop `[reconstructed]` whose damping fades in over the first
//! degree, so the moment stays continuous at the edge. Inside the universe the FIS alone acts.
//!
//! State: q, q̇, a, fit, M_sp, t_stim. The FIS inputs are in degrees and deg/s (converted from
//! q, q̇ at evaluation). No allocation after `new`; [`ThesisPlant::set_model`] swaps parameters
//! in place (identification).

use super::anthropometry::SegmentEstimate;
use super::core::{Core, Dynamics, Env, Q, QD};
use super::delay::DelayedInput;
use super::fatigue::Fatigue;
use super::grid_fis::{GridFis, Partition};
use super::riener::{PassiveLaw, RF, VA, frequency_factor};
use super::{Plant, PlantBuildError, PlantInput, PlantOutput, bisect_equilibrium};
use crate::config::PlantKind;
use crate::config::leg::{
    PASSIVE_ANGLE_CENTRES_DEG, PASSIVE_ANGLE_UNIVERSE_DEG, PASSIVE_VELOCITY_UNIVERSE_DPS,
    THESIS_PW_SAT_US, THESIS_PW_THR_US,
};

use super::LegPlan;

/// Default passive velocity MF centres [deg/s] (models.md §3.3).
pub const PASSIVE_VELOCITY_CENTRES_DPS: [f64; 5] = [-400.0, -150.0, 0.0, 150.0, 400.0];
/// Default passive output gain K_p [N·m] (models.md §3.3).
pub const PASSIVE_K_P_NM: f64 = 20.0;
/// Default input delay T_d [s] (models.md §3.4).
pub const ACTIVE_DELAY_S: f64 = 0.025;
/// Default activation time constant T_a [s] (models.md §3.4).
pub const ACTIVE_T_A_S: f64 = 0.08;
/// Default activation MF centres L, M, H (models.md §3.4).
pub const ACTIVE_ACTIVATION_CENTRES: [f64; 3] = [0.0, 0.5, 1.0];
/// Default angle MF centres E, I, F [deg] (models.md §3.4).
pub const ACTIVE_ANGLE_CENTRES_DEG: [f64; 3] = [5.0, 55.0, 95.0];
/// Universe of the activation input.
const ACTIVATION_UNIVERSE: [f64; 2] = [0.0, 1.0];
/// End-stop stiffness beyond the passive angle universe [N·m/rad] `[reconstructed]`: the
/// strongest default quadriceps (about 100 N·m at `fmax_scale` 1) is held within 6°.
pub const END_STOP_STIFFNESS_NM_PER_RAD: f64 = 1000.0;
/// End-stop damping [N·m·s/rad] `[reconstructed]`: 2·√(K·J) for J = 0.4 kg·m², about
/// critical for an adult shank.
pub const END_STOP_DAMPING_NMS_PER_RAD: f64 = 40.0;
/// Penetration over which the end-stop damping fades in [rad] (1°).
pub const END_STOP_RAMP_RAD: f64 = std::f64::consts::PI / 180.0;

/// The end-stop moment for a penetration `pen_rad` ≥ 0 beyond an edge, `dir` = +1 below the
/// lower edge (pushes towards flexion), −1 above the upper one [N·m].
#[inline]
fn end_stop_nm(pen_rad: f64, dir: f64, qd: f64) -> f64 {
    let fade = (pen_rad / END_STOP_RAMP_RAD).min(1.0);
    dir * END_STOP_STIFFNESS_NM_PER_RAD * pen_rad - fade * END_STOP_DAMPING_NMS_PER_RAD * qd
}

/// The fuzzy active model (models.md §3.4).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActiveModel {
    /// Input delay T_d [s].
    pub delay_s: f64,
    /// Activation time constant T_a [s].
    pub t_a_s: f64,
    /// Recruitment threshold [µs].
    pub pw_thr_us: f64,
    /// Recruitment saturation [µs].
    pub pw_sat_us: f64,
    /// Contraction FIS over (a, θ [deg]) giving the normalised extension moment y in [0, 1].
    pub fis: GridFis<3, 3>,
    /// Output gain K_a [N·m].
    pub k_a_nm: f64,
}

impl ActiveModel {
    /// u_n = clamp01((d − pw_thr)/(pw_sat − pw_thr)) for a delayed input (0 without pulses).
    #[inline]
    #[must_use]
    pub fn recruitment(&self, input: &DelayedInput) -> f64 {
        if !input.stimulating {
            return 0.0;
        }
        ((input.input.pw_us - self.pw_thr_us) / (self.pw_sat_us - self.pw_thr_us)).clamp(0.0, 1.0)
    }

    /// M_a = −K_a·fit·y(a, θ) [N·m], ≤ 0.
    #[inline]
    #[must_use]
    pub fn moment_nm(&self, a: f64, q_rad: f64, fit: f64) -> f64 {
        -self.k_a_nm * fit * self.fis.eval(a.clamp(0.0, 1.0), q_rad.to_degrees()).value
    }
}

/// Everything the thesis equations need.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThesisModel {
    /// Inertia about the knee J [kg·m²].
    pub j_kgm2: f64,
    /// Gravity moment at full extension G [N·m].
    pub g_nm: f64,
    /// Anterior gravity term G_a [N·m].
    pub g_a_nm: f64,
    /// Rest angle θ_rest [deg].
    pub rest_deg: f64,
    /// Passive FIS over (θ [deg], θ̇ [deg/s]), output normalised.
    pub passive: GridFis<5, 5>,
    /// Passive gain K_p [N·m].
    pub k_p_nm: f64,
    /// Active model.
    pub active: ActiveModel,
}

/// Consequents y_ij = (M_ela(c_i) + M_vis(v_j)) / K_p of the `riener` passive law at the MF
/// centres (models.md §3.3), so that bilinear interpolation passes through it at the grid.
#[must_use]
pub fn passive_collocation(
    angle_centres_deg: &[f64; 5],
    velocity_centres_dps: &[f64; 5],
    k_p_nm: f64,
) -> [[f64; 5]; 5] {
    let law = PassiveLaw::default();
    let mut t = [[0.0; 5]; 5];
    for (i, row) in t.iter_mut().enumerate() {
        for (j, y) in row.iter_mut().enumerate() {
            let m = law.elastic_nm(angle_centres_deg[i].to_radians())
                + law.viscous_nm(velocity_centres_dps[j].to_radians());
            *y = m / k_p_nm;
        }
    }
    t
}

/// The static `riener` quadriceps moment at q̇ = 0 and fitness 1 for riener activation
/// `a·a_f(f)` [N·m] (≤ 0).
#[must_use]
pub fn riener_static_active_nm(a: f64, q_rad: f64, fmax_scale: f64, frequency_hz: f64) -> f64 {
    let act = a * frequency_factor(frequency_hz);
    RF.moment_nm(q_rad, 0.0, act, 1.0, fmax_scale) + VA.moment_nm(q_rad, 0.0, act, 1.0, fmax_scale)
}

/// Consequents and K_a by collocation of the static `riener` moment at the (a_i, θ_j) centres
/// (models.md §3.4): K_a = max |M_a| over the nine cells, y_ij = |M_a| / K_a.
#[must_use]
pub fn active_collocation(
    activation_centres: &[f64; 3],
    angle_centres_deg: &[f64; 3],
    fmax_scale: f64,
    frequency_hz: f64,
) -> ([[f64; 3]; 3], f64) {
    let mut m = [[0.0; 3]; 3];
    let mut k_a: f64 = 0.0;
    for (i, row) in m.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = riener_static_active_nm(
                activation_centres[i],
                angle_centres_deg[j].to_radians(),
                fmax_scale,
                frequency_hz,
            )
            .abs();
            k_a = k_a.max(*v);
        }
    }
    if k_a > 0.0 {
        for v in m.iter_mut().flatten() {
            *v /= k_a;
        }
    }
    (m, k_a)
}

fn partition<const N: usize>(
    centres: [f64; N],
    universe: [f64; 2],
    what: &'static str,
) -> Result<Partition<N>, PlantBuildError> {
    Partition::new(centres, universe[0], universe[1]).map_err(|_| PlantBuildError::Degenerate {
        plant: "thesis",
        reason: what,
    })
}

impl ThesisModel {
    /// The model of `plan`: `[leg.thesis]` where given, else the anthropometric prior of
    /// `[subject]` and the collocation defaults (with `leg.fmax_scale` and
    /// `stimulator.frequency_hz`).
    pub fn from_plan(plan: &LegPlan) -> Result<Self, PlantBuildError> {
        let t = &plan.leg.thesis;
        let prior = SegmentEstimate::for_subject(&plan.subject, t.anthropometry);
        let j_kgm2 = t.j_kgm2.unwrap_or_else(|| prior.inertia_about_knee_kgm2());
        let g_nm = t.g_nm.unwrap_or_else(|| prior.gravity_moment_nm());
        let g_a_nm = t
            .g_a_nm
            .unwrap_or_else(|| prior.anterior_gravity_moment_nm());
        let rest_deg = match t.rest_deg {
            Some(r) => r,
            None => {
                let law = PassiveLaw::default();
                bisect_equilibrium(|q| g_nm * q.cos() + g_a_nm * q.sin() + law.elastic_nm(q))
                    .ok_or(PlantBuildError::NoEquilibrium { plant: "thesis" })?
                    .to_degrees()
            }
        };
        let p = &t.passive;
        let angle_c = p.angle_centres_deg.unwrap_or({
            let mut c = PASSIVE_ANGLE_CENTRES_DEG;
            c[2] = rest_deg;
            c
        });
        let vel_c = p
            .velocity_centres_dps
            .unwrap_or(PASSIVE_VELOCITY_CENTRES_DPS);
        let k_p_nm = p.k_p_nm.unwrap_or(PASSIVE_K_P_NM);
        let table = p
            .table
            .unwrap_or_else(|| passive_collocation(&angle_c, &vel_c, k_p_nm));
        let passive = GridFis::new(
            partition(angle_c, PASSIVE_ANGLE_UNIVERSE_DEG, "passive angle centres")?,
            partition(
                vel_c,
                PASSIVE_VELOCITY_UNIVERSE_DPS,
                "passive velocity centres",
            )?,
            table,
        );

        let a = &t.active;
        let act_c = a.activation_centres.unwrap_or(ACTIVE_ACTIVATION_CENTRES);
        let ang_c = a.angle_centres_deg.unwrap_or(ACTIVE_ANGLE_CENTRES_DEG);
        let (col_table, col_k_a) = active_collocation(
            &act_c,
            &ang_c,
            plan.leg.fmax_scale,
            plan.stimulator_frequency_hz,
        );
        let mut fis = GridFis::new(
            partition(act_c, ACTIVATION_UNIVERSE, "activation centres")?,
            partition(ang_c, PASSIVE_ANGLE_UNIVERSE_DEG, "active angle centres")?,
            a.table.unwrap_or(col_table),
        );
        if let Some(w) = a.weights {
            fis.weights = w;
        }
        let active = ActiveModel {
            delay_s: a.delay_ms.map_or(ACTIVE_DELAY_S, |d| d * 1e-3),
            t_a_s: a.t_a_ms.map_or(ACTIVE_T_A_S, |d| d * 1e-3),
            pw_thr_us: a.pw_thr_us.unwrap_or(THESIS_PW_THR_US),
            pw_sat_us: a.pw_sat_us.unwrap_or(THESIS_PW_SAT_US),
            fis,
            k_a_nm: a.k_a_nm.unwrap_or(col_k_a),
        };
        Ok(Self {
            j_kgm2,
            g_nm,
            g_a_nm,
            rest_deg,
            passive,
            k_p_nm,
            active,
        })
    }

    /// G·cos q + G_a·sin q [N·m].
    #[inline]
    #[must_use]
    pub fn gravity_nm(&self, q: f64) -> f64 {
        self.g_nm * q.cos() + self.g_a_nm * q.sin()
    }

    /// M_p = K_p·FIS(θ, θ̇) [N·m], plus the end stop beyond the angle universe.
    #[inline]
    #[must_use]
    pub fn passive_nm(&self, q: f64, qd: f64) -> f64 {
        let theta = q.to_degrees();
        let fis = self.k_p_nm * self.passive.eval(theta, qd.to_degrees()).value;
        let (lo, hi) = self.passive.x.universe();
        let stop = if theta < lo {
            end_stop_nm(lo.to_radians() - q, 1.0, qd)
        } else if theta > hi {
            end_stop_nm(q - hi.to_radians(), -1.0, qd)
        } else {
            0.0
        };
        fis + stop
    }

    /// The passive equilibrium: the root of G·cos q + G_a·sin q + M_p(q, 0) on [1.0, 1.9] rad.
    #[must_use]
    pub fn passive_equilibrium_rad(&self) -> Option<f64> {
        bisect_equilibrium(|q| self.gravity_nm(q) + self.passive_nm(q, 0.0))
    }
}

/// State indices.
const A: usize = 2;
const FIT: usize = 3;
const M_SP: usize = 4;
const T_STIM: usize = 5;
/// State length.
const N: usize = 6;

impl Dynamics<N> for ThesisModel {
    fn drive(&self, input: &DelayedInput) -> f64 {
        self.active.recruitment(input)
    }

    #[inline]
    fn deriv(&self, env: &Env<'_>, t_s: f64, x: &[f64; N]) -> [f64; N] {
        let (q, qd) = (x[Q], x[QD]);
        let fat = env.fatigue;
        let fit = Fatigue::fitness_factor(x[FIT]);
        let m_a = fat.gain(x[T_STIM]) * self.active.moment_nm(x[A], q, fit);
        let m =
            self.gravity_nm(q) + self.passive_nm(q, qd) + m_a + x[M_SP] + env.disturbance_nm(t_s);
        [
            qd,
            m / self.j_kgm2,
            (env.drive - x[A]) / self.active.t_a_s,
            fat.fitness_rate(x[FIT], x[A], env.lambda),
            env.spastic_rate(t_s, qd, x[M_SP]),
            fat.stim_time_rate(env.input.stimulating),
        ]
    }
}

/// The `thesis` plant.
#[derive(Debug, Clone)]
pub struct ThesisPlant {
    model: ThesisModel,
    core: Core,
    x: [f64; N],
    q_eq_rad: f64,
}

impl ThesisPlant {
    /// Build the plant of `plan`, at `leg.initial_angle_deg` or at its passive equilibrium.
    pub fn new(plan: &LegPlan) -> Result<Self, PlantBuildError> {
        let model = ThesisModel::from_plan(plan)?;
        let q_eq_rad = model
            .passive_equilibrium_rad()
            .ok_or(PlantBuildError::NoEquilibrium { plant: "thesis" })?;
        let mut p = Self {
            core: Core::new(model.active.delay_s, plan.leg.step_ms * 1e-3, &plan.leg),
            model,
            x: [0.0; N],
            q_eq_rad,
        };
        let q0 = plan.leg.initial_angle_deg.map_or(q_eq_rad, f64::to_radians);
        p.reset(q0, 0.0);
        Ok(p)
    }

    /// The model in force.
    #[must_use]
    pub fn model(&self) -> &ThesisModel {
        &self.model
    }

    /// Replace the model in place (identification, no allocation): the input delay follows
    /// T_d (pending inputs are forgotten) and the equilibrium is recomputed (it stays the old
    /// one if the new model has none on [1.0, 1.9] rad). Call [`Plant::reset`] afterwards.
    pub fn set_model(&mut self, model: ThesisModel) {
        self.model = model;
        self.core.set_input_delay(model.active.delay_s);
        if let Some(q) = self.model.passive_equilibrium_rad() {
            self.q_eq_rad = q;
        }
    }

    /// The shared machinery (delay queue, disturbances; diagnostics and scenario tools).
    #[must_use]
    pub fn core(&self) -> &Core {
        &self.core
    }

    /// Mutable shared machinery (to install a disturbance schedule in tests and tools).
    pub fn core_mut(&mut self) -> &mut Core {
        &mut self.core
    }
}

impl Plant for ThesisPlant {
    fn step(&mut self, u: &PlantInput, h_s: f64) {
        self.core.step(&mut self.x, u, h_s, &self.model);
    }

    fn output(&self) -> PlantOutput {
        let x = &self.x;
        let (q, qd) = (x[Q], x[QD]);
        let gain = self.core.fatigue.gain(x[T_STIM]);
        let fit = Fatigue::fitness_factor(x[FIT]);
        let a = x[A].clamp(0.0, 1.0);
        PlantOutput {
            q_rad: q,
            qd_rad_s: qd,
            active_moment_nm: gain * self.model.active.moment_nm(a, q, fit),
            passive_moment_nm: self.model.passive_nm(q, qd),
            gravity_moment_nm: self.model.gravity_nm(q),
            spastic_moment_nm: x[M_SP],
            disturbance_nm: self.core.disturbance_nm(),
            activation: a,
            fitness: fit * gain,
            muscle_activation: [a, a],
            muscle_fitness: [fit * gain, fit * gain],
        }
    }

    fn time_s(&self) -> f64 {
        self.core.time_s()
    }

    fn passive_equilibrium_rad(&self) -> f64 {
        self.q_eq_rad
    }

    fn reset(&mut self, q_rad: f64, qd_rad_s: f64) {
        self.x = [0.0; N];
        self.x[Q] = q_rad;
        self.x[QD] = qd_rad_s;
        self.x[FIT] = 1.0;
        self.core.reset(qd_rad_s);
    }

    fn kind(&self) -> PlantKind {
        PlantKind::Thesis
    }

    fn inertia_kgm2(&self) -> f64 {
        self.model.j_kgm2
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;
    use crate::model::riener::RienerModel;

    fn cfg() -> LegPlan {
        LegPlan::of_config(
            &Config::from_text(
            "[subject]\nid = \"t\"\nheight_m = 1.75\nmass_kg = 75.0\n[leg]\nplant = \"thesis\"\n",
            "t.toml",
            std::path::Path::new("."),
            &[],
        )
            .expect("valid"),
        )
    }

    /// Classes of the expected sign pattern of models.md §3.3 on the normalised table.
    fn matches(class: &str, y: f64) -> bool {
        const ZERO: f64 = 0.05;
        const BIG: f64 = 0.25;
        match class {
            "++" => y > BIG,
            "+" => y > ZERO,
            "0/+" => y > -ZERO,
            "0" => y.abs() <= ZERO,
            "0/-" => y < ZERO,
            "-" => y < -ZERO,
            "--" => y < -BIG,
            _ => false,
        }
    }

    #[test]
    fn the_default_passive_table_has_the_expected_sign_pattern() {
        let m = ThesisModel::from_plan(&cfg()).expect("model");
        let pattern = [
            ["++", "++", "+", "+", "0/+"],
            ["+", "0/+", "0", "0/-", "-"],
            ["+", "0/+", "0", "0/-", "-"],
            ["0/+", "0", "-", "-", "-"],
            ["-", "--", "--", "--", "--"],
        ];
        for (i, row) in pattern.iter().enumerate() {
            for (j, class) in row.iter().enumerate() {
                let y = m.passive.table[i][j];
                assert!(
                    matches(class, y),
                    "cell ({i},{j}) = {y:.3}, expected {class}"
                );
                assert!((-1.0..=1.0).contains(&y));
            }
        }
    }

    #[test]
    fn the_collocated_passive_model_passes_through_the_riener_moments_at_the_grid() {
        let m = ThesisModel::from_plan(&cfg()).expect("model");
        let law = PassiveLaw::default();
        for &c in m.passive.x.centres() {
            for &v in m.passive.y.centres() {
                let (q, qd) = (c.to_radians(), v.to_radians());
                assert!((m.passive_nm(q, qd) - law.moment_nm(q, qd)).abs() < 1e-12);
            }
        }
        // The viscous part is linear, so it is exact between grid velocities too.
        let q = m.rest_deg.to_radians();
        for v in [-400.0, -275.0, -20.0, 90.0, 333.0] {
            let qd = f64::to_radians(v);
            assert!(
                (m.passive_nm(q, qd) - law.moment_nm(q, qd)).abs() < 1e-12,
                "{v}"
            );
        }
    }

    #[test]
    fn the_rest_angle_is_preserved_as_the_thesis_equilibrium() {
        let c = cfg();
        let m = ThesisModel::from_plan(&c).expect("model");
        let q_eq = m.passive_equilibrium_rad().expect("root");
        assert!((q_eq.to_degrees() - m.rest_deg).abs() < 1e-9);
        // It is the riener elastic law's rest angle under this segment's gravity; with the
        // riener segment's own gravity it is within a fraction of a degree of the riener rest.
        let r = RienerModel::from_plan(&c);
        let q_r = r.passive_equilibrium_rad().expect("root").to_degrees();
        assert!((q_r - m.rest_deg).abs() < 1.0, "{q_r} vs {}", m.rest_deg);
        // And the plant left alone stays there.
        let mut p = ThesisPlant::new(&c).expect("plant");
        for _ in 0..2000 {
            p.step(&PlantInput::default(), 0.001);
        }
        assert!((p.output().q_rad - q_eq).abs() < 1e-12);
    }

    #[test]
    fn the_active_collocation_is_the_riener_moment_at_the_centres_and_linear_in_a() {
        let c = cfg();
        let m = ThesisModel::from_plan(&c).expect("model");
        let a = &m.active;
        assert_eq!(a.fis.table[0], [0.0, 0.0, 0.0], "no activation, no moment");
        let peak = a.fis.table.iter().flatten().fold(0.0f64, |x, &y| x.max(y));
        assert_eq!(peak, 1.0);
        assert_eq!(
            a.fis.table[2][1], 1.0,
            "peak at full activation, mid-range angle"
        );
        for (i, &ai) in ACTIVE_ACTIVATION_CENTRES.iter().enumerate() {
            for (j, &th) in ACTIVE_ANGLE_CENTRES_DEG.iter().enumerate() {
                let r = riener_static_active_nm(ai, th.to_radians(), 1.0, 20.0);
                assert!(
                    (a.moment_nm(ai, th.to_radians(), 1.0) - r).abs() < 1e-9,
                    "({i},{j})"
                );
            }
        }
        // Linear in the activation between the centres (the riener moment is linear in a).
        let th = 55.0f64.to_radians();
        let r = riener_static_active_nm(0.3, th, 1.0, 20.0);
        assert!((a.moment_nm(0.3, th, 1.0) - r).abs() < 1e-9);
    }

    #[test]
    fn identified_values_override_the_prior() {
        let c = Config::from_text(
            "[subject]\nid = \"t\"\n[leg]\nplant = \"thesis\"\n[leg.thesis]\nj_kgm2 = 0.3\n\
             g_nm = 9.0\nrest_deg = 85.0\n[leg.thesis.passive]\nk_p_nm = 15.0\n\
             [leg.thesis.active]\nt_a_ms = 120.0\nk_a_nm = 40.0\n\
             weights = [[1, 1, 1], [1, 0.5, 1], [1, 1, 0.01]]\n",
            "t.toml",
            std::path::Path::new("."),
            &[],
        )
        .expect("valid");
        let m = ThesisModel::from_plan(&LegPlan::of_config(&c)).expect("model");
        assert_eq!(
            (m.j_kgm2, m.g_nm, m.rest_deg, m.k_p_nm),
            (0.3, 9.0, 85.0, 15.0)
        );
        assert_eq!(m.passive.x.centres()[2], 85.0);
        assert_eq!(m.active.t_a_s, 0.12);
        assert_eq!(m.active.k_a_nm, 40.0);
        assert_eq!(m.active.fis.pruned(), 1);
    }

    #[test]
    fn beyond_the_universe_an_end_stop_resists_and_strong_stimulation_stays_bounded() {
        let c = cfg();
        let m = ThesisModel::from_plan(&c).expect("model");
        let edge = (-10.0f64).to_radians();
        let at_edge = m.passive_nm(edge, 0.0);
        assert!((m.passive_nm(edge - 1e-9, 1.0) - m.passive_nm(edge, 1.0)).abs() < 1e-5);
        let five = 5.0f64.to_radians();
        assert!((m.passive_nm(edge - five, 0.0) - at_edge - 1000.0 * five).abs() < 1e-9);
        let deep = 140.0f64.to_radians();
        assert!(m.passive_nm(deep + five, 0.0) < m.passive_nm(deep, 0.0) - 80.0);
        let (deg, dps) = crate::model::analysis::steady_angle_deg(
            &c,
            &PlantInput {
                pw_us: 500.0,
                frequency_hz: 20.0,
                current_ma: 40.0,
            },
            10.0,
        )
        .expect("plant");
        assert!(
            (-15.0..0.0).contains(&deg) && dps.abs() < 1e-3,
            "{deg} {dps}"
        );
    }

    #[test]
    fn set_model_swaps_genes_in_place_including_the_delay() {
        let mut p = ThesisPlant::new(&cfg()).expect("plant");
        let mut m = *p.model();
        m.active.delay_s = 0.040;
        m.k_p_nm *= 1.5;
        p.set_model(m);
        let q0 = p.passive_equilibrium_rad();
        p.reset(q0, 0.0);
        let u = PlantInput {
            pw_us: 300.0,
            frequency_hz: 20.0,
            current_ma: 40.0,
        };
        for _ in 0..40 {
            p.step(&u, 0.001);
        }
        assert_eq!(p.output().activation, 0.0, "nothing before 40 ms");
        p.step(&u, 0.001);
        assert!(p.output().activation > 0.0);
        assert_eq!(p.model().k_p_nm, 1.5 * PASSIVE_K_P_NM);
    }

    #[test]
    fn the_thesis_plant_extends_under_stimulation_after_its_delay() {
        let mut p = ThesisPlant::new(&cfg()).expect("plant");
        let q0 = p.output().q_rad;
        let u = PlantInput {
            pw_us: 300.0,
            frequency_hz: 20.0,
            current_ma: 40.0,
        };
        for _ in 0..25 {
            p.step(&u, 0.001);
        }
        assert_eq!(p.output().activation, 0.0);
        for _ in 0..2000 {
            p.step(&u, 0.001);
        }
        let o = p.output();
        assert!(o.q_rad < q0 - 0.3, "{}", o.q_rad);
        assert!((o.activation - 0.5).abs() < 1e-6);
        assert!(o.active_moment_nm < 0.0);
    }
}
