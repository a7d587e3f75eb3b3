//! The monitor's text mode (`fesd monitor --plain`): one status line per interval with the key
//! figures, plus a line of its own for each session start, session end, stale link, refused
//! publisher. For SSH sessions without a usable terminal, logs, and tests.
//!
//! The line formats are part of what users grep: fields are `name value [unit]` separated by
//! ` | `, the first field is the link (`live`, `waiting for ...`, `stale: ...`,
//! `session ended ...`). Angles in degrees (knee flexion, 0 = full extension).
//!
//! Must not: send commands (it has no keys; `fesd stop` does that).

use std::io::Write;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use super::MonitorError;
use super::view::{
    Link, MonitorView, SessionInfo, controller_phase_name, fault_names, local_time,
    supervisor_state_name,
};
use super::watch::{Happening, Watcher};
use crate::telemetry::StateSample;

/// How often the text mode drains the subscriber between its lines: often enough that a
/// 1000 Hz session never fills the subscriber's buffer (1024 samples).
pub const PLAIN_POLL: Duration = Duration::from_millis(50);

/// What the text mode does.
#[derive(Debug, Clone, PartialEq)]
pub struct PlainOptions {
    /// The instance watched.
    pub instance: String,
    /// Time between status lines.
    pub interval: Duration,
    /// Stop after this many status lines (`None`: no limit).
    pub count: Option<u64>,
    /// Stop after this long (`None`: no limit).
    pub duration: Option<Duration>,
}

fn num(v: f64, decimals: usize) -> String {
    if v.is_finite() {
        format!("{v:.decimals$}")
    } else {
        "-".to_string()
    }
}

fn faults_text(flags: u32) -> String {
    let names = fault_names(flags);
    if names.is_empty() {
        "no fault".to_string()
    } else {
        format!("FAULT: {}", names.join("; "))
    }
}

/// The figures of one sample, ` | `-separated.
#[must_use]
pub fn sample_fields(s: &StateSample, monitor_missed: u64) -> String {
    let slots = usize::from(s.channels).clamp(1, crate::config::MAX_CHANNELS);
    let pw: Vec<String> = (0..slots)
        .map(|c| {
            format!(
                "{}/{}",
                num(f64::from(s.pw_us[c]), 0),
                num(f64::from(s.pw_cmd_us[c]), 0)
            )
        })
        .collect();
    let cycle = if s.cycle > 0 {
        format!(
            "cycle {}: ext {} deg err {} deg",
            s.cycle,
            num(s.cycle_max_extension_deg, 1),
            num(s.cycle_error_deg, 1)
        )
    } else {
        "cycle -".to_string()
    };
    [
        format!("t {:.2} s", s.t_ns as f64 * 1e-9),
        format!("tick {}", s.tick),
        format!("{} Hz", s.rate_hz),
        format!("knee {} deg", num(s.knee_angle_deg, 1)),
        format!("vel {} deg/s", num(s.knee_velocity_dps, 0)),
        format!("ref {} deg", num(s.reference_deg, 1)),
        format!("pw {} us", pw.join(", ")),
        format!("phase {}", controller_phase_name(s.controller_phase)),
        cycle,
        format!("supervisor {}", supervisor_state_name(s.supervisor_state)),
        faults_text(s.fault_flags),
        format!(
            "latency {}/{}/{} us",
            num(f64::from(s.wake_latency_us), 0),
            num(f64::from(s.latency_p99_us), 0),
            num(f64::from(s.latency_max_us), 0)
        ),
        format!("overruns {}", s.overruns),
        format!("missed deadlines {}", s.missed_deadlines),
        format!("dropped {} rec, {} live", s.dropped_records, s.live_drops),
        format!("monitor missed {monitor_missed}"),
    ]
    .join(" | ")
}

/// The status line of `view` at `now`: the link, then the newest sample's figures (when the
/// link is not live they are the last ones seen, said so with "last:").
#[must_use]
pub fn status_line(view: &MonitorView, now: Instant) -> String {
    let head = format!("fesd/{} {}", view.instance(), view.link_text(now));
    match (view.link(now), view.latest()) {
        (Link::Live, Some(s)) => format!("{head} | {}", sample_fields(s, view.missed())),
        (Link::Stale { .. } | Link::Ended { .. }, Some(s)) => {
            format!("{head} | last: {}", sample_fields(s, view.missed()))
        }
        _ => head,
    }
}

fn session_text(info: &SessionInfo) -> String {
    format!(
        "session started {} (session_start_unix_ns {}), {} Hz, {} channel{}",
        local_time(info.start_unix_ns),
        info.start_unix_ns,
        info.rate_hz,
        info.channels,
        if info.channels == 1 { "" } else { "s" }
    )
}

/// The event line of `h`, if it has one.
#[must_use]
pub fn happening_line(view: &MonitorView, h: &Happening) -> Option<String> {
    let who = format!("fesd/{}", view.instance());
    Some(match h {
        Happening::NewSession(info) => format!("{who}: {}", session_text(info)),
        Happening::Ended(s) => format!(
            "{who}: session ended ({}) at tick {}, t {:.2} s; {}",
            supervisor_state_name(s.supervisor_state),
            s.tick,
            s.t_ns as f64 * 1e-9,
            faults_text(s.fault_flags)
        ),
        Happening::WentStale => format!(
            "{who}: stale: no sample for {:.1} s; waiting for {}",
            super::view::STALE_AFTER.as_secs_f64(),
            view.service()
        ),
        Happening::Refused(why) => format!("{who}: refused {}: {why}", view.service()),
        Happening::Answered(_) => return None,
    })
}

