//! Errors of the fuzzy room, one type per operation: building a system ([`FisBuildError`]),
//! parsing a file ([`FisParseError`], one line `FILE:LINE: what (expected X, found Y)`),
//! loading one from disk ([`FisLoadError`]) and evaluating ([`FisEvalError`], `Copy`, so the
//! real-time path never allocates to report it).

use std::fmt;

use super::mf::MfError;

/// Which part of a system a build error is about (indices 0-based).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BuildSite {
    /// The system as a whole.
    System,
    /// An input variable.
    Input(usize),
    /// A term of an input variable.
    InputTerm(usize, usize),
    /// An output variable.
    Output(usize),
    /// A term of an output variable.
    OutputTerm(usize, usize),
    /// A rule.
    Rule(usize),
}

/// What is wrong with a system being built.
#[derive(Debug, Clone, PartialEq)]
pub enum FisBuildErrorKind {
    /// A system needs at least one input.
    NoInputs,
    /// A system needs at least one output.
    NoOutputs,
    /// A system needs at least one rule.
    NoRules,
    /// More variables or terms than the flat tables hold.
    TooMany {
        /// What there are too many of.
        what: &'static str,
        /// The limit.
        max: usize,
        /// How many were given.
        found: usize,
    },
    /// A variable or term without a name.
    EmptyName,
    /// Two variables (or two terms of one variable) with the same name.
    DuplicateName {
        /// The repeated name.
        name: String,
    },
    /// A universe that is not a finite interval with `lo < hi`.
    BadRange {
        /// Lower end as given.
        lo: f64,
        /// Upper end as given.
        hi: f64,
    },
    /// A variable without terms.
    NoTerms,
    /// A membership function with unusable parameters.
    Mf(MfError),
    /// Partition centres that are not finite and strictly increasing, or fewer than two.
    BadPartition {
        /// What the partition needs.
        reason: &'static str,
    },
    /// A Sugeno output with a membership-function term, or a Mamdani output with a
    /// constant/linear term.
    TermKind {
        /// What this output accepts.
        expected: &'static str,
    },
    /// A non-finite constant or linear coefficient.
    BadCoefficient {
        /// The value given.
        value: f64,
    },
    /// A linear term with the wrong number of coefficients.
    LinearArity {
        /// `inputs + 1`.
        expected: usize,
        /// As given.
        found: usize,
    },
    /// A rule with the wrong number of antecedents or consequents.
    RuleArity {
        /// `"antecedents"` or `"consequents"`.
        what: &'static str,
        /// Number of inputs or outputs.
        expected: usize,
        /// As given.
        found: usize,
    },
    /// A rule naming a term a variable does not have.
    TermIndex {
        /// The variable's name.
        variable: String,
        /// The 1-based term number given.
        index: usize,
        /// The variable's number of terms.
        count: usize,
    },
    /// A rule without any consequent.
    NoConsequent,
    /// A replacement weight table with the wrong number of entries.
    WeightCount {
        /// Rules in the system.
        expected: usize,
        /// Weights given.
        found: usize,
    },
    /// A rule weight outside `[0, 1]`.
    Weight {
        /// As given.
        weight: f64,
    },
    /// `NOT` on a Sugeno consequent (a constant or linear function has no complement).
    NegatedSugeno,
    /// A grid with too few or too many points.
    Grid {
        /// As given.
        points: usize,
    },
    /// A non-finite fallback other than NaN.
    Fallback {
        /// As given.
        value: f64,
    },
    /// A grid rule table whose size does not match the two inputs' term counts.
    TableSize {
        /// `rows x cols`.
        expected: usize,
        /// As given.
        found: usize,
    },
}

/// A system that could not be built, with where and why.
#[derive(Debug, Clone, PartialEq)]
pub struct FisBuildError {
    /// Which part is wrong (indices, for mapping back to a file position).
    pub site: BuildSite,
    /// The same, in words (`input 'e', term 'NS'`).
    pub place: String,
    /// What is wrong.
    pub kind: FisBuildErrorKind,
}

