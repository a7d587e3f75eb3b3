//! Every catchable terminating signal ends a stimulating `fesd run` through the stop path:
//! output zero, the device's Stop last (`stop_sent` in `fesd.summary`), the documented exit
//! code, and a complete recording. SIGPIPE and SIGXFSZ are ignored; a dead stdout/stderr
//! changes nothing about the session. Each daemon uses its own `telemetry.instance`.

#[path = "util/daemon.rs"]
mod daemon;

use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use daemon::{STIMULATING, StateWatcher, demo_config, fesd_bin, unique_instance};
use fesd::replay::Recording;
use nix::sys::signal::Signal;

const START: Duration = Duration::from_secs(10);
const END: Duration = Duration::from_secs(30);

/// What the test does with the daemon's stdout and stderr.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Output {
    /// Into files, read at the end.
    Files,
    /// Pipes whose reading ends are closed at once (a dropped SSH connection): every write
    /// fails with EPIPE.
    BrokenPipes,
    /// File descriptors 1 and 2 closed in the child before exec.
    Closed,
}

struct Session {
    child: Child,
    instance: String,
    dir: Option<tempfile::TempDir>,
    record: PathBuf,
}

struct Ended {
    code: Option<i32>,
    stderr: String,
    record: PathBuf,
    _dir: tempfile::TempDir,
}

impl Session {
    fn start(test: &str, output: Output) -> (Session, StateWatcher) {
        let instance = unique_instance(test);
        let dir = tempfile::tempdir().expect("tmp");
        let record = dir.path().join("session.mcap");
        let mut cmd = Command::new(fesd_bin());
        cmd.args(["run", "--config"])
            .arg(demo_config())
            .args(["--set", &format!("telemetry.instance={instance}")])
            .args(STIMULATING)
            .arg("--record")
            .arg(&record)
            .current_dir(dir.path())
            .stdin(Stdio::null());
        match output {
            Output::Files => {
                cmd.stdout(std::fs::File::create(dir.path().join("stdout")).expect("file"))
                    .stderr(std::fs::File::create(dir.path().join("stderr")).expect("file"));
            }
            Output::BrokenPipes => {
                cmd.stdout(Stdio::piped()).stderr(Stdio::piped());
            }
            Output::Closed => {
                // SAFETY: close(2) is async-signal-safe; nothing else runs between fork and exec.
                unsafe {
                    cmd.pre_exec(|| {
                        libc::close(1);
                        libc::close(2);
                        Ok(())
                    });
                }
            }
        }
        let mut child = cmd.spawn().expect("fesd starts");
        // Dropping the reading ends closes them: the daemon's writes now fail.
        drop(child.stdout.take());
        drop(child.stderr.take());
        let mut w = StateWatcher::connect(&instance, START);
        w.wait_until(START, "full stimulation", |s| s.pw_us[0] >= 150.0 - 1e-3);
        (
            Session {
                child,
                instance,
                dir: Some(dir),
                record,
            },
            w,
        )
    }

    fn signal(&self, sig: Signal) {
        let pid = nix::unistd::Pid::from_raw(self.child.id() as i32);
        nix::sys::signal::kill(pid, sig).expect("signal sent");
    }

    fn wait(mut self) -> Ended {
        let deadline = Instant::now() + END;
        let status = loop {
            if let Some(st) = self.child.try_wait().expect("try_wait") {
                break st;
            }
            if Instant::now() >= deadline {
                let _ = self.child.kill();
                let _ = self.child.wait();
                panic!("fesd ({}) did not exit within {END:?}", self.instance);
            }
            std::thread::sleep(Duration::from_millis(20));
        };
        Ended {
            code: status.code(),
            stderr: self
                .dir
                .as_ref()
                .and_then(|d| std::fs::read_to_string(d.path().join("stderr")).ok())
                .unwrap_or_default(),
            record: self.record.clone(),
            _dir: self.dir.take().expect("directory"),
        }
    }
}