/// Run the text mode until `count` lines, `duration`, `quit` (a signal) or a closed output
/// (e.g. `| head`) ends it.
pub fn run_plain(
    opts: &PlainOptions,
    out: &mut dyn Write,
    quit: &AtomicBool,
) -> Result<(), MonitorError> {
    let mut w = Watcher::new(&opts.instance, super::view::DEFAULT_WINDOW_S)?;
    let start = Instant::now();
    let mut next_line = start + opts.interval;
    let mut lines = 0u64;
    let mut happenings = Vec::new();
    let write = |out: &mut dyn Write, line: &str| -> Result<bool, MonitorError> {
        match writeln!(out, "{line}").and_then(|()| out.flush()) {
            Ok(()) => Ok(true),
            Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(false),
            Err(e) => Err(MonitorError::Output(e.to_string())),
        }
    };
    loop {
        let now = Instant::now();
        w.step(now, &mut happenings);
        for h in happenings.drain(..) {
            if let Some(line) = happening_line(w.view(), &h)
                && !write(out, &line)?
            {
                return Ok(());
            }
        }
        if now >= next_line {
            if !write(out, &status_line(w.view(), now))? {
                return Ok(());
            }
            lines += 1;
            // Whole intervals from the start: a slow poll does not shift later lines.
            while next_line <= now {
                next_line += opts.interval;
            }
        }
        let done = opts.count.is_some_and(|n| lines >= n)
            || opts
                .duration
                .is_some_and(|d| now.duration_since(start) >= d)
            || quit.load(Ordering::Relaxed);
        if done {
            return Ok(());
        }
        let sleep = PLAIN_POLL.min(next_line.saturating_duration_since(Instant::now()));
        std::thread::sleep(sleep);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::monitor::view::SourceStatus;
    use crate::safety::{FaultFlags, SupervisorState};

    fn sample(tick: u64) -> StateSample {
        StateSample {
            tick,
            t_ns: tick * 10_000_000,
            session_start_unix_ns: 1_700_000_000_000_000_000,
            knee_angle_deg: 58.31,
            knee_velocity_dps: -12.0,
            reference_deg: 65.0,
            rate_hz: 100,
            channels: 2,
            pw_us: [150.0, 80.0, 0.0, 0.0],
            pw_cmd_us: [150.0, 90.0, 0.0, 0.0],
            cycle: 4,
            cycle_max_extension_deg: 55.6,
            cycle_error_deg: -9.4,
            ..StateSample::default()
        }
    }

    #[test]
    fn a_live_line_has_the_key_figures() {
        let mut v = MonitorView::new("lab", 10.0);
        let t = Instant::now();
        v.ingest(&sample(1234), t);
        let line = status_line(&v, t);
        for want in [
            "fesd/lab live | t 12.34 s | tick 1234 | 100 Hz | knee 58.3 deg",
            "ref 65.0 deg",
            "pw 150/150, 80/90 us",
            "phase idle",
            "cycle 4: ext 55.6 deg err -9.4 deg",
            "supervisor running",
            "no fault",
            "overruns 0",
            "monitor missed 0",
        ] {
            assert!(line.contains(want), "missing {want:?} in {line}");
        }
    }

    #[test]
    fn a_waiting_line_names_the_service_and_why() {
        let mut v = MonitorView::new("lab", 10.0);
        v.set_source(SourceStatus::NotOpen("no fesd session publishes it".into()));
        assert_eq!(
            status_line(&v, Instant::now()),
            "fesd/lab waiting for fesd/lab/state (no fesd session publishes it)"
        );
    }

    #[test]
    fn an_ended_session_keeps_its_last_figures_and_names_its_faults() {
        let mut v = MonitorView::new("lab", 10.0);
        let mut s = sample(9);
        s.final_sample = 1;
        s.supervisor_state = SupervisorState::EmergencyStopped as u8;
        s.fault_flags = FaultFlags::EMERGENCY_STOP;
        let t = Instant::now();
        v.ingest(&s, t);
        let line = status_line(&v, t);
        assert!(
            line.starts_with(
                "fesd/lab session ended (EMERGENCY STOPPED); waiting for fesd/lab/state | last: t 0.09 s"
            ),
            "{line}"
        );
        assert!(line.contains("FAULT: emergency stop"), "{line}");
        let ended = happening_line(&v, &Happening::Ended(s));
        assert_eq!(
            ended.as_deref(),
            Some(
                "fesd/lab: session ended (EMERGENCY STOPPED) at tick 9, t 0.09 s; FAULT: emergency stop"
            )
        );
    }

    #[test]
    fn a_new_session_line_carries_its_start_time() {
        let v = MonitorView::new("lab", 10.0);
        let info = SessionInfo {
            start_unix_ns: 1_700_000_000_123_000_000,
            rate_hz: 250,
            channels: 1,
        };
        let line = happening_line(&v, &Happening::NewSession(info)).unwrap_or_default();
        assert!(line.starts_with("fesd/lab: session started "), "{line}");
        assert!(
            line.ends_with("(session_start_unix_ns 1700000000123000000), 250 Hz, 1 channel"),
            "{line}"
        );
    }
}
