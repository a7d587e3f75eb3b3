//! `[leg]`: the simulated leg — plant kind and parameters, fatigue, spasticity, sensor model.
//!
//! Angles and rates here are in degrees and deg/s; the model room converts them to radians
//! once, when the plant is built (models.md §0.3).

use std::fmt;

use serde::de::{self, MapAccess, Visitor};
use serde::{Deserialize, Deserializer, Serialize};

use super::check::Checker;

/// `leg.plant`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum PlantKind {
    /// Riener & Fuhr muscle model as implemented by Schauer (models.md §2).
    #[default]
    Riener,
    /// Kane dynamics with fuzzy passive and active models (models.md §3).
    Thesis,
}

impl PlantKind {
    /// The name used in `leg.plant`.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            PlantKind::Riener => "riener",
            PlantKind::Thesis => "thesis",
        }
    }
}

/// `leg.fatigue.model`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum FatigueModel {
    /// Riener fitness ODE (models.md §9.1).
    #[default]
    Riener,
    /// Exponential loss with accumulated stimulation time (models.md §9.2).
    Exponential,
}

/// Fatigue parameters (`leg.fatigue = { ... }`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FatigueParams {
    /// Model.
    pub model: FatigueModel,
    /// Lowest fitness (Riener model).
    pub fit_min: f64,
    /// Fatigue time constant [s] (Riener model).
    pub t_fat_s: f64,
    /// Recovery time constant [s] (Riener model).
    pub t_rec_s: f64,
    /// Frequency weighting β of λ(f) (Riener model).
    pub beta: f64,
    /// Lowest gain (exponential model).
    pub g_min: f64,
    /// Time constant of the gain loss [s] (exponential model).
    pub tau_f_s: f64,
}

impl Default for FatigueParams {
    fn default() -> Self {
        // models.md §9.1 default set; §9.2 exponential defaults.
        Self {
            model: FatigueModel::Riener,
            fit_min: 0.2,
            t_fat_s: 5.0,
            t_rec_s: 40.0,
            beta: 0.6,
            g_min: 0.4,
            tau_f_s: 45.0,
        }
    }
}

/// Voluntary-activation / disturbance pulses (`leg.spasticity.voluntary`, models.md §9.4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VoluntaryParams {
    /// Enable the random (Poisson) pulses; a non-empty `pulses` schedule replaces them.
    pub enabled: bool,
    /// Poisson arrival rate [1/min].
    pub pulse_rate_per_min: f64,
    /// Extension moment magnitude range [N·m].
    pub magnitude_nm: [f64; 2],
    /// Pulse duration range [s].
    pub duration_s: [f64; 2],
    /// Raised-cosine edge time [s].
    pub edge_s: f64,
    /// A deterministic schedule `[[t_s, nm, dur_s], ...]` replacing the random pulses: start
    /// time [s], plateau moment [N·m] (flexion-positive, so a voluntary extension is negative)
    /// and whole duration [s], edges included.
    pub pulses: Vec<[f64; 3]>,
}

impl Default for VoluntaryParams {
    fn default() -> Self {
        Self {
            enabled: false,
            pulse_rate_per_min: 6.0,
            magnitude_nm: [5.0, 10.0],
            duration_s: [0.2, 0.5],
            edge_s: 0.05,
            pulses: Vec::new(),
        }
    }
}

/// Spasticity parameters (`leg.spasticity = { ... }`, models.md §9.3).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SpasticityParams {
    /// Enable the velocity-dependent stretch reflex.
    pub reflex: bool,
    /// Reflex gain K_sp [N·m per deg/s] (3 N·m·s/rad ≈ 0.052).
    pub gain_nm_per_dps: f64,
    /// Velocity threshold v_th [deg/s].
    pub threshold_dps: f64,
    /// Reflex loop delay τ_r [ms].
    pub delay_ms: f64,
    /// Reflex torque build-up τ_sp [ms].
    pub tau_ms: f64,
    /// Largest reflex moment [N·m].
    pub max_nm: f64,
    /// Voluntary activation pulses.
    pub voluntary: VoluntaryParams,
}

impl Default for SpasticityParams {
    fn default() -> Self {
        Self {
            reflex: true,
            gain_nm_per_dps: 3.0 * std::f64::consts::PI / 180.0,
            threshold_dps: 90.0,
            delay_ms: 50.0,
            tau_ms: 50.0,
            max_nm: 10.0,
            voluntary: VoluntaryParams::default(),
        }
    }
}

