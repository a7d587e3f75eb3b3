//! Building a [`Fis`] in code: variables, triangular partitions with shoulders, single rules and
//! whole grid rule tables with weights; [`FisBuilder::build`] validates everything once and
//! derives the flat evaluation tables.
//!
//! Owns: validation of a system's structure and the precomputation (Mamdani output MFs sampled
//! on their grid). The importers (`.fis`, `.fll`, TOML) all go through this builder, so every
//! system obeys the same rules. Allocates freely: it runs at start-up, never per tick.
//!
//! The c2c controller's default FLC (models.md §6.3) in a few lines:
//!
//! ```
//! use fesd::fuzzy::{FisBuilder, FisScratch, WeightedDefuzz};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! const NAMES: [&str; 5] = ["NB", "NS", "Z", "PS", "PB"];
//! const CENTRES: [f64; 5] = [-1.0, -0.5, 0.0, 0.5, 1.0];
//! // rows: e = NB..PB, columns: de = NB..PB; entries index the output singletons
//! const TABLE: [usize; 25] = [
//!     0, 0, 0, 1, 2,
//!     0, 1, 1, 2, 3,
//!     1, 1, 2, 3, 3,
//!     1, 2, 3, 3, 4,
//!     2, 3, 4, 4, 4,
//! ];
//! let mut b = FisBuilder::new("c2c");
//! let e = b.input_partition("e", (-1.0, 1.0), &NAMES, &CENTRES);
//! let de = b.input_partition("de", (-1.0, 1.0), &NAMES, &CENTRES);
//! let du = b.singleton_output("du", (-1.0, 1.0), &NAMES, &CENTRES, WeightedDefuzz::WtAver);
//! b.fallback(du, 0.0);
//! b.grid_rules(e, de, du, &TABLE, None);
//! let fis = b.build()?;
//! let mut scratch = FisScratch::new(&fis);
//! let mut out = [0.0];
//! let status = fis.eval(&[1.0, 1.0], &mut out, &mut scratch)?;
//! assert_eq!(out[0], 1.0);
//! assert!(!status.any_fallback());
//! # Ok(()) }
//! ```

use super::error::{BuildSite, FisBuildError, FisBuildErrorKind};
use super::mf::Mf;
use super::ops::{
    Aggregation, AndMethod, Grid, Implication, IntegralDefuzz, MAX_GRID_POINTS, MIN_GRID_POINTS,
    OrMethod, WeightedDefuzz,
};
use super::system::{
    Clause, Connective, Fis, InputVar, MAX_RULES, MAX_TERMS, MAX_VARIABLES, OutputMethod,
    OutputShape, OutputVar, Rule, Tables, Term, is_pruned,
};

/// Handle of an input added to a [`FisBuilder`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct InputId(pub usize);

/// Handle of an output added to a [`FisBuilder`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct OutputId(pub usize);

/// Membership functions of a triangular partition of unity over ordered `centres`: triangles
/// between neighbours, with shoulders at both ends that saturate at 1 outside the outermost
/// centres (`trapmf [-inf -inf c0 c1]`, `trapmf [c(n-2) c(n-1) inf inf]`; models.md §4).
///
/// # Errors
/// Fewer than two centres, or centres that are not finite and strictly increasing.
pub fn triangular_partition(centres: &[f64]) -> Result<Vec<Mf>, FisBuildErrorKind> {
    if centres.len() < 2 {
        return Err(FisBuildErrorKind::BadPartition {
            reason: "needs at least two centres",
        });
    }
    if centres.iter().any(|c| !c.is_finite()) {
        return Err(FisBuildErrorKind::BadPartition {
            reason: "centres must be finite",
        });
    }
    if centres.windows(2).any(|w| w[0] >= w[1]) {
        return Err(FisBuildErrorKind::BadPartition {
            reason: "centres must be strictly increasing",
        });
    }
    let n = centres.len();
    Ok((0..n)
        .map(|i| {
            if i == 0 {
                Mf::Trap {
                    a: f64::NEG_INFINITY,
                    b: f64::NEG_INFINITY,
                    c: centres[0],
                    d: centres[1],
                }
            } else if i == n - 1 {
                Mf::Trap {
                    a: centres[n - 2],
                    b: centres[n - 1],
                    c: f64::INFINITY,
                    d: f64::INFINITY,
                }
            } else {
                Mf::Tri {
                    a: centres[i - 1],
                    b: centres[i],
                    c: centres[i + 1],
                }
            }
        })
        .collect())
}

