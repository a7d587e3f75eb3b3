//! ScienceMode2 (RehaStim2) frames, devices.md §2: `F0, 81 CK^55, 81 LEN^55, stuffed payload,
//! 0F`, CK = CRC-8 over the payload as sent, LEN = its stuffed length.
//!
//! fesd encodes per the PDF (§2.2): only `F0`, `0F`, `81` are escaped, in PKT, CMD and DATA
//! alike, and the PC packet counter ([`PacketCounter`]) skips the five values whose encoding
//! other implementations disagree on. Multi-byte fields are MSB first.

use super::crc::crc8;
use super::stuff::{self, END, ESC, KEY, START};
use super::{DecodeError, EncodeError, FramedCodec};

/// Channels of the RehaStim2.
pub const CHANNELS: usize = 8;
/// Largest stuffed payload (LEN) a frame may carry (devices.md §2.7).
pub const LEN_MAX: usize = 64;
/// Smallest LEN (PKT and CMD).
pub const LEN_MIN: usize = 2;
/// Stuffed DATA must stay under 61 bytes (devices.md §2.1).
pub const DATA_STUFFED_MAX: usize = 60;
/// Longest frame: start, two header pairs, payload, end.
pub const FRAME_MAX: usize = 6 + LEN_MAX;
/// Largest pulse width in the protocol [µs] (§2.5).
pub const PW_MAX_US: u16 = 500;
/// Largest current in the protocol [mA] (§2.5).
pub const CURRENT_MAX_MA: u8 = 130;
/// Largest MainInterval code (t1 = code·0.5 + 1 ms), §2.4.
pub const MAIN_INTERVAL_CODE_MAX: u16 = 2048;

/// Command numbers (devices.md §2.4).
pub mod cmd {
    /// Device → PC: Init (data: protocol version).
    pub const INIT: u8 = 1;
    /// PC → device: InitAck (data: result).
    pub const INIT_ACK: u8 = 2;
    /// Device → PC: the command byte it did not know.
    pub const UNKNOWN_COMMAND: u8 = 3;
    /// PC → device: keep-alive.
    pub const WATCHDOG: u8 = 4;
    /// PC → device.
    pub const GET_STIMULATION_MODE: u8 = 10;
    /// Device → PC: result, mode.
    pub const GET_STIMULATION_MODE_ACK: u8 = 11;
    /// PC → device: 7 bytes.
    pub const INIT_CLM: u8 = 30;
    /// Device → PC: result.
    pub const INIT_CLM_ACK: u8 = 31;
    /// PC → device: 4 bytes per active channel; starts and updates.
    pub const START_CLM: u8 = 32;
    /// Device → PC: result.
    pub const START_CLM_ACK: u8 = 33;
    /// PC → device.
    pub const STOP_CLM: u8 = 34;
    /// Device → PC: result.
    pub const STOP_CLM_ACK: u8 = 35;
    /// PC → device: channel, PW MSB, PW LSB, current.
    pub const SINGLE_PULSE: u8 = 36;
    /// Device → PC: result.
    pub const SINGLE_PULSE_ACK: u8 = 37;
    /// Device → PC: error code.
    pub const STIMULATION_ERROR: u8 = 38;
    /// Device → PC: MOTOmed data, ignored.
    pub const ACTUAL_VALUES: u8 = 60;
}

/// Result bytes (signed), devices.md §2.6.
pub mod result {
    /// Accepted.
    pub const OK: i8 = 0;
    /// CRC or length error at the device.
    pub const TRANSFER_ERROR: i8 = -1;
    /// A parameter out of range.
    pub const PARAMETER_ERROR: i8 = -2;
    /// The command does not fit the device's mode.
    pub const WRONG_MODE: i8 = -3;
    /// InitAck refusing an incompatible protocol version.
    pub const INCOMPATIBLE_VERSION: i8 = -5;
    /// The previous command is still being processed.
    pub const BUSY: i8 = -8;
}