/// A setting that is either a plain on/off switch or a table of parameters.
///
/// `false` (and an absent key) means off; `true` means on with defaults; a table means on
/// with those parameters.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(untagged)]
pub enum Switchable<T> {
    /// `true` / `false`.
    Flag(bool),
    /// A parameter table.
    Params(T),
}

impl<T: Default + Clone> Switchable<T> {
    /// The parameters in force, or `None` when switched off.
    #[must_use]
    pub fn params(&self) -> Option<T> {
        match self {
            Switchable::Flag(false) => None,
            Switchable::Flag(true) => Some(T::default()),
            Switchable::Params(p) => Some(p.clone()),
        }
    }

    /// True when on.
    #[must_use]
    pub fn is_on(&self) -> bool {
        !matches!(self, Switchable::Flag(false))
    }
}

impl<T> Default for Switchable<T> {
    fn default() -> Self {
        Switchable::Flag(false)
    }
}

impl<'de, T: Deserialize<'de>> Deserialize<'de> for Switchable<T> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V<T>(std::marker::PhantomData<T>);
        impl<'de, T: Deserialize<'de>> Visitor<'de> for V<T> {
            type Value = Switchable<T>;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("true, false or a table of parameters")
            }
            fn visit_bool<E: de::Error>(self, v: bool) -> Result<Self::Value, E> {
                Ok(Switchable::Flag(v))
            }
            fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<Self::Value, A::Error> {
                T::deserialize(de::value::MapAccessDeserializer::new(map)).map(Switchable::Params)
            }
        }
        d.deserialize_any(V(std::marker::PhantomData))
    }
}

/// `[leg.riener]` (models.md §2.5).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RienerParams {
    /// Shank + foot mass m [kg].
    pub mass_kg: f64,
    /// Inertia about the centre of mass J_cog [kg·m²].
    pub j_cog_kgm2: f64,
    /// Knee to centre-of-mass distance l_cog [m].
    pub l_cog_m: f64,
    /// Activation transport delay τ_d [ms].
    pub delay_ms: f64,
    /// Recruitment threshold d_thr [µs].
    pub d_thr_us: f64,
    /// Recruitment saturation d_sat [µs].
    pub d_sat_us: f64,
    /// Threshold corner steepness k_thr [1/µs].
    pub k_thr_per_us: f64,
    /// Saturation corner steepness k_sat [1/µs].
    pub k_sat_per_us: f64,
    /// Reference current for charge-equivalent recruitment d·I/I_ref [mA]; off when absent.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub current_ref_ma: Option<f64>,
    /// Replace m, J_cog and l_cog by the anthropometric estimate for `[subject]`.
    pub scale_to_subject: bool,
}

impl Default for RienerParams {
    fn default() -> Self {
        Self {
            mass_kg: 4.3,
            j_cog_kgm2: 0.05,
            l_cog_m: 0.28,
            delay_ms: 25.0,
            d_thr_us: 100.0,
            d_sat_us: 500.0,
            k_thr_per_us: 1.0,
            k_sat_per_us: 1.0,
            current_ref_ma: None,
            scale_to_subject: false,
        }
    }
}

/// `leg.thesis.anthropometry`: how the segment prior is estimated (models.md §3.2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum AnthropometryRoute {
    /// Route A: Dempster fractions as tabulated by Winter (sex-neutral).
    #[default]
    Winter,
    /// Route B: Zatsiorsky–Seluyanov regressions (male data) with de Leva's shank COM.
    Zatsiorsky,
}

/// `[leg.thesis.passive]`: the fuzzy passive model M_p(θ, θ̇) (models.md §3.3). Absent values
/// are the defaults: centres 5, 45, θ_rest, 105, 125 deg and ±150, ±400 deg/s, K_p 20 N·m, and
/// the table by collocation of the `riener` passive moments at the centres.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct ThesisPassiveParams {
    /// Angle MF centres NB, NS, Z, PS, PB [deg], strictly increasing.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub angle_centres_deg: Option<[f64; 5]>,
    /// Velocity MF centres NB, NS, Z, PS, PB [deg/s], strictly increasing.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub velocity_centres_dps: Option<[f64; 5]>,
    /// Normalised consequents, rows angle NB..PB, columns velocity NB..PB, each in [-1, 1].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub table: Option<[[f64; 5]; 5]>,
    /// Output gain K_p [N·m].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub k_p_nm: Option<f64>,
}

