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
//! * [`replay`] — reading recordings and stepping them lock-step;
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
pub mod replay;
pub mod rt;
pub mod safety;
pub mod telemetry;

/// One line naming the latched faults in `flags` (`fault_flags` of `/fesd/state`), in bit
/// order, from [`safety::FaultFlags::ALL`]; bits no version of fesd defines are named by value.
#[must_use]
pub fn fault_message(flags: u32) -> String {
    use safety::FaultFlags as F;
    let mut names: Vec<String> = F::ALL
        .iter()
        .filter(|(bit, _, _)| flags & bit != 0)
        .map(|(_, _, message)| (*message).to_string())
        .collect();
    let unknown = flags & !F::KNOWN;
    if unknown != 0 {
        names.push(format!("unknown fault bits {unknown:#x}"));
    }
    if names.is_empty() {
        "no fault".to_string()
    } else {
        format!("fault: {}", names.join("; "))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fault_message_names_every_bit_in_order() {
        use safety::FaultFlags as F;
        assert_eq!(fault_message(0), "no fault");
        assert_eq!(
            fault_message(F::SENSOR_STALE | F::BURST_TOO_LONG),
            "fault: sensor stale (no valid sample within safety.sensor_timeout_ms); \
             continuous stimulation longer than safety.max_burst_s"
        );
        for (bit, _, message) in F::ALL {
            assert_eq!(fault_message(bit), format!("fault: {message}"));
        }
        assert!(fault_message(1 << 31).contains("unknown fault bits 0x80000000"));
    }
}