/// StimulationError codes, devices.md §2.6.
pub mod stim_error {
    /// Emergency switch activated or not connected.
    pub const EMERGENCY_SWITCH: i8 = -1;
    /// Electrode error.
    pub const ELECTRODE: i8 = -2;
    /// Stimulation module error.
    pub const MODULE: i8 = -3;
}

/// InitChannelListMode fields (devices.md §2.4).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ClmInit {
    /// Main periods skipped by the low-frequency channels, 0..7 (fesd 0).
    pub low_freq_factor: u8,
    /// Active-channel mask, b0 = ch 1.
    pub active: u8,
    /// Low-frequency mask (fesd 0).
    pub active_low_freq: u8,
    /// InterPulseInterval code: t2 = code·0.5 + 1.5 ms.
    pub inter_pulse_code: u8,
    /// MainInterval code: t1 = code·0.5 + 1 ms, 0..2048 (0 = one-shot).
    pub main_interval_code: u16,
    /// 0 = fixed 1.5 ms slots, 1 = as fast as possible.
    pub execution: u8,
}

/// One channel's pulse in StartChannelListMode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ChannelPulse {
    /// 0 single, 1 doublet, 2 triplet.
    pub mode: u8,
    /// Pulse width [µs], 0..500.
    pub pw_us: u16,
    /// Current [mA], 0..130.
    pub current_ma: u8,
}

/// StartChannelListMode: one pulse per channel active in the init, ascending.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ClmUpdate {
    /// Number of channels (0..=8).
    pub n: u8,
    /// The pulses; only the first `n` are sent.
    pub pulses: [ChannelPulse; CHANNELS],
}

impl ClmUpdate {
    /// The pulses sent.
    #[must_use]
    pub fn as_slice(&self) -> &[ChannelPulse] {
        &self.pulses[..usize::from(self.n).min(CHANNELS)]
    }
}

/// One ScienceMode2 message, either direction.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Message {
    /// Device → PC, after power-up or reset, every 500 ms until answered.
    Init {
        /// Protocol version.
        version: u8,
    },
    /// PC → device.
    InitAck {
        /// 0 ok, −5 incompatible version.
        result: i8,
    },
    /// Device → PC: a command it does not know.
    UnknownCommand {
        /// The unknown command byte.
        cmd: u8,
    },
    /// PC → device keep-alive.
    Watchdog,
    /// PC → device.
    GetStimulationMode,
    /// Device → PC.
    GetStimulationModeAck {
        /// Result.
        result: i8,
        /// 0 start mode, 1 CLM initialised, 2 CLM started.
        mode: u8,
    },
    /// PC → device.
    InitClm(ClmInit),
    /// Device → PC.
    InitClmAck {
        /// Result.
        result: i8,
    },
    /// PC → device: start or update the channel list.
    StartClm(ClmUpdate),
    /// Device → PC.
    StartClmAck {
        /// Result.
        result: i8,
    },
    /// PC → device.
    StopClm,
    /// Device → PC.
    StopClmAck {
        /// Result.
        result: i8,
    },
    /// PC → device: one pulse now.
    SinglePulse {
        /// Channel number 0..7 (= ch 1..8).
        channel: u8,
        /// Pulse width [µs].
        pw_us: u16,
        /// Current [mA].
        current_ma: u8,
    },
    /// Device → PC.
    SinglePulseAck {
        /// Result.
        result: i8,
    },
    /// Device → PC: the device stopped and returned to start mode.
    StimulationError {
        /// −1 emergency switch, −2 electrode, −3 module.
        code: i8,
    },
    /// Device → PC: MOTOmed data (parsed and ignored; never encoded by fesd).
    ActualValues,
}

/// A message with its packet number.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Packet {
    /// Packet number.
    pub pkt: u8,
    /// The message.
    pub msg: Message,
}

/// The PC-side packet counter: 0..255, skipping `0A`, `0F`, `55`, `81`, `F0` (§2.2).
#[derive(Debug, Clone, Copy, Default)]
pub struct PacketCounter {
    next: u8,
}

