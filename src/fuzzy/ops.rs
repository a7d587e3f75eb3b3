//! The operators of an inference: AND (t-norm), OR (s-norm), implication, aggregation,
//! defuzzification, and the fixed grid a Mamdani output is defuzzified on.
//!
//! Owns: each operator's formula and its MATLAB / fuzzylite / TOML spelling. Must not allocate.
//! Degrees are in `[0, 1]` (aggregation by `sum` may exceed 1, as in MATLAB).

use std::fmt;

/// Number of grid points of a Mamdani output universe unless configured (models.md §4: a fixed
/// grid of 201 points, for determinism; MATLAB's `evalfis` default is 101).
pub const DEFAULT_GRID_POINTS: usize = 201;

/// Resolution fuzzylite 6 uses when an FLL integral defuzzifier gives none
/// (`IntegralDefuzzifier::defaultResolution`).
pub const FLL_DEFAULT_RESOLUTION: usize = 100;

/// Fewest grid points accepted (a centroid needs at least two samples).
pub const MIN_GRID_POINTS: usize = 2;

/// Most grid points accepted; bounds the memory of the precomputed output tables.
pub const MAX_GRID_POINTS: usize = 100_001;

/// The t-norm that joins the antecedents of an AND rule.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AndMethod {
    /// `min` (MATLAB default; the controllers, models.md §4).
    #[default]
    Min,
    /// `prod` (the plant models, models.md §3.3).
    Prod,
}

/// The s-norm that joins the antecedents of an OR rule.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum OrMethod {
    /// `max`.
    #[default]
    Max,
    /// `probor`: `a + b - a b` (fuzzylite `AlgebraicSum`).
    ProbOr,
}

/// How a rule's firing strength shapes its Mamdani consequent.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Implication {
    /// `min`: clip.
    #[default]
    Min,
    /// `prod`: scale.
    Prod,
}

/// How the implied consequents of one Mamdani output are combined.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Aggregation {
    /// `max`.
    #[default]
    Max,
    /// `sum` (unbounded, MATLAB's `sum`; fuzzylite `UnboundedSum`).
    Sum,
    /// `probor` (fuzzylite `AlgebraicSum`).
    ProbOr,
}

/// Defuzzification of a Mamdani output over its grid.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum IntegralDefuzz {
    /// Centre of gravity: `sum(x mu) / sum(mu)` over the grid (MATLAB's discrete form).
    #[default]
    Centroid,
    /// The first grid point where the running sum of `mu` reaches half the total (MATLAB).
    Bisector,
    /// Mean of the grid points where `mu` is maximal.
    Mom,
    /// Smallest grid point where `mu` is maximal.
    Som,
    /// Largest grid point where `mu` is maximal.
    Lom,
}

/// Combination of a Sugeno output's rule consequents.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum WeightedDefuzz {
    /// `sum(w z) / sum(w)` (models.md §4).
    #[default]
    WtAver,
    /// `sum(w z)`.
    WtSum,
}

/// Where the samples of a grid sit in the output universe `[lo, hi]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum GridPlacement {
    /// `points` samples from `lo` to `hi` inclusive (MATLAB's `linspace`).
    #[default]
    Endpoints,
    /// The midpoints of `points` equal cells (fuzzylite's integral defuzzifiers, where the
    /// FLL "resolution" is the number of cells).
    Midpoints,
}

/// The fixed sampling of a Mamdani output universe.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Grid {
    /// Number of samples.
    pub points: usize,
    /// Where they sit.
    pub placement: GridPlacement,
}

impl Default for Grid {
    fn default() -> Self {
        Self {
            points: DEFAULT_GRID_POINTS,
            placement: GridPlacement::Endpoints,
        }
    }
}

impl Grid {
    /// The `i`-th sample of `[lo, hi]` (`i < points`).
    #[must_use]
    pub fn x(&self, lo: f64, hi: f64, i: usize) -> f64 {
        let n = self.points as f64;
        let i = i as f64;
        match self.placement {
            GridPlacement::Endpoints => {
                if self.points < 2 {
                    0.5 * (lo + hi)
                } else {
                    // Rounding of lo + i·step can overshoot hi by an ulp: the samples (and so
                    // every defuzzified value) must stay inside the output range.
                    (lo + i * ((hi - lo) / (n - 1.0))).min(hi)
                }
            }
            GridPlacement::Midpoints => (lo + (i + 0.5) * ((hi - lo) / n)).min(hi),
        }
    }