/// `[leg.thesis.active]`: the fuzzy active model (models.md §3.4). Absent values are the
/// defaults: T_d 25 ms, T_a 80 ms, 100–500 us, activation centres 0, 0.5, 1, angle centres
/// 5, 55, 95 deg, unit weights, and table and K_a by collocation of the `riener` moment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct ThesisActiveParams {
    /// Input delay T_d [ms].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub delay_ms: Option<f64>,
    /// Activation time constant T_a [ms].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub t_a_ms: Option<f64>,
    /// Recruitment threshold [us].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pw_thr_us: Option<f64>,
    /// Recruitment saturation [us].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pw_sat_us: Option<f64>,
    /// Activation MF centres L, M, H, strictly increasing in [0, 1].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub activation_centres: Option<[f64; 3]>,
    /// Angle MF centres E, I, F [deg], strictly increasing.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub angle_centres_deg: Option<[f64; 3]>,
    /// Normalised extension moments, rows activation L/M/H, columns angle E/I/F, in [0, 1].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub table: Option<[[f64; 3]; 3]>,
    /// Rule weights in [0, 1], same layout; a rule below 0.05 is pruned.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub weights: Option<[[f64; 3]; 3]>,
    /// Output gain K_a [N·m].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub k_a_nm: Option<f64>,
}

/// `[leg.thesis]`: identified thesis-plant parameters (models.md §3, §12). Every field is
/// optional: absent values come from the anthropometric prior and the collocation defaults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct ThesisParams {
    /// Route of the anthropometric prior.
    pub anthropometry: AnthropometryRoute,
    /// Lumped inertia about the knee J [kg·m²].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub j_kgm2: Option<f64>,
    /// Gravity moment at full extension G [N·m].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub g_nm: Option<f64>,
    /// Anterior foot-offset gravity term G_a [N·m].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub g_a_nm: Option<f64>,
    /// Rest angle θ_rest from the pendulum test [deg]; the centre of the passive angle MF Z.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rest_deg: Option<f64>,
    /// Damped period T_n from the pendulum test [s] (for the trajectory controller).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub period_s: Option<f64>,
    /// Fuzzy passive model.
    pub passive: ThesisPassiveParams,
    /// Fuzzy active model.
    pub active: ThesisActiveParams,
}

/// Default passive angle MF centres around θ_rest [deg] (models.md §3.3).
pub const PASSIVE_ANGLE_CENTRES_DEG: [f64; 5] = [5.0, 45.0, f64::NAN, 105.0, 125.0];
/// Passive angle universe [deg] (models.md §3.3).
pub const PASSIVE_ANGLE_UNIVERSE_DEG: [f64; 2] = [-10.0, 140.0];
/// Passive velocity universe [deg/s] (models.md §3.3).
pub const PASSIVE_VELOCITY_UNIVERSE_DPS: [f64; 2] = [-600.0, 600.0];

fn check_ordered<const N: usize>(
    c: &mut Checker,
    key: &str,
    centres: &[f64; N],
    lo: f64,
    hi: f64,
    unit: &str,
) {
    let ok = centres
        .iter()
        .all(|v| v.is_finite() && *v >= lo && *v <= hi)
        && centres.windows(2).all(|w| w[0] < w[1]);
    if !ok {
        c.fail(
            key,
            format!("{N} strictly increasing values from {lo}{unit} to {hi}{unit}"),
            format!("{centres:?}"),
        );
    }
}

fn check_table<const R: usize, const C: usize>(
    c: &mut Checker,
    key: &str,
    table: &[[f64; C]; R],
    lo: f64,
    hi: f64,
) {
    for (i, row) in table.iter().enumerate() {
        for (j, v) in row.iter().enumerate() {
            c.range(&format!("{key}[{i}][{j}]"), *v, lo, hi, "");
        }
    }
}

