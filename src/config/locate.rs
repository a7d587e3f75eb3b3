//! Finding where a dotted key sits in the configuration text, for error positions.
//!
//! Deserialisation runs on the merged value tree (file plus `--set` overrides), which has no
//! positions; when it or validation fails, the key path is looked up here in a spanned parse
//! of the original text.

use toml::de::{DeTable, DeValue};

/// One step of a key path.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum PathSeg {
    /// A table key.
    Key(String),
    /// An array index.
    Index(usize),
}

/// Render a path the way `--set` takes it: `stimulator.channels[1]`.
pub fn render_path(path: &[PathSeg]) -> String {
    let mut s = String::new();
    for seg in path {
        match seg {
            PathSeg::Key(k) => {
                if !s.is_empty() {
                    s.push('.');
                }
                s.push_str(k);
            }
            PathSeg::Index(i) => {
                s.push('[');
                s.push_str(&i.to_string());
                s.push(']');
            }
        }
    }
    s
}

/// Split a dotted key (`safety.pw_max_us`) into path segments.
pub fn parse_dotted(key: &str) -> Vec<PathSeg> {
    key.split('.')
        .map(|k| PathSeg::Key(k.to_string()))
        .collect()
}

/// 1-based line and column (in characters) of byte offset `pos` in `text`.
pub fn line_col(text: &str, pos: usize) -> (usize, usize) {
    let pos = pos.min(text.len());
    let before = text.get(..pos).unwrap_or(text);
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let col = before.get(line_start..).map_or(0, |s| s.chars().count()) + 1;
    (line, col)
}

/// Byte span of the deepest existing part of `path` in `text`.
///
/// For a key that exists, the span of the key itself; for a missing key, the span of its
/// nearest existing parent key; `None` when not even the first segment exists or the text
/// does not parse.
pub fn span_of(text: &str, path: &[PathSeg]) -> Option<std::ops::Range<usize>> {
    let root = DeTable::parse(text).ok()?;
    let mut best: Option<std::ops::Range<usize>> = None;
    let mut table: Option<&DeTable<'_>> = Some(root.get_ref());
    let mut value: Option<&DeValue<'_>> = None;
    for seg in path {
        match seg {
            PathSeg::Key(k) => {
                let t = match (table, value) {
                    (Some(t), _) => t,
                    (None, Some(v)) => v.as_table()?,
                    (None, None) => return best,
                };
                let Some((key, v)) = t
                    .iter()
                    .find(|(key, _)| key.get_ref().as_ref() == k.as_str())
                else {
                    return best;
                };
                best = Some(key.span());
                table = None;
                value = Some(v.get_ref());
                if let Some(inner) = v.get_ref().as_table() {
                    table = Some(inner);
                }
            }
            PathSeg::Index(i) => {
                let Some(arr) = value.and_then(|v| v.as_array()) else {
                    return best;
                };
                let Some(item) = arr.get(*i) else {
                    return best;
                };
                best = Some(item.span());
                table = item.get_ref().as_table();
                value = Some(item.get_ref());
            }
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_col_counts_from_one() {
        let text = "a = 1\nbb = 2\n";
        assert_eq!(line_col(text, 0), (1, 1));
        assert_eq!(line_col(text, 6), (2, 1));
        assert_eq!(line_col(text, 8), (2, 3));
    }

    #[test]
    fn finds_nested_keys_and_array_items() {
        let text = "[safety]\npw_max_us = 900\n[stimulator]\nchannels = [1, 9]\n";
        let s = span_of(text, &parse_dotted("safety.pw_max_us")).expect("span");
        assert_eq!(line_col(text, s.start), (2, 1));
        let mut p = parse_dotted("stimulator.channels");
        p.push(PathSeg::Index(1));
        let s = span_of(text, &p).expect("span");
        assert_eq!(line_col(text, s.start), (4, 16));
    }

    #[test]
    fn missing_key_points_at_parent() {
        let text = "x = 1\n[leg]\nplant = \"riener\"\n";
        let s = span_of(text, &parse_dotted("leg.fatigue")).expect("span");
        assert_eq!(line_col(text, s.start), (2, 2));
        assert!(span_of(text, &parse_dotted("nothing.here")).is_none());
    }

    #[test]
    fn dotted_keys_in_file_are_found() {
        let text = "leg.fatigue = true\n";
        let s = span_of(text, &parse_dotted("leg.fatigue")).expect("span");
        assert_eq!(line_col(text, s.start), (1, 5));
    }
}
