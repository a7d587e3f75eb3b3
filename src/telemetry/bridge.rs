//! The live bridge: the only place fesd talks iceoryx2 (architecture.md §6).
//!
//! The bridge thread drains the rt → live queue by polling and
//! * publishes one [`StateSample`] per tick on `fesd/<instance>/state` (history 1, safe
//!   overflow, `BackpressureStrategy::DiscardData`: a subscriber that never reads, or has died,
//!   loses samples and never holds up the publisher);
//! * notifies `fesd/<instance>/events` on session start and end, supervisor state changes, new
//!   faults, completed cycles, drops and commands ([`event_id`]);
//! * serves `fesd/<instance>/command` (request-response): STOP and EMERGENCY_STOP go into the
//!   loop's command cell (an atomic), anything else is refused; every command, accepted or
//!   not, becomes an event in the recording.
//!
//! iceoryx2 ports are `!Send`, so they are created inside the thread that owns them; the
//! thread reports success or the first failure before main lets the loop start. The iceoryx2
//! node is created with signal handling disabled: signals belong to main. This thread never
//! runs on the rt core, and nothing here is called from the rt thread (iceoryx2's loan and send
//! allocate).
//!
//! The other end of the command service, for `fesd stop` and monitors, is
//! [`super::CommandClient`].

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crossbeam_channel::{Receiver, TryRecvError, bounded};
use iceoryx2::node::Node;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::server::Server;
use iceoryx2::prelude::*;

use super::EventSender;
use super::events::SessionEventKind;
use super::live::{
    COMMAND_EMERGENCY_STOP, COMMAND_MAX_CLIENTS, COMMAND_STOP, CommandReply, CommandRequest,
    REPLY_ACCEPTED, REPLY_REFUSED_UNKNOWN, REPLY_SESSION_ENDED, STATE_HISTORY,
    STATE_MAX_SUBSCRIBER_BUFFER, STATE_MAX_SUBSCRIBERS, StateSample, command_service, event_id,
    events_service, state_service,
};
use crate::rt::setup::{block_termination_signals, keep_off_cpu};
use crate::rt::{LatencyHistogram, RtShared};
use crate::rt::{OperatorCmd, TickRecord};

/// How long the bridge sleeps when it has nothing to do. It bounds how late an operator
/// command reaches the loop (plus at most one tick).
pub const BRIDGE_POLL: Duration = Duration::from_millis(1);

/// Times per second the published session latency p99 is recomputed.
const P99_REFRESH_PER_S: u32 = 4;

pub(super) type Ipc = ipc::Service;

/// What the bridge needs to know about the session.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BridgeSettings {
    /// `telemetry.instance`.
    pub instance: String,
    /// Publish state samples (`telemetry.live`); the event and command services exist anyway,
    /// so a session can always be stopped with `fesd stop`.
    pub publish_state: bool,
    /// Loop rate [Hz].
    pub rate_hz: u32,
    /// Configured stimulation channels.
    pub channels: u8,
    /// The rt thread's core (kept free of this thread).
    pub rt_cpu: usize,
}

/// Why the live interface could not be set up.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum BridgeCreateError {
    /// The iceoryx2 node could not be created.
    #[error(
        "cannot create the iceoryx2 node of the live interface ({0}); /dev/shm and /tmp/iceoryx2 must be writable"
    )]
    Node(String),
    /// A service name is not valid for iceoryx2.
    #[error("{service} is not a valid iceoryx2 service name ({reason}); check telemetry.instance")]
    Name {
        /// The service.
        service: String,
        /// Why.
        reason: String,
    },
    /// A service could not be opened or created.
    #[error("cannot open or create the iceoryx2 service {service} ({reason})")]
    Service {
        /// The service.
        service: String,
        /// Why.
        reason: String,
    },
    /// Another daemon already serves this instance.
    #[error(
        "another fesd session already runs as {service}; stop it or give this one another telemetry.instance"
    )]
    InstanceInUse {
        /// The service.
        service: String,
    },
    /// A port could not be created.
    #[error("cannot create the {port} on {service} ({reason})")]
    Port {
        /// The service.
        service: String,
        /// Which port.
        port: &'static str,
        /// Why.
        reason: String,
    },
    /// The thread did not report within the start-up timeout.
    #[error("the live interface did not come up within {0:?}")]
    Timeout(Duration),
    /// The thread could not be started.
    #[error("cannot start the live bridge thread ({0})")]
    Spawn(String),
}

