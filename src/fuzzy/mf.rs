//! Membership functions of input terms and Mamdani output terms, with MATLAB's names and
//! parameter order (`trimf [a b c]`, `gaussmf [sigma c]`, `gbellmf [a b c]`, ...).
//!
//! Owns: the formula of each shape, the validation of its parameters, and the mapping from and
//! to the MATLAB and fuzzylite spellings. Must not allocate in [`Mf::eval`] (it runs every
//! tick). Units: whatever the variable's universe is in; degrees are in `[0, 1]`.
//!
//! Invariant: a validated `Mf` returns a finite degree in `[0, 1]` for every finite `x`
//! (`gbellmf` with a negative slope is the one MATLAB shape that can exceed 1 and is rejected).
//! Shoulders are written as `trapmf [-inf -inf c d]` / `trapmf [a b inf inf]`, which saturate at
//! 1 outside the outermost centre in MATLAB, fuzzylite and here alike (models.md §4).
//! fuzzylite's `Ramp` and `Rectangle` are imported as the trapezoids they equal.

use std::fmt;

/// One membership function shape and its parameters (MATLAB order).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Mf {
    /// `trimf [a b c]`: triangle with feet `a`, `c` and peak `b` (`a <= b <= c`).
    Tri {
        /// Left foot.
        a: f64,
        /// Peak.
        b: f64,
        /// Right foot.
        c: f64,
    },
    /// `trapmf [a b c d]`: trapezoid, 1 on `[b, c]` (`a <= b <= c <= d`); `a = b = -inf` and
    /// `c = d = inf` give shoulders.
    Trap {
        /// Left foot.
        a: f64,
        /// Left shoulder.
        b: f64,
        /// Right shoulder.
        c: f64,
        /// Right foot.
        d: f64,
    },
    /// `gaussmf [sigma c]`: `exp(-(x - c)^2 / (2 sigma^2))`.
    Gauss {
        /// Standard deviation (non-zero).
        sigma: f64,
        /// Centre.
        c: f64,
    },
    /// `gauss2mf [sigma1 c1 sigma2 c2]`: left Gaussian below `c1`, right Gaussian above `c2`,
    /// their product (1 in between when `c1 <= c2`).
    Gauss2 {
        /// Left standard deviation.
        sigma1: f64,
        /// Left centre.
        c1: f64,
        /// Right standard deviation.
        sigma2: f64,
        /// Right centre.
        c2: f64,
    },
    /// `gbellmf [a b c]`: `1 / (1 + |(x - c) / a|^(2b))`.
    Bell {
        /// Half width (non-zero).
        a: f64,
        /// Slope exponent (non-negative).
        b: f64,
        /// Centre.
        c: f64,
    },
    /// `sigmf [a c]`: `1 / (1 + exp(-a (x - c)))`.
    Sig {
        /// Slope.
        a: f64,
        /// Inflection point.
        c: f64,
    },
    /// `dsigmf [a1 c1 a2 c2]`: `|sig(a1, c1) - sig(a2, c2)|`.
    DSig {
        /// First slope.
        a1: f64,
        /// First inflection.
        c1: f64,
        /// Second slope.
        a2: f64,
        /// Second inflection.
        c2: f64,
    },
    /// `psigmf [a1 c1 a2 c2]`: `sig(a1, c1) * sig(a2, c2)`.
    PSig {
        /// First slope.
        a1: f64,
        /// First inflection.
        c1: f64,
        /// Second slope.
        a2: f64,
        /// Second inflection.
        c2: f64,
    },
    /// `zmf [a b]`: spline falling from 1 at `a` to 0 at `b` (`a <= b`).
    Z {
        /// Where the fall starts.
        a: f64,
        /// Where it reaches 0.
        b: f64,
    },
    /// `smf [a b]`: spline rising from 0 at `a` to 1 at `b` (`a <= b`).
    S {
        /// Where the rise starts.
        a: f64,
        /// Where it reaches 1.
        b: f64,
    },
    /// `pimf [a b c d]`: `smf [a b] * zmf [c d]` (`a <= b <= c <= d`).
    Pi {
        /// Left foot.
        a: f64,
        /// Left shoulder.
        b: f64,
        /// Right shoulder.
        c: f64,
        /// Right foot.
        d: f64,
    },
}

