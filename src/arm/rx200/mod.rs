//! The Interbotix ReactorX-200 on its Dynamixel bus: the driver behind the [`Arm`](crate::arm::Arm)
//! trait and a fake bus that answers as its seven servos do.

pub mod driver;
pub mod fake;
mod setup;

pub use driver::{Rx200Address, Rx200Arm};
pub use fake::{FakeFault, FakeRx200};
