//! The Riener & Fuhr knee plant as implemented by Schauer in 1998 (models.md §2): recruitment,
//! frequency factor, critically damped calcium dynamics and Hill-type contraction of the two
//! stimulated quadriceps heads (RF, VA), double-exponential passive elasticity, linear viscosity
//! and gravity of the seated shank, with the fatigue, spasticity and disturbance terms of §9.
//!
//! State: q, q̇, a_RF, ȧ_RF, a_VA, ȧ_VA, fit_RF, fit_VA, M_sp, t_stim (rad, rad/s, 1, 1/s, 1,
//! 1/s, 1, 1, N·m, s). Moments are positive in flexion, so the quadriceps moment is ≤ 0. The
//! equations are plain functions of [`RienerModel`] so that other code (the thesis plant's
//! collocation, identification) uses the same transcription. No allocation after `new`.

use super::anthropometry::LumpedSegment;
use super::core::{Core, Dynamics, Env, Q, QD};
use super::delay::DelayedInput;
use super::{GRAVITY_M_S2, Plant, PlantBuildError, PlantInput, PlantOutput, bisect_equilibrium};
use crate::config::PlantKind;

use super::LegPlan;

/// Fixed hip flexion q_H [rad] (models.md §2.2) `[Schauer1998]`.
pub const Q_HIP_RAD: f64 = 0.45 * std::f64::consts::PI;
/// Frequency-factor constant α [s] (models.md §2.1) `[Schauer1998]`.
pub const ALPHA_S: f64 = 0.1;

/// One of the nine muscle groups of models.md §2.6 `[Schauer1998]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MuscleGroup {
    /// Name.
    pub name: &'static str,
    /// F_max [N].
    pub f_max_n: f64,
    /// Optimal length l_opt [m].
    pub l_opt_m: f64,
    /// Force-length width ε.
    pub eps: f64,
    /// Largest shortening speed v_max [m/s].
    pub v_max_m_s: f64,
    /// Rest-length constant c_i [m].
    pub rest_length_m: f64,
    /// Calcium time constant T_Ca [s].
    pub t_ca_s: f64,
}

/// The nine muscle groups of the original model (only 5 and 6 are stimulated; kept for future
/// hamstring channels).
pub const MUSCLE_GROUPS: [MuscleGroup; 9] = [
    // name, F_max [N], l_opt [m], ε, v_max [m/s], c_i [m], T_Ca [s]
    group("iliopsoas", 1850.0, 0.146, 0.40, 0.73, 0.165, 0.04),
    group("glutei", 2370.0, 0.110, 0.50, 0.54, 0.050, 0.04),
    group("hamstrings", 2190.0, 0.121, 0.40, 0.48, 0.090, 0.05),
    group(
        "biceps femoris short head",
        400.0,
        0.173,
        0.20,
        0.69,
        0.180,
        0.05,
    ),
    group("rectus femoris", 1000.0, 0.086, 0.40, 0.51, 0.110, 0.03),
    group("vasti", 5200.0, 0.086, 0.45, 0.48, 0.040, 0.04),
    group("gastrocnemius", 1600.0, 0.054, 0.30, 0.32, 0.060, 0.05),
    group("soleus", 3600.0, 0.033, 0.50, 0.10, 0.028, 0.07),
    group("tibialis anterior", 1100.0, 0.099, 0.40, 0.36, 0.090, 0.06),
];

const fn group(
    name: &'static str,
    f_max_n: f64,
    l_opt_m: f64,
    eps: f64,
    v_max_m_s: f64,
    rest_length_m: f64,
    t_ca_s: f64,
) -> MuscleGroup {
    MuscleGroup {
        name,
        f_max_n,
        l_opt_m,
        eps,
        v_max_m_s,
        rest_length_m,
        t_ca_s,
    }
}

/// A stimulated knee extensor: its group constants and its knee geometry (models.md §2.2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Extensor {
    /// Group constants.
    pub group: MuscleGroup,
    /// dl/dq [m/rad].
    pub length_per_knee_rad: f64,
    /// dl/dq_H [m/rad].
    pub length_per_hip_rad: f64,
    /// Moment-arm gain: r(q) = gain·q·exp(−2q²) + offset [m].
    pub arm_gain_m: f64,
    /// Moment-arm offset [m].
    pub arm_offset_m: f64,
}

