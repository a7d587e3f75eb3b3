//! `serial-line`: the goniometer adapter over a serial port (devices.md §4.2) — the pure
//! [`SerialLineAdapter`] fed from a non-blocking [`SerialPort`].
//!
//! Opening (may block, bounded by [`OPEN_WAIT_MS`]): open the port 8N1, skip the Arduino's
//! reset noise until the first valid line, and measure the sample period over the first second
//! when `goniometer.sample_rate_hz` is not configured (the pipeline's filters need it). Each
//! poll reads what is there and delivers every sample; a sensor restart is judged as during
//! stimulation (a fault), since the adapter cannot know that a session is idle.

use std::os::fd::OwnedFd;
use std::path::Path;
use std::time::{Duration, Instant};

use super::serial_line::{LineSettings, RESET_SKIP_NS, SerialLineAdapter};
use super::transport::{SerialPort, TransportError, gonio_line};
use super::{GonioFault, Goniometer, SampleBuf};

/// Longest an open waits: the reset skip plus the one-second period measurement, with margin
/// for the first samples [ms].
pub const OPEN_WAIT_MS: u64 = RESET_SKIP_NS / 1_000_000 + 1_500;

/// Why the goniometer could not be opened.
#[derive(Debug, thiserror::Error)]
pub enum SerialLineOpenError {
    /// The port could not be opened or configured.
    #[error("goniometer port: {0}")]
    Port(#[from] TransportError),
    /// No valid line arrived.
    #[error(
        "no valid line from the serial-line goniometer within {OPEN_WAIT_MS} ms (expected e.g. `seq:1 t_us:1000 adc0:512`)"
    )]
    NoData,
    /// The sample rate could not be measured.
    #[error(
        "the serial-line goniometer's sample rate could not be measured; set goniometer.sample_rate_hz"
    )]
    NoRate,
}

/// The serial-line goniometer.
pub struct SerialLineGoniometer {
    port: SerialPort,
    adapter: SerialLineAdapter,
    rx: [u8; 512],
    rate_hz: f64,
    last_poll_ns: Option<u64>,
}

impl SerialLineGoniometer {
    /// Open `path` at `baud` and wait for data (and the measured rate).
    pub fn open(path: &Path, baud: u32, s: LineSettings) -> Result<Self, SerialLineOpenError> {
        Self::start(SerialPort::open(path, gonio_line(baud))?, s)
    }

    /// Take an open tty (a pseudo-terminal in tests).
    pub fn open_fd(fd: OwnedFd, baud: u32, s: LineSettings) -> Result<Self, SerialLineOpenError> {
        Self::start(SerialPort::from_fd(fd, gonio_line(baud))?, s)
    }

    fn start(port: SerialPort, s: LineSettings) -> Result<Self, SerialLineOpenError> {
        let mut g = Self {
            port,
            adapter: SerialLineAdapter::new(s, 0),
            rx: [0; 512],
            rate_hz: 0.0,
            last_poll_ns: None,
        };
        let t0 = Instant::now();
        let mut scratch = SampleBuf::default();
        while t0.elapsed() < Duration::from_millis(OPEN_WAIT_MS) {
            if g.adapter.synced() && g.adapter.period_us().is_some() {
                break;
            }
            g.port.wait_readable(10);
            let n = g.port.read_available(&mut g.rx)?;
            scratch.clear();
            // Restarts while opening are resynchronised, not faults: nothing stimulates yet.
            let now_ns = t0.elapsed().as_nanos() as u64;
            let _ = g.adapter.feed(&g.rx[..n], now_ns, false, &mut scratch);
        }
        if !g.adapter.synced() {
            return Err(SerialLineOpenError::NoData);
        }
        let period_us = g.adapter.period_us().ok_or(SerialLineOpenError::NoRate)?;
        g.rate_hz = 1e6 / period_us;
        Ok(g)
    }

    /// What the adapter counted.
    #[must_use]
    pub fn counters(&self) -> super::serial_line::LineCounters {
        self.adapter.counters
    }
}

impl Goniometer for SerialLineGoniometer {
    fn poll(&mut self, now_ns: u64, out: &mut SampleBuf) -> Result<usize, GonioFault> {
        let before = out.len();
        loop {
            let n = self
                .port
                .read_available(&mut self.rx)
                .map_err(|_| GonioFault::PortGone)?;
            if n == 0 {
                break;
            }
            self.adapter.feed(&self.rx[..n], now_ns, true, out)?;
        }
        let got = out.len() - before;
        let dt = self.last_poll_ns.map_or(0, |t| now_ns.saturating_sub(t));
        self.last_poll_ns = Some(now_ns);
        // A backlog is recorded by the adapter's counter; the samples are all kept.
        self.adapter.note_poll(got, dt);
        Ok(got)
    }

    fn sample_rate_hz(&self) -> f64 {
        self.rate_hz
    }

    fn name(&self) -> &'static str {
        "serial-line"
    }
}