impl ThesisParams {
    fn check(&self, c: &mut Checker) {
        if let Some(j) = self.j_kgm2 {
            c.range("leg.thesis.j_kgm2", j, 0.01, 5.0, " kg m^2");
        }
        if let Some(g) = self.g_nm {
            c.range("leg.thesis.g_nm", g, 0.5, 100.0, " Nm");
        }
        if let Some(g) = self.g_a_nm {
            c.range("leg.thesis.g_a_nm", g, -20.0, 20.0, " Nm");
        }
        if let Some(p) = self.period_s {
            c.range("leg.thesis.period_s", p, 0.1, 10.0, " s");
        }
        let p = &self.passive;
        if let Some(r) = self.rest_deg {
            if p.angle_centres_deg.is_none() {
                // The rest angle sits between the default NS and PS centres.
                let (lo, hi) = (PASSIVE_ANGLE_CENTRES_DEG[1], PASSIVE_ANGLE_CENTRES_DEG[3]);
                if !(r.is_finite() && r > lo && r < hi) {
                    c.fail(
                        "leg.thesis.rest_deg",
                        format!(
                            "an angle between {lo} and {hi} deg (the neighbouring default MF \
                             centres), or set leg.thesis.passive.angle_centres_deg too"
                        ),
                        format!("{r} deg"),
                    );
                }
            } else {
                let [lo, hi] = PASSIVE_ANGLE_UNIVERSE_DEG;
                c.range("leg.thesis.rest_deg", r, lo, hi, " deg");
            }
        }
        if let Some(a) = &p.angle_centres_deg {
            let [lo, hi] = PASSIVE_ANGLE_UNIVERSE_DEG;
            check_ordered(c, "leg.thesis.passive.angle_centres_deg", a, lo, hi, " deg");
        }
        if let Some(v) = &p.velocity_centres_dps {
            let [lo, hi] = PASSIVE_VELOCITY_UNIVERSE_DPS;
            check_ordered(
                c,
                "leg.thesis.passive.velocity_centres_dps",
                v,
                lo,
                hi,
                " deg/s",
            );
        }
        if let Some(t) = &p.table {
            check_table(c, "leg.thesis.passive.table", t, -1.0, 1.0);
        }
        if let Some(k) = p.k_p_nm {
            c.range("leg.thesis.passive.k_p_nm", k, 0.1, 200.0, " Nm");
        }
        let a = &self.active;
        if let Some(d) = a.delay_ms {
            c.range("leg.thesis.active.delay_ms", d, 0.0, 200.0, " ms");
        }
        if let Some(t) = a.t_a_ms {
            c.range("leg.thesis.active.t_a_ms", t, 1.0, 2000.0, " ms");
        }
        let thr = a.pw_thr_us.unwrap_or(THESIS_PW_THR_US);
        if let Some(v) = a.pw_thr_us {
            c.range("leg.thesis.active.pw_thr_us", v, 0.0, 999.0, " us");
        }
        let sat = a.pw_sat_us.unwrap_or(THESIS_PW_SAT_US);
        if thr.is_finite() && !(sat.is_finite() && sat > thr && sat <= 1000.0) {
            c.fail(
                if a.pw_sat_us.is_some() {
                    "leg.thesis.active.pw_sat_us"
                } else {
                    "leg.thesis.active.pw_thr_us"
                },
                format!("pw_thr_us < pw_sat_us <= 1000 us (pw_thr_us = {thr}, pw_sat_us = {sat})"),
                format!("{sat} us"),
            );
        }
        if let Some(m) = &a.activation_centres {
            check_ordered(c, "leg.thesis.active.activation_centres", m, 0.0, 1.0, "");
        }
        if let Some(m) = &a.angle_centres_deg {
            let [lo, hi] = PASSIVE_ANGLE_UNIVERSE_DEG;
            check_ordered(c, "leg.thesis.active.angle_centres_deg", m, lo, hi, " deg");
        }
        if let Some(t) = &a.table {
            check_table(c, "leg.thesis.active.table", t, 0.0, 1.0);
        }
        if let Some(w) = &a.weights {
            check_table(c, "leg.thesis.active.weights", w, 0.0, 1.0);
        }
        if let Some(k) = a.k_a_nm {
            c.range("leg.thesis.active.k_a_nm", k, 0.01, 1000.0, " Nm");
        }
    }
}

/// Default recruitment threshold of the thesis active model [us] (models.md §3.4).
pub const THESIS_PW_THR_US: f64 = 100.0;
/// Default recruitment saturation of the thesis active model [us] (models.md §3.4).
pub const THESIS_PW_SAT_US: f64 = 500.0;

