//! The robot layer: differential-drive motion, the candidate
//! trajectories and the radio model.

pub mod candidates;
pub mod comm;
pub mod kinematics;
