//! CDR (OMG XCDR1, little endian) encoding and decoding of the recording's ROS 2 messages.
//!
//! Owns the byte layout only: the 4-byte encapsulation header `00 01 00 00` (CDR_LE), then
//! every primitive aligned to its own size, with alignment counted from the end of the header
//! (as ROS 2, Foxglove and `mcap-ros2-support` do). Fixed arrays (`float32[4]`) have no length
//! prefix; sequences (`uint8[]`) have a `uint32` element count aligned to 4.
//!
//! Must not: know which message has which fields (that is [`super::messages`]), or allocate
//! while encoding once the caller's buffer has grown to the largest message.

use std::fmt;

/// The XCDR1 encapsulation header for little-endian plain CDR (`CDR_LE`).
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// Writes one CDR message into a caller-owned, reused buffer.
pub struct CdrWriter<'a> {
    buf: &'a mut Vec<u8>,
}

impl<'a> CdrWriter<'a> {
    /// Start a message: clears `buf` (keeping its capacity) and writes the header.
    pub fn new(buf: &'a mut Vec<u8>) -> Self {
        buf.clear();
        buf.extend_from_slice(&CDR_LE_HEADER);
        Self { buf }
    }

    /// Pad with zeros so that the next value starts at a multiple of `align` bytes after the
    /// header.
    #[inline]
    fn align(&mut self, align: usize) {
        let pos = self.buf.len() - CDR_LE_HEADER.len();
        let pad = (align - pos % align) % align;
        for _ in 0..pad {
            self.buf.push(0);
        }
    }

    /// Append a primitive of `N` bytes, aligned to `N`.
    #[inline]
    fn put_aligned<const N: usize>(&mut self, le_bytes: [u8; N]) {
        self.align(N);
        self.buf.extend_from_slice(&le_bytes);
    }

    /// Append raw bytes without alignment (the body of a `uint8[]`).
    #[inline]
    fn put_bytes(&mut self, bytes: &[u8]) {
        self.buf.extend_from_slice(bytes);
    }

    /// Bytes written so far, header included.
    #[must_use]
    pub fn len(&self) -> usize {
        self.buf.len()
    }

    /// True when only the header was written.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.buf.len() == CDR_LE_HEADER.len()
    }
}

/// Why a CDR message could not be decoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CdrError {
    /// The message does not start with the `CDR_LE` encapsulation header.
    BadHeader([u8; 4]),
    /// The message ends before the field at byte `at` (of `need` bytes).
    Truncated {
        /// Offset of the field (after the header).
        at: usize,
        /// Bytes the field needs.
        need: usize,
    },
    /// A sequence claims more elements than the message has bytes.
    BadLength {
        /// Offset of the length (after the header).
        at: usize,
        /// The claimed element count.
        len: u32,
    },
    /// A `bool` byte that is neither 0 nor 1.
    BadBool {
        /// Offset of the byte (after the header).
        at: usize,
    },
}

impl fmt::Display for CdrError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CdrError::BadHeader(h) => write!(
                f,
                "the message does not start with the CDR little-endian header 00 01 00 00 (found {:02x} {:02x} {:02x} {:02x})",
                h[0], h[1], h[2], h[3]
            ),
            CdrError::Truncated { at, need } => write!(
                f,
                "the message ends before its field at byte {at} ({need} bytes needed)"
            ),
            CdrError::BadLength { at, len } => write!(
                f,
                "the sequence length {len} at byte {at} is longer than the message"
            ),
            CdrError::BadBool { at } => write!(f, "the bool at byte {at} is neither 0 nor 1"),
        }
    }
}

impl std::error::Error for CdrError {}

/// Reads one CDR message written by [`CdrWriter`] (or any XCDR1 little-endian writer).
pub struct CdrReader<'a> {
    body: &'a [u8],
    pos: usize,
}

impl<'a> CdrReader<'a> {
    /// Check the header and start reading after it.
    pub fn new(msg: &'a [u8]) -> Result<Self, CdrError> {
        let mut h = [0u8; 4];
        let n = msg.len().min(4);
        h[..n].copy_from_slice(&msg[..n]);
        if msg.len() < 4 || h != CDR_LE_HEADER {
            return Err(CdrError::BadHeader(h));
        }
        Ok(Self {
            body: &msg[4..],
            pos: 0,
        })
    }

    #[inline]
    fn take(&mut self, align: usize, n: usize) -> Result<&'a [u8], CdrError> {
        let start = self.pos.div_ceil(align) * align;
        let end = start + n;
        if end > self.body.len() {
            return Err(CdrError::Truncated { at: start, need: n });
        }
        self.pos = end;
        Ok(&self.body[start..end])
    }

    #[inline]
    fn get_aligned<const N: usize>(&mut self) -> Result<[u8; N], CdrError> {
        let s = self.take(N, N)?;
        let mut a = [0u8; N];
        a.copy_from_slice(s);
        Ok(a)
    }

    /// Bytes not yet read (trailing padding is allowed after the last field).
    #[must_use]
    pub fn remaining(&self) -> usize {
        self.body.len() - self.pos
    }
}

