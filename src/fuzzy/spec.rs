//! The inline TOML form of a fuzzy system ([`FisSpec`]), so a FIS can be written inside
//! `subject.toml` or in its own `.toml` file, and read back from an identified [`Fis`].
//!
//! Owns: the schema (serde, `deny_unknown_fields`) and its conversion to and from a `Fis`.
//! Errors carry the key path (`input[1].terms[2]`) so the config room can place them in its
//! own file; [`parse_toml`] places them itself. Runs at start-up only. Method names are
//! MATLAB's (`min`, `prod`, `probor`, `centroid`, `wtaver` ...).
//!
//! ```toml
//! name = "c2c"
//! defuzz = "wtaver"            # and = "min" (default), or = "max", implication = "min", ...
//! [[input]]
//! name = "e"
//! range = [-1.0, 1.0]
//! partition = [-1.0, -0.5, 0.0, 0.5, 1.0]     # triangles with shoulders
//! names = ["NB", "NS", "Z", "PS", "PB"]
//! [[output]]
//! name = "du"
//! range = [-1.0, 1.0]
//! singletons = [-1.0, -0.5, 0.0, 0.5, 1.0]
//! names = ["NB", "NS", "Z", "PS", "PB"]
//! fallback = 0.0
//! [[rule]]
//! if = ["NB", "-"]           # "-" = don't care, "not PS" = NOT
//! then = ["NB"]
//! weight = 0.8
//! [[table]]                  # a whole grid of AND rules
//! rows = "e"
//! cols = "de"
//! output = "du"
//! terms = [["NB", "NB", "NB", "NS", "Z"], ...]
//! weights = [[1.0, ...], ...] # optional
//! ```

use std::fmt;

use serde::{Deserialize, Serialize};
use toml::de::{DeTable, DeValue};

use super::builder::{FisBuilder, triangular_partition};
use super::error::{BuildSite, FisBuildError, FisParseError, FisParseErrorKind};
use super::matlab::FisExportError;
use super::mf::{MATLAB_MF_NAMES, Mf};
use super::ops::{
    Aggregation, AndMethod, DEFAULT_GRID_POINTS, Grid, GridPlacement, Implication, IntegralDefuzz,
    OrMethod, WeightedDefuzz,
};
use super::system::{Clause, Connective, Fis, FisKind, OutputMethod, OutputShape, Rule, Term};

/// The rule clause meaning "don't care".
pub const DONT_CARE: &str = "-";

fn default_points() -> usize {
    DEFAULT_GRID_POINTS
}

fn one() -> f64 {
    1.0
}

fn is_default<T: Default + PartialEq>(v: &T) -> bool {
    *v == T::default()
}

/// Defuzzification method of every output (its kind decides Mamdani or Sugeno).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DefuzzName {
    /// Mamdani centroid.
    Centroid,
    /// Mamdani bisector.
    Bisector,
    /// Mamdani mean of maximum.
    Mom,
    /// Mamdani smallest of maximum.
    Som,
    /// Mamdani largest of maximum.
    Lom,
    /// Sugeno weighted average.
    Wtaver,
    /// Sugeno weighted sum.
    Wtsum,
}

/// A whole fuzzy system in TOML.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FisSpec {
    /// Name of the system.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub name: String,
    /// AND method (`min` or `prod`).
    #[serde(default, skip_serializing_if = "is_default")]
    pub and: AndMethod,
    /// OR method (`max` or `probor`).
    #[serde(default, skip_serializing_if = "is_default")]
    pub or: OrMethod,
    /// Implication of Mamdani outputs (`min` or `prod`).
    #[serde(default, skip_serializing_if = "is_default")]
    pub implication: Implication,
    /// Aggregation of Mamdani outputs (`max`, `sum` or `probor`).
    #[serde(default, skip_serializing_if = "is_default")]
    pub aggregation: Aggregation,
    /// Defuzzification of every output.
    pub defuzz: DefuzzName,
    /// Grid points of Mamdani outputs (default 201).
    #[serde(default = "default_points")]
    pub points: usize,
    /// Grid placement of Mamdani outputs (`endpoints` or `midpoints`).
    #[serde(default, skip_serializing_if = "is_default")]
    pub grid: GridPlacement,
    /// The inputs, in order.
    #[serde(rename = "input")]
    pub inputs: Vec<InputSpec>,
    /// The outputs, in order.
    #[serde(rename = "output")]
    pub outputs: Vec<OutputSpec>,
    /// Single rules.
    #[serde(default, rename = "rule", skip_serializing_if = "Vec::is_empty")]
    pub rules: Vec<RuleSpec>,
    /// Grid rule tables.
    #[serde(default, rename = "table", skip_serializing_if = "Vec::is_empty")]
    pub tables: Vec<TableSpec>,
}

