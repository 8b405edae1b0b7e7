//! The xArm private TCP protocol's framing (UFACTORY manual p05; SDK `uxbus_cmd_tcp.py`).
//!
//! Request: `tid u16 BE | protocol u16 BE (2, or 3 after the SDK's keep-alive switch) |
//! len u16 BE (= 1 + params) | register u8 | params`. Reply: the same header, then
//! `register u8 | status u8 | data` (len = 2 + data). Floats and int32 are little-endian, u16
//! data big-endian, angles always radians.

/// Largest frame body accepted (bytes after the 6-byte header): the biggest real reply is
/// well under this, so anything longer is a broken stream, not a frame.
pub const MAX_BODY: usize = 4096;

/// Status-byte bits of a reply.
pub mod status {
    /// Result invalid (SDK code 10).
    pub const INVALID: u8 = 0x08;
    /// Unable to move: not ready.
    pub const NOT_READY: u8 = 0x10;
    /// A warning is present (SDK code 2).
    pub const WARNING: u8 = 0x20;
    /// An error is present (SDK code 1).
    pub const ERROR: u8 = 0x40;
}

/// A malformed byte stream.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum ProtoError {
    /// Length field below the minimum for this frame kind.
    #[error("frame length {len} is too short (at least {min}: the register byte{})", if *min > 1 { " and the status byte" } else { "" })]
    TooShort {
        /// The length field.
        len: usize,
        /// The minimum.
        min: usize,
    },
    /// Length field beyond [`MAX_BODY`].
    #[error("frame length {0} exceeds {MAX_BODY} bytes: the stream is out of step")]
    TooLong(usize),
    /// A protocol id other than 1 (heartbeat), 2 or 3.
    #[error("protocol id {0} is not 1, 2 or 3: not an xArm frame")]
    Protocol(u16),
    /// A payload too short for what it should hold.
    #[error("register {register}: expected {expected} data bytes, got {got}")]
    Payload {
        /// The register.
        register: u8,
        /// Bytes expected.
        expected: usize,
        /// Bytes present.
        got: usize,
    },
}

/// One frame off the wire (request or reply: `body` starts with the register byte).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Frame {
    /// Transaction id.
    pub tid: u16,
    /// Protocol id (echoed in replies).
    pub protocol: u16,
    /// Register byte, then params (request) or status + data (reply).
    pub body: Vec<u8>,
}

impl Frame {
    /// The register byte.
    pub fn register(&self) -> u8 {
        self.body[0]
    }

    /// Encodes the frame.
    pub fn encode(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(6 + self.body.len());
        out.extend_from_slice(&self.tid.to_be_bytes());
        out.extend_from_slice(&self.protocol.to_be_bytes());
        out.extend_from_slice(&(self.body.len() as u16).to_be_bytes());
        out.extend_from_slice(&self.body);
        out
    }

    /// A request frame.
    pub fn request(tid: u16, protocol: u16, register: u8, params: &[u8]) -> Frame {
        let mut body = Vec::with_capacity(1 + params.len());
        body.push(register);
        body.extend_from_slice(params);
        Frame {
            tid,
            protocol,
            body,
        }
    }

    /// A reply frame.
    pub fn reply(tid: u16, protocol: u16, register: u8, status: u8, data: &[u8]) -> Frame {
        let mut body = Vec::with_capacity(2 + data.len());
        body.push(register);
        body.push(status);
        body.extend_from_slice(data);
        Frame {
            tid,
            protocol,
            body,
        }
    }

    /// Status byte of a reply (0 for a body without one).
    pub fn status(&self) -> u8 {
        self.body.get(1).copied().unwrap_or(0)
    }

    /// Data of a reply (after register and status).
    pub fn reply_data(&self) -> &[u8] {
        self.body.get(2..).unwrap_or(&[])
    }

    /// Params of a request (after the register).
    pub fn params(&self) -> &[u8] {
        self.body.get(1..).unwrap_or(&[])
    }
}

/// Splits a byte stream into frames. `min_len` is 1 for requests, 2 for replies.
#[derive(Debug, Default)]
pub struct FrameReader {
    buf: Vec<u8>,
    min_len: usize,
}

impl FrameReader {
    /// A reader of requests (server side).
    pub fn requests() -> FrameReader {
        FrameReader {
            buf: Vec::new(),
            min_len: 1,
        }
    }

    /// A reader of replies (client side).
    pub fn replies() -> FrameReader {
        FrameReader {
            buf: Vec::new(),
            min_len: 2,
        }
    }

    /// Adds bytes read from the socket.
    pub fn push(&mut self, bytes: &[u8]) {
        self.buf.extend_from_slice(bytes);
    }

