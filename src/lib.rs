//! armlab: the runtime of a ROB 550 robot-arm lab station (kinematics, configs, CLI).
//!
//! Units are millimetres and radians everywhere; degrees appear only in text for people.

pub mod arm;
pub mod cli;
pub mod config;
pub mod fsutil;
pub mod kin;
pub mod runtime;
pub mod script;
pub mod stats;