/// A term written out: `{ name = "NS", mf = "trimf", params = [-1, -0.5, 0] }`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TermSpec {
    /// Its name.
    pub name: String,
    /// MATLAB shape name; for Sugeno outputs `constant` or `linear`.
    pub mf: String,
    /// Parameters in MATLAB order.
    pub params: Vec<f64>,
}

/// An input: `terms`, or `partition` centres with `names`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InputSpec {
    /// Its name.
    pub name: String,
    /// Universe `[min, max]`; inputs are clamped to it.
    pub range: [f64; 2],
    /// Terms written out.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub terms: Vec<TermSpec>,
    /// Centres of a triangular partition with shoulders.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub partition: Option<Vec<f64>>,
    /// Names of the partition's terms.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub names: Vec<String>,
}

/// An output: `terms`, or `partition` (Mamdani) / `singletons` (Sugeno) with `names`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    /// Its name.
    pub name: String,
    /// Universe `[min, max]`.
    pub range: [f64; 2],
    /// Terms written out.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub terms: Vec<TermSpec>,
    /// Centres of a triangular partition (Mamdani outputs).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub partition: Option<Vec<f64>>,
    /// Constant consequents (Sugeno order 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub singletons: Option<Vec<f64>>,
    /// Names of the partition's or singletons' terms.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub names: Vec<String>,
    /// Value when no rule fires (default: the middle of the range, as MATLAB).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fallback: Option<f64>,
    /// Clamp the result to the range.
    #[serde(default, skip_serializing_if = "is_default")]
    pub clamp: bool,
}

/// One rule: `if` has one clause per input, `then` one per output (`"-"`: don't care,
/// `"not NAME"`: NOT).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RuleSpec {
    /// Antecedent clauses, in input order.
    #[serde(rename = "if")]
    pub when: Vec<String>,
    /// Consequent clauses, in output order.
    pub then: Vec<String>,
    /// Weight in `[0, 1]`.
    #[serde(default = "one")]
    pub weight: f64,
    /// `and` or `or`.
    #[serde(default, skip_serializing_if = "is_default")]
    pub connective: Connective,
}

/// A grid of AND rules: `terms[i][j]` is the consequent for row term `i` and column term `j`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TableSpec {
    /// Input along the rows.
    pub rows: String,
    /// Input along the columns.
    pub cols: String,
    /// Output of the table.
    pub output: String,
    /// Output term names, one row per term of `rows`.
    pub terms: Vec<Vec<String>>,
    /// Rule weights of the same shape (all 1 when absent).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub weights: Option<Vec<Vec<f64>>>,
}

/// One step of a key path into the TOML form.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SpecSeg {
    /// A table key.
    Key(&'static str),
    /// An array index.
    Index(usize),
}

/// What is wrong in a [`FisSpec`].
#[derive(Debug, Clone, PartialEq)]
pub enum FisSpecErrorKind {
    /// An MF type that is not known.
    UnknownMf {
        /// As written.
        found: String,
        /// What this place accepts.
        expected: &'static str,
    },
    /// A rule or table naming a variable the system does not have.
    UnknownVariable {
        /// As written.
        name: String,
    },
    /// A clause naming a term its variable does not have.
    UnknownTerm {
        /// The variable.
        variable: String,
        /// As written.
        term: String,
    },
    /// Two ways of giving the same thing, or neither.
    Terms {
        /// What the variable needs.
        expected: &'static str,
    },
    /// The assembled system is invalid.
    Build(Box<FisBuildError>),
}

impl fmt::Display for FisSpecErrorKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FisSpecErrorKind::UnknownMf { found, expected } => {
                write!(f, "unknown mf (expected {expected}, found '{found}')")
            }
            FisSpecErrorKind::UnknownVariable { name } => write!(f, "no variable named '{name}'"),
            FisSpecErrorKind::UnknownTerm { variable, term } => {
                write!(f, "variable '{variable}' has no term '{term}'")
            }
            FisSpecErrorKind::Terms { expected } => write!(f, "expected {expected}"),
            FisSpecErrorKind::Build(e) => write!(f, "{e}"),
        }
    }
}

