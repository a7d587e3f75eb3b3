//! The built fuzzy system: variables, terms, rules and the flat tables evaluation reads.
//!
//! Owns: the immutable [`Fis`] and its public description types ([`InputVar`], [`OutputVar`],
//! [`Rule`] ...). A `Fis` is made only by [`super::FisBuilder::build`] (which validates
//! everything) and is never changed afterwards, so evaluation needs no checks beyond the
//! caller's buffer sizes. Must not do I/O.
//!
//! Conventions (models.md §4): rule firing is `w_r * T(mu_1, mu_2, ...)`; rules with
//! `w_r < PRUNE_WEIGHT_BELOW` are pruned (kept for display and export, skipped at run time);
//! inputs are clamped to their universe before fuzzification.

use std::fmt;

use super::mf::Mf;
use super::ops::{
    Aggregation, AndMethod, Grid, Implication, IntegralDefuzz, OrMethod, WeightedDefuzz,
};

/// Rules with a weight below this are pruned: skipped at run time and counted
/// (models.md §3.4 and §12: "a rule is pruned when w_i < 0.05").
pub const PRUNE_WEIGHT_BELOW: f64 = 0.05;

/// Most inputs or outputs of one system (status flags are 64-bit masks).
pub const MAX_VARIABLES: usize = 64;

/// Most terms of one variable (rule codes are 16-bit).
pub const MAX_TERMS: usize = 1000;

/// Most rules of one system.
pub const MAX_RULES: usize = 100_000;

/// A named term of a variable.
#[derive(Debug, Clone, PartialEq)]
pub struct Term<S> {
    /// The term's name (`NB`, `poor` ...).
    pub name: String,
    /// Its shape.
    pub shape: S,
}

impl<S> Term<S> {
    /// A term called `name` of shape `shape`.
    #[must_use]
    pub fn new(name: impl Into<String>, shape: S) -> Self {
        Self {
            name: name.into(),
            shape,
        }
    }
}

/// The shape of an output term.
#[derive(Debug, Clone, PartialEq)]
pub enum OutputShape {
    /// A membership function (Mamdani outputs).
    Mf(Mf),
    /// A constant (Sugeno order 0).
    Constant(f64),
    /// `a_1 x_1 + ... + a_n x_n + c` over the (clamped) inputs, coefficients in input order
    /// followed by the constant (Sugeno order 1; MATLAB `linear`, fuzzylite `Linear`).
    Linear(Vec<f64>),
}

/// How an output is inferred and defuzzified.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum OutputMethod {
    /// Implication, aggregation and defuzzification over a fixed grid.
    Mamdani {
        /// Aggregation of the implied consequents.
        aggregation: Aggregation,
        /// Defuzzification.
        defuzz: IntegralDefuzz,
        /// The fixed sampling of the universe.
        grid: Grid,
    },
    /// Weighted combination of constant/linear consequents.
    Sugeno {
        /// Weighted average or sum.
        defuzz: WeightedDefuzz,
    },
}

/// An input variable.
#[derive(Debug, Clone, PartialEq)]
pub struct InputVar {
    /// Its name.
    pub name: String,
    /// Lower end of the universe (inputs below are clamped to it).
    pub lo: f64,
    /// Upper end of the universe (inputs above are clamped to it).
    pub hi: f64,
    /// Its terms, in rule-index order.
    pub terms: Vec<Term<Mf>>,
}

/// An output variable.
#[derive(Debug, Clone, PartialEq)]
pub struct OutputVar {
    /// Its name.
    pub name: String,
    /// Lower end of the universe.
    pub lo: f64,
    /// Upper end of the universe.
    pub hi: f64,
    /// Its terms, in rule-index order.
    pub terms: Vec<Term<OutputShape>>,
    /// How it is computed.
    pub method: OutputMethod,
    /// The value when no rule fires (flagged in [`super::EvalStatus`]); NaN is allowed only
    /// because fuzzylite files ask for it (`default: nan`).
    pub fallback: f64,
    /// Clamp the result to `[lo, hi]` (fuzzylite `lock-range: true`; MATLAB never clamps).
    pub clamp: bool,
}