/// Rectus femoris (muscle 5).
pub const RF: Extensor = Extensor {
    group: MUSCLE_GROUPS[4],
    length_per_knee_rad: 0.036,
    length_per_hip_rad: -0.045,
    arm_gain_m: -0.058,
    arm_offset_m: -0.0284,
};
/// Vasti (muscle 6).
pub const VA: Extensor = Extensor {
    group: MUSCLE_GROUPS[5],
    length_per_knee_rad: 0.034,
    length_per_hip_rad: 0.0,
    arm_gain_m: -0.070,
    arm_offset_m: -0.025,
};

impl Extensor {
    /// Muscle length l(q) [m].
    #[inline]
    #[must_use]
    pub fn length_m(&self, q: f64) -> f64 {
        self.group.rest_length_m
            + self.length_per_knee_rad * q
            + self.length_per_hip_rad * Q_HIP_RAD
    }

    /// Knee moment arm r(q) [m], negative (extensor).
    #[inline]
    #[must_use]
    pub fn arm_m(&self, q: f64) -> f64 {
        self.arm_gain_m * q * (-2.0 * q * q).exp() + self.arm_offset_m
    }

    /// Force-length factor f_l(q).
    #[inline]
    #[must_use]
    pub fn force_length(&self, q: f64) -> f64 {
        let x = (self.length_m(q) / self.group.l_opt_m - 1.0) / self.group.eps;
        (-x * x).exp()
    }

    /// Force-velocity factor f_v for lengthening speed `v` [m/s], with fesd's `max(0, …)`.
    #[inline]
    #[must_use]
    pub fn force_velocity(&self, v_m_s: f64) -> f64 {
        (0.54 * (5.69 * v_m_s / self.group.v_max_m_s + 0.51).atan() + 0.745).max(0.0)
    }

    /// Knee moment [N·m] of this muscle at activation `a`, force factor `fit` and strength
    /// scale `fmax_scale`.
    #[inline]
    #[must_use]
    pub fn moment_nm(&self, q: f64, qd: f64, a: f64, fit: f64, fmax_scale: f64) -> f64 {
        let r = self.arm_m(q);
        let v = -r * qd;
        let f = fmax_scale
            * self.group.f_max_n
            * a.clamp(0.0, 1.0)
            * fit
            * self.force_length(q)
            * self.force_velocity(v);
        r * f
    }
}

/// The recruitment curve a_r(d) of models.md §2.1, normalised exactly to [0, 1] for any corner
/// steepness: c1 = 1/(N(∞) − N(0)), c2 = −N(0)·c1. In the steep-corner limit (the default
/// k = 1/µs) these are Schauer's c1 = 1/(π(d_sat − d_thr)) and c2 = ½ to better than 1e-7.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Recruitment {
    /// d_thr [µs].
    pub d_thr_us: f64,
    /// d_sat [µs].
    pub d_sat_us: f64,
    /// k_thr [1/µs].
    pub k_thr_per_us: f64,
    /// k_sat [1/µs].
    pub k_sat_per_us: f64,
    c1: f64,
    c2: f64,
}

impl Recruitment {
    /// The curve with these corners.
    #[must_use]
    pub fn new(d_thr_us: f64, d_sat_us: f64, k_thr_per_us: f64, k_sat_per_us: f64) -> Self {
        let mut r = Self {
            d_thr_us,
            d_sat_us,
            k_thr_per_us,
            k_sat_per_us,
            c1: 0.0,
            c2: 0.0,
        };
        // N(d) → (d_sat − d_thr)·π/2 − 1/k_thr + 1/k_sat as d → ∞ (atan x = π/2 − 1/x + …).
        let n_inf = (d_sat_us - d_thr_us) * std::f64::consts::FRAC_PI_2 - 1.0 / k_thr_per_us
            + 1.0 / k_sat_per_us;
        let n_0 = r.n(0.0);
        r.c1 = 1.0 / (n_inf - n_0);
        r.c2 = -n_0 * r.c1;
        r
    }

    fn n(&self, d: f64) -> f64 {
        let (t, s) = (d - self.d_thr_us, d - self.d_sat_us);
        t * (self.k_thr_per_us * t).atan() - s * (self.k_sat_per_us * s).atan()
    }

    /// a_r(d) in [0, 1] for pulse width `d_us`.
    #[inline]
    #[must_use]
    pub fn level(&self, d_us: f64) -> f64 {
        (self.c1 * self.n(d_us) + self.c2).clamp(0.0, 1.0)
    }

