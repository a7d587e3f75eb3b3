//! Where the monitor's samples come from: a subscriber to `fesd/<instance>/state` that is
//! (re)opened whenever there is none, so the monitor outlives the daemons it watches.
//!
//! It never creates a service (only a running daemon does), never blocks (opening fails fast
//! when no daemon runs), and lets go of its subscription when told to, so it never keeps a dead
//! daemon's service alive for longer than the view's [`super::view::RELEASE_AFTER`]. A
//! publisher of another payload layout is refused by iceoryx2's type check (the type name
//! carries the layout version); this module then names the type the publisher sends.
//!
//! Must not: decide what to show, or send commands. Runs on the monitor's thread only
//! (iceoryx2 ports are `!Send`).

use std::time::{Duration, Instant};

use iceoryx2::config::Config;
use iceoryx2::node::Node;
use iceoryx2::port::subscriber::{Subscriber, SubscriberCreateError};
use iceoryx2::prelude::*;
use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenError;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;
use iceoryx2::service::static_config::messaging_pattern::MessagingPattern as StaticPattern;

use super::MonitorError;
use super::view::SourceStatus;
use crate::telemetry::StateSample;
use crate::telemetry::live::{
    STATE_MAX_SUBSCRIBER_BUFFER, STATE_MAX_SUBSCRIBERS, command_service, state_service,
};

type Ipc = ipc::Service;

/// Pause between attempts to open the state service while none is open. Opening is cheap
/// (a few shared-memory lookups), and a new daemon is then picked up within this time.
pub const RETRY_EVERY: Duration = Duration::from_millis(500);

/// After a publisher of another layout was refused, wait this long before looking again: the
/// operator has to start another fesd for it to change.
pub const RETRY_INCOMPATIBLE_EVERY: Duration = Duration::from_secs(2);

struct Port {
    // IMPORTANT: the subscriber is dropped before the service's port factory (declaration
    // order): the port is registered in the service.
    sub: Subscriber<Ipc, StateSample, ()>,
    svc: PubSubFactory<Ipc, StateSample, ()>,
    opened_at: Instant,
}

/// The (re)opening subscriber of one instance's state service.
pub struct StateSource {
    instance: String,
    name: ServiceName,
    command_name: Option<ServiceName>,
    port: Option<Port>,
    next_attempt: Instant,
    status: SourceStatus,
    // IMPORTANT: the node is dropped last: the ports above are registered under it.
    node: Node<Ipc>,
}

impl std::fmt::Debug for StateSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("StateSource")
            .field("instance", &self.instance)
            .field("open", &self.port.is_some())
            .field("status", &self.status)
            .finish_non_exhaustive()
    }
}

pub(super) fn create_node() -> Result<Node<Ipc>, MonitorError> {
    // iceoryx2 reports failures as values; its own log lines would garble the terminal view.
    set_log_level(LogLevel::Fatal);
    NodeBuilder::new()
        // Signals belong to the monitor (quit cleanly, restore the terminal).
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Ipc>()
        .map_err(|e| MonitorError::Node(format!("{e:?}")))
}

impl StateSource {
    /// A source for `instance`; nothing is opened until the first [`StateSource::poll`].
    pub fn new(instance: &str) -> Result<Self, MonitorError> {
        let service = state_service(instance);
        let name =
            ServiceName::new(&service).map_err(|_| MonitorError::Name(instance.to_string()))?;
        let command_name = ServiceName::new(&command_service(instance)).ok();
        let node = create_node()?;
        Ok(Self {
            instance: instance.to_string(),
            name,
            command_name,
            port: None,
            next_attempt: Instant::now(),
            status: SourceStatus::NotOpen("not subscribed yet".to_string()),
            node,
        })
    }

    /// What the subscription looks like.
    #[must_use]
    pub fn status(&self) -> &SourceStatus {
        &self.status
    }

    /// When the current subscription was opened (`None`: none is open).
    #[must_use]
    pub fn opened_at(&self) -> Option<Instant> {
        self.port.as_ref().map(|p| p.opened_at)
    }

