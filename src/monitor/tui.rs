//! Drawing the monitor: one frame of the terminal view from a [`MonitorView`], with ratatui.
//!
//! Layout, top to bottom: the supervisor state and latched faults in words (red when faulted or
//! emergency-stopped: the first thing the operator must see), the link and session line; the
//! scrolling knee-angle plot with the reference/target line and the applied pulse width below
//! it, beside the current figures; the last cycles and the loop's timing; the keys and the
//! answers to the operator's commands.
//!
//! Pure drawing: no input, no iceoryx2, no clock (`now` is passed in), so it is tested against
//! ratatui's in-memory backend. Angles are knee flexion in degrees (0 = full extension,
//! positive = flexion, drawn upwards).

use std::time::Instant;

use ratatui::Frame;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Modifier, Style};
use ratatui::symbols::Marker;
use ratatui::text::{Line, Span};
use ratatui::widgets::{Axis, Block, Chart, Dataset, GraphType, Paragraph, Wrap};

use super::view::{
    CommandResult, Link, MonitorView, controller_phase_name, fault_names, local_time,
    supervisor_state_alarming, supervisor_state_name,
};
use crate::config::MAX_CHANNELS;
use crate::safety::SupervisorState;

/// The key help shown at the bottom (and what [`super::app::key_action`] implements).
pub const KEY_HELP: &str =
    "[space] STOP (ramp down)   [E] EMERGENCY STOP   [q] quit monitor (the session continues)";

/// Colour per channel slot of the pulse-width plot.
const CHANNEL_COLOURS: [Color; MAX_CHANNELS] =
    [Color::Magenta, Color::Green, Color::Blue, Color::Yellow];

fn num(v: f64, decimals: usize) -> String {
    if v.is_finite() {
        format!("{v:.decimals$}")
    } else {
        "—".to_string()
    }
}

/// Draw one frame.
pub fn render(frame: &mut Frame, view: &MonitorView, now: Instant) {
    let [head, middle, lower, keys] = Layout::vertical([
        Constraint::Length(4),
        Constraint::Min(8),
        Constraint::Length(7),
        Constraint::Length(4),
    ])
    .areas(frame.area());
    render_head(frame, head, view, now);
    let [plot, figures] =
        Layout::horizontal([Constraint::Min(30), Constraint::Length(36)]).areas(middle);
    render_plot(frame, plot, view, now);
    render_figures(frame, figures, view);
    let [cycles, timing] =
        Layout::horizontal([Constraint::Percentage(50), Constraint::Percentage(50)]).areas(lower);
    render_cycles(frame, cycles, view);
    render_timing(frame, timing, view);
    render_keys(frame, keys, view);
}

fn render_head(frame: &mut Frame, area: Rect, view: &MonitorView, now: Instant) {
    let link = view.link(now);
    let latest = view.latest();
    let alarm = Style::new().fg(Color::White).bg(Color::Red).bold();
    let (banner, banner_style) = match (&link, latest) {
        (Link::Incompatible(_), _) => ("PUBLISHER REFUSED".to_string(), alarm),
        (Link::Waiting, _) | (_, None) => (
            "NO SESSION".to_string(),
            Style::new().fg(Color::Black).bg(Color::Yellow).bold(),
        ),
        (_, Some(s)) => {
            let state = supervisor_state_name(s.supervisor_state).to_uppercase();
            let style = if supervisor_state_alarming(s.supervisor_state) {
                alarm
            } else if s.supervisor_state == SupervisorState::Running as u8 {
                Style::new().fg(Color::Black).bg(Color::Green).bold()
            } else {
                Style::new().fg(Color::Black).bg(Color::Yellow).bold()
            };
            let prefix = match link {
                Link::Ended { .. } => "SESSION ENDED: ",
                Link::Stale { .. } => "STALE, LAST SEEN: ",
                _ => "SUPERVISOR: ",
            };
            (format!("{prefix}{state}"), style)
        }
    };
    let mut first = vec![
        Span::styled(format!(" {banner} "), banner_style),
        Span::raw("  "),
    ];
    match latest.map(|s| fault_names(s.fault_flags)) {
        Some(names) if !names.is_empty() => first.push(Span::styled(
            format!("FAULT: {}", names.join("; ")),
            Style::new().fg(Color::Red).bold(),
        )),
        Some(_) => first.push(Span::styled("no fault", Style::new().fg(Color::Green))),
        None => {}
    }
    let link_style = match link {
        Link::Live => Style::new().fg(Color::Green),
        Link::Incompatible(_) => Style::new().fg(Color::Red).bold(),
        _ => Style::new().fg(Color::Yellow).bold(),
    };
    let mut second = vec![Span::styled(view.link_text(now), link_style)];
    if let (Some(info), Some(s)) = (view.session(), latest) {
        second.push(Span::raw(format!(
            "   session {}   t {:.1} s   tick {}   {} Hz   {} ch",
            local_time(info.start_unix_ns),
            s.t_ns as f64 * 1e-9,
            s.tick,
            info.rate_hz,
            info.channels
        )));
    }
    let block = Block::bordered().title(format!(" fesd monitor: {} ", view.service()));
    frame.render_widget(
        Paragraph::new(vec![Line::from(first), Line::from(second)])
            .block(block)
            .wrap(Wrap { trim: true }),
        area,
    );
}