impl fmt::Display for FisBuildErrorKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        use FisBuildErrorKind as K;
        match self {
            K::NoInputs => f.write_str("a system needs at least one input"),
            K::NoOutputs => f.write_str("a system needs at least one output"),
            K::NoRules => f.write_str("a system needs at least one rule"),
            K::TooMany { what, max, found } => {
                write!(f, "too many {what} (expected at most {max}, found {found})")
            }
            K::EmptyName => f.write_str("the name is empty"),
            K::DuplicateName { name } => write!(f, "the name '{name}' is used twice"),
            K::BadRange { lo, hi } => write!(
                f,
                "invalid range (expected finite [min max] with min < max, found [{lo} {hi}])"
            ),
            K::NoTerms => f.write_str("the variable has no terms"),
            K::Mf(e) => write!(f, "{e}"),
            K::BadPartition { reason } => write!(f, "invalid partition: {reason}"),
            K::TermKind { expected } => {
                write!(f, "wrong kind of term (expected {expected})")
            }
            K::BadCoefficient { value } => {
                write!(
                    f,
                    "invalid coefficient (expected a finite number, found {value})"
                )
            }
            K::LinearArity { expected, found } => write!(
                f,
                "wrong number of linear coefficients (expected {expected}: one per input and a constant, found {found})"
            ),
            K::RuleArity {
                what,
                expected,
                found,
            } => write!(
                f,
                "wrong number of {what} (expected {expected}, found {found})"
            ),
            K::TermIndex {
                variable,
                index,
                count,
            } => write!(
                f,
                "'{variable}' has no term {index} (expected 1..={count}, or 0 for none)"
            ),
            K::NoConsequent => f.write_str("the rule has no consequent"),
            K::WeightCount { expected, found } => write!(
                f,
                "wrong number of rule weights (expected {expected}, one per rule, found {found})"
            ),
            K::Weight { weight } => {
                write!(f, "invalid rule weight (expected 0..=1, found {weight})")
            }
            K::NegatedSugeno => f.write_str(
                "a Sugeno consequent cannot be negated (NOT of a constant or linear term)",
            ),
            K::Grid { points } => write!(
                f,
                "invalid grid (expected {}..={} points, found {points})",
                super::ops::MIN_GRID_POINTS,
                super::ops::MAX_GRID_POINTS
            ),
            K::Fallback { value } => write!(
                f,
                "invalid fallback (expected a finite number or NaN, found {value})"
            ),
            K::TableSize { expected, found } => write!(
                f,
                "wrong rule table size (expected {expected} cells, found {found})"
            ),
        }
    }
}

impl fmt::Display for FisBuildError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.place.is_empty() {
            write!(f, "{}", self.kind)
        } else {
            write!(f, "{}: {}", self.place, self.kind)
        }
    }
}

impl std::error::Error for FisBuildError {}

/// What is wrong at one line of a `.fis`, `.fll` or `.toml` system file.
#[derive(Debug, Clone, PartialEq)]
pub enum FisParseErrorKind {
    /// The bytes are not UTF-8 text.
    NotText,
    /// The file holds no system.
    Empty,
    /// Text that does not fit the grammar.
    Syntax {
        /// What the grammar allows here.
        expected: String,
        /// What the file holds.
        found: String,
    },
    /// A section header the format does not have.
    UnknownSection {
        /// Allowed sections.
        expected: &'static str,
        /// As written.
        found: String,
    },
    /// A key the section does not have.
    UnknownKey {
        /// Allowed keys.
        expected: &'static str,
        /// As written.
        found: String,
    },
    /// The same key twice in one section.
    DuplicateKey {
        /// The key.
        key: String,
    },
    /// A required key is absent from its section.
    MissingKey {
        /// The section.
        section: String,
        /// The key.
        key: String,
    },
    /// A required section is absent.
    MissingSection {
        /// The section.
        section: String,
    },
    /// A value of the wrong form (a number, a quoted string, a vector ...).
    BadValue {
        /// The key or element.
        key: String,
        /// The form required.
        expected: &'static str,
        /// As written.
        found: String,
    },
    /// A method, type or operator name that is not known.
    UnknownName {
        /// Which setting (`AndMethod`, `defuzzifier` ...).
        what: &'static str,
        /// The names accepted.
        expected: &'static str,
        /// As written.
        found: String,
    },
    /// A feature of the format that fesd does not support.
    Unsupported {
        /// What and why, as a sentence fragment.
        what: String,
    },
    /// A declared count that disagrees with what follows.
    CountMismatch {
        /// What is counted.
        what: &'static str,
        /// As declared.
        declared: usize,
        /// As found.
        found: usize,
    },
    /// A rule naming a variable the system does not have.
    UnknownVariable {
        /// As written.
        name: String,
    },
    /// A rule naming a term its variable does not have.
    UnknownTerm {
        /// The variable.
        variable: String,
        /// As written.
        term: String,
    },
    /// The parts parse but do not make a valid system.
    Invalid(Box<FisBuildError>),
    /// A TOML system that does not make a valid system (with its key path).
    Spec(Box<super::spec::FisSpecError>),
}

