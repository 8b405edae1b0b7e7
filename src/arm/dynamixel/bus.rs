//! The bus master: sends instruction packets on a serial port and collects the servos' status
//! packets, with a deadline per transaction. Any [`Port`] will do (a U2D2 through `serial2`,
//! a pseudo-terminal in the tests).

use super::packet::{self, BROADCAST, Decoder, Frame, inst};
use std::io;
use std::time::{Duration, Instant};

/// A byte pipe to the servos.
pub trait Port: Send {
    /// Sends all of `bytes`.
    fn send(&mut self, bytes: &[u8]) -> io::Result<()>;
    /// Reads what arrives within `timeout` into `buf`; `Ok(0)` when nothing did.
    fn recv(&mut self, buf: &mut [u8], timeout: Duration) -> io::Result<usize>;
    /// Throws away bytes not yet read (a late answer to an earlier request).
    fn discard_input(&mut self) -> io::Result<()>;
}

impl Port for serial2::SerialPort {
    fn send(&mut self, bytes: &[u8]) -> io::Result<()> {
        self.write_all(bytes)
    }
    fn recv(&mut self, buf: &mut [u8], timeout: Duration) -> io::Result<usize> {
        self.set_read_timeout(timeout.max(Duration::from_millis(1)))?;
        match self.read(buf) {
            Ok(n) => Ok(n),
            Err(e)
                if e.kind() == io::ErrorKind::TimedOut || e.kind() == io::ErrorKind::WouldBlock =>
            {
                Ok(0)
            }
            Err(e) => Err(e),
        }
    }
    fn discard_input(&mut self) -> io::Result<()> {
        self.discard_input_buffer()
    }
}

/// A servo's answer: its ID, the status error byte and the data.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Reply {
    /// Servo ID.
    pub id: u8,
    /// Status error byte (bit 7 = hardware alert; low bits a result code, 0 = ok).
    pub error: u8,
    /// Parameters (the data read; model and firmware for a ping).
    pub data: Vec<u8>,
}

impl Reply {
    /// The servo reports a hardware error (read Hardware Error Status for which).
    pub fn alert(&self) -> bool {
        self.error & packet::result::ALERT != 0
    }
    /// The result code (0 = the instruction was carried out).
    pub fn result(&self) -> u8 {
        self.error & 0x7F
    }
}

/// What went wrong on the bus.
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    /// The port failed (unplugged, closed).
    #[error("the serial port failed: {0}")]
    Io(#[from] io::Error),
    /// Servos that did not answer in time.
    #[error("no answer from ID {} within {:.0} ms", .ids.iter().map(|i| i.to_string()).collect::<Vec<_>>().join(", "), .within.as_secs_f64() * 1e3)]
    Timeout {
        /// The silent IDs.
        ids: Vec<u8>,
        /// The deadline.
        within: Duration,
    },
    /// A servo answered with a result code.
    #[error("ID {id} answered {code:#04x}: {}", packet::result_text(*code))]
    Refused {
        /// Servo ID.
        id: u8,
        /// Result code.
        code: u8,
    },
    /// A reply of the wrong size.
    #[error("ID {id} answered {got} bytes where {want} were asked for")]
    Short {
        /// Servo ID.
        id: u8,
        /// Bytes received.
        got: usize,
        /// Bytes asked for.
        want: usize,
    },
    /// The request cannot be encoded.
    #[error("{0}")]
    Encode(String),
}

/// Counters of what the bus has seen.
#[derive(Clone, Copy, Debug, Default)]
pub struct BusStats {
    /// Transactions sent.
    pub sent: u64,
    /// Replies received.
    pub replies: u64,
    /// Transactions with a missing reply.
    pub timeouts: u64,
    /// Frames that failed their CRC or length check.
    pub bad_frames: u64,
    /// Bytes that were not part of any packet.
    pub garbage_bytes: u64,
}

/// The bus master.
pub struct Bus<P: Port> {
    port: P,
    decoder: Decoder,
    /// How long a transaction waits for all of its answers.
    pub timeout: Duration,
    /// What the bus has seen.
    pub stats: BusStats,
}

impl<P: Port> Bus<P> {
    /// A bus on `port` waiting up to `timeout` for each transaction's answers.
    pub fn new(port: P, timeout: Duration) -> Bus<P> {
        Bus {
            port,
            decoder: Decoder::new(),
            timeout,
            stats: BusStats::default(),
        }
    }

    /// The port (to reopen or inspect it).
    pub fn port_mut(&mut self) -> &mut P {
        &mut self.port
    }

    fn send(&mut self, id: u8, instruction: u8, params: &[u8]) -> Result<(), BusError> {
        let bytes =
            packet::encode(id, instruction, params).map_err(|e| BusError::Encode(e.to_string()))?;
        // A late answer to an earlier request must not be taken for this one's.
        self.port.discard_input()?;
        self.decoder.clear();
        self.port.send(&bytes)?;
        self.stats.sent += 1;
        Ok(())
    }

    /// Collects one status packet from each of `ids`, in any order; `None` for the silent.
    fn collect(&mut self, ids: &[u8]) -> Result<Vec<Option<Reply>>, BusError> {
        let mut out: Vec<Option<Reply>> = vec![None; ids.len()];
        let deadline = Instant::now() + self.timeout;
        let mut buf = [0u8; 512];
        let mut missing = ids.len();
        while missing > 0 {
            while let Some(r) = self.decoder.next_frame() {
                match r {
                    Ok(f) => self.take(f, ids, &mut out, &mut missing),
                    Err(_) => self.stats.bad_frames += 1,
                }
            }
            if missing == 0 {
                break;
            }
            let now = Instant::now();
            if now >= deadline {
                break;
            }
            let n = self.port.recv(&mut buf, deadline - now)?;
            self.decoder.push(&buf[..n]);
        }
        self.stats.garbage_bytes = self.decoder.discarded;
        if missing > 0 {
            self.stats.timeouts += 1;
        }
        Ok(out)
    }