/// What the bridge did, for the session summary.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct BridgeReport {
    /// State samples published.
    pub published: u64,
    /// Publishing failures (loan or send), counted, never fatal.
    pub publish_errors: u64,
    /// Commands accepted.
    pub commands_accepted: u32,
    /// Commands refused.
    pub commands_refused: u32,
}

/// A running bridge thread.
#[derive(Debug)]
pub struct BridgeThread {
    handle: JoinHandle<BridgeReport>,
    stop: Arc<AtomicBool>,
}

impl BridgeThread {
    /// True once the thread has returned (before the loop ends, only after a panic).
    #[must_use]
    pub fn is_finished(&self) -> bool {
        self.handle.is_finished()
    }

    /// Tell the thread to finish (it also ends by itself once the loop's queue closes) and wait
    /// up to `timeout`. `None` when it did not end in time or panicked.
    pub fn stop_and_join(self, timeout: Duration) -> Option<BridgeReport> {
        self.stop.store(true, Ordering::Release);
        let deadline = Instant::now() + timeout;
        while !self.handle.is_finished() {
            if Instant::now() >= deadline {
                return None;
            }
            std::thread::sleep(BRIDGE_POLL);
        }
        self.handle.join().ok()
    }
}

struct Ports {
    state: Option<Publisher<Ipc, StateSample, ()>>,
    notifier: Notifier<Ipc>,
    server: Server<Ipc, CommandRequest, (), CommandReply, ()>,
    // IMPORTANT: the node is dropped last (fields drop in declaration order): ports hold
    // resources registered under it.
    _node: Node<Ipc>,
}

fn service_name(name: &str) -> Result<ServiceName, BridgeCreateError> {
    ServiceName::new(name).map_err(|e| BridgeCreateError::Name {
        service: name.to_string(),
        reason: format!("{e:?}"),
    })
}

pub(super) fn create_node() -> Result<Node<Ipc>, String> {
    // iceoryx2 logs to stderr by itself (e.g. that it uses its default configuration); every
    // failure that matters comes back as an error value and becomes one fesd message instead.
    set_log_level(LogLevel::Fatal);
    NodeBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Ipc>()
        .map_err(|e| format!("{e:?}"))
}

impl Ports {
    fn create(s: &BridgeSettings) -> Result<Self, BridgeCreateError> {
        let node = create_node().map_err(BridgeCreateError::Node)?;

        let cmd_name = command_service(&s.instance);
        let cmd = node
            .service_builder(&service_name(&cmd_name)?)
            .request_response::<CommandRequest, CommandReply>()
            .max_servers(1)
            .max_clients(COMMAND_MAX_CLIENTS)
            .open_or_create()
            .map_err(|e| BridgeCreateError::Service {
                service: cmd_name.clone(),
                reason: format!("{e:?}"),
            })?;
        let server = cmd
            .server_builder()
            .backpressure_strategy(BackpressureStrategy::DiscardData)
            .create()
            .map_err(|e| match e {
                iceoryx2::service::port_factory::server::ServerCreateError::ExceedsMaxSupportedServers => {
                    BridgeCreateError::InstanceInUse {
                        service: cmd_name.clone(),
                    }
                }
                other => BridgeCreateError::Port {
                    service: cmd_name.clone(),
                    port: "command server",
                    reason: format!("{other:?}"),
                },
            })?;

        let ev_name = events_service(&s.instance);
        let events = node
            .service_builder(&service_name(&ev_name)?)
            .event()
            .event_id_max_value(event_id::MAX)
            .open_or_create()
            .map_err(|e| BridgeCreateError::Service {
                service: ev_name.clone(),
                reason: format!("{e:?}"),
            })?;
        let notifier = events
            .notifier_builder()
            .create()
            .map_err(|e| BridgeCreateError::Port {
                service: ev_name.clone(),
                port: "event notifier",
                reason: format!("{e:?}"),
            })?;

        let state = if s.publish_state {
            let st_name = state_service(&s.instance);
            let svc = node
                .service_builder(&service_name(&st_name)?)
                .publish_subscribe::<StateSample>()
                .history_size(STATE_HISTORY)
                .subscriber_max_buffer_size(STATE_MAX_SUBSCRIBER_BUFFER)
                .max_subscribers(STATE_MAX_SUBSCRIBERS)
                .max_publishers(1)
                .enable_safe_overflow(true)
                .open_or_create()
                .map_err(|e| BridgeCreateError::Service {
                    service: st_name.clone(),
                    reason: format!("{e:?}"),
                })?;
            let publisher = svc
                .publisher_builder()
                .backpressure_strategy(BackpressureStrategy::DiscardData)
                .create()
                .map_err(|e| match e {
                    iceoryx2::port::publisher::PublisherCreateError::ExceedsMaxSupportedPublishers => {
                        BridgeCreateError::InstanceInUse {
                            service: st_name.clone(),
                        }
                    }
                    other => BridgeCreateError::Port {
                        service: st_name.clone(),
                        port: "state publisher",
                        reason: format!("{other:?}"),
                    },
                })?;
            Some(publisher)
        } else {
            None
        };
        Ok(Self {
            state,
            notifier,
            server,
            _node: node,
        })
    }

