//! ZDT1 (Zitzler, Deb & Thiele 2000), the benchmark that guards the multi-objective engine
//! (`scripts/bench-moga`, `tests/optimize_zdt1.rs`): n variables on [0, 1],
//! f1 = x1, g = 1 + 9·Σ_{i≥2} x_i/(n−1), f2 = g·(1 − √(f1/g)). The true front is
//! f2 = 1 − √f1 (g = 1), whose hypervolume to (1.1, 1.1) is (0.1 + 2/3) + 0.1·1.1 ≈ 0.8767.

use super::{Gene, Problem};

/// ZDT1 with `n` variables.
#[derive(Debug, Clone)]
pub struct Zdt1 {
    genes: Vec<Gene>,
}

impl Zdt1 {
    /// ZDT1 with `n` ≥ 2 variables (the benchmark uses 30).
    #[must_use]
    pub fn new(n: usize) -> Self {
        Self {
            genes: vec![Gene::real(0.0, 1.0); n.max(2)],
        }
    }
}

impl Problem for Zdt1 {
    fn genes(&self) -> &[Gene] {
        &self.genes
    }

    fn objectives(&self) -> usize {
        2
    }

    fn evaluate(&self, x: &[f64], out: &mut [f64]) {
        let f1 = x[0];
        let g = 1.0 + 9.0 * x[1..].iter().sum::<f64>() / (x.len() - 1) as f64;
        out[0] = f1;
        out[1] = g * (1.0 - (f1 / g).sqrt());
    }
}
