//! Episodes: scenarios and their start zones, the env that resets a
//! world, and the batched env that steps many.

pub mod env;
pub mod scenario;
pub mod vector;