    /// The normalisation (c1, c2).
    #[must_use]
    pub fn constants(&self) -> (f64, f64) {
        (self.c1, self.c2)
    }
}

/// a_f(f) = (αf)² / (1 + (αf)²) (models.md §2.1).
#[inline]
#[must_use]
pub fn frequency_factor(frequency_hz: f64) -> f64 {
    let x = (ALPHA_S * frequency_hz).powi(2);
    x / (1.0 + x)
}

/// The passive elastic and viscous law of models.md §2.3, with its seven constants (the genes of
/// `fesd identify passive --model riener`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PassiveLaw {
    /// Deep-flexion stiffness amplitude [N·m] (3.1).
    pub flex_amp_nm: f64,
    /// Deep-flexion stiffness rate [1/rad] (5.9).
    pub flex_rate_per_rad: f64,
    /// Deep-flexion onset [rad] (1.92).
    pub flex_onset_rad: f64,
    /// Hyperextension stiffness amplitude [N·m] (10.5).
    pub ext_amp_nm: f64,
    /// Hyperextension stiffness rate [1/rad] (17).
    pub ext_rate_per_rad: f64,
    /// Hyperextension onset [rad] (0.05).
    pub ext_onset_rad: f64,
    /// Viscosity [N·m·s/rad] (0.6).
    pub viscosity_nms_per_rad: f64,
}

impl Default for PassiveLaw {
    /// The published constants `[Schauer1998]`.
    fn default() -> Self {
        Self {
            flex_amp_nm: 3.1,
            flex_rate_per_rad: 5.9,
            flex_onset_rad: 1.92,
            ext_amp_nm: 10.5,
            ext_rate_per_rad: 17.0,
            ext_onset_rad: 0.05,
            viscosity_nms_per_rad: 0.6,
        }
    }
}

impl PassiveLaw {
    /// M_ela(q) [N·m].
    #[inline]
    #[must_use]
    pub fn elastic_nm(&self, q: f64) -> f64 {
        -self.flex_amp_nm * (-self.flex_rate_per_rad * (self.flex_onset_rad - q)).exp()
            + self.ext_amp_nm * (-self.ext_rate_per_rad * (q - self.ext_onset_rad)).exp()
    }

    /// M_vis(q̇) [N·m].
    #[inline]
    #[must_use]
    pub fn viscous_nm(&self, qd: f64) -> f64 {
        -self.viscosity_nms_per_rad * qd
    }

    /// M_p = M_ela + M_vis [N·m].
    #[inline]
    #[must_use]
    pub fn moment_nm(&self, q: f64, qd: f64) -> f64 {
        self.elastic_nm(q) + self.viscous_nm(qd)
    }
}

/// Everything the `riener` equations need, resolved from the configuration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RienerModel {
    /// Shank + foot mass m [kg].
    pub mass_kg: f64,
    /// Knee to COM distance l_cog [m].
    pub l_cog_m: f64,
    /// Inertia about the COM J_cog [kg·m²].
    pub j_cog_kgm2: f64,
    /// Recruitment curve.
    pub recruitment: Recruitment,
    /// Passive law.
    pub passive: PassiveLaw,
    /// Strength factor on every F_max.
    pub fmax_scale: f64,
    /// Reference current of the charge-equivalent recruitment d·I/I_ref [mA].
    pub current_ref_ma: Option<f64>,
    /// Activation transport delay τ_d [s].
    pub delay_s: f64,
}

/// State indices.
const A_RF: usize = 2;
const AD_RF: usize = 3;
const A_VA: usize = 4;
const AD_VA: usize = 5;
const FIT_RF: usize = 6;
const FIT_VA: usize = 7;
const M_SP: usize = 8;
const T_STIM: usize = 9;
/// State length.
const N: usize = 10;

impl RienerModel {
    /// The model of `plan` (`[leg]`, `[leg.riener]`, `[subject]` when scaled to the subject).
    #[must_use]
    pub fn from_plan(plan: &LegPlan) -> Self {
        let r = &plan.leg.riener;
        let (mass_kg, l_cog_m, j_cog_kgm2) = if r.scale_to_subject {
            let l = LumpedSegment::winter(&plan.subject);
            (l.mass_kg, l.com_m, l.j_cog_kgm2)
        } else {
            (r.mass_kg, r.l_cog_m, r.j_cog_kgm2)
        };
        Self {
            mass_kg,
            l_cog_m,
            j_cog_kgm2,
            recruitment: Recruitment::new(r.d_thr_us, r.d_sat_us, r.k_thr_per_us, r.k_sat_per_us),
            passive: PassiveLaw::default(),
            fmax_scale: plan.leg.fmax_scale,
            current_ref_ma: r.current_ref_ma,
            delay_s: r.delay_ms * 1e-3,
        }
    }

