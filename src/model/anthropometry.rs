//! Anthropometric estimates of the shank + foot from body height and mass (models.md §3.2):
//! Route A, Dempster's fractions as tabulated by Winter (default, sex-neutral); Route B, the
//! Zatsiorsky–Seluyanov regressions (male data) with de Leva's knee-referenced shank COM.
//!
//! These are the *prior* of the `thesis` plant (GA centre and bounds, and the plant before
//! identification) and the source of `leg.riener.scale_to_subject`. Pure functions of the
//! subject; no state. Units: m, kg, kg·m², N·m, Hz (the Zatsiorsky regressions take the height
//! in cm and give inertias in kg·cm², converted here).

use super::GRAVITY_M_S2;
use crate::config::SubjectConfig;

// Segment lengths from height [memory: Winter 1990, Drillis–Contini figure] (models.md §3.2).
/// Knee–ankle length / height.
pub const SHANK_LENGTH_PER_HEIGHT: f64 = 0.246;
/// Foot length / height.
pub const FOOT_LENGTH_PER_HEIGHT: f64 = 0.152;
/// Ankle height / height.
pub const ANKLE_HEIGHT_PER_HEIGHT: f64 = 0.039;

// Dempster via Winter [Winter].
/// Foot mass / body mass.
pub const WINTER_FOOT_MASS: f64 = 0.0145;
/// Shank mass / body mass.
pub const WINTER_SHANK_MASS: f64 = 0.0465;
/// Shank COM from the knee / shank length.
pub const WINTER_SHANK_COM: f64 = 0.433;
/// Shank radius of gyration about its COM / shank length.
pub const WINTER_SHANK_GYRATION: f64 = 0.302;
/// Foot radius of gyration about its COM / foot length.
pub const WINTER_FOOT_GYRATION: f64 = 0.475;
/// Shank + foot (lumped) mass / body mass.
pub const WINTER_LUMPED_MASS: f64 = 0.061;
/// Shank + foot COM from the knee / knee–ankle length.
pub const WINTER_LUMPED_COM: f64 = 0.606;
/// Shank + foot radius of gyration about its COM / knee–ankle length.
pub const WINTER_LUMPED_GYRATION: f64 = 0.416;
/// Shank + foot radius of gyration about the knee / knee–ankle length.
pub const WINTER_LUMPED_GYRATION_KNEE: f64 = 0.735;
/// Foot COM below the ankle / ankle height `[reconstructed]`.
pub const FOOT_COM_PER_ANKLE_HEIGHT: f64 = 0.5;

/// de Leva's shank COM from the knee joint centre / knee–ankle length `[deLeva1996]`.
pub const DE_LEVA_SHANK_COM: f64 = 0.4459;

/// One Zatsiorsky regression y = B0 + B1·M[kg] + B2·H[cm] `[Zatsiorsky2002]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Regression {
    /// B0.
    pub b0: f64,
    /// B1 (per kg of body mass).
    pub b1: f64,
    /// B2 (per cm of height).
    pub b2: f64,
}

impl Regression {
    /// y for body mass `mass_kg` and height `height_m`.
    #[must_use]
    pub fn eval(&self, mass_kg: f64, height_m: f64) -> f64 {
        self.b0 + self.b1 * mass_kg + self.b2 * (height_m * 100.0)
    }
}

/// Foot mass [kg].
pub const ZATS_FOOT_MASS: Regression = Regression {
    b0: -0.829,
    b1: 0.0077,
    b2: 0.0073,
};
/// Shank mass [kg].
pub const ZATS_SHANK_MASS: Regression = Regression {
    b0: -1.592,
    b1: 0.0362,
    b2: 0.0121,
};
/// Foot moment of inertia about the medio-lateral axis [kg·cm²].
pub const ZATS_FOOT_I_ML: Regression = Regression {
    b0: -97.09,
    b1: 0.414,
    b2: 0.614,
};
/// Shank moment of inertia about the medio-lateral axis [kg·cm²].
pub const ZATS_SHANK_I_ML: Regression = Regression {
    b0: -1152.0,
    b1: 4.594,
    b2: 6.815,
};
/// kg·cm² → kg·m².
const KG_CM2_TO_KG_M2: f64 = 1e-4;

