//! The operator's live view of a running session (`fesd monitor`): a terminal view of knee
//! angle, pulse width, controller phase, cycle errors, supervisor state and faults, loop
//! latency and drops, read from `fesd/<instance>/state` (architecture.md §6); space sends STOP,
//! `E` an EMERGENCY STOP. A text mode prints the same figures a line at a time.
//!
//! The monitor outlives the daemons it watches: when samples stop it says it waits for
//! `fesd/<instance>/state`, lets go of the old subscription and keeps trying to open the
//! service, and a restarted daemon (a new `session_start_unix_ns`) shows as a new session.
//!
//! Parts: [`view`] (the pure view-model: history, staleness, restarts, fault words),
//! [`source`] (the reopening iceoryx2 subscriber), [`command`] (STOP / EMERGENCY STOP on worker
//! threads), [`watch`] (one poll tying them together), [`tui`] (drawing), [`app`] (the terminal
//! loop) and [`plain`] (the text mode).
//!
//! Must not: run inside the daemon, or create any of its services. It is a client only: it
//! never keeps a session's services alive after the session has gone.

pub mod app;
pub mod command;
pub mod plain;
pub mod source;
pub mod tui;
pub mod view;
pub mod watch;

pub use app::run_tui;
pub use plain::{PlainOptions, run_plain};
pub use view::MonitorView;
pub use watch::{Happening, Watcher};

/// Why the monitor could not run.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum MonitorError {
    /// The instance name does not make a valid service name.
    #[error(
        "{0:?} is not a valid instance name; instance names are A-Z, a-z, 0-9, '-' and '_' (telemetry.instance)"
    )]
    Name(String),
    /// iceoryx2 could not be used at all.
    #[error(
        "cannot use iceoryx2 ({0}); /dev/shm and /tmp/iceoryx2 must be writable, and the monitor must run as the session's user"
    )]
    Node(String),
    /// The terminal could not be set up or written.
    #[error("the terminal view failed ({0}); try fesd monitor --plain")]
    Terminal(String),
    /// The signal handlers could not be installed.
    #[error("cannot install the monitor's signal handlers ({0})")]
    Signals(String),
    /// The text output could not be written.
    #[error("cannot write the monitor's output ({0})")]
    Output(String),
}