/// `[leg.sensor]`: the simulated goniometer chain (models.md §10).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimSensorParams {
    /// Simulated ADC resolution [bits].
    pub adc_bits: u8,
    /// Simulated ADC reference [V].
    pub vref_v: f64,
    /// Sensor bias [deg].
    pub bias_deg: f64,
    /// Relative gain error.
    pub gain_error: f64,
    /// Probability that a sample is lost.
    pub dropout_prob: f64,
    /// The sensor freezes at its last value after this time [s].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stuck_after_s: Option<f64>,
    /// Spike added to samples that coincide with a stimulation pulse [deg].
    pub artefact_deg: f64,
}

impl Default for SimSensorParams {
    fn default() -> Self {
        Self {
            adc_bits: 12,
            vref_v: 4.096,
            bias_deg: 0.0,
            gain_error: 0.0,
            dropout_prob: 0.0,
            stuck_after_s: None,
            artefact_deg: 0.0,
        }
    }
}

/// `[leg]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LegConfig {
    /// Plant kind.
    pub plant: PlantKind,
    /// Initial knee angle [deg]; the plant's passive equilibrium when absent.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub initial_angle_deg: Option<f64>,
    /// Muscle strength factor on every F_max (paraplegic quadriceps ≈ 0.45).
    pub fmax_scale: f64,
    /// Fatigue: `false`, `true` or a parameter table.
    pub fatigue: Switchable<FatigueParams>,
    /// Spasticity: `false`, `true` or a parameter table.
    pub spasticity: Switchable<SpasticityParams>,
    /// Sensor noise standard deviation [deg]; 0 disables.
    pub noise_deg: f64,
    /// Seed of the simulated leg's one PRNG (noise, disturbances).
    pub seed: u64,
    /// Largest integration step [ms], at most 1 (models.md §1).
    pub step_ms: f64,
    /// Stimulator channel (1-based) that drives the quadriceps; default the first configured.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub quadriceps_channel: Option<u8>,
    /// `riener` plant parameters.
    pub riener: RienerParams,
    /// `thesis` plant parameters.
    pub thesis: ThesisParams,
    /// Simulated goniometer chain.
    pub sensor: SimSensorParams,
}

impl Default for LegConfig {
    fn default() -> Self {
        Self {
            plant: PlantKind::Riener,
            initial_angle_deg: None,
            fmax_scale: 1.0,
            fatigue: Switchable::Flag(false),
            spasticity: Switchable::Flag(false),
            noise_deg: 0.2,
            seed: 1,
            step_ms: 1.0,
            quadriceps_channel: None,
            riener: RienerParams::default(),
            thesis: ThesisParams::default(),
            sensor: SimSensorParams::default(),
        }
    }
}