/// Assembles a [`Fis`]. Methods never fail; the first problem is reported by [`Self::build`].
#[derive(Debug, Clone)]
#[must_use]
pub struct FisBuilder {
    name: String,
    and: AndMethod,
    or: OrMethod,
    imp: Implication,
    inputs: Vec<InputVar>,
    outputs: Vec<OutputVar>,
    fallback_set: Vec<bool>,
    rules: Vec<Rule>,
    pending: Option<FisBuildError>,
}

impl FisBuilder {
    /// An empty system called `name` with AND = min, OR = max, implication = min.
    pub fn new(name: impl Into<String>) -> Self {
        Self {
            name: name.into(),
            and: AndMethod::Min,
            or: OrMethod::Max,
            imp: Implication::Min,
            inputs: Vec::new(),
            outputs: Vec::new(),
            fallback_set: Vec::new(),
            rules: Vec::new(),
            pending: None,
        }
    }

    /// Set the AND method.
    pub fn and_method(&mut self, m: AndMethod) -> &mut Self {
        self.and = m;
        self
    }

    /// Set the OR method.
    pub fn or_method(&mut self, m: OrMethod) -> &mut Self {
        self.or = m;
        self
    }

    /// Set the implication of Mamdani outputs.
    pub fn implication(&mut self, m: Implication) -> &mut Self {
        self.imp = m;
        self
    }

    fn note(&mut self, site: BuildSite, place: String, kind: FisBuildErrorKind) {
        if self.pending.is_none() {
            self.pending = Some(FisBuildError { site, place, kind });
        }
    }

    /// Add an input with universe `range = (lo, hi)` and the given terms.
    pub fn input(
        &mut self,
        name: impl Into<String>,
        range: (f64, f64),
        terms: Vec<Term<Mf>>,
    ) -> InputId {
        self.inputs.push(InputVar {
            name: name.into(),
            lo: range.0,
            hi: range.1,
            terms,
        });
        InputId(self.inputs.len() - 1)
    }

    /// Add an input whose terms are the [`triangular_partition`] of `centres`, named `names`.
    pub fn input_partition(
        &mut self,
        name: impl Into<String>,
        range: (f64, f64),
        names: &[&str],
        centres: &[f64],
    ) -> InputId {
        let name = name.into();
        let index = self.inputs.len();
        let terms = match triangular_partition(centres) {
            Ok(mfs) => {
                if names.len() != mfs.len() {
                    self.note(
                        BuildSite::Input(index),
                        format!("input '{name}'"),
                        FisBuildErrorKind::BadPartition {
                            reason: "needs as many names as centres",
                        },
                    );
                }
                names
                    .iter()
                    .zip(mfs)
                    .map(|(n, mf)| Term::new(*n, mf))
                    .collect()
            }
            Err(kind) => {
                self.note(BuildSite::Input(index), format!("input '{name}'"), kind);
                Vec::new()
            }
        };
        self.input(name, range, terms)
    }

    fn push_output(&mut self, out: OutputVar) -> OutputId {
        self.outputs.push(out);
        self.fallback_set.push(false);
        OutputId(self.outputs.len() - 1)
    }

    /// Add a Mamdani output. Its fallback is the middle of its range until [`Self::fallback`].
    pub fn mamdani_output(
        &mut self,
        name: impl Into<String>,
        range: (f64, f64),
        terms: Vec<Term<Mf>>,
        aggregation: Aggregation,
        defuzz: IntegralDefuzz,
        grid: Grid,
    ) -> OutputId {
        self.push_output(OutputVar {
            name: name.into(),
            lo: range.0,
            hi: range.1,
            terms: terms
                .into_iter()
                .map(|t| Term::new(t.name, OutputShape::Mf(t.shape)))
                .collect(),
            method: OutputMethod::Mamdani {
                aggregation,
                defuzz,
                grid,
            },
            fallback: f64::NAN,
            clamp: false,
        })
    }

