//! ScienceMode 1 (RehaStim) commands and acks, devices.md §1.2–§1.3.
//!
//! Commands are bit-packed: byte 0 has b7 = 1, every other byte b7 = 0; bits b6–b5 of byte 0
//! are the Ident. Checks are additive sums over the field values (not the bytes). Each command
//! is answered by one byte (b7–b6 = Ident, b0 = OK), so acks pair with commands strictly 1:1:
//! [`AckMatcher`] holds the one outstanding Ident.

use super::{DecodeError, EncodeError};

/// Channels of the RehaStim.
pub const CHANNELS: usize = 8;
/// Longest command [bytes]: an update of all eight channels.
pub const FRAME_MAX: usize = 1 + 3 * CHANNELS;
/// Largest pulse width field (9 bit) [µs].
pub const PW_FIELD_MAX: u16 = 511;
/// Largest current field (7 bit) [mA].
pub const CURRENT_FIELD_MAX: u8 = 127;
/// Largest Main_Time code (11 bit).
pub const MAIN_TIME_MAX: u16 = 2047;
/// Largest Group_Time code (5 bit).
pub const GROUP_TIME_MAX: u8 = 31;
/// The Stop command (Ident 2, check 0): also the last-resort frame.
pub const STOP: [u8; 1] = [0xC0];

/// The Ident of a command and its ack (byte 0 b6–b5 of a command, b7–b6 of an ack).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum Ident {
    /// Channel list mode initialisation.
    ClmInit = 0,
    /// Channel list mode update.
    ClmUpdate = 1,
    /// Channel list mode stop.
    ClmStop = 2,
    /// Single pulse.
    SinglePulse = 3,
}

impl Ident {
    fn from_bits(b: u8) -> Ident {
        match b & 3 {
            0 => Ident::ClmInit,
            1 => Ident::ClmUpdate,
            2 => Ident::ClmStop,
            _ => Ident::SinglePulse,
        }
    }
}

/// CLM init fields (§1.3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ClmInit {
    /// Main periods the low-frequency channels skip, 0..7 (fesd 0).
    pub n_factor: u8,
    /// Active-channel mask, b0 = ch 1.
    pub channel_stim: u8,
    /// Low-frequency mask (fesd 0).
    pub channel_lf: u8,
    /// t2 = code·0.5 + 1.5 ms, 0..31.
    pub group_time: u8,
    /// t1 = code·0.5 + 1 ms, 0..2047.
    pub main_time: u16,
}

/// One channel's group in a CLM update.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Pulse {
    /// 0 single, 1 doublet, 2 triplet.
    pub mode: u8,
    /// Pulse width [µs], 9 bit.
    pub pw_us: u16,
    /// Current [mA], 7 bit.
    pub current_ma: u8,
}

/// One ScienceMode 1 command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Command {
    /// Channel list mode init.
    ClmInit(ClmInit),
    /// Channel list mode update: one group per active channel, ascending.
    ClmUpdate {
        /// Number of groups.
        n: u8,
        /// Groups; the first `n` are sent.
        pulses: [Pulse; CHANNELS],
    },
    /// Channel list mode stop (`C0`).
    ClmStop,
    /// One pulse now.
    SinglePulse {
        /// Channel number 0..7 (= ch 1..8).
        channel: u8,
        /// Pulse.
        pulse: Pulse,
    },
}

fn check_pulse(p: &Pulse) -> Result<(), &'static str> {
    if p.mode > 2 {
        Err("mode")
    } else if p.pw_us > PW_FIELD_MAX {
        Err("pulse width")
    } else if p.current_ma > CURRENT_FIELD_MAX {
        Err("current")
    } else {
        Ok(())
    }
}

impl Command {
    /// The command's Ident.
    #[must_use]
    pub fn ident(&self) -> Ident {
        match self {
            Command::ClmInit(_) => Ident::ClmInit,
            Command::ClmUpdate { .. } => Ident::ClmUpdate,
            Command::ClmStop => Ident::ClmStop,
            Command::SinglePulse { .. } => Ident::SinglePulse,
        }
    }

