//! Stage 1½: the shape of the value tree before it is deserialised. serde would take an array
//! for a section (`--set safety=[]` resets the subject's caps to their defaults,
//! `safety=[200,40]` sets them by field order), and TOML's `nan` and `inf` would reach checks
//! that compare them (a NaN compares false, so a range check written as `v > max` would pass).
//!
//! Invariants: wherever the schema has a section (a table in the serialised defaults), the
//! input holds a table or nothing; no float anywhere in the input is NaN or infinite.

use std::sync::OnceLock;

use super::error::ConfigErrorKind;
use super::locate::PathSeg;

/// The defaults as a value tree: every place where the schema has a section is a table.
fn reference() -> Option<&'static toml::Table> {
    static REF: OnceLock<Option<toml::Table>> = OnceLock::new();
    REF.get_or_init(|| {
        let cfg: super::Config = toml::from_str(super::DEMO_TOML).ok()?;
        match toml::Value::try_from(&cfg).ok()? {
            toml::Value::Table(t) => Some(t),
            _ => None,
        }
    })
    .as_ref()
}

/// What a TOML value is, in words.
fn kind_of(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => format!("string {s:?}"),
        toml::Value::Integer(i) => format!("integer {i}"),
        toml::Value::Float(f) => format!("float {f}"),
        toml::Value::Boolean(b) => format!("boolean {b}"),
        toml::Value::Datetime(d) => format!("date {d}"),
        toml::Value::Array(_) => "an array".to_string(),
        toml::Value::Table(_) => "a table".to_string(),
    }
}

/// The first place where `input` breaks the shape rules, with what is wrong there.
pub(super) fn check_shape(input: &toml::Table) -> Result<(), (Vec<PathSeg>, ConfigErrorKind)> {
    let mut path = Vec::new();
    walk_table(input, reference(), &mut path)
}

fn walk_table(
    t: &toml::Table,
    reference: Option<&toml::Table>,
    path: &mut Vec<PathSeg>,
) -> Result<(), (Vec<PathSeg>, ConfigErrorKind)> {
    for (k, v) in t {
        path.push(PathSeg::Key(k.clone()));
        let r = reference.and_then(|r| r.get(k));
        if let Some(toml::Value::Table(rt)) = r {
            match v {
                toml::Value::Table(vt) => walk_table(vt, Some(rt), path)?,
                other => {
                    return Err((
                        path.clone(),
                        ConfigErrorKind::Invalid {
                            expected: format!("a table ([{}])", super::locate::render_path(path)),
                            found: kind_of(other),
                        },
                    ));
                }
            }
        } else {
            walk_value(v, path)?;
        }
        path.pop();
    }
    Ok(())
}

fn walk_value(
    v: &toml::Value,
    path: &mut Vec<PathSeg>,
) -> Result<(), (Vec<PathSeg>, ConfigErrorKind)> {
    match v {
        toml::Value::Float(f) if !f.is_finite() => Err((
            path.clone(),
            ConfigErrorKind::Invalid {
                expected: "a finite number".to_string(),
                found: f.to_string(),
            },
        )),
        toml::Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                path.push(PathSeg::Index(i));
                walk_value(x, path)?;
                path.pop();
            }
            Ok(())
        }
        toml::Value::Table(t) => walk_table(t, None, path),
        _ => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check(text: &str) -> Result<(), (Vec<PathSeg>, ConfigErrorKind)> {
        check_shape(&toml::from_str(text).expect("toml"))
    }

    #[test]
    fn the_reference_knows_the_sections() {
        let r = reference().expect("the demo serialises");
        for s in ["safety", "goniometer", "controller", "leg", "telemetry"] {
            assert!(r.get(s).is_some_and(toml::Value::is_table), "{s}");
        }
    }

    #[test]
    fn an_array_for_a_section_is_refused() {
        let (path, kind) = check("safety = [200, 40]\n").expect_err("refused");
        assert_eq!(path, vec![PathSeg::Key("safety".into())]);
        assert!(matches!(kind, ConfigErrorKind::Invalid { ref found, .. } if found == "an array"));
        assert!(check("[controller]\ntrajectory = []\n").is_err());
        assert!(check("[safety]\npw_max_us = 200.0\n").is_ok());
    }

    #[test]
    fn nan_and_inf_are_refused_anywhere() {
        for text in [
            "[goniometer]\nrail_high_v = nan\n",
            "[goniometer]\nrail_high_v = inf\n",
            "[leg]\nx = [1.0, -inf]\n",
        ] {
            let (_, kind) = check(text).expect_err(text);
            assert!(
                matches!(kind, ConfigErrorKind::Invalid { ref expected, .. } if expected == "a finite number"),
                "{text}: {kind:?}"
            );
        }
    }
}