/// The MATLAB names this module knows, for error messages.
pub const MATLAB_MF_NAMES: &str =
    "trimf, trapmf, gaussmf, gauss2mf, gbellmf, sigmf, dsigmf, psigmf, zmf, smf, pimf";

/// The fuzzylite names this module knows, for error messages.
pub const FLL_MF_NAMES: &str = "Triangle, Trapezoid, Gaussian, GaussianProduct, Bell, Sigmoid, \
     SigmoidDifference, SigmoidProduct, ZShape, SShape, PiShape, Ramp, Rectangle";

/// Why a membership function's parameters are unusable.
#[derive(Debug, Clone, PartialEq)]
pub struct MfError {
    /// The MATLAB name of the shape.
    pub mf: &'static str,
    /// The parameters as given (MATLAB order).
    pub params: Vec<f64>,
    /// What the shape requires.
    pub reason: &'static str,
}

/// Parameters an [`MfError`] shows before it abbreviates, so that an error about a list of
/// millions of numbers stays one readable line (the count is still given).
const MF_ERROR_PARAMS_SHOWN: usize = 8;

impl fmt::Display for MfError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} [", self.mf)?;
        for (i, p) in self.params.iter().take(MF_ERROR_PARAMS_SHOWN).enumerate() {
            if i > 0 {
                f.write_str(" ")?;
            }
            write!(f, "{p}")?;
        }
        if self.params.len() > MF_ERROR_PARAMS_SHOWN {
            write!(f, " … ({} parameters in all)", self.params.len())?;
        }
        write!(f, "] is invalid: {}", self.reason)
    }
}

#[inline]
fn sigmoid(a: f64, c: f64, x: f64) -> f64 {
    1.0 / (1.0 + (-a * (x - c)).exp())
}

/// MATLAB's `smf`: 0 up to `a`, quadratic splines meeting at the midpoint, 1 from `b`.
#[inline]
fn s_shape(a: f64, b: f64, x: f64) -> f64 {
    if x <= a {
        0.0
    } else if x >= b {
        1.0
    } else if x <= 0.5 * (a + b) {
        let t = (x - a) / (b - a);
        2.0 * t * t
    } else {
        let t = (x - b) / (b - a);
        1.0 - 2.0 * t * t
    }
}

/// MATLAB's `zmf`: the mirror image of [`s_shape`].
#[inline]
fn z_shape(a: f64, b: f64, x: f64) -> f64 {
    if x <= a {
        1.0
    } else if x >= b {
        0.0
    } else if x <= 0.5 * (a + b) {
        let t = (x - a) / (b - a);
        1.0 - 2.0 * t * t
    } else {
        let t = (x - b) / (b - a);
        2.0 * t * t
    }
}

impl Mf {
    /// Degree of membership of `x`, in `[0, 1]` for a validated shape and finite `x`.
    ///
    /// The formulas and the treatment of the break points follow MATLAB's Fuzzy Logic
    /// Toolbox (`trimf` is 1 exactly at `b` even when `a == b`).
    #[inline]
    #[must_use]
    pub fn eval(&self, x: f64) -> f64 {
        match *self {
            Mf::Tri { a, b, c } => {
                if x == b {
                    1.0
                } else if x <= a || x >= c {
                    0.0
                } else if x < b {
                    (x - a) / (b - a)
                } else {
                    (c - x) / (c - b)
                }
            }
            Mf::Trap { a, b, c, d } => {
                // Checking `x >= b` first makes `a = b = -inf` a true shoulder.
                let left = if x >= b {
                    1.0
                } else if x < a {
                    0.0
                } else {
                    (x - a) / (b - a)
                };
                let right = if x <= c {
                    1.0
                } else if x > d {
                    0.0
                } else {
                    (d - x) / (d - c)
                };
                left.min(right)
            }
            Mf::Gauss { sigma, c } => {
                let t = (x - c) / sigma;
                (-0.5 * t * t).exp()
            }
            Mf::Gauss2 {
                sigma1,
                c1,
                sigma2,
                c2,
            } => {
                let left = if x <= c1 {
                    let t = (x - c1) / sigma1;
                    (-0.5 * t * t).exp()
                } else {
                    1.0
                };
                let right = if x >= c2 {
                    let t = (x - c2) / sigma2;
                    (-0.5 * t * t).exp()
                } else {
                    1.0
                };
                left * right
            }
            Mf::Bell { a, b, c } => {
                let t = (x - c) / a;
                let t2 = t * t;
                if t2 == 0.0 {
                    // MATLAB: 0^0 is taken as 1, so the centre has degree 1/2 when b == 0.
                    if b == 0.0 { 0.5 } else { 1.0 }
                } else {
                    1.0 / (1.0 + t2.powf(b))
                }
            }
            Mf::Sig { a, c } => sigmoid(a, c, x),
            Mf::DSig { a1, c1, a2, c2 } => (sigmoid(a1, c1, x) - sigmoid(a2, c2, x)).abs(),
            Mf::PSig { a1, c1, a2, c2 } => sigmoid(a1, c1, x) * sigmoid(a2, c2, x),
            Mf::Z { a, b } => z_shape(a, b, x),
            Mf::S { a, b } => s_shape(a, b, x),
            Mf::Pi { a, b, c, d } => s_shape(a, b, x) * z_shape(c, d, x),
        }
    }

