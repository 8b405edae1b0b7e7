//! Report packets (SDK `base.py`): the 87-byte "real" report of port 30003 (100 Hz) and the
//! "normal"/"rich" reports (145 / 587 bytes) of ports 30001/30002. All start with the total
//! length as u32 BE; byte 4 packs state (low nibble) and mode (high nibble); floats are f32 LE.

use super::proto::f32s;

/// Length of the "real" report without force/torque data.
pub const REAL_LEN: usize = 87;
/// Length of the "normal" report.
pub const NORMAL_LEN: usize = 145;
/// Length of the "rich" report in the current SDK struct.
pub const RICH_LEN: usize = 587;

/// What a report says.
#[derive(Clone, Debug, PartialEq)]
pub struct Report {
    /// State (1 moving, 2 ready, 4 stopped, …).
    pub state: u8,
    /// Mode (0 position, 2 teach, 4 joint velocity, …).
    pub mode: u8,
    /// Buffered commands.
    pub cmd_num: u16,
    /// Joint angles (rad), 7 slots.
    pub joints: [f64; 7],
    /// TCP pose (mm, rad).
    pub pose: [f64; 6],
    /// Error code (normal/rich only).
    pub error: u8,
    /// Warning code (normal/rich only).
    pub warn: u8,
}

/// Why a report could not be read.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum ReportError {
    /// The length field and the data disagree or are out of range.
    #[error("report length {0} is not a real (87/135) or normal/rich (≥145) report")]
    Length(usize),
    /// Fields out of range (the SDK closes the socket on these too).
    #[error("report holds state {state} / mode {mode}: out of range")]
    Range {
        /// State nibble.
        state: u8,
        /// Mode nibble.
        mode: u8,
    },
    /// Values no real arm reports (a joint past its limits, a jump, a frozen "moving"): the
    /// stream cannot be trusted.
    #[error("{0}")]
    Implausible(String),
}

/// Parses one whole report (`bytes` includes the 4-byte length).
pub fn parse(bytes: &[u8]) -> Result<Report, ReportError> {
    if bytes.len() < REAL_LEN {
        return Err(ReportError::Length(bytes.len()));
    }
    let size = u32::from_be_bytes([bytes[0], bytes[1], bytes[2], bytes[3]]) as usize;
    if size != bytes.len() {
        return Err(ReportError::Length(size));
    }
    let state = bytes[4] & 0x0F;
    let mode = bytes[4] >> 4;
    if state > 9 || mode > 11 {
        return Err(ReportError::Range { state, mode });
    }
    let f = |off: usize| {
        f32::from_le_bytes([bytes[off], bytes[off + 1], bytes[off + 2], bytes[off + 3]]) as f64
    };
    let mut joints = [0.0; 7];
    for (i, j) in joints.iter_mut().enumerate() {
        *j = f(7 + 4 * i);
    }
    let mut pose = [0.0; 6];
    for (i, p) in pose.iter_mut().enumerate() {
        *p = f(35 + 4 * i);
    }
    let (error, warn) = if bytes.len() >= NORMAL_LEN {
        (bytes[89], bytes[90])
    } else {
        (0, 0)
    };
    Ok(Report {
        state,
        mode,
        cmd_num: u16::from_be_bytes([bytes[5], bytes[6]]),
        joints,
        pose,
        error,
        warn,
    })
}

/// What the fake controller puts in a normal/rich report beyond the real one.
#[derive(Clone, Debug, PartialEq)]
pub struct RichExtras {
    /// Error code.
    pub error: u8,
    /// Warning code.
    pub warn: u8,
    /// Collision sensitivity 0–5.
    pub collision_sensitivity: u8,
    /// Version string, e.g. "v1.12.10".
    pub version: String,
    /// Self-collision check on.
    pub self_collision: bool,
}