    /// Distance between neighbouring samples of `[lo, hi]`.
    #[must_use]
    pub fn step(&self, lo: f64, hi: f64) -> f64 {
        match self.placement {
            GridPlacement::Endpoints => (hi - lo) / (self.points.max(2) as f64 - 1.0),
            GridPlacement::Midpoints => (hi - lo) / self.points.max(1) as f64,
        }
    }
}

impl AndMethod {
    /// Join two degrees.
    #[inline]
    #[must_use]
    pub fn apply(self, a: f64, b: f64) -> f64 {
        match self {
            AndMethod::Min => a.min(b),
            AndMethod::Prod => a * b,
        }
    }
    /// MATLAB spelling.
    #[must_use]
    pub fn matlab_name(self) -> &'static str {
        match self {
            AndMethod::Min => "min",
            AndMethod::Prod => "prod",
        }
    }
    /// fuzzylite spelling.
    #[must_use]
    pub fn fll_name(self) -> &'static str {
        match self {
            AndMethod::Min => "Minimum",
            AndMethod::Prod => "AlgebraicProduct",
        }
    }
    /// From the MATLAB (and TOML) spelling.
    #[must_use]
    pub fn from_matlab(s: &str) -> Option<Self> {
        match s {
            "min" => Some(AndMethod::Min),
            "prod" => Some(AndMethod::Prod),
            _ => None,
        }
    }
    /// From the fuzzylite spelling.
    #[must_use]
    pub fn from_fll(s: &str) -> Option<Self> {
        match s {
            "Minimum" => Some(AndMethod::Min),
            "AlgebraicProduct" => Some(AndMethod::Prod),
            _ => None,
        }
    }
}

impl OrMethod {
    /// Join two degrees.
    #[inline]
    #[must_use]
    pub fn apply(self, a: f64, b: f64) -> f64 {
        match self {
            OrMethod::Max => a.max(b),
            OrMethod::ProbOr => a + b - a * b,
        }
    }
    /// MATLAB spelling.
    #[must_use]
    pub fn matlab_name(self) -> &'static str {
        match self {
            OrMethod::Max => "max",
            OrMethod::ProbOr => "probor",
        }
    }
    /// fuzzylite spelling.
    #[must_use]
    pub fn fll_name(self) -> &'static str {
        match self {
            OrMethod::Max => "Maximum",
            OrMethod::ProbOr => "AlgebraicSum",
        }
    }
    /// From the MATLAB (and TOML) spelling.
    #[must_use]
    pub fn from_matlab(s: &str) -> Option<Self> {
        match s {
            "max" => Some(OrMethod::Max),
            "probor" => Some(OrMethod::ProbOr),
            _ => None,
        }
    }
    /// From the fuzzylite spelling.
    #[must_use]
    pub fn from_fll(s: &str) -> Option<Self> {
        match s {
            "Maximum" => Some(OrMethod::Max),
            "AlgebraicSum" => Some(OrMethod::ProbOr),
            _ => None,
        }
    }
}

impl Implication {
    /// Shape a consequent degree `mu` by the firing strength `w`.
    #[inline]
    #[must_use]
    pub fn apply(self, w: f64, mu: f64) -> f64 {
        match self {
            Implication::Min => w.min(mu),
            Implication::Prod => w * mu,
        }
    }
    /// MATLAB spelling.
    #[must_use]
    pub fn matlab_name(self) -> &'static str {
        match self {
            Implication::Min => "min",
            Implication::Prod => "prod",
        }
    }
    /// fuzzylite spelling.
    #[must_use]
    pub fn fll_name(self) -> &'static str {
        match self {
            Implication::Min => "Minimum",
            Implication::Prod => "AlgebraicProduct",
        }
    }
    /// From the MATLAB (and TOML) spelling.
    #[must_use]
    pub fn from_matlab(s: &str) -> Option<Self> {
        match s {
            "min" => Some(Implication::Min),
            "prod" => Some(Implication::Prod),
            _ => None,
        }
    }
    /// From the fuzzylite spelling.
    #[must_use]
    pub fn from_fll(s: &str) -> Option<Self> {
        match s {
            "Minimum" => Some(Implication::Min),
            "AlgebraicProduct" => Some(Implication::Prod),
            _ => None,
        }
    }
}

