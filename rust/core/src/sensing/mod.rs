//! What a robot sees: the LiDAR's line-of-sight visibility and the
//! footprint disc.
//!
//! The LiDAR model. Every cell is split into `SUBS` x `SUBS` sub-cells, and
//! a robot views from the centre of the sub-cell that holds its centre (at
//! most 1 / 6 cell from its true position); its heading is exact. A cell is
//! seen when its centre lies within range and within the field of view of
//! the heading, both measured from the viewpoint, and the segment from the
//! viewpoint to that centre enters no occupied or unknown cell. "Enters" is
//! a supercover walk: where the segment passes exactly through a cell
//! corner, both cells beside the corner count, so diagonal walls are solid.
//! The target cell itself may be blocked (a wall's face is seen); the
//! viewpoint's own cell is always seen.
//!
//! Every segment runs from one of `SUBS`^2 points of a cell to another
//! cell's centre, so its traversal depends only on the sub-cell and the
//! offset between the cells. [`Geometry`] holds, once per sensor range and
//! sub-cell, the offsets inside the range disc, sorted by angle, each with
//! the cells its segment enters; [`Visibility`] holds, per free cell, the
//! 360-degree line-of-sight set of each sub-cell as a bit window centred on
//! the cell, plus the cells seen from all of them (what a robot anywhere in
//! the cell sees) and the cells that see it so (where to stand to see it).
//! A view is a window minus the blind wedge behind the heading.

pub mod footprint;
pub mod geometry;
pub mod in_sight;
pub mod scan;
pub mod visibility;

#[cfg(test)]
mod tests;

pub use footprint::{
    cell_box, footprint_box, footprint_cells, footprint_rows, footprint_rows_in, gap,
};
pub use geometry::Geometry;
pub use in_sight::InSight;
pub use visibility::{any_in_window, or_bin_view, or_window, Sight, Visibility};
