//! Subject configuration (`subject.toml`): schema, defaults, hard caps, `--set` overrides and
//! one-line errors with file:line:column.
//!
//! Loading runs in two stages, like ripgrep's low/high-level arguments:
//!
//! 1. the text is parsed as TOML, `--set key=value` overrides are applied to the value tree,
//!    and the tree is deserialised into [`Config`] (`deny_unknown_fields` everywhere);
//! 2. [`Config`] is validated: ranges, relations between keys, and the device caps of the
//!    configured stimulator (`hw/profiles/`), which no configuration can exceed.
//!
//! A failure in either stage becomes one [`ConfigError`] whose position is found by looking the
//! failing key up in a spanned parse of the original text (or names the `--set` argument).
//! No other room ever sees a string key: past this module everything is typed, with the unit
//! in every field name. This room touches no device.

mod check;
pub mod controller;
pub mod devices;
mod error;
pub mod leg;
mod locate;
pub mod profiles;
pub mod safety;
pub mod session;
mod shape;

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

pub use check::{Checker, Failure, fmt_num};
pub use controller::{
    C2cConfig, C2cForm, ControllerConfig, ControllerKind, DEFAULT_BURST_PW_US,
    DEFAULT_SENSITIVITY_REF_DEG_PER_S, StimPatternKind, StimTestConfig, TrajectoryConfig,
};
pub use devices::{
    Calibration, GonioSignal, GoniometerConfig, GoniometerKind, MAX_CHANNELS, StimulatorConfig,
    StimulatorKind,
};
pub use error::{ConfigError, ConfigErrorKind, Location};
pub use leg::{
    FatigueModel, FatigueParams, LegConfig, PlantKind, SpasticityParams, Switchable,
    VoluntaryParams,
};
pub use locate::PathSeg;
pub use profiles::{DeviceCaps, DeviceProfileError};
pub use safety::SafetyConfig;
pub use session::{
    HARD_STALL_FAULT_MAX_MS, LoopConfig, RtConfig, SessionConfig, Side, SubjectConfig,
    TelemetryConfig,
};

use locate::{line_col, parse_dotted, render_path, span_of};

use crate::files::read_regular_text;

/// Largest configuration file accepted [bytes]; a full `subject.toml` is a few KiB.
pub const MAX_CONFIG_BYTES: u64 = 1024 * 1024;

/// The shipped demo configuration (`config/subject.toml`): a session on the simulated leg.
pub const DEMO_TOML: &str = include_str!("../../config/subject.toml");

/// The whole validated configuration of a session.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// `[subject]` (required).
    pub subject: SubjectConfig,
    /// `[session]`.
    #[serde(default)]
    pub session: SessionConfig,
    /// `[loop]`.
    #[serde(default, rename = "loop")]
    pub loop_: LoopConfig,
    /// `[rt]`.
    #[serde(default)]
    pub rt: RtConfig,
    /// `[goniometer]`.
    #[serde(default)]
    pub goniometer: GoniometerConfig,
    /// `[stimulator]`.
    #[serde(default)]
    pub stimulator: StimulatorConfig,
    /// `[safety]`.
    #[serde(default)]
    pub safety: SafetyConfig,
    /// `[controller]`.
    #[serde(default)]
    pub controller: ControllerConfig,
    /// `[leg]`.
    #[serde(default)]
    pub leg: LegConfig,
    /// `[telemetry]`.
    #[serde(default)]
    pub telemetry: TelemetryConfig,
    /// Where the configuration came from (not part of the schema).
    #[serde(skip)]
    pub source: ConfigSource,
}

/// Provenance of a loaded configuration, for recordings and relative paths.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ConfigSource {
    /// The file as the user named it (`<embedded>` for [`DEMO_TOML`]).
    pub name: String,
    /// Directory that relative paths in the file are resolved against.
    pub base_dir: PathBuf,
    /// The file's text as read.
    pub text: String,
    /// The `--set` arguments applied on top, in order.
    pub overrides: Vec<String>,
}

impl Config {
    /// Load and validate `path` with `overrides` (`key=value` strings) applied on top.
    pub fn load(path: &Path, overrides: &[String]) -> Result<Config, ConfigError> {
        let name = path.display().to_string();
        let text = read_regular_text(path, MAX_CONFIG_BYTES).map_err(|e| {
            ConfigError::new(
                Location::WholeFile { path: name.clone() },
                None,
                ConfigErrorKind::Io {
                    reason: e.to_string(),
                },
            )
        })?;
        let base_dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        Self::from_text(&text, &name, &base_dir, overrides)
    }