impl Drop for Session {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// The recording is complete, its last state has zero output and the summary says the
/// device took its Stop.
fn assert_stopped_cleanly(record: &Path) {
    let rec = Recording::open(record).expect("recording opens");
    assert!(rec.is_complete(), "recording not closed: {:?}", rec.end());
    let states = rec.collect_states().expect("states decode");
    let last = states.last().expect("states recorded");
    assert_eq!(last.pw_us, [0.0; 4], "output not zero at the end");
    assert!(
        states.iter().any(|s| s.pw_us[0] >= 150.0 - 1e-3),
        "the stimulation is in the recording"
    );
    let summary = rec.summary().expect("fesd.summary written");
    assert_eq!(
        summary.get("stop_sent").map(String::as_str),
        Some("true"),
        "the device's Stop was not sent last: {summary:?}"
    );
}

fn ends_with(sig: Signal, code: i32, test: &str) {
    let (s, mut w) = Session::start(test, Output::Files);
    s.signal(sig);
    w.wait_final(END);
    let end = s.wait();
    assert_eq!(end.code, Some(code), "{sig}: {}", end.stderr);
    assert!(end.stderr.contains(sig.as_str()), "{sig}: {}", end.stderr);
    assert_stopped_cleanly(&end.record);
}

#[test]
fn sigquit_is_an_emergency_stop() {
    ends_with(Signal::SIGQUIT, 4, "quit");
}

#[test]
fn sigabrt_is_an_emergency_stop() {
    ends_with(Signal::SIGABRT, 4, "abrt");
}

#[test]
fn sigusr1_is_a_normal_stop() {
    ends_with(Signal::SIGUSR1, 3, "usr1");
}

#[test]
fn sigusr2_is_a_normal_stop() {
    ends_with(Signal::SIGUSR2, 3, "usr2");
}

#[test]
fn sigalrm_is_a_normal_stop() {
    ends_with(Signal::SIGALRM, 3, "alrm");
}

#[test]
fn sighup_is_a_normal_stop() {
    ends_with(Signal::SIGHUP, 3, "hup");
}

/// SIGPIPE and SIGXFSZ change nothing: the session stimulates on, and a SIGTERM afterwards is
/// the ordinary normal stop.
#[test]
fn sigpipe_and_sigxfsz_are_ignored() {
    let (s, mut w) = Session::start("pipe_xfsz", Output::Files);
    s.signal(Signal::SIGPIPE);
    s.signal(Signal::SIGXFSZ);
    let after = w.samples.last().expect("samples").tick;
    w.wait_until(START, "50 more ticks", |x| x.tick >= after + 50);
    assert!(
        w.samples.iter().all(|x| x.final_sample == 0),
        "the session ended on an ignored signal"
    );
    assert!(w.samples.last().is_some_and(|x| x.pw_us[0] >= 150.0 - 1e-3));
    s.signal(Signal::SIGTERM);
    w.wait_final(END);
    let end = s.wait();
    assert_eq!(end.code, Some(3), "{}", end.stderr);
    assert_stopped_cleanly(&end.record);
}

#[test]
fn broken_stdout_and_stderr_pipes_then_sigterm_still_stop_with_exit_3() {
    let (s, mut w) = Session::start("broken_pipes", Output::BrokenPipes);
    s.signal(Signal::SIGTERM);
    w.wait_final(END);
    let end = s.wait();
    assert_eq!(end.code, Some(3));
    assert_stopped_cleanly(&end.record);
}

#[test]
fn closed_stdout_and_stderr_then_sigterm_still_stop_with_exit_3() {
    let (s, mut w) = Session::start("closed_fds", Output::Closed);
    s.signal(Signal::SIGTERM);
    w.wait_final(END);
    let end = s.wait();
    assert_eq!(end.code, Some(3));
    assert_stopped_cleanly(&end.record);
}

/// A SIGINT that arrives once the stop has completed (the final sample is out) is not
/// announced as an emergency stop, and the session still ends as the normal stop it was.
#[test]
fn a_second_sigint_after_the_stop_completed_is_no_emergency() {
    let (s, mut w) = Session::start("late_sigint", Output::Files);
    s.signal(Signal::SIGINT);
    w.wait_final(END);
    s.signal(Signal::SIGINT);
    let end = s.wait();
    assert_eq!(end.code, Some(3), "{}", end.stderr);
    assert!(
        !end.stderr.contains("emergency stop (output zero"),
        "{}",
        end.stderr
    );
    assert_stopped_cleanly(&end.record);
}

/// The units' `WatchdogSignal=` is one fesd handles as an emergency stop (tested above).
#[test]
fn the_units_send_a_handled_signal_when_the_watchdog_expires() {
    for name in ["fesd.service", "fesd@.service"] {
        let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("systemd")
            .join(name);
        let text = std::fs::read_to_string(&path).expect("unit file");
        let sig = text
            .lines()
            .find_map(|l| l.trim().strip_prefix("WatchdogSignal="))
            .unwrap_or_else(|| panic!("{name}: no WatchdogSignal="));
        assert!(
            ["SIGQUIT", "SIGABRT"].contains(&sig),
            "{name}: WatchdogSignal={sig} is not an emergency stop in fesd"
        );
    }
}
