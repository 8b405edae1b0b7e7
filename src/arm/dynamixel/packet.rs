//! Protocol 2.0 packets: `FF FF FD 00 | ID | LEN_L LEN_H | INST | PARAMS… | CRC_L CRC_H`, where
//! LEN counts INST, the (stuffed) parameters and the CRC, and a status packet is instruction
//! 0x55 with an error byte before its parameters. Inside INST..PARAMS every `FF FF FD` is sent
//! as `FF FF FD FD` (byte stuffing), so a header never appears in a payload.
//!
//! [`Decoder`] takes bytes as they arrive, in any chunks, and yields frames; garbage, a false
//! header, a bad length or a bad CRC cost at most the bytes involved and never a panic (the
//! decoder is fuzzed in the tests below and in tests/dynamixel.rs).

use super::crc;

/// The four header bytes.
pub const HEADER: [u8; 4] = [0xFF, 0xFF, 0xFD, 0x00];
/// The broadcast ID: every servo obeys, none answers (except to ping, sync and bulk reads).
pub const BROADCAST: u8 = 0xFE;
/// The longest packet ROBOTIS's SDK sends or accepts (bytes, header to CRC).
pub const MAX_PACKET: usize = 1024;

/// Instruction codes (e-Manual, Protocol 2.0 §2.2).
pub mod inst {
    /// Ping: the servo answers with its model number and firmware version.
    pub const PING: u8 = 0x01;
    /// Read: address (2 B), length (2 B).
    pub const READ: u8 = 0x02;
    /// Write: address (2 B), data.
    pub const WRITE: u8 = 0x03;
    /// Registered write (applied at Action).
    pub const REG_WRITE: u8 = 0x04;
    /// Apply registered writes.
    pub const ACTION: u8 = 0x05;
    /// Factory reset.
    pub const FACTORY_RESET: u8 = 0x06;
    /// Reboot (clears a hardware error; torque comes back off).
    pub const REBOOT: u8 = 0x08;
    /// Clear the multi-turn count.
    pub const CLEAR: u8 = 0x10;
    /// The status packet's instruction byte.
    pub const STATUS: u8 = 0x55;
    /// Sync read: address (2 B), length (2 B), IDs.
    pub const SYNC_READ: u8 = 0x82;
    /// Sync write: address (2 B), length (2 B), then ID + data per servo.
    pub const SYNC_WRITE: u8 = 0x83;
    /// Bulk read: ID, address (2 B), length (2 B) per servo.
    pub const BULK_READ: u8 = 0x92;
    /// Bulk write: ID, address (2 B), length (2 B), data per servo.
    pub const BULK_WRITE: u8 = 0x93;
}

/// The result codes in the low 7 bits of a status packet's error byte.
pub mod result {
    /// Failed to process the instruction.
    pub const RESULT_FAIL: u8 = 0x01;
    /// Undefined instruction, or Action without a Reg Write.
    pub const INSTRUCTION: u8 = 0x02;
    /// The packet's CRC does not match.
    pub const CRC: u8 = 0x03;
    /// Data out of range for the address.
    pub const DATA_RANGE: u8 = 0x04;
    /// Data shorter than the address's length.
    pub const DATA_LENGTH: u8 = 0x05;
    /// Data outside the limits the control table sets.
    pub const DATA_LIMIT: u8 = 0x06;
    /// Read-only address, undefined address, or EEPROM written with torque on.
    pub const ACCESS: u8 = 0x07;
    /// Bit 7: the servo has a hardware error (read Hardware Error Status).
    pub const ALERT: u8 = 0x80;
}

/// What a status packet's result code means, in words.
pub fn result_text(code: u8) -> &'static str {
    match code & 0x7F {
        0 => "ok",
        result::RESULT_FAIL => "the servo failed to process the instruction",
        result::INSTRUCTION => "undefined instruction",
        result::CRC => "the servo saw a bad CRC",
        result::DATA_RANGE => "data out of range",
        result::DATA_LENGTH => "data too short",
        result::DATA_LIMIT => "data outside the servo's limits",
        result::ACCESS => "access error (read-only address, or EEPROM written with torque on)",
        _ => "unknown result code",
    }
}

