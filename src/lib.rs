//! armlab: the runtime of a ROB 550 robot-arm lab station: kinematics, configs, the arm and its
//! safety layer, the simulator, Lua task scripts and the CLI.
//!
//! Units are millimetres and radians everywhere; degrees appear only in text for people.
//!
//! ```
//! use armlab::kin::load::load_robot;
//! use armlab::kin::{EndPoint, FkMethod};
//!
//! let lite6 = load_robot("lite6")?;
//! // At q = 0 the lab's grasp point is 85 mm below the flange at (87, 0, 154.2) mm.
//! let tool = lite6.fk(FkMethod::Dh, &[0.0; 6], EndPoint::Tool)?;
//! assert!((tool.p.x - 87.0).abs() < 1e-9 && (tool.p.z - 69.2).abs() < 1e-9);
//! // Every closed-form IK solution of that pose reproduces it.
//! let seed = lite6.pose("home").expect("home pose");
//! for q in lite6.ik(&tool, EndPoint::Tool, &seed)?.as_slice() {
//!     let back = lite6.fk(FkMethod::Pox, q, EndPoint::Tool)?;
//!     assert!((back.p - tool.p).norm() < 1e-6);
//! }
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod arm;
pub mod camera;
pub mod cli;
pub mod config;
pub mod events;
pub mod fsutil;
pub mod kin;
#[cfg(test)]
mod layers;
pub mod lm;
pub mod provenance;
pub mod report;
pub mod runtime;
pub mod script;
pub mod session;
pub mod shown;
pub mod sim;
pub mod stats;
pub mod suggest;
pub mod tui;
pub mod vision;
