//! CRC-8/SMBUS (ScienceMode2) and CRC-16/XMODEM (ScienceMode3), devices.md §2.1, §3.1, §7.1.
//!
//! Table-driven; each table is generated at compile time from its polynomial, so no table is
//! copied from anywhere. The tests recompute both CRCs bitwise (a route sharing no code with
//! the tables) and check the catalogue check values over `"123456789"`.

/// CRC-8 polynomial of ScienceMode2 (x⁸ + x² + x + 1), devices.md §2.1.
pub const CRC8_POLY: u8 = 0x07;
/// CRC-16 polynomial of ScienceMode3 (x¹⁶ + x¹² + x⁵ + 1), devices.md §3.1.
pub const CRC16_POLY: u16 = 0x1021;

const fn crc8_table() -> [u8; 256] {
    let mut t = [0u8; 256];
    let mut i = 0;
    while i < 256 {
        let mut c = i as u8;
        let mut b = 0;
        while b < 8 {
            c = if c & 0x80 != 0 {
                (c << 1) ^ CRC8_POLY
            } else {
                c << 1
            };
            b += 1;
        }
        t[i] = c;
        i += 1;
    }
    t
}

const fn crc16_table() -> [u16; 256] {
    let mut t = [0u16; 256];
    let mut i = 0;
    while i < 256 {
        let mut c = (i as u16) << 8;
        let mut b = 0;
        while b < 8 {
            c = if c & 0x8000 != 0 {
                (c << 1) ^ CRC16_POLY
            } else {
                c << 1
            };
            b += 1;
        }
        t[i] = c;
        i += 1;
    }
    t
}

static CRC8_TABLE: [u8; 256] = crc8_table();
static CRC16_TABLE: [u16; 256] = crc16_table();

/// CRC-8/SMBUS: poly 07, init 00, no reflection, xorout 00.
#[must_use]
pub fn crc8(bytes: &[u8]) -> u8 {
    bytes
        .iter()
        .fold(0u8, |c, &b| CRC8_TABLE[usize::from(c ^ b)])
}

/// CRC-16/XMODEM: poly 1021, init 0000, no reflection, xorout 0000.
#[must_use]
pub fn crc16(bytes: &[u8]) -> u16 {
    bytes.iter().fold(0u16, |c, &b| {
        (c << 8) ^ CRC16_TABLE[usize::from((c >> 8) as u8 ^ b)]
    })
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// Bitwise CRC-8, written from the definition (shares nothing with the table).
    pub(crate) fn crc8_bitwise(bytes: &[u8]) -> u8 {
        let mut reg: u16 = 0;
        for &byte in bytes {
            for bit in (0..8).rev() {
                let top = (reg >> 7) & 1;
                let inb = u16::from((byte >> bit) & 1);
                reg = (reg << 1) & 0xFF;
                if top ^ inb == 1 {
                    reg ^= 0x07;
                }
            }
        }
        reg as u8
    }

    /// Bitwise CRC-16/XMODEM, written from the definition.
    pub(crate) fn crc16_bitwise(bytes: &[u8]) -> u16 {
        let mut reg: u32 = 0;
        for &byte in bytes {
            for bit in (0..8).rev() {
                let top = (reg >> 15) & 1;
                let inb = u32::from((byte >> bit) & 1);
                reg = (reg << 1) & 0xFFFF;
                if top ^ inb == 1 {
                    reg ^= 0x1021;
                }
            }
        }
        reg as u16
    }

    #[test]
    fn check_values_match_the_catalogue() {
        assert_eq!(crc8(b"123456789"), 0xF4);
        assert_eq!(crc16(b"123456789"), 0x31C3);
        assert_eq!(crc8_bitwise(b"123456789"), 0xF4);
        assert_eq!(crc16_bitwise(b"123456789"), 0x31C3);
    }

    #[test]
    fn table_and_bitwise_agree_on_seeded_inputs() {
        let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
        let mut buf = [0u8; 80];
        for n in 0..2000 {
            for b in buf.iter_mut() {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                *b = x as u8;
            }
            let s = &buf[..n % buf.len()];
            assert_eq!(crc8(s), crc8_bitwise(s));
            assert_eq!(crc16(s), crc16_bitwise(s));
        }
    }
}
