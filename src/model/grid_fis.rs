//! The plants' own two-input grid FIS (models.md §3.3–3.4, conventions of §4): each input has
//! a triangular partition given by its ordered centres (shoulders at both ends), every cell of
//! the grid is one rule with a consequent singleton and a weight, AND is the product, and the
//! output is the Sugeno order-0 weighted average Σ w·μ·y / Σ w·μ.
//!
//! With all weights 1 this is bilinear interpolation of the table, linear in the consequents,
//! which identification exploits. At most 2 × 2 cells fire for any input, so evaluation costs a
//! few multiplications: it allocates nothing and takes no lock. It deliberately does not depend
//! on the general engine of `crate::fuzzy` (the plant needs this fast, and identification maps
//! genes straight onto the table); a cross-check against that engine belongs in the tests.
//! Inputs and outputs are in the caller's units (deg, deg/s, normalised moment).

/// Rules with a weight below this are pruned: skipped and counted (models.md §4).
pub const PRUNE_BELOW: f64 = 0.05;

/// Why a partition or table is unusable.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum GridFisError {
    /// Centres must be finite and strictly increasing.
    #[error("membership-function centres must be finite and strictly increasing")]
    Unordered,
    /// The universe must be finite with min < max.
    #[error("the input universe must be finite with min < max")]
    BadUniverse,
}

/// A triangular partition of one input: MF i peaks at `centres[i]` and reaches 0 at its
/// neighbours' centres; the outermost MFs are shoulders (1 beyond their centre).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Partition<const N: usize> {
    centres: [f64; N],
    min: f64,
    max: f64,
}

impl<const N: usize> Partition<N> {
    /// A partition with `centres` over the universe `[min, max]` (inputs are clamped to it).
    pub fn new(centres: [f64; N], min: f64, max: f64) -> Result<Self, GridFisError> {
        if !(min.is_finite() && max.is_finite() && min < max) {
            return Err(GridFisError::BadUniverse);
        }
        if centres.iter().any(|c| !c.is_finite()) || centres.windows(2).any(|w| w[0] >= w[1]) {
            return Err(GridFisError::Unordered);
        }
        Ok(Self { centres, min, max })
    }

    /// The MF centres.
    #[must_use]
    pub fn centres(&self) -> &[f64; N] {
        &self.centres
    }

    /// The universe `(min, max)`.
    #[must_use]
    pub fn universe(&self) -> (f64, f64) {
        (self.min, self.max)
    }

    /// The firing MFs of `x`: index `i` and the degrees of MF `i` and MF `i + 1` (the second is
    /// 0 when only one MF fires; the two sum to 1).
    #[inline]
    #[must_use]
    pub fn fire(&self, x: f64) -> (usize, f64, f64) {
        let x = x.clamp(self.min, self.max);
        if N == 1 || x <= self.centres[0] {
            return (0, 1.0, 0.0);
        }
        if x >= self.centres[N - 1] {
            return (N - 1, 1.0, 0.0);
        }
        let mut i = 0;
        while i + 2 < N && x >= self.centres[i + 1] {
            i += 1;
        }
        let s = (x - self.centres[i]) / (self.centres[i + 1] - self.centres[i]);
        (i, 1.0 - s, s)
    }
}

/// The result of one evaluation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FisOutput {
    /// The output (the fallback 0 when no rule fired).
    pub value: f64,
    /// False when every relevant rule was pruned and the fallback was used (§4).
    pub fired: bool,
}

/// A complete NX × NY grid rule base.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridFis<const NX: usize, const NY: usize> {
    /// Partition of the first input (table rows).
    pub x: Partition<NX>,
    /// Partition of the second input (table columns).
    pub y: Partition<NY>,
    /// Consequent singletons, `table[i][j]` for x-MF i and y-MF j.
    pub table: [[f64; NY]; NX],
    /// Rule weights in [0, 1]; below [`PRUNE_BELOW`] a rule is pruned.
    pub weights: [[f64; NY]; NX],
}

impl<const NX: usize, const NY: usize> GridFis<NX, NY> {
    /// A rule base with every weight 1.
    #[must_use]
    pub fn new(x: Partition<NX>, y: Partition<NY>, table: [[f64; NY]; NX]) -> Self {
        Self {
            x,
            y,
            table,
            weights: [[1.0; NY]; NX],
        }
    }