impl fmt::Display for FisParseErrorKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        use FisParseErrorKind as K;
        match self {
            K::NotText => f.write_str("not a text file (expected UTF-8 text)"),
            K::Empty => f.write_str("the file holds no fuzzy system"),
            K::Syntax { expected, found } => {
                write!(f, "syntax error (expected {expected}, found {found})")
            }
            K::UnknownSection { expected, found } => {
                write!(f, "unknown section (expected {expected}, found {found})")
            }
            K::UnknownKey { expected, found } => {
                write!(
                    f,
                    "unknown key (expected one of {expected}, found '{found}')"
                )
            }
            K::DuplicateKey { key } => write!(f, "'{key}' is given twice"),
            K::MissingKey { section, key } => write!(f, "{section} has no {key}"),
            K::MissingSection { section } => write!(f, "section {section} is missing"),
            K::BadValue {
                key,
                expected,
                found,
            } => write!(f, "invalid {key} (expected {expected}, found {found})"),
            K::UnknownName {
                what,
                expected,
                found,
            } => write!(f, "unknown {what} (expected {expected}, found '{found}')"),
            K::Unsupported { what } => write!(f, "{what} is not supported"),
            K::CountMismatch {
                what,
                declared,
                found,
            } => write!(
                f,
                "{what} does not match (expected {declared} as declared, found {found})"
            ),
            K::UnknownVariable { name } => write!(f, "no variable named '{name}'"),
            K::UnknownTerm { variable, term } => {
                write!(f, "variable '{variable}' has no term '{term}'")
            }
            K::Invalid(e) => write!(f, "{e}"),
            K::Spec(e) => write!(f, "{e}"),
        }
    }
}

/// A system file that could not be parsed: `FILE:LINE: what is wrong`.
#[derive(Debug, Clone, PartialEq)]
pub struct FisParseError {
    /// The file as the user named it.
    pub file: String,
    /// 1-based line the error is about.
    pub line: usize,
    /// What is wrong.
    pub kind: FisParseErrorKind,
}

impl FisParseError {
    /// An error at `line` of `file`.
    #[must_use]
    pub fn new(file: &str, line: usize, kind: FisParseErrorKind) -> Self {
        Self {
            file: file.to_string(),
            line: line.max(1),
            kind,
        }
    }
}

impl fmt::Display for FisParseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        // One line, whatever the parts hold.
        let text = format!("{}:{}: {}", self.file, self.line, self.kind);
        f.write_str(&text.replace(['\n', '\r'], " "))
    }
}

impl std::error::Error for FisParseError {}

/// A system file that could not be loaded.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FisLoadError {
    /// The file could not be read.
    #[error("{file}: cannot read the fuzzy system ({reason})")]
    Io {
        /// The file as the user named it.
        file: String,
        /// The operating system's reason.
        reason: String,
    },
    /// The file is larger than any fuzzy system needs.
    #[error("{file}: too large for a fuzzy system ({bytes} bytes, at most {max})")]
    TooLarge {
        /// The file as the user named it.
        file: String,
        /// Its size.
        bytes: u64,
        /// The limit.
        max: u64,
    },
    /// The file could not be parsed.
    #[error("{0}")]
    Parse(#[from] FisParseError),
}

/// Why an evaluation could not run (the caller's buffers do not fit the system).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum FisEvalError {
    /// The input slice has the wrong length.
    #[error("wrong number of inputs (expected {expected}, found {found})")]
    InputCount {
        /// The system's inputs.
        expected: usize,
        /// The slice's length.
        found: usize,
    },
    /// The output slice has the wrong length.
    #[error("wrong number of outputs (expected {expected}, found {found})")]
    OutputCount {
        /// The system's outputs.
        expected: usize,
        /// The slice's length.
        found: usize,
    },
    /// The scratch was made for a system of another shape.
    #[error("the scratch was made for another fuzzy system (use FisScratch::new(&fis))")]
    Scratch,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parse_errors_print_one_line_with_file_and_line() {
        let e = FisParseError::new(
            "c2c.fis",
            12,
            FisParseErrorKind::BadValue {
                key: "Range".into(),
                expected: "[min max]",
                found: "[0 1\n2]".into(),
            },
        );
        assert_eq!(
            e.to_string(),
            "c2c.fis:12: invalid Range (expected [min max], found [0 1 2])"
        );
    }

    #[test]
    fn build_errors_say_where() {
        let e = FisBuildError {
            site: BuildSite::Rule(2),
            place: "rule 3".into(),
            kind: FisBuildErrorKind::Weight { weight: 1.5 },
        };
        assert_eq!(
            e.to_string(),
            "rule 3: invalid rule weight (expected 0..=1, found 1.5)"
        );
    }
}