/// Which anthropometric route (`leg.thesis.anthropometry`).
pub use crate::config::leg::AnthropometryRoute as Route;

/// Two-body (shank, foot) estimate of one subject.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentEstimate {
    /// Knee–ankle length L_s [m].
    pub shank_length_m: f64,
    /// Foot length L_f [m].
    pub foot_length_m: f64,
    /// Ankle height h_a [m].
    pub ankle_height_m: f64,
    /// Shank mass m_s [kg].
    pub shank_mass_kg: f64,
    /// Foot mass m_f [kg].
    pub foot_mass_kg: f64,
    /// Shank COM distance from the knee l_s [m].
    pub shank_com_m: f64,
    /// Shank inertia about its COM, sagittal rotation I_s [kg·m²].
    pub shank_inertia_kgm2: f64,
    /// Foot inertia about its COM, sagittal rotation I_f [kg·m²].
    pub foot_inertia_kgm2: f64,
    /// Foot COM offset below the ankle along the shank axis h_f [m].
    pub foot_com_below_ankle_m: f64,
    /// Foot COM anterior offset a_f [m].
    pub foot_com_anterior_m: f64,
}

fn lengths(s: &SubjectConfig) -> (f64, f64, f64) {
    let shank = s
        .shank_length_m
        .unwrap_or(SHANK_LENGTH_PER_HEIGHT * s.height_m);
    let foot = s
        .foot_length_m
        .unwrap_or(FOOT_LENGTH_PER_HEIGHT * s.height_m);
    (shank, foot, ANKLE_HEIGHT_PER_HEIGHT * s.height_m)
}

impl SegmentEstimate {
    /// The estimate of `route` for `subject`.
    #[must_use]
    pub fn for_subject(subject: &SubjectConfig, route: Route) -> Self {
        match route {
            Route::Winter => Self::winter(subject),
            Route::Zatsiorsky => Self::zatsiorsky(subject),
        }
    }

    /// Route A: Dempster fractions via Winter; measured lengths replace the regressions.
    #[must_use]
    pub fn winter(subject: &SubjectConfig) -> Self {
        let (l_s, l_f, h_a) = lengths(subject);
        let m_s = WINTER_SHANK_MASS * subject.mass_kg;
        let m_f = WINTER_FOOT_MASS * subject.mass_kg;
        Self {
            shank_length_m: l_s,
            foot_length_m: l_f,
            ankle_height_m: h_a,
            shank_mass_kg: m_s,
            foot_mass_kg: m_f,
            shank_com_m: WINTER_SHANK_COM * l_s,
            shank_inertia_kgm2: m_s * (WINTER_SHANK_GYRATION * l_s).powi(2),
            foot_inertia_kgm2: m_f * (WINTER_FOOT_GYRATION * l_f).powi(2),
            foot_com_below_ankle_m: FOOT_COM_PER_ANKLE_HEIGHT * h_a,
            foot_com_anterior_m: 0.0,
        }
    }

    /// Route B: Zatsiorsky–Seluyanov masses and medio-lateral inertias (male data), the shank
    /// COM at de Leva's 44.59 % of the knee–ankle length, lengths and foot offsets as Route A.
    #[must_use]
    pub fn zatsiorsky(subject: &SubjectConfig) -> Self {
        let (l_s, l_f, h_a) = lengths(subject);
        let (m, h) = (subject.mass_kg, subject.height_m);
        Self {
            shank_length_m: l_s,
            foot_length_m: l_f,
            ankle_height_m: h_a,
            shank_mass_kg: ZATS_SHANK_MASS.eval(m, h),
            foot_mass_kg: ZATS_FOOT_MASS.eval(m, h),
            shank_com_m: DE_LEVA_SHANK_COM * l_s,
            shank_inertia_kgm2: ZATS_SHANK_I_ML.eval(m, h) * KG_CM2_TO_KG_M2,
            foot_inertia_kgm2: ZATS_FOOT_I_ML.eval(m, h) * KG_CM2_TO_KG_M2,
            foot_com_below_ankle_m: FOOT_COM_PER_ANKLE_HEIGHT * h_a,
            foot_com_anterior_m: 0.0,
        }
    }