/// An invalid [`FisSpec`], with the key path it is about.
#[derive(Debug, Clone, PartialEq)]
pub struct FisSpecError {
    /// Where, from the root of the spec.
    pub path: Vec<SpecSeg>,
    /// What.
    pub kind: FisSpecErrorKind,
}

impl FisSpecError {
    /// The path as `input[1].terms[0]`.
    #[must_use]
    pub fn dotted_path(&self) -> String {
        let mut s = String::new();
        for seg in &self.path {
            match seg {
                SpecSeg::Key(k) => {
                    if !s.is_empty() {
                        s.push('.');
                    }
                    s.push_str(k);
                }
                SpecSeg::Index(i) => s.push_str(&format!("[{i}]")),
            }
        }
        s
    }
}

impl fmt::Display for FisSpecError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let p = self.dotted_path();
        if p.is_empty() {
            write!(f, "{}", self.kind)
        } else {
            write!(f, "{p}: {}", self.kind)
        }
    }
}

impl std::error::Error for FisSpecError {}

fn at(path: Vec<SpecSeg>, kind: FisSpecErrorKind) -> FisSpecError {
    FisSpecError { path, kind }
}

fn clause(
    text: &str,
    var: &str,
    names: &[&str],
    path: Vec<SpecSeg>,
) -> Result<Clause, FisSpecError> {
    let t = text.trim();
    if t == DONT_CARE || t.is_empty() {
        return Ok(Clause::Any);
    }
    let (neg, name) = match t.strip_prefix("not ") {
        Some(rest) if !names.contains(&t) => (true, rest.trim()),
        _ => (false, t),
    };
    let Some(k) = names.iter().position(|n| *n == name) else {
        return Err(at(
            path,
            FisSpecErrorKind::UnknownTerm {
                variable: var.to_string(),
                term: name.to_string(),
            },
        ));
    };
    Ok(if neg { Clause::IsNot(k) } else { Clause::Is(k) })
}

/// Where each input's and output's terms and each rule sit in the spec, so that an error of
/// the builder (which knows only indices) is reported at its key path.
#[derive(Debug, Default)]
struct BuildKeys {
    /// The key each input's terms were given under (`terms` or `partition`).
    in_term: Vec<&'static str>,
    /// The key each output's terms were given under.
    out_term: Vec<&'static str>,
    /// The key path of every rule, rule-table cells included, in builder order.
    rules: Vec<Vec<SpecSeg>>,
}

impl BuildKeys {
    /// The builder's error `e` at its key path.
    fn locate(&self, e: FisBuildError) -> FisSpecError {
        use SpecSeg::{Index, Key};
        let path = match e.site {
            BuildSite::System => Vec::new(),
            BuildSite::Input(i) => vec![Key("input"), Index(i)],
            BuildSite::Output(o) => vec![Key("output"), Index(o)],
            BuildSite::InputTerm(i, t) => vec![
                Key("input"),
                Index(i),
                Key(self.in_term.get(i).copied().unwrap_or("terms")),
                Index(t),
            ],
            BuildSite::OutputTerm(o, t) => vec![
                Key("output"),
                Index(o),
                Key(self.out_term.get(o).copied().unwrap_or("terms")),
                Index(t),
            ],
            BuildSite::Rule(r) => self.rules.get(r).cloned().unwrap_or_default(),
        };
        at(path, FisSpecErrorKind::Build(Box::new(e)))
    }
}

impl FisSpec {
    /// Build the system.
    ///
    /// # Errors
    /// The first problem, with its key path.
    pub fn build(&self) -> Result<Fis, FisSpecError> {
        let mut b = FisBuilder::new(self.name.clone());
        b.and_method(self.and)
            .or_method(self.or)
            .implication(self.implication);
        let mut keys = BuildKeys::default();
        for (i, v) in self.inputs.iter().enumerate() {
            let path = vec![SpecSeg::Key("input"), SpecSeg::Index(i)];
            let (terms, key) = self.mf_terms(&path, &v.terms, v.partition.as_deref(), &v.names)?;
            keys.in_term.push(key);
            b.input(v.name.clone(), (v.range[0], v.range[1]), terms);
        }
        for (o, v) in self.outputs.iter().enumerate() {
            self.add_output(&mut b, &mut keys, o, v)?;
        }
        let in_names: Vec<Vec<&str>> = self
            .inputs
            .iter()
            .map(|v| self.term_names(&v.terms, &v.names))
            .collect();
        let out_names: Vec<Vec<&str>> = self
            .outputs
            .iter()
            .map(|v| self.term_names(&v.terms, &v.names))
            .collect();
        for (r, rs) in self.rules.iter().enumerate() {
            self.add_rule(&mut b, &mut keys, r, rs, &in_names, &out_names)?;
        }
        for (k, ts) in self.tables.iter().enumerate() {
            self.add_table(&mut b, &mut keys, k, ts, &in_names, &out_names)?;
        }
        b.build().map_err(|e| keys.locate(e))
    }

