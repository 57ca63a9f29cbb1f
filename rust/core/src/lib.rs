//! robocover-core: the multi-robot area-coverage engine.
//!
//! Everything the Python package shows comes from here: maps and scenarios,
//! LiDAR visibility with true line of sight, differential-drive robots and
//! their candidate trajectories, detection counts, the fixed-length state
//! encoding and the metrics. This crate has no Python dependency, so
//! `cargo test` runs without an interpreter.
//!
//! The source is grouped by layer, each using only the layers above it
//! in this list (a test, `tests/layers.rs`, keeps it so):
//!
//! | layer | holds |
//! |---|---|
//! | [`error`], [`rng`], [`config`], [`threads`], [`bytes`] | the error type, the seeded stream, every tunable number, fork-safe thread pools, the snapshot byte format |
//! | [`grid`] | occupancy maps, bit grids, map files, angles |
//! | [`sensing`] | LiDAR line-of-sight tables, in-sight counts, the footprint disc |
//! | [`robot`] | diff-drive kinematics, the fifteen candidates, the radio model |
//! | [`world`] | the static map model, counts, ranking, guidance, components, the step |
//! | [`obs`] | the 256 + 5N + 15 encoding and the metrics |
//! | [`episode`] | scenarios, start poses, the resetting env, the batched env |
//! | [`mcts`], [`render`] | the planner and the frames |

pub mod bytes;
pub mod config;
pub mod episode;
pub mod error;
pub mod grid;
pub mod mcts;
pub mod obs;
pub mod render;
pub mod rng;
pub mod robot;
pub mod sensing;
pub mod threads;
pub mod world;

pub use config::{ActionSet, Config, CountRule, SensorKind};
pub use episode::env::Env;
pub use error::{Error, Result};
pub use grid::map::Map;
pub use world::model::MapModel;
pub use world::World;