/// One decoded packet: the ID, the instruction byte and what follows it, unstuffed (for a
/// status packet, `payload[0]` is the error byte).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Frame {
    /// Servo ID (0xFE = broadcast).
    pub id: u8,
    /// Instruction byte (0x55 for status).
    pub instruction: u8,
    /// Parameters (unstuffed).
    pub payload: Vec<u8>,
}

impl Frame {
    /// For a status packet: the error byte and the parameters.
    pub fn status(&self) -> Option<(u8, &[u8])> {
        if self.instruction != inst::STATUS {
            return None;
        }
        let (&err, params) = self.payload.split_first()?;
        Some((err, params))
    }
}

/// Encodes a packet (the payload is stuffed here). Fails only when it would exceed
/// [`MAX_PACKET`].
pub fn encode(id: u8, instruction: u8, payload: &[u8]) -> Result<Vec<u8>, FrameError> {
    let mut body = Vec::with_capacity(payload.len() + 4);
    body.push(instruction);
    // Stuffing: after every FF FF FD in INST..PARAMS, an extra FD.
    for &b in payload {
        body.push(b);
        let n = body.len();
        if n >= 3 && body[n - 3..] == [0xFF, 0xFF, 0xFD] {
            body.push(0xFD);
        }
    }
    let len = body.len() + 2;
    if len + 7 > MAX_PACKET {
        return Err(FrameError::TooLong(len + 7));
    }
    let mut out = Vec::with_capacity(len + 7);
    out.extend_from_slice(&HEADER);
    out.push(id);
    out.extend_from_slice(&(len as u16).to_le_bytes());
    out.extend_from_slice(&body);
    let c = crc::update(0, &out);
    out.extend_from_slice(&c.to_le_bytes());
    Ok(out)
}

/// Encodes a status packet.
pub fn encode_status(id: u8, error: u8, params: &[u8]) -> Result<Vec<u8>, FrameError> {
    let mut p = Vec::with_capacity(params.len() + 1);
    p.push(error);
    p.extend_from_slice(params);
    encode(id, inst::STATUS, &p)
}

/// Removes byte stuffing: `FF FF FD FD` → `FF FF FD`, the window starting afresh after each
/// sequence (the inverse of [`encode`]'s stuffing, as the SDK's `removeStuffing`).
fn unstuff(stuffed: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(stuffed.len());
    let mut i = 0;
    while i < stuffed.len() {
        if stuffed[i..].starts_with(&[0xFF, 0xFF, 0xFD, 0xFD]) {
            out.extend_from_slice(&[0xFF, 0xFF, 0xFD]);
            i += 4;
        } else {
            out.push(stuffed[i]);
            i += 1;
        }
    }
    out
}

/// Why bytes on the line were not a packet.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum FrameError {
    /// The length field is impossible (under 3, or the packet would exceed [`MAX_PACKET`]).
    BadLength(u16),
    /// A packet to send would be this many bytes, over [`MAX_PACKET`].
    TooLong(usize),
    /// The CRC does not match: the packet's ID, as read, and the two CRCs.
    BadCrc {
        /// The ID byte as it arrived (it may itself be corrupt).
        id: u8,
        /// What the packet carried.
        got: u16,
        /// What its bytes add up to.
        want: u16,
    },
}

impl std::fmt::Display for FrameError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            FrameError::BadLength(n) => write!(
                f,
                "a packet with length field {n} (must be 3..={})",
                MAX_PACKET - 7
            ),
            FrameError::TooLong(n) => write!(
                f,
                "a packet of {n} bytes is longer than the protocol's {MAX_PACKET}"
            ),
            FrameError::BadCrc { id, got, want } => {
                write!(
                    f,
                    "a packet for ID {id} with CRC {got:#06x}, its bytes give {want:#06x}"
                )
            }
        }
    }
}

