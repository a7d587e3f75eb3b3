//! Devices: the hardware interfaces of the loop (ros2_control's `read`/`write` shape).
//!
//! * [`Goniometer`] — drain every sample that has arrived, without blocking;
//! * [`Stimulator`] — take the newest approved command ([`ApprovedPw`], which only the safety
//!   supervisor can make), advance the device's state machine by at most one frame, poll acks;
//! * [`KneeSensor`] — the signal conditioning common to every adapter: calibration volts →
//!   degrees, rail and plausibility checks, 2nd-order Butterworth low-pass, velocity, staleness;
//! * [`sim`] — the simulated leg behind both traits.
//!
//! Invariants: the cyclic calls (`poll`, `set_target`) never block, sleep, wait for a reply or
//! allocate. Opening a device is separate and may block. Hardware drivers (ScienceMode 1/2/3,
//! serial-line, Firmata, Comedi) plug in behind the same traits.

pub mod codec;
mod conditioning;
mod fault;
mod open;
pub mod rehastim2;
pub mod serial_line;
pub mod serial_line_gonio;
pub mod sim;
pub mod transport;

pub use conditioning::{Butterworth2, Conditioned, KneeSensor, SampleVerdict, SensorFaultKind};
pub use fault::{GonioFault, StimFault};
pub use open::{AnyGoniometer, AnyStimulator, DeviceOpenError, DevicePlan, HardwarePlan, open};

use crate::safety::ApprovedPw;

/// Status of one goniometer sample, as the adapter delivered it. The signal conditioning never
/// changes it: its own judgement is [`RawSample::verdict`], so a recording holds both the input
/// of the step and what the step made of it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[repr(u8)]
pub enum SampleStatus {
    /// A valid sample.
    #[default]
    Ok = 0,
    /// At or beyond a voltage rail (sensor fault, never an angle).
    Rail = 1,
    /// An angle outside the plausible range, or a rate spike.
    Implausible = 2,
    /// A repeated sample (frozen device time).
    Stale = 3,
    /// Samples were lost before this one.
    Gap = 4,
    /// A line or message that could not be parsed.
    ParseError = 5,
}

impl SampleStatus {
    /// Every status with its recorded name, in code order: the one table of these names.
    pub const ALL: [(SampleStatus, &'static str); 6] = [
        (SampleStatus::Ok, "ok"),
        (SampleStatus::Rail, "rail"),
        (SampleStatus::Implausible, "implausible"),
        (SampleStatus::Stale, "stale"),
        (SampleStatus::Gap, "gap"),
        (SampleStatus::ParseError, "parse_error"),
    ];
}

/// One goniometer sample as the adapter delivered it (`/fesd/sensor/raw`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[repr(C)]
pub struct RawSample {
    /// Host monotonic time when read [ns since session start].
    pub t_host_ns: u64,
    /// Adapter value: ADC counts or millivolts, as the adapter reports it.
    pub raw: f64,
    /// Voltage at the DAQ input [V].
    pub volts: f64,
    /// Device sample counter (0 when the adapter has none).
    pub seq: u32,
    /// Device sampling time [µs] (0 when the adapter has none).
    pub t_dev_us: u32,
    /// Sample status, as set by the adapter.
    pub status: SampleStatus,
    /// What the signal conditioning made of the sample (set by [`KneeSensor::update`]; an
    /// adapter leaves it at its default).
    pub verdict: SampleVerdict,
}

/// Capacity of one tick's sample buffer. More than this in one tick is a backlog: the oldest
/// are dropped and counted.
pub const SAMPLES_PER_TICK: usize = 16;

/// The samples drained in one tick (fixed capacity, no allocation).
#[derive(Debug, Clone, Copy)]
pub struct SampleBuf {
    samples: [RawSample; SAMPLES_PER_TICK],
    len: usize,
    dropped: u32,
}

impl Default for SampleBuf {
    fn default() -> Self {
        Self {
            samples: [RawSample::default(); SAMPLES_PER_TICK],
            len: 0,
            dropped: 0,
        }
    }
}

impl SampleBuf {
    /// Empty the buffer (keeps nothing).
    pub fn clear(&mut self) {
        self.len = 0;
        self.dropped = 0;
    }

    /// Append a sample; when full, the oldest sample is dropped and counted.
    pub fn push(&mut self, s: RawSample) {
        if self.len == SAMPLES_PER_TICK {
            self.samples.copy_within(1.., 0);
            self.samples[SAMPLES_PER_TICK - 1] = s;
            self.dropped += 1;
        } else {
            self.samples[self.len] = s;
            self.len += 1;
        }
    }

