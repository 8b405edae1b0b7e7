//! The UFACTORY Lite 6 over its TCP protocol: framing, registers and codes, reports, the
//! command client, the [`Arm`](crate::arm::Arm) driver, and a protocol-faithful fake controller.

pub mod client;
pub mod codes;
pub mod driver;
pub mod fake;
pub mod proto;
pub mod report;

pub use driver::{Lite6Address, Lite6Arm};
pub use fake::{FakeLite6, FakeOptions, Fault, ReportFault};