/// A streaming packet decoder: feed it bytes with [`Decoder::push`], take frames with
/// [`Decoder::next_frame`]. It holds at most one packet's worth of bytes beyond what it has
/// decoded, so a stream of garbage cannot grow it.
#[derive(Debug, Default)]
pub struct Decoder {
    buf: Vec<u8>,
    /// Bytes thrown away because they were not part of any packet.
    pub discarded: u64,
}

impl Decoder {
    /// A new, empty decoder.
    pub fn new() -> Decoder {
        Decoder::default()
    }

    /// Adds bytes from the line.
    pub fn push(&mut self, bytes: &[u8]) {
        self.buf.extend_from_slice(bytes);
        // Never hold more than two packets' worth: beyond that it is garbage nobody framed.
        if self.buf.len() > 2 * MAX_PACKET {
            let cut = self.buf.len() - MAX_PACKET;
            self.buf.drain(..cut);
            self.discarded += cut as u64;
        }
    }

    /// Forgets everything buffered (after a timeout, so that a half packet from before does
    /// not swallow the start of the next answer).
    pub fn clear(&mut self) {
        self.discarded += self.buf.len() as u64;
        self.buf.clear();
    }

    /// Bytes held that are not yet a whole packet.
    pub fn pending(&self) -> usize {
        self.buf.len()
    }

    /// The next whole frame, `Some(Err)` for bytes that looked like a packet and were not, or
    /// `None` until more bytes arrive.
    pub fn next_frame(&mut self) -> Option<Result<Frame, FrameError>> {
        loop {
            // Find the header (FF FF FD 00; FF FF FD FD is stuffing, not a header).
            let start = match self.buf.windows(4).position(|w| w == HEADER) {
                Some(s) => s,
                None => {
                    // Keep the longest tail that could be the start of a header.
                    let n = self.buf.len();
                    let keep = (1..=n.min(3))
                        .rev()
                        .find(|&k| HEADER.starts_with(&self.buf[n - k..]))
                        .unwrap_or(0);
                    self.buf.drain(..n - keep);
                    self.discarded += (n - keep) as u64;
                    return None;
                }
            };
            if start > 0 {
                self.buf.drain(..start);
                self.discarded += start as u64;
            }
            if self.buf.len() < 7 {
                return None;
            }
            let len = u16::from_le_bytes([self.buf[5], self.buf[6]]);
            if len < 3 || len as usize + 7 > MAX_PACKET {
                // Not a packet: skip this header and look again.
                self.buf.drain(..4);
                self.discarded += 4;
                return Some(Err(FrameError::BadLength(len)));
            }
            let total = len as usize + 7;
            if self.buf.len() < total {
                return None;
            }
            let got = u16::from_le_bytes([self.buf[total - 2], self.buf[total - 1]]);
            let want = crc::update(0, &self.buf[..total - 2]);
            if got != want {
                let id = self.buf[4];
                // A false header (or a corrupt packet): resynchronise just after its start.
                self.buf.drain(..1);
                self.discarded += 1;
                return Some(Err(FrameError::BadCrc { id, got, want }));
            }
            let body = unstuff(&self.buf[7..total - 2]);
            let id = self.buf[4];
            self.buf.drain(..total);
            let Some((&instruction, payload)) = body.split_first() else {
                continue;
            };
            return Some(Ok(Frame {
                id,
                instruction,
                payload: payload.to_vec(),
            }));
        }
    }
}

