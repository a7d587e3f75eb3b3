//! Helpers for tests that run a live `fesd run` daemon: start it on a unique
//! `telemetry.instance` (tests run in parallel), watch its state samples over iceoryx2, send
//! signals, and wait for its exit with a watchdog (never an unbounded wait).

#![allow(dead_code)]

use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use fesd::telemetry::StateSample;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;

/// `fesd run` arguments of a stimulating session for the stop-path tests: constant 150 µs,
/// ramped at 1000 µs/s (15 ticks at 100 Hz), 10 s at most. The loop-stall limit is raised so
/// that a loaded test machine cannot end the session with a stall fault first (that reaction
/// is tested in rt_loop.rs).
pub const STIMULATING: &[&str] = &[
    "--duration",
    "10",
    "--set",
    "rt.stall_fault_ms=500",
    "--set",
    "controller.kind=constant",
    "--set",
    "controller.pw_us=150",
    "--set",
    "safety.pw_slew_us_per_s=1000",
    "--set",
    "safety.max_burst_s=10",
];

/// The fesd binary under test.
pub fn fesd_bin() -> &'static str {
    env!("CARGO_BIN_EXE_fesd")
}

/// The demo configuration, as an absolute path (daemons run in a temporary directory).
pub fn demo_config() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("config/subject.toml")
}

/// An instance name no other test (or test run) uses.
pub fn unique_instance(test: &str) -> String {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.subsec_nanos());
    let mut name = format!("t{}-{nanos}-{test}", std::process::id());
    name.truncate(48);
    name.replace(
        |c: char| !(c.is_ascii_alphanumeric() || c == '-' || c == '_'),
        "_",
    )
}

/// A running daemon; killed on drop if still running.
pub struct Daemon {
    pub instance: String,
    child: Option<Child>,
    dir: tempfile::TempDir,
}

/// How a daemon ended.
#[derive(Debug)]
pub struct Exit {
    pub code: Option<i32>,
    pub stdout: String,
    pub stderr: String,
}

impl Daemon {
    /// Start `fesd run --config demo --set telemetry.instance=<unique> <extra...>`.
    pub fn start(test: &str, extra: &[&str]) -> Daemon {
        Self::start_with(test, extra, None)
    }

    /// Like [`Daemon::start`], with the command wrapped (e.g. `setpriv ...`).
    pub fn start_with(test: &str, extra: &[&str], wrapper: Option<&[&str]>) -> Daemon {
        Self::start_full(test, extra, wrapper, &[])
    }

    /// Like [`Daemon::start`], with extra environment variables.
    pub fn start_env(test: &str, extra: &[&str], env: &[(&str, &str)]) -> Daemon {
        Self::start_full(test, extra, None, env)
    }

    fn start_full(
        test: &str,
        extra: &[&str],
        wrapper: Option<&[&str]>,
        env: &[(&str, &str)],
    ) -> Daemon {
        let instance = unique_instance(test);
        let dir = tempfile::tempdir().expect("temporary directory");
        let mut args: Vec<String> = Vec::new();
        if let Some(w) = wrapper {
            args.extend(w.iter().map(|s| (*s).to_string()));
        }
        args.push(fesd_bin().to_string());
        args.extend(
            [
                "run",
                "--config",
                demo_config().to_str().expect("utf-8 path"),
                "--set",
                &format!("telemetry.instance={instance}"),
            ]
            .iter()
            .map(|s| (*s).to_string()),
        );
        args.extend(extra.iter().map(|s| (*s).to_string()));
        let child = Command::new(&args[0])
            .args(&args[1..])
            .envs(env.iter().copied())
            .current_dir(dir.path())
            .stdin(Stdio::null())
            .stdout(std::fs::File::create(dir.path().join("stdout")).expect("stdout file"))
            .stderr(std::fs::File::create(dir.path().join("stderr")).expect("stderr file"))
            .spawn()
            .expect("fesd starts");
        Daemon {
            instance,
            child: Some(child),
            dir,
        }
    }

    /// Process id.
    pub fn pid(&self) -> i32 {
        self.child.as_ref().map_or(0, |c| c.id() as i32)
    }