/// One antecedent or consequent of a rule (term indices 0-based).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Clause {
    /// Don't care (MATLAB `0`): the variable takes no part in the rule.
    Any,
    /// The variable is the term.
    Is(usize),
    /// The variable is not the term: `1 - mu` (MATLAB negative index).
    IsNot(usize),
}

impl Clause {
    /// The MATLAB rule code: 0 for `Any`, `k + 1` for `Is(k)`, `-(k + 1)` for `IsNot(k)`.
    #[must_use]
    pub fn matlab_code(self) -> i64 {
        match self {
            Clause::Any => 0,
            Clause::Is(k) => k as i64 + 1,
            Clause::IsNot(k) => -(k as i64 + 1),
        }
    }

    /// From a MATLAB rule code.
    #[must_use]
    pub fn from_matlab_code(code: i64) -> Self {
        match code {
            0 => Clause::Any,
            c if c > 0 => Clause::Is((c - 1) as usize),
            c => Clause::IsNot((-c - 1) as usize),
        }
    }
}

/// How the antecedents of a rule are joined.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Connective {
    /// By the system's AND method (MATLAB connection 1).
    #[default]
    And,
    /// By the system's OR method (MATLAB connection 2).
    Or,
}

/// A rule: one clause per input, one per output, a weight and a connective.
#[derive(Debug, Clone, PartialEq)]
pub struct Rule {
    /// One clause per input, in input order.
    pub when: Vec<Clause>,
    /// One clause per output, in output order (`Any` = this rule says nothing about it).
    pub then: Vec<Clause>,
    /// Weight in `[0, 1]`, multiplying the firing strength.
    pub weight: f64,
    /// AND or OR.
    pub connective: Connective,
}

/// What kind of system this is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FisKind {
    /// Every output is Mamdani.
    Mamdani,
    /// Every output is Sugeno.
    Sugeno,
    /// Some of each (fuzzylite allows it; MATLAB does not).
    Hybrid,
}

impl fmt::Display for FisKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            FisKind::Mamdani => "mamdani",
            FisKind::Sugeno => "sugeno",
            FisKind::Hybrid => "hybrid",
        })
    }
}

/// A built, immutable fuzzy inference system. Evaluate it with [`Fis::eval`].
#[derive(Debug, Clone, PartialEq)]
pub struct Fis {
    pub(super) name: String,
    pub(super) and: AndMethod,
    pub(super) or: OrMethod,
    pub(super) imp: Implication,
    pub(super) inputs: Vec<InputVar>,
    pub(super) outputs: Vec<OutputVar>,
    pub(super) rules: Vec<Rule>,
    pub(super) tables: Tables,
}

/// The flat tables evaluation reads, derived once from the description.
#[derive(Clone, PartialEq, Default)]
pub(super) struct Tables {
    /// Every input term's MF, input after input.
    pub in_mfs: Vec<Mf>,
    /// Offset of each input's first term in `in_mfs` (length inputs + 1).
    pub in_off: Vec<usize>,
    /// Offset of each output's first term in the output-term space (length outputs + 1).
    pub out_off: Vec<usize>,
    /// Offset of each output's grid in `grid_x` (length outputs + 1; empty for Sugeno).
    pub grid_off: Vec<usize>,
    /// Grid samples, output after output.
    pub grid_x: Vec<f64>,
    /// Offset of each output term's sampled MF in `term_mu` (Mamdani terms only).
    pub term_mu_off: Vec<usize>,
    /// Mamdani output MFs sampled on their output's grid.
    pub term_mu: Vec<f64>,
    /// MATLAB codes of the antecedents, rule after rule (rules x inputs).
    pub ante: Vec<i16>,
    /// MATLAB codes of the consequents, rule after rule (rules x outputs).
    pub cons: Vec<i16>,
    /// Rule weights.
    pub weights: Vec<f64>,
    /// Rule connectives.
    pub conn: Vec<Connective>,
    /// Rules that are not pruned, ascending.
    pub active: Vec<usize>,
    /// Longest grid of any output.
    pub max_grid: usize,
}