/// A request a servo can be sent, parsed from an instruction frame.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Request {
    /// Ping.
    Ping,
    /// Read `len` bytes at `addr`.
    Read {
        /// Address.
        addr: u16,
        /// Length (bytes).
        len: u16,
    },
    /// Write `data` at `addr` (now, or at Action when `registered`).
    Write {
        /// Address.
        addr: u16,
        /// Bytes.
        data: Vec<u8>,
        /// A Reg Write.
        registered: bool,
    },
    /// Apply registered writes.
    Action,
    /// Reboot.
    Reboot,
    /// Factory reset (the parameter says what to keep).
    FactoryReset,
    /// Sync read of `len` bytes at `addr` from `ids`, answered in that order.
    SyncRead {
        /// Address.
        addr: u16,
        /// Length (bytes).
        len: u16,
        /// The servos, in answer order.
        ids: Vec<u8>,
    },
    /// Sync write of `len` bytes at `addr`, one data block per ID.
    SyncWrite {
        /// Address.
        addr: u16,
        /// (ID, data) pairs.
        items: Vec<(u8, Vec<u8>)>,
    },
    /// Bulk read: (ID, address, length) per servo, answered in that order.
    BulkRead {
        /// (ID, address, length).
        items: Vec<(u8, u16, u16)>,
    },
    /// Bulk write: (ID, address, data) per servo.
    BulkWrite {
        /// (ID, address, data).
        items: Vec<(u8, u16, Vec<u8>)>,
    },
}

fn u16_at(p: &[u8], i: usize) -> Option<u16> {
    Some(u16::from_le_bytes([*p.get(i)?, *p.get(i + 1)?]))
}