    /// Output `o`: Sugeno (singletons or constant/linear terms) or Mamdani (membership
    /// functions), with its fallback and clamp.
    fn add_output(
        &self,
        b: &mut FisBuilder,
        keys: &mut BuildKeys,
        o: usize,
        v: &OutputSpec,
    ) -> Result<(), FisSpecError> {
        let path = vec![SpecSeg::Key("output"), SpecSeg::Index(o)];
        let sugeno = matches!(self.defuzz, DefuzzName::Wtaver | DefuzzName::Wtsum);
        let id = if sugeno {
            let (terms, key) = Self::sugeno_terms(&path, v)?;
            keys.out_term.push(key);
            let d = if self.defuzz == DefuzzName::Wtsum {
                WeightedDefuzz::WtSum
            } else {
                WeightedDefuzz::WtAver
            };
            b.sugeno_output(v.name.clone(), (v.range[0], v.range[1]), terms, d)
        } else {
            if v.singletons.is_some() {
                return Err(at(
                    path,
                    FisSpecErrorKind::Terms {
                        expected: "terms or a partition for a Mamdani output (singletons need defuzz = \"wtaver\" or \"wtsum\")",
                    },
                ));
            }
            let (terms, key) = self.mf_terms(&path, &v.terms, v.partition.as_deref(), &v.names)?;
            keys.out_term.push(key);
            let defuzz = match self.defuzz {
                DefuzzName::Bisector => IntegralDefuzz::Bisector,
                DefuzzName::Mom => IntegralDefuzz::Mom,
                DefuzzName::Som => IntegralDefuzz::Som,
                DefuzzName::Lom => IntegralDefuzz::Lom,
                _ => IntegralDefuzz::Centroid,
            };
            b.mamdani_output(
                v.name.clone(),
                (v.range[0], v.range[1]),
                terms,
                self.aggregation,
                defuzz,
                Grid {
                    points: self.points,
                    placement: self.grid,
                },
            )
        };
        if let Some(f) = v.fallback {
            b.fallback(id, f);
        }
        b.clamp_output(id, v.clamp);
        Ok(())
    }

    /// The terms of a Sugeno output and the key they were given under.
    fn sugeno_terms(
        path: &[SpecSeg],
        v: &OutputSpec,
    ) -> Result<(Vec<Term<OutputShape>>, &'static str), FisSpecError> {
        use SpecSeg::{Index, Key};
        let path = path.to_vec();
        let mut key = "terms";
        let terms = match (&v.singletons, v.terms.is_empty(), &v.partition) {
            (_, _, Some(_)) => {
                return Err(at(
                    path,
                    FisSpecErrorKind::Terms {
                        expected: "singletons or terms for a Sugeno output (not a partition)",
                    },
                ));
            }
            (Some(values), true, None) => {
                key = "singletons";
                if values.len() != v.names.len() {
                    return Err(at(
                        path,
                        FisSpecErrorKind::Terms {
                            expected: "as many names as singletons",
                        },
                    ));
                }
                v.names
                    .iter()
                    .zip(values)
                    .map(|(n, c)| Term::new(n.clone(), OutputShape::Constant(*c)))
                    .collect()
            }
            (None, false, None) => {
                let mut terms = Vec::new();
                for (t, ts) in v.terms.iter().enumerate() {
                    let shape = match ts.mf.as_str() {
                        "constant" if ts.params.len() == 1 => OutputShape::Constant(ts.params[0]),
                        "linear" => OutputShape::Linear(ts.params.clone()),
                        _ => {
                            let mut p = path.clone();
                            p.extend([Key("terms"), Index(t), Key("mf")]);
                            return Err(at(
                                p,
                                FisSpecErrorKind::UnknownMf {
                                    found: ts.mf.clone(),
                                    expected: "'constant' (one parameter) or 'linear' for a Sugeno output",
                                },
                            ));
                        }
                    };
                    terms.push(Term::new(ts.name.clone(), shape));
                }
                terms
            }
            _ => {
                return Err(at(
                    path,
                    FisSpecErrorKind::Terms {
                        expected: "either singletons with names or terms",
                    },
                ));
            }
        };
        Ok((terms, key))
    }