/// Packet numbers fesd never sends (their encoding is disputed, devices.md §2.2).
pub const SKIPPED_PKT: [u8; 5] = [0x0A, 0x0F, 0x55, 0x81, 0xF0];

impl PacketCounter {
    /// The next packet number.
    pub fn take(&mut self) -> u8 {
        while SKIPPED_PKT.contains(&self.next) {
            self.next = self.next.wrapping_add(1);
        }
        let p = self.next;
        self.next = self.next.wrapping_add(1);
        p
    }
}

fn check_pulse(channel_mode: u8, pw_us: u16, current_ma: u8) -> Result<(), &'static str> {
    if channel_mode > 2 {
        return Err("mode");
    }
    if pw_us > PW_MAX_US {
        return Err("pulse width");
    }
    if current_ma > CURRENT_MAX_MA {
        return Err("current");
    }
    Ok(())
}

impl Message {
    /// Check every field against its protocol range.
    pub fn validate(&self) -> Result<(), &'static str> {
        match *self {
            Message::InitClm(c) => {
                if c.low_freq_factor > 7 {
                    return Err("low_freq_factor");
                }
                if c.main_interval_code > MAIN_INTERVAL_CODE_MAX {
                    return Err("main_interval");
                }
                if c.execution > 1 {
                    return Err("channel_execution");
                }
                Ok(())
            }
            Message::StartClm(u) => {
                if usize::from(u.n) > CHANNELS {
                    return Err("channel count");
                }
                u.as_slice()
                    .iter()
                    .try_for_each(|p| check_pulse(p.mode, p.pw_us, p.current_ma))
            }
            Message::SinglePulse {
                channel,
                pw_us,
                current_ma,
            } => {
                if usize::from(channel) >= CHANNELS {
                    return Err("channel");
                }
                check_pulse(0, pw_us, current_ma)
            }
            Message::GetStimulationModeAck { mode, .. } if mode > 2 => Err("stimulation mode"),
            _ => Ok(()),
        }
    }

    /// The command number.
    #[must_use]
    pub fn cmd(&self) -> u8 {
        match self {
            Message::Init { .. } => cmd::INIT,
            Message::InitAck { .. } => cmd::INIT_ACK,
            Message::UnknownCommand { .. } => cmd::UNKNOWN_COMMAND,
            Message::Watchdog => cmd::WATCHDOG,
            Message::GetStimulationMode => cmd::GET_STIMULATION_MODE,
            Message::GetStimulationModeAck { .. } => cmd::GET_STIMULATION_MODE_ACK,
            Message::InitClm(_) => cmd::INIT_CLM,
            Message::InitClmAck { .. } => cmd::INIT_CLM_ACK,
            Message::StartClm(_) => cmd::START_CLM,
            Message::StartClmAck { .. } => cmd::START_CLM_ACK,
            Message::StopClm => cmd::STOP_CLM,
            Message::StopClmAck { .. } => cmd::STOP_CLM_ACK,
            Message::SinglePulse { .. } => cmd::SINGLE_PULSE,
            Message::SinglePulseAck { .. } => cmd::SINGLE_PULSE_ACK,
            Message::StimulationError { .. } => cmd::STIMULATION_ERROR,
            Message::ActualValues => cmd::ACTUAL_VALUES,
        }
    }

    /// Write the DATA bytes (unstuffed) into `out`; returns their number.
    fn data_into(&self, out: &mut [u8; 4 * CHANNELS]) -> Result<usize, EncodeError> {
        let one = |out: &mut [u8; 4 * CHANNELS], b: u8| {
            out[0] = b;
            1
        };
        Ok(match *self {
            Message::Init { version } => one(out, version),
            Message::InitAck { result }
            | Message::InitClmAck { result }
            | Message::StartClmAck { result }
            | Message::StopClmAck { result }
            | Message::SinglePulseAck { result } => one(out, result as u8),
            Message::UnknownCommand { cmd } => one(out, cmd),
            Message::StimulationError { code } => one(out, code as u8),
            Message::Watchdog | Message::GetStimulationMode | Message::StopClm => 0,
            Message::GetStimulationModeAck { result, mode } => {
                out[0] = result as u8;
                out[1] = mode;
                2
            }
            Message::InitClm(c) => {
                let [hi, lo] = c.main_interval_code.to_be_bytes();
                out[..7].copy_from_slice(&[
                    c.low_freq_factor,
                    c.active,
                    c.active_low_freq,
                    c.inter_pulse_code,
                    hi,
                    lo,
                    c.execution,
                ]);
                7
            }
            Message::StartClm(u) => {
                for (i, p) in u.as_slice().iter().enumerate() {
                    let [hi, lo] = p.pw_us.to_be_bytes();
                    out[4 * i..4 * i + 4].copy_from_slice(&[p.mode, hi, lo, p.current_ma]);
                }
                4 * u.as_slice().len()
            }
            Message::SinglePulse {
                channel,
                pw_us,
                current_ma,
            } => {
                let [hi, lo] = pw_us.to_be_bytes();
                out[..4].copy_from_slice(&[channel, hi, lo, current_ma]);
                4
            }
            Message::ActualValues => return Err(EncodeError::FieldRange("actual values")),
        })
    }
}