fn render_plot(frame: &mut Frame, area: Rect, view: &MonitorView, now: Instant) {
    let h = view.history();
    let live = matches!(view.link(now), Link::Live);
    let dim = |c: Color| {
        if live {
            Style::new().fg(c)
        } else {
            Style::new().fg(Color::DarkGray)
        }
    };
    let (t0, t1) = h.t_bounds();
    let (a0, a1) = h.angle_bounds_deg();
    let angle: Vec<(f64, f64)> = h
        .points()
        .filter(|p| p.angle_deg.is_finite())
        .map(|p| (p.t_s, p.angle_deg))
        .collect();
    let reference: Vec<(f64, f64)> = h
        .points()
        .filter(|p| p.reference_deg.is_finite())
        .map(|p| (p.t_s, p.reference_deg))
        .collect();
    let channels = usize::from(view.session().map_or(1, |s| s.channels)).clamp(1, MAX_CHANNELS);
    let pw: Vec<Vec<(f64, f64)>> = (0..channels)
        .map(|c| h.points().map(|p| (p.t_s, f64::from(p.pw_us[c]))).collect())
        .collect();
    let [top, bottom] =
        Layout::vertical([Constraint::Percentage(70), Constraint::Percentage(30)]).areas(area);

    let mut sets = vec![
        Dataset::default()
            .name("knee angle")
            .marker(Marker::Braille)
            .graph_type(GraphType::Line)
            .style(dim(Color::Cyan))
            .data(&angle),
    ];
    if !reference.is_empty() {
        sets.push(
            Dataset::default()
                .name("reference / target")
                .marker(Marker::Braille)
                .graph_type(GraphType::Line)
                .style(dim(Color::Yellow))
                .data(&reference),
        );
    }
    let x_labels = [format!("{t0:.0} s"), format!("{t1:.0} s")];
    let title = if h.is_empty() {
        format!(" knee angle [deg]: {} ", view.link_text(now))
    } else {
        format!(
            " knee angle [deg] (0 = extended), last {:.0} s ",
            h.window_s()
        )
    };
    frame.render_widget(
        Chart::new(sets)
            .block(Block::bordered().title(title))
            .x_axis(Axis::default().bounds([t0, t1]).labels(x_labels.clone()))
            .y_axis(Axis::default().bounds([a0, a1]).labels([
                format!("{a0:.0}"),
                format!("{:.0}", (a0 + a1) / 2.0),
                format!("{a1:.0}"),
            ])),
        top,
    );

    let pw_top = f64::from(h.pw_max_us()).max(1.0);
    let pw_sets = pw
        .iter()
        .enumerate()
        .map(|(c, d)| {
            Dataset::default()
                .name(format!("slot {}", c + 1))
                .marker(Marker::Braille)
                .graph_type(GraphType::Line)
                .style(dim(CHANNEL_COLOURS[c]))
                .data(d)
        })
        .collect();
    frame.render_widget(
        Chart::new(pw_sets)
            .block(Block::bordered().title(" applied pulse width [us] "))
            .x_axis(Axis::default().bounds([t0, t1]))
            .y_axis(
                Axis::default()
                    .bounds([0.0, pw_top])
                    .labels(["0".to_string(), format!("{pw_top:.0}")]),
            ),
        bottom,
    );
}

fn figure(name: &str, value: String) -> Line<'static> {
    Line::from(vec![
        Span::styled(format!("{name:<11}"), Style::new().fg(Color::Gray)),
        Span::raw(value),
    ])
}

