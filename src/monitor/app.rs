//! The terminal view's loop (`fesd monitor`): poll the session at the UI rate, draw, read keys.
//!
//! Keys: space sends STOP (ramp down, then stop), `E`/`e` EMERGENCY STOP (zero output at
//! once), `q`/`Q`/Esc/Ctrl-C quit the monitor only — the session goes on. Commands are
//! delivered on worker threads ([`super::command`]), so the view keeps moving while they wait.
//!
//! The terminal is restored on every way out: normal return, error, SIGINT/SIGTERM/SIGHUP
//! (turned into a quit flag), and panic (a hook restores it before the panic message is
//! printed; the guard's drop does it again while unwinding, which is harmless).
//!
//! Must not: busy-spin (it sleeps in the terminal's input poll until the next frame) or block
//! on the daemon.

use std::io::{Stdout, stdout};
use std::sync::Arc;
use std::sync::Once;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use crossterm::cursor::{Hide, Show};
use crossterm::event::{self, Event, KeyCode, KeyEvent, KeyEventKind, KeyModifiers};
use crossterm::execute;
use crossterm::terminal::{
    EnterAlternateScreen, LeaveAlternateScreen, disable_raw_mode, enable_raw_mode,
};
use ratatui::Terminal;
use ratatui::backend::CrosstermBackend;
use signal_hook::SigId;
use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};

use super::MonitorError;
use super::command::COMMAND_TIMEOUT;
use super::tui::render;
use super::view::CommandKind;
use super::watch::Watcher;

/// Time between frames: 30 Hz, smooth for a swing of about 1 Hz and cheap on two cores.
pub const FRAME: Duration = Duration::from_millis(33);

/// What a key asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Action {
    /// Send STOP.
    Stop,
    /// Send EMERGENCY STOP.
    EmergencyStop,
    /// Quit the monitor (never the session).
    Quit,
}

/// The action of a key event; `None` for keys without one (and for key releases).
#[must_use]
pub fn key_action(k: &KeyEvent) -> Option<Action> {
    if k.kind == KeyEventKind::Release {
        return None;
    }
    match k.code {
        KeyCode::Char('c') if k.modifiers.contains(KeyModifiers::CONTROL) => Some(Action::Quit),
        KeyCode::Char(' ') => Some(Action::Stop),
        KeyCode::Char('e' | 'E') => Some(Action::EmergencyStop),
        KeyCode::Char('q' | 'Q') | KeyCode::Esc => Some(Action::Quit),
        _ => None,
    }
}

fn restore_terminal() {
    // Raw mode first: it has the larger effect on a shell left behind.
    let _ = disable_raw_mode();
    let _ = execute!(stdout(), LeaveAlternateScreen, Show);
}

/// Raw mode and the alternate screen while it lives.
struct TerminalGuard;

impl TerminalGuard {
    fn enter() -> Result<(Self, Terminal<CrosstermBackend<Stdout>>), MonitorError> {
        static HOOK: Once = Once::new();
        HOOK.call_once(|| {
            let previous = std::panic::take_hook();
            std::panic::set_hook(Box::new(move |info| {
                restore_terminal();
                previous(info);
            }));
        });
        let term_err = |e: std::io::Error| MonitorError::Terminal(e.to_string());
        enable_raw_mode().map_err(term_err)?;
        let guard = TerminalGuard;
        execute!(stdout(), EnterAlternateScreen, Hide).map_err(term_err)?;
        let terminal = Terminal::new(CrosstermBackend::new(stdout())).map_err(term_err)?;
        Ok((guard, terminal))
    }
}

impl Drop for TerminalGuard {
    fn drop(&mut self) {
        restore_terminal();
    }
}

/// SIGINT, SIGTERM and SIGHUP set a quit flag while this lives.
pub struct QuitOnSignals {
    flag: Arc<AtomicBool>,
    ids: Vec<SigId>,
}