    /// Check every field against its bit width.
    pub fn validate(&self) -> Result<(), &'static str> {
        match self {
            Command::ClmInit(c) => {
                if c.n_factor > 7 {
                    Err("n_factor")
                } else if c.group_time > GROUP_TIME_MAX {
                    Err("group_time")
                } else if c.main_time > MAIN_TIME_MAX {
                    Err("main_time")
                } else {
                    Ok(())
                }
            }
            Command::ClmUpdate { n, pulses } => {
                if usize::from(*n) > CHANNELS {
                    return Err("channel count");
                }
                pulses[..usize::from(*n)].iter().try_for_each(check_pulse)
            }
            Command::ClmStop => Ok(()),
            Command::SinglePulse { channel, pulse } => {
                if usize::from(*channel) >= CHANNELS {
                    return Err("channel");
                }
                check_pulse(pulse)
            }
        }
    }

    /// Encode into `out`; returns the bytes written.
    pub fn encode_into(&self, out: &mut [u8]) -> Result<usize, EncodeError> {
        self.validate().map_err(EncodeError::FieldRange)?;
        let mut f = [0u8; FRAME_MAX];
        let n = match *self {
            Command::ClmInit(c) => {
                let (n, s, l, g, m) = (
                    c.n_factor,
                    c.channel_stim,
                    c.channel_lf,
                    c.group_time,
                    c.main_time,
                );
                let check =
                    ((u16::from(n) + u16::from(s) + u16::from(l) + u16::from(g) + m) % 8) as u8;
                f[0] = 0x80 | check << 2 | n >> 1;
                f[1] = (n & 1) << 6 | s >> 2;
                f[2] = (s & 3) << 5 | l >> 3;
                f[3] = (l & 7) << 4 | g >> 3;
                f[4] = (g & 7) << 4 | (m >> 7) as u8;
                f[5] = (m & 0x7F) as u8;
                6
            }
            Command::ClmUpdate { n, pulses } => {
                let mut sum = 0u32;
                for (i, p) in pulses[..usize::from(n)].iter().enumerate() {
                    sum += u32::from(p.mode) + u32::from(p.pw_us) + u32::from(p.current_ma);
                    f[3 * i + 1] = p.mode << 5 | (p.pw_us >> 7) as u8;
                    f[3 * i + 2] = (p.pw_us & 0x7F) as u8;
                    f[3 * i + 3] = p.current_ma;
                }
                f[0] = 0xA0 | (sum % 32) as u8;
                1 + 3 * usize::from(n)
            }
            Command::ClmStop => {
                f[0] = STOP[0];
                1
            }
            Command::SinglePulse { channel, pulse } => {
                let sum = u32::from(channel) + u32::from(pulse.pw_us) + u32::from(pulse.current_ma);
                f[0] = 0xE0 | (sum % 32) as u8;
                f[1] = channel << 4 | (pulse.pw_us >> 7) as u8;
                f[2] = (pulse.pw_us & 0x7F) as u8;
                f[3] = pulse.current_ma;
                4
            }
        };
        let dst = out.get_mut(..n).ok_or(EncodeError::BufferTooSmall)?;
        dst.copy_from_slice(&f[..n]);
        Ok(n)
    }

    /// Decode one whole command (what the rig does with the bytes between two start bytes).
    pub fn decode(b: &[u8]) -> Result<Command, DecodeError> {
        let (&b0, rest) = b.split_first().ok_or(DecodeError::Incomplete)?;
        if b0 & 0x80 == 0 {
            return Err(DecodeError::NoStart);
        }
        if rest.iter().any(|&x| x & 0x80 != 0) {
            return Err(DecodeError::Truncated);
        }
        let ident = Ident::from_bits(b0 >> 5);
        let len_err = DecodeError::DataLength {
            cmd: ident as u16,
            len: rest.len() as u16,
        };
        let cmd = match ident {
            Ident::ClmInit => {
                let [b1, b2, b3, b4, b5] = *rest else {
                    return Err(len_err);
                };
                if b3 & 0x0C != 0 {
                    return Err(DecodeError::FieldRange("reserved bits"));
                }
                let c = ClmInit {
                    n_factor: (b0 & 3) << 1 | b1 >> 6,
                    channel_stim: (b1 & 0x3F) << 2 | b2 >> 5,
                    channel_lf: (b2 & 0x1F) << 3 | b3 >> 4,
                    group_time: (b3 & 3) << 3 | b4 >> 4,
                    main_time: u16::from(b4 & 0x0F) << 7 | u16::from(b5),
                };
                let sum = u16::from(c.n_factor)
                    + u16::from(c.channel_stim)
                    + u16::from(c.channel_lf)
                    + u16::from(c.group_time)
                    + c.main_time;
                check((b0 >> 2) & 7, (sum % 8) as u8)?;
                Command::ClmInit(c)
            }
            Ident::ClmUpdate => {
                if rest.len() % 3 != 0 || rest.len() > 3 * CHANNELS {
                    return Err(len_err);
                }
                let mut pulses = [Pulse::default(); CHANNELS];
                let mut sum = 0u32;
                for (p, g) in pulses.iter_mut().zip(rest.chunks_exact(3)) {
                    if g[0] & 0x1C != 0 {
                        return Err(DecodeError::FieldRange("reserved bits"));
                    }
                    *p = Pulse {
                        mode: g[0] >> 5,
                        pw_us: u16::from(g[0] & 3) << 7 | u16::from(g[1]),
                        current_ma: g[2],
                    };
                    sum += u32::from(p.mode) + u32::from(p.pw_us) + u32::from(p.current_ma);
                }
                check(b0 & 0x1F, (sum % 32) as u8)?;
                Command::ClmUpdate {
                    n: (rest.len() / 3) as u8,
                    pulses,
                }
            }
            Ident::ClmStop => {
                if !rest.is_empty() {
                    return Err(len_err);
                }
                check(b0 & 0x1F, 0)?;
                Command::ClmStop
            }
            Ident::SinglePulse => {
                let [b1, b2, b3] = *rest else {
                    return Err(len_err);
                };
                if b1 & 0x0C != 0 {
                    return Err(DecodeError::FieldRange("reserved bits"));
                }
                let channel = (b1 >> 4) & 7;
                let pulse = Pulse {
                    mode: 0,
                    pw_us: u16::from(b1 & 3) << 7 | u16::from(b2),
                    current_ma: b3,
                };
                let sum = u32::from(channel) + u32::from(pulse.pw_us) + u32::from(pulse.current_ma);
                check(b0 & 0x1F, (sum % 32) as u8)?;
                Command::SinglePulse { channel, pulse }
            }
        };
        cmd.validate().map_err(DecodeError::FieldRange)?;
        Ok(cmd)
    }
}

