//! ScienceMode3 (RehaMove3) frames, mid and low level, devices.md §3; reused for the
//! ScienceMode4 P24 (§3.7).
//!
//! Frame: `F0`, then `81, v^55` for LEN_hi, LEN_lo, CRC_hi, CRC_lo, the stuffed body
//! `(PKT << 2) | (CMD >> 8)`, `CMD & FF`, DATA…, and `0F`. LEN counts the whole frame as sent;
//! the CRC-16/XMODEM covers the stuffed body. PKT is 6 bit, CMD 10 bit, every multi-byte field
//! MSB first. Unlike SM2 the header bytes are stuffed like data, so no packet number is skipped.

use super::crc::crc16;
use super::stuff::{self, END, ESC, KEY, START};
use super::{DecodeError, EncodeError, FramedCodec};

/// Most channels any SM3/SM4 device has (P24: 2 connectors × 4).
pub const CHANNELS: usize = 8;
/// Most points in one pulse.
pub const POINTS_MAX: usize = 16;
/// Longest frame (LEN) [bytes].
pub const FRAME_MAX: usize = 1200;
/// Shortest frame: start, 8 header bytes, two body bytes, end.
pub const FRAME_MIN: usize = 12;
/// Header bytes before the body.
const HEAD: usize = 9;
/// Largest point duration (12 bit) [µs].
pub const POINT_DURATION_MAX_US: u16 = 4095;
/// Largest point current magnitude [half mA] (±150 mA, §3.3; the P24's range).
pub const POINT_CURRENT_MAX_HALF_MA: i16 = 300;
/// Offset of the point current code: c = 2·I_mA + 300.
const CURRENT_CODE_OFFSET: i16 = 300;
/// Largest 6-bit packet number.
pub const PKT_MAX: u8 = 63;

/// Command numbers (devices.md §3.2).
pub mod cmd {
    /// Low level init (HV level).
    pub const LL_INIT: u16 = 0;
    /// Its ack.
    pub const LL_INIT_ACK: u16 = 1;
    /// One pulse (low level).
    pub const LL_CHANNEL_CONFIG: u16 = 2;
    /// Its ack (after the pulse).
    pub const LL_CHANNEL_CONFIG_ACK: u16 = 3;
    /// Low level stop (HV off).
    pub const LL_STOP: u16 = 4;
    /// Its ack.
    pub const LL_STOP_ACK: u16 = 5;
    /// Mid level init.
    pub const ML_INIT: u16 = 30;
    /// Its ack.
    pub const ML_INIT_ACK: u16 = 31;
    /// Mid level update: the complete configuration.
    pub const ML_UPDATE: u16 = 32;
    /// Its ack.
    pub const ML_UPDATE_ACK: u16 = 33;
    /// Mid level stop.
    pub const ML_STOP: u16 = 34;
    /// Its ack.
    pub const ML_STOP_ACK: u16 = 35;
    /// Keep-alive with electrode status.
    pub const ML_GET_CURRENT_DATA: u16 = 36;
    /// Its ack.
    pub const ML_GET_CURRENT_DATA_ACK: u16 = 37;
    /// Stimulation status query.
    pub const GET_STIM_STATUS: u16 = 62;
    /// Its ack.
    pub const GET_STIM_STATUS_ACK: u16 = 63;
    /// Device → PC: general error.
    pub const GENERAL_ERROR: u16 = 66;
    /// Device → PC: an invalid command number.
    pub const UNKNOWN_CMD: u16 = 67;
}

/// Result codes (devices.md §3.2).
pub mod result {
    /// Execution started.
    pub const OK: u8 = 0;
    /// CRC or length error at the device.
    pub const TRANSFER_ERROR: u8 = 1;
    /// Parameter error.
    pub const PARAMETER_ERROR: u8 = 2;
    /// Electrode error: pulse generation stopped.
    pub const ELECTRODE_ERROR: u8 = 10;
}

/// Ml_get_current_data status byte: stimulation running (§3.2).
pub const STATUS_RUNNING: u8 = 1 << 4;
/// Ml_get_current_data status byte: electrode errors of channels 3..0.
pub const STATUS_ELECTRODE_MASK: u8 = 0x0F;

/// One stimulation point: a constant current held for a duration (§3.3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Point {
    /// Duration [µs], 0..4095.
    pub duration_us: u16,
    /// Current [0.5 mA steps], −300..300 (±150 mA).
    pub current_half_ma: i16,
    /// 0 = jump (the only implemented mode), 0..3.
    pub interp: u8,
}