impl Packet {
    /// Encode the frame into `out`; returns its length.
    pub fn encode_into(&self, out: &mut [u8]) -> Result<usize, EncodeError> {
        self.msg.validate().map_err(EncodeError::FieldRange)?;
        let mut data = [0u8; 4 * CHANNELS];
        let n_data = self.msg.data_into(&mut data)?;
        let data = &data[..n_data];
        if stuff::stuffed_len(data) > DATA_STUFFED_MAX {
            return Err(EncodeError::TooLong);
        }
        let head = [self.pkt, self.msg.cmd()];
        let len = stuff::stuffed_len(&head) + stuff::stuffed_len(data);
        if out.len() < 6 + len {
            return Err(EncodeError::BufferTooSmall);
        }
        let mut n = 5;
        n += stuff::stuff_into(&head, &mut out[n..])?;
        n += stuff::stuff_into(data, &mut out[n..])?;
        let ck = crc8(&out[5..n]);
        out[..5].copy_from_slice(&[START, ESC, ck ^ KEY, ESC, len as u8 ^ KEY]);
        out[n] = END;
        Ok(n + 1)
    }

    /// Decode the frame at the start of `buf`; returns it and the bytes it took.
    pub fn decode(buf: &[u8]) -> Result<(Packet, usize), DecodeError> {
        let payload = frame_payload(buf)?;
        let used = 6 + payload.len();
        let mut raw = [0u8; LEN_MAX];
        let n = stuff::unstuff_into(payload, &mut raw).map_err(|_| DecodeError::TrailingEscape)?;
        if n < LEN_MIN {
            return Err(DecodeError::BadLength);
        }
        let msg = message_from(raw[1], &raw[2..n])?;
        msg.validate().map_err(DecodeError::FieldRange)?;
        Ok((Packet { pkt: raw[0], msg }, used))
    }
}

/// Check the framing of the frame at the start of `buf` and return its stuffed payload.
fn frame_payload(buf: &[u8]) -> Result<&[u8], DecodeError> {
    match buf.first() {
        None => return Err(DecodeError::Incomplete),
        Some(&START) => {}
        Some(_) => return Err(DecodeError::NoStart),
    }
    let Some(head) = buf.get(..5) else {
        // Header bytes can take any value (`81, v^55`), so only the escapes can be judged.
        return match buf.iter().skip(1).step_by(2).any(|&b| b != ESC) {
            true => Err(DecodeError::MissingEscape),
            false => Err(DecodeError::Incomplete),
        };
    };
    if head[1] != ESC || head[3] != ESC {
        return Err(DecodeError::MissingEscape);
    }
    let ck = head[2] ^ KEY;
    let len = usize::from(head[4] ^ KEY);
    if !(LEN_MIN..=LEN_MAX).contains(&len) {
        return Err(DecodeError::BadLength);
    }
    let body = &buf[5..];
    // A raw F0 or 0F never appears inside a stuffed payload: either one ends the question.
    for &b in body.iter().take(len) {
        match b {
            START => return Err(DecodeError::Truncated),
            END => return Err(DecodeError::BadLength),
            _ => {}
        }
    }
    match body.get(len) {
        None => Err(DecodeError::Incomplete),
        Some(&END) => {
            let payload = &body[..len];
            let computed = crc8(payload);
            if computed == ck {
                Ok(payload)
            } else {
                Err(DecodeError::Crc {
                    expected: u16::from(ck),
                    computed: u16::from(computed),
                })
            }
        }
        Some(_) => Err(DecodeError::NoEnd),
    }
}