fn render_figures(frame: &mut Frame, area: Rect, view: &MonitorView) {
    let mut lines = Vec::new();
    if let Some(s) = view.latest() {
        lines.push(figure("angle", format!("{} deg", num(s.knee_angle_deg, 1))));
        lines.push(figure(
            "velocity",
            format!("{} deg/s", num(s.knee_velocity_dps, 0)),
        ));
        lines.push(figure(
            "reference",
            format!("{} deg", num(s.reference_deg, 1)),
        ));
        lines.push(figure(
            "phase",
            controller_phase_name(s.controller_phase).to_string(),
        ));
        lines.push(figure(
            "sensor age",
            format!("{} ms", num(f64::from(s.sensor_age_ms), 0)),
        ));
        lines.push(Line::from(""));
        lines.push(Line::from(Span::styled(
            "pulse width: applied / requested",
            Style::new().fg(Color::Gray),
        )));
        let slots = usize::from(s.channels).min(MAX_CHANNELS);
        for (c, colour) in CHANNEL_COLOURS.iter().enumerate().take(slots) {
            lines.push(Line::from(vec![
                Span::styled(format!("slot {} ", c + 1), Style::new().fg(*colour)),
                Span::raw(format!(
                    "{:>4} / {:>4} us  {} mA",
                    num(f64::from(s.pw_us[c]), 0),
                    num(f64::from(s.pw_cmd_us[c]), 0),
                    num(f64::from(s.current_ma[c]), 0)
                )),
            ]));
        }
        lines.push(figure(
            "frequency",
            format!("{} Hz", num(f64::from(s.frequency_hz), 0)),
        ));
        if s.active_moment_nm.is_finite() {
            lines.push(figure(
                "sim moment",
                format!("{} N·m", num(s.active_moment_nm, 1)),
            ));
        }
    }
    frame.render_widget(
        Paragraph::new(lines).block(Block::bordered().title(" now ")),
        area,
    );
}

fn render_cycles(frame: &mut Frame, area: Rect, view: &MonitorView) {
    let mut lines = Vec::new();
    match view.cycles().last() {
        Some(c) => {
            lines.push(Line::from(format!(
                "last #{}: flexion {} deg, extension {} deg",
                c.cycle,
                num(c.max_flexion_deg, 1),
                num(c.max_extension_deg, 1)
            )));
            lines.push(Line::from(format!(
                "error {} deg, stimulation {} s",
                num(c.error_deg, 1),
                num(c.burst_s, 2)
            )));
            lines.push(Line::from(Span::styled(
                "error history [deg], newest last:",
                Style::new().fg(Color::Gray),
            )));
            let width = usize::from(area.width.saturating_sub(2));
            let mut spans: Vec<Span> = Vec::new();
            let mut used = 0;
            for c in view.cycles().rev() {
                let text = format!("#{} {}  ", c.cycle, num(c.error_deg, 1));
                if used + text.len() > width {
                    break;
                }
                used += text.len();
                spans.insert(0, Span::raw(text));
            }
            lines.push(Line::from(spans));
        }
        None => lines.push(Line::from("no completed cycle yet")),
    }
    frame.render_widget(
        Paragraph::new(lines).block(Block::bordered().title(" cycles ")),
        area,
    );
}

fn counter(name: &str, v: u64) -> Span<'static> {
    let style = if v > 0 {
        Style::new().fg(Color::Yellow).bold()
    } else {
        Style::new()
    };
    Span::styled(format!("{name} {v}  "), style)
}

fn render_timing(frame: &mut Frame, area: Rect, view: &MonitorView) {
    let mut lines = Vec::new();
    if let Some(s) = view.latest() {
        lines.push(Line::from(format!(
            "wake-up latency  now {} us  p99 {} us  max {} us",
            num(f64::from(s.wake_latency_us), 0),
            num(f64::from(s.latency_p99_us), 0),
            num(f64::from(s.latency_max_us), 0)
        )));
        lines.push(Line::from(format!(
            "tick work {} us",
            num(f64::from(s.exec_us), 0)
        )));
        lines.push(Line::from(vec![
            counter("overruns", u64::from(s.overruns)),
            counter("missed deadlines", u64::from(s.missed_deadlines)),
        ]));
        lines.push(Line::from(vec![
            Span::raw("dropped: "),
            counter("recorder", u64::from(s.dropped_records)),
            counter("live", u64::from(s.live_drops)),
            counter("monitor", view.missed()),
        ]));
    }
    frame.render_widget(
        Paragraph::new(lines).block(Block::bordered().title(" loop ")),
        area,
    );
}

fn render_keys(frame: &mut Frame, area: Rect, view: &MonitorView) {
    let mut lines = vec![Line::from(Span::styled(
        KEY_HELP,
        Style::new().add_modifier(Modifier::BOLD),
    ))];
    let notes: Vec<Span> = view
        .command_notes()
        .into_iter()
        .map(|n| {
            let style = match &n.result {
                CommandResult::Pending => Style::new().fg(Color::Yellow),
                _ if n.accepted() => Style::new().fg(Color::Green).bold(),
                _ => Style::new().fg(Color::Red).bold(),
            };
            Span::styled(format!("{}   ", n.text()), style)
        })
        .collect();
    lines.push(Line::from(notes));
    frame.render_widget(
        Paragraph::new(lines)
            .block(Block::bordered())
            .wrap(Wrap { trim: true }),
        area,
    );
}

