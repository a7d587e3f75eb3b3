//! Spasticity: a velocity-dependent quadriceps stretch reflex (models.md §9.3).
//!
//! `s = max(0, q̇(t − τ_r) − v_th)`, `τ_sp·Ṁ_sp + M_sp = −min(K_sp·s, M_sp,max)`. The cap acts on
//! the reflex drive (the motor pool saturates), so the first-order build-up never leaves
//! [−M_sp,max, 0] and no RK4 stage sees a clipped state. The delayed velocity comes from a
//! [`super::history::DelayLine`] owned by the plant.
//!
//! Owns only the law, in SI units (rad/s, s, N·m); degrees from the config are converted once.

use crate::config::{SpasticityParams, Switchable};

/// The reflex law, in SI units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reflex {
    /// K_sp [N·m·s/rad].
    pub gain_nms_per_rad: f64,
    /// v_th [rad/s].
    pub threshold_rad_s: f64,
    /// τ_r [s].
    pub delay_s: f64,
    /// τ_sp [s].
    pub tau_s: f64,
    /// M_sp,max [N·m] (a magnitude).
    pub max_nm: f64,
}

impl Reflex {
    /// The reflex configured by `leg.spasticity`, or `None` when it is off.
    #[must_use]
    pub fn from_config(cfg: &Switchable<SpasticityParams>) -> Option<Self> {
        let p = cfg.params()?;
        p.reflex.then(|| Reflex {
            gain_nms_per_rad: p.gain_nm_per_dps.to_degrees(),
            threshold_rad_s: p.threshold_dps.to_radians(),
            delay_s: p.delay_ms * 1e-3,
            tau_s: p.tau_ms * 1e-3,
            max_nm: p.max_nm,
        })
    }

    /// The reflex moment the build-up tends to for a delayed velocity `qd_delayed` [N·m], ≤ 0.
    #[inline]
    #[must_use]
    pub fn target_nm(&self, qd_delayed_rad_s: f64) -> f64 {
        let s = (qd_delayed_rad_s - self.threshold_rad_s).max(0.0);
        -(self.gain_nms_per_rad * s).min(self.max_nm)
    }

    /// dM_sp/dt [N·m/s].
    #[inline]
    #[must_use]
    pub fn rate(&self, m_sp_nm: f64, qd_delayed_rad_s: f64) -> f64 {
        (self.target_nm(qd_delayed_rad_s) - m_sp_nm) / self.tau_s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn reflex() -> Reflex {
        Reflex::from_config(&Switchable::Flag(true)).expect("on")
    }

    #[test]
    fn default_gain_is_3_nms_per_rad_and_threshold_90_dps() {
        let r = reflex();
        assert!((r.gain_nms_per_rad - 3.0).abs() < 1e-12);
        assert!((r.threshold_rad_s - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert_eq!(r.delay_s, 0.05);
    }

    #[test]
    fn only_fast_flexion_above_threshold_drives_an_extension_moment_up_to_the_cap() {
        let r = reflex();
        assert_eq!(r.target_nm(1.0), 0.0);
        assert_eq!(r.target_nm(-5.0), 0.0, "extension never triggers it");
        let v = r.threshold_rad_s + 1.0;
        assert!((r.target_nm(v) + 3.0).abs() < 1e-12);
        assert_eq!(r.target_nm(100.0), -10.0);
        assert!((r.rate(0.0, v) + 3.0 / 0.05).abs() < 1e-9);
    }

    #[test]
    fn spasticity_table_without_reflex_is_off() {
        let cfg = Switchable::Params(SpasticityParams {
            reflex: false,
            ..SpasticityParams::default()
        });
        assert_eq!(Reflex::from_config(&cfg), None);
        assert_eq!(Reflex::from_config(&Switchable::Flag(false)), None);
    }
}