    fn take(&mut self, f: Frame, ids: &[u8], out: &mut [Option<Reply>], missing: &mut usize) {
        let Some((error, data)) = f.status() else {
            return; // an instruction echoed on a half-duplex line, or noise
        };
        if let Some(k) = ids.iter().position(|&i| i == f.id)
            && out[k].is_none()
        {
            out[k] = Some(Reply {
                id: f.id,
                error,
                data: data.to_vec(),
            });
            *missing -= 1;
            self.stats.replies += 1;
        }
    }

    fn one(&mut self, id: u8) -> Result<Reply, BusError> {
        match self.collect(&[id])?.pop().flatten() {
            Some(r) if r.result() != 0 => Err(BusError::Refused {
                id,
                code: r.result(),
            }),
            Some(r) => Ok(r),
            None => Err(BusError::Timeout {
                ids: vec![id],
                within: self.timeout,
            }),
        }
    }

    /// Pings `id`: (model number, firmware version).
    pub fn ping(&mut self, id: u8) -> Result<(u16, u8), BusError> {
        self.send(id, inst::PING, &[])?;
        let r = self.one(id)?;
        if r.data.len() < 3 {
            return Err(BusError::Short {
                id,
                got: r.data.len(),
                want: 3,
            });
        }
        Ok((u16::from_le_bytes([r.data[0], r.data[1]]), r.data[2]))
    }

    /// Reads `len` bytes at `addr` of `id`.
    pub fn read(&mut self, id: u8, addr: u16, len: u16) -> Result<Reply, BusError> {
        let mut p = addr.to_le_bytes().to_vec();
        p.extend_from_slice(&len.to_le_bytes());
        self.send(id, inst::READ, &p)?;
        let r = self.one(id)?;
        if r.data.len() != len as usize {
            return Err(BusError::Short {
                id,
                got: r.data.len(),
                want: len as usize,
            });
        }
        Ok(r)
    }

    /// Writes `data` at `addr` of `id` and waits for its status (none for broadcast).
    pub fn write(&mut self, id: u8, addr: u16, data: &[u8]) -> Result<(), BusError> {
        let mut p = addr.to_le_bytes().to_vec();
        p.extend_from_slice(data);
        self.send(id, inst::WRITE, &p)?;
        if id != BROADCAST {
            self.one(id)?;
        }
        Ok(())
    }

    /// Reboots `id` (clears its hardware error; its torque comes back off).
    pub fn reboot(&mut self, id: u8) -> Result<(), BusError> {
        self.send(id, inst::REBOOT, &[])?;
        self.one(id).map(|_| ())
    }

    /// Writes one block of the same size at `addr` to each servo; no servo answers.
    pub fn sync_write(&mut self, addr: u16, items: &[(u8, Vec<u8>)]) -> Result<(), BusError> {
        let Some(len) = items.first().map(|(_, d)| d.len()) else {
            return Ok(());
        };
        if items.iter().any(|(_, d)| d.len() != len) {
            return Err(BusError::Encode(
                "a sync write's blocks must be the same size".into(),
            ));
        }
        let mut p = addr.to_le_bytes().to_vec();
        p.extend_from_slice(&(len as u16).to_le_bytes());
        for (id, d) in items {
            p.push(*id);
            p.extend_from_slice(d);
        }
        self.send(BROADCAST, inst::SYNC_WRITE, &p)
    }

    /// Reads `len` bytes at `addr` from each of `ids`; `None` for a servo that did not answer.
    pub fn sync_read(
        &mut self,
        addr: u16,
        len: u16,
        ids: &[u8],
    ) -> Result<Vec<Option<Reply>>, BusError> {
        let mut p = addr.to_le_bytes().to_vec();
        p.extend_from_slice(&len.to_le_bytes());
        p.extend_from_slice(ids);
        self.send(BROADCAST, inst::SYNC_READ, &p)?;
        let mut out = self.collect(ids)?;
        for r in out.iter_mut() {
            // A reply of the wrong size is as good as none.
            if r.as_ref()
                .is_some_and(|r| r.result() == 0 && r.data.len() != len as usize)
            {
                *r = None;
            }
        }
        Ok(out)
    }

    /// Reads (ID, address, length) from each servo in one transaction.
    pub fn bulk_read(&mut self, items: &[(u8, u16, u16)]) -> Result<Vec<Option<Reply>>, BusError> {
        let mut p = Vec::with_capacity(items.len() * 5);
        for (id, addr, len) in items {
            p.push(*id);
            p.extend_from_slice(&addr.to_le_bytes());
            p.extend_from_slice(&len.to_le_bytes());
        }
        self.send(BROADCAST, inst::BULK_READ, &p)?;
        let ids: Vec<u8> = items.iter().map(|i| i.0).collect();
        let mut out = self.collect(&ids)?;
        for (r, (_, _, len)) in out.iter_mut().zip(items) {
            if r.as_ref()
                .is_some_and(|r| r.result() == 0 && r.data.len() != *len as usize)
            {
                *r = None;
            }
        }
        Ok(out)
    }
}