impl fmt::Debug for Tables {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        // The sampled tables are derived from the description; a summary is enough.
        f.debug_struct("Tables")
            .field("input_terms", &self.in_mfs.len())
            .field("grid_samples", &self.grid_x.len())
            .field("rules", &self.weights.len())
            .field("active", &self.active.len())
            .finish_non_exhaustive()
    }
}

impl Fis {
    /// The system's name.
    #[must_use]
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Mamdani, Sugeno or both.
    #[must_use]
    pub fn kind(&self) -> FisKind {
        let mamdani = self
            .outputs
            .iter()
            .filter(|o| matches!(o.method, OutputMethod::Mamdani { .. }))
            .count();
        if mamdani == self.outputs.len() {
            FisKind::Mamdani
        } else if mamdani == 0 {
            FisKind::Sugeno
        } else {
            FisKind::Hybrid
        }
    }

    /// The AND method.
    #[must_use]
    pub fn and_method(&self) -> AndMethod {
        self.and
    }

    /// The OR method.
    #[must_use]
    pub fn or_method(&self) -> OrMethod {
        self.or
    }

    /// The implication of Mamdani outputs.
    #[must_use]
    pub fn implication(&self) -> Implication {
        self.imp
    }

    /// The inputs, in evaluation order.
    #[must_use]
    pub fn inputs(&self) -> &[InputVar] {
        &self.inputs
    }

    /// The outputs, in evaluation order.
    #[must_use]
    pub fn outputs(&self) -> &[OutputVar] {
        &self.outputs
    }

    /// Every rule as given, pruned ones included.
    #[must_use]
    pub fn rules(&self) -> &[Rule] {
        &self.rules
    }

    /// Number of rules, pruned ones included.
    #[must_use]
    pub fn rule_count(&self) -> usize {
        self.rules.len()
    }

    /// Number of pruned rules (`weight < PRUNE_WEIGHT_BELOW`).
    #[must_use]
    pub fn pruned_count(&self) -> usize {
        self.rules.len() - self.tables.active.len()
    }

    /// Number of rules evaluated at run time.
    #[must_use]
    pub fn active_rule_count(&self) -> usize {
        self.tables.active.len()
    }

    /// True when rule `r` (0-based) is pruned.
    #[must_use]
    pub fn is_pruned(&self, r: usize) -> bool {
        self.rules.get(r).is_some_and(|rule| is_pruned(rule.weight))
    }

    /// Index of the input called `name`.
    #[must_use]
    pub fn input_index(&self, name: &str) -> Option<usize> {
        self.inputs.iter().position(|v| v.name == name)
    }

    /// Index of the output called `name`.
    #[must_use]
    pub fn output_index(&self, name: &str) -> Option<usize> {
        self.outputs.iter().position(|v| v.name == name)
    }

    /// The same system with output `output`'s fallback replaced (e.g. a controller's 0 on a
    /// file that came with MATLAB's mid-range default).
    ///
    /// # Errors
    /// `output` is out of range or `value` is infinite.
    pub fn with_fallback(
        mut self,
        output: usize,
        value: f64,
    ) -> Result<Self, super::error::FisBuildError> {
        use super::error::{BuildSite, FisBuildError, FisBuildErrorKind};
        let Some(o) = self.outputs.get_mut(output) else {
            return Err(FisBuildError {
                site: BuildSite::System,
                place: format!("output {}", output + 1),
                kind: FisBuildErrorKind::TooMany {
                    what: "outputs",
                    max: self.outputs.len(),
                    found: output + 1,
                },
            });
        };
        if value.is_infinite() {
            return Err(FisBuildError {
                site: BuildSite::Output(output),
                place: format!("output '{}'", o.name),
                kind: FisBuildErrorKind::Fallback { value },
            });
        }
        o.fallback = value;
        Ok(self)
    }