    /// Add a Sugeno output with constant and/or linear terms. Its fallback is the middle of its
    /// range until [`Self::fallback`].
    pub fn sugeno_output(
        &mut self,
        name: impl Into<String>,
        range: (f64, f64),
        terms: Vec<Term<OutputShape>>,
        defuzz: WeightedDefuzz,
    ) -> OutputId {
        self.push_output(OutputVar {
            name: name.into(),
            lo: range.0,
            hi: range.1,
            terms,
            method: OutputMethod::Sugeno { defuzz },
            fallback: f64::NAN,
            clamp: false,
        })
    }

    /// Add a Sugeno order-0 output whose terms are the constants `values`, named `names`.
    pub fn singleton_output(
        &mut self,
        name: impl Into<String>,
        range: (f64, f64),
        names: &[&str],
        values: &[f64],
        defuzz: WeightedDefuzz,
    ) -> OutputId {
        let name = name.into();
        if names.len() != values.len() {
            self.note(
                BuildSite::Output(self.outputs.len()),
                format!("output '{name}'"),
                FisBuildErrorKind::TableSize {
                    expected: values.len(),
                    found: names.len(),
                },
            );
        }
        let terms = names
            .iter()
            .zip(values)
            .map(|(n, v)| Term::new(*n, OutputShape::Constant(*v)))
            .collect();
        self.sugeno_output(name, range, terms, defuzz)
    }

    /// Set the value output `o` takes when no rule fires (models.md §4: 0 for both
    /// controllers). NaN is accepted (fuzzylite's `default: nan`) but never wise on a live path.
    pub fn fallback(&mut self, o: OutputId, value: f64) -> &mut Self {
        if let Some(out) = self.outputs.get_mut(o.0) {
            out.fallback = value;
            self.fallback_set[o.0] = true;
        }
        self
    }

    /// Clamp output `o` to its range (off by default, as in MATLAB).
    pub fn clamp_output(&mut self, o: OutputId, clamp: bool) -> &mut Self {
        if let Some(out) = self.outputs.get_mut(o.0) {
            out.clamp = clamp;
        }
        self
    }

    /// Add one rule: one clause per input, one per output.
    pub fn rule(&mut self, rule: Rule) -> &mut Self {
        self.rules.push(rule);
        self
    }

    /// Add a full grid of AND rules over inputs `rows` x `cols`: cell `(i, j)` (row-major in
    /// `terms`, one row per term of `rows`) says "if rows is term i and cols is term j then
    /// `out` is term `terms[i * cols + j]`" (0-based), with weight `weights[i * cols + j]`
    /// (1 when `None`). Other inputs and outputs are don't-care.
    pub fn grid_rules(
        &mut self,
        rows: InputId,
        cols: InputId,
        out: OutputId,
        terms: &[usize],
        weights: Option<&[f64]>,
    ) -> &mut Self {
        let (Some(r), Some(c)) = (self.inputs.get(rows.0), self.inputs.get(cols.0)) else {
            self.note(
                BuildSite::System,
                String::new(),
                FisBuildErrorKind::RuleArity {
                    what: "inputs of the rule table",
                    expected: self.inputs.len(),
                    found: rows.0.max(cols.0) + 1,
                },
            );
            return self;
        };
        let (nr, nc) = (r.terms.len(), c.terms.len());
        let expected = nr * nc;
        let place = format!("rule table {} x {}", r.name, c.name);
        if terms.len() != expected {
            self.note(
                BuildSite::System,
                place,
                FisBuildErrorKind::TableSize {
                    expected,
                    found: terms.len(),
                },
            );
            return self;
        }
        if let Some(w) = weights
            && w.len() != expected
        {
            self.note(
                BuildSite::System,
                place,
                FisBuildErrorKind::TableSize {
                    expected,
                    found: w.len(),
                },
            );
            return self;
        }
        for i in 0..nr {
            for j in 0..nc {
                let k = i * nc + j;
                let mut when = vec![Clause::Any; self.inputs.len()];
                when[rows.0] = Clause::Is(i);
                when[cols.0] = Clause::Is(j);
                let mut then = vec![Clause::Any; self.outputs.len()];
                if let Some(slot) = then.get_mut(out.0) {
                    *slot = Clause::Is(terms[k]);
                }
                self.rules.push(Rule {
                    when,
                    then,
                    weight: weights.map_or(1.0, |w| w[k]),
                    connective: Connective::And,
                });
            }
        }
        self
    }

