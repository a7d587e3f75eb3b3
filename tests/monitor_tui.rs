//! The terminal view of `fesd monitor`, driven through a pseudo-terminal as an operator would
//! use it: it shows a live session, the space bar stops it (exit 3), `E` emergency-stops it
//! (exit 4), and quitting (`q`, or SIGTERM) leaves the terminal as it was (cooked mode, normal
//! screen, cursor shown) while the session is never stopped by quitting.
//!
//! The screen is read from the pty's output with escape sequences and blanks removed: ratatui
//! redraws only changed cells, so text appears contiguous only without the blanks.

#[path = "util/daemon.rs"]
mod daemon;

use std::io::{Read, Write};
use std::os::fd::{AsFd, OwnedFd};
use std::os::unix::process::CommandExt;
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use daemon::{Daemon, fesd_bin, fesd_stop};
use nix::pty::{Winsize, openpty};
use nix::sys::termios::{LocalFlags, tcgetattr};

const WAIT: Duration = Duration::from_secs(15);

/// `fesd monitor` on the slave side of a pty, as its controlling terminal.
struct PtyMonitor {
    child: Child,
    master: std::fs::File,
    // Kept open so the pty's settings can be read after the monitor has exited.
    slave: OwnedFd,
    output: Arc<Mutex<Vec<u8>>>,
    stop_reader: Arc<AtomicBool>,
    reader: Option<std::thread::JoinHandle<()>>,
}

impl PtyMonitor {
    fn start(instance: &str) -> PtyMonitor {
        let size = Winsize {
            ws_row: 40,
            ws_col: 140,
            ws_xpixel: 0,
            ws_ypixel: 0,
        };
        let pty = openpty(&size, None).expect("openpty");
        let stdio = || Stdio::from(pty.slave.try_clone().expect("dup slave"));
        let mut cmd = Command::new(fesd_bin());
        cmd.args(["monitor", "--service", instance])
            .env("TERM", "xterm-256color")
            .stdin(stdio())
            .stdout(stdio())
            .stderr(stdio());
        // SAFETY: between fork and exec only async-signal-safe calls (setsid, ioctl).
        unsafe {
            cmd.pre_exec(|| {
                if libc::setsid() < 0 || libc::ioctl(0, libc::TIOCSCTTY, 0) < 0 {
                    return Err(std::io::Error::last_os_error());
                }
                Ok(())
            });
        }
        let child = cmd.spawn().expect("fesd monitor starts");
        drop(cmd);
        let master = std::fs::File::from(pty.master);
        let output = Arc::new(Mutex::new(Vec::new()));
        let stop_reader = Arc::new(AtomicBool::new(false));
        let reader = {
            let mut m = master.try_clone().expect("dup master");
            let (out, stop) = (Arc::clone(&output), Arc::clone(&stop_reader));
            std::thread::spawn(move || {
                let mut buf = [0u8; 4096];
                while !stop.load(Ordering::Relaxed) {
                    let mut fds = [nix::poll::PollFd::new(
                        m.as_fd(),
                        nix::poll::PollFlags::POLLIN,
                    )];
                    match nix::poll::poll(&mut fds, 50u16) {
                        Ok(n) if n > 0 => match m.read(&mut buf) {
                            Ok(0) | Err(_) => break,
                            Ok(k) => out.lock().expect("output").extend_from_slice(&buf[..k]),
                        },
                        Ok(_) => {}
                        Err(_) => break,
                    }
                }
            })
        };
        PtyMonitor {
            child,
            master,
            slave: pty.slave,
            output,
            stop_reader,
            reader: Some(reader),
        }
    }

    fn raw_output(&self) -> Vec<u8> {
        self.output.lock().expect("output").clone()
    }

    /// Everything drawn so far, without escape sequences and blanks.
    fn screen_text(&self) -> String {
        strip(&self.raw_output())
    }

