//! MATLAB Fuzzy Logic Toolbox `.fis` files (type-1 Mamdani and Sugeno): import into a [`Fis`]
//! and export of a `Fis` for cross-checks in MATLAB (models.md §12).
//!
//! Owns: the `.fis` grammar (`[System]`, `[InputK]`, `[OutputK]`, `[Rules]` with `Key=Value`
//! lines and rules `1 -2, 1 (0.8) : 1`; the legacy all-numbers rule form is accepted too).
//! Errors are one line `FILE:LINE: ...`; no input may panic. Runs at start-up only.
//!
//! What a `.fis` cannot say is fixed by convention on import: the grid of a Mamdani output is
//! 201 points including the ends (models.md §4; MATLAB's `evalfis` default is 101), and the
//! fallback when no rule fires is the middle of the output range (MATLAB's rule). Export drops
//! both, and an output clamp, for the same reason. Lines starting with `#` or `%` are comments.

use std::fmt::Write as _;

use super::builder::FisBuilder;
use super::error::{BuildSite, FisBuildError, FisParseError, FisParseErrorKind};
use super::mf::{MATLAB_MF_NAMES, Mf};
use super::ops::{
    Aggregation, AndMethod, Grid, Implication, IntegralDefuzz, OrMethod, WeightedDefuzz,
};
use super::system::{
    Clause, Connective, Fis, FisKind, MAX_TERMS, MAX_VARIABLES, OutputMethod, OutputShape, Rule,
    Term,
};
use super::text::{decode, found, number, numbered_lines, unquote};

const SYSTEM_KEYS: &str = "Name, Type, Version, NumInputs, NumOutputs, NumRules, AndMethod, \
     OrMethod, ImpMethod, AggMethod, DefuzzMethod, DisableStructuralChecks";
const VARIABLE_KEYS: &str = "Name, Range, NumMFs, MF1, MF2, ...";
const SECTIONS: &str = "[System], [Input1]..., [Output1]... or [Rules]";
const RULE_FORM: &str =
    "a rule like '1 -2, 1 (1) : 1' (antecedents, consequents, weight, connection)";

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum SectionKind {
    System,
    Input(usize),
    Output(usize),
    Rules,
}

#[derive(Debug)]
struct Entry<'a> {
    key: &'a str,
    value: &'a str,
    line: usize,
}

#[derive(Debug)]
struct Section<'a> {
    kind: SectionKind,
    line: usize,
    entries: Vec<Entry<'a>>,
}

impl<'a> Section<'a> {
    fn get(&self, key: &str) -> Option<&Entry<'a>> {
        self.entries.iter().find(|e| e.key == key)
    }
}

/// Line numbers of the parts of a system, to place build errors.
#[derive(Debug, Default)]
struct VarLines {
    header: usize,
    name: usize,
    range: usize,
    terms: Vec<usize>,
}

struct Ctx<'f> {
    file: &'f str,
}

impl Ctx<'_> {
    fn err(&self, line: usize, kind: FisParseErrorKind) -> FisParseError {
        FisParseError::new(self.file, line, kind)
    }
}

fn section_name(kind: SectionKind) -> String {
    match kind {
        SectionKind::System => "[System]".to_string(),
        SectionKind::Input(k) => format!("[Input{k}]"),
        SectionKind::Output(k) => format!("[Output{k}]"),
        SectionKind::Rules => "[Rules]".to_string(),
    }
}

fn parse_header(inner: &str) -> Option<SectionKind> {
    let inner = inner.trim();
    match inner {
        "System" => return Some(SectionKind::System),
        "Rules" => return Some(SectionKind::Rules),
        _ => {}
    }
    let (prefix, digits) = if let Some(d) = inner.strip_prefix("Input") {
        (true, d)
    } else {
        (false, inner.strip_prefix("Output")?)
    };
    if digits.is_empty() || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    let k: usize = digits.parse().ok()?;
    if k == 0 {
        return None;
    }
    Some(if prefix {
        SectionKind::Input(k)
    } else {
        SectionKind::Output(k)
    })
}

/// Parse the text of a MATLAB `.fis` file; `file` names it in errors.
///
/// # Errors
/// The first problem, as `FILE:LINE: what is wrong (expected X, found Y)`.
pub fn parse_fis(text: &str, file: &str) -> Result<Fis, FisParseError> {
    let cx = Ctx { file };
    let (sections, rule_lines) = split_sections(&cx, text)?;
    build(&cx, &sections, &rule_lines)
}

/// Parse the bytes of a MATLAB `.fis` file (checks that they are text first).
///
/// # Errors
/// As [`parse_fis`], plus [`FisParseErrorKind::NotText`].
pub fn parse_fis_bytes(bytes: &[u8], file: &str) -> Result<Fis, FisParseError> {
    parse_fis(decode(bytes, file)?, file)
}

