//! The Dynamixel X-series facts a robot config's `[servos]` table is written in: the model
//! names and numbers, and the position units (ticks). The control table and the protocol are
//! the driver's (`arm::dynamixel`).

/// Model numbers.
pub mod model {
    /// XM430-W350.
    pub const XM430_W350: u16 = 1020;
    /// XL430-W250.
    pub const XL430_W250: u16 = 1060;
}

/// A model name for a model number.
pub fn model_name(n: u16) -> String {
    match n {
        model::XM430_W350 => "XM430-W350".into(),
        model::XL430_W250 => "XL430-W250".into(),
        other => format!("model {other}"),
    }
}

/// The model number for a name in the robot config.
pub fn model_number(name: &str) -> Option<u16> {
    match name {
        "XM430-W350" => Some(model::XM430_W350),
        "XL430-W250" => Some(model::XL430_W250),
        _ => None,
    }
}

/// Position units: rad per tick (4096 a turn).
pub const TICK_RAD: f64 = std::f64::consts::TAU / 4096.0;
/// The middle tick (the servo's zero).
pub const CENTRE_TICK: i32 = 2048;
