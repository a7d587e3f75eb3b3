//! `fesd check`: validate the configuration, build the session plan and print it. Never
//! stimulates.

use super::{AppError, ConfigArgs, load_config, say};
use crate::session::{Outcome, SessionPlan};

pub(super) fn run(args: &ConfigArgs) -> Result<Outcome, AppError> {
    let cfg = load_config(args, &[])?;
    let plan = SessionPlan::new(&cfg)?;
    let l = &plan.pipeline.limits;
    say(&format!("configuration {} is valid", cfg.source.name));
    say(&format!(
        "subject {}: {} m, {} kg, {:?} leg",
        cfg.subject.id, cfg.subject.height_m, cfg.subject.mass_kg, cfg.subject.side
    ));
    say(&format!(
        "loop {} Hz, rt {} (priority {}), session {} s, stall fault after {} ms",
        plan.rate_hz,
        if plan.rt_required {
            "required"
        } else {
            "best-effort"
        },
        plan.rt_thread.priority,
        plan.duration_s(),
        plan.stop.stall_fault_ns as f64 * 1e-6
    ));
    say(&format!(
        "goniometer {}, stimulator {} ({})",
        cfg.goniometer.kind.name(),
        cfg.stimulator.kind.name(),
        plan.device_caps.description
    ));
    // The caps in force are the supervisor's own, not recomputed here.
    say(&format!(
        "channels {:?} at {} mA, {} Hz; caps in force: pw {} us, current {} mA, charge {} uC, slew {} us/s",
        cfg.stimulator.channels,
        cfg.stimulator.current_ma,
        cfg.stimulator.frequency_hz,
        l.pw_max_us(),
        l.current_max_ma(),
        l.charge_max_uc(),
        l.pw_slew_us_per_s()
    ));
    say(&format!(
        "controller {}; rule bases: {}",
        plan.controller.name(),
        match plan.provenance.rule_bases.len() {
            0 => "none".to_string(),
            _ => plan
                .provenance
                .rule_bases
                .iter()
                .map(|r| r.name.clone())
                .collect::<Vec<_>>()
                .join(", "),
        }
    ));
    Ok(Outcome::Completed)
}