impl Aggregation {
    /// Combine the running aggregate `acc` with one implied degree `v`.
    #[inline]
    #[must_use]
    pub fn apply(self, acc: f64, v: f64) -> f64 {
        match self {
            Aggregation::Max => acc.max(v),
            Aggregation::Sum => acc + v,
            Aggregation::ProbOr => acc + v - acc * v,
        }
    }
    /// MATLAB spelling.
    #[must_use]
    pub fn matlab_name(self) -> &'static str {
        match self {
            Aggregation::Max => "max",
            Aggregation::Sum => "sum",
            Aggregation::ProbOr => "probor",
        }
    }
    /// fuzzylite spelling.
    #[must_use]
    pub fn fll_name(self) -> &'static str {
        match self {
            Aggregation::Max => "Maximum",
            Aggregation::Sum => "UnboundedSum",
            Aggregation::ProbOr => "AlgebraicSum",
        }
    }
    /// From the MATLAB (and TOML) spelling.
    #[must_use]
    pub fn from_matlab(s: &str) -> Option<Self> {
        match s {
            "max" => Some(Aggregation::Max),
            "sum" => Some(Aggregation::Sum),
            "probor" => Some(Aggregation::ProbOr),
            _ => None,
        }
    }
    /// From the fuzzylite spelling.
    #[must_use]
    pub fn from_fll(s: &str) -> Option<Self> {
        match s {
            "Maximum" => Some(Aggregation::Max),
            "UnboundedSum" => Some(Aggregation::Sum),
            "AlgebraicSum" => Some(Aggregation::ProbOr),
            _ => None,
        }
    }
}

impl IntegralDefuzz {
    /// MATLAB spelling.
    #[must_use]
    pub fn matlab_name(self) -> &'static str {
        match self {
            IntegralDefuzz::Centroid => "centroid",
            IntegralDefuzz::Bisector => "bisector",
            IntegralDefuzz::Mom => "mom",
            IntegralDefuzz::Som => "som",
            IntegralDefuzz::Lom => "lom",
        }
    }
    /// fuzzylite spelling.
    #[must_use]
    pub fn fll_name(self) -> &'static str {
        match self {
            IntegralDefuzz::Centroid => "Centroid",
            IntegralDefuzz::Bisector => "Bisector",
            IntegralDefuzz::Mom => "MeanOfMaximum",
            IntegralDefuzz::Som => "SmallestOfMaximum",
            IntegralDefuzz::Lom => "LargestOfMaximum",
        }
    }
    /// From the MATLAB (and TOML) spelling.
    #[must_use]
    pub fn from_matlab(s: &str) -> Option<Self> {
        match s {
            "centroid" => Some(IntegralDefuzz::Centroid),
            "bisector" => Some(IntegralDefuzz::Bisector),
            "mom" => Some(IntegralDefuzz::Mom),
            "som" => Some(IntegralDefuzz::Som),
            "lom" => Some(IntegralDefuzz::Lom),
            _ => None,
        }
    }
    /// From the fuzzylite spelling.
    #[must_use]
    pub fn from_fll(s: &str) -> Option<Self> {
        match s {
            "Centroid" => Some(IntegralDefuzz::Centroid),
            "Bisector" => Some(IntegralDefuzz::Bisector),
            "MeanOfMaximum" => Some(IntegralDefuzz::Mom),
            "SmallestOfMaximum" => Some(IntegralDefuzz::Som),
            "LargestOfMaximum" => Some(IntegralDefuzz::Lom),
            _ => None,
        }
    }
}