    /// Parse and validate configuration `text`; `name` is used in error positions.
    ///
    /// ```
    /// # fn main() -> Result<(), fesd::config::ConfigError> {
    /// let cfg = fesd::config::Config::from_text(
    ///     "[subject]\nid = \"S01\"\n[loop]\nrate_hz = 200\n",
    ///     "inline.toml",
    ///     std::path::Path::new("."),
    ///     &["controller.kind=constant".into(), "controller.pw_us=120".into()],
    /// )?;
    /// assert_eq!(cfg.loop_.rate_hz, 200);
    /// assert_eq!(cfg.controller.pw_us, 120.0);
    /// # Ok(()) }
    /// ```
    pub fn from_text(
        text: &str,
        name: &str,
        base_dir: &Path,
        overrides: &[String],
    ) -> Result<Config, ConfigError> {
        let ctx = ErrorContext { text, name };
        let mut table: toml::Table = toml::from_str(text).map_err(|e| ctx.syntax(&e))?;
        let mut overridden: Vec<(Vec<PathSeg>, String)> = Vec::new();
        for arg in overrides {
            let path = apply_override(&mut table, arg)?;
            overridden.push((path, arg.clone()));
        }
        shape::check_shape(&table).map_err(|(path, kind)| ctx.locate(&path, kind, &overridden))?;
        let value = toml::Value::Table(table);
        let mut cfg: Config = serde_path_to_error::deserialize(value)
            .map_err(|e| ctx.deserialize(&e, &overridden))?;
        cfg.source = ConfigSource {
            name: name.to_string(),
            base_dir: base_dir.to_path_buf(),
            text: text.to_string(),
            overrides: overrides.to_vec(),
        };
        cfg.validate()
            .map_err(|f| ctx.locate(&parse_dotted_indexed(&f.key), f.kind, &overridden))?;
        Ok(cfg)
    }

    /// The shipped demo configuration.
    pub fn demo() -> Result<Config, ConfigError> {
        Self::from_text(
            DEMO_TOML,
            "<embedded config/subject.toml>",
            Path::new("config"),
            &[],
        )
    }

    /// Stage two: ranges, relations and device caps.
    fn validate(&self) -> Result<(), Failure> {
        let caps = DeviceCaps::for_kind(self.stimulator.kind).map_err(|e| Failure {
            key: "stimulator.kind".to_string(),
            kind: ConfigErrorKind::Referenced {
                message: e.to_string(),
            },
        })?;
        let mut c = Checker::new();
        let rate_hz = self.loop_.rate_hz;
        self.subject.check(&mut c);
        self.session.check(&mut c);
        self.loop_.check(&mut c);
        self.rt.check(&mut c);
        self.telemetry.check(&mut c);
        self.goniometer.check(&mut c, rate_hz);
        self.stimulator.check(&mut c, &caps);
        self.safety.check(&mut c, &caps, rate_hz);
        if c.ok() {
            // Relations that need the individual values to be sane first.
            c.at_most(
                "stimulator.current_ma",
                self.stimulator.current_ma,
                self.safety.current_max_ma,
                " mA",
                "safety.current_max_ma",
            );
            let charge_uc = self.stimulator.current_ma * self.safety.pw_max_us * 1e-3;
            if charge_uc > self.safety.charge_max_uc {
                // Not an error: the supervisor lowers the pulse width so that I·PW stays under
                // the charge cap. It is an error only when no pulse at all would be possible.
                let pw_allowed_us =
                    self.safety.charge_max_uc / self.stimulator.current_ma.max(1e-9) * 1e3;
                c.at_least(
                    "safety.charge_max_uc",
                    pw_allowed_us,
                    f64::from(caps.pw_min_us),
                    " us of allowed pulse width at stimulator.current_ma",
                    "the device's smallest pulse",
                );
            }
        }
        self.controller
            .check(&mut c, self.safety.pw_max_us, self.safety.max_burst_s);
        self.leg.check(&mut c, &self.stimulator.channels);
        c.finish()
    }

    /// `controller.fis` resolved against the configuration file's directory.
    #[must_use]
    pub fn controller_fis_path(&self) -> Option<PathBuf> {
        self.controller.fis.as_ref().map(|p| {
            if p.is_absolute() {
                p.clone()
            } else {
                self.source.base_dir.join(p)
            }
        })
    }

    /// The effective configuration (file plus overrides) as TOML text, for recordings.
    #[must_use]
    pub fn effective_toml(&self) -> String {
        toml::to_string(self)
            .unwrap_or_else(|e| format!("# effective configuration could not be serialised: {e}\n"))
    }

    /// Index of the quadriceps channel in `stimulator.channels` (record slot).
    #[must_use]
    pub fn quadriceps_slot(&self) -> usize {
        self.leg
            .quadriceps_channel
            .and_then(|ch| self.stimulator.channels.iter().position(|&c| c == ch))
            .unwrap_or(0)
    }

