//! Configuration errors: what failed, where (file:line:column or the `--set` argument), which
//! key, what was expected and what was found — printed as one line (architecture.md §3).

use std::fmt;

/// Where a configuration error points.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Location {
    /// A position in the configuration file (1-based line and column).
    File {
        /// The file as the user named it.
        path: String,
        /// 1-based line.
        line: usize,
        /// 1-based column (characters).
        col: usize,
    },
    /// The file as a whole (I/O errors, missing sections).
    WholeFile {
        /// The file as the user named it.
        path: String,
    },
    /// A `--set key=value` argument.
    Override {
        /// The argument as given.
        arg: String,
    },
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Location::File { path, line, col } => write!(f, "{path}:{line}:{col}"),
            Location::WholeFile { path } => write!(f, "{path}"),
            Location::Override { arg } => write!(f, "--set {arg}"),
        }
    }
}

/// What was wrong.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ConfigErrorKind {
    /// The file could not be read.
    Io {
        /// The operating system's reason.
        reason: String,
    },
    /// The text is not valid TOML.
    Syntax {
        /// The parser's message (first line).
        message: String,
    },
    /// A key the schema does not know.
    UnknownKey {
        /// The keys allowed at that place.
        expected: String,
    },
    /// A required key is absent.
    Missing {
        /// What the key should hold.
        expected: String,
    },
    /// A value of the wrong type or outside its allowed range or set.
    Invalid {
        /// What the schema accepts.
        expected: String,
        /// What the configuration holds.
        found: String,
    },
    /// A malformed `--set` argument.
    BadOverride {
        /// Why it could not be applied.
        reason: String,
    },
    /// A file the configuration refers to (FIS, profile) could not be used.
    Referenced {
        /// The referenced file's own one-line error.
        message: String,
    },
}

/// A configuration error. `Display` prints the one line the user sees.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ConfigError {
    /// Where the problem is.
    pub location: Location,
    /// The dotted key (`safety.pw_max_us`), when the problem belongs to one.
    pub key: Option<String>,
    /// What was wrong.
    pub kind: ConfigErrorKind,
}

impl ConfigError {
    /// An error at `location` about `key`.
    #[must_use]
    pub fn new(location: Location, key: Option<String>, kind: ConfigErrorKind) -> Self {
        Self {
            location,
            key,
            kind,
        }
    }
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: ", self.location)?;
        if let Some(key) = &self.key {
            write!(f, "{key}: ")?;
        }
        match &self.kind {
            ConfigErrorKind::Io { reason } => write!(f, "cannot read the configuration: {reason}"),
            ConfigErrorKind::Syntax { message } => write!(f, "invalid TOML: {message}"),
            ConfigErrorKind::UnknownKey { expected } => {
                write!(f, "unknown key; expected one of {expected}")
            }
            ConfigErrorKind::Missing { expected } => write!(f, "missing; expected {expected}"),
            ConfigErrorKind::Invalid { expected, found } => {
                write!(f, "expected {expected}, found {found}")
            }
            ConfigErrorKind::BadOverride { reason } => write!(f, "cannot apply override: {reason}"),
            ConfigErrorKind::Referenced { message } => write!(f, "{message}"),
        }
    }
}

impl std::error::Error for ConfigError {}
