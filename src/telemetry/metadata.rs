//! The recording's metadata records: `fesd.session` (written first: who, what, how) and
//! `fesd.summary` (written last: what the session did). MCAP metadata is a map of strings;
//! the key names below are part of the recording format (the replay room reads them).
//!
//! Must not: do I/O.

use std::collections::BTreeMap;

use crate::config::{Config, utc_stamp};
use crate::telemetry::SessionSummary;

use super::events::{FAULT_NAMES, SUPERVISOR_STATE_NAMES, name_of};

/// Name of the metadata record written when the recording opens.
pub const SESSION_METADATA: &str = "fesd.session";
/// Name of the metadata record written when the recording closes.
pub const SUMMARY_METADATA: &str = "fesd.summary";
/// Version of the recording layout (channels, field names, metadata keys). Bump it when a
/// field changes meaning; adding fields keeps it.
pub const RECORDING_FORMAT: &str = "fesd-recording/1";

/// Keys of `fesd.session`.
pub mod keys {
    /// [`super::RECORDING_FORMAT`].
    pub const FORMAT: &str = "format";
    /// fesd's version.
    pub const FESD_VERSION: &str = "fesd_version";
    /// How the session ran: `run`, `simulate` or `replay`.
    pub const MODE: &str = "mode";
    /// The configuration file as the user named it.
    pub const CONFIG_NAME: &str = "config_name";
    /// The configuration file's text as read.
    pub const CONFIG_TOML: &str = "config_toml";
    /// The effective configuration (file + overrides + defaults) as TOML.
    pub const EFFECTIVE_TOML: &str = "effective_toml";
    /// The `--set` overrides as a JSON array of strings, in order.
    pub const OVERRIDES: &str = "overrides";
    /// `subject.id`.
    pub const SUBJECT_ID: &str = "subject_id";
    /// Session start, wall clock [ns since the Unix epoch]; `log_time` = this + `t_ns`.
    pub const START_TIME_NS: &str = "start_time_unix_ns";
    /// Session start as UTC `YYYYMMDDTHHMMSSZ`.
    pub const START_TIME_UTC: &str = "start_time_utc";
    /// Loop rate [Hz].
    pub const LOOP_RATE_HZ: &str = "loop_rate_hz";
    /// The goniometer driver that produced the samples.
    pub const GONIOMETER: &str = "goniometer_kind";
    /// The stimulator driver that received the commands.
    pub const STIMULATOR: &str = "stimulator_kind";
    /// `controller.kind`.
    pub const CONTROLLER: &str = "controller_kind";
    /// `leg.plant`.
    pub const PLANT: &str = "leg_plant";
    /// `leg.seed`: the simulated leg's PRNG seed.
    pub const SEED: &str = "leg_seed";
    /// The clock that drove the loop: `monotonic` or `virtual`.
    pub const CLOCK: &str = "clock";
}

/// Who and what a recording is about, as its writer knows at open.
#[derive(Debug, Clone)]
pub struct SessionInfo<'a> {
    /// The validated configuration (original text and overrides in `cfg.source`).
    pub cfg: &'a Config,
    /// Session start, wall clock [ns since the Unix epoch].
    pub start_unix_ns: u64,
    /// `run`, `simulate` or `replay`.
    pub mode: &'a str,
    /// Goniometer driver name actually used (`Goniometer::name`).
    pub goniometer_kind: &'a str,
    /// Stimulator driver name actually used (`Stimulator::name`).
    pub stimulator_kind: &'a str,
    /// `monotonic` (real loop) or `virtual` (simulate, replay).
    pub clock: &'a str,
}

/// The `fesd.session` map.
#[must_use]
pub fn session_metadata(info: &SessionInfo<'_>) -> BTreeMap<String, String> {
    let cfg = info.cfg;
    let mut m = BTreeMap::new();
    let mut put = |k: &str, v: String| {
        m.insert(k.to_string(), v);
    };
    put(keys::FORMAT, RECORDING_FORMAT.to_string());
    put(keys::FESD_VERSION, env!("CARGO_PKG_VERSION").to_string());
    put(keys::MODE, info.mode.to_string());
    put(keys::CONFIG_NAME, cfg.source.name.clone());
    put(keys::CONFIG_TOML, cfg.source.text.clone());
    put(keys::EFFECTIVE_TOML, cfg.effective_toml());
    put(
        keys::OVERRIDES,
        serde_json::to_string(&cfg.source.overrides).unwrap_or_else(|_| "[]".to_string()),
    );
    put(keys::SUBJECT_ID, cfg.subject.id.clone());
    put(keys::START_TIME_NS, info.start_unix_ns.to_string());
    put(
        keys::START_TIME_UTC,
        utc_stamp(info.start_unix_ns / 1_000_000_000),
    );
    put(keys::LOOP_RATE_HZ, cfg.loop_.rate_hz.to_string());
    put(keys::GONIOMETER, info.goniometer_kind.to_string());
    put(keys::STIMULATOR, info.stimulator_kind.to_string());
    put(keys::CONTROLLER, cfg.controller.kind.name().to_string());
    put(
        keys::PLANT,
        serde_json::to_value(cfg.leg.plant)
            .ok()
            .and_then(|v| v.as_str().map(str::to_string))
            .unwrap_or_default(),
    );
    put(keys::SEED, cfg.leg.seed.to_string());
    put(keys::CLOCK, info.clock.to_string());
    m
}

