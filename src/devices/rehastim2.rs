//! `rehastim2`: the Hasomed RehaStim2 over ScienceMode2 (devices.md §2), a state machine over
//! a non-blocking [`SerialPort`].
//!
//! Opening (may block, bounded): wait for the device's Init (up to [`INIT_WAIT_MS`]), answer
//! InitAck echoing its packet number, require GetStimulationMode = start mode (one Stop and
//! retry), InitChannelListMode, StartChannelListMode with zero output.
//!
//! Each tick ([`Stimulator::poll`]): read what is there, match replies by reply command and
//! packet number, then write at most one frame: GetStimulationMode after a timeout, else the
//! newest set-point (at most one StartChannelListMode per main interval and only after the
//! previous ack), else a keep-alive (GetStimulationMode, answered, unlike Watchdog) from a
//! healthy tick after [`KEEPALIVE_AFTER_MS`] without other packets. Timeouts, Busy and transfer errors count; [`MISSES_FOR_FAULT`] in a row
//! latch a fault, as does any other error result, a StimulationError, UnknownCommand or an
//! Init (the device reset). A latched fault is returned on every later poll; [`Stimulator::stop`]
//! writes StopChannelListMode whatever is outstanding.
//!
//! Invariants: nothing here blocks, sleeps or allocates after opening; every byte in and out
//! is logged into the tick's [`FrameLog`].

use std::os::fd::OwnedFd;
use std::path::Path;
use std::time::{Duration, Instant};

use super::codec::sm2::{
    self, ChannelPulse, ClmInit, ClmUpdate, Message, Packet, PacketCounter, Sm2,
};
use super::codec::{DecodeError, Scanner};
use super::transport::{SM2_LINE, SerialPort, TransportError};
use super::{FrameDir, FrameLog, LastResortStop, StimFault, StimStatus, Stimulator};
use crate::config::MAX_CHANNELS;
use crate::safety::ApprovedPw;

/// Reply timeout: MaxResponseTime of the protocol (devices.md §2.3) [ms].
pub const REPLY_TIMEOUT_MS: u64 = 100;
/// A Watchdog is sent after this long without other packets (devices.md §2.3, §5.2) [ms].
pub const KEEPALIVE_AFTER_MS: u64 = 500;
/// The device's own watchdog (devices.md §2.3) [ms]; keep-alives stay well inside it.
pub const DEVICE_WATCHDOG_MS: u64 = 1200;
/// How long opening waits for the device's Init (devices.md §2.3) [ms].
pub const INIT_WAIT_MS: u64 = 3000;
/// Timeouts, Busy or transfer errors in a row that latch a fault (devices.md §2.6).
pub const MISSES_FOR_FAULT: u32 = 3;
/// Rejected frames in a row that latch a garbage fault (devices.md §5.4, a bench default).
pub const GARBAGE_FOR_FAULT: u32 = 10;
/// Pulse widths below this are sent as PW 0 and current 0: the firmware raises them to
/// 20 µs (devices.md §2.5) [µs].
pub const PW_MIN_US: u16 = 20;
/// InterPulseInterval code used by fesd: the firmware minimum, 8 ms (devices.md §2.4).
pub const INTER_PULSE_CODE: u8 = 13;
/// Lowest MainInterval code the firmware accepts (8 ms, devices.md §2.4).
pub const MAIN_INTERVAL_CODE_MIN: u16 = 14;

const NS_PER_MS: u64 = 1_000_000;

/// The keep-alive. The protocol's Watchdog (cmd 4) has no reply, so a device that went
/// silent while the output is constant would never be noticed; GetStimulationMode is just as
/// valid a packet for the device watchdog, is answered within the reply timeout, and its mode
/// (2 = channel list running) proves the device has not stopped on its own.
const KEEP_ALIVE: Message = Message::GetStimulationMode;

/// What the driver needs from the configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct Rehastim2Plan {
    /// 1-based device channel of each record slot (`stimulator.channels`), 0 = unused slot.
    pub channels: [u8; MAX_CHANNELS],
    /// `stimulator.frequency_hz`.
    pub frequency_hz: f64,
}

impl Rehastim2Plan {
    /// The MainInterval code for the configured frequency (t1 = code·0.5 + 1 ms).
    #[must_use]
    pub fn main_interval_code(&self) -> u16 {
        let t1_ms = 1000.0 / self.frequency_hz;
        let code = ((t1_ms - 1.0) / 0.5).round();
        (code.clamp(0.0, f64::from(sm2::MAIN_INTERVAL_CODE_MAX)) as u16).max(MAIN_INTERVAL_CODE_MIN)
    }

