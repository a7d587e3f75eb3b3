//! The monitor's view-model: everything `fesd monitor` shows, computed from the state samples
//! it has received and the time it is given. Pure: no terminal, no iceoryx2, no clock reads
//! (`now` is always passed in), so every decision — staleness, a new session, when to let go of
//! the service, which faults to name — is unit-tested here.
//!
//! Must not: send commands, draw, or touch iceoryx2.
//!
//! Units are in the names; angles are knee flexion in degrees (0 = full extension, about 90 =
//! shank hanging at rest, positive = flexion); plot time is seconds since session start.

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use crate::config::MAX_CHANNELS;
use crate::control::ControllerPhase;
use crate::safety::SupervisorState;
use crate::telemetry::StateSample;
use crate::telemetry::live::{
    CommandReply, REPLY_ACCEPTED, REPLY_REFUSED_UNKNOWN, REPLY_SESSION_ENDED, STATE_LAYOUT_VERSION,
    state_service,
};

/// No sample for this long means the session is stale. The loop publishes every tick at
/// `loop.rate_hz` >= 10 Hz, so this is at least ten missing samples: a hung or dead daemon,
/// not jitter.
pub const STALE_AFTER: Duration = Duration::from_secs(1);

/// An open state service that delivered nothing new for this long is let go of and opened
/// again. Holding a dead daemon's service keeps it alive, and a new daemon would then have to
/// open it with the old one's settings (and a daemon of another fesd version could not start).
pub const RELEASE_AFTER: Duration = Duration::from_secs(2);

/// Default length of the scrolling plot [s]: a few swing cycles of a seated knee.
pub const DEFAULT_WINDOW_S: f64 = 10.0;

/// Points the plot keeps at most over its window; more samples are thinned by time so that a
/// 1000 Hz session does not cost 30 000 points a frame. At the default window this keeps one
/// point per 5 ms, far finer than a swing of about 1 Hz.
pub const MAX_PLOT_POINTS: usize = 2000;

/// Completed cycles kept for the cycle-error history.
pub const CYCLE_HISTORY_LEN: usize = 16;

/// One point of the scrolling plot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlotPoint {
    /// Time since session start [s].
    pub t_s: f64,
    /// Filtered knee angle [deg].
    pub angle_deg: f64,
    /// Controller reference or target [deg]; NaN when none.
    pub reference_deg: f64,
    /// Applied pulse width per channel slot [µs].
    pub pw_us: [f32; MAX_CHANNELS],
}

/// The last `window_s` seconds of knee angle, reference and pulse width, thinned to at most
/// [`MAX_PLOT_POINTS`].
#[derive(Debug, Clone)]
pub struct AngleHistory {
    window_s: f64,
    min_dt_s: f64,
    points: VecDeque<PlotPoint>,
}

impl AngleHistory {
    /// An empty history over `window_s` seconds (at least one second).
    #[must_use]
    pub fn new(window_s: f64) -> Self {
        let window_s = if window_s.is_finite() {
            window_s.max(1.0)
        } else {
            DEFAULT_WINDOW_S
        };
        Self {
            window_s,
            min_dt_s: window_s / MAX_PLOT_POINTS as f64,
            points: VecDeque::with_capacity(MAX_PLOT_POINTS + 1),
        }
    }

    /// Length of the window [s].
    #[must_use]
    pub fn window_s(&self) -> f64 {
        self.window_s
    }

    /// Add a point; points closer than the thinning step to the previous one are skipped,
    /// points older than the window are dropped. Time must not run backwards within a
    /// session (the caller clears the history for a new one); a point that does is ignored.
    pub fn push(&mut self, p: PlotPoint) {
        if let Some(last) = self.points.back()
            && p.t_s < last.t_s + self.min_dt_s
        {
            return;
        }
        self.points.push_back(p);
        let oldest_s = p.t_s - self.window_s;
        while self.points.front().is_some_and(|q| q.t_s < oldest_s) {
            self.points.pop_front();
        }
    }

    /// Forget everything (a new session).
    pub fn clear(&mut self) {
        self.points.clear();
    }

    /// The points, oldest first.
    pub fn points(&self) -> impl Iterator<Item = &PlotPoint> {
        self.points.iter()
    }

