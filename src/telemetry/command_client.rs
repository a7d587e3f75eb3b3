//! The client end of `fesd/<instance>/command` (for `fesd stop`, monitors and tests): send
//! STOP or EMERGENCY_STOP to a running session and wait, bounded, for its reply; optionally
//! wait for the session-end event on `fesd/<instance>/events`.
//!
//! Never used by the daemon itself. Every wait has a timeout.

use std::time::{Duration, Instant};

use iceoryx2::node::Node;
use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::*;

use super::bridge::{BRIDGE_POLL, Ipc, create_node};
use super::live::{CommandReply, CommandRequest, command_service, event_id, events_service};

/// Why a command could not be delivered.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum CommandSendError {
    /// No session serves the instance.
    #[error("no fesd session is running as {service}; check --service (telemetry.instance)")]
    NotRunning {
        /// The command service.
        service: String,
    },
    /// iceoryx2 could not be used at all.
    #[error(
        "cannot use iceoryx2 ({0}); /dev/shm and /tmp/iceoryx2 must be writable, and fesd stop must run as the session's user"
    )]
    Node(String),
    /// The instance name does not make a valid service name.
    #[error("{0} is not a valid service name; instance names are A-Z, a-z, 0-9, '-' and '_'")]
    Name(String),
    /// The service exists but could not be used.
    #[error("cannot use {service} ({reason})")]
    Service {
        /// The command service.
        service: String,
        /// Why.
        reason: String,
    },
    /// No reply within the timeout.
    #[error("{service} did not answer within {timeout:?}; the session may be hung or ending")]
    NoReply {
        /// The command service.
        service: String,
        /// The timeout.
        timeout: Duration,
    },
}

/// The client end of `fesd/<instance>/command`, with a listener on `fesd/<instance>/events`
/// opened first so that the end of the session cannot be missed.
pub struct CommandClient {
    service: String,
    client: iceoryx2::port::client::Client<Ipc, CommandRequest, (), CommandReply, ()>,
    listener: Option<Listener<Ipc>>,
    _node: Node<Ipc>,
}

impl CommandClient {
    /// Connect to the session running as `instance`.
    pub fn connect(instance: &str) -> Result<Self, CommandSendError> {
        let node = create_node().map_err(CommandSendError::Node)?;
        let service = command_service(instance);
        let name =
            ServiceName::new(&service).map_err(|_| CommandSendError::Name(service.clone()))?;
        let svc = node
            .service_builder(&name)
            .request_response::<CommandRequest, CommandReply>()
            .open()
            .map_err(|e| match e {
                iceoryx2::service::builder::request_response::RequestResponseOpenError::DoesNotExist => {
                    CommandSendError::NotRunning {
                        service: service.clone(),
                    }
                }
                other => CommandSendError::Service {
                    service: service.clone(),
                    reason: format!("{other:?}"),
                },
            })?;
        let client = svc
            .client_builder()
            .create()
            .map_err(|e| CommandSendError::Service {
                service: service.clone(),
                reason: format!("{e:?}"),
            })?;
        let events = events_service(instance);
        let listener = ServiceName::new(&events)
            .ok()
            .and_then(|n| node.service_builder(&n).event().open().ok())
            .and_then(|ev| ev.listener_builder().create().ok());
        Ok(Self {
            service,
            client,
            listener,
            _node: node,
        })
    }

    /// Send `code` and wait up to `timeout` for the reply.
    pub fn send(&self, code: u32, timeout: Duration) -> Result<CommandReply, CommandSendError> {
        let req = CommandRequest {
            code,
            sender_pid: std::process::id(),
        };
        let pending = self
            .client
            .send_copy(req)
            .map_err(|e| CommandSendError::Service {
                service: self.service.clone(),
                reason: format!("{e:?}"),
            })?;
        let deadline = Instant::now() + timeout;
        loop {
            match pending.receive() {
                Ok(Some(reply)) => return Ok(*reply.payload()),
                Ok(None) => {}
                Err(e) => {
                    return Err(CommandSendError::Service {
                        service: self.service.clone(),
                        reason: format!("{e:?}"),
                    });
                }
            }
            if Instant::now() >= deadline {
                return Err(CommandSendError::NoReply {
                    service: self.service.clone(),
                    timeout,
                });
            }
            std::thread::sleep(BRIDGE_POLL);
        }
    }

    /// Wait up to `timeout` for the session-end event. False on timeout (or when the event
    /// service could not be opened).
    pub fn wait_for_session_end(&self, timeout: Duration) -> bool {
        let Some(listener) = &self.listener else {
            return false;
        };
        let deadline = Instant::now() + timeout;
        loop {
            let mut ended = false;
            let left = deadline.saturating_duration_since(Instant::now());
            let wait = left.min(Duration::from_millis(50));
            if listener
                .timed_wait(|a| ended |= a.id.as_value() == event_id::SESSION_END, wait)
                .is_err()
            {
                return false;
            }
            if ended {
                return true;
            }
            if Instant::now() >= deadline {
                return false;
            }
        }
    }
}
