//! `fesd check`: validate the configuration and print the plan. Never stimulates.

use super::{AppError, ConfigArgs, Outcome, load_config};

pub(super) fn run(args: &ConfigArgs) -> Result<Outcome, AppError> {
    let cfg = load_config(args, &[])?;
    let caps = cfg.device_caps().map_err(AppError::Runtime)?;
    crate::control::build(&cfg).map_err(|e| AppError::Input(e.to_string()))?;
    println!("configuration {} is valid", cfg.source.name);
    println!(
        "subject {}: {} m, {} kg, {:?} leg",
        cfg.subject.id, cfg.subject.height_m, cfg.subject.mass_kg, cfg.subject.side
    );
    println!(
        "loop {} Hz, rt {} (priority {}), session {} s",
        cfg.loop_.rate_hz,
        if cfg.rt.required {
            "required"
        } else {
            "best-effort"
        },
        cfg.rt.priority,
        cfg.session.duration_s
    );
    println!(
        "goniometer {}, stimulator {} ({})",
        cfg.goniometer.kind.name(),
        cfg.stimulator.kind.name(),
        caps.description
    );
    println!(
        "channels {:?} at {} mA, {} Hz; caps: pw {} us, current {} mA, charge {} uC",
        cfg.stimulator.channels,
        cfg.stimulator.current_ma,
        cfg.stimulator.frequency_hz,
        cfg.safety.pw_max_us.min(f64::from(caps.pw_max_us)),
        cfg.safety
            .current_max_ma
            .min(f64::from(caps.current_max_ma)),
        cfg.safety.charge_max_uc
    );
    println!("controller {}", cfg.controller.kind.name());
    Ok(Outcome::Completed)
}