/// Parses an instruction frame; `Err` carries the result code a servo would answer with.
pub fn parse_request(f: &Frame) -> Result<Request, u8> {
    let p = &f.payload;
    let short = result::DATA_LENGTH;
    Ok(match f.instruction {
        inst::PING => Request::Ping,
        inst::READ => Request::Read {
            addr: u16_at(p, 0).ok_or(short)?,
            len: u16_at(p, 2).ok_or(short)?,
        },
        inst::WRITE | inst::REG_WRITE => {
            if p.len() < 3 {
                return Err(short);
            }
            Request::Write {
                addr: u16_at(p, 0).ok_or(short)?,
                data: p[2..].to_vec(),
                registered: f.instruction == inst::REG_WRITE,
            }
        }
        inst::ACTION => Request::Action,
        inst::REBOOT => Request::Reboot,
        inst::FACTORY_RESET => Request::FactoryReset,
        inst::SYNC_READ => {
            if p.len() < 5 {
                return Err(short);
            }
            Request::SyncRead {
                addr: u16_at(p, 0).ok_or(short)?,
                len: u16_at(p, 2).ok_or(short)?,
                ids: p[4..].to_vec(),
            }
        }
        inst::SYNC_WRITE => {
            let addr = u16_at(p, 0).ok_or(short)?;
            let len = u16_at(p, 2).ok_or(short)? as usize;
            let rest = &p[4..];
            if len == 0 || rest.is_empty() || !rest.len().is_multiple_of(len + 1) {
                return Err(short);
            }
            Request::SyncWrite {
                addr,
                items: rest
                    .chunks(len + 1)
                    .map(|c| (c[0], c[1..].to_vec()))
                    .collect(),
            }
        }
        inst::BULK_READ => {
            if p.is_empty() || !p.len().is_multiple_of(5) {
                return Err(short);
            }
            Request::BulkRead {
                items: p
                    .chunks(5)
                    .map(|c| {
                        (
                            c[0],
                            u16::from_le_bytes([c[1], c[2]]),
                            u16::from_le_bytes([c[3], c[4]]),
                        )
                    })
                    .collect(),
            }
        }
        inst::BULK_WRITE => {
            let mut items = Vec::new();
            let mut i = 0;
            while i < p.len() {
                let id = p[i];
                let addr = u16_at(p, i + 1).ok_or(short)?;
                let len = u16_at(p, i + 3).ok_or(short)? as usize;
                let data = p.get(i + 5..i + 5 + len).ok_or(short)?;
                items.push((id, addr, data.to_vec()));
                i += 5 + len;
            }
            if items.is_empty() {
                return Err(short);
            }
            Request::BulkWrite { items }
        }
        _ => return Err(result::INSTRUCTION),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn emanual_ping_packet() {
        assert_eq!(
            encode(1, inst::PING, &[]).unwrap(),
            [0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x03, 0x00, 0x01, 0x19, 0x4E]
        );
    }

    #[test]
    fn emanual_write_packet() {
        // LED (65) = 1 on ID 1: length 6 = instruction + 3 parameters + CRC.
        let p = encode(1, inst::WRITE, &[65, 0, 1]).unwrap();
        assert_eq!(&p[..8], &[0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x06, 0x00, 0x03]);
        let mut d = Decoder::new();
        d.push(&p);
        let f = d.next_frame().unwrap().unwrap();
        assert_eq!(
            parse_request(&f),
            Ok(Request::Write {
                addr: 65,
                data: vec![1],
                registered: false
            })
        );
    }

    #[test]
    fn stuffing_round_trips_and_hides_headers() {
        let payload = [
            0xFF, 0xFF, 0xFD, 0x00, 0xFF, 0xFF, 0xFD, 0xFD, 0xFF, 0xFF, 0xFF, 0xFD,
        ];
        let p = encode(7, inst::WRITE, &payload).unwrap();
        // No header inside the packet after its start.
        assert!(!p[1..].windows(4).any(|w| w == HEADER));
        let mut d = Decoder::new();
        d.push(&p);
        let f = d.next_frame().unwrap().unwrap();
        assert_eq!(f.payload, payload);
    }

    #[test]
    fn garbage_then_packet_in_dribbles() {
        let p = encode_status(4, 0, &[1, 2, 3, 0xFF, 0xFF, 0xFD]).unwrap();
        let mut line = vec![0xFF, 0xFF, 0xFD, 0x00, 0x09, 0xFF, 0xFF, 0x13, 0xFF];
        line.extend_from_slice(&p);
        let mut d = Decoder::new();
        let mut got = Vec::new();
        for b in &line {
            d.push(&[*b]);
            while let Some(r) = d.next_frame() {
                if let Ok(f) = r {
                    got.push(f);
                }
            }
        }
        assert_eq!(got.len(), 1);
        assert_eq!(
            got[0].status(),
            Some((0, &[1u8, 2, 3, 0xFF, 0xFF, 0xFD][..]))
        );
    }

    proptest! {
        #[test]
        fn any_payload_round_trips(id in any::<u8>(), ins in any::<u8>(), payload in proptest::collection::vec(any::<u8>(), 0..300)) {
            let p = encode(id, ins, &payload).unwrap();
            let mut d = Decoder::new();
            d.push(&p);
            let f = d.next_frame().unwrap().unwrap();
            prop_assert_eq!(f, Frame { id, instruction: ins, payload });
        }

        #[test]
        fn garbage_never_panics_and_stays_bounded(chunks in proptest::collection::vec(proptest::collection::vec(any::<u8>(), 0..200), 0..40)) {
            let mut d = Decoder::new();
            for c in &chunks {
                d.push(c);
                while let Some(r) = d.next_frame() {
                    if let Ok(f) = r {
                        let _ = parse_request(&f);
                    }
                }
                prop_assert!(d.pending() <= 2 * MAX_PACKET);
            }
        }

        #[test]
        fn a_packet_after_garbage_is_found(garbage in proptest::collection::vec(any::<u8>(), 0..100), payload in proptest::collection::vec(any::<u8>(), 0..50)) {
            // Garbage may hold a false header whose length swallows the packet; the decoder
            // must still find the packet once the false one fails its CRC.
            let p = encode(3, inst::READ, &payload).unwrap();
            let mut d = Decoder::new();
            d.push(&garbage);
            d.push(&p);
            // Pad so that a false header's claimed length can complete and fail.
            d.push(&[0u8; MAX_PACKET]);
            let mut found = false;
            while let Some(r) = d.next_frame() {
                if r == Ok(Frame { id: 3, instruction: inst::READ, payload: payload.clone() }) {
                    found = true;
                }
            }
            prop_assert!(found);
        }
    }
}