    /// The samples, oldest first.
    #[must_use]
    pub fn as_slice(&self) -> &[RawSample] {
        &self.samples[..self.len]
    }

    /// Mutable access for the conditioning, which sets the verdicts.
    pub fn as_mut_slice(&mut self) -> &mut [RawSample] {
        &mut self.samples[..self.len]
    }

    /// Samples dropped because the buffer was full.
    #[must_use]
    pub fn dropped(&self) -> u32 {
        self.dropped
    }

    /// Number of samples.
    #[must_use]
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when no sample arrived.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

pub use crate::model::SimTruth;

/// A goniometer adapter (ros2_control's `read`). Opening is separate and may block; every
/// method here is called from the rt thread and must not block, sleep or allocate.
pub trait Goniometer: Send {
    /// Drain every sample that arrived up to `now_ns` into `out` without blocking; returns the
    /// number of samples added. An error is a fault of the adapter (latched by the caller);
    /// bad samples are not errors, they are delivered with their [`SampleStatus`].
    fn poll(&mut self, now_ns: u64, out: &mut SampleBuf) -> Result<usize, GonioFault>;
    /// The adapter's sample rate [Hz]: configured, or measured at open (the conditioning's
    /// filters are designed for it).
    fn sample_rate_hz(&self) -> f64;
    /// Ground truth, for the simulated leg only.
    fn sim_truth(&self) -> Option<SimTruth> {
        None
    }
    /// Adapter name (`goniometer.kind`).
    fn name(&self) -> &'static str;
}

/// Direction of a logged stimulator frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[repr(u8)]
pub enum FrameDir {
    /// Host → device.
    #[default]
    Tx = 0,
    /// Device → host.
    Rx = 1,
}

/// Largest logged frame [bytes]; longer frames are truncated in the log (and flagged).
pub const FRAME_MAX_BYTES: usize = 64;
/// Frames one tick can log.
pub const FRAMES_PER_TICK: usize = 8;

/// One stimulator frame in either direction (`/fesd/stim/tx`, `/fesd/stim/rx`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame {
    /// Monotonic time [ns since session start].
    pub t_ns: u64,
    /// Direction.
    pub dir: FrameDir,
    /// Number of valid bytes.
    pub len: u8,
    /// True when the frame was longer than [`FRAME_MAX_BYTES`].
    pub truncated: bool,
    /// Bytes.
    pub bytes: [u8; FRAME_MAX_BYTES],
}

impl Default for Frame {
    fn default() -> Self {
        Self {
            t_ns: 0,
            dir: FrameDir::Tx,
            len: 0,
            truncated: false,
            bytes: [0; FRAME_MAX_BYTES],
        }
    }
}

/// The frames of one tick (fixed capacity).
#[derive(Debug, Clone, Copy, Default)]
pub struct FrameLog {
    frames: [Frame; FRAMES_PER_TICK],
    len: usize,
    dropped: u32,
}

impl FrameLog {
    /// Empty the log.
    pub fn clear(&mut self) {
        self.len = 0;
        self.dropped = 0;
    }

    /// Log `bytes` in direction `dir` at `t_ns`.
    pub fn push(&mut self, t_ns: u64, dir: FrameDir, bytes: &[u8]) {
        if self.len == FRAMES_PER_TICK {
            self.dropped += 1;
            return;
        }
        let n = bytes.len().min(FRAME_MAX_BYTES);
        let f = &mut self.frames[self.len];
        f.t_ns = t_ns;
        f.dir = dir;
        f.len = n as u8;
        f.truncated = bytes.len() > FRAME_MAX_BYTES;
        f.bytes[..n].copy_from_slice(&bytes[..n]);
        self.len += 1;
    }

    /// Append every frame of `other` (frames that do not fit are counted as dropped).
    pub fn append(&mut self, other: &FrameLog) {
        for f in other.as_slice() {
            if self.len == FRAMES_PER_TICK {
                self.dropped += 1;
            } else {
                self.frames[self.len] = *f;
                self.len += 1;
            }
        }
        self.dropped += other.dropped;
    }

    /// Logged frames, oldest first.
    #[must_use]
    pub fn as_slice(&self) -> &[Frame] {
        &self.frames[..self.len]
    }