    /// Validate and build the system.
    ///
    /// # Errors
    /// The first structural problem, with where it is.
    pub fn build(mut self) -> Result<Fis, FisBuildError> {
        if let Some(e) = self.pending.take() {
            return Err(e);
        }
        for (o, set) in self.outputs.iter_mut().zip(&self.fallback_set) {
            if !set {
                // MATLAB's rule when nothing fires: the middle of the output range.
                o.fallback = 0.5 * (o.lo + o.hi);
            }
        }
        validate(&self)?;
        let tables = derive_tables(&self.inputs, &self.outputs, &self.rules);
        Ok(Fis {
            name: self.name,
            and: self.and,
            or: self.or,
            imp: self.imp,
            inputs: self.inputs,
            outputs: self.outputs,
            rules: self.rules,
            tables,
        })
    }
}

fn err(site: BuildSite, place: String, kind: FisBuildErrorKind) -> Result<(), FisBuildError> {
    Err(FisBuildError { site, place, kind })
}

fn check_range(site: BuildSite, place: &str, lo: f64, hi: f64) -> Result<(), FisBuildError> {
    if !(lo.is_finite() && hi.is_finite() && lo < hi) {
        return err(
            site,
            place.to_string(),
            FisBuildErrorKind::BadRange { lo, hi },
        );
    }
    Ok(())
}

fn check_names<'a>(
    names: impl Iterator<Item = &'a str>,
    site: impl Fn(usize) -> BuildSite,
    place: impl Fn(usize) -> String,
) -> Result<(), FisBuildError> {
    let mut seen: Vec<&str> = Vec::new();
    for (i, n) in names.enumerate() {
        if n.trim().is_empty() {
            return err(site(i), place(i), FisBuildErrorKind::EmptyName);
        }
        if seen.contains(&n) {
            return err(
                site(i),
                place(i),
                FisBuildErrorKind::DuplicateName {
                    name: n.to_string(),
                },
            );
        }
        seen.push(n);
    }
    Ok(())
}