    /// Number of points held.
    #[must_use]
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// True when no point is held.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// The time axis of the plot: the window ending at the newest point [s].
    #[must_use]
    pub fn t_bounds(&self) -> (f64, f64) {
        let end = self
            .points
            .back()
            .map_or(self.window_s, |p| p.t_s.max(self.window_s));
        (end - self.window_s, end)
    }

    /// Angle axis covering the finite angles and references held, rounded out to 10 degrees;
    /// `[0, 90]` (extension to hanging) when nothing is held.
    #[must_use]
    pub fn angle_bounds_deg(&self) -> (f64, f64) {
        let (lo, hi) = self
            .points
            .iter()
            .flat_map(|p| [p.angle_deg, p.reference_deg])
            .filter(|v| v.is_finite())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                (lo.min(v), hi.max(v))
            });
        if lo > hi {
            return (0.0, 90.0);
        }
        const STEP_DEG: f64 = 10.0;
        let lo = (lo / STEP_DEG).floor() * STEP_DEG;
        let hi = ((hi / STEP_DEG).ceil() * STEP_DEG).max(lo + STEP_DEG);
        (lo, hi)
    }

    /// Largest applied pulse width held, over every slot [µs] (0 when none).
    #[must_use]
    pub fn pw_max_us(&self) -> f32 {
        self.points
            .iter()
            .flat_map(|p| p.pw_us)
            .filter(|v| v.is_finite())
            .fold(0.0, f32::max)
    }
}

/// One completed swing cycle, as the state sample reports it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CycleEntry {
    /// Cycle index (1 for the first).
    pub cycle: u32,
    /// Maximum flexion [deg].
    pub max_flexion_deg: f64,
    /// Maximum extension [deg].
    pub max_extension_deg: f64,
    /// Cycle error [deg]; NaN for controllers without a target.
    pub error_deg: f64,
    /// Stimulation delivered [s].
    pub burst_s: f64,
}

/// What is known about the session being watched.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SessionInfo {
    /// Wall clock at the session's `t_ns = 0` [ns since the Unix epoch]; identifies it.
    pub start_unix_ns: u64,
    /// Loop rate [Hz].
    pub rate_hz: u32,
    /// Configured stimulation channels.
    pub channels: u8,
}

/// The state of the monitor's subscription, as the source reports it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SourceStatus {
    /// Not subscribed; the reason (no session, a session without live state, ...) in words.
    NotOpen(String),
    /// Subscribed to the state service.
    Open,
    /// The publisher's payload is not the layout this monitor reads; in words.
    Incompatible(String),
}

/// How the link to the session looks right now.
#[derive(Debug, Clone, PartialEq)]
pub enum Link {
    /// No sample of any session yet.
    Waiting,
    /// Samples arrive.
    Live,
    /// The session's samples stopped without a final sample.
    Stale {
        /// Time since the last sample.
        silent: Duration,
    },
    /// The session sent its final sample.
    Ended {
        /// The supervisor state of the final sample (`SupervisorState` as u8).
        supervisor_state: u8,
    },
    /// The publisher is of another layout; nothing is shown from it.
    Incompatible(String),
}

/// What [`MonitorView::ingest`] made of a sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ingest {
    /// The next sample of the session being watched.
    Next,
    /// The first sample of a session (the first one seen, or a restarted daemon).
    NewSession,
    /// A sample seen before (history on re-subscribing); ignored.
    Duplicate,
    /// A sample of another layout version; ignored (the caller refuses the publisher).
    WrongLayout(u32),
}

/// Which operator command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CommandKind {
    /// Normal stop: ramp down, then stop.
    Stop,
    /// Emergency stop: zero output at once.
    EmergencyStop,
}

impl CommandKind {
    fn index(self) -> usize {
        match self {
            CommandKind::Stop => 0,
            CommandKind::EmergencyStop => 1,
        }
    }

    /// The command's name as the operator sees it.
    #[must_use]
    pub fn label(self) -> &'static str {
        match self {
            CommandKind::Stop => "STOP",
            CommandKind::EmergencyStop => "EMERGENCY STOP",
        }
    }
}

/// What became of an operator command.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum CommandResult {
    /// Sent; no answer yet.
    Pending,
    /// The session answered.
    Replied(CommandReply),
    /// It could not be delivered; the reason as one sentence.
    Failed(String),
}

