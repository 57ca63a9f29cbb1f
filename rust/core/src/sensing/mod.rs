//! What a robot sees: the LiDAR's line-of-sight visibility and the
//! footprint disc.
//!
//! The LiDAR model. A robot's viewpoint is the centre of the cell that
//! holds its centre (the grid is the sensor model's resolution); its
//! heading is exact. A cell is seen when its centre lies within range and
//! within the field of view of the heading, and the segment from the
//! viewpoint to that centre enters no occupied or unknown cell. "Enters"
//! is a supercover walk: where the segment passes exactly through a cell
//! corner, both cells beside the corner count, so diagonal walls are solid.
//! The target cell itself may be blocked (a wall's face is seen); the
//! viewpoint's own cell is always seen.
//!
//! Every segment runs between two cell centres, so its traversal depends
//! only on the offset between them. [`Geometry`] holds, once per sensor
//! range, the offsets inside the range disc, sorted by angle, each with the
//! cells its segment enters; [`Visibility`] holds, per free cell, the
//! 360-degree line-of-sight set as a bit window centred on the cell. A view
//! is then that window minus the blind wedge behind the heading.

pub mod footprint;
pub mod geometry;
pub mod in_sight;
pub mod visibility;

#[cfg(test)]
mod tests;

pub use footprint::{footprint_cells, footprint_rows};
pub use geometry::Geometry;
pub use in_sight::InSight;
pub use visibility::{any_in_window, or_bin_view, or_window, Visibility};