fn validate(b: &FisBuilder) -> Result<(), FisBuildError> {
    let sys = || String::new();
    if b.inputs.is_empty() {
        return err(BuildSite::System, sys(), FisBuildErrorKind::NoInputs);
    }
    if b.outputs.is_empty() {
        return err(BuildSite::System, sys(), FisBuildErrorKind::NoOutputs);
    }
    for (what, n) in [("inputs", b.inputs.len()), ("outputs", b.outputs.len())] {
        if n > MAX_VARIABLES {
            return err(
                BuildSite::System,
                sys(),
                FisBuildErrorKind::TooMany {
                    what,
                    max: MAX_VARIABLES,
                    found: n,
                },
            );
        }
    }
    // Names are unique across inputs and outputs: fuzzylite rules refer to them by name.
    let all = b
        .inputs
        .iter()
        .map(|v| v.name.as_str())
        .chain(b.outputs.iter().map(|v| v.name.as_str()));
    let n_in = b.inputs.len();
    check_names(
        all,
        |i| {
            if i < n_in {
                BuildSite::Input(i)
            } else {
                BuildSite::Output(i - n_in)
            }
        },
        |i| {
            if i < n_in {
                format!("input {}", i + 1)
            } else {
                format!("output {}", i - n_in + 1)
            }
        },
    )?;
    for (i, v) in b.inputs.iter().enumerate() {
        let place = format!("input '{}'", v.name);
        check_range(BuildSite::Input(i), &place, v.lo, v.hi)?;
        check_terms(v.terms.len(), BuildSite::Input(i), &place)?;
        check_names(
            v.terms.iter().map(|t| t.name.as_str()),
            |t| BuildSite::InputTerm(i, t),
            |t| format!("{place}, term {}", t + 1),
        )?;
        for (t, term) in v.terms.iter().enumerate() {
            if let Err(e) = term.shape.validate() {
                return err(
                    BuildSite::InputTerm(i, t),
                    format!("{place}, term '{}'", term.name),
                    FisBuildErrorKind::Mf(e),
                );
            }
        }
    }
    for (o, v) in b.outputs.iter().enumerate() {
        let place = format!("output '{}'", v.name);
        check_range(BuildSite::Output(o), &place, v.lo, v.hi)?;
        check_terms(v.terms.len(), BuildSite::Output(o), &place)?;
        check_names(
            v.terms.iter().map(|t| t.name.as_str()),
            |t| BuildSite::OutputTerm(o, t),
            |t| format!("{place}, term {}", t + 1),
        )?;
        if v.fallback.is_infinite() {
            return err(
                BuildSite::Output(o),
                place,
                FisBuildErrorKind::Fallback { value: v.fallback },
            );
        }
        let mamdani = matches!(v.method, OutputMethod::Mamdani { .. });
        if let OutputMethod::Mamdani { grid, .. } = v.method
            && !(MIN_GRID_POINTS..=MAX_GRID_POINTS).contains(&grid.points)
        {
            return err(
                BuildSite::Output(o),
                place,
                FisBuildErrorKind::Grid {
                    points: grid.points,
                },
            );
        }
        for (t, term) in v.terms.iter().enumerate() {
            let site = BuildSite::OutputTerm(o, t);
            let tplace = || format!("{place}, term '{}'", term.name);
            match (&term.shape, mamdani) {
                (OutputShape::Mf(mf), true) => {
                    if let Err(e) = mf.validate() {
                        return err(site, tplace(), FisBuildErrorKind::Mf(e));
                    }
                }
                (OutputShape::Constant(c), false) => {
                    if !c.is_finite() {
                        return err(
                            site,
                            tplace(),
                            FisBuildErrorKind::BadCoefficient { value: *c },
                        );
                    }
                }
                (OutputShape::Linear(k), false) => {
                    if k.len() != n_in + 1 {
                        return err(
                            site,
                            tplace(),
                            FisBuildErrorKind::LinearArity {
                                expected: n_in + 1,
                                found: k.len(),
                            },
                        );
                    }
                    if let Some(bad) = k.iter().find(|c| !c.is_finite()) {
                        return err(
                            site,
                            tplace(),
                            FisBuildErrorKind::BadCoefficient { value: *bad },
                        );
                    }
                }
                (_, true) => {
                    return err(
                        site,
                        tplace(),
                        FisBuildErrorKind::TermKind {
                            expected: "a membership function for a Mamdani output",
                        },
                    );
                }
                (OutputShape::Mf(_), false) => {
                    return err(
                        site,
                        tplace(),
                        FisBuildErrorKind::TermKind {
                            expected: "a constant or linear term for a Sugeno output",
                        },
                    );
                }
            }
        }
    }
    if b.rules.is_empty() {
        return err(BuildSite::System, sys(), FisBuildErrorKind::NoRules);
    }
    if b.rules.len() > MAX_RULES {
        return err(
            BuildSite::System,
            sys(),
            FisBuildErrorKind::TooMany {
                what: "rules",
                max: MAX_RULES,
                found: b.rules.len(),
            },
        );
    }
    for (r, rule) in b.rules.iter().enumerate() {
        check_rule(b, r, rule)?;
    }
    Ok(())
}

fn check_terms(n: usize, site: BuildSite, place: &str) -> Result<(), FisBuildError> {
    if n == 0 {
        return err(site, place.to_string(), FisBuildErrorKind::NoTerms);
    }
    if n > MAX_TERMS {
        return err(
            site,
            place.to_string(),
            FisBuildErrorKind::TooMany {
                what: "terms",
                max: MAX_TERMS,
                found: n,
            },
        );
    }
    Ok(())
}