/// The last operator command and its answer, for the status line.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CommandNote {
    /// Which command.
    pub kind: CommandKind,
    /// Its answer so far.
    pub result: CommandResult,
    /// When the key was pressed.
    pub sent_at: Instant,
    /// Time from the key to the answer, once answered.
    pub took: Option<Duration>,
}

impl CommandNote {
    /// True when the session accepted the command.
    #[must_use]
    pub fn accepted(&self) -> bool {
        matches!(&self.result, CommandResult::Replied(r) if r.status == REPLY_ACCEPTED)
    }

    /// The note in words, e.g. "STOP accepted after tick 812 (4 ms)".
    #[must_use]
    pub fn text(&self) -> String {
        let name = self.kind.label();
        let took = self
            .took
            .map(|d| format!(" ({} ms)", d.as_millis()))
            .unwrap_or_default();
        match &self.result {
            CommandResult::Pending => format!("{name} sent, waiting for the answer"),
            CommandResult::Replied(r) => match r.status {
                REPLY_ACCEPTED => format!("{name} accepted after tick {}{took}", r.tick),
                REPLY_SESSION_ENDED => {
                    format!("{name}: the session has already ended; nothing to stop{took}")
                }
                REPLY_REFUSED_UNKNOWN => format!("{name} refused as unknown{took}"),
                other => format!("{name} refused (status {other}){took}"),
            },
            CommandResult::Failed(why) => format!("{name} NOT delivered: {why}"),
        }
    }
}

/// The monitor's whole view of one instance.
#[derive(Debug, Clone)]
pub struct MonitorView {
    instance: String,
    source: SourceStatus,
    session: Option<SessionInfo>,
    latest: Option<StateSample>,
    last_sample_at: Option<Instant>,
    ended: bool,
    history: AngleHistory,
    cycles: VecDeque<CycleEntry>,
    sessions_seen: u32,
    samples: u64,
    missed: u64,
    commands: [Option<CommandNote>; 2],
}

impl MonitorView {
    /// A view of `instance` (the `telemetry.instance` of the session) with a plot window of
    /// `window_s` seconds.
    #[must_use]
    pub fn new(instance: &str, window_s: f64) -> Self {
        Self {
            instance: instance.to_string(),
            source: SourceStatus::NotOpen("not subscribed yet".to_string()),
            session: None,
            latest: None,
            last_sample_at: None,
            ended: false,
            history: AngleHistory::new(window_s),
            cycles: VecDeque::with_capacity(CYCLE_HISTORY_LEN),
            sessions_seen: 0,
            samples: 0,
            missed: 0,
            commands: [None, None],
        }
    }

    /// The instance watched.
    #[must_use]
    pub fn instance(&self) -> &str {
        &self.instance
    }

    /// `fesd/<instance>/state`.
    #[must_use]
    pub fn service(&self) -> String {
        state_service(&self.instance)
    }

    /// Take one received sample, at `now`.
    pub fn ingest(&mut self, s: &StateSample, now: Instant) -> Ingest {
        if s.layout_version != STATE_LAYOUT_VERSION {
            return Ingest::WrongLayout(s.layout_version);
        }
        let same_session = self
            .session
            .is_some_and(|i| i.start_unix_ns == s.session_start_unix_ns);
        let verdict = match (&self.latest, same_session) {
            (Some(last), true) if s.tick <= last.tick => return Ingest::Duplicate,
            (Some(last), true) => {
                self.missed += s.tick - last.tick - 1;
                Ingest::Next
            }
            _ => {
                self.session = Some(SessionInfo {
                    start_unix_ns: s.session_start_unix_ns,
                    rate_hz: s.rate_hz,
                    channels: s.channels,
                });
                self.history.clear();
                self.cycles.clear();
                self.ended = false;
                self.samples = 0;
                self.missed = 0;
                self.sessions_seen += 1;
                Ingest::NewSession
            }
        };
        if s.cycle > 0 && self.cycles.back().is_none_or(|c| c.cycle != s.cycle) {
            if self.cycles.len() == CYCLE_HISTORY_LEN {
                self.cycles.pop_front();
            }
            self.cycles.push_back(CycleEntry {
                cycle: s.cycle,
                max_flexion_deg: s.cycle_max_flexion_deg,
                max_extension_deg: s.cycle_max_extension_deg,
                error_deg: s.cycle_error_deg,
                burst_s: s.cycle_burst_s,
            });
        }
        self.history.push(PlotPoint {
            t_s: s.t_ns as f64 * 1e-9,
            angle_deg: s.knee_angle_deg,
            reference_deg: s.reference_deg,
            pw_us: s.pw_us,
        });
        self.ended |= s.final_sample != 0;
        self.latest = Some(*s);
        self.last_sample_at = Some(now);
        self.samples += 1;
        verdict
    }