impl Point {
    fn encode(self) -> [u8; 4] {
        let t = self.duration_us;
        let c = (self.current_half_ma + CURRENT_CODE_OFFSET) as u16;
        [
            (t >> 4) as u8,
            ((t & 0xF) << 4) as u8 | (c >> 6) as u8,
            ((c & 0x3F) << 2) as u8,
            self.interp << 5,
        ]
    }

    fn decode(b: [u8; 4]) -> Result<Point, DecodeError> {
        if b[2] & 3 != 0 || b[3] & !0x60 != 0 {
            return Err(DecodeError::FieldRange("point reserved bits"));
        }
        let c = i16::from(b[1] & 0xF) << 6 | i16::from(b[2] >> 2);
        Ok(Point {
            duration_us: u16::from(b[0]) << 4 | u16::from(b[1] >> 4),
            current_half_ma: c - CURRENT_CODE_OFFSET,
            interp: b[3] >> 5,
        })
    }

    fn validate(&self) -> Result<(), &'static str> {
        if self.duration_us > POINT_DURATION_MAX_US {
            Err("point duration")
        } else if self.current_half_ma.abs() > POINT_CURRENT_MAX_HALF_MA {
            Err("point current")
        } else if self.interp > 3 {
            Err("point interpolation")
        } else {
            Ok(())
        }
    }
}

/// A pulse shape: 1..16 points.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Pulse {
    /// Number of points used.
    pub n_points: u8,
    /// The points; the first `n_points` are sent.
    pub points: [Point; POINTS_MAX],
}

impl Default for Pulse {
    fn default() -> Self {
        Self {
            n_points: 1,
            points: [Point::default(); POINTS_MAX],
        }
    }
}

impl Pulse {
    /// The biphasic pulse fesd sends: `(+I, pw)`, `(0, gap)` when the gap is not 0, `(−I, pw)`.
    #[must_use]
    pub fn biphasic(current_half_ma: i16, pw_us: u16, gap_us: u16) -> Pulse {
        let mut p = Pulse::default();
        let pos = Point {
            duration_us: pw_us,
            current_half_ma,
            interp: 0,
        };
        let neg = Point {
            current_half_ma: -current_half_ma,
            ..pos
        };
        let shape: &[Point] = if gap_us == 0 {
            &[pos, neg]
        } else {
            &[
                pos,
                Point {
                    duration_us: gap_us,
                    current_half_ma: 0,
                    interp: 0,
                },
                neg,
            ]
        };
        p.points[..shape.len()].copy_from_slice(shape);
        p.n_points = shape.len() as u8;
        p
    }

    /// The points used.
    #[must_use]
    pub fn as_slice(&self) -> &[Point] {
        &self.points[..usize::from(self.n_points).min(POINTS_MAX)]
    }

    /// Σ Iₖ·tₖ in units of 0.5 mA·µs: zero for a charge-balanced pulse.
    #[must_use]
    pub fn net_charge(&self) -> i64 {
        self.as_slice()
            .iter()
            .map(|p| i64::from(p.current_half_ma) * i64::from(p.duration_us))
            .sum()
    }

    fn validate(&self) -> Result<(), &'static str> {
        if self.n_points == 0 || usize::from(self.n_points) > POINTS_MAX {
            return Err("point count");
        }
        self.as_slice().iter().try_for_each(Point::validate)?;
        if self.net_charge() != 0 {
            return Err("charge balance");
        }
        Ok(())
    }

    fn decode_points(n_points: u8, d: &[u8]) -> Result<Pulse, DecodeError> {
        let mut p = Pulse {
            n_points,
            ..Pulse::default()
        };
        for (pt, b) in p.points.iter_mut().zip(d.chunks_exact(4)) {
            *pt = Point::decode([b[0], b[1], b[2], b[3]])?;
        }
        Ok(p)
    }
}

/// One channel of an Ml_update (§3.4).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct MlChannel {
    /// Pulses of rising current when the channel becomes enabled, 0..15.
    pub ramp: u8,
    /// Period code: period_ms·2 (0.5 ms steps), or period_ms·4 with `double_accuracy`.
    pub period_code: u16,
    /// P24 `double_period_accuracy` (b0 of the second period byte); RehaMove3: false.
    pub double_accuracy: bool,
    /// The pulse.
    pub pulse: Pulse,
}