fn check_rule(b: &FisBuilder, r: usize, rule: &Rule) -> Result<(), FisBuildError> {
    let site = BuildSite::Rule(r);
    let place = || format!("rule {}", r + 1);
    for (what, expected, found) in [
        ("antecedents", b.inputs.len(), rule.when.len()),
        ("consequents", b.outputs.len(), rule.then.len()),
    ] {
        if expected != found {
            return err(
                site,
                place(),
                FisBuildErrorKind::RuleArity {
                    what,
                    expected,
                    found,
                },
            );
        }
    }
    if !(0.0..=1.0).contains(&rule.weight) {
        return err(
            site,
            place(),
            FisBuildErrorKind::Weight {
                weight: rule.weight,
            },
        );
    }
    let index_ok = |name: &str, count: usize, c: Clause| -> Result<(), FisBuildError> {
        if let Clause::Is(k) | Clause::IsNot(k) = c
            && k >= count
        {
            return err(
                site,
                place(),
                FisBuildErrorKind::TermIndex {
                    variable: name.to_string(),
                    index: k + 1,
                    count,
                },
            );
        }
        Ok(())
    };
    for (v, c) in b.inputs.iter().zip(&rule.when) {
        index_ok(&v.name, v.terms.len(), *c)?;
    }
    let mut any = false;
    for (v, c) in b.outputs.iter().zip(&rule.then) {
        index_ok(&v.name, v.terms.len(), *c)?;
        if matches!(c, Clause::IsNot(_)) && matches!(v.method, OutputMethod::Sugeno { .. }) {
            return err(site, place(), FisBuildErrorKind::NegatedSugeno);
        }
        any |= *c != Clause::Any;
    }
    if !any {
        return err(site, place(), FisBuildErrorKind::NoConsequent);
    }
    Ok(())
}

fn code(c: Clause) -> i16 {
    // Term indices are below MAX_TERMS (validated), so the code fits.
    i16::try_from(c.matlab_code()).unwrap_or(0)
}