    /// Frames that did not fit.
    #[must_use]
    pub fn dropped(&self) -> u32 {
        self.dropped
    }
}

/// What a stimulator reports after a healthy poll. A fault is the `Err` of
/// [`Stimulator::poll`] instead.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[must_use]
pub struct StimStatus {
    /// The device is answering: the previous command was acknowledged, or none is outstanding
    /// and none is overdue. A tick with an unhealthy stimulator counts towards the deadman.
    pub healthy: bool,
}

/// A stimulator driver (ros2_control's `write`). Opening (port, handshake, start-up checks) is
/// separate and may block; every method here is called from the rt thread and must not block,
/// sleep, wait for a reply or allocate.
pub trait Stimulator: Send {
    /// Make `pw` the newest set-point (latest value wins; nothing is queued). The command is
    /// consumed: a driver cannot keep an approval for later, only the values it carries.
    fn set_target(&mut self, pw: ApprovedPw);
    /// Read replies, advance the protocol by at most one frame, log every byte.
    ///
    /// `loop_healthy` says whether this tick may feed the device's watchdog (devices.md §5.2:
    /// fresh plausible sensor sample, supervisor not faulted, loop on time): keep-alives are
    /// sent only when it is true, so a sick loop lets the device stop on its own.
    fn poll(
        &mut self,
        now_ns: u64,
        loop_healthy: bool,
        frames: &mut FrameLog,
    ) -> Result<StimStatus, StimFault>;
    /// Send the device's Stop (zero output first); the last frame of every exit path.
    fn stop(&mut self, now_ns: u64, frames: &mut FrameLog) -> Result<(), StimFault>;
    /// A duplicate of the port and the device's Stop frame, for the main thread to write when
    /// the rt loop hangs (devices.md §5.5). `None` for devices without a port (the simulated
    /// leg). Called once, before the loop starts.
    fn last_resort_stop(&self) -> Option<LastResortStop> {
        None
    }
    /// Driver name (`stimulator.kind`).
    fn name(&self) -> &'static str;
}

/// Longest Stop frame any protocol needs [bytes] (an SM2 StopChannelListMode is 7, SM3
/// Ml_stop about 10 after stuffing).
pub const LAST_RESORT_FRAME_MAX: usize = 32;

/// The main thread's last resort: its own duplicate of the stimulator's port fd and the
/// device's Stop frame, written when the rt heartbeat stalls (devices.md §5.5). Every protocol
/// resynchronises on its start byte, so the frame is safe whatever the loop was writing.
#[derive(Debug)]
pub struct LastResortStop {
    fd: std::os::fd::OwnedFd,
    frame: [u8; LAST_RESORT_FRAME_MAX],
    len: usize,
}

impl LastResortStop {
    /// Keep `fd` (a duplicate of the port) and `frame`; `None` when the frame is too long.
    #[must_use]
    pub fn new(fd: std::os::fd::OwnedFd, frame: &[u8]) -> Option<Self> {
        if frame.len() > LAST_RESORT_FRAME_MAX {
            return None;
        }
        let mut buf = [0u8; LAST_RESORT_FRAME_MAX];
        buf[..frame.len()].copy_from_slice(frame);
        Some(Self {
            fd,
            frame: buf,
            len: frame.len(),
        })
    }

    /// The Stop frame.
    #[must_use]
    pub fn frame(&self) -> &[u8] {
        &self.frame[..self.len]
    }

    /// Write the Stop frame once; returns the bytes written.
    pub fn fire(&self) -> nix::Result<usize> {
        nix::unistd::write(&self.fd, self.frame())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_log_append_keeps_order_and_counts_overflow() {
        let mut a = FrameLog::default();
        a.push(1, FrameDir::Tx, &[1, 2]);
        let mut b = FrameLog::default();
        for i in 0..FRAMES_PER_TICK {
            b.push(2 + i as u64, FrameDir::Tx, &[9]);
        }
        a.append(&b);
        assert_eq!(a.as_slice().len(), FRAMES_PER_TICK);
        assert_eq!(a.as_slice()[0].bytes[..2], [1, 2]);
        assert_eq!(a.as_slice()[1].t_ns, 2);
        assert_eq!(a.dropped(), 1);
    }

    #[test]
    fn sample_buf_drops_the_oldest_when_full() {
        let mut s = SampleBuf::default();
        for i in 0..SAMPLES_PER_TICK + 2 {
            s.push(RawSample {
                seq: i as u32,
                ..RawSample::default()
            });
        }
        assert_eq!(s.len(), SAMPLES_PER_TICK);
        assert_eq!(s.as_slice()[0].seq, 2);
        assert_eq!(s.dropped(), 2);
    }
}