type Split<'a> = (Vec<Section<'a>>, Vec<(usize, &'a str)>);

fn split_sections<'a>(cx: &Ctx<'_>, text: &'a str) -> Result<Split<'a>, FisParseError> {
    let mut sections: Vec<Section<'a>> = Vec::new();
    let mut rules: Vec<(usize, &'a str)> = Vec::new();
    for (n, raw) in numbered_lines(text) {
        let line = raw.trim();
        if line.is_empty() || line.starts_with('#') || line.starts_with('%') {
            continue;
        }
        if let Some(rest) = line.strip_prefix('[') {
            let Some(inner) = rest.strip_suffix(']') else {
                return Err(cx.err(
                    n,
                    FisParseErrorKind::Syntax {
                        expected: "a section header such as [System]".into(),
                        found: found(line),
                    },
                ));
            };
            let Some(kind) = parse_header(inner) else {
                return Err(cx.err(
                    n,
                    FisParseErrorKind::UnknownSection {
                        expected: SECTIONS,
                        found: found(line),
                    },
                ));
            };
            if sections.iter().any(|s| s.kind == kind) {
                return Err(cx.err(
                    n,
                    FisParseErrorKind::DuplicateKey {
                        key: section_name(kind),
                    },
                ));
            }
            sections.push(Section {
                kind,
                line: n,
                entries: Vec::new(),
            });
            continue;
        }
        let Some(current) = sections.last_mut() else {
            return Err(cx.err(
                n,
                FisParseErrorKind::Syntax {
                    expected: "the [System] section".into(),
                    found: found(line),
                },
            ));
        };
        if current.kind == SectionKind::Rules {
            rules.push((n, line));
            continue;
        }
        let Some((key, value)) = line.split_once('=') else {
            return Err(cx.err(
                n,
                FisParseErrorKind::Syntax {
                    expected: "Key=Value".into(),
                    found: found(line),
                },
            ));
        };
        let key = key.trim();
        if key.is_empty() {
            return Err(cx.err(
                n,
                FisParseErrorKind::Syntax {
                    expected: "Key=Value".into(),
                    found: found(line),
                },
            ));
        }
        if current.get(key).is_some() {
            return Err(cx.err(
                n,
                FisParseErrorKind::DuplicateKey {
                    key: key.to_string(),
                },
            ));
        }
        current.entries.push(Entry {
            key,
            value: value.trim(),
            line: n,
        });
    }
    if sections.is_empty() {
        return Err(cx.err(1, FisParseErrorKind::Empty));
    }
    Ok((sections, rules))
}

fn required<'s, 'a>(
    cx: &Ctx<'_>,
    sec: &'s Section<'a>,
    key: &str,
) -> Result<&'s Entry<'a>, FisParseError> {
    sec.get(key).ok_or_else(|| {
        cx.err(
            sec.line,
            FisParseErrorKind::MissingKey {
                section: section_name(sec.kind),
                key: key.to_string(),
            },
        )
    })
}

fn string_value(e: &Entry<'_>) -> String {
    unquote(e.value).unwrap_or(e.value).to_string()
}

fn count_value(cx: &Ctx<'_>, e: &Entry<'_>, max: usize) -> Result<usize, FisParseError> {
    let v = number(e.value);
    match v {
        Some(x) if x >= 0.0 && x.fract() == 0.0 && x <= max as f64 => Ok(x as usize),
        _ => Err(cx.err(
            e.line,
            FisParseErrorKind::BadValue {
                key: e.key.to_string(),
                expected: match max {
                    MAX_VARIABLES => "a whole number from 0 to 64",
                    MAX_TERMS => "a whole number from 0 to 1000",
                    _ => "a whole number",
                },
                found: found(e.value),
            },
        )),
    }
}

fn vector(s: &str) -> Option<Vec<f64>> {
    let inner = s.trim().strip_prefix('[')?.strip_suffix(']')?;
    inner
        .split(|c: char| c.is_whitespace() || c == ',')
        .filter(|t| !t.is_empty())
        .map(number)
        .collect()
}

fn name_of_method<T>(
    cx: &Ctx<'_>,
    sec: &Section<'_>,
    key: &'static str,
    default: T,
    expected: &'static str,
    parse: impl Fn(&str) -> Option<T>,
) -> Result<T, FisParseError> {
    let Some(e) = sec.get(key) else {
        return Ok(default);
    };
    let v = string_value(e);
    parse(&v).ok_or_else(|| {
        cx.err(
            e.line,
            FisParseErrorKind::UnknownName {
                what: key,
                expected,
                found: v,
            },
        )
    })
}

/// `'name':'type',[p1 p2 ...]`.
fn mf_value(s: &str) -> Option<(String, String, Vec<f64>)> {
    let s = s.trim().strip_prefix('\'')?;
    let (name, rest) = s.split_once('\'')?;
    let rest = rest.trim_start().strip_prefix(':')?.trim_start();
    let rest = rest.strip_prefix('\'')?;
    let (kind, rest) = rest.split_once('\'')?;
    let rest = rest.trim_start().strip_prefix(',')?;
    let params = vector(rest)?;
    Some((name.to_string(), kind.trim().to_string(), params))
}

struct ParsedVar {
    name: String,
    range: (f64, f64),
    terms: Vec<(String, String, Vec<f64>)>,
    lines: VarLines,
}

fn parse_var(cx: &Ctx<'_>, sec: &Section<'_>) -> Result<ParsedVar, FisParseError> {
    for e in &sec.entries {
        let known = matches!(e.key, "Name" | "Range" | "NumMFs")
            || e.key
                .strip_prefix("MF")
                .is_some_and(|d| !d.is_empty() && d.bytes().all(|b| b.is_ascii_digit()));
        if !known {
            return Err(cx.err(
                e.line,
                FisParseErrorKind::UnknownKey {
                    expected: VARIABLE_KEYS,
                    found: e.key.to_string(),
                },
            ));
        }
    }
    let name_e = required(cx, sec, "Name")?;
    let range_e = required(cx, sec, "Range")?;
    let num_e = required(cx, sec, "NumMFs")?;
    let range = match vector(range_e.value).as_deref() {
        Some([lo, hi]) => (*lo, *hi),
        _ => {
            return Err(cx.err(
                range_e.line,
                FisParseErrorKind::BadValue {
                    key: "Range".into(),
                    expected: "[min max]",
                    found: found(range_e.value),
                },
            ));
        }
    };
    let num = count_value(cx, num_e, MAX_TERMS)?;
    let mut lines = VarLines {
        header: sec.line,
        name: name_e.line,
        range: range_e.line,
        terms: Vec::new(),
    };
    let declared = sec
        .entries
        .iter()
        .filter(|e| e.key.starts_with("MF"))
        .count();
    let mut terms = Vec::new();
    for k in 1..=num {
        let key = format!("MF{k}");
        let Some(e) = sec.get(&key) else {
            // Point at the declaration: the count or the list may be what is wrong.
            return Err(cx.err(
                num_e.line,
                FisParseErrorKind::MissingKey {
                    section: section_name(sec.kind),
                    key,
                },
            ));
        };
        let Some(t) = mf_value(e.value) else {
            return Err(cx.err(
                e.line,
                FisParseErrorKind::BadValue {
                    key,
                    expected: "'name':'type',[parameters]",
                    found: found(e.value),
                },
            ));
        };
        terms.push(t);
        lines.terms.push(e.line);
    }
    if declared != num {
        let extra = sec
            .entries
            .iter()
            .find(|e| {
                e.key
                    .strip_prefix("MF")
                    .and_then(|d| d.parse::<usize>().ok())
                    .is_none_or(|k| k == 0 || k > num)
            })
            .map_or(num_e.line, |e| e.line);
        return Err(cx.err(
            extra,
            FisParseErrorKind::CountMismatch {
                what: "the number of MF lines",
                declared: num,
                found: declared,
            },
        ));
    }
    Ok(ParsedVar {
        name: string_value(name_e),
        range,
        terms,
        lines,
    })
}

fn rule_code(s: &str) -> Option<i64> {
    let x = number(s)?;
    (x.fract() == 0.0 && x.abs() <= f64::from(i16::MAX)).then_some(x as i64)
}

fn parse_rule(s: &str, n_in: usize, n_out: usize) -> Result<Rule, FisParseErrorKind> {
    let syntax = || FisParseErrorKind::Syntax {
        expected: RULE_FORM.into(),
        found: found(s),
    };
    let codes =
        |part: &str| -> Option<Vec<i64>> { part.split_whitespace().map(rule_code).collect() };
    let (ante, cons, weight, conn) = if let Some((left, conn)) = s.split_once(':') {
        let (codes_part, weight) = match left.split_once('(') {
            Some((c, w)) => {
                let w = w.trim().strip_suffix(')').ok_or_else(syntax)?;
                (c, number(w).ok_or_else(syntax)?)
            }
            None => (left, 1.0),
        };
        let (a, c) = codes_part.split_once(',').ok_or_else(syntax)?;
        (
            codes(a).ok_or_else(syntax)?,
            codes(c).ok_or_else(syntax)?,
            weight,
            rule_code(conn).ok_or_else(syntax)?,
        )
    } else {
        // Legacy form: antecedents, consequents, weight and connection, all blank-separated.
        let tokens: Vec<&str> = s.split_whitespace().collect();
        if tokens.len() != n_in + n_out + 2 {
            return Err(syntax());
        }
        let all: Option<Vec<i64>> = tokens[..n_in + n_out]
            .iter()
            .map(|t| rule_code(t))
            .collect();
        let all = all.ok_or_else(syntax)?;
        (
            all[..n_in].to_vec(),
            all[n_in..].to_vec(),
            number(tokens[n_in + n_out]).ok_or_else(syntax)?,
            rule_code(tokens[n_in + n_out + 1]).ok_or_else(syntax)?,
        )
    };
    if ante.len() != n_in {
        return Err(FisParseErrorKind::CountMismatch {
            what: "the number of antecedents (one per input)",
            declared: n_in,
            found: ante.len(),
        });
    }
    if cons.len() != n_out {
        return Err(FisParseErrorKind::CountMismatch {
            what: "the number of consequents (one per output)",
            declared: n_out,
            found: cons.len(),
        });
    }
    let connective = match conn {
        1 => Connective::And,
        2 => Connective::Or,
        _ => {
            return Err(FisParseErrorKind::BadValue {
                key: "rule connection".into(),
                expected: "1 (AND) or 2 (OR)",
                found: conn.to_string(),
            });
        }
    };
    Ok(Rule {
        when: ante.into_iter().map(Clause::from_matlab_code).collect(),
        then: cons.into_iter().map(Clause::from_matlab_code).collect(),
        weight,
        connective,
    })
}

/// What the `[System]` section says, checked.
struct SystemHeader {
    name: String,
    sugeno: bool,
    n_in: usize,
    n_out: usize,
    /// Lines of `NumInputs` and `NumOutputs`, for a missing variable section.
    n_in_line: usize,
    n_out_line: usize,
    and: AndMethod,
    or: OrMethod,
    imp: Implication,
    agg: Aggregation,
    integral: IntegralDefuzz,
    weighted: WeightedDefuzz,
}

fn build(
    cx: &Ctx<'_>,
    sections: &[Section<'_>],
    rule_lines: &[(usize, &str)],
) -> Result<Fis, FisParseError> {
    let Some(sys) = sections.iter().find(|s| s.kind == SectionKind::System) else {
        return Err(cx.err(
            sections.first().map_or(1, |s| s.line),
            FisParseErrorKind::MissingSection {
                section: "[System]".into(),
            },
        ));
    };
    let h = system_header(cx, sys)?;
    check_section_counts(cx, sections, h.n_in, h.n_out)?;
    let find = |kind: SectionKind, line: usize| {
        sections.iter().find(|s| s.kind == kind).ok_or_else(|| {
            cx.err(
                line,
                FisParseErrorKind::MissingSection {
                    section: section_name(kind),
                },
            )
        })
    };

    let mut b = FisBuilder::new(h.name.clone());
    b.and_method(h.and).or_method(h.or).implication(h.imp);
    let mut in_lines = Vec::new();
    for k in 1..=h.n_in {
        let v = parse_var(cx, find(SectionKind::Input(k), h.n_in_line)?)?;
        let mut terms = Vec::new();
        for ((tname, kind, params), line) in v.terms.iter().zip(&v.lines.terms) {
            terms.push(Term::new(tname.clone(), input_mf(cx, *line, kind, params)?));
        }
        b.input(v.name, v.range, terms);
        in_lines.push(v.lines);
    }
    let mut out_lines = Vec::new();
    for k in 1..=h.n_out {
        let v = parse_var(cx, find(SectionKind::Output(k), h.n_out_line)?)?;
        if h.sugeno {
            let terms = sugeno_terms(cx, &v)?;
            b.sugeno_output(v.name, v.range, terms, h.weighted);
        } else {
            let terms = mamdani_terms(cx, &v)?;
            b.mamdani_output(v.name, v.range, terms, h.agg, h.integral, Grid::default());
        }
        out_lines.push(v.lines);
    }
    add_rules(cx, &mut b, sys, rule_lines, h.n_in, h.n_out)?;
    let rules_line = sections
        .iter()
        .find(|s| s.kind == SectionKind::Rules)
        .map(|s| s.line);
    b.build().map_err(|e| {
        let line = match e.site {
            BuildSite::System => rules_line.unwrap_or(sys.line),
            BuildSite::Input(i) => var_line(&in_lines, i, &e),
            BuildSite::Output(o) => var_line(&out_lines, o, &e),
            BuildSite::InputTerm(i, t) => term_line(&in_lines, i, t),
            BuildSite::OutputTerm(o, t) => term_line(&out_lines, o, t),
            BuildSite::Rule(r) => rule_lines.get(r).map_or(sys.line, |(l, _)| *l),
        };
        cx.err(line, FisParseErrorKind::Invalid(Box::new(e)))
    })
}

/// The `[System]` section: known keys only, the type, the counts and the methods.
fn system_header(cx: &Ctx<'_>, sys: &Section<'_>) -> Result<SystemHeader, FisParseError> {
    for e in &sys.entries {
        let known = SYSTEM_KEYS.split(", ").any(|k| k == e.key);
        if !known {
            return Err(cx.err(
                e.line,
                FisParseErrorKind::UnknownKey {
                    expected: SYSTEM_KEYS,
                    found: e.key.to_string(),
                },
            ));
        }
    }
    let type_e = required(cx, sys, "Type")?;
    let sugeno = match string_value(type_e).to_ascii_lowercase().as_str() {
        "mamdani" => false,
        "sugeno" => true,
        t if t.ends_with("type2") => {
            return Err(cx.err(
                type_e.line,
                FisParseErrorKind::Unsupported {
                    what: "a type-2 fuzzy system".into(),
                },
            ));
        }
        _ => {
            return Err(cx.err(
                type_e.line,
                FisParseErrorKind::UnknownName {
                    what: "Type",
                    expected: "'mamdani' or 'sugeno'",
                    found: string_value(type_e),
                },
            ));
        }
    };
    let n_in_e = required(cx, sys, "NumInputs")?;
    let n_out_e = required(cx, sys, "NumOutputs")?;
    let and = name_of_method(
        cx,
        sys,
        "AndMethod",
        AndMethod::Min,
        "'min' or 'prod'",
        AndMethod::from_matlab,
    )?;
    let or = name_of_method(
        cx,
        sys,
        "OrMethod",
        OrMethod::Max,
        "'max' or 'probor'",
        OrMethod::from_matlab,
    )?;
    let imp = name_of_method(
        cx,
        sys,
        "ImpMethod",
        Implication::Min,
        "'min' or 'prod'",
        Implication::from_matlab,
    )?;
    let agg = name_of_method(
        cx,
        sys,
        "AggMethod",
        Aggregation::Max,
        "'max', 'sum' or 'probor'",
        Aggregation::from_matlab,
    )?;
    let (integral, weighted) = if sugeno {
        let d = name_of_method(
            cx,
            sys,
            "DefuzzMethod",
            WeightedDefuzz::WtAver,
            "'wtaver' or 'wtsum' for a Sugeno system",
            WeightedDefuzz::from_matlab,
        )?;
        (IntegralDefuzz::Centroid, d)
    } else {
        let d = name_of_method(
            cx,
            sys,
            "DefuzzMethod",
            IntegralDefuzz::Centroid,
            "'centroid', 'bisector', 'mom', 'som' or 'lom' for a Mamdani system",
            IntegralDefuzz::from_matlab,
        )?;
        (d, WeightedDefuzz::WtAver)
    };

    Ok(SystemHeader {
        name: sys.get("Name").map(string_value).unwrap_or_default(),
        sugeno,
        n_in: count_value(cx, n_in_e, MAX_VARIABLES)?,
        n_out: count_value(cx, n_out_e, MAX_VARIABLES)?,
        n_in_line: n_in_e.line,
        n_out_line: n_out_e.line,
        and,
        or,
        imp,
        agg,
        integral,
        weighted,
    })
}

/// No more `[InputN]` / `[OutputN]` sections than `NumInputs` / `NumOutputs` declare.
fn check_section_counts(
    cx: &Ctx<'_>,
    sections: &[Section<'_>],
    n_in: usize,
    n_out: usize,
) -> Result<(), FisParseError> {
    for s in sections {
        let extra = match s.kind {
            SectionKind::Input(k) => (k > n_in).then_some(("the number of [Input] sections", n_in)),
            SectionKind::Output(k) => {
                (k > n_out).then_some(("the number of [Output] sections", n_out))
            }
            _ => None,
        };
        if let Some((what, declared)) = extra {
            let count = sections
                .iter()
                .filter(|t| std::mem::discriminant(&t.kind) == std::mem::discriminant(&s.kind))
                .count();
            return Err(cx.err(
                s.line,
                FisParseErrorKind::CountMismatch {
                    what,
                    declared,
                    found: count,
                },
            ));
        }
    }
    Ok(())
}

/// The terms of a Sugeno output: `constant` (one parameter) or `linear`.
fn sugeno_terms(cx: &Ctx<'_>, v: &ParsedVar) -> Result<Vec<Term<OutputShape>>, FisParseError> {
    let mut terms = Vec::new();
    for ((tname, kind, params), line) in v.terms.iter().zip(&v.lines.terms) {
        let shape = match kind.as_str() {
            "constant" if params.len() == 1 => OutputShape::Constant(params[0]),
            "constant" => {
                return Err(cx.err(
                    *line,
                    FisParseErrorKind::BadValue {
                        key: "constant output".into(),
                        expected: "exactly one parameter",
                        found: format!("{} parameters", params.len()),
                    },
                ));
            }
            "linear" => OutputShape::Linear(params.clone()),
            _ => {
                return Err(cx.err(
                    *line,
                    FisParseErrorKind::UnknownName {
                        what: "Sugeno output MF type",
                        expected: "'constant' or 'linear'",
                        found: kind.clone(),
                    },
                ));
            }
        };
        terms.push(Term::new(tname.clone(), shape));
    }
    Ok(terms)
}

/// The terms of a Mamdani output: membership functions, never Sugeno shapes.
fn mamdani_terms(cx: &Ctx<'_>, v: &ParsedVar) -> Result<Vec<Term<Mf>>, FisParseError> {
    let mut terms = Vec::new();
    for ((tname, kind, params), line) in v.terms.iter().zip(&v.lines.terms) {
        if kind == "constant" || kind == "linear" {
            return Err(cx.err(
                *line,
                FisParseErrorKind::UnknownName {
                    what: "Mamdani output MF type",
                    expected: MATLAB_MF_NAMES,
                    found: kind.clone(),
                },
            ));
        }
        terms.push(Term::new(tname.clone(), input_mf(cx, *line, kind, params)?));
    }
    Ok(terms)
}

/// The `[Rules]` lines, and their count against `NumRules` when declared.
fn add_rules(
    cx: &Ctx<'_>,
    b: &mut FisBuilder,
    sys: &Section<'_>,
    rule_lines: &[(usize, &str)],
    n_in: usize,
    n_out: usize,
) -> Result<(), FisParseError> {
    for (line, text) in rule_lines {
        let rule = parse_rule(text, n_in, n_out).map_err(|k| cx.err(*line, k))?;
        b.rule(rule);
    }
    if let Some(e) = sys.get("NumRules") {
        let declared = count_value(cx, e, usize::MAX)?;
        if declared != rule_lines.len() {
            return Err(cx.err(
                e.line,
                FisParseErrorKind::CountMismatch {
                    what: "the number of rules",
                    declared,
                    found: rule_lines.len(),
                },
            ));
        }
    }
    Ok(())
}

fn var_line(lines: &[VarLines], i: usize, e: &FisBuildError) -> usize {
    use super::error::FisBuildErrorKind as K;
    lines.get(i).map_or(1, |v| match e.kind {
        K::BadRange { .. } => v.range,
        K::EmptyName | K::DuplicateName { .. } => v.name,
        _ => v.header,
    })
}

fn term_line(lines: &[VarLines], i: usize, t: usize) -> usize {
    lines
        .get(i)
        .map_or(1, |v| v.terms.get(t).copied().unwrap_or(v.header))
}

fn input_mf(cx: &Ctx<'_>, line: usize, kind: &str, params: &[f64]) -> Result<Mf, FisParseError> {
    match Mf::from_matlab(kind, params) {
        Ok(Some(mf)) => Ok(mf),
        Ok(None) => Err(cx.err(
            line,
            FisParseErrorKind::UnknownName {
                what: "MF type",
                expected: MATLAB_MF_NAMES,
                found: kind.to_string(),
            },
        )),
        Err(e) => Err(cx.err(
            line,
            FisParseErrorKind::Invalid(Box::new(FisBuildError {
                site: BuildSite::System,
                place: String::new(),
                kind: super::error::FisBuildErrorKind::Mf(e),
            })),
        )),
    }
}

/// Why a [`Fis`] cannot be written as a MATLAB `.fis`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FisExportError {
    /// MATLAB systems are all-Mamdani or all-Sugeno.
    #[error("a system with both Mamdani and Sugeno outputs cannot be written as a MATLAB .fis")]
    Hybrid,
    /// MATLAB has one aggregation and one defuzzification method per system.
    #[error("outputs use different {what}; a MATLAB .fis has one per system")]
    MixedMethods {
        /// `aggregation` or `defuzzification`.
        what: &'static str,
    },
    /// A name MATLAB's quoting cannot hold.
    #[error("the name {name:?} contains a quote or a line break and cannot be written to a .fis")]
    BadName {
        /// The name.
        name: String,
    },
}

/// A number as MATLAB reads it back exactly (`Inf`/`-Inf` for infinities).
fn num(x: f64) -> String {
    if x == f64::INFINITY {
        "Inf".into()
    } else if x == f64::NEG_INFINITY {
        "-Inf".into()
    } else if x.is_nan() {
        "NaN".into()
    } else if x != 0.0 && (x.abs() >= 1e16 || x.abs() < 1e-5) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

fn quoted(name: &str) -> Result<String, FisExportError> {
    if name.contains(['\'', '\n', '\r']) {
        return Err(FisExportError::BadName {
            name: name.to_string(),
        });
    }
    Ok(format!("'{name}'"))
}

fn vec_text(v: &[f64]) -> String {
    let parts: Vec<String> = v.iter().map(|x| num(*x)).collect();
    format!("[{}]", parts.join(" "))
}

/// Write `fis` as a MATLAB `.fis` file (the text; the caller writes it). The grid, fallbacks
/// and output clamps are not part of the format and are dropped (MATLAB uses its own sample
/// count and the middle of the range).
///
/// # Errors
/// The system uses something a `.fis` cannot express ([`FisExportError`]).
pub fn to_matlab_fis(fis: &Fis) -> Result<String, FisExportError> {
    let kind = fis.kind();
    if kind == FisKind::Hybrid {
        return Err(FisExportError::Hybrid);
    }
    let mut aggs = Vec::new();
    let mut defs = Vec::new();
    for o in fis.outputs() {
        match o.method {
            OutputMethod::Mamdani {
                aggregation,
                defuzz,
                ..
            } => {
                aggs.push(aggregation.matlab_name());
                defs.push(defuzz.matlab_name());
            }
            OutputMethod::Sugeno { defuzz } => defs.push(defuzz.matlab_name()),
        }
    }
    aggs.dedup();
    defs.dedup();
    if aggs.len() > 1 {
        return Err(FisExportError::MixedMethods {
            what: "aggregation",
        });
    }
    if defs.len() > 1 {
        return Err(FisExportError::MixedMethods {
            what: "defuzzification",
        });
    }
    let sugeno = kind == FisKind::Sugeno;
    let mut s = String::new();
    // `write!` to a String cannot fail.
    let _ = writeln!(s, "[System]");
    let _ = writeln!(s, "Name={}", quoted(fis.name())?);
    let _ = writeln!(s, "Type='{}'", if sugeno { "sugeno" } else { "mamdani" });
    let _ = writeln!(s, "Version=2.0");
    let _ = writeln!(s, "NumInputs={}", fis.inputs().len());
    let _ = writeln!(s, "NumOutputs={}", fis.outputs().len());
    let _ = writeln!(s, "NumRules={}", fis.rule_count());
    let _ = writeln!(s, "AndMethod='{}'", fis.and_method().matlab_name());
    let _ = writeln!(s, "OrMethod='{}'", fis.or_method().matlab_name());
    // MATLAB fixes these two for Sugeno systems.
    let (imp, agg) = if sugeno {
        ("prod", "sum")
    } else {
        (
            fis.implication().matlab_name(),
            aggs.first().copied().unwrap_or("max"),
        )
    };
    let _ = writeln!(s, "ImpMethod='{imp}'");
    let _ = writeln!(s, "AggMethod='{agg}'");
    let _ = writeln!(
        s,
        "DefuzzMethod='{}'",
        defs.first().copied().unwrap_or("centroid")
    );
    for (i, v) in fis.inputs().iter().enumerate() {
        let _ = writeln!(s, "\n[Input{}]", i + 1);
        let _ = writeln!(s, "Name={}", quoted(&v.name)?);
        let _ = writeln!(s, "Range={}", vec_text(&[v.lo, v.hi]));
        let _ = writeln!(s, "NumMFs={}", v.terms.len());
        for (k, t) in v.terms.iter().enumerate() {
            let _ = writeln!(
                s,
                "MF{}={}:'{}',{}",
                k + 1,
                quoted(&t.name)?,
                t.shape.matlab_name(),
                vec_text(&t.shape.matlab_params())
            );
        }
    }
    for (o, v) in fis.outputs().iter().enumerate() {
        let _ = writeln!(s, "\n[Output{}]", o + 1);
        let _ = writeln!(s, "Name={}", quoted(&v.name)?);
        let _ = writeln!(s, "Range={}", vec_text(&[v.lo, v.hi]));
        let _ = writeln!(s, "NumMFs={}", v.terms.len());
        for (k, t) in v.terms.iter().enumerate() {
            let (kind, params) = match &t.shape {
                OutputShape::Mf(mf) => (mf.matlab_name(), mf.matlab_params()),
                OutputShape::Constant(c) => ("constant", vec![*c]),
                OutputShape::Linear(p) => ("linear", p.clone()),
            };
            let _ = writeln!(
                s,
                "MF{}={}:'{kind}',{}",
                k + 1,
                quoted(&t.name)?,
                vec_text(&params)
            );
        }
    }
    let _ = writeln!(s, "\n[Rules]");
    for r in fis.rules() {
        let ante: Vec<String> = r.when.iter().map(|c| c.matlab_code().to_string()).collect();
        let cons: Vec<String> = r.then.iter().map(|c| c.matlab_code().to_string()).collect();
        let conn = match r.connective {
            Connective::And => 1,
            Connective::Or => 2,
        };
        let _ = writeln!(
            s,
            "{}, {} ({}) : {conn}",
            ante.join(" "),
            cons.join(" "),
            num(r.weight)
        );
    }
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fuzzy::FisScratch;

    const TIPPER: &str = "\
[System]
Name='tipper'
Type='mamdani'
Version=2.0
NumInputs=2
NumOutputs=1
NumRules=3
AndMethod='min'
OrMethod='max'
ImpMethod='min'
AggMethod='max'
DefuzzMethod='centroid'

[Input1]
Name='service'
Range=[0 10]
NumMFs=3
MF1='poor':'gaussmf',[1.5 0]
MF2='good':'gaussmf',[1.5 5]
MF3='excellent':'gaussmf',[1.5 10]

[Input2]
Name='food'
Range=[0 10]
NumMFs=2
MF1='rancid':'trapmf',[0 0 1 3]
MF2='delicious':'trapmf',[7 9 10 10]

[Output1]
Name='tip'
Range=[0 30]
NumMFs=3
MF1='cheap':'trimf',[0 5 10]
MF2='average':'trimf',[10 15 20]
MF3='generous':'trimf',[20 25 30]

[Rules]
1 1, 1 (1) : 2
2 0, 2 (1) : 1
3 2, 3 (1) : 2
";

    #[test]
    fn tipper_parses_and_evaluates_inside_the_output_range() {
        let fis = parse_fis(TIPPER, "tipper.fis").expect("valid");
        assert_eq!(fis.name(), "tipper");
        assert_eq!(fis.rule_count(), 3);
        assert_eq!(fis.rules()[0].connective, Connective::Or);
        assert_eq!(fis.rules()[1].when, vec![Clause::Is(1), Clause::Any]);
        let mut s = FisScratch::new(&fis);
        let mut out = [0.0];
        let _ = fis.eval(&[5.0, 5.0], &mut out, &mut s).expect("fits");
        assert!((out[0] - 15.0).abs() < 1e-9, "{}", out[0]);
    }

    #[test]
    fn legacy_rule_form_and_fuzzylite_decimals_are_accepted() {
        let r = parse_rule("1.000 -2.000 , 1.000 (0.800) : 2", 2, 1).expect("fuzzylite form");
        assert_eq!(r.when, vec![Clause::Is(0), Clause::IsNot(1)]);
        assert_eq!(r.weight, 0.8);
        assert_eq!(r.connective, Connective::Or);
        let r = parse_rule("1 0 3 0.5 1", 2, 1).expect("legacy form");
        assert_eq!(r.then, vec![Clause::Is(2)]);
        assert_eq!(r.weight, 0.5);
        assert!(parse_rule("1 2, 1 (1) : 3", 2, 1).is_err());
        assert!(parse_rule("1, 1 (1) : 1", 2, 1).is_err());
        assert!(parse_rule("1.5 2, 1 (1) : 1", 2, 1).is_err());
    }

    #[test]
    fn errors_point_at_the_offending_line() {
        let bad = TIPPER.replace(
            "MF2='good':'gaussmf',[1.5 5]",
            "MF2='good':'rampmf',[1.5 5]",
        );
        let e = parse_fis(&bad, "t.fis").expect_err("unknown MF");
        assert_eq!(e.line, 19);
        assert!(
            e.to_string().starts_with("t.fis:19: unknown MF type"),
            "{e}"
        );
        let bad = TIPPER.replace("NumRules=3", "NumRules=4");
        let e = parse_fis(&bad, "t.fis").expect_err("count");
        assert_eq!(e.line, 7);
        let bad = TIPPER.replace("3 2, 3 (1) : 2", "3 2, 4 (1) : 2");
        let e = parse_fis(&bad, "t.fis").expect_err("term 4");
        assert_eq!(e.line, 40);
        let bad = TIPPER.replace("Range=[0 30]", "Range=[30 0]");
        assert_eq!(parse_fis(&bad, "t.fis").expect_err("range").line, 31);
    }

    #[test]
    fn export_round_trips() {
        let fis = parse_fis(TIPPER, "tipper.fis").expect("valid");
        let text = to_matlab_fis(&fis).expect("exportable");
        let back = parse_fis(&text, "export.fis").expect("re-import");
        assert_eq!(back, fis);
        assert_eq!(to_matlab_fis(&back).expect("again"), text);
    }

    #[test]
    fn numbers_are_written_so_matlab_reads_them_back() {
        assert_eq!(num(f64::NEG_INFINITY), "-Inf");
        assert_eq!(num(0.1), "0.1");
        assert_eq!(num(1e-7), "1e-7");
        assert_eq!(number(&num(1.0 / 3.0)), Some(1.0 / 3.0));
        assert_eq!(number(&num(-2.5e20)), Some(-2.5e20));
    }
}