    fn wait_screen(&self, text: &str, timeout: Duration) {
        let want: String = text.chars().filter(|c| !c.is_whitespace()).collect();
        let deadline = Instant::now() + timeout;
        while !self.screen_text().contains(&want) {
            assert!(
                Instant::now() < deadline,
                "the monitor never showed {text:?}; it drew:\n{}",
                self.screen_text()
            );
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    fn press(&mut self, key: &[u8]) {
        self.master.write_all(key).expect("write key");
    }

    fn wait_exit(&mut self, timeout: Duration) -> Option<i32> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(st) = self.child.try_wait().expect("try_wait") {
                return st.code();
            }
            if Instant::now() >= deadline {
                let _ = self.child.kill();
                panic!("fesd monitor did not exit within {timeout:?}");
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// After the exit: the pty is back in cooked mode with echo, and the last thing drawn
    /// left the alternate screen and showed the cursor.
    fn assert_terminal_restored(&mut self) {
        // Let the reader take the last bytes.
        std::thread::sleep(Duration::from_millis(200));
        let t = tcgetattr(self.slave.as_fd()).expect("tcgetattr");
        assert!(
            t.local_flags
                .contains(LocalFlags::ICANON | LocalFlags::ECHO | LocalFlags::ISIG),
            "the terminal was left in raw mode: {:?}",
            t.local_flags
        );
        let out = self.raw_output();
        let last = |pat: &[u8]| out.windows(pat.len()).rposition(|w| w == pat);
        let entered = last(b"\x1b[?1049h").expect("the view entered the alternate screen");
        let left = last(b"\x1b[?1049l").expect("the view left the alternate screen");
        let shown = last(b"\x1b[?25h").expect("the cursor was shown again");
        assert!(
            left > entered && shown > entered,
            "restore came before the last enter"
        );
    }
}

impl Drop for PtyMonitor {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
        self.stop_reader.store(true, Ordering::Relaxed);
        if let Some(r) = self.reader.take() {
            let _ = r.join();
        }
    }
}

/// Drop CSI/OSC/other escape sequences and whitespace.
fn strip(bytes: &[u8]) -> String {
    let text = String::from_utf8_lossy(bytes);
    let mut out = String::new();
    let mut it = text.chars().peekable();
    while let Some(c) = it.next() {
        if c == '\u{1b}' {
            match it.next() {
                Some('[') => {
                    // Parameters, then one final byte in @..~.
                    for d in it.by_ref() {
                        if ('@'..='~').contains(&d) {
                            break;
                        }
                    }
                }
                Some(']') => {
                    for d in it.by_ref() {
                        if d == '\u{7}' {
                            break;
                        }
                    }
                }
                _ => {}
            }
        } else if !c.is_whitespace() {
            out.push(c);
        }
    }
    out
}

#[test]
fn the_space_bar_stops_the_session_and_q_leaves_the_terminal_as_it_was() {
    let d = Daemon::start("tui_stop", &["--duration", "30"]);
    let mut m = PtyMonitor::start(&d.instance);
    m.wait_screen("SUPERVISOR: RUNNING", WAIT);
    m.wait_screen("[space] STOP (ramp down)", WAIT);
    m.press(b" ");
    let exit = d.wait(WAIT);
    assert_eq!(exit.code, Some(3), "the space bar's STOP: {exit:?}");
    assert!(exit.stdout.contains("operator stop"), "{}", exit.stdout);
    m.wait_screen("STOP accepted after tick", WAIT);
    m.wait_screen("SESSION ENDED: STOPPED", WAIT);
    m.press(b"q");
    assert_eq!(m.wait_exit(WAIT), Some(0));
    m.assert_terminal_restored();
}

#[test]
fn e_emergency_stops_the_session_and_sigterm_quits_the_monitor_cleanly() {
    let d = Daemon::start("tui_estop", &["--duration", "30"]);
    let mut m = PtyMonitor::start(&d.instance);
    m.wait_screen("SUPERVISOR: RUNNING", WAIT);
    m.press(b"E");
    let exit = d.wait(WAIT);
    assert_eq!(exit.code, Some(4), "E's emergency stop: {exit:?}");
    m.wait_screen("EMERGENCY STOP accepted after tick", WAIT);
    m.wait_screen("SESSION ENDED: EMERGENCY STOPPED", WAIT);
    m.wait_screen("FAULT: emergency stop", WAIT);
    let _ = nix::sys::signal::kill(
        nix::unistd::Pid::from_raw(m.child.id() as i32),
        nix::sys::signal::Signal::SIGTERM,
    );
    assert_eq!(m.wait_exit(WAIT), Some(0));
    m.assert_terminal_restored();
}

#[test]
fn quitting_the_monitor_never_stops_the_session() {
    let d = Daemon::start("tui_quit", &["--duration", "30"]);
    let mut m = PtyMonitor::start(&d.instance);
    m.wait_screen("SUPERVISOR: RUNNING", WAIT);
    m.press(b"q");
    assert_eq!(m.wait_exit(WAIT), Some(0));
    m.assert_terminal_restored();
    // The session still runs and takes a STOP.
    let (code, out, err) = fesd_stop(&["--service", &d.instance]);
    assert_eq!(code, Some(0), "{out}{err}");
    assert_eq!(d.wait(WAIT).code, Some(3));
}