    /// Rule `r` of the rule list.
    fn add_rule(
        &self,
        b: &mut FisBuilder,
        keys: &mut BuildKeys,
        r: usize,
        rs: &RuleSpec,
        in_names: &[Vec<&str>],
        out_names: &[Vec<&str>],
    ) -> Result<(), FisSpecError> {
        use SpecSeg::{Index, Key};
        let path = vec![Key("rule"), Index(r)];
        let mut when = Vec::new();
        for (i, text) in rs.when.iter().enumerate() {
            let var = self.inputs.get(i).map_or("?", |v| v.name.as_str());
            let names = in_names.get(i).map_or(&[][..], |n| n.as_slice());
            let mut p = path.clone();
            p.extend([Key("if"), Index(i)]);
            when.push(clause(text, var, names, p)?);
        }
        let mut then = Vec::new();
        for (o, text) in rs.then.iter().enumerate() {
            let var = self.outputs.get(o).map_or("?", |v| v.name.as_str());
            let names = out_names.get(o).map_or(&[][..], |n| n.as_slice());
            let mut p = path.clone();
            p.extend([Key("then"), Index(o)]);
            then.push(clause(text, var, names, p)?);
        }
        b.rule(Rule {
            when,
            then,
            weight: rs.weight,
            connective: rs.connective,
        });
        keys.rules.push(path);
        Ok(())
    }

    /// Rule table `k`: one rule per cell.
    fn add_table(
        &self,
        b: &mut FisBuilder,
        keys: &mut BuildKeys,
        k: usize,
        ts: &TableSpec,
        in_names: &[Vec<&str>],
        out_names: &[Vec<&str>],
    ) -> Result<(), FisSpecError> {
        use SpecSeg::{Index, Key};
        let path = vec![Key("table"), Index(k)];
        let find_in = |name: &str, key| {
            self.inputs
                .iter()
                .position(|v| v.name == name)
                .ok_or_else(|| {
                    let mut p = path.clone();
                    p.push(Key(key));
                    at(
                        p,
                        FisSpecErrorKind::UnknownVariable {
                            name: name.to_string(),
                        },
                    )
                })
        };
        let rows = find_in(&ts.rows, "rows")?;
        let cols = find_in(&ts.cols, "cols")?;
        let Some(out) = self.outputs.iter().position(|v| v.name == ts.output) else {
            let mut p = path.clone();
            p.push(Key("output"));
            return Err(at(
                p,
                FisSpecErrorKind::UnknownVariable {
                    name: ts.output.clone(),
                },
            ));
        };
        let (nr, nc) = (in_names[rows].len(), in_names[cols].len());
        let shape_ok = |t: usize, w: Option<&Vec<Vec<f64>>>| {
            t == nr
                && ts.terms.iter().all(|r| r.len() == nc)
                && w.is_none_or(|w| w.len() == nr && w.iter().all(|r| r.len() == nc))
        };
        if !shape_ok(ts.terms.len(), ts.weights.as_ref()) {
            return Err(at(
                path,
                FisSpecErrorKind::Build(Box::new(FisBuildError {
                    site: BuildSite::System,
                    place: format!("rule table {} x {}", ts.rows, ts.cols),
                    kind: super::error::FisBuildErrorKind::TableSize {
                        expected: nr * nc,
                        found: ts.terms.iter().map(Vec::len).sum(),
                    },
                })),
            ));
        }
        for (i, row) in ts.terms.iter().enumerate() {
            for (j, name) in row.iter().enumerate() {
                let mut p = path.clone();
                p.extend([Key("terms"), Index(i), Index(j)]);
                let c = clause(name, &ts.output, &out_names[out], p.clone())?;
                let mut when = vec![Clause::Any; self.inputs.len()];
                when[rows] = Clause::Is(i);
                when[cols] = Clause::Is(j);
                let mut then = vec![Clause::Any; self.outputs.len()];
                then[out] = c;
                let weight = ts.weights.as_ref().map_or(1.0, |w| w[i][j]);
                b.rule(Rule {
                    when,
                    then,
                    weight,
                    connective: Connective::And,
                });
                keys.rules.push(p);
            }
        }
        Ok(())
    }