    /// The recording path with `{subject}` and `{time}` expanded (`time` as UTC
    /// `YYYYMMDDTHHMMSSZ`); `None` when recording is disabled.
    #[must_use]
    pub fn record_path(&self, unix_time_s: u64) -> Option<PathBuf> {
        if self.session.record.is_empty() {
            return None;
        }
        let stamp = utc_stamp(unix_time_s);
        Some(PathBuf::from(
            self.session
                .record
                .replace("{subject}", &self.subject.id)
                .replace("{time}", &stamp),
        ))
    }
}

/// `YYYYMMDDTHHMMSSZ` for a Unix time (civil-from-days, proleptic Gregorian).
#[must_use]
pub fn utc_stamp(unix_time_s: u64) -> String {
    let days = (unix_time_s / 86_400) as i64;
    let secs = unix_time_s % 86_400;
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}{m:02}{d:02}T{:02}{:02}{:02}Z",
        secs / 3600,
        (secs / 60) % 60,
        secs % 60
    )
}

/// Parse `a.b[2].c` into segments.
fn parse_dotted_indexed(key: &str) -> Vec<PathSeg> {
    let mut out = Vec::new();
    for part in key.split('.') {
        let (name, rest) = part.split_once('[').map_or((part, ""), |(n, r)| (n, r));
        out.push(PathSeg::Key(name.to_string()));
        for idx in rest.split('[') {
            if let Some(i) = idx
                .trim_end_matches(']')
                .parse::<usize>()
                .ok()
                .filter(|_| !idx.is_empty())
            {
                out.push(PathSeg::Index(i));
            }
        }
    }
    out
}

/// Apply one `key=value` override to the value tree; returns the key path.
fn apply_override(table: &mut toml::Table, arg: &str) -> Result<Vec<PathSeg>, ConfigError> {
    let bad = |reason: String| {
        ConfigError::new(
            Location::Override {
                arg: arg.to_string(),
            },
            None,
            ConfigErrorKind::BadOverride { reason },
        )
    };
    let Some((key, raw)) = arg.split_once('=') else {
        return Err(bad(
            "expected key=value, e.g. --set loop.rate_hz=1000".to_string()
        ));
    };
    let key = key.trim();
    let segs: Vec<&str> = key.split('.').collect();
    if segs.iter().any(|s| {
        s.is_empty()
            || !s
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
    }) {
        return Err(bad(format!(
            "`{key}` is not a dotted key like safety.pw_max_us"
        )));
    }
    // A value that is not valid TOML is taken as a string (architecture.md §8) — unless it
    // is written as a number that TOML cannot hold (`1e309`, an integer beyond 64 bits).
    let parsed = toml::from_str::<toml::Table>(&format!("v = {raw}"))
        .ok()
        .and_then(|mut t| t.remove("v"));
    let value = match parsed {
        Some(v) => v,
        None if looks_numeric(raw.trim()) => {
            return Err(bad(format!(
                "`{}` is out of range for a number",
                raw.trim()
            )));
        }
        None => toml::Value::String(raw.to_string()),
    };
    let (last, parents) = segs
        .split_last()
        .ok_or_else(|| bad("empty key".to_string()))?;
    let mut cur = table;
    for (i, seg) in parents.iter().enumerate() {
        let entry = cur
            .entry(seg.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        cur = entry.as_table_mut().ok_or_else(|| {
            bad(format!(
                "`{}` is a value, not a table",
                segs[..=i].join(".")
            ))
        })?;
    }
    cur.insert(last.to_string(), value);
    Ok(parse_dotted(key))
}

/// Written as a decimal number (sign, digits, optional fraction and exponent).
fn looks_numeric(s: &str) -> bool {
    let s = s.strip_prefix(['+', '-']).unwrap_or(s);
    let (mantissa, exp) = s
        .split_once(['e', 'E'])
        .map_or((s, None), |(m, e)| (m, Some(e)));
    let digits = |t: &str| !t.is_empty() && t.chars().all(|c| c.is_ascii_digit() || c == '_');
    let mantissa_ok = match mantissa.split_once('.') {
        Some((i, f)) => digits(i) && (f.is_empty() || digits(f)),
        None => digits(mantissa),
    };
    let exp_ok = exp.is_none_or(|e| digits(e.strip_prefix(['+', '-']).unwrap_or(e)));
    mantissa_ok && exp_ok
}

/// What the error mapping needs to know about the input.
struct ErrorContext<'a> {
    text: &'a str,
    name: &'a str,
}

