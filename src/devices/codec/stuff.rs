//! Byte stuffing shared by ScienceMode2 and 3 (devices.md §2.1, §3.1): inside a frame's
//! payload each `F0`, `0F` and `81` becomes `81, b XOR 55`, so the only raw `F0` starts a
//! frame and the only raw `0F` ends it.

use super::EncodeError;

/// Frame start byte.
pub const START: u8 = 0xF0;
/// Frame end byte.
pub const END: u8 = 0x0F;
/// Stuffing prefix.
pub const ESC: u8 = 0x81;
/// Stuffing key (the escaped byte is `b XOR KEY`).
pub const KEY: u8 = 0x55;

/// True for the bytes that must be escaped in a payload.
#[must_use]
pub const fn needs_escape(b: u8) -> bool {
    matches!(b, START | END | ESC)
}

/// Number of bytes `src` takes once stuffed.
#[must_use]
pub fn stuffed_len(src: &[u8]) -> usize {
    src.iter()
        .map(|&b| if needs_escape(b) { 2 } else { 1 })
        .sum()
}

/// Stuff `src` into `out`; returns the bytes written.
pub fn stuff_into(src: &[u8], out: &mut [u8]) -> Result<usize, EncodeError> {
    let mut n = 0;
    for &b in src {
        if needs_escape(b) {
            let dst = out.get_mut(n..n + 2).ok_or(EncodeError::BufferTooSmall)?;
            dst[0] = ESC;
            dst[1] = b ^ KEY;
            n += 2;
        } else {
            *out.get_mut(n).ok_or(EncodeError::BufferTooSmall)? = b;
            n += 1;
        }
    }
    Ok(n)
}

/// Why stuffed bytes could not be unstuffed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UnstuffError {
    /// The bytes end with a lone `81`.
    TrailingEscape,
    /// More unstuffed bytes than `out` holds.
    TooLong,
}

/// Unstuff `src` into `out`; returns the bytes written.
pub fn unstuff_into(src: &[u8], out: &mut [u8]) -> Result<usize, UnstuffError> {
    let mut n = 0;
    let mut i = 0;
    while i < src.len() {
        let b = if src[i] == ESC {
            // Any `81 b` unstuffs to `b XOR 55` (devices.md §2.7): only a trailing `81` is an
            // error, so a device that escapes more than the PDF says is still understood.
            let e = *src.get(i + 1).ok_or(UnstuffError::TrailingEscape)? ^ KEY;
            i += 2;
            e
        } else {
            i += 1;
            src[i - 1]
        };
        *out.get_mut(n).ok_or(UnstuffError::TooLong)? = b;
        n += 1;
    }
    Ok(n)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_byte_value_round_trips_and_hides_the_markers() {
        let all: [u8; 256] = core::array::from_fn(|i| i as u8);
        let mut st = [0u8; 512];
        let n = stuff_into(&all, &mut st).expect("fits");
        assert_eq!(n, 256 + 3);
        assert_eq!(n, stuffed_len(&all));
        assert!(!st[..n].contains(&START));
        assert!(!st[..n].contains(&END));
        let mut back = [0u8; 256];
        let m = unstuff_into(&st[..n], &mut back).expect("valid");
        assert_eq!(&back[..m], &all[..]);
    }

    #[test]
    fn f0_becomes_81_a5_and_a_trailing_escape_is_refused() {
        let mut st = [0u8; 4];
        assert_eq!(stuff_into(&[0xF0], &mut st), Ok(2));
        assert_eq!(st[..2], [0x81, 0xA5]);
        let mut out = [0u8; 4];
        assert_eq!(
            unstuff_into(&[0x81], &mut out),
            Err(UnstuffError::TrailingEscape)
        );
        assert_eq!(unstuff_into(&[0x81, 0x00], &mut out), Ok(1));
        assert_eq!(out[0], 0x55);
        assert_eq!(
            stuff_into(&[1, 2, 3], &mut st[..2]),
            Err(EncodeError::BufferTooSmall)
        );
    }
}