/// Largest period code: `P << 1` must fit 16 bits.
pub const PERIOD_CODE_MAX: u16 = 0x7FFF;

/// Ml_update: the complete configuration; a channel whose enable bit is 0 stops.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct MlUpdate {
    /// Enable mask, bit n = device channel n.
    pub enable: u8,
    /// Per device channel; only enabled channels are sent.
    pub channels: [MlChannel; CHANNELS],
}

/// Ll_channel_config: one pulse now (low level, §3.5).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LlChannelConfig {
    /// Enable.
    pub enable: bool,
    /// Device channel 0..3 on its connector.
    pub channel: u8,
    /// P24 connector (b4), 0..1; RehaMove3: 0.
    pub connector: u8,
    /// The pulse (points sent only when enabled).
    pub pulse: Pulse,
}

/// One ScienceMode3 message, either direction.
///
/// An Ml_update is large (8 channels × 16 points); it stays inline because the codec never
/// allocates and messages live on the stack for one frame.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Message {
    /// Low level init.
    LlInit {
        /// HV level code 0..6 (0 = default 150 V).
        hv: u8,
    },
    /// Its ack.
    LlInitAck {
        /// Result.
        result: u8,
    },
    /// One low-level pulse.
    LlChannelConfig(LlChannelConfig),
    /// Its ack.
    LlChannelConfigAck {
        /// Result.
        result: u8,
        /// Channel (low nibble of the byte after the result).
        channel: u8,
    },
    /// Low level stop.
    LlStop,
    /// Its ack.
    LlStopAck {
        /// Result.
        result: u8,
    },
    /// Mid level init.
    MlInit {
        /// P24 `stop_all_channels_on_error`; fesd sends 0 to the RehaMove3.
        stop_all_on_error: u8,
    },
    /// Its ack.
    MlInitAck {
        /// Result.
        result: u8,
    },
    /// Mid level update.
    MlUpdate(MlUpdate),
    /// Its ack.
    MlUpdateAck {
        /// Result.
        result: u8,
    },
    /// Mid level stop.
    MlStop,
    /// Its ack.
    MlStopAck {
        /// Result.
        result: u8,
    },
    /// Keep-alive and status query.
    MlGetCurrentData {
        /// Data selection (2 = stimulation data).
        selection: u8,
    },
    /// Its ack (parsed by prefix: SM4 adds bytes).
    MlGetCurrentDataAck {
        /// Result.
        result: u8,
        /// Echoed selection.
        selection: u8,
        /// b4 running, b3..b0 electrode error on channels 3..0.
        status: u8,
    },
    /// Stimulation status query.
    GetStimStatus,
    /// Its ack.
    GetStimStatusAck {
        /// Result.
        result: u8,
        /// 0 uninitialised, 1 LL init, 2 ML init, 3 ML running.
        status: u8,
        /// HV level.
        hv: u8,
    },
    /// Device → PC general error.
    GeneralError {
        /// First data byte (0 when none).
        code: u8,
    },
    /// Device → PC: the command number was invalid.
    UnknownCmd {
        /// First data byte (0 when none).
        code: u8,
    },
}

/// A message with its packet number.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Packet {
    /// 6-bit packet number.
    pub pkt: u8,
    /// The message.
    pub msg: Message,
}

/// The 6-bit PC packet counter (wraps 63 → 0; nothing skipped).
#[derive(Debug, Clone, Copy, Default)]
pub struct PacketCounter {
    next: u8,
}

impl PacketCounter {
    /// The next packet number.
    pub fn take(&mut self) -> u8 {
        let p = self.next;
        self.next = (self.next + 1) & PKT_MAX;
        p
    }
}

/// Largest DATA (unstuffed) fesd builds: an Ml_update of 8 channels × 16 points.
const DATA_MAX: usize = 1 + CHANNELS * (3 + 4 * POINTS_MAX);

