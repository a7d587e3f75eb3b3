//! fesd — a real-time controller daemon that makes the paralysed knee of a seated person
//! swing by functional electrical stimulation (FES) of the quadriceps.
//!
//! The crate is split into rooms with narrow public surfaces (architecture.md §1):
//!
//! * [`config`] — the `subject.toml` schema, defaults, hard caps and one-line errors;
//! * [`model`] — the simulated knee (the `riener` and `thesis` plants, fatigue, spasticity);
//! * [`fuzzy`] — Mamdani/Sugeno inference and the `.fis`/`.fll` importers;
//! * [`control`] — the controllers behind one [`control::Controller`] trait;
//! * [`safety`] — the supervisor that every stimulation command passes;
//! * [`devices`] — goniometer and stimulator interfaces and the simulated leg behind them;
//! * [`rt`] — the per-tick step shared by `run`, `simulate` and replay, and the hard loop;
//! * [`telemetry`] — the per-tick record, the MCAP recorder and the live iceoryx2 bridge;
//! * [`monitor`] — the operator's live view of a running session (`fesd monitor`);
//! * [`cli`] — the command line; the only place that prints or chooses an exit code.
//!
//! Angle convention everywhere: knee flexion angle in degrees, 0 = full extension, about 90 =
//! shank hanging at rest, positive = flexion. Radians appear only inside [`model`].

pub mod cli;
pub mod config;
pub mod control;
pub mod devices;
pub mod fuzzy;
pub mod model;
pub mod monitor;
pub mod rt;
pub mod safety;
pub mod telemetry;

/// One line naming the latched faults in `flags` (`fault_flags` of `/fesd/state`).
#[must_use]
pub fn fault_message(flags: u32) -> String {
    use safety::FaultFlags as F;
    const NAMES: [(u32, &str); 10] = [
        (
            F::SENSOR_STALE,
            "sensor stale (no valid sample within safety.sensor_timeout_ms)",
        ),
        (
            F::SENSOR_FAULT,
            "sensor fault (rail, implausible angle or spikes)",
        ),
        (
            F::ANGLE_LIMIT,
            "knee outside [safety.angle_min_deg, safety.angle_max_deg] while stimulating",
        ),
        (
            F::BURST_TOO_LONG,
            "continuous stimulation longer than safety.max_burst_s",
        ),
        (F::STIMULATOR, "stimulator error or not answering"),
        (F::OVERRUN, "loop overrun streak (rt.overrun_fault_streak)"),
        (F::HEARTBEAT, "rt heartbeat stalled"),
        (F::RECORDER, "recording could not be written"),
        (F::DEADMAN, "safety.deadman_ticks consecutive failed ticks"),
        (F::EMERGENCY_STOP, "emergency stop"),
    ];
    let names: Vec<&str> = NAMES
        .iter()
        .filter(|(bit, _)| flags & bit != 0)
        .map(|(_, n)| *n)
        .collect();
    if names.is_empty() {
        "no fault".to_string()
    } else {
        format!("fault: {}", names.join("; "))
    }
}
