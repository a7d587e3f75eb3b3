//! Loading a fuzzy system from a file: the format is chosen by extension (`.fis`, `.fll`,
//! `.toml`), with content sniffing when the extension says nothing.
//!
//! Owns: format detection and the size limit (only regular files, see [`crate::files`]). Does file I/O (start-up only, never on the rt
//! path).

use std::path::Path;

use crate::files::{ReadFileError, read_regular};

use super::error::{FisLoadError, FisParseError};
use super::fll::parse_fll_bytes;
use super::matlab::parse_fis_bytes;
use super::spec::parse_toml;
use super::system::Fis;
use super::text::{decode, numbered_lines};

/// Largest system file accepted; real systems are a few kilobytes.
pub const MAX_FILE_BYTES: u64 = 16 * 1024 * 1024;

/// The file formats a fuzzy system can come in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FisFormat {
    /// MATLAB Fuzzy Logic Toolbox `.fis`.
    Matlab,
    /// fuzzylite `.fll`.
    Fll,
    /// The TOML form ([`super::FisSpec`]).
    Toml,
}

/// The format of `path` by its extension, else by its first meaningful line.
#[must_use]
pub fn detect_format(path: &Path, bytes: &[u8]) -> FisFormat {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("fis") => return FisFormat::Matlab,
        Some("fll") => return FisFormat::Fll,
        Some("toml") => return FisFormat::Toml,
        _ => {}
    }
    let text = String::from_utf8_lossy(bytes.get(..64 * 1024).unwrap_or(bytes));
    for (_, line) in numbered_lines(&text) {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') || line.starts_with('%') {
            continue;
        }
        if line.starts_with("[System]") {
            return FisFormat::Matlab;
        }
        if ["Engine:", "InputVariable:", "OutputVariable:", "RuleBlock:"]
            .iter()
            .any(|k| line.starts_with(k))
        {
            return FisFormat::Fll;
        }
        break;
    }
    FisFormat::Toml
}

/// Parse `bytes` as `format`; `file` names the source in errors.
///
/// # Errors
/// The first problem, as `FILE:LINE: ...`.
pub fn parse_as(format: FisFormat, bytes: &[u8], file: &str) -> Result<Fis, FisParseError> {
    match format {
        FisFormat::Matlab => parse_fis_bytes(bytes, file),
        FisFormat::Fll => parse_fll_bytes(bytes, file),
        FisFormat::Toml => parse_toml(decode(bytes, file)?, file),
    }
}

/// Read and parse the system at `path`.
///
/// # Errors
/// The file cannot be read, is too large, or does not parse.
pub fn load_path(path: &Path) -> Result<Fis, FisLoadError> {
    load_path_with_bytes(path).map(|(fis, _)| fis)
}

/// Read and parse the system at `path`, and keep the bytes it was parsed from (a session
/// records the text of every rule base it used).
///
/// # Errors
/// The file cannot be read, is too large, or does not parse.
pub fn load_path_with_bytes(path: &Path) -> Result<(Fis, Vec<u8>), FisLoadError> {
    let file = path.display().to_string();
    let bytes = read_regular(path, MAX_FILE_BYTES).map_err(|e| match e {
        ReadFileError::TooLarge { bytes, max } => FisLoadError::TooLarge {
            file: file.clone(),
            bytes,
            max,
        },
        other => FisLoadError::Io {
            file: file.clone(),
            reason: other.to_string(),
        },
    })?;
    let fis = parse_as(detect_format(path, &bytes), &bytes, &file)?;
    Ok((fis, bytes))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn extension_wins_and_content_decides_otherwise() {
        assert_eq!(
            detect_format(Path::new("a.FIS"), b"Engine: x"),
            FisFormat::Matlab
        );
        assert_eq!(detect_format(Path::new("a.fll"), b""), FisFormat::Fll);
        assert_eq!(
            detect_format(Path::new("a.toml"), b"[System]"),
            FisFormat::Toml
        );
        assert_eq!(
            detect_format(Path::new("a"), b"# made by fuzzylite\n\n[System]\n"),
            FisFormat::Matlab
        );
        assert_eq!(
            detect_format(Path::new("a.txt"), b"Engine: e\n"),
            FisFormat::Fll
        );
        assert_eq!(
            detect_format(Path::new("a"), b"name = 'x'\n"),
            FisFormat::Toml
        );
    }

    #[test]
    fn missing_file_is_an_io_error_naming_it() {
        let e = load_path(Path::new("/nonexistent/x.fis")).expect_err("missing");
        assert!(
            e.to_string().starts_with("/nonexistent/x.fis: cannot read"),
            "{e}"
        );
    }
}
