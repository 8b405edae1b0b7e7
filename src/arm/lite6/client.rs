//! The command connection (port 502): one request, one reply, with a timeout on every call.

use super::codes::{TOOL_DO_ADDR, reg};
use super::proto::{Frame, FrameReader, ProtoError, f32s, read_f32s};
use crate::arm::GripperCommand;
use crate::kin::urdf::UrdfChain;
use std::io::{ErrorKind, Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::time::{Duration, Instant};

/// How long a request waits for its reply (the SDK waits 2 s).
pub const REQUEST_TIMEOUT: Duration = Duration::from_secs(2);

/// A failed request.
#[derive(Debug, thiserror::Error)]
pub enum Lite6Error {
    /// Connecting or the socket failed.
    #[error("{0}")]
    Io(#[from] std::io::Error),
    /// No reply in time.
    #[error("register {register}: no reply within {} ms", timeout.as_millis())]
    Timeout {
        /// The register asked.
        register: u8,
        /// The wait.
        timeout: Duration,
    },
    /// The stream is not the protocol.
    #[error("{0}")]
    Proto(#[from] ProtoError),
    /// The reply's register differs from the request's.
    #[error("asked register {asked}, the reply is for register {got}")]
    Register {
        /// Asked.
        asked: u8,
        /// Got.
        got: u8,
    },
}

/// A connection to the command port.
pub struct Lite6Client {
    stream: TcpStream,
    reader: FrameReader,
    tid: u16,
    protocol: u16,
    timeout: Duration,
}

impl Lite6Client {
    /// Connects (within `timeout`).
    pub fn connect(addr: SocketAddr, timeout: Duration) -> Result<Lite6Client, Lite6Error> {
        let stream = TcpStream::connect_timeout(&addr, timeout)?;
        stream.set_nodelay(true)?;
        Ok(Lite6Client {
            stream,
            reader: FrameReader::replies(),
            tid: 0,
            protocol: 2,
            timeout: REQUEST_TIMEOUT,
        })
    }

    /// Sends `register` with `params` and waits for its reply (frames with other tids, and the
    /// 0xFF feedback frames of newer firmware, are skipped as the SDK does).
    pub fn call(&mut self, register: u8, params: &[u8]) -> Result<Frame, Lite6Error> {
        self.tid = self.tid % 65535 + 1;
        let tid = self.tid;
        self.stream
            .write_all(&Frame::request(tid, self.protocol, register, params).encode())?;
        let deadline = Instant::now() + self.timeout;
        let mut buf = [0u8; 2048];
        loop {
            while let Some(f) = self.reader.next_frame()? {
                if f.tid != tid || f.register() == 0xFF {
                    continue;
                }
                if f.register() != register {
                    return Err(Lite6Error::Register {
                        asked: register,
                        got: f.register(),
                    });
                }
                return Ok(f);
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Err(Lite6Error::Timeout {
                    register,
                    timeout: self.timeout,
                });
            }
            self.stream
                .set_read_timeout(Some(left.max(Duration::from_millis(1))))?;
            match self.stream.read(&mut buf) {
                Ok(0) => {
                    return Err(Lite6Error::Io(std::io::Error::new(
                        ErrorKind::ConnectionReset,
                        "the controller closed the connection",
                    )));
                }
                Ok(n) => self.reader.push(&buf[..n]),
                Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {}
                Err(e) => return Err(e.into()),
            }
        }
    }

    fn data(&mut self, register: u8, params: &[u8], n: usize) -> Result<Vec<f64>, Lite6Error> {
        let f = self.call(register, params)?;
        Ok(read_f32s(register, f.reply_data(), n)?)
    }

    /// The version string, e.g. `6,9,LI1234,AC1302,v1.12.10`.
    pub fn version(&mut self) -> Result<String, Lite6Error> {
        let f = self.call(reg::GET_VERSION, &[])?;
        Ok(String::from_utf8_lossy(f.reply_data())
            .trim_end_matches('\0')
            .to_string())
    }

    /// The arm's and the control box's serial numbers.
    pub fn robot_sn(&mut self) -> Result<String, Lite6Error> {
        let f = self.call(reg::GET_ROBOT_SN, &[])?;
        let text: String = String::from_utf8_lossy(f.reply_data())
            .split('\0')
            .filter(|s| !s.is_empty())
            .collect::<Vec<_>>()
            .join(" / ");
        Ok(text)
    }

    /// Motion on or off for all joints.
    pub fn motion_enable(&mut self, on: bool) -> Result<(), Lite6Error> {
        self.call(reg::MOTION_EN, &[8, u8::from(on)]).map(drop)
    }

    /// Sets the mode (0 position, 2 teach, 4 joint velocity).
    pub fn set_mode(&mut self, mode: u8) -> Result<(), Lite6Error> {
        self.call(reg::SET_MODE, &[mode]).map(drop)
    }

    /// Sets the state (0 go, 3 pause, 4 stop).
    pub fn set_state(&mut self, state: u8) -> Result<(), Lite6Error> {
        self.call(reg::SET_STATE, &[state]).map(drop)
    }

    /// The state.
    pub fn state(&mut self) -> Result<u8, Lite6Error> {
        let f = self.call(reg::GET_STATE, &[])?;
        f.reply_data()
            .first()
            .copied()
            .ok_or(Lite6Error::Proto(ProtoError::Payload {
                register: reg::GET_STATE,
                expected: 1,
                got: 0,
            }))
    }

    /// Error and warning codes.
    pub fn error_warn(&mut self) -> Result<(u8, u8), Lite6Error> {
        let f = self.call(reg::GET_ERROR, &[])?;
        let d = f.reply_data();
        if d.len() < 2 {
            return Err(ProtoError::Payload {
                register: reg::GET_ERROR,
                expected: 2,
                got: d.len(),
            }
            .into());
        }
        Ok((d[0], d[1]))
    }

    /// Clears the error, then the warning.
    pub fn clean_error_warn(&mut self) -> Result<(), Lite6Error> {
        self.call(reg::CLEAN_ERR, &[])?;
        self.call(reg::CLEAN_WAR, &[]).map(drop)
    }

    /// Joint angles (rad, 7 slots).
    pub fn joints(&mut self) -> Result<Vec<f64>, Lite6Error> {
        self.data(reg::GET_JOINT_POS, &[], 7)
    }

    /// TCP pose (mm, rad).
    pub fn tcp_pose(&mut self) -> Result<Vec<f64>, Lite6Error> {
        self.data(reg::GET_TCP_POSE, &[], 6)
    }

    /// `set_servo_angle`: a joint move (rad, rad/s, rad/s²), returning at once.
    pub fn move_joints(&mut self, q: &[f64], speed: f64, accel: f64) -> Result<Frame, Lite6Error> {
        let mut v = [0.0; 10];
        v[..q.len().min(7)].copy_from_slice(&q[..q.len().min(7)]);
        v[7] = speed;
        v[8] = accel;
        self.call(reg::MOVE_JOINT, &f32s(&v))
    }

    /// `move_gohome` (rad/s, rad/s²).
    pub fn move_home(&mut self, speed: f64, accel: f64) -> Result<(), Lite6Error> {
        self.call(reg::MOVE_HOME, &f32s(&[speed, accel, 0.0]))
            .map(drop)
    }

    /// Joint velocities (rad/s) in mode 4, all joints ramping together.
    pub fn joint_velocity(&mut self, v: &[f64]) -> Result<(), Lite6Error> {
        let mut all = [0.0; 7];
        all[..v.len().min(7)].copy_from_slice(&v[..v.len().min(7)]);
        let mut params = f32s(&all);
        params.push(1);
        self.call(reg::VC_SET_JOINTV, &params).map(drop)
    }

    /// The controller's FK of `q` (its calibrated kinematics): x, y, z (mm), roll, pitch, yaw.
    pub fn fk(&mut self, q: &[f64]) -> Result<Vec<f64>, Lite6Error> {
        let mut all = [0.0; 7];
        all[..q.len().min(7)].copy_from_slice(&q[..q.len().min(7)]);
        self.data(reg::GET_FK, &f32s(&all), 6)
    }

    /// The controller's IK of a pose (mm, rad): 7 joint slots.
    pub fn ik(&mut self, pose: &[f64; 6]) -> Result<Vec<f64>, Lite6Error> {
        self.data(reg::GET_IK, &f32s(pose), 7)
    }

    /// The 28-float DH list.
    pub fn dh(&mut self) -> Result<Vec<f64>, Lite6Error> {
        self.data(reg::GET_DH, &[], 28)
    }

    /// The per-arm kinematic calibration (register 8) as a chain (mm).
    pub fn calibration(&mut self) -> Result<UrdfChain, Lite6Error> {
        let f = self.call(reg::GET_CALIBRATION, &[])?;
        UrdfChain::from_register8(f.reply_data())
            .map_err(|e| Lite6Error::Io(std::io::Error::new(ErrorKind::InvalidData, e)))
    }

    /// Writes tool digital output `ionum` (1 = DO0, 2 = DO1) as the SDK's `set_tgpio_digital`.
    fn tool_output(&mut self, ionum: u8, on: bool) -> Result<(), Lite6Error> {
        let (mask, bit) = match ionum {
            1 => (0x0100u16, 0x0001u16),
            _ => (0x0200, 0x0002),
        };
        let value = f64::from(if on { mask | bit } else { mask });
        let mut params = vec![0x09];
        params.extend_from_slice(&TOOL_DO_ADDR.to_be_bytes());
        params.extend_from_slice(&f32s(&[value]));
        self.call(reg::TGPIO_W16B, &params).map(drop)
    }

    /// The Lite 6 gripper, as `open/close/stop_lite6_gripper` drive it.
    pub fn gripper(&mut self, cmd: GripperCommand) -> Result<(), Lite6Error> {
        let (do0, do1) = match cmd {
            GripperCommand::Open => (true, false),
            GripperCommand::Close => (false, true),
            GripperCommand::Stop => (false, false),
        };
        self.tool_output(1, do0)?;
        self.tool_output(2, do1)
    }

    /// Collision sensitivity 0–5.
    pub fn set_collision_sensitivity(&mut self, level: u8) -> Result<(), Lite6Error> {
        self.call(reg::SET_COLLIS_SENS, &[level.min(5)]).map(drop)
    }

    /// Self-collision check on or off.
    pub fn set_self_collision(&mut self, on: bool) -> Result<(), Lite6Error> {
        self.call(reg::SET_SELF_COLLIS, &[u8::from(on)]).map(drop)
    }
}