impl Message {
    /// The command number.
    #[must_use]
    pub fn cmd(&self) -> u16 {
        match self {
            Message::LlInit { .. } => cmd::LL_INIT,
            Message::LlInitAck { .. } => cmd::LL_INIT_ACK,
            Message::LlChannelConfig(_) => cmd::LL_CHANNEL_CONFIG,
            Message::LlChannelConfigAck { .. } => cmd::LL_CHANNEL_CONFIG_ACK,
            Message::LlStop => cmd::LL_STOP,
            Message::LlStopAck { .. } => cmd::LL_STOP_ACK,
            Message::MlInit { .. } => cmd::ML_INIT,
            Message::MlInitAck { .. } => cmd::ML_INIT_ACK,
            Message::MlUpdate(_) => cmd::ML_UPDATE,
            Message::MlUpdateAck { .. } => cmd::ML_UPDATE_ACK,
            Message::MlStop => cmd::ML_STOP,
            Message::MlStopAck { .. } => cmd::ML_STOP_ACK,
            Message::MlGetCurrentData { .. } => cmd::ML_GET_CURRENT_DATA,
            Message::MlGetCurrentDataAck { .. } => cmd::ML_GET_CURRENT_DATA_ACK,
            Message::GetStimStatus => cmd::GET_STIM_STATUS,
            Message::GetStimStatusAck { .. } => cmd::GET_STIM_STATUS_ACK,
            Message::GeneralError { .. } => cmd::GENERAL_ERROR,
            Message::UnknownCmd { .. } => cmd::UNKNOWN_CMD,
        }
    }

    /// Check every field against its protocol range (charge balance included).
    pub fn validate(&self) -> Result<(), &'static str> {
        match self {
            Message::LlInit { hv } if *hv > 6 => Err("hv"),
            Message::LlChannelConfig(c) => {
                if c.channel > 3 {
                    Err("channel")
                } else if c.connector > 1 {
                    Err("connector")
                } else if c.enable {
                    c.pulse.validate()
                } else if c.pulse.n_points == 0 || usize::from(c.pulse.n_points) > POINTS_MAX {
                    Err("point count")
                } else {
                    Ok(())
                }
            }
            Message::MlUpdate(u) => (0..CHANNELS)
                .filter(|i| u.enable & (1 << i) != 0)
                .try_for_each(|i| {
                    let c = &u.channels[i];
                    if c.ramp > 15 {
                        Err("ramp")
                    } else if c.period_code > PERIOD_CODE_MAX {
                        Err("period")
                    } else {
                        c.pulse.validate()
                    }
                }),
            _ => Ok(()),
        }
    }

    fn data_into(&self, out: &mut [u8; DATA_MAX]) -> usize {
        let mut put = |bytes: &[u8]| {
            out[..bytes.len()].copy_from_slice(bytes);
            bytes.len()
        };
        match *self {
            Message::LlInit { hv } => put(&[(hv & 7) << 1]),
            Message::LlInitAck { result }
            | Message::LlStopAck { result }
            | Message::MlInitAck { result }
            | Message::MlUpdateAck { result }
            | Message::MlStopAck { result } => put(&[result]),
            Message::LlChannelConfigAck { result, channel } => put(&[result, channel & 0xF]),
            Message::LlStop | Message::MlStop | Message::GetStimStatus => 0,
            Message::MlInit { stop_all_on_error } => put(&[stop_all_on_error]),
            Message::MlGetCurrentData { selection } => put(&[selection]),
            Message::MlGetCurrentDataAck {
                result,
                selection,
                status,
            } => put(&[result, selection, status]),
            Message::GetStimStatusAck { result, status, hv } => put(&[result, status, hv]),
            Message::GeneralError { code } | Message::UnknownCmd { code } => put(&[code]),
            Message::LlChannelConfig(c) => {
                out[0] = u8::from(c.enable) << 7
                    | c.channel << 5
                    | c.connector << 4
                    | (c.pulse.n_points - 1);
                if !c.enable {
                    return 1;
                }
                points_into(&c.pulse, &mut out[1..]) + 1
            }
            Message::MlUpdate(u) => {
                out[0] = u.enable;
                let mut n = 1;
                for (i, c) in u.channels.iter().enumerate() {
                    if u.enable & (1 << i) == 0 {
                        continue;
                    }
                    let p2 = c.period_code << 1;
                    out[n] = (c.pulse.n_points - 1) << 4 | c.ramp;
                    out[n + 1] = (p2 >> 8) as u8;
                    out[n + 2] = (p2 & 0xFE) as u8 | u8::from(c.double_accuracy);
                    n += 3;
                    n += points_into(&c.pulse, &mut out[n..]);
                }
                n
            }
        }
    }
}

fn points_into(p: &Pulse, out: &mut [u8]) -> usize {
    for (pt, dst) in p.as_slice().iter().zip(out.chunks_exact_mut(4)) {
        dst.copy_from_slice(&pt.encode());
    }
    4 * p.as_slice().len()
}