impl WeightedDefuzz {
    /// MATLAB spelling.
    #[must_use]
    pub fn matlab_name(self) -> &'static str {
        match self {
            WeightedDefuzz::WtAver => "wtaver",
            WeightedDefuzz::WtSum => "wtsum",
        }
    }
    /// fuzzylite spelling.
    #[must_use]
    pub fn fll_name(self) -> &'static str {
        match self {
            WeightedDefuzz::WtAver => "WeightedAverage",
            WeightedDefuzz::WtSum => "WeightedSum",
        }
    }
    /// From the MATLAB (and TOML) spelling.
    #[must_use]
    pub fn from_matlab(s: &str) -> Option<Self> {
        match s {
            "wtaver" => Some(WeightedDefuzz::WtAver),
            "wtsum" => Some(WeightedDefuzz::WtSum),
            _ => None,
        }
    }
    /// From the fuzzylite spelling.
    #[must_use]
    pub fn from_fll(s: &str) -> Option<Self> {
        match s {
            "WeightedAverage" => Some(WeightedDefuzz::WtAver),
            "WeightedSum" => Some(WeightedDefuzz::WtSum),
            _ => None,
        }
    }
}

impl fmt::Display for Grid {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.placement {
            GridPlacement::Endpoints => write!(f, "{} points incl. ends", self.points),
            GridPlacement::Midpoints => write!(f, "{} cell midpoints", self.points),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn endpoint_grid_spans_the_universe_inclusively() {
        let g = Grid::default();
        assert_eq!(g.x(-1.0, 1.0, 0), -1.0);
        assert_eq!(g.x(-1.0, 1.0, 200), 1.0);
        assert!((g.x(-1.0, 1.0, 100)).abs() < 1e-15);
        assert!((g.step(-1.0, 1.0) - 0.01).abs() < 1e-15);
    }

    #[test]
    fn midpoint_grid_matches_fuzzylite_sampling() {
        let g = Grid {
            points: 200,
            placement: GridPlacement::Midpoints,
        };
        assert!((g.x(0.0, 1.0, 0) - 0.0025).abs() < 1e-15);
        assert!((g.x(0.0, 1.0, 199) - 0.9975).abs() < 1e-15);
        assert!((g.step(0.0, 1.0) - 0.005).abs() < 1e-15);
    }

    #[test]
    fn norms_have_their_identities() {
        for a in [0.0, 0.3, 1.0] {
            assert_eq!(AndMethod::Min.apply(a, 1.0), a);
            assert_eq!(AndMethod::Prod.apply(a, 1.0), a);
            assert_eq!(OrMethod::Max.apply(a, 0.0), a);
            assert_eq!(OrMethod::ProbOr.apply(a, 0.0), a);
            assert_eq!(Aggregation::Sum.apply(0.0, a), a);
            assert_eq!(Aggregation::ProbOr.apply(0.0, a), a);
        }
        assert!((OrMethod::ProbOr.apply(0.5, 0.5) - 0.75).abs() < 1e-15);
    }

    #[test]
    fn spellings_round_trip() {
        for m in [AndMethod::Min, AndMethod::Prod] {
            assert_eq!(AndMethod::from_matlab(m.matlab_name()), Some(m));
            assert_eq!(AndMethod::from_fll(m.fll_name()), Some(m));
        }
        for m in [Aggregation::Max, Aggregation::Sum, Aggregation::ProbOr] {
            assert_eq!(Aggregation::from_matlab(m.matlab_name()), Some(m));
            assert_eq!(Aggregation::from_fll(m.fll_name()), Some(m));
        }
        for d in [
            IntegralDefuzz::Centroid,
            IntegralDefuzz::Bisector,
            IntegralDefuzz::Mom,
            IntegralDefuzz::Som,
            IntegralDefuzz::Lom,
        ] {
            assert_eq!(IntegralDefuzz::from_matlab(d.matlab_name()), Some(d));
            assert_eq!(IntegralDefuzz::from_fll(d.fll_name()), Some(d));
        }
        for d in [WeightedDefuzz::WtAver, WeightedDefuzz::WtSum] {
            assert_eq!(WeightedDefuzz::from_matlab(d.matlab_name()), Some(d));
            assert_eq!(WeightedDefuzz::from_fll(d.fll_name()), Some(d));
        }
    }
}