    /// t1 of [`Self::main_interval_code`] [ns].
    #[must_use]
    pub fn main_interval_ns(&self) -> u64 {
        (u64::from(self.main_interval_code()) * NS_PER_MS) / 2 + NS_PER_MS
    }

    fn active_mask(&self) -> u8 {
        self.channels
            .iter()
            .filter(|&&c| (1..=8).contains(&c))
            .fold(0, |m, &c| m | 1 << (c - 1))
    }
}

/// Why the RehaStim2 could not be opened.
#[derive(Debug, thiserror::Error)]
pub enum Rehastim2OpenError {
    /// The port could not be opened or configured.
    #[error("stimulator port: {0}")]
    Port(#[from] TransportError),
    /// No Init arrived.
    #[error(
        "no Init from the RehaStim2 within {INIT_WAIT_MS} ms: is it switched on and connected?"
    )]
    NoInit,
    /// A command of the handshake got no reply.
    #[error("the RehaStim2 did not answer {0} during the handshake")]
    NoReply(&'static str),
    /// A command of the handshake was refused.
    #[error("the RehaStim2 refused {what} (result {result})")]
    Refused {
        /// The command.
        what: &'static str,
        /// Its result byte.
        result: i8,
    },
    /// The device is stimulating and would not stop.
    #[error("the RehaStim2 is not in start mode (mode {0}) and did not leave it after Stop")]
    NotIdle(u8),
    /// No configured channel maps to a device channel.
    #[error("stimulator.channels names no RehaStim2 channel (1..8)")]
    NoChannels,
}

#[derive(Debug, Clone, Copy)]
struct Outstanding {
    pkt: u8,
    reply_cmd: u8,
    sent_ns: u64,
}

/// Counters the driver keeps (for the event log and tests).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Rehastim2Counters {
    /// Frames written.
    pub tx_frames: u64,
    /// Replies matched.
    pub replies: u64,
    /// Replies that matched nothing outstanding (late or duplicate): ignored.
    pub late_replies: u64,
    /// Frames rejected by the parser.
    pub rejected: u64,
    /// Reply timeouts.
    pub timeouts: u64,
    /// Keep-alives sent (from healthy ticks only).
    pub keep_alives: u64,
    /// Updates sent.
    pub updates: u64,
}

/// The RehaStim2 driver.
pub struct Rehastim2 {
    port: SerialPort,
    scanner: Scanner<Sm2>,
    pkt: PacketCounter,
    plan: Rehastim2Plan,
    mask: u8,
    /// Record slot of each active channel, ascending by channel.
    slot_of: [usize; 8],
    n_active: u8,
    target: ClmUpdate,
    dirty: bool,
    outstanding: Option<Outstanding>,
    last_tx_ns: u64,
    last_update_ns: Option<u64>,
    query_mode: bool,
    misses: u32,
    garbage_run: u32,
    fault: Option<StimFault>,
    tx: [u8; sm2::FRAME_MAX],
    rx: [u8; 256],
    /// What the driver counted.
    pub counters: Rehastim2Counters,
}

impl Rehastim2 {
    /// Open the port at `path` and do the handshake.
    pub fn open(path: &Path, plan: Rehastim2Plan) -> Result<Self, Rehastim2OpenError> {
        Self::handshake(SerialPort::open(path, SM2_LINE)?, plan)
    }

    /// Take an open tty (a pseudo-terminal in tests) and do the handshake.
    pub fn open_fd(fd: OwnedFd, plan: Rehastim2Plan) -> Result<Self, Rehastim2OpenError> {
        Self::handshake(SerialPort::from_fd(fd, SM2_LINE)?, plan)
    }

    fn new(port: SerialPort, plan: Rehastim2Plan) -> Result<Self, Rehastim2OpenError> {
        let mask = plan.active_mask();
        if mask == 0 {
            return Err(Rehastim2OpenError::NoChannels);
        }
        let mut slot_of = [0usize; 8];
        let mut n = 0;
        for ch in 1..=8u8 {
            if mask & 1 << (ch - 1) != 0 {
                slot_of[n] = plan.channels.iter().position(|&c| c == ch).unwrap_or(0);
                n += 1;
            }
        }
        Ok(Self {
            port,
            scanner: Scanner::default(),
            pkt: PacketCounter::default(),
            plan,
            mask,
            slot_of,
            n_active: n as u8,
            target: ClmUpdate {
                n: n as u8,
                ..ClmUpdate::default()
            },
            dirty: false,
            outstanding: None,
            last_tx_ns: 0,
            last_update_ns: None,
            query_mode: false,
            misses: 0,
            garbage_run: 0,
            fault: None,
            tx: [0; sm2::FRAME_MAX],
            rx: [0; 256],
            counters: Rehastim2Counters::default(),
        })
    }