pub(crate) fn derive_tables(inputs: &[InputVar], outputs: &[OutputVar], rules: &[Rule]) -> Tables {
    let mut t = Tables::default();
    for v in inputs {
        t.in_off.push(t.in_mfs.len());
        t.in_mfs.extend(v.terms.iter().map(|term| term.shape));
    }
    t.in_off.push(t.in_mfs.len());
    let mut n_terms = 0;
    for v in outputs {
        t.out_off.push(n_terms);
        n_terms += v.terms.len();
        t.grid_off.push(t.grid_x.len());
        let grid = match v.method {
            OutputMethod::Mamdani { grid, .. } => Some(grid),
            OutputMethod::Sugeno { .. } => None,
        };
        let xs_start = t.grid_x.len();
        if let Some(g) = grid {
            t.grid_x.extend((0..g.points).map(|i| g.x(v.lo, v.hi, i)));
            t.max_grid = t.max_grid.max(g.points);
        }
        for term in &v.terms {
            t.term_mu_off.push(t.term_mu.len());
            if let OutputShape::Mf(mf) = term.shape {
                let xs = &t.grid_x[xs_start..];
                let sampled: Vec<f64> = xs.iter().map(|&x| mf.eval(x)).collect();
                t.term_mu.extend(sampled);
            }
        }
    }
    t.out_off.push(n_terms);
    t.grid_off.push(t.grid_x.len());
    for (r, rule) in rules.iter().enumerate() {
        t.ante.extend(rule.when.iter().map(|c| code(*c)));
        t.cons.extend(rule.then.iter().map(|c| code(*c)));
        t.weights.push(rule.weight);
        t.conn.push(rule.connective);
        if !is_pruned(rule.weight) {
            t.active.push(r);
        }
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tiny() -> FisBuilder {
        let mut b = FisBuilder::new("t");
        let x = b.input_partition("x", (0.0, 1.0), &["lo", "hi"], &[0.0, 1.0]);
        let y = b.singleton_output(
            "y",
            (0.0, 1.0),
            &["a", "b"],
            &[0.0, 1.0],
            WeightedDefuzz::WtAver,
        );
        b.rule(Rule {
            when: vec![Clause::Is(0)],
            then: vec![Clause::Is(0)],
            weight: 1.0,
            connective: Connective::And,
        });
        let _ = (x, y);
        b
    }

    #[test]
    fn partition_has_shoulders_and_sums_to_one() {
        let mfs = triangular_partition(&[-1.0, -0.5, 0.0, 0.5, 1.0]).expect("valid");
        assert_eq!(mfs.len(), 5);
        for i in -300..=300 {
            let x = f64::from(i) / 100.0;
            let s: f64 = mfs.iter().map(|m| m.eval(x)).sum();
            assert!((s - 1.0).abs() < 1e-12, "sum at {x} is {s}");
        }
        assert_eq!(mfs[0].eval(-5.0), 1.0);
        assert_eq!(mfs[4].eval(5.0), 1.0);
    }

    #[test]
    fn partition_rejects_unordered_or_short_centres() {
        assert!(triangular_partition(&[0.0]).is_err());
        assert!(triangular_partition(&[0.0, 0.0]).is_err());
        assert!(triangular_partition(&[1.0, 0.0]).is_err());
        assert!(triangular_partition(&[0.0, f64::NAN]).is_err());
    }

    #[test]
    fn unset_fallback_is_the_middle_of_the_range_and_set_one_is_kept() {
        let fis = tiny().build().expect("valid");
        assert_eq!(fis.outputs()[0].fallback, 0.5);
        let mut b = tiny();
        b.fallback(OutputId(0), 0.0);
        assert_eq!(b.build().expect("valid").outputs()[0].fallback, 0.0);
    }

    #[test]
    fn structural_errors_name_their_place() {
        let mut b = tiny();
        b.rule(Rule {
            when: vec![Clause::Is(2)],
            then: vec![Clause::Is(0)],
            weight: 1.0,
            connective: Connective::And,
        });
        let e = b.build().expect_err("term 3 does not exist");
        assert_eq!(e.site, BuildSite::Rule(1));
        assert_eq!(
            e.to_string(),
            "rule 2: 'x' has no term 3 (expected 1..=2, or 0 for none)"
        );

        let mut b = tiny();
        b.rule(Rule {
            when: vec![Clause::Is(0)],
            then: vec![Clause::IsNot(0)],
            weight: 1.0,
            connective: Connective::And,
        });
        assert_eq!(
            b.build().expect_err("negated").kind,
            FisBuildErrorKind::NegatedSugeno
        );

        let mut b = tiny();
        b.input(
            "x",
            (0.0, 1.0),
            vec![Term::new(
                "a",
                Mf::Tri {
                    a: 0.0,
                    b: 0.5,
                    c: 1.0,
                },
            )],
        );
        assert!(matches!(
            b.build().expect_err("duplicate").kind,
            FisBuildErrorKind::DuplicateName { .. }
        ));

        let mut b = FisBuilder::new("r");
        b.input(
            "x",
            (1.0, 1.0),
            vec![Term::new(
                "a",
                Mf::Tri {
                    a: 0.0,
                    b: 0.5,
                    c: 1.0,
                },
            )],
        );
        b.singleton_output("y", (0.0, 1.0), &["a"], &[0.0], WeightedDefuzz::WtAver);
        assert!(matches!(
            b.build().expect_err("empty range").kind,
            FisBuildErrorKind::BadRange { .. }
        ));
    }

    #[test]
    fn grid_rules_check_the_table_size() {
        let mut b = FisBuilder::new("g");
        let x = b.input_partition("x", (0.0, 1.0), &["a", "b"], &[0.0, 1.0]);
        let y = b.input_partition("y", (0.0, 1.0), &["a", "b"], &[0.0, 1.0]);
        let z = b.singleton_output("z", (0.0, 1.0), &["a"], &[0.0], WeightedDefuzz::WtAver);
        b.grid_rules(x, y, z, &[0, 0, 0], None);
        assert_eq!(
            b.build().expect_err("3 != 4").kind,
            FisBuildErrorKind::TableSize {
                expected: 4,
                found: 3
            }
        );
    }

    #[test]
    fn pruned_rules_are_kept_but_not_active() {
        let mut b = FisBuilder::new("g");
        let x = b.input_partition("x", (0.0, 1.0), &["a", "b"], &[0.0, 1.0]);
        let y = b.input_partition("y", (0.0, 1.0), &["a", "b"], &[0.0, 1.0]);
        let z = b.singleton_output("z", (0.0, 1.0), &["a"], &[0.0], WeightedDefuzz::WtAver);
        b.grid_rules(x, y, z, &[0, 0, 0, 0], Some(&[1.0, 0.04, 0.05, 0.0]));
        let fis = b.build().expect("valid");
        assert_eq!(fis.rule_count(), 4);
        assert_eq!(fis.pruned_count(), 2);
        assert_eq!(fis.active_rule_count(), 2);
        assert!(fis.is_pruned(1) && fis.is_pruned(3) && !fis.is_pruned(2));
    }
}
