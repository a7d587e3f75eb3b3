//! The Foxglove layout shipped in `scripts/foxglove/fesd-session.json` opens a fresh recording
//! with its panels ready: every topic it names is in the recording, every field it plots is in
//! that topic's schema (arrays indexed within their length), and every panel is in the layout.

use std::collections::BTreeSet;
use std::path::Path;
use std::process::Command;

use fesd::replay::Recording;
use fesd::telemetry::{CdrMessage, CycleMsg, StateMsg};
use serde_json::Value;

fn layout() -> Value {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/foxglove/fesd-session.json");
    let text = std::fs::read_to_string(&path).expect("the layout file exists");
    serde_json::from_str(&text).expect("the layout is JSON")
}

/// Every message path (`/topic.field[index]`) and topic the panels name.
fn paths(layout: &Value) -> Vec<String> {
    let mut out = Vec::new();
    for panel in layout["configById"]
        .as_object()
        .expect("configById")
        .values()
    {
        if let Some(p) = panel["paths"].as_array() {
            out.extend(
                p.iter()
                    .map(|p| p["value"].as_str().expect("value").to_string()),
            );
        }
        if let Some(t) = panel["topicPath"].as_str() {
            out.push(t.to_string());
        }
    }
    out
}

/// Field name → array length (0 for a scalar) of a ros2msg schema, constants left out.
fn schema_fields(text: &str) -> Vec<(String, usize)> {
    text.lines()
        .map(|l| l.split('#').next().unwrap_or_default().trim())
        .filter(|l| !l.is_empty() && !l.contains('='))
        .filter_map(|l| {
            let mut it = l.split_whitespace();
            let (ty, name) = (it.next()?, it.next()?);
            let len = ty
                .split_once('[')
                .and_then(|(_, n)| n.trim_end_matches(']').parse().ok())
                .unwrap_or(0);
            Some((name.to_string(), len))
        })
        .collect()
}

fn panel_ids(node: &Value, out: &mut BTreeSet<String>) {
    match node {
        Value::String(id) => {
            out.insert(id.clone());
        }
        Value::Object(o) => {
            panel_ids(&o["first"], out);
            panel_ids(&o["second"], out);
        }
        _ => panic!("unexpected layout node {node}"),
    }
}

#[test]
fn every_topic_and_field_of_the_layout_is_in_a_fresh_recording() {
    let dir = tempfile::tempdir().expect("temporary directory");
    let rec_path = dir.path().join("fresh.mcap");
    let config = Path::new(env!("CARGO_MANIFEST_DIR")).join("config/subject.toml");
    let status = Command::new(env!("CARGO_BIN_EXE_fesd"))
        .args(["simulate", "-q", "--duration", "20", "--config"])
        .arg(&config)
        .arg("--out")
        .arg(&rec_path)
        .status()
        .expect("fesd runs");
    assert!(status.success());
    let rec = Recording::open(&rec_path).expect("recording opens");
    let event_fields: Vec<(String, usize)> = serde_json::to_value(&rec.events()[0])
        .expect("event serialises")
        .as_object()
        .expect("object")
        .keys()
        .map(|k| (k.clone(), 0))
        .collect();
    let layout = layout();
    let all = paths(&layout);
    assert!(all.len() >= 10, "the layout plots the session: {all:?}");
    for path in all {
        let (topic, field) = path.split_once('.').unwrap_or((&path, ""));
        assert!(rec.message_count(topic) > 0, "{path}: no {topic} messages");
        let fields = match topic {
            "/fesd/state" => schema_fields(&StateMsg::schema_text()),
            "/fesd/cycle" => schema_fields(&CycleMsg::schema_text()),
            "/fesd/event" => event_fields.clone(),
            other => panic!("{path}: the test does not know {other}"),
        };
        if field.is_empty() {
            continue;
        }
        let (name, index) = match field.split_once('[') {
            Some((n, i)) => (
                n,
                Some(i.trim_end_matches(']').parse::<usize>().expect("index")),
            ),
            None => (field, None),
        };
        let (_, len) = fields
            .iter()
            .find(|(f, _)| f == name)
            .unwrap_or_else(|| panic!("{path}: {topic} has no field {name}"));
        match index {
            Some(i) => assert!(i < *len, "{path}: index beyond the array of {len}"),
            None => assert_eq!(*len, 0, "{path}: an array plotted without an index"),
        }
    }
    let mut placed = BTreeSet::new();
    panel_ids(&layout["layout"], &mut placed);
    let configured: BTreeSet<String> = layout["configById"]
        .as_object()
        .expect("configById")
        .keys()
        .cloned()
        .collect();
    assert_eq!(
        placed, configured,
        "every configured panel is placed, and only those"
    );
}
