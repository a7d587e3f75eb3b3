//! Unit tests of the loader: positions, overrides, caps.

use super::*;

fn load(text: &str, overrides: &[&str]) -> Result<Config, ConfigError> {
    let ov: Vec<String> = overrides.iter().map(|s| (*s).to_string()).collect();
    Config::from_text(text, "t.toml", Path::new("."), &ov)
}

const MIN: &str = "[subject]\nid = \"S01\"\n";

#[test]
fn demo_config_loads() {
    let cfg = Config::demo().expect("demo config is valid");
    assert_eq!(cfg.leg.plant, PlantKind::Riener);
    assert_eq!(cfg.leg.fmax_scale, 0.45);
    assert!(cfg.leg.fatigue.is_on());
    assert!(!cfg.rt.required);
    assert_eq!(cfg.loop_.rate_hz, 100);
}

#[test]
fn minimal_config_takes_safe_defaults() {
    let cfg = load(MIN, &[]).expect("valid");
    assert!(
        cfg.rt.required,
        "rt is required unless a config says otherwise"
    );
    assert_eq!(
        cfg.controller.kind,
        ControllerKind::PendulumTest,
        "default controller stimulates nothing"
    );
    assert_eq!(cfg.stimulator.kind, StimulatorKind::Sim);
}

#[test]
fn missing_subject_id_is_an_error() {
    let e = load("[subject]\nheight_m = 1.8\n", &[]).expect_err("no id");
    assert_eq!(e.key.as_deref(), Some("subject.id"));
    assert!(matches!(e.kind, ConfigErrorKind::Missing { .. }), "{e}");
    assert!(
        e.to_string().starts_with("t.toml:1:2: subject.id: missing"),
        "{e}"
    );
}

#[test]
fn unknown_key_points_at_the_key() {
    let e = load("[subject]\nid = \"S\"\n[safety]\npw_max = 100\n", &[]).expect_err("unknown");
    assert_eq!(e.to_string().split(": ").next(), Some("t.toml:4:1"), "{e}");
    assert_eq!(e.key.as_deref(), Some("safety.pw_max"));
    assert!(matches!(e.kind, ConfigErrorKind::UnknownKey { .. }));
    assert!(
        e.to_string().contains("pw_max_us"),
        "lists the allowed keys: {e}"
    );
}

#[test]
fn wrong_type_names_expected_and_found() {
    let e = load("[subject]\nid = \"S\"\n[loop]\nrate_hz = \"fast\"\n", &[]).expect_err("type");
    let s = e.to_string();
    assert!(s.starts_with("t.toml:4:1: loop.rate_hz: expected"), "{s}");
    assert!(s.contains("found string"), "{s}");
}

#[test]
fn device_cap_cannot_be_exceeded() {
    let e = load(&format!("{MIN}[stimulator]\nkind = \"rehastim\"\nport = \"/dev/null\"\n[safety]\npw_max_us = 600\n"), &[])
        .expect_err("above cap");
    let s = e.to_string();
    assert!(s.starts_with("t.toml:7:1: safety.pw_max_us: expected at most 500 us (rehastim device cap), found 600 us"), "{s}");
}

#[test]
fn override_replaces_file_value_and_is_typed() {
    let cfg = load(
        &format!("{MIN}[loop]\nrate_hz = 100\n"),
        &["loop.rate_hz=1000", "leg.fatigue=true", "leg.plant=thesis"],
    )
    .expect("valid");
    assert_eq!(cfg.loop_.rate_hz, 1000);
    assert!(cfg.leg.fatigue.is_on());
    assert_eq!(cfg.leg.plant, PlantKind::Thesis);
}

#[test]
fn later_override_wins() {
    let cfg = load(MIN, &["loop.rate_hz=200", "loop.rate_hz=500"]).expect("valid");
    assert_eq!(cfg.loop_.rate_hz, 500);
}