impl LegConfig {
    pub(crate) fn check(&self, c: &mut Checker, channels: &[u8]) {
        if let Some(a) = self.initial_angle_deg {
            c.range("leg.initial_angle_deg", a, -5.0, 120.0, " deg");
        }
        c.range("leg.fmax_scale", self.fmax_scale, 0.0, 3.0, "");
        c.range("leg.noise_deg", self.noise_deg, 0.0, 10.0, " deg");
        // RK4 with h <= 1 ms (models.md §1).
        c.range("leg.step_ms", self.step_ms, 0.01, 1.0, " ms");
        if let Some(ch) = self.quadriceps_channel
            && !channels.contains(&ch)
        {
            c.fail(
                "leg.quadriceps_channel",
                format!("one of stimulator.channels {channels:?}"),
                format!("{ch}"),
            );
        }
        if let Switchable::Params(f) = &self.fatigue {
            c.range("leg.fatigue.fit_min", f.fit_min, 0.0, 1.0, "");
            c.range("leg.fatigue.t_fat_s", f.t_fat_s, 0.1, 3600.0, " s");
            c.range("leg.fatigue.t_rec_s", f.t_rec_s, 0.1, 3600.0, " s");
            c.range("leg.fatigue.beta", f.beta, 0.0, 1.0, "");
            c.range("leg.fatigue.g_min", f.g_min, 0.0, 1.0, "");
            c.range("leg.fatigue.tau_f_s", f.tau_f_s, 0.1, 3600.0, " s");
        }
        if let Switchable::Params(s) = &self.spasticity {
            c.range(
                "leg.spasticity.gain_nm_per_dps",
                s.gain_nm_per_dps,
                0.0,
                1.0,
                " Nm/(deg/s)",
            );
            c.range(
                "leg.spasticity.threshold_dps",
                s.threshold_dps,
                0.0,
                1000.0,
                " deg/s",
            );
            c.range("leg.spasticity.delay_ms", s.delay_ms, 0.0, 500.0, " ms");
            c.range("leg.spasticity.tau_ms", s.tau_ms, 1.0, 1000.0, " ms");
            c.range("leg.spasticity.max_nm", s.max_nm, 0.0, 100.0, " Nm");
            let v = &s.voluntary;
            c.range(
                "leg.spasticity.voluntary.pulse_rate_per_min",
                v.pulse_rate_per_min,
                0.0,
                600.0,
                " /min",
            );
            let [m0, m1] = v.magnitude_nm;
            if !(m0.is_finite() && m1.is_finite() && 0.0 <= m0 && m0 <= m1 && m1 <= 100.0) {
                c.fail(
                    "leg.spasticity.voluntary.magnitude_nm",
                    "[min, max] with 0 <= min <= max <= 100 Nm",
                    format!("[{m0}, {m1}]"),
                );
            }
            let [d0, d1] = v.duration_s;
            if !(d0.is_finite() && d1.is_finite() && 0.0 < d0 && d0 <= d1 && d1 <= 10.0) {
                c.fail(
                    "leg.spasticity.voluntary.duration_s",
                    "[min, max] with 0 < min <= max <= 10 s",
                    format!("[{d0}, {d1}]"),
                );
            }
            c.range("leg.spasticity.voluntary.edge_s", v.edge_s, 0.0, 1.0, " s");
            for (i, &[t, nm, dur]) in v.pulses.iter().enumerate() {
                let key = format!("leg.spasticity.voluntary.pulses[{i}]");
                if !(t.is_finite()
                    && t >= 0.0
                    && nm.is_finite()
                    && nm.abs() <= 100.0
                    && dur.is_finite()
                    && dur > 0.0
                    && dur <= 10.0)
                {
                    c.fail(
                        &key,
                        "[t_s >= 0, moment_nm within +-100 (negative = extension), 0 < dur_s <= 10]",
                        format!("[{t}, {nm}, {dur}]"),
                    );
                }
            }
        }
        let r = &self.riener;
        c.range("leg.riener.mass_kg", r.mass_kg, 0.5, 20.0, " kg");
        c.range("leg.riener.j_cog_kgm2", r.j_cog_kgm2, 0.001, 2.0, " kg m^2");
        c.range("leg.riener.l_cog_m", r.l_cog_m, 0.05, 0.6, " m");
        c.range("leg.riener.delay_ms", r.delay_ms, 0.0, 200.0, " ms");
        c.range("leg.riener.d_thr_us", r.d_thr_us, 0.0, 500.0, " us");
        c.range(
            "leg.riener.d_sat_us",
            r.d_sat_us,
            r.d_thr_us + 1.0,
            1000.0,
            " us",
        );
        c.range(
            "leg.riener.k_thr_per_us",
            r.k_thr_per_us,
            0.001,
            100.0,
            " /us",
        );
        c.range(
            "leg.riener.k_sat_per_us",
            r.k_sat_per_us,
            0.001,
            100.0,
            " /us",
        );
        if let Some(i) = r.current_ref_ma {
            c.range("leg.riener.current_ref_ma", i, 1.0, 130.0, " mA");
        }
        let s = &self.sensor;
        c.range(
            "leg.sensor.adc_bits",
            f64::from(s.adc_bits),
            8.0,
            24.0,
            " bits",
        );
        c.range("leg.sensor.vref_v", s.vref_v, 0.5, 12.0, " V");
        c.range("leg.sensor.bias_deg", s.bias_deg, -90.0, 90.0, " deg");
        c.range("leg.sensor.gain_error", s.gain_error, -0.5, 0.5, "");
        c.range("leg.sensor.dropout_prob", s.dropout_prob, 0.0, 1.0, "");
        if let Some(t) = s.stuck_after_s {
            c.range("leg.sensor.stuck_after_s", t, 0.0, 86_400.0, " s");
        }
        c.range("leg.sensor.artefact_deg", s.artefact_deg, 0.0, 90.0, " deg");
        self.thesis.check(c);
    }
}

#[cfg(test)]
mod tests {
    use crate::config::Config;