    fn term_names<'a>(&self, terms: &'a [TermSpec], names: &'a [String]) -> Vec<&'a str> {
        if terms.is_empty() {
            names.iter().map(String::as_str).collect()
        } else {
            terms.iter().map(|t| t.name.as_str()).collect()
        }
    }

    fn mf_terms(
        &self,
        path: &[SpecSeg],
        terms: &[TermSpec],
        partition: Option<&[f64]>,
        names: &[String],
    ) -> Result<(Vec<Term<Mf>>, &'static str), FisSpecError> {
        use SpecSeg::{Index, Key};
        match (terms.is_empty(), partition) {
            (false, None) => {
                let mut out = Vec::new();
                for (t, ts) in terms.iter().enumerate() {
                    let mut p = path.to_vec();
                    p.extend([Key("terms"), Index(t)]);
                    let mf = match Mf::from_matlab(&ts.mf, &ts.params) {
                        Ok(Some(mf)) => mf,
                        Ok(None) => {
                            p.push(Key("mf"));
                            return Err(at(
                                p,
                                FisSpecErrorKind::UnknownMf {
                                    found: ts.mf.clone(),
                                    expected: MATLAB_MF_NAMES,
                                },
                            ));
                        }
                        Err(e) => {
                            p.push(Key("params"));
                            return Err(at(
                                p,
                                FisSpecErrorKind::Build(Box::new(FisBuildError {
                                    site: BuildSite::System,
                                    place: format!("term '{}'", ts.name),
                                    kind: super::error::FisBuildErrorKind::Mf(e),
                                })),
                            ));
                        }
                    };
                    out.push(Term::new(ts.name.clone(), mf));
                }
                Ok((out, "terms"))
            }
            (true, Some(centres)) => {
                let mut p = path.to_vec();
                p.push(Key("partition"));
                let mfs = triangular_partition(centres).map_err(|kind| {
                    at(
                        p.clone(),
                        FisSpecErrorKind::Build(Box::new(FisBuildError {
                            site: BuildSite::System,
                            place: String::new(),
                            kind,
                        })),
                    )
                })?;
                if names.len() != mfs.len() {
                    let mut p = path.to_vec();
                    p.push(Key("names"));
                    return Err(at(
                        p,
                        FisSpecErrorKind::Terms {
                            expected: "as many names as partition centres",
                        },
                    ));
                }
                Ok((
                    names
                        .iter()
                        .zip(mfs)
                        .map(|(n, mf)| Term::new(n.clone(), mf))
                        .collect(),
                    "partition",
                ))
            }
            _ => Err(at(
                path.to_vec(),
                FisSpecErrorKind::Terms {
                    expected: "either terms or a partition with names",
                },
            )),
        }
    }