    /// The same system with every rule weight replaced, in rule order (e.g. weights tuned by
    /// `fesd tune` and stored in subject.toml). Pruning follows the new weights.
    ///
    /// # Errors
    /// The table does not have one weight per rule, or a weight is outside `[0, 1]`.
    pub fn with_rule_weights(
        mut self,
        weights: &[f64],
    ) -> Result<Self, super::error::FisBuildError> {
        use super::error::{BuildSite, FisBuildError, FisBuildErrorKind};
        if weights.len() != self.rules.len() {
            return Err(FisBuildError {
                site: BuildSite::System,
                place: String::new(),
                kind: FisBuildErrorKind::WeightCount {
                    expected: self.rules.len(),
                    found: weights.len(),
                },
            });
        }
        for (r, (rule, &w)) in self.rules.iter_mut().zip(weights).enumerate() {
            if !(w.is_finite() && (0.0..=1.0).contains(&w)) {
                return Err(FisBuildError {
                    site: BuildSite::Rule(r),
                    place: format!("rule {}", r + 1),
                    kind: FisBuildErrorKind::Weight { weight: w },
                });
            }
            rule.weight = w;
        }
        self.tables = super::builder::derive_tables(&self.inputs, &self.outputs, &self.rules);
        Ok(self)
    }

    /// Rule `r` in words, fuzzylite style:
    /// `if e is NB and ce is not PS then du is Z with 0.8`.
    #[must_use]
    pub fn rule_text(&self, r: usize) -> String {
        let Some(rule) = self.rules.get(r) else {
            return String::new();
        };
        let join = match rule.connective {
            Connective::And => " and ",
            Connective::Or => " or ",
        };
        let clause = |name: &str, terms: Vec<&str>, c: Clause| match c {
            Clause::Any => None,
            Clause::Is(k) => Some(format!("{name} is {}", terms.get(k).unwrap_or(&"?"))),
            Clause::IsNot(k) => Some(format!("{name} is not {}", terms.get(k).unwrap_or(&"?"))),
        };
        let when: Vec<String> = self
            .inputs
            .iter()
            .zip(&rule.when)
            .filter_map(|(v, c)| {
                clause(
                    &v.name,
                    v.terms.iter().map(|t| t.name.as_str()).collect(),
                    *c,
                )
            })
            .collect();
        let then: Vec<String> = self
            .outputs
            .iter()
            .zip(&rule.then)
            .filter_map(|(v, c)| {
                clause(
                    &v.name,
                    v.terms.iter().map(|t| t.name.as_str()).collect(),
                    *c,
                )
            })
            .collect();
        let when = if when.is_empty() {
            "always".to_string()
        } else {
            format!("if {}", when.join(join))
        };
        let mut s = format!("{when} then {}", then.join(" and "));
        if rule.weight != 1.0 {
            s.push_str(&format!(" with {}", rule.weight));
        }
        s
    }
}

/// True when a rule of weight `w` is pruned.
#[inline]
#[must_use]
pub fn is_pruned(w: f64) -> bool {
    w < PRUNE_WEIGHT_BELOW
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matlab_codes_round_trip() {
        for c in [Clause::Any, Clause::Is(0), Clause::Is(4), Clause::IsNot(2)] {
            assert_eq!(Clause::from_matlab_code(c.matlab_code()), c);
        }
        assert_eq!(Clause::IsNot(0).matlab_code(), -1);
    }

    #[test]
    fn pruning_threshold_is_exclusive() {
        assert!(is_pruned(0.049_999));
        assert!(!is_pruned(PRUNE_WEIGHT_BELOW));
        assert!(is_pruned(0.0));
    }
}
