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