    fn load(leg: &str) -> Result<Config, crate::config::ConfigError> {
        Config::from_text(
            &format!("[subject]\nid = \"t\"\n{leg}"),
            "t.toml",
            std::path::Path::new("."),
            &[],
        )
    }

    fn failing_key(leg: &str) -> String {
        load(leg).expect_err("invalid").key.unwrap_or_default()
    }

    const FULL: &str = "[leg]\nplant = \"thesis\"\n[leg.thesis]\nanthropometry = \"zatsiorsky\"\n\
        j_kgm2 = 0.35\ng_nm = 10.5\ng_a_nm = 0.2\nrest_deg = 87.5\nperiod_s = 1.08\n\
        [leg.thesis.passive]\nangle_centres_deg = [4.0, 40.0, 87.5, 104.0, 126.0]\n\
        velocity_centres_dps = [-420.0, -140.0, 0.0, 140.0, 420.0]\n\
        table = [[0.5, 0.4, 0.3, 0.2, 0.1], [0.2, 0.1, 0.0, -0.1, -0.2], \
                 [0.2, 0.05, 0.0, -0.05, -0.2], [0.1, 0.0, -0.1, -0.2, -0.3], \
                 [-0.5, -0.6, -0.7, -0.8, -0.9]]\nk_p_nm = 18.0\n\
        [leg.thesis.active]\ndelay_ms = 30.0\nt_a_ms = 90.0\npw_thr_us = 110.0\n\
        pw_sat_us = 420.0\nactivation_centres = [0.0, 0.4, 1.0]\n\
        angle_centres_deg = [8.0, 60.0, 100.0]\n\
        table = [[0.0, 0.0, 0.0], [0.1, 0.5, 0.3], [0.3, 1.0, 0.7]]\n\
        weights = [[1, 1, 1], [1, 0.8, 1], [0.02, 1, 1]]\nk_a_nm = 35.0\n";

    #[test]
    fn a_complete_identified_thesis_section_loads_and_round_trips() {
        let cfg = load(FULL).expect("valid");
        let t = &cfg.leg.thesis;
        assert_eq!(t.anthropometry, super::AnthropometryRoute::Zatsiorsky);
        assert_eq!(t.passive.k_p_nm, Some(18.0));
        assert_eq!(t.active.weights.map(|w| w[2][0]), Some(0.02));
        let again = Config::from_text(
            &cfg.effective_toml(),
            "again.toml",
            std::path::Path::new("."),
            &[],
        )
        .expect("effective config reloads");
        assert_eq!(again.leg, cfg.leg);
    }

    #[test]
    fn thesis_values_out_of_range_name_their_key() {
        let bad_cell = FULL.replace("[0.1, 0.5, 0.3]", "[0.1, 1.5, 0.3]");
        assert_eq!(failing_key(&bad_cell), "leg.thesis.active.table[1][1]");
        let unordered = FULL.replace("[8.0, 60.0, 100.0]", "[8.0, 60.0, 50.0]");
        assert_eq!(
            failing_key(&unordered),
            "leg.thesis.active.angle_centres_deg"
        );
        let sat = FULL.replace("pw_sat_us = 420.0", "pw_sat_us = 100.0");
        assert_eq!(failing_key(&sat), "leg.thesis.active.pw_sat_us");
        assert_eq!(
            failing_key("[leg.thesis]\nrest_deg = 120.0\n"),
            "leg.thesis.rest_deg",
            "outside the default NS..PS centres"
        );
        assert_eq!(
            failing_key(
                "[leg.thesis.passive]\ntable = [[2, 0, 0, 0, 0], [0, 0, 0, 0, 0], [0, 0, 0, 0, 0], [0, 0, 0, 0, 0], [0, 0, 0, 0, 0]]\n"
            ),
            "leg.thesis.passive.table[0][0]"
        );
        assert!(
            load("[leg.thesis.passive]\ntable = [[0, 0, 0, 0]]\n").is_err(),
            "shape"
        );
    }

    #[test]
    fn voluntary_schedule_entries_are_checked() {
        let ok = "[leg]\nspasticity = { voluntary = { pulses = [[1.0, -8.0, 0.3]] } }\n";
        assert!(load(ok).is_ok());
        let bad = "[leg]\nspasticity = { voluntary = { pulses = [[1.0, -8.0, 0.3], [2.0, -8.0, 0.0]] } }\n";
        assert_eq!(failing_key(bad), "leg.spasticity.voluntary.pulses[1]");
    }
}
