//! Lexing helpers shared by the `.fis` and `.fll` importers: decoding, line splitting, numbers,
//! and quoting what was found for error messages.
//!
//! Owns nothing stateful; never panics on any input (the importers are fed arbitrary bytes in
//! tests).

use super::error::{FisParseError, FisParseErrorKind};

/// Longest excerpt of the input quoted in an error message.
const MAX_FOUND_CHARS: usize = 40;

/// The bytes as UTF-8 text, or an error at the line of the first invalid byte.
///
/// # Errors
/// [`FisParseErrorKind::NotText`] for invalid UTF-8 or NUL bytes.
pub fn decode<'a>(bytes: &'a [u8], file: &str) -> Result<&'a str, FisParseError> {
    let text = std::str::from_utf8(bytes).map_err(|e| {
        let upto = bytes.get(..e.valid_up_to()).unwrap_or(&[]);
        let line = upto.iter().filter(|b| **b == b'\n').count() + 1;
        FisParseError::new(file, line, FisParseErrorKind::NotText)
    })?;
    if let Some(pos) = text.find('\0') {
        let line = text.get(..pos).unwrap_or("").matches('\n').count() + 1;
        return Err(FisParseError::new(file, line, FisParseErrorKind::NotText));
    }
    Ok(text)
}

/// The lines of `text`, numbered from 1, with a trailing `\r` removed and a leading BOM
/// ignored.
pub fn numbered_lines(text: &str) -> impl Iterator<Item = (usize, &str)> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    text.split('\n')
        .enumerate()
        .map(|(i, l)| (i + 1, l.strip_suffix('\r').unwrap_or(l)))
}

/// A number as MATLAB and fuzzylite write them (`1`, `-0.5`, `1e-3`, `inf`, `-Inf`, `nan`).
#[must_use]
pub fn number(s: &str) -> Option<f64> {
    let s = s.trim();
    if s.is_empty() {
        return None;
    }
    s.parse::<f64>().ok()
}

/// An excerpt of `s` for "found ..." in an error message.
#[must_use]
pub fn found(s: &str) -> String {
    let s = s.trim();
    if s.is_empty() {
        return "nothing".to_string();
    }
    let mut out: String = s.chars().take(MAX_FOUND_CHARS).collect();
    if s.chars().count() > MAX_FOUND_CHARS {
        out.push_str("...");
    }
    format!("'{out}'")
}

/// `s` without one pair of surrounding single quotes, if it has them.
#[must_use]
pub fn unquote(s: &str) -> Option<&str> {
    let s = s.trim();
    s.strip_prefix('\'')?.strip_suffix('\'')
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_accept_both_tools_spellings() {
        assert_eq!(number("1.000"), Some(1.0));
        assert_eq!(number(" -Inf "), Some(f64::NEG_INFINITY));
        assert_eq!(number("inf"), Some(f64::INFINITY));
        assert!(number("nan").is_some_and(f64::is_nan));
        assert_eq!(number("1e-3"), Some(0.001));
        assert_eq!(number(""), None);
        assert_eq!(number("1,0"), None);
    }

    #[test]
    fn invalid_utf8_is_located() {
        let e = decode(b"a\nb\n\xff", "x.fis").expect_err("invalid");
        assert_eq!(e.line, 3);
        assert_eq!(e.kind, FisParseErrorKind::NotText);
        assert!(decode(b"a\0", "x").is_err());
    }

    #[test]
    fn found_excerpts_are_short_and_quoted() {
        assert_eq!(found(""), "nothing");
        assert_eq!(found("abc"), "'abc'");
        assert!(found(&"x".repeat(100)).ends_with("...'"));
    }

    #[test]
    fn lines_are_numbered_and_cr_stripped() {
        let v: Vec<_> = numbered_lines("\u{feff}a\r\nb").collect();
        assert_eq!(v, vec![(1, "a"), (2, "b")]);
    }
}
