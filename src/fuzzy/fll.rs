//! fuzzylite FLL files (the fuzzylite 6 language): `Engine:`, `InputVariable:`,
//! `OutputVariable:` and `RuleBlock:` blocks of `key: value` lines, rules
//! `if x is A and y is not B then z is C with 0.8`.
//!
//! Owns: the FLL grammar and the mapping of fuzzylite names onto this engine. Errors are one
//! line `FILE:LINE: ...`; no input may panic. Runs at start-up only.
//!
//! Semantics kept from fuzzylite 6: an integral defuzzifier's resolution is its number of
//! cells, sampled at the cell midpoints (default 100); `default:` is the fallback (NaN
//! allowed); output `lock-range: true` clamps the result; weighted defuzzifiers ignore the
//! aggregation (as fuzzylite 6 does; pyfuzzylite 8 instead aggregates repeated terms).
//! Differences: inputs are always clamped to their range (models.md §4), whatever
//! `lock-range` says. Rejected with a clear message: disabled blocks, `lock-previous: true`,
//! hedges other than `not`, `not` in a consequent, parentheses or mixed `and`/`or` in one
//! rule, a variable twice in one rule, term types beyond [`super::FLL_MF_NAMES`], `Constant` and `Linear`, activation
//! methods other than `General`, operators MATLAB does not have.

use super::builder::FisBuilder;
use super::error::{BuildSite, FisBuildError, FisParseError, FisParseErrorKind};
use super::mf::{FLL_MF_NAMES, Mf};
use super::ops::{
    Aggregation, AndMethod, FLL_DEFAULT_RESOLUTION, Grid, GridPlacement, Implication,
    IntegralDefuzz, OrMethod, WeightedDefuzz,
};
use super::system::{Clause, Connective, Fis, OutputShape, Rule, Term};
use super::text::{decode, found, number, numbered_lines};

const BLOCKS: &str = "Engine, InputVariable, OutputVariable, RuleBlock";
const ENGINE_KEYS: &str = "description";
const INPUT_KEYS: &str = "enabled, range, lock-range, term, description";
const OUTPUT_KEYS: &str = "enabled, range, lock-range, aggregation, defuzzifier, default, \
     lock-previous, term, description";
const BLOCK_KEYS: &str =
    "enabled, conjunction, disjunction, implication, activation, rule, description";
const HEDGES: [&str; 6] = ["any", "very", "somewhat", "seldom", "extremely", "not"];

struct RawTerm {
    name: String,
    kind: String,
    params: Vec<f64>,
    line: usize,
}

#[derive(Clone, Copy)]
enum DefuzzSpec {
    Integral(IntegralDefuzz, usize),
    Weighted(WeightedDefuzz),
}

struct RawVar {
    name: String,
    line: usize,
    range: Option<((f64, f64), usize)>,
    lock_range: bool,
    terms: Vec<RawTerm>,
    aggregation: Option<(Option<Aggregation>, usize)>,
    defuzz: Option<(DefuzzSpec, usize)>,
    default: Option<f64>,
    seen: Vec<&'static str>,
}

impl RawVar {
    fn new(name: &str, line: usize) -> Self {
        Self {
            name: name.to_string(),
            line,
            range: None,
            lock_range: false,
            terms: Vec::new(),
            aggregation: None,
            defuzz: None,
            default: None,
            seen: Vec::new(),
        }
    }
}

#[derive(Default)]
struct RawBlock {
    line: usize,
    conj: Option<(AndMethod, usize)>,
    disj: Option<(OrMethod, usize)>,
    imp: Option<(Implication, usize)>,
    rules: Vec<(String, usize)>,
    seen: Vec<&'static str>,
}

enum Current {
    None,
    Engine,
    Input(usize),
    Output(usize),
    Block(usize),
}

struct Parser<'f> {
    file: &'f str,
    engine: Option<(String, usize)>,
    inputs: Vec<RawVar>,
    outputs: Vec<RawVar>,
    blocks: Vec<RawBlock>,
}

/// Parse the text of a fuzzylite `.fll` file; `file` names it in errors.
///
/// # Errors
/// The first problem, as `FILE:LINE: what is wrong (expected X, found Y)`.
pub fn parse_fll(text: &str, file: &str) -> Result<Fis, FisParseError> {
    let mut p = Parser {
        file,
        engine: None,
        inputs: Vec::new(),
        outputs: Vec::new(),
        blocks: Vec::new(),
    };
    p.read(text)?;
    p.build()
}