    fn handshake(port: SerialPort, plan: Rehastim2Plan) -> Result<Self, Rehastim2OpenError> {
        use Rehastim2OpenError as E;
        let mut d = Self::new(port, plan)?;
        let init = d
            .wait_for(INIT_WAIT_MS, |p| matches!(p.msg, Message::Init { .. }))
            .ok_or(E::NoInit)?;
        d.write_blocking(init.pkt, Message::InitAck { result: 0 })?;
        let mut mode = d.transact("GetStimulationMode", Message::GetStimulationMode)?;
        if !matches!(mode, Message::GetStimulationModeAck { mode: 0, .. }) {
            d.transact("StopChannelListMode", Message::StopClm)?;
            mode = d.transact("GetStimulationMode", Message::GetStimulationMode)?;
        }
        match mode {
            Message::GetStimulationModeAck { result: 0, mode: 0 } => {}
            Message::GetStimulationModeAck { mode, .. } => return Err(E::NotIdle(mode)),
            _ => return Err(E::NoReply("GetStimulationMode")),
        }
        let init_clm = Message::InitClm(ClmInit {
            low_freq_factor: 0,
            active: d.mask,
            active_low_freq: 0,
            inter_pulse_code: INTER_PULSE_CODE,
            main_interval_code: d.plan.main_interval_code(),
            execution: 0,
        });
        expect_ok(
            "InitChannelListMode",
            d.transact("InitChannelListMode", init_clm)?,
        )?;
        let zero = Message::StartClm(d.target);
        expect_ok(
            "StartChannelListMode",
            d.transact("StartChannelListMode", zero)?,
        )?;
        Ok(d)
    }

    /// Opening only: wait up to `ms` for a frame that `want` accepts.
    fn wait_for(&mut self, ms: u64, want: impl Fn(&Packet) -> bool) -> Option<Packet> {
        let deadline = Instant::now() + Duration::from_millis(ms);
        while Instant::now() < deadline {
            self.port.wait_readable(10);
            let n = self.port.read_available(&mut self.rx).ok()?;
            self.scanner.push(&self.rx[..n]);
            while let Some(r) = self.scanner.next_frame() {
                if let Ok(p) = r
                    && want(&p)
                {
                    return Some(p);
                }
            }
        }
        None
    }

    fn write_blocking(&mut self, pkt: u8, msg: Message) -> Result<(), Rehastim2OpenError> {
        let n = Packet { pkt, msg }
            .encode_into(&mut self.tx)
            .map_err(|_| Rehastim2OpenError::NoReply("an encodable command"))?;
        self.port.write_frame(&self.tx[..n])?;
        Ok(())
    }

    /// Opening only: send `msg` and wait for its reply.
    fn transact(
        &mut self,
        what: &'static str,
        msg: Message,
    ) -> Result<Message, Rehastim2OpenError> {
        let pkt = self.pkt.take();
        self.write_blocking(pkt, msg)?;
        let reply_cmd = msg.cmd() + 1;
        self.wait_for(REPLY_TIMEOUT_MS * 3, |p| {
            p.pkt == pkt && p.msg.cmd() == reply_cmd
        })
        .map(|p| p.msg)
        .ok_or(Rehastim2OpenError::NoReply(what))
    }

    fn latch(&mut self, f: StimFault) {
        self.fault.get_or_insert(f);
    }

    fn miss(&mut self, f: StimFault) {
        self.misses += 1;
        if self.misses >= MISSES_FOR_FAULT {
            self.latch(f);
        }
    }

    fn read(&mut self, now_ns: u64, frames: &mut FrameLog) {
        loop {
            let n = match self.port.read_available(self.scanner.spare()) {
                Ok(0) => break,
                Ok(n) => n,
                Err(_) => return self.latch(StimFault::PortGone),
            };
            let start = self.scanner.pending().len();
            self.scanner.commit(n);
            for chunk in self.scanner.pending()[start..].chunks(super::FRAME_MAX_BYTES) {
                frames.push(now_ns, FrameDir::Rx, chunk);
            }
            self.drain(now_ns);
        }
    }