    /// Record what the source reports about the subscription.
    pub fn set_source(&mut self, status: SourceStatus) {
        self.source = status;
    }

    /// The subscription's status.
    #[must_use]
    pub fn source(&self) -> &SourceStatus {
        &self.source
    }

    /// How the link looks at `now`.
    #[must_use]
    pub fn link(&self, now: Instant) -> Link {
        if let SourceStatus::Incompatible(why) = &self.source {
            return Link::Incompatible(why.clone());
        }
        match (&self.latest, self.last_sample_at) {
            (Some(s), _) if self.ended => Link::Ended {
                supervisor_state: s.supervisor_state,
            },
            (Some(_), Some(at)) => {
                let silent = now.saturating_duration_since(at);
                if silent > STALE_AFTER {
                    Link::Stale { silent }
                } else {
                    Link::Live
                }
            }
            _ => Link::Waiting,
        }
    }

    /// True when an open subscription, opened at `opened_at`, should be let go of and opened
    /// again: the session's final sample came through it, or nothing new arrived for
    /// [`RELEASE_AFTER`] (since the opening or the last sample, whichever is later). A
    /// subscription opened after the final sample is given that time to deliver a new
    /// daemon's first sample.
    #[must_use]
    pub fn release_due(&self, opened_at: Instant, now: Instant) -> bool {
        let last = self.last_sample_at;
        if self.ended && last.is_some_and(|t| t >= opened_at) {
            return true;
        }
        let since = last.map_or(opened_at, |t| t.max(opened_at));
        now.saturating_duration_since(since) >= RELEASE_AFTER
    }

    /// The newest sample of the current (or last) session.
    #[must_use]
    pub fn latest(&self) -> Option<&StateSample> {
        self.latest.as_ref()
    }

    /// The current (or last) session.
    #[must_use]
    pub fn session(&self) -> Option<&SessionInfo> {
        self.session.as_ref()
    }

    /// Sessions seen since the monitor started.
    #[must_use]
    pub fn sessions_seen(&self) -> u32 {
        self.sessions_seen
    }

    /// Samples of the current session received.
    #[must_use]
    pub fn samples(&self) -> u64 {
        self.samples
    }

    /// Samples of the current session the monitor did not receive (tick gaps): its own drops,
    /// not the daemon's.
    #[must_use]
    pub fn missed(&self) -> u64 {
        self.missed
    }

    /// The scrolling plot's data.
    #[must_use]
    pub fn history(&self) -> &AngleHistory {
        &self.history
    }

    /// The last completed cycles, oldest first.
    pub fn cycles(&self) -> impl DoubleEndedIterator<Item = &CycleEntry> + ExactSizeIterator {
        self.cycles.iter()
    }

    /// Record a command the operator just sent.
    pub fn command_sent(&mut self, kind: CommandKind, now: Instant) {
        self.commands[kind.index()] = Some(CommandNote {
            kind,
            result: CommandResult::Pending,
            sent_at: now,
            took: None,
        });
    }

    /// Record the answer to the last command of `kind`. Each kind keeps its own note, so a
    /// late answer to a STOP never hides what became of an EMERGENCY STOP.
    pub fn command_answered(&mut self, kind: CommandKind, result: CommandResult, now: Instant) {
        let sent_at = self.commands[kind.index()]
            .as_ref()
            .map_or(now, |n| n.sent_at);
        self.commands[kind.index()] = Some(CommandNote {
            kind,
            result,
            sent_at,
            took: Some(now.saturating_duration_since(sent_at)),
        });
    }

