//! fesd — a real-time controller daemon that makes the paralysed knee of a seated person
//! swing by functional electrical stimulation (FES) of the quadriceps.
//!
//! The crate is split into rooms with narrow public surfaces:
//!
//! * [`files`] — reading user-named input files: regular files only, under a size cap;
//! * [`optimize`] — the GA and multi-objective GA engines (NSGA-II, Fonseca–Fleming);
//! * [`fuzzy`] — Mamdani/Sugeno inference and the `.fis`/`.fll` importers;
//! * [`config`] — the `subject.toml` schema, defaults, hard caps and one-line errors;
//! * [`model`] — the simulated knee (the `riener` and `thesis` plants, fatigue, spasticity);
//! * [`control`] — the controllers behind one [`control::Controller`] trait;
//! * [`safety`] — the supervisor that every stimulation command passes, and the fault names;
//! * [`devices`] — goniometer and stimulator interfaces, their drivers and the simulated leg;
//! * [`rt`] — the loop's mechanism: the per-tick step, clocks, the rt thread, the tick record;
//! * [`telemetry`] — the MCAP recorder and the live iceoryx2 bridge;
//! * [`session`] — the session plan and the one loop `run`, `simulate` and replay drive;
//! * [`replay`] — reading recordings and stepping them lock-step;
//! * [`identify`] — the subject's knee model fitted to recorded tests (`fesd identify`);
//! * [`tune`] — controllers tuned in simulation by multi-objective search (`fesd tune`);
//! * [`monitor`] — the operator's live view of a running session (`fesd monitor`);
//! * [`report`] — the session page of a recording, SVG or PNG (`fesd report`);
//! * [`cli`] — the command line; the only place that prints or chooses an exit code.
//!
//! # Layering
//!
//! Imports flow one way: a room may use only rooms on lower layers (`tests/layering.rs`
//! reads every `crate::` path outside test code and fails on any other):
//!
//! ```text
//! layer 0: files optimize
//! layer 1: fuzzy
//! layer 2: config
//! layer 3: model
//! layer 4: control
//! layer 5: safety
//! layer 6: devices
//! layer 7: rt
//! layer 8: telemetry
//! layer 9: session
//! layer 10: replay monitor
//! layer 11: report identify tune
//! layer 12: cli
//! ```
//!
//! Angle convention everywhere: knee flexion angle in degrees, 0 = full extension, about 90 =
//! shank hanging at rest, positive = flexion. Radians appear only inside [`model`].

pub mod cli;
pub mod config;
pub mod control;
pub mod devices;
pub mod files;
pub mod fuzzy;
pub mod identify;
pub mod model;
pub mod monitor;
pub mod optimize;
pub mod replay;
pub mod report;
pub mod rt;
pub mod safety;
pub mod session;
pub mod telemetry;
pub mod tune;

#[cfg(test)]
mod test_alloc;