impl Packet {
    /// Encode the frame into `out`; returns its length.
    pub fn encode_into(&self, out: &mut [u8]) -> Result<usize, EncodeError> {
        if self.pkt > PKT_MAX {
            return Err(EncodeError::FieldRange("packet number"));
        }
        self.msg.validate().map_err(EncodeError::FieldRange)?;
        let mut data = [0u8; DATA_MAX];
        let n_data = self.msg.data_into(&mut data);
        let cmd = self.msg.cmd();
        let head = [self.pkt << 2 | (cmd >> 8) as u8, (cmd & 0xFF) as u8];
        let body_len = stuff::stuffed_len(&head) + stuff::stuffed_len(&data[..n_data]);
        let len = HEAD + body_len + 1;
        if len > FRAME_MAX {
            return Err(EncodeError::TooLong);
        }
        if out.len() < len {
            return Err(EncodeError::BufferTooSmall);
        }
        let mut n = HEAD;
        n += stuff::stuff_into(&head, &mut out[n..])?;
        n += stuff::stuff_into(&data[..n_data], &mut out[n..])?;
        let crc = crc16(&out[HEAD..n]);
        let [lh, ll] = (len as u16).to_be_bytes();
        let [ch, cl] = crc.to_be_bytes();
        out[..HEAD].copy_from_slice(&[
            START,
            ESC,
            lh ^ KEY,
            ESC,
            ll ^ KEY,
            ESC,
            ch ^ KEY,
            ESC,
            cl ^ KEY,
        ]);
        out[n] = END;
        Ok(n + 1)
    }

    /// Decode the frame at the start of `buf`; returns it and the bytes it took.
    pub fn decode(buf: &[u8]) -> Result<(Packet, usize), DecodeError> {
        let (body, len) = frame_body(buf)?;
        let mut raw = [0u8; FRAME_MAX];
        let n = stuff::unstuff_into(body, &mut raw).map_err(|_| DecodeError::TrailingEscape)?;
        if n < 2 {
            return Err(DecodeError::BadLength);
        }
        let pkt = raw[0] >> 2;
        let cmd_no = u16::from(raw[0] & 3) << 8 | u16::from(raw[1]);
        let msg = message_from(cmd_no, &raw[2..n])?;
        msg.validate().map_err(DecodeError::FieldRange)?;
        Ok((Packet { pkt, msg }, len))
    }
}

/// Check the framing at the start of `buf`; returns the stuffed body and the frame length.
fn frame_body(buf: &[u8]) -> Result<(&[u8], usize), DecodeError> {
    match buf.first() {
        None => return Err(DecodeError::Incomplete),
        Some(&START) => {}
        Some(_) => return Err(DecodeError::NoStart),
    }
    let Some(head) = buf.get(..HEAD) else {
        return match buf.iter().skip(1).step_by(2).any(|&b| b != ESC) {
            true => Err(DecodeError::MissingEscape),
            false => Err(DecodeError::Incomplete),
        };
    };
    if [head[1], head[3], head[5], head[7]]
        .iter()
        .any(|&b| b != ESC)
    {
        return Err(DecodeError::MissingEscape);
    }
    let len = usize::from(u16::from_be_bytes([head[2] ^ KEY, head[4] ^ KEY]));
    let crc = u16::from_be_bytes([head[6] ^ KEY, head[8] ^ KEY]);
    if !(FRAME_MIN..=FRAME_MAX).contains(&len) {
        return Err(DecodeError::BadLength);
    }
    let body_len = len - HEAD - 1;
    for &b in buf[HEAD..].iter().take(body_len) {
        match b {
            START => return Err(DecodeError::Truncated),
            END => return Err(DecodeError::BadLength),
            _ => {}
        }
    }
    match buf.get(len - 1) {
        None => Err(DecodeError::Incomplete),
        Some(&END) => {
            let body = &buf[HEAD..len - 1];
            let computed = crc16(body);
            if computed == crc {
                Ok((body, len))
            } else {
                Err(DecodeError::Crc {
                    expected: crc,
                    computed,
                })
            }
        }
        Some(_) => Err(DecodeError::NoEnd),
    }
}

