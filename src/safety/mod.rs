//! The safety supervisor: the only path from a controller's request to a stimulator.
//!
//! Every tick, [`Supervisor::apply`] turns a [`PwRequest`] into an [`ApprovedPw`]. `ApprovedPw`
//! can only be constructed here, and it is the only thing a `Stimulator` accepts, so the type
//! system makes the supervisor impossible to bypass (the `joint_limits` idea of ros2_control,
//! enforced by type rather than by convention).
//!
//! What it enforces (devices.md §5, models.md §6.2):
//! * two-level caps: the device cap of the stimulator kind (hw/ profile) and the subject caps of
//!   `[safety]`, whichever is lower — pulse width, current, charge per phase Q = I·PW;
//! * pulse-width slew limit; ramp-down to zero before a normal stop; immediate zero on an
//!   emergency stop or a latched fault;
//! * stimulation off while the knee is outside `[angle_min_deg, angle_max_deg]`, while the
//!   sensor is stale or implausible, and after `max_burst_s` of continuous stimulation;
//! * latched faults ([`FaultFlags`]) that never clear by themselves.
//!
//! Every clamp and refusal is counted and raised as an event bit for the telemetry threads.
//! Invariants: `apply` allocates nothing, takes no lock, never panics, and is deterministic.

mod supervisor;

pub use supervisor::{
    ApprovedPw, FaultFlags, SafetyCounters, SafetyEvents, SafetyLimits, Sensed, StopKind,
    Supervisor, SupervisorState,
};