    /// Send a signal.
    pub fn signal(&self, sig: nix::sys::signal::Signal) {
        let _ = nix::sys::signal::kill(nix::unistd::Pid::from_raw(self.pid()), sig);
    }

    /// The directory the daemon runs in.
    pub fn dir(&self) -> &std::path::Path {
        self.dir.path()
    }

    /// Wait up to `timeout` for the exit; a daemon still running then is killed and the test
    /// fails.
    pub fn wait(mut self, timeout: Duration) -> Exit {
        let mut child = self.child.take().expect("child");
        let deadline = Instant::now() + timeout;
        let status = loop {
            if let Some(st) = child.try_wait().expect("try_wait") {
                break st;
            }
            if Instant::now() >= deadline {
                let _ = child.kill();
                let _ = child.wait();
                let stderr =
                    std::fs::read_to_string(self.dir.path().join("stderr")).unwrap_or_default();
                panic!("fesd did not exit within {timeout:?}; stderr:\n{stderr}");
            }
            std::thread::sleep(Duration::from_millis(20));
        };
        Exit {
            code: status.code(),
            stdout: std::fs::read_to_string(self.dir.path().join("stdout")).unwrap_or_default(),
            stderr: std::fs::read_to_string(self.dir.path().join("stderr")).unwrap_or_default(),
        }
    }
}

impl Drop for Daemon {
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// A subscriber to `fesd/<instance>/state` in the test process.
pub struct StateWatcher {
    pub samples: Vec<StateSample>,
    sub: Subscriber<ipc::Service, StateSample, ()>,
    _node: Node<ipc::Service>,
}

impl StateWatcher {
    /// Open the state service of `instance`, waiting up to `timeout` for the daemon to create
    /// it.
    pub fn connect(instance: &str, timeout: Duration) -> StateWatcher {
        set_log_level(LogLevel::Fatal);
        let node = NodeBuilder::new()
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .expect("iceoryx2 node");
        let name = ServiceName::new(&format!("fesd/{instance}/state")).expect("service name");
        let deadline = Instant::now() + timeout;
        let svc = loop {
            match node
                .service_builder(&name)
                .publish_subscribe::<StateSample>()
                .open()
            {
                Ok(s) => break s,
                Err(e) => {
                    assert!(
                        Instant::now() < deadline,
                        "no state service for {instance}: {e:?}"
                    );
                    std::thread::sleep(Duration::from_millis(20));
                }
            }
        };
        let sub = svc
            .subscriber_builder()
            .buffer_size(fesd::telemetry::live::STATE_MAX_SUBSCRIBER_BUFFER)
            .create()
            .expect("subscriber");
        StateWatcher {
            samples: Vec::new(),
            sub,
            _node: node,
        }
    }

    /// Take every sample that has arrived.
    pub fn poll(&mut self) {
        while let Ok(Some(s)) = self.sub.receive() {
            self.samples.push(*s.payload());
        }
    }

    /// Poll until `pred` holds for the newest sample, at most `timeout`.
    pub fn wait_until(
        &mut self,
        timeout: Duration,
        what: &str,
        pred: impl Fn(&StateSample) -> bool,
    ) {
        let deadline = Instant::now() + timeout;
        loop {
            self.poll();
            if self.samples.last().is_some_and(&pred) {
                return;
            }
            assert!(Instant::now() < deadline, "timed out waiting for {what}");
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    /// Poll until the final sample arrived (or `timeout`).
    pub fn wait_final(&mut self, timeout: Duration) {
        self.wait_until(timeout, "the final sample", |s| s.final_sample == 1);
    }
}

/// Run `fesd stop` with `args` and return (exit code, stdout, stderr).
pub fn fesd_stop(args: &[&str]) -> (Option<i32>, String, String) {
    let out = Command::new(fesd_bin())
        .arg("stop")
        .args(args)
        .output()
        .expect("fesd stop runs");
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Parse `--summary-json` output.
pub fn read_summary(path: &std::path::Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).expect("summary json written");
    serde_json::from_str(&text).expect("summary json parses")
}