    /// The TOML form of `fis` (terms and rules written out), e.g. to store an identified
    /// model in `subject.toml`.
    ///
    /// # Errors
    /// The outputs use different methods or grids (the TOML form has one set per system).
    pub fn from_fis(fis: &Fis) -> Result<FisSpec, FisExportError> {
        if fis.kind() == FisKind::Hybrid {
            return Err(FisExportError::Hybrid);
        }
        let methods: Vec<OutputMethod> = fis.outputs().iter().map(|o| o.method).collect();
        if methods.windows(2).any(|w| w[0] != w[1]) {
            return Err(FisExportError::MixedMethods {
                what: "methods or grids",
            });
        }
        let (aggregation, defuzz, grid) = match methods.first() {
            Some(OutputMethod::Mamdani {
                aggregation,
                defuzz,
                grid,
            }) => (
                *aggregation,
                match defuzz {
                    IntegralDefuzz::Centroid => DefuzzName::Centroid,
                    IntegralDefuzz::Bisector => DefuzzName::Bisector,
                    IntegralDefuzz::Mom => DefuzzName::Mom,
                    IntegralDefuzz::Som => DefuzzName::Som,
                    IntegralDefuzz::Lom => DefuzzName::Lom,
                },
                *grid,
            ),
            Some(OutputMethod::Sugeno { defuzz }) => (
                Aggregation::default(),
                match defuzz {
                    WeightedDefuzz::WtAver => DefuzzName::Wtaver,
                    WeightedDefuzz::WtSum => DefuzzName::Wtsum,
                },
                Grid::default(),
            ),
            None => (
                Aggregation::default(),
                DefuzzName::Centroid,
                Grid::default(),
            ),
        };
        let term = |name: &str, mf: &str, params: Vec<f64>| TermSpec {
            name: name.to_string(),
            mf: mf.to_string(),
            params,
        };
        let clause_text = |c: Clause, names: &[&str]| match c {
            Clause::Any => DONT_CARE.to_string(),
            Clause::Is(k) => names.get(k).copied().unwrap_or("?").to_string(),
            Clause::IsNot(k) => format!("not {}", names.get(k).copied().unwrap_or("?")),
        };
        let in_names: Vec<Vec<&str>> = fis
            .inputs()
            .iter()
            .map(|v| v.terms.iter().map(|t| t.name.as_str()).collect())
            .collect();
        let out_names: Vec<Vec<&str>> = fis
            .outputs()
            .iter()
            .map(|v| v.terms.iter().map(|t| t.name.as_str()).collect())
            .collect();
        Ok(FisSpec {
            name: fis.name().to_string(),
            and: fis.and_method(),
            or: fis.or_method(),
            implication: fis.implication(),
            aggregation,
            defuzz,
            points: grid.points,
            grid: grid.placement,
            inputs: fis
                .inputs()
                .iter()
                .map(|v| InputSpec {
                    name: v.name.clone(),
                    range: [v.lo, v.hi],
                    terms: v
                        .terms
                        .iter()
                        .map(|t| term(&t.name, t.shape.matlab_name(), t.shape.matlab_params()))
                        .collect(),
                    partition: None,
                    names: Vec::new(),
                })
                .collect(),
            outputs: fis
                .outputs()
                .iter()
                .map(|v| OutputSpec {
                    name: v.name.clone(),
                    range: [v.lo, v.hi],
                    terms: v
                        .terms
                        .iter()
                        .map(|t| match &t.shape {
                            OutputShape::Mf(mf) => {
                                term(&t.name, mf.matlab_name(), mf.matlab_params())
                            }
                            OutputShape::Constant(c) => term(&t.name, "constant", vec![*c]),
                            OutputShape::Linear(k) => term(&t.name, "linear", k.clone()),
                        })
                        .collect(),
                    partition: None,
                    singletons: None,
                    names: Vec::new(),
                    fallback: Some(v.fallback),
                    clamp: v.clamp,
                })
                .collect(),
            rules: fis
                .rules()
                .iter()
                .map(|r| RuleSpec {
                    when: r
                        .when
                        .iter()
                        .zip(&in_names)
                        .map(|(c, n)| clause_text(*c, n))
                        .collect(),
                    then: r
                        .then
                        .iter()
                        .zip(&out_names)
                        .map(|(c, n)| clause_text(*c, n))
                        .collect(),
                    weight: r.weight,
                    connective: r.connective,
                })
                .collect(),
            tables: Vec::new(),
        })
    }
}

/// Byte span of the deepest existing part of `path` in the TOML `text`.
fn span_of(text: &str, path: &[SpecSeg]) -> Option<std::ops::Range<usize>> {
    let root = DeTable::parse(text).ok()?;
    let mut best = None;
    let mut value: Option<&DeValue<'_>> = None;
    let mut table: Option<&DeTable<'_>> = Some(root.get_ref());
    for seg in path {
        match seg {
            SpecSeg::Key(k) => {
                let t = table.or_else(|| value.and_then(|v| v.as_table()))?;
                let Some((key, v)) = t.iter().find(|(key, _)| key.get_ref().as_ref() == *k) else {
                    return best;
                };
                best = Some(key.span());
                value = Some(v.get_ref());
                table = v.get_ref().as_table();
            }
            SpecSeg::Index(i) => {
                let Some(item) = value.and_then(|v| v.as_array()).and_then(|a| a.get(*i)) else {
                    return best;
                };
                best = Some(item.span());
                value = Some(item.get_ref());
                table = item.get_ref().as_table();
            }
        }
    }
    best
}

fn line_of(text: &str, pos: usize) -> usize {
    text.get(..pos.min(text.len()))
        .map_or(1, |b| b.matches('\n').count() + 1)
}