fn message_from(cmd_byte: u8, d: &[u8]) -> Result<Message, DecodeError> {
    let exact = |n: usize| {
        if d.len() == n {
            Ok(())
        } else {
            Err(DecodeError::DataLength {
                cmd: u16::from(cmd_byte),
                len: d.len() as u16,
            })
        }
    };
    let result = || -> Result<i8, DecodeError> { exact(1).map(|()| d[0] as i8) };
    Ok(match cmd_byte {
        cmd::INIT => Message::Init {
            version: result()? as u8,
        },
        cmd::INIT_ACK => Message::InitAck { result: result()? },
        cmd::UNKNOWN_COMMAND => Message::UnknownCommand {
            cmd: result()? as u8,
        },
        cmd::WATCHDOG => exact(0).map(|()| Message::Watchdog)?,
        cmd::GET_STIMULATION_MODE => exact(0).map(|()| Message::GetStimulationMode)?,
        cmd::GET_STIMULATION_MODE_ACK => {
            exact(2)?;
            Message::GetStimulationModeAck {
                result: d[0] as i8,
                mode: d[1],
            }
        }
        cmd::INIT_CLM => {
            exact(7)?;
            Message::InitClm(ClmInit {
                low_freq_factor: d[0],
                active: d[1],
                active_low_freq: d[2],
                inter_pulse_code: d[3],
                main_interval_code: u16::from_be_bytes([d[4], d[5]]),
                execution: d[6],
            })
        }
        cmd::INIT_CLM_ACK => Message::InitClmAck { result: result()? },
        cmd::START_CLM => {
            if !d.len().is_multiple_of(4) || d.len() > 4 * CHANNELS {
                exact(4 * CHANNELS + 1)?;
            }
            let mut u = ClmUpdate {
                n: (d.len() / 4) as u8,
                ..ClmUpdate::default()
            };
            for (p, c) in u.pulses.iter_mut().zip(d.chunks_exact(4)) {
                *p = ChannelPulse {
                    mode: c[0],
                    pw_us: u16::from_be_bytes([c[1], c[2]]),
                    current_ma: c[3],
                };
            }
            Message::StartClm(u)
        }
        cmd::START_CLM_ACK => Message::StartClmAck { result: result()? },
        cmd::STOP_CLM => exact(0).map(|()| Message::StopClm)?,
        cmd::STOP_CLM_ACK => Message::StopClmAck { result: result()? },
        cmd::SINGLE_PULSE => {
            exact(4)?;
            Message::SinglePulse {
                channel: d[0],
                pw_us: u16::from_be_bytes([d[1], d[2]]),
                current_ma: d[3],
            }
        }
        cmd::SINGLE_PULSE_ACK => Message::SinglePulseAck { result: result()? },
        cmd::STIMULATION_ERROR => Message::StimulationError { code: result()? },
        cmd::ACTUAL_VALUES => Message::ActualValues,
        other => return Err(DecodeError::UnknownCommand(u16::from(other))),
    })
}

/// The ScienceMode2 codec for a [`super::Scanner`].
pub struct Sm2;

impl FramedCodec for Sm2 {
    type Frame = Packet;
    fn decode(buf: &[u8]) -> Result<(Packet, usize), DecodeError> {
        Packet::decode(buf)
    }
}

#[cfg(test)]
mod tests;
