//! What the world shows the outside: the fixed-length encoding and the
//! metrics.

pub mod encoding;
pub mod metrics;
