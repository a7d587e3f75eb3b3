//! Pure codecs of the stimulator protocols (devices.md §1–§3): fields ⇄ bytes, nothing else.
//!
//! * [`sm1`] — ScienceMode 1 (RehaStim): bit-packed commands, additive checks, one-byte acks;
//! * [`sm2`] — ScienceMode2 (RehaStim2): `F0 … 0F` frames, byte stuffing, CRC-8, packet
//!   numbers that skip the five ambiguous values;
//! * [`sm3`] — ScienceMode3 mid and low level (RehaMove3), reused for the ScienceMode4 P24:
//!   `F0 … 0F` frames with a 16-bit length and CRC-16;
//! * [`crc`] — the two CRCs, table-driven with tables generated at compile time.
//!
//! Invariants: no I/O, no allocation, no panic on any input. Encoders write into a caller's
//! buffer (`encode_into(&mut [u8]) -> Result<usize, _>`) and check every field against its
//! protocol range first; decoders take a byte slice and return typed values or a typed reason.
//! Each protocol's encoder and decoder are written independently, and the tests cross-check
//! them against the byte vectors of devices.md §7 and against a bitwise CRC.

pub mod crc;
pub mod sm1;
pub mod sm2;
pub mod sm3;
mod stuff;

/// Why a command could not be encoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum EncodeError {
    /// The output buffer is too small for the frame.
    #[error("output buffer too small")]
    BufferTooSmall,
    /// A field is outside its protocol range.
    #[error("field {0} is outside its protocol range")]
    FieldRange(&'static str),
    /// The frame would exceed the protocol's length limit.
    #[error("frame too long for the protocol")]
    TooLong,
}

/// Why received bytes are not a valid frame (ScienceMode2 and 3). Every variant but
/// [`DecodeError::Incomplete`] is counted and logged by the driver, and the bytes are never
/// acted on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    /// More bytes are needed to decide.
    #[error("incomplete frame")]
    Incomplete,
    /// The bytes do not start with the frame start `F0`.
    #[error("no frame start")]
    NoStart,
    /// A header byte that must be `81` is not.
    #[error("missing 81 in the header")]
    MissingEscape,
    /// The length field is outside the protocol range, or the end byte is not where it says.
    #[error("bad length")]
    BadLength,
    /// A new frame start inside the payload: the frame was cut short.
    #[error("frame cut short by a new start byte")]
    Truncated,
    /// No `0F` where the frame must end.
    #[error("no end byte")]
    NoEnd,
    /// The checksum does not match the payload.
    #[error("checksum mismatch (frame says {expected:#06x}, payload gives {computed:#06x})")]
    Crc {
        /// The checksum the frame carries.
        expected: u16,
        /// The checksum computed over the received payload.
        computed: u16,
    },
    /// The payload ends with a lone `81`.
    #[error("payload ends with an escape byte")]
    TrailingEscape,
    /// A command number this codec does not know.
    #[error("unknown command {0}")]
    UnknownCommand(u16),
    /// The data length does not fit the command.
    #[error("data length {len} does not fit command {cmd}")]
    DataLength {
        /// Command number.
        cmd: u16,
        /// Data bytes received.
        len: u16,
    },
    /// A field is outside its protocol range.
    #[error("field {0} is outside its protocol range")]
    FieldRange(&'static str),
}

/// A codec whose frames start with `F0` (ScienceMode2 and 3), for [`Scanner`].
pub trait FramedCodec {
    /// A decoded frame.
    type Frame;
    /// Decode the frame at the start of `buf` (which starts with `F0`); returns it and the
    /// number of bytes it took.
    fn decode(buf: &[u8]) -> Result<(Self::Frame, usize), DecodeError>;
}

/// Capacity of a [`Scanner`]'s receive buffer [bytes]: two of the longest SM3 frames.
pub const SCANNER_CAPACITY: usize = 2 * sm3::FRAME_MAX;

/// Splits a byte stream into frames (devices.md §2.7): skips to `F0`, decodes, and on any
/// failure counts it and resumes after that `F0`. Fixed capacity; no allocation.
pub struct Scanner<C: FramedCodec> {
    buf: [u8; SCANNER_CAPACITY],
    len: usize,
    /// Bytes skipped because no frame started there.
    pub skipped_bytes: u64,
    /// Bytes dropped because the buffer overflowed.
    pub overflow_bytes: u64,
    /// Frames rejected (every [`DecodeError`] but `Incomplete`).
    pub rejected: u64,
    _codec: core::marker::PhantomData<C>,
}

impl<C: FramedCodec> Default for Scanner<C> {
    fn default() -> Self {
        Self {
            buf: [0; SCANNER_CAPACITY],
            len: 0,
            skipped_bytes: 0,
            overflow_bytes: 0,
            rejected: 0,
            _codec: core::marker::PhantomData,
        }
    }
}

impl<C: FramedCodec> Scanner<C> {
    /// Free space for the next read.
    pub fn spare(&mut self) -> &mut [u8] {
        &mut self.buf[self.len..]
    }

    /// Mark `n` bytes of [`Scanner::spare`] as received.
    pub fn commit(&mut self, n: usize) {
        self.len = (self.len + n).min(SCANNER_CAPACITY);
    }

    /// Append `bytes` (what does not fit drops the oldest buffered bytes, counted).
    pub fn push(&mut self, bytes: &[u8]) {
        for chunk in bytes.chunks(SCANNER_CAPACITY) {
            let free = SCANNER_CAPACITY - self.len;
            if chunk.len() > free {
                let drop = chunk.len() - free;
                self.consume(drop);
                self.overflow_bytes += drop as u64;
            }
            self.buf[self.len..self.len + chunk.len()].copy_from_slice(chunk);
            self.len += chunk.len();
        }
    }

    /// Bytes buffered and not yet decided.
    #[must_use]
    pub fn pending(&self) -> &[u8] {
        &self.buf[..self.len]
    }

    fn consume(&mut self, n: usize) {
        let n = n.min(self.len);
        self.buf.copy_within(n..self.len, 0);
        self.len -= n;
    }

    /// The next frame or rejection; `None` when more bytes are needed. On a rejection the
    /// bytes are dropped up to the next `F0` after the rejected one, so a caller sees them
    /// (for the log) through [`Scanner::pending`] before calling again.
    pub fn next_frame(&mut self) -> Option<Result<C::Frame, DecodeError>> {
        let start = self.buf[..self.len].iter().position(|&b| b == stuff::START);
        let Some(start) = start else {
            self.skipped_bytes += self.len as u64;
            self.len = 0;
            return None;
        };
        if start > 0 {
            self.skipped_bytes += start as u64;
            self.consume(start);
        }
        match C::decode(&self.buf[..self.len]) {
            Ok((frame, used)) => {
                self.consume(used);
                Some(Ok(frame))
            }
            Err(DecodeError::Incomplete) if self.len < SCANNER_CAPACITY => None,
            Err(e) => {
                self.rejected += 1;
                self.consume(1);
                Some(Err(e))
            }
        }
    }
}