    /// The last command of `kind` and its answer.
    #[must_use]
    pub fn command(&self, kind: CommandKind) -> Option<&CommandNote> {
        self.commands[kind.index()].as_ref()
    }

    /// The notes of the commands sent so far, the most recent first.
    #[must_use]
    pub fn command_notes(&self) -> Vec<&CommandNote> {
        let mut notes: Vec<&CommandNote> = self.commands.iter().flatten().collect();
        notes.sort_by_key(|n| std::cmp::Reverse(n.sent_at));
        notes
    }

    /// The link in one sentence, e.g. "waiting for fesd/lab/state (no fesd session publishes
    /// it)".
    #[must_use]
    pub fn link_text(&self, now: Instant) -> String {
        let service = self.service();
        let why = match &self.source {
            SourceStatus::NotOpen(why) => format!(" ({why})"),
            _ => String::new(),
        };
        match self.link(now) {
            Link::Waiting => format!("waiting for {service}{why}"),
            Link::Live => "live".to_string(),
            Link::Stale { silent } => format!(
                "stale: no sample for {:.1} s; waiting for {service}{why}",
                silent.as_secs_f64()
            ),
            Link::Ended { supervisor_state } => format!(
                "session ended ({}); waiting for {service}",
                supervisor_state_name(supervisor_state)
            ),
            Link::Incompatible(why) => format!("refused {service}: {why}"),
        }
    }
}

/// The supervisor state in words (`supervisor_state` of the sample): the recorded name
/// ([`SupervisorState::ALL`]) with spaces, in capitals when it needs the operator's eye.
#[must_use]
pub fn supervisor_state_name(v: u8) -> String {
    let Some(state) = SupervisorState::from_u8(v) else {
        return "unknown state".to_string();
    };
    let words = state.name().replace('_', " ");
    if supervisor_state_alarming(v) {
        words.to_uppercase()
    } else {
        words
    }
}

/// True for the supervisor states that need the operator's eye (a fault or an emergency stop).
#[must_use]
pub fn supervisor_state_alarming(v: u8) -> bool {
    v == SupervisorState::Faulted as u8 || v == SupervisorState::EmergencyStopped as u8
}

/// The controller phase in words (`controller_phase` of the sample).
#[must_use]
pub fn controller_phase_name(v: u8) -> &'static str {
    ControllerPhase::from_u8(v).map_or("unknown phase", ControllerPhase::name)
}

/// Each latched fault of `flags` in words, one entry per bit, in bit order; the words are
/// [`crate::safety::FaultFlags::ALL`]'s (the same as [`crate::safety::fault_message`]), bits it does
/// not know are named by number.
#[must_use]
pub fn fault_names(flags: u32) -> Vec<String> {
    (0..u32::BITS)
        .map(|bit| 1u32 << bit)
        .filter(|mask| flags & mask != 0)
        .map(|mask| {
            crate::safety::FaultFlags::ALL
                .iter()
                .find(|(bit, _, _)| *bit == mask)
                .map_or_else(
                    || format!("unknown fault bit {}", mask.trailing_zeros()),
                    |(_, _, words)| (*words).to_string(),
                )
        })
        .collect()
}