    /// The next complete frame, `None` if more bytes are needed, or an error when the stream
    /// cannot be a frame (then the connection should be dropped: framing is lost).
    pub fn next_frame(&mut self) -> Result<Option<Frame>, ProtoError> {
        if self.buf.len() < 6 {
            return Ok(None);
        }
        let tid = u16::from_be_bytes([self.buf[0], self.buf[1]]);
        let protocol = u16::from_be_bytes([self.buf[2], self.buf[3]]);
        let len = u16::from_be_bytes([self.buf[4], self.buf[5]]) as usize;
        if !(1..=3).contains(&protocol) {
            return Err(ProtoError::Protocol(protocol));
        }
        // The SDK's heartbeat (protocol 1) carries a single register byte.
        let min = if protocol == 1 { 1 } else { self.min_len };
        if len < min {
            return Err(ProtoError::TooShort { len, min });
        }
        if len > MAX_BODY {
            return Err(ProtoError::TooLong(len));
        }
        if self.buf.len() < 6 + len {
            return Ok(None);
        }
        let body = self.buf[6..6 + len].to_vec();
        self.buf.drain(..6 + len);
        Ok(Some(Frame {
            tid,
            protocol,
            body,
        }))
    }
}

/// Little-endian f32s as bytes.
pub fn f32s(values: &[f64]) -> Vec<u8> {
    values
        .iter()
        .flat_map(|&v| (v as f32).to_le_bytes())
        .collect()
}

/// `n` little-endian f32s from `data` (widened to f64).
pub fn read_f32s(register: u8, data: &[u8], n: usize) -> Result<Vec<f64>, ProtoError> {
    if data.len() < 4 * n {
        return Err(ProtoError::Payload {
            register,
            expected: 4 * n,
            got: data.len(),
        });
    }
    Ok(data
        .chunks_exact(4)
        .take(n)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]) as f64)
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn manual_examples_round_trip() {
        // UFACTORY's example: enable all joints.
        let f = Frame::request(1, 2, 0x0B, &[0x08, 0x01]);
        assert_eq!(
            f.encode(),
            vec![0x00, 0x01, 0x00, 0x02, 0x00, 0x03, 0x0B, 0x08, 0x01]
        );
        let mut r = FrameReader::replies();
        r.push(&[0x00, 0x01, 0x00, 0x02, 0x00, 0x02, 0x0B, 0x10]);
        let reply = r.next_frame().unwrap().unwrap();
        assert_eq!(
            (reply.tid, reply.register(), reply.status()),
            (1, 0x0B, 0x10)
        );
        assert_eq!(f32s(&[400.0]), vec![0x00, 0x00, 0xC8, 0x43]);
        assert_eq!(f32s(&[std::f64::consts::PI]), vec![0xDB, 0x0F, 0x49, 0x40]);
    }

    #[test]
    fn split_and_joined_frames() {
        let a = Frame::reply(7, 3, 42, 0, &f32s(&[1.0; 7])).encode();
        let b = Frame::reply(8, 3, 13, 0, &[2]).encode();
        let mut all = a.clone();
        all.extend_from_slice(&b);
        let mut r = FrameReader::replies();
        for byte in &all {
            r.push(std::slice::from_ref(byte));
        }
        assert_eq!(r.next_frame().unwrap().unwrap().tid, 7);
        assert_eq!(r.next_frame().unwrap().unwrap().tid, 8);
        assert_eq!(r.next_frame().unwrap(), None);
    }

    #[test]
    fn malformed_frames_are_errors_with_reasons() {
        let mut r = FrameReader::replies();
        r.push(&[0, 1, 0, 9, 0, 2, 1, 0]);
        assert_eq!(r.next_frame(), Err(ProtoError::Protocol(9)));
        let mut r = FrameReader::replies();
        r.push(&[0, 1, 0, 2, 0, 1, 1]);
        assert!(matches!(
            r.next_frame(),
            Err(ProtoError::TooShort { len: 1, min: 2 })
        ));
        let mut r = FrameReader::requests();
        r.push(&[0, 1, 0, 2, 0xFF, 0xFF]);
        assert_eq!(r.next_frame(), Err(ProtoError::TooLong(0xFFFF)));
        assert!(
            read_f32s(42, &[0; 10], 7)
                .unwrap_err()
                .to_string()
                .contains("expected 28")
        );
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(2000))]
        /// Random bytes, in random chunks, never panic the reader.
        #[test]
        fn reader_never_panics(bytes in proptest::collection::vec(any::<u8>(), 0..600), cut in 1usize..64) {
            for mut r in [FrameReader::requests(), FrameReader::replies()] {
                for chunk in bytes.chunks(cut) {
                    r.push(chunk);
                    while let Ok(Some(f)) = r.next_frame() {
                        let _ = (f.register(), f.status(), f.reply_data(), f.params());
                    }
                }
            }
        }

        /// Any frame encodes and decodes to itself.
        #[test]
        fn encode_decode(tid in any::<u16>(), proto in 2u16..=3, body in proptest::collection::vec(any::<u8>(), 2..300)) {
            let f = Frame { tid, protocol: proto, body };
            let mut r = FrameReader::replies();
            r.push(&f.encode());
            prop_assert_eq!(r.next_frame().unwrap(), Some(f));
        }
    }
}