    fn notify(&self, id: usize) {
        // Nobody listening, or a listener that died: nothing to do.
        let _ = self.notifier.notify_with_custom_event_id(EventId::new(id));
    }
}

/// Edge detection over the record stream, for the event service.
#[derive(Debug, Default)]
struct Edges {
    started: bool,
    state: Option<u8>,
    faults: u32,
    drops: u32,
}

/// Start the bridge thread; returns once its ports exist (or with the reason they do not).
pub fn spawn_bridge(
    settings: BridgeSettings,
    rx: Receiver<TickRecord>,
    shared: Arc<RtShared>,
    events: EventSender,
    startup_timeout: Duration,
) -> Result<BridgeThread, BridgeCreateError> {
    let (ready_tx, ready_rx) = bounded::<Result<(), BridgeCreateError>>(1);
    let stop = Arc::new(AtomicBool::new(false));
    let stop_in = Arc::clone(&stop);
    let handle = std::thread::Builder::new()
        .name("fesd-bridge".to_string())
        .spawn(move || {
            block_termination_signals();
            keep_off_cpu(settings.rt_cpu);
            let ports = match Ports::create(&settings) {
                Ok(p) => {
                    let _ = ready_tx.send(Ok(()));
                    p
                }
                Err(e) => {
                    let _ = ready_tx.send(Err(e));
                    return BridgeReport::default();
                }
            };
            run_bridge(&settings, &ports, &rx, &shared, &events, &stop_in)
        })
        .map_err(|e| BridgeCreateError::Spawn(e.to_string()))?;
    match ready_rx.recv_timeout(startup_timeout) {
        Ok(Ok(())) => Ok(BridgeThread { handle, stop }),
        Ok(Err(e)) => {
            let _ = handle.join();
            Err(e)
        }
        Err(_) => {
            stop.store(true, Ordering::Release);
            Err(BridgeCreateError::Timeout(startup_timeout))
        }
    }
}