/// The text of one frame of `view` on a `width` × `height` terminal, rows joined by newlines
/// (for tests and for a snapshot in a bug report).
#[must_use]
pub fn render_to_text(view: &MonitorView, now: Instant, width: u16, height: u16) -> String {
    use ratatui::Terminal;
    use ratatui::backend::TestBackend;
    // The in-memory backend cannot fail.
    let Ok(mut term) = Terminal::new(TestBackend::new(width, height));
    let Ok(_) = term.draw(|f| render(f, view, now));
    let buf = term.backend().buffer();
    let mut out = String::new();
    for y in 0..buf.area.height {
        for x in 0..buf.area.width {
            out.push_str(buf[(x, y)].symbol());
        }
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::monitor::view::{CommandKind, SourceStatus};
    use crate::safety::FaultFlags;
    use crate::telemetry::StateSample;
    use crate::telemetry::live::{CommandReply, REPLY_ACCEPTED};

    fn demo_sample(tick: u64) -> StateSample {
        StateSample {
            tick,
            t_ns: tick * 10_000_000,
            session_start_unix_ns: 1_700_000_000_000_000_000,
            knee_angle_deg: 60.0 + 20.0 * (tick as f64 * 0.05).sin(),
            reference_deg: 65.0,
            rate_hz: 100,
            channels: 1,
            pw_us: [150.0, 0.0, 0.0, 0.0],
            pw_cmd_us: [150.0, 0.0, 0.0, 0.0],
            ..StateSample::default()
        }
    }

    #[test]
    fn a_waiting_monitor_says_what_it_waits_for() {
        let mut v = MonitorView::new("lab", 10.0);
        v.set_source(SourceStatus::NotOpen("no fesd session publishes it".into()));
        let text = render_to_text(&v, Instant::now(), 120, 40);
        assert!(text.contains("NO SESSION"), "{text}");
        assert!(
            text.contains("waiting for fesd/lab/state (no fesd session publishes it)"),
            "{text}"
        );
        assert!(text.contains("[E] EMERGENCY STOP"), "{text}");
    }

    #[test]
    fn a_live_session_shows_state_angle_pulse_width_and_timing() {
        let mut v = MonitorView::new("lab", 10.0);
        let t = Instant::now();
        for tick in 0..300 {
            v.ingest(&demo_sample(tick), t);
        }
        let text = render_to_text(&v, t, 120, 40);
        for want in [
            "SUPERVISOR: RUNNING",
            "no fault",
            "tick 299",
            "100 Hz",
            "reference / target",
            "slot 1  150 /  150 us",
            "wake-up latency",
            "overruns 0",
        ] {
            assert!(text.contains(want), "missing {want:?} in\n{text}");
        }
        // Braille dots of the plot are drawn.
        assert!(text.chars().any(|c| ('\u{2801}'..='\u{28ff}').contains(&c)));
    }

    #[test]
    fn a_fault_is_shown_in_words_with_the_state() {
        let mut v = MonitorView::new("lab", 10.0);
        let mut s = demo_sample(5);
        s.supervisor_state = SupervisorState::Faulted as u8;
        s.fault_flags = FaultFlags::SENSOR_STALE;
        s.final_sample = 1;
        let t = Instant::now();
        v.ingest(&s, t);
        let text = render_to_text(&v, t, 140, 40);
        assert!(text.contains("SESSION ENDED: FAULTED"), "{text}");
        assert!(text.contains("FAULT: sensor stale"), "{text}");
    }

    #[test]
    fn command_answers_are_shown() {
        let mut v = MonitorView::new("lab", 10.0);
        let t = Instant::now();
        v.ingest(&demo_sample(1), t);
        v.command_sent(CommandKind::EmergencyStop, t);
        v.command_answered(
            CommandKind::EmergencyStop,
            CommandResult::Replied(CommandReply {
                code: 2,
                status: REPLY_ACCEPTED,
                tick: 77,
            }),
            t,
        );
        let text = render_to_text(&v, t, 120, 40);
        assert!(
            text.contains("EMERGENCY STOP accepted after tick 77"),
            "{text}"
        );
    }

    #[test]
    fn a_small_terminal_still_draws() {
        let mut v = MonitorView::new("lab", 10.0);
        v.ingest(&demo_sample(1), Instant::now());
        let text = render_to_text(&v, Instant::now(), 20, 6);
        assert_eq!(text.lines().count(), 6);
    }
}