    /// Evaluate at `(x, y)`.
    #[inline]
    #[must_use]
    pub fn eval(&self, x: f64, y: f64) -> FisOutput {
        let (i, mx0, mx1) = self.x.fire(x);
        let (j, my0, my1) = self.y.fire(y);
        let mut num = 0.0;
        let mut den = 0.0;
        let mut cell = |ii: usize, jj: usize, mu: f64| {
            if mu > 0.0 {
                let w = self.weights[ii][jj];
                if w >= PRUNE_BELOW {
                    num += w * mu * self.table[ii][jj];
                    den += w * mu;
                }
            }
        };
        cell(i, j, mx0 * my0);
        if mx1 > 0.0 {
            cell(i + 1, j, mx1 * my0);
        }
        if my1 > 0.0 {
            cell(i, j + 1, mx0 * my1);
            if mx1 > 0.0 {
                cell(i + 1, j + 1, mx1 * my1);
            }
        }
        if den > 0.0 {
            FisOutput {
                value: num / den,
                fired: true,
            }
        } else {
            FisOutput {
                value: 0.0,
                fired: false,
            }
        }
    }

    /// Number of pruned rules (weight below [`PRUNE_BELOW`]).
    #[must_use]
    pub fn pruned(&self) -> usize {
        self.weights
            .iter()
            .flatten()
            .filter(|&&w| w < PRUNE_BELOW)
            .count()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fis() -> GridFis<3, 2> {
        let x = Partition::new([0.0, 1.0, 3.0], -1.0, 4.0).expect("ordered");
        let y = Partition::new([0.0, 10.0], 0.0, 10.0).expect("ordered");
        GridFis::new(x, y, [[0.0, 1.0], [2.0, 3.0], [4.0, 5.0]])
    }

    #[test]
    fn memberships_form_a_partition_of_unity_with_shoulders() {
        let p = Partition::new([5.0, 45.0, 90.0, 105.0, 125.0], -10.0, 140.0).expect("ok");
        assert_eq!(p.fire(-10.0), (0, 1.0, 0.0));
        assert_eq!(p.fire(200.0), (4, 1.0, 0.0));
        assert_eq!(p.fire(45.0), (1, 1.0, 0.0));
        let (i, a, b) = p.fire(100.0);
        assert_eq!(i, 2);
        assert!((a - 1.0 / 3.0).abs() < 1e-12 && (a + b - 1.0).abs() < 1e-15);
    }

    #[test]
    fn with_unit_weights_the_output_is_the_bilinear_interpolation_of_the_table() {
        let f = fis();
        assert_eq!(f.eval(1.0, 0.0).value, 2.0);
        assert!((f.eval(2.0, 5.0).value - 3.5).abs() < 1e-12);
        assert!((f.eval(0.5, 2.5).value - 1.25).abs() < 1e-12);
        assert_eq!(f.eval(-5.0, 20.0).value, 1.0, "clamped, shoulder");
    }

    #[test]
    fn weights_bias_the_average_and_fully_pruned_inputs_fall_back_to_zero() {
        let mut f = fis();
        f.weights[1][0] = 0.5;
        // Between rows 0 and 1 at y = 0: (0.5·0 + 0.5·0.5·2) / (0.5 + 0.25).
        assert!((f.eval(0.5, 0.0).value - 2.0 / 3.0).abs() < 1e-12);
        f.weights[0][0] = 0.0;
        f.weights[1][0] = 0.01;
        assert_eq!(f.pruned(), 2);
        let out = f.eval(0.5, 0.0);
        assert_eq!(
            out,
            FisOutput {
                value: 0.0,
                fired: false
            }
        );
    }

    #[test]
    fn unordered_centres_are_rejected() {
        assert_eq!(
            Partition::new([0.0, 0.0, 1.0], 0.0, 1.0).err(),
            Some(GridFisError::Unordered)
        );
        assert_eq!(
            Partition::new([0.0, 1.0], 1.0, 1.0).err(),
            Some(GridFisError::BadUniverse)
        );
    }
}