fn message_from(cmd_no: u16, d: &[u8]) -> Result<Message, DecodeError> {
    let len_err = DecodeError::DataLength {
        cmd: cmd_no,
        len: d.len() as u16,
    };
    let exact = |n: usize| if d.len() == n { Ok(()) } else { Err(len_err) };
    let at_least = |n: usize| if d.len() >= n { Ok(()) } else { Err(len_err) };
    let result = || exact(1).map(|()| d[0]);
    let first = || d.first().copied().unwrap_or(0);
    Ok(match cmd_no {
        cmd::LL_INIT => {
            exact(1)?;
            if d[0] & !0x0E != 0 {
                return Err(DecodeError::FieldRange("hv reserved bits"));
            }
            Message::LlInit { hv: d[0] >> 1 }
        }
        cmd::LL_INIT_ACK => Message::LlInitAck { result: result()? },
        cmd::LL_CHANNEL_CONFIG => {
            at_least(1)?;
            let n_points = (d[0] & 0xF) + 1;
            let enable = d[0] & 0x80 != 0;
            exact(if enable {
                1 + 4 * usize::from(n_points)
            } else {
                1
            })?;
            let pulse = match enable {
                true => Pulse::decode_points(n_points, &d[1..])?,
                false => Pulse {
                    n_points,
                    ..Pulse::default()
                },
            };
            Message::LlChannelConfig(LlChannelConfig {
                enable,
                channel: (d[0] >> 5) & 3,
                connector: (d[0] >> 4) & 1,
                pulse,
            })
        }
        cmd::LL_CHANNEL_CONFIG_ACK => {
            at_least(2)?;
            Message::LlChannelConfigAck {
                result: d[0],
                channel: d[1] & 0xF,
            }
        }
        cmd::LL_STOP => exact(0).map(|()| Message::LlStop)?,
        cmd::LL_STOP_ACK => Message::LlStopAck { result: result()? },
        cmd::ML_INIT => Message::MlInit {
            stop_all_on_error: result()?,
        },
        cmd::ML_INIT_ACK => Message::MlInitAck { result: result()? },
        cmd::ML_UPDATE => Message::MlUpdate(ml_update_from(d).ok_or(len_err)??),
        cmd::ML_UPDATE_ACK => Message::MlUpdateAck { result: result()? },
        cmd::ML_STOP => exact(0).map(|()| Message::MlStop)?,
        cmd::ML_STOP_ACK => Message::MlStopAck { result: result()? },
        cmd::ML_GET_CURRENT_DATA => Message::MlGetCurrentData {
            selection: result()?,
        },
        cmd::ML_GET_CURRENT_DATA_ACK => {
            at_least(3)?;
            Message::MlGetCurrentDataAck {
                result: d[0],
                selection: d[1],
                status: d[2],
            }
        }
        cmd::GET_STIM_STATUS => exact(0).map(|()| Message::GetStimStatus)?,
        cmd::GET_STIM_STATUS_ACK => {
            at_least(3)?;
            Message::GetStimStatusAck {
                result: d[0],
                status: d[1],
                hv: d[2],
            }
        }
        cmd::GENERAL_ERROR => Message::GeneralError { code: first() },
        cmd::UNKNOWN_CMD => Message::UnknownCmd { code: first() },
        other => return Err(DecodeError::UnknownCommand(other)),
    })
}

/// Parse Ml_update data; `None` when the length does not fit the mask and point counts.
fn ml_update_from(d: &[u8]) -> Option<Result<MlUpdate, DecodeError>> {
    let (&enable, mut rest) = d.split_first()?;
    let mut u = MlUpdate {
        enable,
        ..MlUpdate::default()
    };
    for (i, c) in u.channels.iter_mut().enumerate() {
        if enable & (1 << i) == 0 {
            continue;
        }
        let [b0, b1, b2] = *rest.get(..3)? else {
            return None;
        };
        let n_points = (b0 >> 4) + 1;
        let pts = rest.get(3..3 + 4 * usize::from(n_points))?;
        let pulse = match Pulse::decode_points(n_points, pts) {
            Ok(p) => p,
            Err(e) => return Some(Err(e)),
        };
        *c = MlChannel {
            ramp: b0 & 0xF,
            period_code: u16::from_be_bytes([b1, b2 & 0xFE]) >> 1,
            double_accuracy: b2 & 1 == 1,
            pulse,
        };
        rest = &rest[3 + pts.len()..];
    }
    rest.is_empty().then_some(Ok(u))
}

/// The ScienceMode3 codec for a [`super::Scanner`].
pub struct Sm3;

impl FramedCodec for Sm3 {
    type Frame = Packet;
    fn decode(buf: &[u8]) -> Result<(Packet, usize), DecodeError> {
        Packet::decode(buf)
    }
}

#[cfg(test)]
mod tests;