/// Builds a report of `len` bytes (87, 145 or 587) as a Lite 6 controller would send it.
pub fn build(r: &Report, len: usize, extras: &RichExtras) -> Vec<u8> {
    let mut out = Vec::with_capacity(len);
    out.extend_from_slice(&(len as u32).to_be_bytes());
    out.push((r.state & 0x0F) | (r.mode << 4));
    out.extend_from_slice(&r.cmd_num.to_be_bytes());
    out.extend_from_slice(&f32s(&r.joints));
    out.extend_from_slice(&f32s(&r.pose));
    out.extend_from_slice(&[0u8; 28]); // estimated joint torques
    debug_assert_eq!(out.len(), REAL_LEN);
    if len >= NORMAL_LEN {
        out.push(0x3F); // brakes released on joints 1–6 (the SDK requires 0x3F, 0x3F)
        out.push(0x3F); // motors enabled
        out.push(extras.error);
        out.push(extras.warn);
        out.extend_from_slice(&[0u8; 24]); // TCP offset
        out.extend_from_slice(&[0u8; 16]); // payload
        out.push(extras.collision_sensitivity.min(5));
        out.push(3); // teach sensitivity
        out.extend_from_slice(&f32s(&[0.0, 0.0, -1.0])); // gravity direction
        debug_assert_eq!(out.len(), NORMAL_LEN);
    }
    if len >= RICH_LEN {
        out.push(9); // robot type: Lite 6
        out.push(6); // axis
        out.push(0xAA);
        out.push(0x55);
        out.push(0);
        out.push(0);
        let mut version = [0u8; 30];
        for (d, s) in version.iter_mut().zip(extras.version.bytes()) {
            *d = s;
        }
        out.extend_from_slice(&version);
        // tcp jerk, min/max acc, min/max speed; joint jerk, min/max acc, min/max speed
        out.extend_from_slice(&f32s(&[10000.0, 1.0, 50000.0, 0.1, 1000.0]));
        out.extend_from_slice(&f32s(&[500.0, 0.01, 20.0, 0.0001, 4.0]));
        out.extend_from_slice(&f32s(&[0.0, 0.0])); // rot jerk, rot max acc
        out.extend_from_slice(&[0u8; 14]); // servo status/error pairs
        out.extend_from_slice(&[0u8; 2]); // tgpio codes
        out.extend_from_slice(&[30u8; 7]); // temperatures
        out.extend_from_slice(&f32s(&[0.0])); // target TCP speed
        out.extend_from_slice(&[0u8; 28]); // target joint speeds
        out.extend_from_slice(&0u32.to_be_bytes()); // counter
        out.extend_from_slice(&[0u8; 24]); // world offset
        out.extend_from_slice(&[0u8; 2]); // gpio reset flags
        out.push(0); // is_simulation_robot
        out.push(u8::from(extras.self_collision));
        out.push(0); // collision tool type
        out.extend_from_slice(&[0u8; 24]); // collision tool params
        out.extend_from_slice(&[0x09, 0x60].repeat(7)); // joint voltages ×100 (24.0 V)
        out.extend_from_slice(&[0u8; 28]); // joint currents
        out.resize(RICH_LEN, 0); // cgpio, F/T, reduced-mode and device blocks: zero
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Report {
        Report {
            state: 2,
            mode: 0,
            cmd_num: 3,
            joints: [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.0],
            pose: [87.0, 0.0, 154.2, 3.0, 0.0, 0.0],
            error: 0,
            warn: 0,
        }
    }

    fn extras() -> RichExtras {
        RichExtras {
            error: 22,
            warn: 0,
            collision_sensitivity: 5,
            version: "v1.12.10".into(),
            self_collision: true,
        }
    }

    #[test]
    fn build_then_parse_all_kinds() {
        for len in [REAL_LEN, NORMAL_LEN, RICH_LEN] {
            let bytes = build(&sample(), len, &extras());
            assert_eq!(bytes.len(), len);
            let r = parse(&bytes).unwrap();
            assert_eq!((r.state, r.mode, r.cmd_num), (2, 0, 3));
            assert!((r.joints[2] - 0.3).abs() < 1e-7 && (r.pose[2] - 154.2).abs() < 1e-4);
            if len >= NORMAL_LEN {
                assert_eq!(r.error, 22);
                assert_eq!(&bytes[87..89], &[0x3F, 0x3F]);
            }
        }
        assert_eq!(
            build(&sample(), RICH_LEN, &extras())[145],
            9,
            "robot type Lite 6"
        );
    }

    #[test]
    fn bad_reports_are_errors() {
        let mut b = build(&sample(), REAL_LEN, &extras());
        b[3] = 90;
        assert!(matches!(parse(&b), Err(ReportError::Length(90))));
        let mut b = build(&sample(), REAL_LEN, &extras());
        b[4] = 0xFF;
        assert!(matches!(parse(&b), Err(ReportError::Range { .. })));
        assert!(parse(&[0; 10]).is_err());
    }
}