/// A field type that has a ROS 2 `.msg` spelling and a CDR encoding.
pub trait CdrField: Sized {
    /// The type as written in a ROS 2 `.msg` file (`uint64`, `float32[4]`, `uint8[]`).
    const ROS_TYPE: &'static str;
    /// Append the value.
    fn put(&self, w: &mut CdrWriter<'_>);
    /// Read the value.
    fn get(r: &mut CdrReader<'_>) -> Result<Self, CdrError>;
}

macro_rules! primitive {
    ($t:ty, $ros:literal) => {
        impl CdrField for $t {
            const ROS_TYPE: &'static str = $ros;
            #[inline(always)]
            fn put(&self, w: &mut CdrWriter<'_>) {
                w.put_aligned(self.to_le_bytes());
            }
            #[inline]
            fn get(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
                Ok(<$t>::from_le_bytes(r.get_aligned()?))
            }
        }
    };
}

primitive!(u8, "uint8");
primitive!(u16, "uint16");
primitive!(u32, "uint32");
primitive!(u64, "uint64");
primitive!(i32, "int32");
primitive!(i64, "int64");
primitive!(f32, "float32");
primitive!(f64, "float64");

impl CdrField for bool {
    const ROS_TYPE: &'static str = "bool";
    #[inline]
    fn put(&self, w: &mut CdrWriter<'_>) {
        w.put_aligned([u8::from(*self)]);
    }
    fn get(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        let at = r.pos;
        match r.get_aligned::<1>()? {
            [0] => Ok(false),
            [1] => Ok(true),
            _ => Err(CdrError::BadBool { at }),
        }
    }
}

/// `float32[4]`: the per-channel-slot arrays of `/fesd/state` (`MAX_CHANNELS` = 4).
impl CdrField for [f32; 4] {
    const ROS_TYPE: &'static str = "float32[4]";
    #[inline(always)]
    fn put(&self, w: &mut CdrWriter<'_>) {
        for v in self {
            v.put(w);
        }
    }
    fn get(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        Ok([f32::get(r)?, f32::get(r)?, f32::get(r)?, f32::get(r)?])
    }
}

/// `uint8[]`: raw stimulator frame bytes. Decoding allocates; encoding does not.
impl CdrField for Vec<u8> {
    const ROS_TYPE: &'static str = "uint8[]";
    fn put(&self, w: &mut CdrWriter<'_>) {
        put_byte_seq(w, self);
    }
    fn get(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        let at = r.pos;
        let len = u32::get(r)?;
        if len as usize > r.remaining() {
            return Err(CdrError::BadLength { at, len });
        }
        Ok(r.take(1, len as usize)?.to_vec())
    }
}

/// Append `bytes` as a `uint8[]` (count, then the bytes), without building a `Vec`.
pub fn put_byte_seq(w: &mut CdrWriter<'_>, bytes: &[u8]) {
    (bytes.len() as u32).put(w);
    w.put_bytes(bytes);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn alignment_counts_from_the_end_of_the_header() {
        let mut buf = Vec::new();
        let mut w = CdrWriter::new(&mut buf);
        1u8.put(&mut w);
        2u64.put(&mut w);
        3u8.put(&mut w);
        4u32.put(&mut w);
        assert_eq!(
            buf,
            [
                0, 1, 0, 0, // header
                1, 0, 0, 0, 0, 0, 0, 0, // u8 + 7 padding (aligned after the header)
                2, 0, 0, 0, 0, 0, 0, 0, // u64
                3, 0, 0, 0, // u8 + 3 padding
                4, 0, 0, 0 // u32
            ]
        );
    }

    #[test]
    fn values_round_trip() {
        let mut buf = Vec::new();
        let mut w = CdrWriter::new(&mut buf);
        true.put(&mut w);
        (-1.5f64).put(&mut w);
        [1.0f32, 2.0, f32::NAN, 4.0].put(&mut w);
        vec![7u8, 8, 9].put(&mut w);
        u16::MAX.put(&mut w);
        let mut r = CdrReader::new(&buf).expect("header written above");
        assert!(bool::get(&mut r).expect("bool"));
        assert_eq!(f64::get(&mut r).expect("f64"), -1.5);
        let a = <[f32; 4]>::get(&mut r).expect("array");
        assert_eq!((a[0], a[1], a[3]), (1.0, 2.0, 4.0));
        assert!(a[2].is_nan());
        assert_eq!(Vec::<u8>::get(&mut r).expect("seq"), vec![7, 8, 9]);
        assert_eq!(u16::get(&mut r).expect("u16"), u16::MAX);
        assert_eq!(r.remaining(), 0);
    }

    #[test]
    fn reader_rejects_a_wrong_header() {
        assert_eq!(
            CdrReader::new(&[0, 0, 0, 0, 1]).err(),
            Some(CdrError::BadHeader([0, 0, 0, 0]))
        );
        assert!(matches!(
            CdrReader::new(&[0, 1]),
            Err(CdrError::BadHeader(_))
        ));
    }

    #[test]
    fn reader_reports_truncation_and_bad_lengths() {
        let mut buf = Vec::new();
        let mut w = CdrWriter::new(&mut buf);
        7u32.put(&mut w);
        let mut r = CdrReader::new(&buf).expect("header");
        assert_eq!(u32::get(&mut r).expect("u32"), 7);
        assert_eq!(
            u64::get(&mut r).err(),
            Some(CdrError::Truncated { at: 8, need: 8 })
        );
        // a sequence claiming 1000 bytes in a 4-byte body
        let mut buf = Vec::new();
        let mut w = CdrWriter::new(&mut buf);
        1000u32.put(&mut w);
        let mut r = CdrReader::new(&buf).expect("header");
        assert_eq!(
            Vec::<u8>::get(&mut r).err(),
            Some(CdrError::BadLength { at: 0, len: 1000 })
        );
    }

    #[test]
    fn encoding_reuses_the_buffer() {
        let mut buf = Vec::with_capacity(64);
        let ptr = buf.as_ptr();
        for i in 0..10u64 {
            let mut w = CdrWriter::new(&mut buf);
            i.put(&mut w);
            1.0f64.put(&mut w);
        }
        assert_eq!(buf.as_ptr(), ptr);
        assert_eq!(buf.len(), 4 + 16);
    }
}
