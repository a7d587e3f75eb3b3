//! The recorder thread of `fesd run`: drains the rt → recorder queue by polling (`try_recv` and a
//! short sleep, never a blocking `recv`, which would make the rt thread's `try_send` take the
//! channel's wake-up lock) and hands every record to a [`RecordSink`] (the MCAP recorder).
//!
//! It also forwards session events from main and the bridge (signals, operator commands,
//! set-up warnings) to the sink, which derives the dropped-record events from the records'
//! counters itself, and builds the record-derived half of the [`SessionSummary`] (cycles,
//! largest pulse width). At the end main sends the loop's own figures; the thread merges them,
//! calls [`RecordSink::finish`] and returns.
//!
//! A write error is an event and a clean stop: the thread asks the loop to latch
//! [`FaultFlags::RECORDER`] (output zero, Stop, exit 1), writes nothing more, and keeps
//! draining so the session can end normally. This thread never runs on the rt core.

use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

use crossbeam_channel::{Receiver, Sender, TryRecvError, unbounded};

use super::events::SessionEventKind;
use super::{RecordSink, RecordWriteError, SessionSummary};
use crate::rt::RtShared;
use crate::rt::TickRecord;
use crate::rt::setup::{block_termination_signals, keep_off_cpu};
use crate::safety::FaultFlags;

/// How long the recorder sleeps when its queue is empty. The queue holds
/// `telemetry.queue_len` records (8192 by default: 4 s at 2000 Hz), far more than one nap.
pub const RECORDER_POLL: Duration = Duration::from_millis(5);

/// A session-level event for the recording (`/fesd/event`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SessionEvent {
    /// Session time [ns] (0 before the loop started).
    pub t_ns: u64,
    /// What it is about.
    pub kind: SessionEventKind,
    /// One line for a person.
    pub message: String,
}

/// What main and the bridge tell the recorder thread.
#[derive(Debug)]
enum Ctl {
    Event(SessionEvent),
    Finish(Box<SessionSummary>),
}

/// Sends session events to the recorder thread; cheap to clone, usable from any non-rt thread.
#[derive(Debug, Clone)]
pub struct EventSender {
    tx: Sender<Ctl>,
}

/// The channel of session events into the recorder thread. Made before the recorder exists,
/// so that threads started earlier (the bridge) can already hold a sender; events sent before
/// the recorder starts wait in the channel.
#[derive(Debug)]
pub struct EventChannel {
    tx: Sender<Ctl>,
    rx: Receiver<Ctl>,
}

impl Default for EventChannel {
    fn default() -> Self {
        Self::new()
    }
}

impl EventChannel {
    /// A new, empty channel.
    #[must_use]
    pub fn new() -> Self {
        let (tx, rx) = unbounded();
        Self { tx, rx }
    }

    /// A sender into the channel.
    #[must_use]
    pub fn sender(&self) -> EventSender {
        EventSender {
            tx: self.tx.clone(),
        }
    }
}

impl EventSender {
    /// Queue an event for the recording. Never blocks; a recorder that has already ended
    /// simply does not receive it.
    pub fn send(&self, t_ns: u64, kind: SessionEventKind, message: impl Into<String>) {
        let _ = self.tx.send(Ctl::Event(SessionEvent {
            t_ns,
            kind,
            message: message.into(),
        }));
    }

    /// An event sender whose events go nowhere (tests, sessions without a recorder thread).
    #[must_use]
    pub fn disconnected() -> Self {
        let (tx, _) = unbounded();
        Self { tx }
    }
}

/// What the recorder thread returns.
#[derive(Debug, Clone, PartialEq)]
pub struct RecorderReport {
    /// The merged session summary (what `finish` received).
    pub summary: SessionSummary,
    /// Records handed to the sink.
    pub records_written: u64,
    /// The first write (or finish) error, if any.
    pub error: Option<RecordWriteError>,
}

/// A running recorder thread.
#[derive(Debug)]
pub struct RecorderThread {
    handle: JoinHandle<RecorderReport>,
    events: EventSender,
}

