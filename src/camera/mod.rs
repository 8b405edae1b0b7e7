//! Cameras: the pinhole model, frames, and (later) the backends behind one trait.

pub mod model;
