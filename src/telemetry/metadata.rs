//! The recording's metadata records: `fesd.session` (written first: who, what, how) and
//! `fesd.summary` (written last: what the session did). MCAP metadata is a map of strings;
//! the key names below are part of the recording format (the replay room reads them).
//!
//! Must not: do I/O.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::config::utc_stamp;
use crate::telemetry::SessionSummary;

use super::events::{fault_names, name_of, supervisor_state_names};

/// Name of the metadata record written when the recording opens.
pub const SESSION_METADATA: &str = "fesd.session";
/// Name of the metadata record written when the recording closes.
pub const SUMMARY_METADATA: &str = "fesd.summary";
/// Version of the recording layout (channels, field names, metadata keys). Bump it when a
/// field changes meaning or replay needs a field an older file lacks; adding optional fields
/// keeps it.
///
/// Version 2 holds every input of a tick (what replay feeds back): each sample's adapter
/// status beside the conditioning's verdict, the loop's stop request and external fault bits,
/// the goniometer's and the stimulator's answers, the goniometer sample rate and the text of
/// every rule base. Version 3 adds the c2c adaptive gain's estimate and gain, the burst pulse
/// width and the dose-finding step to `/fesd/cycle`. Older recordings are refused with one line
/// naming their version (their cycle messages do not decode as version 3's).
pub const RECORDING_FORMAT: &str = "fesd-recording/3";
/// The versions a reader knows; [`RECORDING_FORMAT`] is the newest.
pub const KNOWN_FORMATS: [&str; 3] = ["fesd-recording/1", "fesd-recording/2", RECORDING_FORMAT];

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
    /// The goniometer's sample rate the conditioning was designed for [Hz].
    pub const SAMPLE_RATE_HZ: &str = "goniometer_sample_rate_hz";
    /// Every rule-base file the session used, as a JSON array of `{key, name, text}`.
    pub const RULE_BASES: &str = "rule_bases";
    /// For a replayed session: the recording it replays (replay sets it).
    pub const REPLAY_OF: &str = "replay_of";
}

/// The text of a rule base a session used, as the recording keeps it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct RuleBaseText {
    /// The configuration key that chose it (`controller.fis`).
    pub key: String,
    /// The file as named (or `<built-in ...>`).
    pub name: String,
    /// Its text, as read.
    pub text: String,
}

/// Where a session's configuration came from: what the session plan records.
#[derive(Debug, Clone, PartialEq)]
pub struct Provenance {
    /// The configuration file as the user named it.
    pub config_name: String,
    /// The file's text as read.
    pub config_text: String,
    /// The effective configuration (file + overrides + defaults) as TOML.
    pub effective_toml: String,
    /// The `--set` overrides, in order.
    pub overrides: Vec<String>,
    /// `subject.id`.
    pub subject_id: String,
    /// Loop rate [Hz].
    pub rate_hz: u32,
    /// `controller.kind`.
    pub controller_kind: &'static str,
    /// `leg.plant`.
    pub plant: &'static str,
    /// `leg.seed`.
    pub seed: u64,
    /// Every rule base the controller uses.
    pub rule_bases: Vec<RuleBaseText>,
    /// The recording this session replays (`fesd replay --mode closed`); `overrides` then
    /// lists the changes made to its configuration.
    pub replay_of: Option<String>,
}

/// Who and what a recording is about, as its writer knows at open.
#[derive(Debug, Clone)]
pub struct SessionInfo<'a> {
    /// Where the configuration came from.
    pub provenance: &'a Provenance,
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
    /// The goniometer's sample rate [Hz].
    pub sample_rate_hz: f64,
}

/// The `fesd.session` map.
#[must_use]
pub fn session_metadata(info: &SessionInfo<'_>) -> BTreeMap<String, String> {
    let p = info.provenance;
    let mut m = BTreeMap::new();
    let mut put = |k: &str, v: String| {
        m.insert(k.to_string(), v);
    };
    put(keys::FORMAT, RECORDING_FORMAT.to_string());
    put(keys::FESD_VERSION, env!("CARGO_PKG_VERSION").to_string());
    put(keys::MODE, info.mode.to_string());
    put(keys::CONFIG_NAME, p.config_name.clone());
    put(keys::CONFIG_TOML, p.config_text.clone());
    put(keys::EFFECTIVE_TOML, p.effective_toml.clone());
    put(
        keys::OVERRIDES,
        serde_json::to_string(&p.overrides).unwrap_or_else(|_| "[]".to_string()),
    );
    put(keys::SUBJECT_ID, p.subject_id.clone());
    put(keys::START_TIME_NS, info.start_unix_ns.to_string());
    put(
        keys::START_TIME_UTC,
        utc_stamp(info.start_unix_ns / 1_000_000_000),
    );
    put(keys::LOOP_RATE_HZ, p.rate_hz.to_string());
    put(keys::GONIOMETER, info.goniometer_kind.to_string());
    put(keys::STIMULATOR, info.stimulator_kind.to_string());
    put(keys::CONTROLLER, p.controller_kind.to_string());
    put(keys::PLANT, p.plant.to_string());
    put(keys::SEED, p.seed.to_string());
    put(keys::CLOCK, info.clock.to_string());
    // `{:?}` prints an f64 exactly (round trip), which replay needs to rebuild the filters.
    put(keys::SAMPLE_RATE_HZ, format!("{:?}", info.sample_rate_hz));
    put(
        keys::RULE_BASES,
        serde_json::to_string(&p.rule_bases).unwrap_or_else(|_| "[]".to_string()),
    );
    if let Some(of) = &p.replay_of {
        put(keys::REPLAY_OF, of.clone());
    }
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
    let names: Vec<&str> = fault_names()
        .filter(|(bit, _)| summary.fault_flags & bit != 0)
        .map(|(_, n)| n)
        .collect();
    m.insert("fault_names".to_string(), names.join(","));
    m.insert(
        "supervisor_state_name".to_string(),
        name_of(
            supervisor_state_names(),
            u32::from(summary.supervisor_state),
        )
        .to_string(),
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
    use crate::config::Config;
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
        let provenance = Provenance {
            config_name: cfg.source.name.clone(),
            config_text: cfg.source.text.clone(),
            effective_toml: cfg.effective_toml(),
            overrides: cfg.source.overrides.clone(),
            subject_id: cfg.subject.id.clone(),
            rate_hz: cfg.loop_.rate_hz,
            controller_kind: cfg.controller.kind.name(),
            plant: cfg.leg.plant.name(),
            seed: cfg.leg.seed,
            rule_bases: vec![RuleBaseText {
                key: "controller.fis".into(),
                name: "<built-in>".into(),
                text: crate::control::C2C_DEFAULT_FIS.into(),
            }],
            replay_of: None,
        };
        let info = SessionInfo {
            provenance: &provenance,
            start_unix_ns: 951_782_400_123_456_789,
            mode: "simulate",
            goniometer_kind: "sim",
            stimulator_kind: "sim",
            clock: "virtual",
            sample_rate_hz: 1000.0,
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
        assert_eq!(m[keys::SAMPLE_RATE_HZ], "1000.0");
        let rules: Vec<RuleBaseText> =
            serde_json::from_str(&m[keys::RULE_BASES]).expect("rule bases are JSON");
        assert_eq!(rules.len(), 1);
        assert_eq!(rules[0].text, crate::control::C2C_DEFAULT_FIS);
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