#[test]
fn bad_override_value_names_the_argument() {
    let e = load(MIN, &["loop.rate_hz=5000"]).expect_err("range");
    assert_eq!(
        e.to_string(),
        "--set loop.rate_hz=5000: loop.rate_hz: expected a value from 10 Hz to 2000 Hz, found 5000 Hz"
    );
    let e = load(MIN, &["leg.nonsense=1"]).expect_err("unknown");
    assert!(
        e.to_string()
            .starts_with("--set leg.nonsense=1: leg.nonsense: unknown key"),
        "{e}"
    );
    let e = load(MIN, &["noequals"]).expect_err("syntax");
    assert!(matches!(e.kind, ConfigErrorKind::BadOverride { .. }));
    let e = load(MIN, &["subject.id.x=1"]).expect_err("not a table");
    assert!(matches!(e.kind, ConfigErrorKind::BadOverride { .. }), "{e}");
}

#[test]
fn syntax_error_has_position() {
    let e = load("[subject]\nid = \n", &[]).expect_err("syntax");
    assert!(matches!(e.kind, ConfigErrorKind::Syntax { .. }));
    assert!(e.to_string().starts_with("t.toml:2:"), "{e}");
}

#[test]
fn switchable_accepts_bool_or_table_and_rejects_others() {
    let cfg = load(&format!("{MIN}[leg]\nfatigue = {{ t_fat_s = 9.0 }}\n"), &[]).expect("table");
    assert_eq!(cfg.leg.fatigue.params().map(|p| p.t_fat_s), Some(9.0));
    let e = load(&format!("{MIN}[leg]\nfatigue = {{ t_fat = 9.0 }}\n"), &[])
        .expect_err("unknown inner key");
    assert_eq!(e.key.as_deref(), Some("leg.fatigue.t_fat"), "{e}");
    let e = load(&format!("{MIN}[leg]\nfatigue = 3\n"), &[]).expect_err("number");
    assert!(e.to_string().contains("true, false or a table"), "{e}");
}

#[test]
fn channel_errors_point_at_the_item() {
    let e = load(&format!("{MIN}[stimulator]\nchannels = [1, 12]\n"), &[]).expect_err("channel");
    assert!(
        e.to_string()
            .starts_with("t.toml:4:16: stimulator.channels[1]:"),
        "{e}"
    );
}

#[test]
fn sensor_timeout_must_cover_two_periods() {
    let e = load(
        &format!("{MIN}[loop]\nrate_hz = 10\n[goniometer]\nfilter_hz = 2.25\n"),
        &[],
    )
    .expect_err("timeout");
    assert_eq!(e.key.as_deref(), Some("safety.sensor_timeout_ms"), "{e}");
    load(&format!("{MIN}[loop]\nrate_hz = 10\n[goniometer]\nfilter_hz = 2.25\n[safety]\nsensor_timeout_ms = 250\npw_slew_us_per_s = 1500\n"), &[]).expect("ok");
}

#[test]
fn record_path_expands() {
    let cfg = load(
        &format!("{MIN}[session]\nrecord = \"out/{{subject}}-{{time}}.mcap\"\n"),
        &[],
    )
    .expect("valid");
    // 2026-12-13T12:00:00Z
    assert_eq!(
        cfg.record_path(1_797_163_200),
        Some(PathBuf::from("out/S01-20261213T120000Z.mcap"))
    );
}

#[test]
fn utc_stamp_known_dates() {
    assert_eq!(utc_stamp(0), "19700101T000000Z");
    assert_eq!(utc_stamp(951_782_400), "20000229T000000Z");
}

#[test]
fn effective_toml_round_trips() {
    let cfg = load(MIN, &["controller.kind=constant", "controller.pw_us=120"]).expect("valid");
    let again = load(&cfg.effective_toml(), &[]).expect("effective config reloads");
    assert_eq!(again.controller, cfg.controller);
    assert_eq!(again.leg, cfg.leg);
    assert_eq!(again.safety, cfg.safety);
}