/// Why the recorder thread could not be joined.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum RecorderJoinError {
    /// It did not finish within the time given (a stuck disk or file system).
    #[error("the recorder did not finish writing within {0:?}; the recording may be incomplete")]
    Timeout(Duration),
    /// It panicked (a bug).
    #[error("the recorder thread failed (internal error); the recording may be incomplete")]
    Panicked,
}

impl RecorderThread {
    /// A sender for session events.
    #[must_use]
    pub fn events(&self) -> EventSender {
        self.events.clone()
    }

    /// True once the thread has returned (before `finish`, only after a panic).
    #[must_use]
    pub fn is_finished(&self) -> bool {
        self.handle.is_finished()
    }

    /// Hand over the loop's own figures (`loop_summary`: ticks, duration, latency, overruns,
    /// drops, stimulation time, faults), let the thread drain its queue, merge, call
    /// `finish`, and wait up to `timeout` for it.
    pub fn finish(
        self,
        loop_summary: SessionSummary,
        timeout: Duration,
    ) -> Result<RecorderReport, RecorderJoinError> {
        let _ = self.events.tx.send(Ctl::Finish(Box::new(loop_summary)));
        let poll = Duration::from_millis(10);
        let mut waited = Duration::ZERO;
        while !self.handle.is_finished() {
            if waited >= timeout {
                return Err(RecorderJoinError::Timeout(timeout));
            }
            std::thread::sleep(poll);
            waited += poll;
        }
        self.handle.join().map_err(|_| RecorderJoinError::Panicked)
    }
}

/// Merge the record-derived summary (cycles, largest pulse width) into the loop's figures,
/// which are authoritative for everything the loop counts itself (it sees every tick; the
/// recorder misses the ones a full queue dropped).
#[must_use]
pub fn merge_summaries(observed: &SessionSummary, loop_figures: SessionSummary) -> SessionSummary {
    SessionSummary {
        cycles: observed.cycles.clone(),
        pw_max_applied_us: observed.pw_max_applied_us,
        ..loop_figures
    }
}