/// Parse the bytes of a fuzzylite `.fll` file (checks that they are text first).
///
/// # Errors
/// As [`parse_fll`], plus [`FisParseErrorKind::NotText`].
pub fn parse_fll_bytes(bytes: &[u8], file: &str) -> Result<Fis, FisParseError> {
    parse_fll(decode(bytes, file)?, file)
}

fn boolean(v: &str) -> Option<bool> {
    match v {
        "true" => Some(true),
        "false" => Some(false),
        _ => None,
    }
}

/// Fold one block's operator into the system's: the clashing line when they differ.
fn merge<T: PartialEq + Copy>(
    acc: &mut Option<(T, usize)>,
    mine: Option<(T, usize)>,
) -> Option<usize> {
    match (mine, *acc) {
        (Some((m, line)), Some((t, _))) if m != t => Some(line),
        (Some(m), None) => {
            *acc = Some(m);
            None
        }
        _ => None,
    }
}

fn known_key(key: &str, list: &'static str) -> Option<&'static str> {
    list.split(", ").find(|k| *k == key)
}

impl Parser<'_> {
    fn err(&self, line: usize, kind: FisParseErrorKind) -> FisParseError {
        FisParseError::new(self.file, line, kind)
    }

    fn bad(&self, line: usize, key: &str, expected: &'static str, v: &str) -> FisParseError {
        self.err(
            line,
            FisParseErrorKind::BadValue {
                key: key.to_string(),
                expected,
                found: found(v),
            },
        )
    }

    fn read(&mut self, text: &str) -> Result<(), FisParseError> {
        let mut cur = Current::None;
        let mut any = false;
        for (n, raw) in numbered_lines(text) {
            let line = raw.split('#').next().unwrap_or("").trim();
            if line.is_empty() {
                continue;
            }
            any = true;
            let Some((key, value)) = line.split_once(':') else {
                return Err(self.err(
                    n,
                    FisParseErrorKind::Syntax {
                        expected: "'key: value'".into(),
                        found: found(line),
                    },
                ));
            };
            let (key, value) = (key.trim(), value.trim());
            match key {
                "Engine" => {
                    if self.engine.is_some() {
                        return Err(self.err(
                            n,
                            FisParseErrorKind::DuplicateKey {
                                key: "Engine".into(),
                            },
                        ));
                    }
                    self.engine = Some((value.to_string(), n));
                    cur = Current::Engine;
                }
                "InputVariable" | "OutputVariable" => {
                    if value.is_empty() || value.contains(char::is_whitespace) {
                        return Err(self.bad(n, key, "a variable name without spaces", value));
                    }
                    let v = RawVar::new(value, n);
                    if key == "InputVariable" {
                        self.inputs.push(v);
                        cur = Current::Input(self.inputs.len() - 1);
                    } else {
                        self.outputs.push(v);
                        cur = Current::Output(self.outputs.len() - 1);
                    }
                }
                "RuleBlock" => {
                    self.blocks.push(RawBlock {
                        line: n,
                        ..RawBlock::default()
                    });
                    cur = Current::Block(self.blocks.len() - 1);
                }
                _ => match cur {
                    Current::None => {
                        return Err(self.err(
                            n,
                            FisParseErrorKind::UnknownKey {
                                expected: BLOCKS,
                                found: key.to_string(),
                            },
                        ));
                    }
                    Current::Engine => {
                        if known_key(key, ENGINE_KEYS).is_none() {
                            return Err(self.err(
                                n,
                                FisParseErrorKind::UnknownKey {
                                    expected: ENGINE_KEYS,
                                    found: key.to_string(),
                                },
                            ));
                        }
                    }
                    Current::Input(i) => self.var_key(false, i, key, value, n)?,
                    Current::Output(o) => self.var_key(true, o, key, value, n)?,
                    Current::Block(b) => self.block_key(b, key, value, n)?,
                },
            }
        }
        if !any {
            return Err(self.err(1, FisParseErrorKind::Empty));
        }
        Ok(())
    }

    fn var_key(
        &mut self,
        output: bool,
        i: usize,
        key: &str,
        value: &str,
        n: usize,
    ) -> Result<(), FisParseError> {
        let list = if output { OUTPUT_KEYS } else { INPUT_KEYS };
        let Some(k) = known_key(key, list) else {
            return Err(self.err(
                n,
                FisParseErrorKind::UnknownKey {
                    expected: list,
                    found: key.to_string(),
                },
            ));
        };
        let file = self.file;
        let err = |kind| FisParseError::new(file, n, kind);
        let bad = |expected: &'static str| {
            err(FisParseErrorKind::BadValue {
                key: key.to_string(),
                expected,
                found: found(value),
            })
        };
        let vars = if output {
            &mut self.outputs
        } else {
            &mut self.inputs
        };
        let v = &mut vars[i];
        if k != "term" && k != "description" {
            if v.seen.contains(&k) {
                return Err(err(FisParseErrorKind::DuplicateKey { key: k.into() }));
            }
            v.seen.push(k);
        }
        match k {
            "description" => {}
            "enabled" => match boolean(value) {
                Some(true) => {}
                Some(false) => {
                    return Err(err(FisParseErrorKind::Unsupported {
                        what: "a disabled variable (enabled: false)".into(),
                    }));
                }
                None => return Err(bad("true or false")),
            },
            "lock-range" => v.lock_range = boolean(value).ok_or_else(|| bad("true or false"))?,
            "lock-previous" => match boolean(value) {
                Some(false) => {}
                Some(true) => {
                    return Err(err(FisParseErrorKind::Unsupported {
                        what: "lock-previous: true (it needs state between evaluations)".into(),
                    }));
                }
                None => return Err(bad("true or false")),
            },
            "range" => {
                let parts: Option<Vec<f64>> = value.split_whitespace().map(number).collect();
                match parts.as_deref() {
                    Some([lo, hi]) => v.range = Some(((*lo, *hi), n)),
                    _ => return Err(bad("two numbers: min max")),
                }
            }
            "default" => v.default = Some(number(value).ok_or_else(|| bad("a number or nan"))?),
            "aggregation" => {
                let a = if value == "none" {
                    None
                } else {
                    Some(Aggregation::from_fll(value).ok_or_else(|| {
                        err(FisParseErrorKind::UnknownName {
                            what: "aggregation",
                            expected: "Maximum, AlgebraicSum, UnboundedSum or none",
                            found: value.to_string(),
                        })
                    })?)
                };
                v.aggregation = Some((a, n));
            }
            "defuzzifier" => {
                let mut it = value.split_whitespace();
                let kind = it.next().unwrap_or("");
                let arg = it.next();
                if it.next().is_some() {
                    return Err(bad("a defuzzifier and at most one parameter"));
                }
                let spec = if let Some(d) = IntegralDefuzz::from_fll(kind) {
                    let res = match arg {
                        None => FLL_DEFAULT_RESOLUTION,
                        Some(a) => a
                            .parse::<usize>()
                            .map_err(|_| bad("a whole-number resolution after the defuzzifier"))?,
                    };
                    DefuzzSpec::Integral(d, res)
                } else if let Some(d) = WeightedDefuzz::from_fll(kind) {
                    match arg {
                        None | Some("TakagiSugeno" | "Automatic") => {}
                        Some("Tsukamoto") => {
                            return Err(err(FisParseErrorKind::Unsupported {
                                what: "Tsukamoto defuzzification".into(),
                            }));
                        }
                        Some(_) => return Err(bad("TakagiSugeno or Automatic")),
                    }
                    DefuzzSpec::Weighted(d)
                } else {
                    return Err(err(FisParseErrorKind::UnknownName {
                        what: "defuzzifier",
                        expected: "Centroid, Bisector, MeanOfMaximum, SmallestOfMaximum, \
                             LargestOfMaximum, WeightedAverage or WeightedSum",
                        found: kind.to_string(),
                    }));
                };
                v.defuzz = Some((spec, n));
            }
            _ => {
                // term: NAME Type p1 p2 ...
                let mut it = value.split_whitespace();
                let (Some(name), Some(kind)) = (it.next(), it.next()) else {
                    return Err(bad("a term: NAME Type parameters..."));
                };
                let params: Option<Vec<f64>> = it.map(number).collect();
                let Some(params) = params else {
                    return Err(bad("numeric term parameters"));
                };
                if v.terms.iter().any(|t| t.name == name) {
                    return Err(err(FisParseErrorKind::DuplicateKey {
                        key: format!("term {name}"),
                    }));
                }
                v.terms.push(RawTerm {
                    name: name.to_string(),
                    kind: kind.to_string(),
                    params,
                    line: n,
                });
            }
        }
        Ok(())
    }

    fn block_key(
        &mut self,
        b: usize,
        key: &str,
        value: &str,
        n: usize,
    ) -> Result<(), FisParseError> {
        let Some(k) = known_key(key, BLOCK_KEYS) else {
            return Err(self.err(
                n,
                FisParseErrorKind::UnknownKey {
                    expected: BLOCK_KEYS,
                    found: key.to_string(),
                },
            ));
        };
        let file = self.file;
        let err = |kind| FisParseError::new(file, n, kind);
        let unknown = |what, expected| {
            err(FisParseErrorKind::UnknownName {
                what,
                expected,
                found: value.to_string(),
            })
        };
        let blk = &mut self.blocks[b];
        if k != "rule" && k != "description" {
            if blk.seen.contains(&k) {
                return Err(err(FisParseErrorKind::DuplicateKey { key: k.into() }));
            }
            blk.seen.push(k);
        }
        match k {
            "description" => {}
            "enabled" => match boolean(value) {
                Some(true) => {}
                Some(false) => {
                    return Err(err(FisParseErrorKind::Unsupported {
                        what: "a disabled rule block (enabled: false)".into(),
                    }));
                }
                None => {
                    return Err(err(FisParseErrorKind::BadValue {
                        key: "enabled".into(),
                        expected: "true or false",
                        found: found(value),
                    }));
                }
            },
            "conjunction" if value != "none" => {
                let m = AndMethod::from_fll(value)
                    .ok_or_else(|| unknown("conjunction", "Minimum, AlgebraicProduct or none"))?;
                blk.conj = Some((m, n));
            }
            "disjunction" if value != "none" => {
                let m = OrMethod::from_fll(value)
                    .ok_or_else(|| unknown("disjunction", "Maximum, AlgebraicSum or none"))?;
                blk.disj = Some((m, n));
            }
            "implication" if value != "none" => {
                let m = Implication::from_fll(value)
                    .ok_or_else(|| unknown("implication", "Minimum, AlgebraicProduct or none"))?;
                blk.imp = Some((m, n));
            }
            "activation" if !matches!(value, "General" | "none" | "") => {
                return Err(err(FisParseErrorKind::Unsupported {
                    what: format!("the activation method '{value}' (only General)"),
                }));
            }
            "rule" => blk.rules.push((value.to_string(), n)),
            _ => {}
        }
        Ok(())
    }

    fn build(self) -> Result<Fis, FisParseError> {
        if self.inputs.is_empty() {
            return Err(self.err(
                self.engine.as_ref().map_or(1, |e| e.1),
                FisParseErrorKind::MissingSection {
                    section: "InputVariable".into(),
                },
            ));
        }
        if self.outputs.is_empty() {
            return Err(self.err(
                self.inputs.last().map_or(1, |v| v.line),
                FisParseErrorKind::MissingSection {
                    section: "OutputVariable".into(),
                },
            ));
        }
        let Some(first_block) = self.blocks.first() else {
            return Err(self.err(
                self.outputs.last().map_or(1, |v| v.line),
                FisParseErrorKind::MissingSection {
                    section: "RuleBlock".into(),
                },
            ));
        };
        // One set of operators for the whole system: every block must agree.
        let mut conj = None;
        let mut disj = None;
        let mut imp = None;
        for blk in &self.blocks {
            let clashes = [
                (merge(&mut conj, blk.conj), "conjunctions"),
                (merge(&mut disj, blk.disj), "disjunctions"),
                (merge(&mut imp, blk.imp), "implications"),
            ];
            if let Some((Some(line), what)) = clashes.into_iter().find(|c| c.0.is_some()) {
                return Err(self.err(
                    line,
                    FisParseErrorKind::Unsupported {
                        what: format!("rule blocks with different {what}"),
                    },
                ));
            }
        }

        let name = self
            .engine
            .as_ref()
            .map(|e| e.0.clone())
            .unwrap_or_default();
        let mut b = FisBuilder::new(name);
        b.and_method(conj.map_or(AndMethod::Min, |c| c.0))
            .or_method(disj.map_or(OrMethod::Max, |c| c.0))
            .implication(imp.map_or(Implication::Min, |c| c.0));

        for v in &self.inputs {
            let range = self.range_of(v)?;
            let mut terms = Vec::new();
            for t in &v.terms {
                terms.push(Term::new(t.name.clone(), self.mf(t)?));
            }
            b.input(v.name.clone(), range, terms);
        }
        let mut any_mamdani = false;
        for v in &self.outputs {
            let range = self.range_of(v)?;
            let Some((spec, _)) = v.defuzz else {
                return Err(self.err(
                    v.line,
                    FisParseErrorKind::MissingKey {
                        section: format!("OutputVariable {}", v.name),
                        key: "defuzzifier".into(),
                    },
                ));
            };
            let o = match spec {
                DefuzzSpec::Integral(defuzz, resolution) => {
                    any_mamdani = true;
                    let aggregation = match v.aggregation {
                        Some((Some(a), _)) => a,
                        Some((None, line)) => {
                            return Err(self.err(
                                line,
                                FisParseErrorKind::BadValue {
                                    key: "aggregation".into(),
                                    expected: "an aggregation for an integral defuzzifier",
                                    found: "'none'".into(),
                                },
                            ));
                        }
                        None => {
                            return Err(self.err(
                                v.line,
                                FisParseErrorKind::MissingKey {
                                    section: format!("OutputVariable {}", v.name),
                                    key: "aggregation".into(),
                                },
                            ));
                        }
                    };
                    let mut terms = Vec::new();
                    for t in &v.terms {
                        if matches!(t.kind.as_str(), "Constant" | "Linear") {
                            return Err(self.err(
                                t.line,
                                FisParseErrorKind::UnknownName {
                                    what: "term type for an integral defuzzifier",
                                    expected: FLL_MF_NAMES,
                                    found: t.kind.clone(),
                                },
                            ));
                        }
                        terms.push(Term::new(t.name.clone(), self.mf(t)?));
                    }
                    let grid = Grid {
                        points: resolution,
                        placement: GridPlacement::Midpoints,
                    };
                    b.mamdani_output(v.name.clone(), range, terms, aggregation, defuzz, grid)
                }
                DefuzzSpec::Weighted(defuzz) => {
                    let mut terms = Vec::new();
                    for t in &v.terms {
                        let shape = match t.kind.as_str() {
                            "Constant" => match t.params.as_slice() {
                                [c] => OutputShape::Constant(*c),
                                _ => {
                                    return Err(self.err(
                                        t.line,
                                        FisParseErrorKind::BadValue {
                                            key: "Constant term".into(),
                                            expected: "exactly one value",
                                            found: format!("{} values", t.params.len()),
                                        },
                                    ));
                                }
                            },
                            "Linear" => OutputShape::Linear(t.params.clone()),
                            _ => {
                                return Err(self.err(
                                    t.line,
                                    FisParseErrorKind::UnknownName {
                                        what: "term type for a weighted defuzzifier",
                                        expected: "Constant or Linear",
                                        found: t.kind.clone(),
                                    },
                                ));
                            }
                        };
                        terms.push(Term::new(t.name.clone(), shape));
                    }
                    b.sugeno_output(v.name.clone(), range, terms, defuzz)
                }
            };
            b.fallback(o, v.default.unwrap_or(f64::NAN));
            b.clamp_output(o, v.lock_range);
        }
        if any_mamdani && imp.is_none() {
            return Err(self.err(
                first_block.line,
                FisParseErrorKind::MissingKey {
                    section: "RuleBlock".into(),
                    key: "implication (needed by integral defuzzifiers)".into(),
                },
            ));
        }

        let mut rule_lines = Vec::new();
        for blk in &self.blocks {
            for (text, line) in &blk.rules {
                let rule = self.rule(text, *line, conj.is_some(), disj.is_some())?;
                b.rule(rule);
                rule_lines.push(*line);
            }
        }
        b.build().map_err(|e| {
            let line = self.site_line(&e, &rule_lines, first_block.line);
            self.err(line, FisParseErrorKind::Invalid(Box::new(e)))
        })
    }

    fn site_line(&self, e: &FisBuildError, rule_lines: &[usize], block_line: usize) -> usize {
        let var_line = |v: Option<&RawVar>| {
            v.map_or(1, |v| match e.kind {
                super::error::FisBuildErrorKind::BadRange { .. } => v.range.map_or(v.line, |r| r.1),
                _ => v.line,
            })
        };
        let term_line = |v: Option<&RawVar>, t: usize| {
            v.map_or(1, |v| v.terms.get(t).map_or(v.line, |t| t.line))
        };
        match e.site {
            BuildSite::System => block_line,
            BuildSite::Input(i) => var_line(self.inputs.get(i)),
            BuildSite::Output(o) => var_line(self.outputs.get(o)),
            BuildSite::InputTerm(i, t) => term_line(self.inputs.get(i), t),
            BuildSite::OutputTerm(o, t) => term_line(self.outputs.get(o), t),
            BuildSite::Rule(r) => rule_lines.get(r).copied().unwrap_or(block_line),
        }
    }

    fn range_of(&self, v: &RawVar) -> Result<(f64, f64), FisParseError> {
        v.range.map(|r| r.0).ok_or_else(|| {
            self.err(
                v.line,
                FisParseErrorKind::MissingKey {
                    section: format!("variable {}", v.name),
                    key: "range".into(),
                },
            )
        })
    }

    fn mf(&self, t: &RawTerm) -> Result<Mf, FisParseError> {
        match Mf::from_fll(&t.kind, &t.params) {
            Ok(Some(mf)) => Ok(mf),
            Ok(None) => Err(self.err(
                t.line,
                FisParseErrorKind::UnknownName {
                    what: "term type",
                    expected: FLL_MF_NAMES,
                    found: t.kind.clone(),
                },
            )),
            Err(e) => Err(self.err(
                t.line,
                FisParseErrorKind::Invalid(Box::new(FisBuildError {
                    site: BuildSite::System,
                    place: format!("term '{}'", t.name),
                    kind: super::error::FisBuildErrorKind::Mf(e),
                })),
            )),
        }
    }

    fn rule(
        &self,
        text: &str,
        line: usize,
        has_and: bool,
        has_or: bool,
    ) -> Result<Rule, FisParseError> {
        let err = |kind| self.err(line, kind);
        let syntax = |expected: &str, found_: &str| {
            err(FisParseErrorKind::Syntax {
                expected: expected.to_string(),
                found: found(found_),
            })
        };
        if text.contains(['(', ')']) {
            return Err(err(FisParseErrorKind::Unsupported {
                what: "parentheses in a rule".into(),
            }));
        }
        let tokens: Vec<&str> = text.split_whitespace().collect();
        if tokens.first() != Some(&"if") {
            return Err(syntax("a rule starting with 'if'", text));
        }
        let Some(then_at) = tokens.iter().position(|t| *t == "then") else {
            return Err(syntax("'then' in the rule", text));
        };
        let (cons_end, weight) = match tokens.iter().rposition(|t| *t == "with") {
            Some(w) if w > then_at => {
                let value = tokens.get(w + 1).copied().unwrap_or("");
                if tokens.len() != w + 2 {
                    return Err(syntax("one number after 'with'", &tokens[w..].join(" ")));
                }
                let Some(x) = number(value) else {
                    return Err(syntax("a weight after 'with'", value));
                };
                (w, x)
            }
            _ => (tokens.len(), 1.0),
        };
        let mut when = vec![Clause::Any; self.inputs.len()];
        let mut connective: Option<Connective> = None;
        let ante = &tokens[1..then_at];
        let mut i = 0;
        loop {
            let (var, clause, used) = self.proposition(&ante[i..], line, false)?;
            if when[var] != Clause::Any {
                return Err(err(FisParseErrorKind::Unsupported {
                    what: format!("using input '{}' twice in one rule", self.inputs[var].name),
                }));
            }
            when[var] = clause;
            i += used;
            match ante.get(i) {
                None => break,
                Some(&op @ ("and" | "or")) => {
                    let c = if op == "and" {
                        Connective::And
                    } else {
                        Connective::Or
                    };
                    if connective.is_some_and(|k| k != c) {
                        return Err(err(FisParseErrorKind::Unsupported {
                            what: "mixing 'and' and 'or' in one rule".into(),
                        }));
                    }
                    if (c == Connective::And && !has_and) || (c == Connective::Or && !has_or) {
                        return Err(err(FisParseErrorKind::Syntax {
                            expected: format!(
                                "a {} in the RuleBlock for a rule with '{op}'",
                                if c == Connective::And {
                                    "conjunction"
                                } else {
                                    "disjunction"
                                }
                            ),
                            found: "none".into(),
                        }));
                    }
                    connective = Some(c);
                    i += 1;
                }
                Some(other) => return Err(syntax("'and', 'or' or 'then'", other)),
            }
        }
        let mut then = vec![Clause::Any; self.outputs.len()];
        let cons = &tokens[then_at + 1..cons_end];
        let mut i = 0;
        loop {
            let (var, clause, used) = self.proposition(&cons[i..], line, true)?;
            if matches!(clause, Clause::IsNot(_)) {
                // fuzzylite applies a consequent hedge to the rule's degree (1 - w), MATLAB
                // to the term (1 - mu); silently picking one would change the result.
                return Err(err(FisParseErrorKind::Unsupported {
                    what: "'not' in a consequent (fuzzylite negates the rule's degree there, \
                           MATLAB the output term)"
                        .into(),
                }));
            }
            if then[var] != Clause::Any {
                return Err(err(FisParseErrorKind::Unsupported {
                    what: format!(
                        "using output '{}' twice in one rule",
                        self.outputs[var].name
                    ),
                }));
            }
            then[var] = clause;
            i += used;
            match cons.get(i) {
                None => break,
                Some(&"and") => i += 1,
                Some(other) => return Err(syntax("'and' or 'with'", other)),
            }
        }
        Ok(Rule {
            when,
            then,
            weight,
            connective: connective.unwrap_or(Connective::And),
        })
    }

    /// `VAR is [not] TERM` at the start of `tokens`: the variable's index, the clause and the
    /// number of tokens used.
    fn proposition(
        &self,
        tokens: &[&str],
        line: usize,
        output: bool,
    ) -> Result<(usize, Clause, usize), FisParseError> {
        let err = |kind| self.err(line, kind);
        let syntax = |expected: &str, f: &str| {
            err(FisParseErrorKind::Syntax {
                expected: expected.to_string(),
                found: found(f),
            })
        };
        let Some(&var) = tokens.first() else {
            return Err(syntax("a proposition 'variable is term'", ""));
        };
        let vars = if output { &self.outputs } else { &self.inputs };
        let Some(index) = vars.iter().position(|v| v.name == var) else {
            let other = if output { &self.inputs } else { &self.outputs };
            if other.iter().any(|v| v.name == var) {
                return Err(err(FisParseErrorKind::Unsupported {
                    what: format!(
                        "'{var}' as {} (it is an {} variable)",
                        if output {
                            "a consequent"
                        } else {
                            "an antecedent"
                        },
                        if output { "input" } else { "output" }
                    ),
                }));
            }
            return Err(err(FisParseErrorKind::UnknownVariable {
                name: var.to_string(),
            }));
        };
        if tokens.get(1) != Some(&"is") {
            return Err(syntax(
                "'is' after the variable",
                tokens.get(1).unwrap_or(&""),
            ));
        }
        let mut used = 2;
        let mut negated = false;
        while let Some(&h) = tokens.get(used) {
            if !HEDGES.contains(&h) || vars[index].terms.iter().any(|t| t.name == h) {
                break;
            }
            if h != "not" {
                return Err(err(FisParseErrorKind::Unsupported {
                    what: format!("the hedge '{h}' (only 'not')"),
                }));
            }
            if negated {
                return Err(err(FisParseErrorKind::Unsupported {
                    what: "'not not'".into(),
                }));
            }
            negated = true;
            used += 1;
        }
        let Some(&term) = tokens.get(used) else {
            return Err(syntax("a term name", ""));
        };
        let Some(k) = vars[index].terms.iter().position(|t| t.name == term) else {
            return Err(err(FisParseErrorKind::UnknownTerm {
                variable: var.to_string(),
                term: term.to_string(),
            }));
        };
        Ok((
            index,
            if negated {
                Clause::IsNot(k)
            } else {
                Clause::Is(k)
            },
            used + 1,
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fuzzy::FisScratch;

    const DIMMER: &str = "\
Engine: SimpleDimmer
InputVariable: Ambient
  enabled: true
  range: 0.000 1.000
  lock-range: false
  term: DARK Triangle 0.000 0.250 0.500
  term: MEDIUM Triangle 0.250 0.500 0.750
  term: BRIGHT Triangle 0.500 0.750 1.000
OutputVariable: Power
  enabled: true
  range: 0.000 1.000
  lock-range: false
  aggregation: Maximum
  defuzzifier: Centroid 200
  default: nan
  lock-previous: false
  term: LOW Triangle 0.000 0.250 0.500
  term: MEDIUM Triangle 0.250 0.500 0.750
  term: HIGH Triangle 0.500 0.750 1.000
RuleBlock:
  enabled: true
  conjunction: none
  disjunction: none
  implication: Minimum
  activation: General
  rule: if Ambient is DARK then Power is HIGH
  rule: if Ambient is MEDIUM then Power is MEDIUM
  rule: if Ambient is BRIGHT then Power is LOW with 0.5
";

    #[test]
    fn fuzzylite_example_parses_with_its_semantics() {
        let fis = parse_fll(DIMMER, "d.fll").expect("valid");
        assert_eq!(fis.name(), "SimpleDimmer");
        assert_eq!(fis.rules()[2].weight, 0.5);
        assert!(fis.outputs()[0].fallback.is_nan());
        let mut s = FisScratch::new(&fis);
        let mut out = [0.0];
        let _ = fis.eval(&[0.25], &mut out, &mut s).expect("fits");
        assert!((out[0] - 0.75).abs() < 1e-9, "{}", out[0]);
        // Nothing fires at 0: the `default: nan` fallback, flagged.
        let st = fis.eval(&[0.0], &mut out, &mut s).expect("fits");
        assert!(out[0].is_nan() && st.fallback_used(0));
    }

    #[test]
    fn unsupported_constructs_are_named() {
        let cases = [
            (
                "rule: if Ambient is DARK then Power is HIGH",
                "rule: if Ambient is very DARK then Power is HIGH",
                "hedge 'very'",
            ),
            (
                "rule: if Ambient is DARK then Power is HIGH",
                "rule: if (Ambient is DARK) then Power is HIGH",
                "parentheses",
            ),
            (
                "rule: if Ambient is DARK then Power is HIGH",
                "rule: if Ambient is DARK and Ambient is MEDIUM then Power is HIGH",
                "conjunction",
            ),
            (
                "lock-previous: false",
                "lock-previous: true",
                "lock-previous",
            ),
            ("activation: General", "activation: Highest 2", "activation"),
            (
                "term: LOW Triangle 0.000 0.250 0.500",
                "term: LOW Cosine 0.000 0.250",
                "unknown term type",
            ),
            (
                "rule: if Ambient is DARK then Power is HIGH",
                "rule: if Ambient is DIM then Power is HIGH",
                "no term 'DIM'",
            ),
        ];
        for (from, to, want) in cases {
            let bad = DIMMER.replace(from, to);
            let e = parse_fll(&bad, "d.fll").expect_err(to).to_string();
            assert!(e.contains(want), "{to}: {e}");
            assert!(e.starts_with("d.fll:"), "{e}");
        }
    }

    #[test]
    fn sugeno_terms_and_weighted_defuzzifiers_parse() {
        let text = "\
Engine: s
InputVariable: x
  range: -1 1
  term: lo Trapezoid -inf -inf -1 1
  term: hi Trapezoid -1 1 inf inf
OutputVariable: y
  range: 0 5
  default: 0
  lock-range: true
  defuzzifier: WeightedAverage TakagiSugeno
  term: c Constant 2
  term: l Linear 3 1
RuleBlock:
  conjunction: Minimum
  rule: if x is lo then y is c
  rule: if x is not lo then y is l with 0.5
";
        let fis = parse_fll(text, "s.fll").expect("valid");
        assert!(fis.outputs()[0].clamp);
        let mut s = FisScratch::new(&fis);
        let mut out = [0.0];
        let _ = fis.eval(&[1.0], &mut out, &mut s).expect("fits");
        // Only the second rule fires (1 - 0 = 1, times 0.5): y = 3*1 + 1 = 4.
        assert!((out[0] - 4.0).abs() < 1e-12);
    }
}