fn check(sent: u8, computed: u8) -> Result<(), DecodeError> {
    if sent == computed {
        Ok(())
    } else {
        Err(DecodeError::Crc {
            expected: u16::from(sent),
            computed: u16::from(computed),
        })
    }
}

/// A one-byte ack (§1.2): b7–b6 = Ident, b0 = OK; b5–b1 are ignored.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Ack {
    /// Which command it answers.
    pub ident: Ident,
    /// True when the command was accepted.
    pub ok: bool,
}

impl Ack {
    /// Encode (what the device sends).
    #[must_use]
    pub fn encode(self) -> u8 {
        (self.ident as u8) << 6 | u8::from(self.ok)
    }

    /// Decode one byte; every byte is some ack, the matcher decides whether it fits.
    #[must_use]
    pub fn decode(b: u8) -> Ack {
        Ack {
            ident: Ident::from_bits(b >> 6),
            ok: b & 1 == 1,
        }
    }
}

/// What one received byte means for the outstanding command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AckEvent {
    /// The outstanding command was accepted.
    Accepted(Ident),
    /// The outstanding command was refused (error ack): a latched fault.
    Refused(Ident),
    /// An ack for another command than the outstanding one: a latched fault.
    WrongIdent {
        /// What was outstanding.
        expected: Ident,
        /// What the byte said.
        got: Ident,
    },
    /// A byte with nothing outstanding (late or garbage): logged, counted, ignored.
    Unsolicited,
}

/// Pairs acks with commands 1:1: at most one command is outstanding.
#[derive(Debug, Clone, Copy, Default)]
pub struct AckMatcher {
    outstanding: Option<Ident>,
    /// Bytes received with nothing outstanding.
    pub unsolicited: u64,
}

impl AckMatcher {
    /// A command with `ident` was sent.
    pub fn sent(&mut self, ident: Ident) {
        self.outstanding = Some(ident);
    }

    /// The outstanding command, if any.
    #[must_use]
    pub fn outstanding(&self) -> Option<Ident> {
        self.outstanding
    }

    /// The outstanding command timed out: forget it (a late ack is then unsolicited).
    pub fn timed_out(&mut self) {
        self.outstanding = None;
    }

    /// Judge one received byte.
    pub fn on_byte(&mut self, b: u8) -> AckEvent {
        let ack = Ack::decode(b);
        match self.outstanding.take() {
            None => {
                self.unsolicited += 1;
                AckEvent::Unsolicited
            }
            Some(expected) if expected != ack.ident => AckEvent::WrongIdent {
                expected,
                got: ack.ident,
            },
            Some(_) if ack.ok => AckEvent::Accepted(ack.ident),
            Some(_) => AckEvent::Refused(ack.ident),
        }
    }
}

#[cfg(test)]
mod tests;