    /// J_all = J_cog + m·l_cog² [kg·m²].
    #[must_use]
    pub fn inertia_kgm2(&self) -> f64 {
        self.j_cog_kgm2 + self.mass_kg * self.l_cog_m * self.l_cog_m
    }

    /// M_g(q) = m·g·l_cog·cos q [N·m].
    #[inline]
    #[must_use]
    pub fn gravity_nm(&self, q: f64) -> f64 {
        self.mass_kg * GRAVITY_M_S2 * self.l_cog_m * q.cos()
    }

    /// The pulse width the recruitment sees, d·I/I_ref when a reference current is set [µs].
    #[must_use]
    pub fn effective_pw_us(&self, u: &PlantInput) -> f64 {
        match self.current_ref_ma {
            Some(i_ref) => u.pw_us * u.current_ma / i_ref,
            None => u.pw_us,
        }
    }

    /// Steady activation a_r(d)·a_f(f) for an input (0 without stimulation).
    #[must_use]
    pub fn steady_activation(&self, u: &PlantInput) -> f64 {
        if !u.is_stimulating() {
            return 0.0;
        }
        self.recruitment.level(self.effective_pw_us(u)) * frequency_factor(u.frequency_hz)
    }

    /// Quadriceps moment [N·m] (≤ 0) at activations `a` and force factors `fit` (RF, VA).
    #[inline]
    #[must_use]
    pub fn active_nm(&self, q: f64, qd: f64, a: [f64; 2], fit: [f64; 2]) -> f64 {
        RF.moment_nm(q, qd, a[0], fit[0], self.fmax_scale)
            + VA.moment_nm(q, qd, a[1], fit[1], self.fmax_scale)
    }

    /// The passive equilibrium: the root of M_g(q) + M_p(q, 0) on [1.0, 1.9] rad.
    #[must_use]
    pub fn passive_equilibrium_rad(&self) -> Option<f64> {
        bisect_equilibrium(|q| self.gravity_nm(q) + self.passive.elastic_nm(q))
    }
}

impl Dynamics<N> for RienerModel {
    fn drive(&self, input: &DelayedInput) -> f64 {
        self.steady_activation(&input.input)
    }

    #[inline]
    fn deriv(&self, env: &Env<'_>, t_s: f64, x: &[f64; N]) -> [f64; N] {
        let (q, qd) = (x[Q], x[QD]);
        let fat = env.fatigue;
        let fit = [
            super::fatigue::Fatigue::fitness_factor(x[FIT_RF]),
            super::fatigue::Fatigue::fitness_factor(x[FIT_VA]),
        ];
        let gain = fat.gain(x[T_STIM]);
        let m_a = gain * self.active_nm(q, qd, [x[A_RF], x[A_VA]], fit);
        let m = self.gravity_nm(q)
            + self.passive.moment_nm(q, qd)
            + m_a
            + x[M_SP]
            + env.disturbance_nm(t_s);
        let ca = |a: f64, ad: f64, t: f64| (env.drive - a - 2.0 * t * ad) / (t * t);
        let (t_rf, t_va) = (RF.group.t_ca_s, VA.group.t_ca_s);
        [
            qd,
            m / self.inertia_kgm2(),
            x[AD_RF],
            ca(x[A_RF], x[AD_RF], t_rf),
            x[AD_VA],
            ca(x[A_VA], x[AD_VA], t_va),
            fat.fitness_rate(x[FIT_RF], x[A_RF], env.lambda),
            fat.fitness_rate(x[FIT_VA], x[A_VA], env.lambda),
            env.spastic_rate(t_s, qd, x[M_SP]),
            fat.stim_time_rate(env.input.stimulating),
        ]
    }
}

/// The `riener` plant.
#[derive(Debug, Clone)]
pub struct RienerPlant {
    model: RienerModel,
    core: Core,
    x: [f64; N],
    q_eq_rad: f64,
}

