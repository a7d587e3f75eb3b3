//! The rooms of `src/` import one way: every `crate::ROOM` path a room's non-test code names
//! must be a room on a lower layer of the table in `src/lib.rs`'s doc (`layer N: room ...`).
//! A new room must be placed in that table before it can be used.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// `room -> layer` from the `layer N: a b c` lines of the crate doc.
fn layers() -> BTreeMap<String, u32> {
    let lib = std::fs::read_to_string("src/lib.rs").expect("src/lib.rs");
    let mut out = BTreeMap::new();
    for line in lib.lines() {
        let Some(rest) = line.trim_start_matches("//!").trim().strip_prefix("layer ") else {
            continue;
        };
        let Some((n, rooms)) = rest.split_once(':') else {
            continue;
        };
        let n: u32 = n.trim().parse().expect("a layer number");
        for room in rooms.split_whitespace() {
            out.insert(room.to_string(), n);
        }
    }
    assert!(
        out.len() >= 10,
        "the layer table in src/lib.rs is missing: {out:?}"
    );
    out
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).expect("readable src dir") {
        let path = entry.expect("dir entry").path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// Files that are test modules (declared under `#[cfg(test)]` by their parent).
fn test_module_files(files: &[PathBuf]) -> Vec<PathBuf> {
    let mut tests = Vec::new();
    for f in files {
        let text = std::fs::read_to_string(f).expect("source");
        let lines: Vec<&str> = text.lines().collect();
        for (i, l) in lines.iter().enumerate() {
            let l = l.trim();
            if let Some(name) = l.strip_prefix("mod ").and_then(|r| r.strip_suffix(';'))
                && i > 0
                && lines[i - 1].trim() == "#[cfg(test)]"
            {
                let dir = f.with_extension("");
                tests.push(dir.join(format!("{name}.rs")));
                tests.push(f.parent().expect("parent").join(format!("{name}.rs")));
            }
        }
    }
    tests
}

/// The rooms `text` names as `crate::ROOM` (also inside `use crate::{a, b}` groups), up to
/// the first `#[cfg(test)]` (test code may reach anywhere).
fn named_rooms(text: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    for (n, line) in text.lines().enumerate() {
        if line.trim() == "#[cfg(test)]" {
            break;
        }
        let code = line.split("//").next().unwrap_or("");
        for (i, _) in code.match_indices("crate::") {
            let rest = &code[i + "crate::".len()..];
            if let Some(group) = rest.strip_prefix('{') {
                for item in group.split([',', '}']) {
                    let room: String = item
                        .trim()
                        .chars()
                        .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                        .collect();
                    if !room.is_empty() {
                        out.push((n + 1, room));
                    }
                }
            } else {
                let room: String = rest
                    .chars()
                    .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                    .collect();
                out.push((n + 1, room));
            }
        }
    }
    out
}

#[test]
fn every_room_imports_only_rooms_below_it() {
    let layers = layers();
    let mut files = Vec::new();
    rust_files(Path::new("src"), &mut files);
    let tests = test_module_files(&files);
    let mut violations = Vec::new();
    for f in &files {
        if tests.contains(f) {
            continue;
        }
        let rel = f.strip_prefix("src").expect("under src");
        let Some(room) = rel.components().next().and_then(|c| c.as_os_str().to_str()) else {
            continue;
        };
        let room = room.trim_end_matches(".rs");
        if matches!(room, "lib" | "main" | "test_alloc") {
            continue;
        }
        let Some(&own) = layers.get(room) else {
            violations.push(format!(
                "{}: room `{room}` is not in the layer table of src/lib.rs",
                f.display()
            ));
            continue;
        };
        let text = std::fs::read_to_string(f).expect("source");
        for (line, used) in named_rooms(&text) {
            if used == room {
                continue;
            }
            match layers.get(&used) {
                Some(&l) if l < own => {}
                Some(&l) => violations.push(format!(
                    "{}:{line}: `{room}` (layer {own}) uses crate::{used} (layer {l})",
                    f.display()
                )),
                None => violations.push(format!(
                    "{}:{line}: `{room}` uses crate::{used}, which is not a room of the layer table",
                    f.display()
                )),
            }
        }
    }
    assert!(
        violations.is_empty(),
        "upward imports:\n{}",
        violations.join("\n")
    );
}

#[test]
fn the_scanner_sees_grouped_imports_and_stops_at_test_code() {
    let text =
        "use crate::{config::X, rt};\nlet a = crate::model::f();\n#[cfg(test)]\nuse crate::cli;\n";
    let rooms: Vec<String> = named_rooms(text).into_iter().map(|(_, r)| r).collect();
    assert_eq!(rooms, ["config", "rt", "model"]);
}