fn run_bridge(
    s: &BridgeSettings,
    ports: &Ports,
    rx: &Receiver<TickRecord>,
    shared: &RtShared,
    events: &EventSender,
    stop: &AtomicBool,
) -> BridgeReport {
    let mut report = BridgeReport::default();
    let mut sample = StateSample {
        rate_hz: s.rate_hz,
        channels: s.channels,
        ..StateSample::default()
    };
    let mut latency = LatencyHistogram::new();
    let refresh_every = (s.rate_hz / P99_REFRESH_PER_S).max(1);
    let mut since_refresh = 0u32;
    let mut edges = Edges::default();
    loop {
        let mut got = 0usize;
        let mut disconnected = false;
        loop {
            match rx.try_recv() {
                Ok(r) => {
                    got += 1;
                    latency.record((f64::from(r.wake_latency_us) * 1e3) as u64);
                    since_refresh += 1;
                    if since_refresh >= refresh_every {
                        sample.latency_p99_us = latency.percentile_us(0.99) as f32;
                        since_refresh = 0;
                    }
                    sample.latency_max_us = (latency.max_ns() as f64 * 1e-3) as f32;
                    sample.update_from(&r);
                    // Set by main just before the first tick, so known by the first record.
                    sample.session_start_unix_ns = shared.origin_unix_ns();
                    notify_edges(ports, &mut edges, &r);
                    if let Some(publisher) = &ports.state {
                        let sent = publisher
                            .loan_uninit()
                            .map(|s_uninit| s_uninit.write_payload(sample))
                            .map_err(|_| ())
                            .and_then(|s_init| s_init.send().map_err(|_| ()));
                        match sent {
                            Ok(_) => report.published += 1,
                            Err(()) => report.publish_errors += 1,
                        }
                    }
                }
                Err(TryRecvError::Empty) => break,
                Err(TryRecvError::Disconnected) => {
                    disconnected = true;
                    break;
                }
            }
        }
        serve_commands(ports, shared, events, &mut report);
        if disconnected || stop.load(Ordering::Acquire) {
            ports.notify(event_id::SESSION_END);
            return report;
        }
        if got == 0 {
            std::thread::sleep(BRIDGE_POLL);
        }
    }
}

fn notify_edges(ports: &Ports, e: &mut Edges, r: &TickRecord) {
    if !e.started {
        e.started = true;
        ports.notify(event_id::SESSION_START);
    }
    if e.state != Some(r.supervisor_state) {
        if e.state.is_some() {
            ports.notify(event_id::STATE_CHANGED);
        }
        e.state = Some(r.supervisor_state);
    }
    if r.fault_flags & !e.faults != 0 {
        ports.notify(event_id::FAULT);
    }
    e.faults = r.fault_flags;
    if r.cycle.is_some() {
        ports.notify(event_id::CYCLE);
    }
    let drops = r.queue_drops.max(r.live_drops);
    if drops > e.drops {
        ports.notify(event_id::DROPS);
        e.drops = drops;
    }
}

fn command_name(code: u32) -> &'static str {
    match code {
        COMMAND_STOP => "STOP",
        COMMAND_EMERGENCY_STOP => "EMERGENCY_STOP",
        _ => "unknown",
    }
}

fn serve_commands(
    ports: &Ports,
    shared: &RtShared,
    events: &EventSender,
    report: &mut BridgeReport,
) {
    loop {
        let active = match ports.server.receive() {
            Ok(Some(a)) => a,
            Ok(None) => return,
            Err(e) => {
                events.send(
                    0,
                    SessionEventKind::CommandError,
                    format!("command service receive failed: {e:?}"),
                );
                return;
            }
        };
        let req = *active.payload();
        let cmd = match req.code {
            COMMAND_STOP => Some(OperatorCmd::Stop),
            COMMAND_EMERGENCY_STOP => Some(OperatorCmd::EmergencyStop),
            _ => None,
        };
        let status = match cmd {
            None => REPLY_REFUSED_UNKNOWN,
            Some(_) if shared.is_finished() => REPLY_SESSION_ENDED,
            Some(c) => {
                // IMPORTANT: the command is in the loop's cell before the reply leaves, so an
                // accepted reply means the next tick acts on it.
                shared.command(c);
                REPLY_ACCEPTED
            }
        };
        let _ = active.send_copy(CommandReply {
            code: req.code,
            status,
            tick: shared.heartbeat(),
        });
        if status == REPLY_ACCEPTED {
            report.commands_accepted += 1;
            ports.notify(event_id::COMMAND_ACCEPTED);
            events.send(
                0,
                SessionEventKind::OperatorCommand,
                format!(
                    "{} from process {} via the command service",
                    command_name(req.code),
                    req.sender_pid
                ),
            );
        } else {
            report.commands_refused += 1;
            ports.notify(event_id::COMMAND_REFUSED);
            events.send(
                0,
                SessionEventKind::CommandRefused,
                format!(
                    "refused command code {} ({}) from process {}: {}",
                    req.code,
                    command_name(req.code),
                    req.sender_pid,
                    if status == REPLY_SESSION_ENDED {
                        "the session has already ended"
                    } else {
                        "only STOP (1) and EMERGENCY_STOP (2) are accepted"
                    }
                ),
            );
        }
    }
}