impl RienerPlant {
    /// Build the plant of `plan`, at `leg.initial_angle_deg` or at its passive equilibrium.
    pub fn new(plan: &LegPlan) -> Result<Self, PlantBuildError> {
        let model = RienerModel::from_plan(plan);
        let q_eq_rad = model
            .passive_equilibrium_rad()
            .ok_or(PlantBuildError::NoEquilibrium { plant: "riener" })?;
        let mut p = Self {
            core: Core::new(model.delay_s, plan.leg.step_ms * 1e-3, &plan.leg),
            model,
            x: [0.0; N],
            q_eq_rad,
        };
        let q0 = plan.leg.initial_angle_deg.map_or(q_eq_rad, f64::to_radians);
        p.reset(q0, 0.0);
        Ok(p)
    }

    /// The resolved model.
    #[must_use]
    pub fn model(&self) -> &RienerModel {
        &self.model
    }

    /// Replace the model in place (`identify passive --model riener`, no allocation): the
    /// input delay follows τ_d (pending inputs are forgotten) and the equilibrium is
    /// recomputed (it stays the old one if the new model has none on [1.0, 1.9] rad). Call
    /// [`Plant::reset`] afterwards.
    pub fn set_model(&mut self, model: RienerModel) {
        self.model = model;
        self.core.set_input_delay(model.delay_s);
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

impl Plant for RienerPlant {
    fn step(&mut self, u: &PlantInput, h_s: f64) {
        self.core.step(&mut self.x, u, h_s, &self.model);
    }

    fn output(&self) -> PlantOutput {
        let x = &self.x;
        let (q, qd) = (x[Q], x[QD]);
        let gain = self.core.fatigue.gain(x[T_STIM]);
        let fit = [
            super::fatigue::Fatigue::fitness_factor(x[FIT_RF]),
            super::fatigue::Fatigue::fitness_factor(x[FIT_VA]),
        ];
        let a = [x[A_RF].clamp(0.0, 1.0), x[A_VA].clamp(0.0, 1.0)];
        PlantOutput {
            q_rad: q,
            qd_rad_s: qd,
            active_moment_nm: gain * self.model.active_nm(q, qd, a, fit),
            passive_moment_nm: self.model.passive.moment_nm(q, qd),
            gravity_moment_nm: self.model.gravity_nm(q),
            spastic_moment_nm: x[M_SP],
            disturbance_nm: self.core.disturbance_nm(),
            activation: 0.5 * (a[0] + a[1]),
            fitness: 0.5 * (fit[0] + fit[1]) * gain,
            muscle_activation: a,
            muscle_fitness: [fit[0] * gain, fit[1] * gain],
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
        self.x[FIT_RF] = 1.0;
        self.x[FIT_VA] = 1.0;
        self.core.reset(qd_rad_s);
    }

    fn kind(&self) -> PlantKind {
        PlantKind::Riener
    }

    fn inertia_kgm2(&self) -> f64 {
        self.model.inertia_kgm2()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;

    fn cfg() -> LegPlan {
        LegPlan::of_config(
            &Config::from_text(
                "[subject]\nid = \"t\"\n",
                "t.toml",
                std::path::Path::new("."),
                &[],
            )
            .expect("valid"),
        )
    }

    #[test]
    fn frequency_factor_quick_values() {
        assert!((frequency_factor(20.0) - 0.80).abs() < 1e-12);
        assert!((frequency_factor(33.0) - 0.9159).abs() < 1e-3);
        assert!((frequency_factor(40.0) - 0.9412).abs() < 1e-3);
    }

    #[test]
    fn recruitment_ramps_from_threshold_to_saturation() {
        let r = Recruitment::new(100.0, 500.0, 1.0, 1.0);
        let (c1, c2) = r.constants();
        assert!(
            (c1 * std::f64::consts::PI * 400.0 - 1.0).abs() < 1e-7,
            "{c1}"
        );
        assert!((c2 - 0.5).abs() < 1e-7, "{c2}");
        assert!(r.level(0.0).abs() < 1e-12);
        assert!(r.level(90.0) < 1e-3);
        assert!((r.level(300.0) - 0.5).abs() < 1e-6);
        assert!((r.level(200.0) - 0.25).abs() < 1e-3);
        assert!(r.level(510.0) > 0.999);
        assert!((r.level(1e6) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn soft_corners_are_normalised_exactly() {
        let r = Recruitment::new(100.0, 500.0, 0.01, 0.02);
        assert!(r.level(0.0).abs() < 1e-12);
        assert!((r.level(1e9) - 1.0).abs() < 1e-6);
        let mut prev = 0.0;
        for d in 0..1000 {
            let a = r.level(f64::from(d));
            assert!(a >= prev, "monotone");
            prev = a;
        }
    }

    #[test]
    fn force_velocity_is_one_isometric_and_clamped_at_zero() {
        assert!((VA.force_velocity(0.0) - 1.0).abs() < 1e-3);
        assert!(VA.force_velocity(10.0) > 1.5 && VA.force_velocity(10.0) < 1.59);
        assert_eq!(VA.force_velocity(-10.0), 0.0);
    }

    #[test]
    fn extensors_have_negative_arms_and_give_a_negative_moment() {
        let m = RienerModel::from_plan(&cfg());
        for i in 0..=20 {
            let q = f64::from(i) * 0.1;
            assert!(RF.arm_m(q) < 0.0 && VA.arm_m(q) < 0.0);
            assert!(m.active_nm(q, 0.0, [0.5, 0.5], [1.0, 1.0]) < 0.0);
        }
        assert_eq!(m.active_nm(1.0, 0.0, [0.0, 0.0], [1.0, 1.0]), 0.0);
    }

    #[test]
    fn default_inertia_is_0_387() {
        let m = RienerModel::from_plan(&cfg());
        assert!((m.inertia_kgm2() - 0.387).abs() < 5e-4);
    }

    #[test]
    fn passive_law_resists_both_ends_and_opposes_velocity() {
        let p = PassiveLaw::default();
        assert!(p.elastic_nm(0.0) > 10.0);
        assert!(p.elastic_nm(2.2) < -10.0);
        assert!(p.elastic_nm(1.0).abs() < 0.1);
        assert_eq!(p.viscous_nm(2.0), -1.2);
    }

    #[test]
    fn equilibrium_balances_gravity_and_elasticity() {
        let m = RienerModel::from_plan(&cfg());
        let q = m.passive_equilibrium_rad().expect("root");
        assert!((m.gravity_nm(q) + m.passive.elastic_nm(q)).abs() < 1e-12);
        assert!((1.45..1.6).contains(&q), "{q}");
    }

    #[test]
    fn the_plant_rests_at_equilibrium_and_a_pulse_extends_the_knee_after_the_delay() {
        let mut p = RienerPlant::new(&cfg()).expect("plant");
        let q0 = p.output().q_rad;
        assert_eq!(q0, p.passive_equilibrium_rad());
        for _ in 0..1000 {
            p.step(&PlantInput::default(), 0.001);
        }
        assert!((p.output().q_rad - q0).abs() < 1e-12, "stays at rest");
        let u = PlantInput {
            pw_us: 300.0,
            frequency_hz: 20.0,
            current_ma: 40.0,
        };
        for _ in 0..25 {
            p.step(&u, 0.001);
        }
        assert_eq!(p.output().activation, 0.0, "nothing before 25 ms");
        p.step(&u, 0.001);
        assert!(p.output().activation > 0.0);
        for _ in 0..1000 {
            p.step(&u, 0.001);
        }
        let o = p.output();
        assert!(o.q_rad < q0 - 0.3, "extended: {}", o.q_rad);
        assert!(o.active_moment_nm < 0.0);
        assert!((o.activation - 0.5 * 0.8).abs() < 1e-3, "{}", o.activation);
    }

    #[test]
    fn no_current_means_no_stimulation_and_current_ref_scales_the_pulse_width() {
        let mut c = cfg();
        c.leg.riener.current_ref_ma = Some(20.0);
        let m = RienerModel::from_plan(&c);
        let u = PlantInput {
            pw_us: 150.0,
            frequency_hz: 20.0,
            current_ma: 40.0,
        };
        assert_eq!(m.effective_pw_us(&u), 300.0);
        assert!((m.steady_activation(&u) - 0.4).abs() < 1e-6);
        let off = PlantInput {
            current_ma: 0.0,
            ..u
        };
        assert_eq!(m.steady_activation(&off), 0.0);
    }

    #[test]
    fn scale_to_subject_uses_the_lumped_winter_segment() {
        let mut c = cfg();
        c.leg.riener.scale_to_subject = true;
        let m = RienerModel::from_plan(&c);
        let l = LumpedSegment::winter(&c.subject);
        assert_eq!(m.mass_kg, l.mass_kg);
        assert!((m.inertia_kgm2() - l.j_knee_kgm2).abs() / l.j_knee_kgm2 < 2e-3);
    }
}