/// The `fesd.summary` map: every field of the summary as a string (nested values as dotted
/// keys; the cycle list as its length, since `/fesd/cycle` holds the cycles), the fault and
/// state names, the printed summary, and the recorder's own totals in `extra`.
#[must_use]
pub fn summary_metadata(
    summary: &SessionSummary,
    extra: &[(String, String)],
) -> BTreeMap<String, String> {
    let mut m = BTreeMap::new();
    if let Ok(serde_json::Value::Object(obj)) = serde_json::to_value(summary) {
        for (k, v) in obj {
            if k == "cycles" {
                let n = v.as_array().map_or(0, Vec::len);
                m.insert("cycles".to_string(), n.to_string());
                continue;
            }
            flatten(&k, &v, &mut m);
        }
    }
    let names: Vec<&str> = FAULT_NAMES
        .iter()
        .filter(|(bit, _)| summary.fault_flags & bit != 0)
        .map(|(_, n)| *n)
        .collect();
    m.insert("fault_names".to_string(), names.join(","));
    m.insert(
        "supervisor_state_name".to_string(),
        name_of(SUPERVISOR_STATE_NAMES, u32::from(summary.supervisor_state)).to_string(),
    );
    m.insert("text".to_string(), summary.to_string());
    for (k, v) in extra {
        m.insert(k.clone(), v.clone());
    }
    m
}

fn flatten(prefix: &str, v: &serde_json::Value, m: &mut BTreeMap<String, String>) {
    match v {
        serde_json::Value::Object(obj) => {
            for (k, v) in obj {
                flatten(&format!("{prefix}.{k}"), v, m);
            }
        }
        serde_json::Value::Null => {}
        serde_json::Value::String(s) => {
            m.insert(prefix.to_string(), s.clone());
        }
        other => {
            m.insert(prefix.to_string(), other.to_string());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::CycleRecord;
    use crate::rt::LatencySummary;

    #[test]
    fn session_metadata_names_config_subject_and_time() {
        let cfg = Config::from_text(
            crate::config::DEMO_TOML,
            "subject.toml",
            std::path::Path::new("config"),
            &["loop.rate_hz=1000".to_string()],
        )
        .expect("demo config is valid");
        let info = SessionInfo {
            cfg: &cfg,
            start_unix_ns: 951_782_400_123_456_789,
            mode: "simulate",
            goniometer_kind: "sim",
            stimulator_kind: "sim",
            clock: "virtual",
        };
        let m = session_metadata(&info);
        assert_eq!(m[keys::SUBJECT_ID], "demo");
        assert_eq!(m[keys::LOOP_RATE_HZ], "1000");
        assert_eq!(m[keys::START_TIME_NS], "951782400123456789");
        assert_eq!(m[keys::START_TIME_UTC], "20000229T000000Z");
        assert_eq!(m[keys::OVERRIDES], r#"["loop.rate_hz=1000"]"#);
        assert_eq!(m[keys::CONFIG_TOML], crate::config::DEMO_TOML);
        assert_eq!(m[keys::PLANT], "riener");
        assert_eq!(m[keys::SEED], "1");
        // the effective TOML reloads to the same configuration
        let again = Config::from_text(
            &m[keys::EFFECTIVE_TOML],
            "effective",
            std::path::Path::new("config"),
            &[],
        )
        .expect("effective TOML is a valid configuration");
        assert_eq!(again.loop_.rate_hz, 1000);
    }

    #[test]
    fn summary_metadata_flattens_every_field() {
        let mut s = SessionSummary::new(0.01);
        s.ticks = 10;
        s.cycles.push(CycleRecord::default());
        s.fault_flags = crate::safety::FaultFlags::ANGLE_LIMIT;
        s.supervisor_state = 3;
        s.latency = Some(LatencySummary {
            p99_us: 12.5,
            ..LatencySummary::default()
        });
        let m = summary_metadata(&s, &[("messages./fesd/state".into(), "10".into())]);
        assert_eq!(m["ticks"], "10");
        assert_eq!(m["cycles"], "1");
        assert_eq!(m["latency.p99_us"], "12.5");
        assert_eq!(m["fault_names"], "angle_limit");
        assert_eq!(m["supervisor_state_name"], "faulted");
        assert_eq!(m["messages./fesd/state"], "10");
        assert!(m["text"].contains("10 ticks"));
    }
}