    /// The MATLAB name of the shape (`trimf`, ...).
    #[must_use]
    pub fn matlab_name(&self) -> &'static str {
        match self {
            Mf::Tri { .. } => "trimf",
            Mf::Trap { .. } => "trapmf",
            Mf::Gauss { .. } => "gaussmf",
            Mf::Gauss2 { .. } => "gauss2mf",
            Mf::Bell { .. } => "gbellmf",
            Mf::Sig { .. } => "sigmf",
            Mf::DSig { .. } => "dsigmf",
            Mf::PSig { .. } => "psigmf",
            Mf::Z { .. } => "zmf",
            Mf::S { .. } => "smf",
            Mf::Pi { .. } => "pimf",
        }
    }

    /// The parameters in MATLAB order.
    #[must_use]
    pub fn matlab_params(&self) -> Vec<f64> {
        match *self {
            Mf::Tri { a, b, c } | Mf::Bell { a, b, c } => vec![a, b, c],
            Mf::Trap { a, b, c, d } | Mf::Pi { a, b, c, d } => vec![a, b, c, d],
            Mf::Gauss { sigma, c } => vec![sigma, c],
            Mf::Gauss2 {
                sigma1,
                c1,
                sigma2,
                c2,
            } => vec![sigma1, c1, sigma2, c2],
            Mf::Sig { a, c } => vec![a, c],
            Mf::DSig { a1, c1, a2, c2 } | Mf::PSig { a1, c1, a2, c2 } => vec![a1, c1, a2, c2],
            Mf::Z { a, b } | Mf::S { a, b } => vec![a, b],
        }
    }

    /// Build from a MATLAB name and parameter vector; `Ok(None)` when the name is unknown.
    ///
    /// # Errors
    /// The parameter count is wrong or the parameters violate the shape's constraints.
    pub fn from_matlab(name: &str, p: &[f64]) -> Result<Option<Mf>, MfError> {
        let (mf, want) = match name {
            "trimf" => ("trimf", 3),
            "trapmf" => ("trapmf", 4),
            "gaussmf" => ("gaussmf", 2),
            "gauss2mf" => ("gauss2mf", 4),
            "gbellmf" => ("gbellmf", 3),
            "sigmf" => ("sigmf", 2),
            "dsigmf" => ("dsigmf", 4),
            "psigmf" => ("psigmf", 4),
            "zmf" => ("zmf", 2),
            "smf" => ("smf", 2),
            "pimf" => ("pimf", 4),
            _ => return Ok(None),
        };
        if p.len() != want {
            return Err(MfError {
                mf,
                params: p.to_vec(),
                reason: match want {
                    2 => "expected 2 parameters",
                    3 => "expected 3 parameters",
                    _ => "expected 4 parameters",
                },
            });
        }
        let shape = match mf {
            "trimf" => Mf::Tri {
                a: p[0],
                b: p[1],
                c: p[2],
            },
            "trapmf" => Mf::Trap {
                a: p[0],
                b: p[1],
                c: p[2],
                d: p[3],
            },
            "gaussmf" => Mf::Gauss {
                sigma: p[0],
                c: p[1],
            },
            "gauss2mf" => Mf::Gauss2 {
                sigma1: p[0],
                c1: p[1],
                sigma2: p[2],
                c2: p[3],
            },
            "gbellmf" => Mf::Bell {
                a: p[0],
                b: p[1],
                c: p[2],
            },
            "sigmf" => Mf::Sig { a: p[0], c: p[1] },
            "dsigmf" => Mf::DSig {
                a1: p[0],
                c1: p[1],
                a2: p[2],
                c2: p[3],
            },
            "psigmf" => Mf::PSig {
                a1: p[0],
                c1: p[1],
                a2: p[2],
                c2: p[3],
            },
            "zmf" => Mf::Z { a: p[0], b: p[1] },
            "smf" => Mf::S { a: p[0], b: p[1] },
            _ => Mf::Pi {
                a: p[0],
                b: p[1],
                c: p[2],
                d: p[3],
            },
        };
        shape.validate()?;
        Ok(Some(shape))
    }

    /// Build from a fuzzylite term type and its parameters (fuzzylite order);
    /// `Ok(None)` when the type is not one of [`FLL_MF_NAMES`].
    ///
    /// # Errors
    /// The parameter count is wrong or the parameters violate the shape's constraints.
    pub fn from_fll(kind: &str, p: &[f64]) -> Result<Option<Mf>, MfError> {
        // Ramp and Rectangle are trapezoids with shoulders (fuzzylite's formulas exactly).
        match (kind, p) {
            ("Ramp", [start, end]) => {
                let (start, end) = (*start, *end);
                let m = if start <= end {
                    [start, end, f64::INFINITY, f64::INFINITY]
                } else {
                    [f64::NEG_INFINITY, f64::NEG_INFINITY, end, start]
                };
                return Mf::from_matlab("trapmf", &m);
            }
            ("Rectangle", [start, end]) => {
                return Mf::from_matlab("trapmf", &[*start, *start, *end, *end]);
            }
            ("Ramp" | "Rectangle", _) => {
                return Err(MfError {
                    mf: "trapmf",
                    params: p.to_vec(),
                    reason: "expected 2 parameters (term heights are not supported)",
                });
            }
            _ => {}
        }
        // fuzzylite orders parameters centre-first; map to MATLAB order.
        let (matlab, reorder): (&str, &[usize]) = match kind {
            "Triangle" => ("trimf", &[0, 1, 2]),
            "Trapezoid" => ("trapmf", &[0, 1, 2, 3]),
            "Gaussian" => ("gaussmf", &[1, 0]),
            "GaussianProduct" => ("gauss2mf", &[1, 0, 3, 2]),
            "Bell" => ("gbellmf", &[1, 2, 0]),
            "Sigmoid" => ("sigmf", &[1, 0]),
            "SigmoidDifference" => ("dsigmf", &[1, 0, 2, 3]),
            "SigmoidProduct" => ("psigmf", &[1, 0, 2, 3]),
            "ZShape" => ("zmf", &[0, 1]),
            "SShape" => ("smf", &[0, 1]),
            "PiShape" => ("pimf", &[0, 1, 2, 3]),
            _ => return Ok(None),
        };
        if p.len() != reorder.len() {
            return Err(MfError {
                mf: matlab,
                params: p.to_vec(),
                reason: match reorder.len() {
                    2 => "expected 2 parameters (term heights are not supported)",
                    3 => "expected 3 parameters (term heights are not supported)",
                    _ => "expected 4 parameters (term heights are not supported)",
                },
            });
        }
        let m: Vec<f64> = reorder.iter().map(|&i| p[i]).collect();
        Mf::from_matlab(matlab, &m)
    }

    /// The fuzzylite term type and parameters (fuzzylite order).
    #[must_use]
    pub fn fll_form(&self) -> (&'static str, Vec<f64>) {
        match *self {
            Mf::Tri { a, b, c } => ("Triangle", vec![a, b, c]),
            Mf::Trap { a, b, c, d } => ("Trapezoid", vec![a, b, c, d]),
            Mf::Gauss { sigma, c } => ("Gaussian", vec![c, sigma]),
            Mf::Gauss2 {
                sigma1,
                c1,
                sigma2,
                c2,
            } => ("GaussianProduct", vec![c1, sigma1, c2, sigma2]),
            Mf::Bell { a, b, c } => ("Bell", vec![c, a, b]),
            Mf::Sig { a, c } => ("Sigmoid", vec![c, a]),
            Mf::DSig { a1, c1, a2, c2 } => ("SigmoidDifference", vec![c1, a1, a2, c2]),
            Mf::PSig { a1, c1, a2, c2 } => ("SigmoidProduct", vec![c1, a1, a2, c2]),
            Mf::Z { a, b } => ("ZShape", vec![a, b]),
            Mf::S { a, b } => ("SShape", vec![a, b]),
            Mf::Pi { a, b, c, d } => ("PiShape", vec![a, b, c, d]),
        }
    }

    /// Check the parameters (no NaN, ordered break points, non-zero widths).
    ///
    /// # Errors
    /// Names the shape, the parameters and the violated constraint.
    pub fn validate(&self) -> Result<(), MfError> {
        let params = self.matlab_params();
        let fail = |reason| {
            Err(MfError {
                mf: self.matlab_name(),
                params: params.clone(),
                reason,
            })
        };
        if params.iter().any(|p| p.is_nan()) {
            return fail("parameters must not be NaN");
        }
        match *self {
            Mf::Tri { a, b, c } => {
                if !(a.is_finite() && b.is_finite() && c.is_finite()) {
                    return fail(
                        "parameters must be finite (use trapmf with -inf/inf for shoulders)",
                    );
                }
                if !(a <= b && b <= c) {
                    return fail("needs a <= b <= c");
                }
            }
            Mf::Trap { a, b, c, d } => {
                if !(a <= b && b <= c && c <= d) {
                    return fail("needs a <= b <= c <= d");
                }
                // Infinity is allowed only as a shoulder: a = b = -inf or c = d = inf.
                let left_ok = a.is_finite() || (a == f64::NEG_INFINITY && b == a);
                let right_ok = d.is_finite() || (d == f64::INFINITY && c == d);
                let inner_ok = (b.is_finite() || b == f64::NEG_INFINITY)
                    && (c.is_finite() || c == f64::INFINITY);
                if !(left_ok && right_ok && inner_ok) {
                    return fail(
                        "infinite break points are allowed only as shoulders (a = b = -inf or c = d = inf)",
                    );
                }
            }
            Mf::Gauss { sigma, c } => {
                if !(sigma.is_finite() && c.is_finite()) || sigma == 0.0 {
                    return fail("needs a finite, non-zero sigma and a finite centre");
                }
            }
            Mf::Gauss2 {
                sigma1,
                c1,
                sigma2,
                c2,
            } => {
                if !(sigma1.is_finite() && c1.is_finite() && sigma2.is_finite() && c2.is_finite())
                    || sigma1 == 0.0
                    || sigma2 == 0.0
                {
                    return fail("needs finite, non-zero sigmas and finite centres");
                }
            }
            Mf::Bell { a, b, c } => {
                if !(a.is_finite() && b.is_finite() && c.is_finite()) || a == 0.0 {
                    return fail("needs a finite, non-zero width a and finite b, c");
                }
                if b < 0.0 {
                    return fail("needs a non-negative slope b (a negative one inverts the bell)");
                }
            }
            Mf::Sig { a, c } => {
                if !(a.is_finite() && c.is_finite()) {
                    return fail("parameters must be finite");
                }
            }
            Mf::DSig { a1, c1, a2, c2 } | Mf::PSig { a1, c1, a2, c2 } => {
                if !(a1.is_finite() && c1.is_finite() && a2.is_finite() && c2.is_finite()) {
                    return fail("parameters must be finite");
                }
            }
            Mf::Z { a, b } | Mf::S { a, b } => {
                if !(a.is_finite() && b.is_finite()) {
                    return fail("parameters must be finite");
                }
                if a > b {
                    return fail("needs a <= b");
                }
            }
            Mf::Pi { a, b, c, d } => {
                if !(a.is_finite() && b.is_finite() && c.is_finite() && d.is_finite()) {
                    return fail("parameters must be finite");
                }
                if !(a <= b && b <= c && c <= d) {
                    return fail("needs a <= b <= c <= d");
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mf(name: &str, p: &[f64]) -> Mf {
        Mf::from_matlab(name, p)
            .expect("valid parameters")
            .expect("known name")
    }

    #[test]
    fn trimf_matches_matlab_break_points() {
        let t = mf("trimf", &[0.0, 1.0, 3.0]);
        assert_eq!(t.eval(-1.0), 0.0);
        assert_eq!(t.eval(0.0), 0.0);
        assert_eq!(t.eval(0.5), 0.5);
        assert_eq!(t.eval(1.0), 1.0);
        assert_eq!(t.eval(2.0), 0.5);
        assert_eq!(t.eval(3.0), 0.0);
        // a == b: MATLAB gives 1 at the peak and 0 left of it.
        let l = mf("trimf", &[0.0, 0.0, 1.0]);
        assert_eq!(l.eval(0.0), 1.0);
        assert_eq!(l.eval(-0.1), 0.0);
        assert_eq!(l.eval(0.25), 0.75);
    }

    #[test]
    fn trapmf_shoulders_saturate_outside_the_outermost_centre() {
        let left = mf(
            "trapmf",
            &[f64::NEG_INFINITY, f64::NEG_INFINITY, -1.0, -0.5],
        );
        assert_eq!(left.eval(-1e9), 1.0);
        assert_eq!(left.eval(-1.0), 1.0);
        assert_eq!(left.eval(-0.75), 0.5);
        assert_eq!(left.eval(0.0), 0.0);
        let right = mf("trapmf", &[0.5, 1.0, f64::INFINITY, f64::INFINITY]);
        assert_eq!(right.eval(1e9), 1.0);
        assert_eq!(right.eval(0.75), 0.5);
        assert_eq!(right.eval(0.5), 0.0);
    }

    #[test]
    fn smooth_shapes_have_their_textbook_values() {
        let g = mf("gaussmf", &[2.0, 1.0]);
        assert!((g.eval(3.0) - (-0.5f64).exp()).abs() < 1e-15);
        let b = mf("gbellmf", &[2.0, 4.0, 6.0]);
        assert_eq!(b.eval(6.0), 1.0);
        assert!((b.eval(8.0) - 0.5).abs() < 1e-15);
        let s = mf("sigmf", &[2.0, 4.0]);
        assert!((s.eval(4.0) - 0.5).abs() < 1e-15);
        let g2 = mf("gauss2mf", &[1.0, 3.0, 2.0, 5.0]);
        assert_eq!(g2.eval(4.0), 1.0);
        assert!((g2.eval(7.0) - (-0.5f64).exp()).abs() < 1e-15);
        assert!((g2.eval(2.0) - (-0.5f64).exp()).abs() < 1e-15);
        let sm = mf("smf", &[1.0, 3.0]);
        assert_eq!(sm.eval(1.0), 0.0);
        assert!((sm.eval(1.5) - 0.125).abs() < 1e-15);
        assert!((sm.eval(2.0) - 0.5).abs() < 1e-15);
        assert_eq!(sm.eval(3.0), 1.0);
        let z = mf("zmf", &[1.0, 3.0]);
        assert!((z.eval(1.5) - 0.875).abs() < 1e-15);
        let p = mf("pimf", &[0.0, 1.0, 2.0, 3.0]);
        assert_eq!(p.eval(1.5), 1.0);
        assert!((p.eval(2.5) - 0.5).abs() < 1e-15);
        let d = mf("dsigmf", &[5.0, 2.0, 5.0, 7.0]);
        assert!(d.eval(4.5) > 0.99);
        let ps = mf("psigmf", &[5.0, 2.0, -5.0, 7.0]);
        assert!(ps.eval(4.5) > 0.99 && ps.eval(0.0) < 0.01);
    }

    #[test]
    fn bad_parameters_are_rejected_with_the_constraint() {
        let e = Mf::from_matlab("trimf", &[1.0, 0.0, 2.0]).expect_err("unordered");
        assert_eq!(e.to_string(), "trimf [1 0 2] is invalid: needs a <= b <= c");
        let long = MfError {
            mf: "trimf",
            params: vec![1.0; 1000],
            reason: "expected 3 parameters",
        };
        assert_eq!(
            long.to_string(),
            "trimf [1 1 1 1 1 1 1 1 … (1000 parameters in all)] is invalid: expected 3 parameters"
        );
        assert!(Mf::from_matlab("gaussmf", &[0.0, 1.0]).is_err());
        assert!(Mf::from_matlab("gaussmf", &[1.0]).is_err());
        assert!(Mf::from_matlab("trapmf", &[f64::NEG_INFINITY, 0.0, 1.0, 2.0]).is_err());
        assert!(Mf::from_matlab("trimf", &[f64::NEG_INFINITY, 0.0, 1.0]).is_err());
        assert!(Mf::from_matlab("gbellmf", &[1.0, -2.0, 0.0]).is_err());
        assert!(Mf::from_matlab("smf", &[2.0, 1.0]).is_err());
        assert!(Mf::from_matlab("sigmf", &[f64::NAN, 1.0]).is_err());
        assert_eq!(Mf::from_matlab("rampmf", &[0.0, 1.0]), Ok(None));
    }

    #[test]
    fn fuzzylite_order_maps_to_matlab_order() {
        let cases: [(&str, &[f64], &str, &[f64]); 6] = [
            ("Gaussian", &[3.0, 0.2], "gaussmf", &[0.2, 3.0]),
            ("Bell", &[4.0, 0.25, 3.0], "gbellmf", &[0.25, 3.0, 4.0]),
            ("Sigmoid", &[0.5, -20.0], "sigmf", &[-20.0, 0.5]),
            (
                "GaussianProduct",
                &[3.5, 0.1, 3.3, 0.3],
                "gauss2mf",
                &[0.1, 3.5, 0.3, 3.3],
            ),
            (
                "SigmoidDifference",
                &[4.75, 10.0, 30.0, 5.25],
                "dsigmf",
                &[10.0, 4.75, 30.0, 5.25],
            ),
            (
                "SigmoidProduct",
                &[5.25, 20.0, -10.0, 5.75],
                "psigmf",
                &[20.0, 5.25, -10.0, 5.75],
            ),
        ];
        for (fll, fp, matlab, mp) in cases {
            let a = Mf::from_fll(fll, fp).expect("valid").expect("known");
            assert_eq!(a, mf(matlab, mp), "{fll}");
            assert_eq!(a.fll_form(), (fll, fp.to_vec()));
        }
        assert!(Mf::from_fll("Triangle", &[0.0, 1.0, 2.0, 0.5]).is_err());
        // Ramps and rectangles become trapezoids with fuzzylite's values.
        let up = Mf::from_fll("Ramp", &[1.0, 3.0])
            .expect("valid")
            .expect("known");
        assert_eq!((up.eval(0.0), up.eval(2.0), up.eval(9.0)), (0.0, 0.5, 1.0));
        let down = Mf::from_fll("Ramp", &[3.0, 1.0])
            .expect("valid")
            .expect("known");
        assert_eq!(
            (down.eval(0.0), down.eval(2.5), down.eval(9.0)),
            (1.0, 0.25, 0.0)
        );
        let r = Mf::from_fll("Rectangle", &[1.0, 2.0])
            .expect("valid")
            .expect("known");
        assert_eq!(
            (r.eval(0.9), r.eval(1.0), r.eval(2.0), r.eval(2.1)),
            (0.0, 1.0, 1.0, 0.0)
        );
    }

    #[test]
    fn validated_shapes_stay_in_the_unit_interval() {
        let shapes = [
            mf("trimf", &[0.0, 1.0, 3.0]),
            mf("trapmf", &[0.0, 1.0, 2.0, 3.0]),
            mf("gaussmf", &[-0.5, 1.0]),
            mf("gauss2mf", &[0.3, 2.0, 0.2, 1.0]),
            mf("gbellmf", &[0.5, 0.0, 1.0]),
            mf("gbellmf", &[0.5, 3.0, 1.0]),
            mf("sigmf", &[-7.0, 1.0]),
            mf("dsigmf", &[3.0, 0.0, 1.0, 2.0]),
            mf("psigmf", &[3.0, 0.0, -1.0, 2.0]),
            mf("zmf", &[1.0, 1.0]),
            mf("smf", &[0.0, 2.0]),
            mf("pimf", &[0.0, 1.0, 1.0, 3.0]),
        ];
        for s in shapes {
            for i in -400..=400 {
                let x = f64::from(i) / 100.0;
                let y = s.eval(x);
                assert!((0.0..=1.0).contains(&y), "{s:?} at {x} = {y}");
            }
        }
    }
}