impl ErrorContext<'_> {
    fn syntax(&self, e: &toml::de::Error) -> ConfigError {
        let location = match e.span() {
            Some(span) => {
                let (line, col) = line_col(self.text, span.start);
                Location::File {
                    path: self.name.to_string(),
                    line,
                    col,
                }
            }
            None => Location::WholeFile {
                path: self.name.to_string(),
            },
        };
        let message = e
            .message()
            .lines()
            .next()
            .unwrap_or("invalid TOML")
            .to_string();
        ConfigError::new(location, None, ConfigErrorKind::Syntax { message })
    }

    fn deserialize(
        &self,
        e: &serde_path_to_error::Error<toml::de::Error>,
        overridden: &[(Vec<PathSeg>, String)],
    ) -> ConfigError {
        let mut path: Vec<PathSeg> = Vec::new();
        for seg in e.path() {
            match seg {
                serde_path_to_error::Segment::Map { key } => path.push(PathSeg::Key(key.clone())),
                serde_path_to_error::Segment::Seq { index } => path.push(PathSeg::Index(*index)),
                serde_path_to_error::Segment::Enum { .. }
                | serde_path_to_error::Segment::Unknown => {}
            }
        }
        let message = e.inner().message().to_string();
        let kind = classify_serde_message(&message, &mut path);
        self.locate(&path, kind, overridden)
    }

    /// Give `kind` about `path` its position: the `--set` argument that last set it (or a
    /// parent of it), else the key's place in the file.
    fn locate(
        &self,
        path: &[PathSeg],
        kind: ConfigErrorKind,
        overridden: &[(Vec<PathSeg>, String)],
    ) -> ConfigError {
        let key = if path.is_empty() {
            None
        } else {
            Some(render_path(path))
        };
        let from_override = overridden
            .iter()
            .rev()
            .find(|(p, _)| path.starts_with(p) || p.starts_with(path) && !path.is_empty());
        if let Some((_, arg)) = from_override {
            return ConfigError::new(Location::Override { arg: arg.clone() }, key, kind);
        }
        let location = match span_of(self.text, path) {
            Some(span) => {
                let (line, col) = line_col(self.text, span.start);
                Location::File {
                    path: self.name.to_string(),
                    line,
                    col,
                }
            }
            None => Location::WholeFile {
                path: self.name.to_string(),
            },
        };
        ConfigError::new(location, key, kind)
    }
}

/// serde_path_to_error already ends the path with an unknown field's name; a missing field's
/// name is only in the message.
fn push_unless_last(path: &mut Vec<PathSeg>, field: Option<String>) {
    if let Some(field) = field
        && path.last() != Some(&PathSeg::Key(field.clone()))
    {
        path.push(PathSeg::Key(field));
    }
}

/// Turn serde's message into expected/found, moving an unknown or missing field name onto the
/// path so that the error points at (or names) the key itself.
fn classify_serde_message(message: &str, path: &mut Vec<PathSeg>) -> ConfigErrorKind {
    let first = message.lines().next().unwrap_or(message).trim();
    let backticked = |s: &str| -> Option<String> {
        let start = s.find('`')? + 1;
        let end = s[start..].find('`')? + start;
        Some(s[start..end].to_string())
    };
    if let Some(rest) = first.strip_prefix("unknown field ") {
        push_unless_last(path, backticked(rest));
        let expected = rest
            .split_once("expected ")
            .map_or("(no keys here)", |(_, e)| e)
            .trim_start_matches("one of ");
        return ConfigErrorKind::UnknownKey {
            expected: expected.to_string(),
        };
    }
    if let Some(rest) = first.strip_prefix("missing field ") {
        push_unless_last(path, backticked(rest));
        return ConfigErrorKind::Missing {
            expected: "a value (this key is required)".to_string(),
        };
    }
    if let Some(rest) = first.strip_prefix("unknown variant ") {
        let found = backticked(rest).map_or_else(|| rest.to_string(), |v| format!("\"{v}\""));
        let expected = rest
            .split_once("expected ")
            .map_or("a known value", |(_, e)| e);
        return ConfigErrorKind::Invalid {
            expected: expected.to_string(),
            found,
        };
    }
    for prefix in ["invalid type: ", "invalid value: ", "invalid length "] {
        if let Some(rest) = first.strip_prefix(prefix)
            && let Some((found, expected)) = rest.split_once(", expected ")
        {
            return ConfigErrorKind::Invalid {
                expected: expected.to_string(),
                found: found.to_string(),
            };
        }
    }
    ConfigErrorKind::Invalid {
        expected: "a valid value".to_string(),
        found: first.to_string(),
    }
}

#[cfg(test)]
mod tests;
