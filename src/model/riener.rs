//! The Riener & Fuhr knee plant as implemented by Schauer (models.md §2).

use super::{Plant, PlantBuildError, PlantInput, PlantOutput};
use crate::config::Config;

/// Gravity [m/s²].
const G: f64 = 9.81;
/// Fixed hip flexion q_H [rad] (models.md §2.2).
const Q_HIP: f64 = 0.45 * std::f64::consts::PI;
/// Frequency-factor constant α [s] (models.md §2.1).
const ALPHA_S: f64 = 0.1;

/// Muscle constants of one stimulated muscle (models.md §2.6).
#[derive(Debug, Clone, Copy)]
struct Muscle {
    f_max_n: f64,
    l_opt_m: f64,
    eps: f64,
    v_max_m_s: f64,
    t_ca_s: f64,
}

const RF: Muscle = Muscle {
    f_max_n: 1000.0,
    l_opt_m: 0.086,
    eps: 0.40,
    v_max_m_s: 0.51,
    t_ca_s: 0.03,
};
const VA: Muscle = Muscle {
    f_max_n: 5200.0,
    l_opt_m: 0.086,
    eps: 0.45,
    v_max_m_s: 0.48,
    t_ca_s: 0.04,
};

/// State vector: q, qd, a_RF, ad_RF, a_VA, ad_VA.
type State = [f64; 6];

/// The `riener` plant.
#[derive(Debug, Clone)]
pub struct RienerPlant {
    mass_kg: f64,
    l_cog_m: f64,
    j_all_kgm2: f64,
    d_thr_us: f64,
    d_sat_us: f64,
    k_thr: f64,
    k_sat: f64,
    fmax_scale: f64,
    x: State,
    t_s: f64,
}

impl RienerPlant {
    /// Build from `[leg]`.
    pub fn new(cfg: &Config) -> Result<Self, PlantBuildError> {
        let r = &cfg.leg.riener;
        let mut p = Self {
            mass_kg: r.mass_kg,
            l_cog_m: r.l_cog_m,
            j_all_kgm2: r.j_cog_kgm2 + r.mass_kg * r.l_cog_m * r.l_cog_m,
            d_thr_us: r.d_thr_us,
            d_sat_us: r.d_sat_us,
            k_thr: r.k_thr_per_us,
            k_sat: r.k_sat_per_us,
            fmax_scale: cfg.leg.fmax_scale,
            x: [0.0; 6],
            t_s: 0.0,
        };
        let q0 = match cfg.leg.initial_angle_deg {
            Some(deg) => deg.to_radians(),
            None => p
                .passive_equilibrium_rad()
                .ok_or(PlantBuildError::NoEquilibrium { plant: "riener" })?,
        };
        p.x[0] = q0;
        Ok(p)
    }

    /// Passive moment M_ela + M_vis [N·m] (models.md §2.3).
    fn passive_nm(q: f64, qd: f64) -> f64 {
        -3.1 * (-5.9 * (1.92 - q)).exp() + 10.5 * (-17.0 * (q - 0.05)).exp() - 0.6 * qd
    }

    fn gravity_nm(&self, q: f64) -> f64 {
        self.mass_kg * G * self.l_cog_m * q.cos()
    }

    /// Bisection of M_g(q) + M_p(q, 0) = 0 on [1.0, 1.9] rad.
    fn passive_equilibrium_rad(&self) -> Option<f64> {
        let f = |q: f64| self.gravity_nm(q) + Self::passive_nm(q, 0.0);
        let (mut lo, mut hi) = (1.0, 1.9);
        if f(lo).signum() == f(hi).signum() {
            return None;
        }
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if f(mid).signum() == f(lo).signum() {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        Some(0.5 * (lo + hi))
    }

    fn recruitment(&self, d_us: f64) -> f64 {
        let n = |d: f64| {
            (d - self.d_thr_us) * (self.k_thr * (d - self.d_thr_us)).atan()
                - (d - self.d_sat_us) * (self.k_sat * (d - self.d_sat_us)).atan()
        };
        let c1 = 1.0 / (std::f64::consts::PI * (self.d_sat_us - self.d_thr_us));
        (c1 * n(d_us) + 0.5).clamp(0.0, 1.0)
    }

    fn active_nm(&self, q: f64, qd: f64, a_rf: f64, a_va: f64) -> f64 {
        let muscle = |m: &Muscle, a: f64, l: f64, r: f64| {
            let fl = (-((l / m.l_opt_m - 1.0) / m.eps).powi(2)).exp();
            let v = -r * qd;
            let fv = (0.54 * (5.69 * v / m.v_max_m_s + 0.51).atan() + 0.745).max(0.0);
            self.fmax_scale * m.f_max_n * a.clamp(0.0, 1.0) * fl * fv
        };
        let r_rf = -0.058 * q * (-2.0 * q * q).exp() - 0.0284;
        let r_va = -0.070 * q * (-2.0 * q * q).exp() - 0.025;
        let l_rf = 0.11 + 0.036 * q - 0.045 * Q_HIP;
        let l_va = 0.04 + 0.034 * q;
        r_rf * muscle(&RF, a_rf, l_rf, r_rf) + r_va * muscle(&VA, a_va, l_va, r_va)
    }

    fn deriv(&self, x: &State, drive: f64) -> State {
        let [q, qd, a1, ad1, a2, ad2] = *x;
        let m = self.gravity_nm(q) + Self::passive_nm(q, qd) + self.active_nm(q, qd, a1, a2);
        [
            qd,
            m / self.j_all_kgm2,
            ad1,
            (drive - a1 - 2.0 * RF.t_ca_s * ad1) / (RF.t_ca_s * RF.t_ca_s),
            ad2,
            (drive - a2 - 2.0 * VA.t_ca_s * ad2) / (VA.t_ca_s * VA.t_ca_s),
        ]
    }
}

impl Plant for RienerPlant {
    fn step(&mut self, u: &PlantInput, h_s: f64) {
        let stim = u.current_ma > 0.0 && u.frequency_hz > 0.0;
        let af = (ALPHA_S * u.frequency_hz).powi(2) / (1.0 + (ALPHA_S * u.frequency_hz).powi(2));
        let drive = if stim {
            self.recruitment(u.pw_us) * af
        } else {
            0.0
        };
        let x = self.x;
        let add = |a: &State, b: &State, s: f64| -> State {
            let mut o = *a;
            for i in 0..6 {
                o[i] += s * b[i];
            }
            o
        };
        let k1 = self.deriv(&x, drive);
        let k2 = self.deriv(&add(&x, &k1, h_s / 2.0), drive);
        let k3 = self.deriv(&add(&x, &k2, h_s / 2.0), drive);
        let k4 = self.deriv(&add(&x, &k3, h_s), drive);
        for i in 0..6 {
            self.x[i] += h_s / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        self.t_s += h_s;
    }

    fn output(&self) -> PlantOutput {
        let [q, qd, a1, _, a2, _] = self.x;
        PlantOutput {
            q_rad: q,
            qd_rad_s: qd,
            active_moment_nm: self.active_nm(q, qd, a1, a2),
            passive_moment_nm: Self::passive_nm(q, qd),
            spastic_moment_nm: 0.0,
            disturbance_nm: 0.0,
            activation: 0.5 * (a1 + a2),
            fitness: 1.0,
        }
    }

    fn time_s(&self) -> f64 {
        self.t_s
    }
}
