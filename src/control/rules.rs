//! The seam between the swinging controllers and their fuzzy rule bases.
//!
//! Both fuzzy controllers evaluate a two-input, one-output rule base on normalised inputs in
//! [-1, 1]. Behind this trait sits a `fuzzy::Fis` (the built-in table or the user's `.fis` /
//! `.fll` file); tests use simple stand-ins. Implementations must not allocate in `eval`.

/// One evaluation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RuleOutput {
    /// The output value.
    pub value: f64,
    /// No rule fired (every relevant rule pruned or silent): `value` is the fallback.
    pub fallback: bool,
}

/// A two-input, one-output rule base.
pub trait RuleBase: Send {
    /// Evaluate at normalised inputs `(x1, x2)`.
    fn eval(&mut self, x1: f64, x2: f64) -> RuleOutput;
}

use crate::fuzzy::{Fis, FisScratch};

/// A [`RuleBase`] backed by a fuzzy inference system with two inputs and one output.
pub struct FisRules {
    fis: Fis,
    scratch: FisScratch,
    out: [f64; 1],
}

impl FisRules {
    /// Wrap `fis`, which must have exactly two inputs and one output (checked by the caller
    /// with [`FisRules::check_shape`]).
    #[must_use]
    pub fn new(fis: Fis) -> Self {
        let scratch = FisScratch::new(&fis);
        Self {
            fis,
            scratch,
            out: [0.0],
        }
    }

    /// `Ok` when `fis` has two inputs and one output, else what it has instead.
    pub fn check_shape(fis: &Fis) -> Result<(), String> {
        let (i, o) = (fis.inputs().len(), fis.outputs().len());
        if i == 2 && o == 1 {
            Ok(())
        } else {
            Err(format!(
                "the controller needs a rule base with 2 inputs and 1 output (found {i} inputs, {o} outputs)"
            ))
        }
    }

    /// The system evaluated.
    #[must_use]
    pub fn fis(&self) -> &Fis {
        &self.fis
    }
}

impl RuleBase for FisRules {
    fn eval(&mut self, x1: f64, x2: f64) -> RuleOutput {
        match self.fis.eval(&[x1, x2], &mut self.out, &mut self.scratch) {
            Ok(status) => RuleOutput {
                value: self.out[0],
                fallback: status.any_fallback(),
            },
            // Only a shape mismatch can fail, which `check_shape` rules out; answer "no change".
            Err(_) => RuleOutput {
                value: 0.0,
                fallback: true,
            },
        }
    }
}