    /// Open the service if none is open and an attempt is due, then hand every sample that
    /// has arrived to `each`, oldest first. Returns the number handed over.
    pub fn poll(&mut self, now: Instant, mut each: impl FnMut(&StateSample)) -> usize {
        if self.port.is_none() && now >= self.next_attempt {
            self.try_open(now);
        }
        let Some(port) = &self.port else { return 0 };
        let mut n = 0;
        loop {
            match port.sub.receive() {
                Ok(Some(sample)) => {
                    each(sample.payload());
                    n += 1;
                }
                Ok(None) => break,
                Err(e) => {
                    self.release(now);
                    self.status = SourceStatus::NotOpen(format!(
                        "receiving failed ({e:?}); subscribing again"
                    ));
                    break;
                }
            }
        }
        if n == 0
            && self
                .port
                .as_ref()
                .is_some_and(|p| p.svc.dynamic_config().number_of_publishers() == 0)
        {
            // The daemon's publisher is gone and nothing is left to read: let go at once, so
            // this monitor is not what keeps the old service alive.
            self.release(now);
            self.status = SourceStatus::NotOpen("the session's publisher has gone".to_string());
        }
        n
    }

    /// Let go of the subscription; the next attempt to open one is due after [`RETRY_EVERY`].
    pub fn release(&mut self, now: Instant) {
        self.port = None;
        self.next_attempt = now + RETRY_EVERY;
        if self.status == SourceStatus::Open {
            self.status = SourceStatus::NotOpen("subscribing again".to_string());
        }
    }

    /// Refuse the publisher (its samples are of another layout): let go, say why, and look
    /// again only after [`RETRY_INCOMPATIBLE_EVERY`].
    pub fn refuse(&mut self, why: String, now: Instant) {
        self.port = None;
        self.status = SourceStatus::Incompatible(why);
        self.next_attempt = now + RETRY_INCOMPATIBLE_EVERY;
    }

    fn try_open(&mut self, now: Instant) {
        self.next_attempt = now + RETRY_EVERY;
        let opened = self
            .node
            .service_builder(&self.name)
            .publish_subscribe::<StateSample>()
            .open();
        let svc = match opened {
            Ok(svc) => svc,
            Err(PublishSubscribeOpenError::DoesNotExist) => {
                self.status = SourceStatus::NotOpen(self.why_no_state_service());
                return;
            }
            Err(PublishSubscribeOpenError::IncompatibleTypes) => {
                let why = self.describe_foreign_payload();
                self.refuse(why, now);
                return;
            }
            Err(e) => {
                self.status =
                    SourceStatus::NotOpen(format!("cannot open {} yet ({e:?})", self.service()));
                return;
            }
        };
        // fesd's own buffer, or what the service offers if its daemon was built with less.
        let buffer =
            STATE_MAX_SUBSCRIBER_BUFFER.min(svc.static_config().subscriber_max_buffer_size());
        match svc.subscriber_builder().buffer_size(buffer.max(1)).create() {
            Ok(sub) => {
                self.port = Some(Port {
                    sub,
                    svc,
                    opened_at: now,
                });
                self.status = SourceStatus::Open;
            }
            Err(SubscriberCreateError::ExceedsMaxSupportedSubscribers) => {
                self.status = SourceStatus::NotOpen(format!(
                    "{} already has its {STATE_MAX_SUBSCRIBERS} subscribers; close another monitor",
                    self.service()
                ));
            }
            Err(e) => {
                self.status = SourceStatus::NotOpen(format!(
                    "cannot subscribe to {} ({e:?})",
                    self.service()
                ));
            }
        }
    }

    fn service(&self) -> String {
        state_service(&self.instance)
    }

    fn why_no_state_service(&self) -> String {
        let session_runs = self.command_name.as_ref().is_some_and(|n| {
            matches!(
                Ipc::does_exist(
                    n,
                    Config::global_config(),
                    MessagingPattern::RequestResponse
                ),
                Ok(true)
            )
        });
        if session_runs {
            format!(
                "a session runs as fesd/{} but publishes no live state, telemetry.live = false; STOP still works",
                self.instance
            )
        } else {
            "no fesd session publishes it".to_string()
        }
    }

    fn describe_foreign_payload(&self) -> String {
        // SAFETY: type_name only returns the string given in the derive attribute.
        let ours = unsafe { <StateSample as ZeroCopySend>::type_name() };
        let found = Ipc::details(
            &self.name,
            Config::global_config(),
            MessagingPattern::PublishSubscribe,
        )
        .ok()
        .flatten()
        .and_then(|d| match d.static_details.messaging_pattern() {
            StaticPattern::PublishSubscribe(ps) => {
                let p = &ps.message_type_details().payload;
                Some(format!("{} ({} bytes)", p.type_name(), p.size()))
            }
            _ => None,
        });
        match found {
            Some(theirs) => format!(
                "the session publishes {theirs}, this monitor reads {ours} ({} bytes); use the fesd monitor of the running fesd version",
                std::mem::size_of::<StateSample>()
            ),
            None => format!(
                "the session publishes another payload than {ours}; use the fesd monitor of the running fesd version"
            ),
        }
    }
}
