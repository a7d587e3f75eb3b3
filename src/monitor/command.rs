//! The monitor's operator commands: STOP and EMERGENCY STOP go to `fesd/<instance>/command`
//! through [`crate::telemetry::CommandClient`], each on a short-lived worker thread, so a slow
//! or absent daemon never freezes the view (the operator must still see the knee, and be able
//! to press `E` while a STOP waits for its answer).
//!
//! The client is connected per command and dropped after the answer: a monitor holds no
//! command port between key presses, so it never keeps an old daemon's command service alive.
//! Every wait is bounded ([`COMMAND_TIMEOUT`]).
//!
//! Must not: decide anything about the session; it only delivers and reports.

use std::time::{Duration, Instant};

use crossbeam_channel::{Receiver, Sender, unbounded};

use super::view::{CommandKind, CommandResult};
use crate::telemetry::CommandClient;
use crate::telemetry::live::{COMMAND_EMERGENCY_STOP, COMMAND_STOP};

/// Longest wait for the daemon's answer (as `fesd stop`'s default).
pub const COMMAND_TIMEOUT: Duration = Duration::from_secs(2);

/// The wire code of a command.
#[must_use]
pub fn command_code(kind: CommandKind) -> u32 {
    match kind {
        CommandKind::Stop => COMMAND_STOP,
        CommandKind::EmergencyStop => COMMAND_EMERGENCY_STOP,
    }
}

/// Send `kind` to `instance` and wait (bounded) for the answer, on the calling thread.
#[must_use]
pub fn deliver(instance: &str, kind: CommandKind) -> CommandResult {
    match CommandClient::connect(instance)
        .and_then(|client| client.send(command_code(kind), COMMAND_TIMEOUT))
    {
        Ok(reply) => CommandResult::Replied(reply),
        Err(e) => CommandResult::Failed(e.to_string()),
    }
}

/// The answer to a command and when it came (measured on the worker, so the figure the view
/// shows does not include the monitor's frame period).
pub type Answer = (CommandKind, CommandResult, Instant);

/// Commands in flight and their answers.
#[derive(Debug)]
pub struct Commands {
    instance: String,
    tx: Sender<Answer>,
    rx: Receiver<Answer>,
    in_flight: [bool; 2],
}

impl Commands {
    /// Commands for the session running as `instance`.
    #[must_use]
    pub fn new(instance: &str) -> Self {
        let (tx, rx) = unbounded();
        Self {
            instance: instance.to_string(),
            tx,
            rx,
            in_flight: [false; 2],
        }
    }

    /// Start delivering `kind`. False when the same command is still waiting for its answer
    /// (a held-down key must not queue a flood of them); another kind is always sent.
    pub fn send(&mut self, kind: CommandKind) -> bool {
        let slot = usize::from(kind == CommandKind::EmergencyStop);
        if self.in_flight[slot] {
            return false;
        }
        let instance = self.instance.clone();
        let tx = self.tx.clone();
        let spawned = std::thread::Builder::new()
            .name("fesd-monitor-cmd".to_string())
            .spawn(move || {
                let result = deliver(&instance, kind);
                let _ = tx.send((kind, result, Instant::now()));
            });
        if let Err(e) = spawned {
            let _ = self.tx.send((
                kind,
                CommandResult::Failed(format!("cannot start a thread to send it ({e})")),
                Instant::now(),
            ));
        }
        self.in_flight[slot] = true;
        true
    }

    /// True while a command waits for its answer.
    #[must_use]
    pub fn in_flight(&self) -> bool {
        self.in_flight.iter().any(|b| *b)
    }

    /// The next answer that has arrived, if any.
    pub fn poll(&mut self) -> Option<Answer> {
        let answer = self.rx.try_recv().ok()?;
        self.in_flight[usize::from(answer.0 == CommandKind::EmergencyStop)] = false;
        Some(answer)
    }
}
