//! The X-series control table (XM430-W350, XL430-W250; e-Manual), the addresses the driver and
//! the fake use: (address, size in bytes). EEPROM (below 64) can be written with torque off only.

/// A control-table entry: address and size (bytes).
pub type Entry = (u16, u16);

/// Model Number (read only).
pub const MODEL_NUMBER: Entry = (0, 2);
/// Firmware Version (read only).
pub const FIRMWARE_VERSION: Entry = (6, 1);
/// ID.
pub const ID: Entry = (7, 1);
/// Baud Rate (3 = 1 Mbps).
pub const BAUD_RATE: Entry = (8, 1);
/// Return Delay Time (× 2 µs).
pub const RETURN_DELAY: Entry = (9, 1);
/// Drive Mode: bit 0 reverse, bit 2 time-based profile.
pub const DRIVE_MODE: Entry = (10, 1);
/// Operating Mode.
pub const OPERATING_MODE: Entry = (11, 1);
/// Secondary (Shadow) ID: the servo also obeys writes to this ID, and never answers them.
pub const SECONDARY_ID: Entry = (12, 1);
/// Homing Offset (ticks).
pub const HOMING_OFFSET: Entry = (20, 4);
/// Temperature Limit (°C).
pub const TEMPERATURE_LIMIT: Entry = (31, 1);
/// Max Voltage Limit (0.1 V).
pub const MAX_VOLTAGE: Entry = (32, 2);
/// Min Voltage Limit (0.1 V).
pub const MIN_VOLTAGE: Entry = (34, 2);
/// PWM Limit.
pub const PWM_LIMIT: Entry = (36, 2);
/// Current Limit (× 2.69 mA).
pub const CURRENT_LIMIT: Entry = (38, 2);
/// Velocity Limit (× 0.229 rpm).
pub const VELOCITY_LIMIT: Entry = (44, 4);
/// Max Position Limit (ticks).
pub const MAX_POSITION: Entry = (48, 4);
/// Min Position Limit (ticks).
pub const MIN_POSITION: Entry = (52, 4);
/// Shutdown: which hardware errors turn the torque off.
pub const SHUTDOWN: Entry = (63, 1);
/// Torque Enable.
pub const TORQUE_ENABLE: Entry = (64, 1);
/// LED.
pub const LED: Entry = (65, 1);
/// Status Return Level (2 = answer everything).
pub const STATUS_RETURN_LEVEL: Entry = (68, 1);
/// Hardware Error Status (read only).
pub const HARDWARE_ERROR: Entry = (70, 1);
/// Goal PWM (signed, ±885).
pub const GOAL_PWM: Entry = (100, 2);
/// Goal Current (signed, × 2.69 mA).
pub const GOAL_CURRENT: Entry = (102, 2);
/// Goal Velocity (signed, × 0.229 rpm).
pub const GOAL_VELOCITY: Entry = (104, 4);
/// Profile Acceleration (time-based: ms of ramp).
pub const PROFILE_ACCELERATION: Entry = (108, 4);
/// Profile Velocity (time-based: ms of the whole move).
pub const PROFILE_VELOCITY: Entry = (112, 4);
/// Goal Position (ticks).
pub const GOAL_POSITION: Entry = (116, 4);
/// Realtime Tick (ms, wraps at 32767).
pub const REALTIME_TICK: Entry = (120, 2);
/// Moving (1 while the profile runs).
pub const MOVING: Entry = (122, 1);
/// Present PWM.
pub const PRESENT_PWM: Entry = (124, 2);
/// Present Current (signed, × 2.69 mA).
pub const PRESENT_CURRENT: Entry = (126, 2);
/// Present Velocity (signed, × 0.229 rpm).
pub const PRESENT_VELOCITY: Entry = (128, 4);
/// Present Position (ticks).
pub const PRESENT_POSITION: Entry = (132, 4);
/// Present Input Voltage (0.1 V).
pub const PRESENT_VOLTAGE: Entry = (144, 2);
/// Present Temperature (°C).
pub const PRESENT_TEMPERATURE: Entry = (146, 1);
/// The size of the control table the fake keeps (through Present Temperature and the
/// indirect-address area's start; bytes).
pub const TABLE_SIZE: usize = 148;

/// The block the driver reads every cycle: Present Current through Present Temperature.
pub const STATE_BLOCK: Entry = (126, 21);

/// Operating modes.
pub mod mode {
    /// Current control.
    pub const CURRENT: u8 = 0;
    /// Velocity control.
    pub const VELOCITY: u8 = 1;
    /// Position control (one turn).
    pub const POSITION: u8 = 3;
    /// Extended position (multi-turn).
    pub const EXTENDED_POSITION: u8 = 4;
    /// Current-based position.
    pub const CURRENT_POSITION: u8 = 5;
    /// PWM (voltage) control: how Interbotix drives its gripper.
    pub const PWM: u8 = 16;
}

/// Drive Mode bit 0: reverse direction.
pub const DRIVE_REVERSE: u8 = 0x01;
/// Drive Mode bit 2: time-based profile (Profile Velocity / Acceleration are ms).
pub const DRIVE_TIME_BASED: u8 = 0x04;

pub use crate::config::dynamixel::{model, model_name, model_number};

/// Hardware Error Status bits.
pub mod hw {
    /// Input voltage out of the limits.
    pub const VOLTAGE: u8 = 0x01;
    /// Overheating.
    pub const OVERHEAT: u8 = 0x04;
    /// Motor encoder.
    pub const ENCODER: u8 = 0x08;
    /// Electrical shock.
    pub const SHOCK: u8 = 0x10;
    /// Overload.
    pub const OVERLOAD: u8 = 0x20;
}

/// Hardware Error Status in words ("overload, overheating"), with what to do.
pub fn hardware_error_text(bits: u8) -> String {
    let mut parts = Vec::new();
    if bits & hw::VOLTAGE != 0 {
        parts.push("input voltage out of range (check the 12 V supply)");
    }
    if bits & hw::OVERHEAT != 0 {
        parts.push("overheating (let it cool; lighten the load)");
    }
    if bits & hw::ENCODER != 0 {
        parts.push("motor encoder fault");
    }
    if bits & hw::SHOCK != 0 {
        parts.push("electrical shock (check the wiring)");
    }
    if bits & hw::OVERLOAD != 0 {
        parts.push("overload (the joint is blocked or carries too much)");
    }
    if bits & !(hw::VOLTAGE | hw::OVERHEAT | hw::ENCODER | hw::SHOCK | hw::OVERLOAD) != 0 {
        parts.push("an undefined error bit");
    }
    if parts.is_empty() {
        "no hardware error".into()
    } else {
        parts.join(", ")
    }
}

/// Present Velocity units: rad/s per count (0.229 rpm).
pub const VELOCITY_UNIT_RAD_S: f64 = 0.229 * std::f64::consts::TAU / 60.0;
/// Present Current units: A per count (2.69 mA).
pub const CURRENT_UNIT_A: f64 = 0.00269;
pub use crate::config::dynamixel::{CENTRE_TICK, TICK_RAD};