/// Wall-clock time of `unix_ns` as local "YYYY-MM-DD HH:MM:SS" (UTC with a "Z" when the local
/// time zone cannot be had).
#[must_use]
pub fn local_time(unix_ns: u64) -> String {
    let secs = (unix_ns / 1_000_000_000) as libc::time_t;
    // SAFETY: localtime_r writes only into the `tm` we pass and reads `secs`; an all-zero `tm`
    // is a valid value of this plain C struct.
    let mut tm: libc::tm = unsafe { std::mem::zeroed() };
    let ok = unsafe { !libc::localtime_r(&secs, &mut tm).is_null() };
    if ok {
        format!(
            "{:04}-{:02}-{:02} {:02}:{:02}:{:02}",
            tm.tm_year + 1900,
            tm.tm_mon + 1,
            tm.tm_mday,
            tm.tm_hour,
            tm.tm_min,
            tm.tm_sec
        )
    } else {
        format!("{}Z", unix_ns / 1_000_000_000)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::safety::FaultFlags;

    const START_A: u64 = 1_700_000_000_000_000_000;
    const START_B: u64 = START_A + 90_000_000_000;

    fn sample(start: u64, tick: u64) -> StateSample {
        StateSample {
            tick,
            t_ns: tick * 10_000_000,
            session_start_unix_ns: start,
            knee_angle_deg: 60.0,
            reference_deg: 65.0,
            rate_hz: 100,
            channels: 1,
            ..StateSample::default()
        }
    }

    #[test]
    fn history_keeps_only_the_window() {
        let mut h = AngleHistory::new(2.0);
        for i in 0..1000 {
            h.push(PlotPoint {
                t_s: f64::from(i) * 0.01,
                angle_deg: 50.0,
                reference_deg: f64::NAN,
                pw_us: [0.0; 4],
            });
        }
        let first = h.points().next().map(|p| p.t_s).unwrap_or_default();
        let last = h.points().last().map(|p| p.t_s).unwrap_or_default();
        assert!((last - 9.99).abs() < 1e-9, "{last}");
        assert!(
            last - first <= 2.0 + 1e-9 && last - first > 1.9,
            "{first}..{last}"
        );
        let (t0, t1) = h.t_bounds();
        assert!((t1 - last).abs() < 1e-9 && (t1 - t0 - 2.0).abs() < 1e-9);
    }

    #[test]
    fn history_thins_fast_sessions_to_the_point_budget() {
        let mut h = AngleHistory::new(DEFAULT_WINDOW_S);
        // 30 s at 2000 Hz.
        for i in 0..60_000 {
            h.push(PlotPoint {
                t_s: f64::from(i) / 2000.0,
                angle_deg: 50.0,
                reference_deg: f64::NAN,
                pw_us: [0.0; 4],
            });
        }
        assert!(h.len() <= MAX_PLOT_POINTS + 1, "{}", h.len());
        assert!(h.len() >= MAX_PLOT_POINTS / 2, "{}", h.len());
    }

    #[test]
    fn angle_axis_covers_angle_and_reference_rounded_to_ten_degrees() {
        let mut h = AngleHistory::new(5.0);
        assert_eq!(h.angle_bounds_deg(), (0.0, 90.0));
        for (i, a) in [12.0, 87.5, f64::NAN].into_iter().enumerate() {
            h.push(PlotPoint {
                t_s: i as f64,
                angle_deg: a,
                reference_deg: 95.0,
                pw_us: [0.0, 40.0, 0.0, 0.0],
            });
        }
        assert_eq!(h.angle_bounds_deg(), (10.0, 100.0));
        assert_eq!(h.pw_max_us(), 40.0);
    }

    #[test]
    fn a_gap_in_ticks_counts_as_missed_by_the_monitor() {
        let mut v = MonitorView::new("lab", 10.0);
        let t = Instant::now();
        assert_eq!(v.ingest(&sample(START_A, 5), t), Ingest::NewSession);
        assert_eq!(v.ingest(&sample(START_A, 6), t), Ingest::Next);
        assert_eq!(v.ingest(&sample(START_A, 10), t), Ingest::Next);
        assert_eq!(v.missed(), 3);
        assert_eq!(v.samples(), 3);
    }

    #[test]
    fn a_repeated_sample_is_a_duplicate_and_does_not_refresh_liveness() {
        let mut v = MonitorView::new("lab", 10.0);
        let t0 = Instant::now();
        v.ingest(&sample(START_A, 7), t0);
        let later = t0 + STALE_AFTER * 3;
        assert_eq!(v.ingest(&sample(START_A, 7), later), Ingest::Duplicate);
        assert!(matches!(v.link(later), Link::Stale { .. }));
    }

    #[test]
    fn link_goes_stale_when_samples_stop_and_live_again_when_they_resume() {
        let mut v = MonitorView::new("lab", 10.0);
        let t0 = Instant::now();
        assert_eq!(v.link(t0), Link::Waiting);
        v.ingest(&sample(START_A, 1), t0);
        assert_eq!(v.link(t0 + STALE_AFTER / 2), Link::Live);
        let t1 = t0 + STALE_AFTER + Duration::from_millis(300);
        assert_eq!(
            v.link(t1),
            Link::Stale {
                silent: STALE_AFTER + Duration::from_millis(300)
            }
        );
        assert!(v.link_text(t1).contains("waiting for fesd/lab/state"));
        v.ingest(&sample(START_A, 2), t1);
        assert_eq!(v.link(t1), Link::Live);
    }

    #[test]
    fn a_new_session_start_is_a_restart_and_clears_the_plot_and_cycles() {
        let mut v = MonitorView::new("lab", 10.0);
        let t = Instant::now();
        for tick in 1..200 {
            let mut s = sample(START_A, tick);
            s.cycle = (tick / 100) as u32;
            v.ingest(&s, t);
        }
        let mut last = sample(START_A, 200);
        last.final_sample = 1;
        last.supervisor_state = SupervisorState::Stopped as u8;
        v.ingest(&last, t);
        assert_eq!(
            v.link(t),
            Link::Ended {
                supervisor_state: SupervisorState::Stopped as u8
            }
        );
        assert_eq!(v.cycles().len(), 1);
        // Daemon B: its ticks start again, its start time differs.
        let mut b = sample(START_B, 0);
        b.rate_hz = 250;
        assert_eq!(v.ingest(&b, t), Ingest::NewSession);
        assert_eq!(v.sessions_seen(), 2);
        assert_eq!(v.link(t), Link::Live);
        assert_eq!(
            v.session().map(|s| (s.start_unix_ns, s.rate_hz)),
            Some((START_B, 250))
        );
        assert_eq!(v.history().len(), 1);
        assert_eq!(v.cycles().len(), 0);
        assert_eq!((v.samples(), v.missed()), (1, 0));
    }

    #[test]
    fn a_sample_of_another_layout_is_refused() {
        let mut v = MonitorView::new("lab", 10.0);
        let mut s = sample(START_A, 1);
        s.layout_version = STATE_LAYOUT_VERSION + 1;
        assert_eq!(
            v.ingest(&s, Instant::now()),
            Ingest::WrongLayout(STATE_LAYOUT_VERSION + 1)
        );
        assert!(v.latest().is_none());
    }

    #[test]
    fn an_incompatible_publisher_shows_above_everything() {
        let mut v = MonitorView::new("lab", 10.0);
        let t = Instant::now();
        v.ingest(&sample(START_A, 1), t);
        v.set_source(SourceStatus::Incompatible(
            "it sends fesd::StateSample::v2".into(),
        ));
        assert!(matches!(v.link(t), Link::Incompatible(_)));
        assert!(
            v.link_text(t)
                .starts_with("refused fesd/lab/state: it sends")
        );
    }

    #[test]
    fn cycle_history_records_each_completed_cycle_once_and_keeps_the_newest() {
        let mut v = MonitorView::new("lab", 10.0);
        let t = Instant::now();
        let mut tick = 0;
        for cycle in 0..=(CYCLE_HISTORY_LEN as u32 + 3) {
            for _ in 0..3 {
                tick += 1;
                let mut s = sample(START_A, tick);
                s.cycle = cycle;
                s.cycle_error_deg = -f64::from(cycle);
                v.ingest(&s, t);
            }
        }
        let got: Vec<u32> = v.cycles().map(|c| c.cycle).collect();
        let want: Vec<u32> = (4..=(CYCLE_HISTORY_LEN as u32 + 3)).collect();
        assert_eq!(got, want);
        assert_eq!(v.cycles().last().map(|c| c.error_deg), Some(-19.0));
    }

    #[test]
    fn release_is_due_after_silence_and_when_the_end_came_through_this_subscription() {
        let mut v = MonitorView::new("lab", 10.0);
        let t0 = Instant::now();
        assert!(!v.release_due(t0, t0 + RELEASE_AFTER / 2));
        assert!(v.release_due(t0, t0 + RELEASE_AFTER));
        v.ingest(&sample(START_A, 1), t0 + RELEASE_AFTER / 2);
        assert!(!v.release_due(t0, t0 + RELEASE_AFTER));
        assert!(v.release_due(t0, t0 + RELEASE_AFTER * 2));
        let mut last = sample(START_A, 2);
        last.final_sample = 1;
        let t_end = t0 + RELEASE_AFTER;
        v.ingest(&last, t_end);
        assert!(v.release_due(t0, t_end));
        // Subscribed again after the end: wait for a new daemon's first sample ...
        let t_reopen = t_end + Duration::from_millis(500);
        assert!(!v.release_due(t_reopen, t_reopen));
        assert!(!v.release_due(t_reopen, t_reopen + RELEASE_AFTER / 2));
        // ... but not forever.
        assert!(v.release_due(t_reopen, t_reopen + RELEASE_AFTER));
        // The new daemon's samples keep it.
        v.ingest(&sample(START_B, 0), t_reopen + Duration::from_millis(10));
        assert!(!v.release_due(t_reopen, t_reopen + RELEASE_AFTER));
    }

    #[test]
    fn faults_are_named_in_words_one_per_bit() {
        assert!(fault_names(0).is_empty());
        let names = fault_names(FaultFlags::SENSOR_STALE | FaultFlags::EMERGENCY_STOP | 1 << 30);
        assert_eq!(names.len(), 3);
        assert!(names[0].starts_with("sensor stale"), "{names:?}");
        assert_eq!(names[1], "emergency stop");
        assert_eq!(names[2], "unknown fault bit 30");
    }

    #[test]
    fn states_and_phases_are_named() {
        assert_eq!(
            supervisor_state_name(SupervisorState::RampingDown as u8),
            "ramping down"
        );
        assert_eq!(
            supervisor_state_name(SupervisorState::EmergencyStopped as u8),
            "EMERGENCY STOPPED"
        );
        assert_eq!(supervisor_state_name(9), "unknown state");
        assert!(supervisor_state_alarming(SupervisorState::Faulted as u8));
        assert!(!supervisor_state_alarming(SupervisorState::Stopped as u8));
        assert_eq!(
            controller_phase_name(ControllerPhase::Extension as u8),
            "extension"
        );
        assert_eq!(controller_phase_name(200), "unknown phase");
    }

    #[test]
    fn command_notes_say_what_happened_per_command() {
        let mut v = MonitorView::new("lab", 10.0);
        let t = Instant::now();
        v.command_sent(CommandKind::Stop, t);
        assert_eq!(
            v.command(CommandKind::Stop)
                .map(CommandNote::text)
                .as_deref(),
            Some("STOP sent, waiting for the answer")
        );
        v.command_sent(CommandKind::EmergencyStop, t + Duration::from_millis(1));
        // The STOP's answer leaves the pending emergency stop's note alone.
        let reply = CommandReply {
            code: 1,
            status: REPLY_ACCEPTED,
            tick: 40,
        };
        v.command_answered(CommandKind::Stop, CommandResult::Replied(reply), t);
        let e = v.command(CommandKind::EmergencyStop);
        assert_eq!(e.map(|n| &n.result), Some(&CommandResult::Pending));
        let reply = CommandReply {
            code: 2,
            status: REPLY_ACCEPTED,
            tick: 41,
        };
        v.command_answered(
            CommandKind::EmergencyStop,
            CommandResult::Replied(reply),
            t + Duration::from_millis(8),
        );
        let e = v.command(CommandKind::EmergencyStop).cloned();
        assert!(e.as_ref().is_some_and(CommandNote::accepted));
        assert_eq!(
            e.map(|n| n.text()).as_deref(),
            Some("EMERGENCY STOP accepted after tick 41 (7 ms)")
        );
        assert_eq!(
            v.command_notes().first().map(|n| n.kind),
            Some(CommandKind::EmergencyStop)
        );
        v.command_answered(
            CommandKind::Stop,
            CommandResult::Failed("no fesd session is running as fesd/lab/command".into()),
            t,
        );
        assert!(
            v.command(CommandKind::Stop)
                .is_some_and(|n| n.text().starts_with("STOP NOT delivered: no fesd session"))
        );
        let ended = CommandReply {
            code: 1,
            status: REPLY_SESSION_ENDED,
            tick: 90,
        };
        v.command_answered(CommandKind::Stop, CommandResult::Replied(ended), t);
        assert!(
            v.command(CommandKind::Stop)
                .is_some_and(|n| !n.accepted() && n.text().contains("already ended"))
        );
    }

    #[test]
    fn local_time_has_date_and_time() {
        let s = local_time(START_A);
        assert_eq!(s.len(), 19, "{s}");
        assert_eq!(&s[4..5], "-");
        assert_eq!(&s[13..14], ":");
    }
}
