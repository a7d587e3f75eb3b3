//! One poll of the monitor, shared by the terminal view and the text mode: drain the state
//! subscriber into the view, refuse a publisher of another layout, let go of a subscription that
//! went quiet (so a restarted daemon is picked up), and collect the answers to operator
//! commands. What happened is reported as [`Happening`]s for the text mode's event lines.
//!
//! Must not: draw, print, or sleep; the caller sets the pace.

use std::time::Instant;

use super::MonitorError;
use super::command::Commands;
use super::source::StateSource;
use super::view::{CommandKind, Ingest, Link, MonitorView, SessionInfo, SourceStatus};
use crate::telemetry::StateSample;
use crate::telemetry::live::STATE_LAYOUT_VERSION;

/// Something worth a line of its own in the text mode.
#[derive(Debug, Clone, PartialEq)]
pub enum Happening {
    /// The first sample of a session arrived (the first one, or a restarted daemon's).
    NewSession(SessionInfo),
    /// The session's final sample arrived.
    Ended(StateSample),
    /// Samples stopped without a final sample.
    WentStale,
    /// The publisher was refused; why.
    Refused(String),
    /// A command was answered (the note is in the view).
    Answered(CommandKind),
}

/// The state source, the view and the command deliverer of one instance.
#[derive(Debug)]
pub struct Watcher {
    source: StateSource,
    view: MonitorView,
    commands: Commands,
    stale: bool,
}

impl Watcher {
    /// Watch `instance` with a plot window of `window_s` seconds.
    pub fn new(instance: &str, window_s: f64) -> Result<Self, MonitorError> {
        Ok(Self {
            source: StateSource::new(instance)?,
            view: MonitorView::new(instance, window_s),
            commands: Commands::new(instance),
            stale: false,
        })
    }

    /// The view.
    #[must_use]
    pub fn view(&self) -> &MonitorView {
        &self.view
    }

    /// Send an operator command (answered later, see [`Happening::Answered`]). False when the
    /// same command still waits for its answer.
    pub fn command(&mut self, kind: CommandKind, now: Instant) -> bool {
        let sent = self.commands.send(kind);
        if sent {
            self.view.command_sent(kind, now);
        }
        sent
    }

    /// True while an operator command waits for its answer.
    #[must_use]
    pub fn commands_in_flight(&self) -> bool {
        self.commands.in_flight()
    }

    /// One poll at `now`; what happened is appended to `out`.
    pub fn step(&mut self, now: Instant, out: &mut Vec<Happening>) {
        let mut wrong_layout = None;
        let view = &mut self.view;
        self.source.poll(now, |s| match view.ingest(s, now) {
            Ingest::NewSession => {
                if let Some(info) = view.session() {
                    out.push(Happening::NewSession(*info));
                }
                if s.final_sample != 0 {
                    out.push(Happening::Ended(*s));
                }
            }
            Ingest::Next if s.final_sample != 0 => out.push(Happening::Ended(*s)),
            Ingest::WrongLayout(v) => wrong_layout = Some(v),
            Ingest::Next | Ingest::Duplicate => {}
        });
        if let Some(v) = wrong_layout {
            self.source.refuse(
                format!(
                    "the session publishes state layout version {v}, this monitor reads {STATE_LAYOUT_VERSION}; use the fesd monitor of the running fesd version"
                ),
                now,
            );
        }
        if let Some(at) = self.source.opened_at()
            && self.view.release_due(at, now)
        {
            self.source.release(now);
        }
        let status = self.source.status().clone();
        if let SourceStatus::Incompatible(why) = &status
            && self.view.source() != &status
        {
            out.push(Happening::Refused(why.clone()));
        }
        self.view.set_source(status);
        let stale = matches!(self.view.link(now), Link::Stale { .. });
        if stale && !self.stale {
            out.push(Happening::WentStale);
        }
        self.stale = stale;
        while let Some((kind, result, at)) = self.commands.poll() {
            self.view.command_answered(kind, result, at);
            out.push(Happening::Answered(kind));
        }
    }
}