    /// Foot COM distance from the knee along the shank axis, L_s + h_f [m].
    fn foot_axial_m(&self) -> f64 {
        self.shank_length_m + self.foot_com_below_ankle_m
    }

    /// J = I_s + m_s·l_s² + I_f + m_f·((L_s + h_f)² + a_f²) about the knee [kg·m²] (§3.1).
    #[must_use]
    pub fn inertia_about_knee_kgm2(&self) -> f64 {
        self.shank_inertia_kgm2
            + self.shank_mass_kg * self.shank_com_m.powi(2)
            + self.foot_inertia_kgm2
            + self.foot_mass_kg * (self.foot_axial_m().powi(2) + self.foot_com_anterior_m.powi(2))
    }

    /// G = g·(m_s·l_s + m_f·(L_s + h_f)), the gravity moment at full extension [N·m].
    #[must_use]
    pub fn gravity_moment_nm(&self) -> f64 {
        GRAVITY_M_S2
            * (self.shank_mass_kg * self.shank_com_m + self.foot_mass_kg * self.foot_axial_m())
    }

    /// G_a = g·m_f·a_f [N·m].
    #[must_use]
    pub fn anterior_gravity_moment_nm(&self) -> f64 {
        GRAVITY_M_S2 * self.foot_mass_kg * self.foot_com_anterior_m
    }

    /// Small-angle natural frequency from gravity alone, (1/2π)·√(G/J) [Hz].
    #[must_use]
    pub fn natural_frequency_hz(&self) -> f64 {
        natural_frequency_hz(self.gravity_moment_nm(), self.inertia_about_knee_kgm2())
    }
}

/// (1/2π)·√(G/J) [Hz].
#[must_use]
pub fn natural_frequency_hz(g_nm: f64, j_kgm2: f64) -> f64 {
    (g_nm / j_kgm2).sqrt() / (2.0 * std::f64::consts::PI)
}

/// Winter's shank + foot as one rigid segment (knee–ankle length), as the one-body `riener`
/// plant needs it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LumpedSegment {
    /// Mass [kg].
    pub mass_kg: f64,
    /// COM distance from the knee [m].
    pub com_m: f64,
    /// Inertia about the COM [kg·m²].
    pub j_cog_kgm2: f64,
    /// Inertia about the knee, m·(0.735·L_s)² [kg·m²].
    pub j_knee_kgm2: f64,
}

impl LumpedSegment {
    /// Winter's lumped shank + foot for `subject`.
    #[must_use]
    pub fn winter(subject: &SubjectConfig) -> Self {
        let (l_s, _, _) = lengths(subject);
        let m = WINTER_LUMPED_MASS * subject.mass_kg;
        Self {
            mass_kg: m,
            com_m: WINTER_LUMPED_COM * l_s,
            j_cog_kgm2: m * (WINTER_LUMPED_GYRATION * l_s).powi(2),
            j_knee_kgm2: m * (WINTER_LUMPED_GYRATION_KNEE * l_s).powi(2),
        }
    }