    fn drain(&mut self, now_ns: u64) {
        while let Some(r) = self.scanner.next_frame() {
            match r {
                Ok(p) => {
                    self.garbage_run = 0;
                    self.on_packet(p, now_ns);
                }
                Err(DecodeError::Incomplete) => break,
                Err(_) => {
                    self.counters.rejected += 1;
                    self.garbage_run += 1;
                    if self.garbage_run >= GARBAGE_FOR_FAULT {
                        self.latch(StimFault::Garbage);
                    }
                }
            }
        }
    }

    fn on_packet(&mut self, p: Packet, _now_ns: u64) {
        match p.msg {
            Message::Init { .. } => return self.latch(StimFault::DeviceReset),
            Message::StimulationError { code } => {
                return self.latch(match code {
                    sm2::stim_error::EMERGENCY_SWITCH => StimFault::EmergencySwitch,
                    sm2::stim_error::ELECTRODE => StimFault::ElectrodeError,
                    _ => StimFault::StimulationError,
                });
            }
            Message::UnknownCommand { .. } => return self.latch(StimFault::UnexpectedReply),
            Message::ActualValues => return,
            _ => {}
        }
        let Some(o) = self.outstanding else {
            self.counters.late_replies += 1;
            return;
        };
        if p.pkt != o.pkt || p.msg.cmd() != o.reply_cmd {
            self.counters.late_replies += 1;
            return;
        }
        self.outstanding = None;
        self.counters.replies += 1;
        let result = match p.msg {
            Message::GetStimulationModeAck { result, mode } => {
                if result == 0 && mode != 2 {
                    // The channel list is no longer running: the device stopped on its own.
                    return self.latch(StimFault::DeviceReset);
                }
                self.query_mode = false;
                result
            }
            Message::InitClmAck { result }
            | Message::StartClmAck { result }
            | Message::StopClmAck { result }
            | Message::SinglePulseAck { result } => result,
            _ => return self.latch(StimFault::UnexpectedReply),
        };
        let was_update = o.reply_cmd == sm2::cmd::START_CLM_ACK;
        match result {
            sm2::result::OK => self.misses = 0,
            sm2::result::BUSY => self.miss(StimFault::Busy),
            sm2::result::TRANSFER_ERROR => self.miss(StimFault::TransferError),
            _ => self.latch(StimFault::ErrorReply),
        }
        if was_update && result != sm2::result::OK {
            self.dirty = true; // not applied: the next update carries the latest values
        }
    }

    fn check_timeout(&mut self, now_ns: u64) {
        if let Some(o) = self.outstanding
            && now_ns.saturating_sub(o.sent_ns) > REPLY_TIMEOUT_MS * NS_PER_MS
        {
            self.outstanding = None;
            self.counters.timeouts += 1;
            if o.reply_cmd == sm2::cmd::START_CLM_ACK {
                self.dirty = true;
            }
            self.query_mode = true;
            self.miss(StimFault::ReplyTimeout);
        }
    }

    fn send(&mut self, now_ns: u64, msg: Message, frames: &mut FrameLog) -> Result<(), StimFault> {
        let pkt = self.pkt.take();
        let n = Packet { pkt, msg }
            .encode_into(&mut self.tx)
            .map_err(|_| StimFault::ErrorReply)?;
        frames.push(now_ns, FrameDir::Tx, &self.tx[..n]);
        self.port.write_frame(&self.tx[..n]).map_err(|e| match e {
            TransportError::Gone(_) => StimFault::PortGone,
            _ => StimFault::WriteFailed,
        })?;
        self.counters.tx_frames += 1;
        self.last_tx_ns = now_ns;
        if msg == Message::Watchdog {
            return Ok(()); // never answered
        }
        self.outstanding = Some(Outstanding {
            pkt,
            reply_cmd: msg.cmd() + 1,
            sent_ns: now_ns,
        });
        Ok(())
    }

