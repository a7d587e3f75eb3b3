//! Validation helper: range and relation checks that keep the first failure, by dotted key.
//!
//! Sections validate themselves into a [`Checker`]; the loader then turns the failing key into
//! a file position (or the `--set` argument that set it).

use super::error::ConfigErrorKind;

/// A validation failure before it has a position.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Failure {
    /// Dotted key, e.g. `safety.pw_max_us`.
    pub key: String,
    /// What was wrong.
    pub kind: ConfigErrorKind,
}

/// Collects the first validation failure.
#[derive(Debug, Default)]
pub struct Checker {
    first: Option<Failure>,
}

/// A number as the user reads it: integers as integers, very large or very small magnitudes
/// in exponent form (`1e300`, not 301 digits), others in their shortest form.
pub fn fmt_num(v: f64) -> String {
    let a = v.abs();
    if !v.is_finite() {
        format!("{v}")
    } else if a != 0.0 && !(1e-4..1e15).contains(&a) {
        format!("{v:e}")
    } else if v.fract() == 0.0 {
        format!("{}", v as i64)
    } else {
        format!("{v}")
    }
}

impl Checker {
    /// A checker with no failure yet.
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    /// Record a failure (only the first one is kept).
    pub fn fail(&mut self, key: &str, expected: impl Into<String>, found: impl Into<String>) {
        if self.first.is_none() {
            self.first = Some(Failure {
                key: key.to_string(),
                kind: ConfigErrorKind::Invalid {
                    expected: expected.into(),
                    found: found.into(),
                },
            });
        }
    }

    /// `min <= value <= max` (and finite); `unit` is appended to the numbers.
    pub fn range(&mut self, key: &str, value: f64, min: f64, max: f64, unit: &str) {
        if !(value.is_finite() && value >= min && value <= max) {
            self.fail(
                key,
                format!(
                    "a value from {}{unit} to {}{unit}",
                    fmt_num(min),
                    fmt_num(max)
                ),
                format!("{}{unit}", fmt_num(value)),
            );
        }
    }

    /// `value <= cap`, where `cap_name` says where the cap comes from.
    pub fn at_most(&mut self, key: &str, value: f64, cap: f64, unit: &str, cap_name: &str) {
        if !(value.is_finite() && value <= cap) {
            self.fail(
                key,
                format!("at most {}{unit} ({cap_name})", fmt_num(cap)),
                format!("{}{unit}", fmt_num(value)),
            );
        }
    }

    /// `value >= floor`, where `floor_name` says where the floor comes from.
    pub fn at_least(&mut self, key: &str, value: f64, floor: f64, unit: &str, floor_name: &str) {
        if !(value.is_finite() && value >= floor) {
            self.fail(
                key,
                format!("at least {}{unit} ({floor_name})", fmt_num(floor)),
                format!("{}{unit}", fmt_num(value)),
            );
        }
    }

    /// `value > 0` and finite.
    pub fn positive(&mut self, key: &str, value: f64, unit: &str) {
        if !(value.is_finite() && value > 0.0) {
            self.fail(
                key,
                "a positive number",
                format!("{}{unit}", fmt_num(value)),
            );
        }
    }

    /// True when no failure was recorded so far.
    #[must_use]
    pub fn ok(&self) -> bool {
        self.first.is_none()
    }

    /// The first failure, if any.
    pub fn finish(self) -> Result<(), Failure> {
        match self.first {
            None => Ok(()),
            Some(f) => Err(f),
        }
    }
}