    /// Small-angle natural frequency from gravity alone [Hz].
    #[must_use]
    pub fn natural_frequency_hz(&self) -> f64 {
        natural_frequency_hz(GRAVITY_M_S2 * self.mass_kg * self.com_m, self.j_knee_kgm2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn subject(height_m: f64, mass_kg: f64) -> SubjectConfig {
        SubjectConfig {
            id: "t".into(),
            height_m,
            mass_kg,
            side: Default::default(),
            shank_length_m: None,
            foot_length_m: None,
        }
    }

    /// One row of the worked-example table of models.md §3.2, as printed.
    struct Row {
        h: f64,
        m: f64,
        cells: [&'static str; 15],
    }

    const TABLE: [Row; 3] = [
        Row {
            h: 1.70,
            m: 70.0,
            cells: [
                "0.418", "3.25", "1.02", "0.181", "4.27", "0.253", "0.403", "0.82", "0.381",
                "10.3", "0.83", "3.00", "0.95", "0.0328", "0.0036",
            ],
        },
        Row {
            h: 1.75,
            m: 75.0,
            cells: [
                "0.430", "3.49", "1.09", "0.186", "4.58", "0.261", "0.458", "0.81", "0.432",
                "11.3", "0.82", "3.24", "1.03", "0.0385", "0.0041",
            ],
        },
        Row {
            h: 1.80,
            m: 80.0,
            cells: [
                "0.443", "3.72", "1.16", "0.192", "4.88", "0.268", "0.517", "0.79", "0.488",
                "12.4", "0.80", "3.48", "1.10", "0.0442", "0.0047",
            ],
        },
    ];

    /// Half-up rounding of a decimal string with one more digit than `digits` (how the spec's
    /// frequency column was rounded: to 3 decimals first, then to 2, half up).
    fn half_up(three_decimals: &str) -> String {
        let v: f64 = three_decimals.parse().expect("number");
        format!("{:.2}", (v * 100.0 + 0.5 + 1e-9).floor() / 100.0)
    }

    #[test]
    fn worked_examples_of_the_spec_are_reproduced_to_the_printed_digits() {
        for row in &TABLE {
            let s = subject(row.h, row.m);
            let a = SegmentEstimate::winter(&s);
            let l = LumpedSegment::winter(&s);
            let b = SegmentEstimate::zatsiorsky(&s);
            let ours = [
                format!("{:.3}", a.shank_length_m),
                format!("{:.2}", a.shank_mass_kg),
                format!("{:.2}", a.foot_mass_kg),
                format!("{:.3}", a.shank_com_m),
                format!("{:.2}", l.mass_kg),
                format!("{:.3}", l.com_m),
                format!("{:.3}", l.j_knee_kgm2),
                format!("{:.3}", l.natural_frequency_hz()),
                format!("{:.3}", a.inertia_about_knee_kgm2()),
                format!("{:.1}", a.gravity_moment_nm()),
                format!("{:.3}", a.natural_frequency_hz()),
                format!("{:.2}", b.shank_mass_kg),
                format!("{:.2}", b.foot_mass_kg),
                format!("{:.4}", b.shank_inertia_kgm2),
                format!("{:.4}", b.foot_inertia_kgm2),
            ];
            for (i, (got, printed)) in ours.iter().zip(row.cells).enumerate() {
                // The two frequency columns (7 and 10) are printed in the spec after rounding
                // to 3 decimals and then to 2 half-up: for 1.75 m / 75 kg the exact values
                // 0.8047 and 0.8150 print there as 0.81 and 0.82.
                let got = if i == 7 || i == 10 {
                    half_up(got)
                } else {
                    got.clone()
                };
                assert_eq!(got, printed, "H {} M {} column {i}", row.h, row.m);
            }
        }
    }

    #[test]
    fn the_lumped_segment_is_consistent_with_its_gyration_about_the_knee() {
        let s = subject(1.75, 75.0);
        let l = LumpedSegment::winter(&s);
        let parallel_axis = l.j_cog_kgm2 + l.mass_kg * l.com_m.powi(2);
        assert!((parallel_axis - l.j_knee_kgm2).abs() / l.j_knee_kgm2 < 2e-3);
    }

    #[test]
    fn measured_lengths_replace_the_height_regressions() {
        let mut s = subject(1.75, 75.0);
        s.shank_length_m = Some(0.40);
        s.foot_length_m = Some(0.25);
        let a = SegmentEstimate::winter(&s);
        assert_eq!(a.shank_length_m, 0.40);
        assert_eq!(a.foot_length_m, 0.25);
        assert!((a.shank_com_m - 0.433 * 0.40).abs() < 1e-15);
    }

    #[test]
    fn the_routes_disagree_on_the_shank_inertia_by_up_to_about_half() {
        let s = subject(1.75, 75.0);
        let (a, b) = (SegmentEstimate::winter(&s), SegmentEstimate::zatsiorsky(&s));
        let ratio = a.shank_inertia_kgm2 / b.shank_inertia_kgm2;
        assert!((1.0..1.6).contains(&ratio), "{ratio}");
        assert!(a.foot_inertia_kgm2 < 0.05 * a.inertia_about_knee_kgm2());
    }
}