/// Spawn the recorder thread around `sink`, draining `rx` and `events`, away from `rt_cpu`.
pub fn spawn_recorder(
    mut sink: Box<dyn RecordSink + Send>,
    rx: Receiver<TickRecord>,
    events: EventChannel,
    shared: Arc<RtShared>,
    period_s: f64,
    rt_cpu: usize,
) -> std::io::Result<RecorderThread> {
    let EventChannel { tx, rx: ctl_rx } = events;
    let handle = std::thread::Builder::new()
        .name("fesd-recorder".to_string())
        .spawn(move || {
            block_termination_signals();
            keep_off_cpu(rt_cpu);
            let mut observed = SessionSummary::new(period_s);
            let mut error: Option<RecordWriteError> = None;
            let mut written = 0u64;
            let mut last_t_ns = 0u64;
            let mut finish: Option<Box<SessionSummary>> = None;
            loop {
                let mut got = 0usize;
                let mut disconnected = false;
                loop {
                    match rx.try_recv() {
                        Ok(r) => {
                            got += 1;
                            last_t_ns = r.t_ns;
                            observed.observe(&r);
                            if error.is_none() {
                                match sink.write(&r) {
                                    Ok(()) => written += 1,
                                    Err(e) => {
                                        shared.latch_fault(FaultFlags::RECORDER);
                                        error = Some(e);
                                    }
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
                while let Ok(msg) = ctl_rx.try_recv() {
                    match msg {
                        Ctl::Event(ev) => {
                            if error.is_none() {
                                let t = if ev.t_ns == 0 { last_t_ns } else { ev.t_ns };
                                if let Err(e) = sink.session_event(t, ev.kind, &ev.message) {
                                    shared.latch_fault(FaultFlags::RECORDER);
                                    error = Some(e);
                                }
                            }
                        }
                        Ctl::Finish(s) => finish = Some(s),
                    }
                }
                // The loop's senders are gone (or were never there) and main has sent the
                // loop's figures: everything has been drained.
                if disconnected && let Some(loop_figures) = finish.take() {
                    let summary = merge_summaries(&observed, *loop_figures);
                    if let Err(e) = sink.finish(&summary) {
                        error.get_or_insert(e);
                    }
                    return RecorderReport {
                        summary,
                        records_written: written,
                        error,
                    };
                }
                if got == 0 {
                    std::thread::sleep(RECORDER_POLL);
                }
            }
        })?;
    Ok(RecorderThread {
        handle,
        events: EventSender { tx },
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::telemetry::VecSink;
    use crossbeam_channel::bounded;
    use std::path::Path;
    use std::sync::Mutex;

    /// The error of a test sink whose lock was poisoned.
    fn poisoned() -> RecordWriteError {
        RecordWriteError::io(
            "writing",
            Path::new("test.mcap"),
            &std::io::Error::other("poisoned"),
        )
    }

    /// A sink that shares what it got with the test, and fails on request.
    struct SharedSink {
        inner: Arc<Mutex<VecSink>>,
        fail_at: Option<usize>,
    }

    impl RecordSink for SharedSink {
        fn write(&mut self, r: &TickRecord) -> Result<(), RecordWriteError> {
            let mut v = self.inner.lock().map_err(|_| poisoned())?;
            if Some(v.records.len()) == self.fail_at {
                return Err(RecordWriteError::io(
                    "writing",
                    Path::new("test.mcap"),
                    &std::io::Error::from(std::io::ErrorKind::StorageFull),
                ));
            }
            v.write(r)
        }
        fn session_event(
            &mut self,
            t: u64,
            k: SessionEventKind,
            m: &str,
        ) -> Result<(), RecordWriteError> {
            let mut v = self.inner.lock().map_err(|_| poisoned())?;
            v.session_event(t, k, m)
        }
        fn finish(&mut self, s: &SessionSummary) -> Result<(), RecordWriteError> {
            let mut v = self.inner.lock().map_err(|_| poisoned())?;
            v.finish(s)
        }
    }

    fn run(fail_at: Option<usize>, n: u64) -> (RecorderReport, Arc<Mutex<VecSink>>, u32) {
        let inner = Arc::new(Mutex::new(VecSink::default()));
        let sink = SharedSink {
            inner: Arc::clone(&inner),
            fail_at,
        };
        let shared = Arc::new(RtShared::new());
        let (tx, rx) = bounded(64);
        let events = EventChannel::new();
        events
            .sender()
            .send(0, SessionEventKind::Signal, "SIGTERM: normal stop");
        let rec = spawn_recorder(
            Box::new(sink),
            rx,
            events,
            Arc::clone(&shared),
            0.01,
            usize::MAX,
        )
        .expect("spawn");
        for tick in 0..n {
            let r = TickRecord {
                tick,
                t_ns: tick * 10_000_000,
                ..TickRecord::default()
            };
            tx.send(r).expect("queue open");
        }
        drop(tx);
        let loop_figures = SessionSummary {
            ticks: n,
            overruns: 7,
            ..SessionSummary::new(0.01)
        };
        let report = rec
            .finish(loop_figures, Duration::from_secs(10))
            .expect("recorder finished");
        (report, inner, shared.take_faults())
    }

    #[test]
    fn every_record_and_event_reaches_the_sink_and_finish_gets_the_merged_summary() {
        let (report, inner, faults) = run(None, 500);
        assert_eq!(report.records_written, 500);
        assert!(report.error.is_none());
        assert_eq!(faults, 0);
        let v = inner.lock().expect("lock");
        assert_eq!(v.records.len(), 500);
        assert_eq!(v.events.len(), 1);
        assert_eq!(v.events[0].1, SessionEventKind::Signal);
        let s = v.summary.as_ref().expect("finish called");
        assert_eq!((s.ticks, s.overruns), (500, 7));
    }

    #[test]
    fn a_write_error_latches_the_recorder_fault_and_stops_writing() {
        let (report, inner, faults) = run(Some(10), 100);
        assert_eq!(report.records_written, 10);
        assert!(matches!(
            report.error,
            Some(RecordWriteError::Io {
                kind: std::io::ErrorKind::StorageFull,
                ..
            })
        ));
        assert_eq!(faults, FaultFlags::RECORDER);
        assert_eq!(inner.lock().expect("lock").records.len(), 10);
    }
}
