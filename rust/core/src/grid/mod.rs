//! The grid layer: occupancy maps, bit grids over them, map files and the
//! angle arithmetic everything above shares.

pub mod angle;
pub mod bits;
pub mod map;
pub mod mapio;