impl QuitOnSignals {
    /// Install the handlers.
    pub fn install() -> Result<Self, MonitorError> {
        let flag = Arc::new(AtomicBool::new(false));
        let mut ids = Vec::new();
        for sig in [SIGINT, SIGTERM, SIGHUP] {
            let id = signal_hook::flag::register(sig, Arc::clone(&flag))
                .map_err(|e| MonitorError::Signals(e.to_string()))?;
            ids.push(id);
        }
        Ok(Self { flag, ids })
    }

    /// The flag (true once a signal came).
    #[must_use]
    pub fn flag(&self) -> &AtomicBool {
        &self.flag
    }
}

impl Drop for QuitOnSignals {
    fn drop(&mut self) {
        for id in self.ids.drain(..) {
            signal_hook::low_level::unregister(id);
        }
    }
}

/// Run the terminal view of `instance` until the operator quits (or a signal comes).
pub fn run_tui(instance: &str, window_s: f64) -> Result<(), MonitorError> {
    let signals = QuitOnSignals::install()?;
    let mut watcher = Watcher::new(instance, window_s)?;
    let (_guard, mut terminal) = TerminalGuard::enter()?;
    let term_err = |e: std::io::Error| MonitorError::Terminal(e.to_string());
    let mut happenings = Vec::new();
    'frames: loop {
        let now = Instant::now();
        watcher.step(now, &mut happenings);
        happenings.clear();
        terminal
            .draw(|f| render(f, watcher.view(), now))
            .map_err(term_err)?;
        let next_frame = now + FRAME;
        loop {
            if signals.flag().load(Ordering::Relaxed) {
                break 'frames;
            }
            let left = next_frame.saturating_duration_since(Instant::now());
            if left.is_zero() || !event::poll(left).map_err(term_err)? {
                break;
            }
            match event::read().map_err(term_err)? {
                Event::Key(k) => match key_action(&k) {
                    Some(Action::Quit) => break 'frames,
                    Some(Action::Stop) => {
                        watcher.command(CommandKind::Stop, Instant::now());
                        break;
                    }
                    Some(Action::EmergencyStop) => {
                        watcher.command(CommandKind::EmergencyStop, Instant::now());
                        break;
                    }
                    None => {}
                },
                Event::Resize(..) => break,
                _ => {}
            }
        }
    }
    // IMPORTANT: a STOP or EMERGENCY STOP pressed just before quitting must still reach the
    // session: its worker thread would die with the process. Wait (bounded) for the answer,
    // and show it.
    let deadline = Instant::now() + COMMAND_TIMEOUT + FRAME;
    while watcher.commands_in_flight() && Instant::now() < deadline {
        let now = Instant::now();
        watcher.step(now, &mut happenings);
        happenings.clear();
        terminal
            .draw(|f| render(f, watcher.view(), now))
            .map_err(term_err)?;
        std::thread::sleep(FRAME);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn key(code: KeyCode, modifiers: KeyModifiers) -> KeyEvent {
        KeyEvent::new(code, modifiers)
    }

    #[test]
    fn space_stops_e_emergency_stops_q_quits() {
        let none = KeyModifiers::NONE;
        assert_eq!(
            key_action(&key(KeyCode::Char(' '), none)),
            Some(Action::Stop)
        );
        assert_eq!(
            key_action(&key(KeyCode::Char('E'), KeyModifiers::SHIFT)),
            Some(Action::EmergencyStop)
        );
        assert_eq!(
            key_action(&key(KeyCode::Char('e'), none)),
            Some(Action::EmergencyStop)
        );
        assert_eq!(
            key_action(&key(KeyCode::Char('q'), none)),
            Some(Action::Quit)
        );
        assert_eq!(key_action(&key(KeyCode::Esc, none)), Some(Action::Quit));
        assert_eq!(
            key_action(&key(KeyCode::Char('c'), KeyModifiers::CONTROL)),
            Some(Action::Quit)
        );
        assert_eq!(key_action(&key(KeyCode::Char('c'), none)), None);
        assert_eq!(key_action(&key(KeyCode::Enter, none)), None);
    }

    #[test]
    fn a_key_release_does_nothing() {
        let mut k = key(KeyCode::Char(' '), KeyModifiers::NONE);
        k.kind = KeyEventKind::Release;
        assert_eq!(key_action(&k), None);
    }
}
