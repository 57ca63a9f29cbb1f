//! robocover-core: the multi-robot area-coverage engine.
//!
//! Everything the Python package shows comes from here: maps and scenarios,
//! LiDAR visibility with true line of sight, differential-drive robots and
//! their candidate trajectories, detection counts, the fixed-length state
//! encoding and the metrics. This crate has no Python dependency, so
//! `cargo test` runs without an interpreter.
//!
//! The pieces, in data-flow order:
//! [`map`] (occupancy grid) → [`model`] (static tables shared by every
//! clone) → [`world`] (robots, counts, one step) → [`encoding`] (the
//! 256 + 5N + 15 observation) and [`metrics`]. [`env`] wraps a world with
//! its scenario, seeds and resets.

pub mod actions;
pub mod bits;
pub mod comm;
pub mod config;
pub mod coverage;
pub mod encoding;
pub mod env;
pub mod error;
pub mod guide;
pub mod kinematics;
pub mod map;
pub mod mapio;
pub mod mcts;
pub mod metrics;
pub mod model;
pub mod render;
pub mod rng;
pub mod scenario;
pub mod sensor;
pub mod vector;
pub mod world;

pub use config::{ActionSet, Config, SensorKind};
pub use env::Env;
pub use error::{Error, Result};
pub use map::Map;
pub use model::MapModel;
pub use world::World;
