//! Register numbers, modes, states, and the controller's error and warning codes in words
//! (SDK `x_code.py`, UFACTORY manual).

/// Register numbers the lab uses.
pub mod reg {
    /// `00 00 00 01 00 02 00 00`: the SDK's heartbeat.
    pub const HEARTBEAT: u8 = 0;
    /// Version string (40 bytes).
    pub const GET_VERSION: u8 = 1;
    /// Serial numbers (40 bytes).
    pub const GET_ROBOT_SN: u8 = 2;
    /// Per-arm kinematic calibration (not in the SDK enum).
    pub const GET_CALIBRATION: u8 = 8;
    /// Motion enable: u8 axis (8 = all), u8 on.
    pub const MOTION_EN: u8 = 11;
    /// Set state: u8.
    pub const SET_STATE: u8 = 12;
    /// Get state: u8.
    pub const GET_STATE: u8 = 13;
    /// Buffered commands: u16 BE.
    pub const GET_CMDNUM: u8 = 14;
    /// Error and warning codes: u8, u8.
    pub const GET_ERROR: u8 = 15;
    /// Clear the error.
    pub const CLEAN_ERR: u8 = 16;
    /// Clear the warning.
    pub const CLEAN_WAR: u8 = 17;
    /// Set mode: u8.
    pub const SET_MODE: u8 = 19;
    /// Joint move: 7 joints, speed, acc, mvtime (10 f32).
    pub const MOVE_JOINT: u8 = 23;
    /// Go home: speed, acc, mvtime.
    pub const MOVE_HOME: u8 = 25;
    /// Collision sensitivity: u8 0–5.
    pub const SET_COLLIS_SENS: u8 = 37;
    /// TCP pose: 6 f32.
    pub const GET_TCP_POSE: u8 = 41;
    /// Joint angles: 7 f32.
    pub const GET_JOINT_POS: u8 = 42;
    /// IK: 6 f32 pose → 7 f32 joints.
    pub const GET_IK: u8 = 43;
    /// FK: 7 f32 joints → 6 f32 pose.
    pub const GET_FK: u8 = 44;
    /// DH parameters: 28 f32.
    pub const GET_DH: u8 = 67;
    /// Self-collision check: u8.
    pub const SET_SELF_COLLIS: u8 = 77;
    /// Joint velocities (mode 4): 7 f32 + u8 sync [+ f32 duration].
    pub const VC_SET_JOINTV: u8 = 81;
    /// Tool GPIO write: u8 host id, u16 BE address, f32 value [+ u8 sync].
    pub const TGPIO_W16B: u8 = 127;
    /// Tool GPIO read: u8 host id, u16 BE address.
    pub const TGPIO_R16B: u8 = 128;
    /// Feedback type (firmware ≥ 2.0.102).
    pub const SET_FEEDBACK_TYPE: u8 = 254;
}

/// Tool digital-output register the Lite 6 gripper is driven through.
pub const TOOL_DO_ADDR: u16 = 0x0A15;
/// UFACTORY's own example writes this address instead; the fake accepts both.
pub const TOOL_DO_ADDR_ALT: u16 = 0x1A15;

/// Modes (register 19).
pub mod mode {
    /// Position.
    pub const POSITION: u8 = 0;
    /// Joint teach / free-drive.
    pub const TEACH: u8 = 2;
    /// Joint velocity.
    pub const JOINT_VELOCITY: u8 = 4;
}

/// States (registers 12/13).
pub mod state {
    /// Set: ready / go (also clears the error).
    pub const GO: u8 = 0;
    /// Read: moving.
    pub const MOVING: u8 = 1;
    /// Read: ready (idle).
    pub const READY: u8 = 2;
    /// Paused.
    pub const PAUSED: u8 = 3;
    /// Stopped (entered on any error).
    pub const STOPPED: u8 = 4;
    /// Read: mode changed / system reset (needs `set_state(0)`).
    pub const RESET: u8 = 5;
}

/// A controller error code in words.
pub fn error_text(code: u8) -> String {
    let text = match code {
        0 => "no error",
        1 => "e-stop button on the controller pressed",
        2 => "e-stop IO triggered",
        3 => "three-state switch e-stop",
        10 => "servo error",
        11..=17 => return format!("servo motor {} error", code - 10),
        18 => "force/torque sensor communication error",
        19 => "end-effector communication error",
        21 => "kinematic error (no IK solution)",
        22 => "self-collision",
        23 => "joint angle exceeds its limit",
        24 => "speed exceeds its limit",
        25 => "planning error",
        26 => "Linux real-time error",
        27 => "command reply error",
        28 => "end-module communication error",
        30 => "feedback speed exceeds its limit",
        31 => "collision (abnormal current)",
        32 => "three-point circle error",
        33 => "controller GPIO error",
        34 => "recording timeout",
        35 => "safety boundary reached",
        36 => "too many delay commands",
        37 => "abnormal motion in manual mode",
        38 => "abnormal joint angle",
        39 => "power-board master/slave communication error",
        40 => "error-free trajectory failure",
        41 => "invalid friction file",
        42 => "invalid calibration file",
        50..=53 => "force/torque sensor error",
        60 => "servo_j linear speed too high",
        110 => "base board communication error",
        111 => "external RS-485 error",
        _ => return format!("controller error {code}"),
    };
    format!("{text} (error {code})")
}

/// A controller warning code in words.
pub fn warn_text(code: u8) -> String {
    let text = match code {
        11 => "command cache full",
        12 => "parameter error",
        13 => "unknown command",
        14 => "no solution",
        15 => "modbus command buffer full",
        _ => return format!("controller warning {code}"),
    };
    format!("{text} (warning {code})")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_read_well() {
        assert_eq!(error_text(22), "self-collision (error 22)");
        assert_eq!(error_text(13), "servo motor 3 error");
        assert_eq!(error_text(99), "controller error 99");
        assert_eq!(warn_text(14), "no solution (warning 14)");
    }
}
