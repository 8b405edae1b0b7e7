//! The CRC-16 of Dynamixel Protocol 2.0: polynomial 0x8005, initial value 0, no reflection, no
//! final xor (the e-Manual's `update_crc`; CRC-16/UMTS in the catalogue, check value 0xFEE8).

/// The byte-wise table for polynomial 0x8005, built at compile time.
const TABLE: [u16; 256] = {
    let mut t = [0u16; 256];
    let mut i = 0;
    while i < 256 {
        let mut c = (i as u16) << 8;
        let mut k = 0;
        while k < 8 {
            c = if c & 0x8000 != 0 {
                (c << 1) ^ 0x8005
            } else {
                c << 1
            };
            k += 1;
        }
        t[i] = c;
        i += 1;
    }
    t
};

/// The CRC of `bytes`, continuing from `crc` (0 for a new packet).
pub fn update(mut crc: u16, bytes: &[u8]) -> u16 {
    for &b in bytes {
        let i = ((crc >> 8) as u8 ^ b) as usize;
        crc = (crc << 8) ^ TABLE[i];
    }
    crc
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn catalogue_check_value() {
        assert_eq!(update(0, b"123456789"), 0xFEE8);
    }

    #[test]
    fn emanual_ping_example() {
        // e-Manual, Protocol 2.0 ping example: FF FF FD 00 01 03 00 01 | CRC 19 4E.
        let body = [0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x03, 0x00, 0x01];
        assert_eq!(update(0, &body), 0x4E19);
    }

    #[test]
    fn continues_across_chunks() {
        let a = update(0, b"12345");
        assert_eq!(update(a, b"6789"), 0xFEE8);
    }
}