    fn next_frame(&mut self, now_ns: u64, loop_healthy: bool) -> Option<Message> {
        // The mode query after a timeout feeds the device watchdog like a keep-alive, so it
        // too waits for a healthy tick (devices.md §5.2).
        if self.query_mode {
            return loop_healthy.then_some(Message::GetStimulationMode);
        }
        let period_ok = self
            .last_update_ns
            .is_none_or(|t| now_ns.saturating_sub(t) >= self.plan.main_interval_ns());
        if self.dirty && period_ok {
            return Some(Message::StartClm(self.target));
        }
        let quiet = now_ns.saturating_sub(self.last_tx_ns) >= KEEPALIVE_AFTER_MS * NS_PER_MS;
        (loop_healthy && quiet).then_some(KEEP_ALIVE)
    }

    /// The device's packet counter and the set-point in protocol units, for tests.
    #[must_use]
    pub fn target(&self) -> &ClmUpdate {
        &self.target
    }
}

fn expect_ok(what: &'static str, m: Message) -> Result<(), Rehastim2OpenError> {
    match m {
        Message::InitClmAck { result: 0 } | Message::StartClmAck { result: 0 } => Ok(()),
        Message::InitClmAck { result } | Message::StartClmAck { result } => {
            Err(Rehastim2OpenError::Refused { what, result })
        }
        _ => Err(Rehastim2OpenError::NoReply(what)),
    }
}

/// One approved slot in protocol units: PW truncated (never rounded up), below 20 µs sent as
/// PW 0 and current 0, current rounded down to even mA (devices.md §2.5, §0.6).
#[must_use]
pub fn pulse_of(pw_us: f32, current_ma: f32) -> ChannelPulse {
    let pw = if pw_us.is_finite() && pw_us > 0.0 {
        (pw_us as u16).min(sm2::PW_MAX_US)
    } else {
        0
    };
    let ma = if current_ma.is_finite() && current_ma > 0.0 {
        ((current_ma as u8) & !1).min(sm2::CURRENT_MAX_MA)
    } else {
        0
    };
    if pw < PW_MIN_US || ma == 0 {
        ChannelPulse::default()
    } else {
        ChannelPulse {
            mode: 0,
            pw_us: pw,
            current_ma: ma,
        }
    }
}

impl Stimulator for Rehastim2 {
    fn set_target(&mut self, pw: ApprovedPw) {
        let (pws, mas) = (pw.pw_us(), pw.current_ma());
        let mut next = self.target;
        for i in 0..usize::from(self.n_active) {
            let s = self.slot_of[i];
            next.pulses[i] = pulse_of(pws[s], mas[s]);
        }
        if next != self.target {
            self.target = next;
            self.dirty = true;
        }
    }

    fn poll(
        &mut self,
        now_ns: u64,
        loop_healthy: bool,
        frames: &mut FrameLog,
    ) -> Result<StimStatus, StimFault> {
        if let Some(f) = self.fault {
            return Err(f);
        }
        self.read(now_ns, frames);
        self.check_timeout(now_ns);
        if let Some(f) = self.fault {
            return Err(f);
        }
        if self.outstanding.is_none()
            && let Some(msg) = self.next_frame(now_ns, loop_healthy)
        {
            if let Message::StartClm(_) = msg {
                self.dirty = false;
                self.last_update_ns = Some(now_ns);
                self.counters.updates += 1;
            } else if msg == KEEP_ALIVE && !self.query_mode {
                self.counters.keep_alives += 1;
            }
            if let Err(f) = self.send(now_ns, msg, frames) {
                self.latch(f);
                return Err(f);
            }
        }
        Ok(StimStatus {
            healthy: self.misses == 0,
        })
    }

    fn stop(&mut self, now_ns: u64, frames: &mut FrameLog) -> Result<(), StimFault> {
        // Whatever is outstanding: Stop is always safe and is the last frame.
        let pkt = self.pkt.take();
        let n = Packet {
            pkt,
            msg: Message::StopClm,
        }
        .encode_into(&mut self.tx)
        .map_err(|_| StimFault::WriteFailed)?;
        frames.push(now_ns, FrameDir::Tx, &self.tx[..n]);
        self.port
            .write_frame(&self.tx[..n])
            .map_err(|_| StimFault::WriteFailed)
    }

    fn last_resort_stop(&self) -> Option<LastResortStop> {
        let mut f = [0u8; sm2::FRAME_MAX];
        let n = Packet {
            pkt: 0,
            msg: Message::StopClm,
        }
        .encode_into(&mut f)
        .ok()?;
        LastResortStop::new(self.port.duplicate().ok()?, &f[..n])
    }

    fn name(&self) -> &'static str {
        "rehastim2"
    }
}
