//! The integration tests, in one test binary (one link of the crate with OpenCV, librealsense's
//! stubs, plotters and mlua instead of one per file): each file of this folder is a module
//! with its own job, named in its `//!`; `common` is what they share. Through the library
//! (a station assembled in-process, the simulator, the fake controllers over loopback and a
//! pty) and through the built binary (`CARGO_BIN_EXE_armlab`, run from a station folder of its
//! own). `ARMLAB_FULL=1` turns on the full sets ([`common::full`]). The `realsense` feature's
//! tests are their own target (tests/realsense.rs).

mod common;

mod api_fields;
mod arm_in_view;
mod blocks;
mod camera_sim;
mod checks;
mod cli_kinematics;
mod cli_run;
mod config_errors;
mod dashboard;
mod docs;
mod events;
mod foreign_frames;
mod foxglove;
mod freezers;
mod hidden_tags;
mod hostile_corpus;
mod intrinsics;
mod jobs;
mod kinematics;
mod lint;
mod lite6;
mod lua_runtime;
mod pick_place;
mod python_sdk;
mod reload;
mod renderer;
mod replay_folders;
mod rx200;
mod rx200_station;
mod safety;
mod sag;
mod sessions;
mod sizes;
mod stock_binary;
mod string_errors;
mod teach_repeat;
mod workcell_literals;