/// Parse a stand-alone TOML system file; `file` names it in errors.
///
/// # Errors
/// The first problem, as `FILE:LINE: what is wrong`.
pub fn parse_toml(text: &str, file: &str) -> Result<Fis, FisParseError> {
    let spec: FisSpec = toml::from_str(text).map_err(|e| {
        let line = e.span().map_or(1, |s| line_of(text, s.start));
        let message = e
            .message()
            .lines()
            .next()
            .unwrap_or("invalid TOML")
            .to_string();
        FisParseError::new(
            file,
            line,
            FisParseErrorKind::Syntax {
                expected: "a fuzzy system in TOML".into(),
                found: message,
            },
        )
    })?;
    spec.build().map_err(|e| {
        let line = span_of(text, &e.path).map_or(1, |s| line_of(text, s.start));
        FisParseError::new(file, line, FisParseErrorKind::Spec(Box::new(e)))
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fuzzy::FisScratch;

    const C2C: &str = r#"
name = "c2c"
defuzz = "wtaver"

[[input]]
name = "e"
range = [-1.0, 1.0]
partition = [-1.0, -0.5, 0.0, 0.5, 1.0]
names = ["NB", "NS", "Z", "PS", "PB"]

[[input]]
name = "de"
range = [-1.0, 1.0]
partition = [-1.0, -0.5, 0.0, 0.5, 1.0]
names = ["NB", "NS", "Z", "PS", "PB"]

[[output]]
name = "du"
range = [-1.0, 1.0]
singletons = [-1.0, -0.5, 0.0, 0.5, 1.0]
names = ["NB", "NS", "Z", "PS", "PB"]
fallback = 0.0

[[table]]
rows = "e"
cols = "de"
output = "du"
terms = [
  ["NB", "NB", "NB", "NS", "Z"],
  ["NB", "NS", "NS", "Z", "PS"],
  ["NS", "NS", "Z", "PS", "PS"],
  ["NS", "Z", "PS", "PS", "PB"],
  ["Z", "PS", "PB", "PB", "PB"],
]
"#;

    #[test]
    fn c2c_table_in_toml_builds_and_evaluates() {
        let fis = parse_toml(C2C, "c2c.toml").expect("valid");
        assert_eq!(fis.rule_count(), 25);
        let mut s = FisScratch::new(&fis);
        let mut out = [0.0];
        let _ = fis.eval(&[-1.0, 0.5], &mut out, &mut s).expect("fits");
        assert_eq!(out[0], -0.5);
        let _ = fis.eval(&[0.25, 0.0], &mut out, &mut s).expect("fits");
        assert!((out[0] - 0.25).abs() < 1e-15);
    }

    #[test]
    fn spec_round_trips_through_a_fis() {
        let fis = parse_toml(C2C, "c2c.toml").expect("valid");
        let spec = FisSpec::from_fis(&fis).expect("uniform");
        let text = toml::to_string(&spec).expect("serialises");
        let back = parse_toml(&text, "back.toml").expect("re-parses");
        assert_eq!(back, fis);
    }

    #[test]
    fn errors_name_the_key_and_line() {
        let bad = C2C.replace("\"PB\", \"PB\", \"PB\"]", "\"PB\", \"PB\", \"XX\"]");
        let e = parse_toml(&bad, "c.toml").expect_err("unknown term");
        assert_eq!(e.line, 33);
        assert!(
            e.to_string()
                .contains("table[0].terms[4][4]: variable 'du' has no term 'XX'"),
            "{e}"
        );
        let bad = C2C.replace("fallback = 0.0", "fallback = 0.0\ncolour = 1");
        let e = parse_toml(&bad, "c.toml").expect_err("unknown key");
        assert_eq!(e.line, 23, "{e}");
        let bad = C2C.replace("partition = [-1.0, -0.5, 0.0, 0.5, 1.0]\nnames = [\"NB\", \"NS\", \"Z\", \"PS\", \"PB\"]\n\n[[input]]\nname = \"de\"", "partition = [-1.0, 0.5, 0.0, 0.5, 1.0]\nnames = [\"NB\", \"NS\", \"Z\", \"PS\", \"PB\"]\n\n[[input]]\nname = \"de\"");
        let e = parse_toml(&bad, "c.toml").expect_err("unordered");
        assert_eq!(e.line, 8, "{e}");
    }
}
