//! The occupancy grid and its frame.
//!
//! Row 0 is the lowest y. Cell (r, c) covers
//! x in [ox + c*res, ox + (c+1)*res) and y in [oy + r*res, oy + (r+1)*res).

use crate::error::{short, Error, Result};

pub const FREE: u8 = 0;
pub const OCCUPIED: u8 = 1;
pub const UNKNOWN: u8 = 255;

/// Largest grid a map may hold; the engine's own limit on the visibility
/// tables is tighter and is checked when a world is built.
pub const MAX_CELLS: usize = 1 << 24;
/// The map resolutions accepted, metres per cell: from a millimetre scan to
/// 10 m blocks; beyond them positions, ranges and the encoding's
/// normalisations lose their precision (1e154 m gave NaN observations).
pub const MIN_RESOLUTION: f64 = 0.001;
pub const MAX_RESOLUTION: f64 = 10.0;
/// Farthest a map's origin may lie from 0, metres.
pub const MAX_ORIGIN: f64 = 1e6;

#[derive(Clone, Debug, PartialEq)]
pub struct Map {
    rows: usize,
    cols: usize,
    resolution: f64,
    /// 1 / resolution where that is exact (a power of two), so that
    /// metres turn into cells by a multiplication giving the division's
    /// result bit for bit.
    exact_inverse: Option<f64>,
    origin: [f64; 3],
    grid: Vec<u8>,
}

impl Map {
    /// Refuses a grid shape with no cell or more than [`MAX_CELLS`].
    pub fn check_size(rows: usize, cols: usize) -> Result<()> {
        if rows == 0 || cols == 0 {
            return Err(Error::Map(format!(
                "map grid is empty (shape ({rows}, {cols})); it needs a row and a column at least"
            )));
        }
        if rows.saturating_mul(cols) > MAX_CELLS {
            return Err(Error::Map(format!(
                "map grid of {rows} x {cols} cells is larger than the {MAX_CELLS}-cell limit"
            )));
        }
        Ok(())
    }

    /// Validates and builds a map. `grid` is row-major, row 0 lowest y,
    /// values 0 (free), 1 (occupied) or 255 (unknown).
    pub fn new(
        rows: usize,
        cols: usize,
        grid: Vec<u8>,
        resolution: f64,
        origin: [f64; 3],
    ) -> Result<Map> {
        Map::check_size(rows, cols)?;
        if grid.len() != rows * cols {
            return Err(Error::Map(format!(
                "map grid has {} values for shape ({rows}, {cols})",
                grid.len()
            )));
        }
        if !(MIN_RESOLUTION..=MAX_RESOLUTION).contains(&resolution) {
            return Err(Error::Map(format!(
                "map resolution must be in [{MIN_RESOLUTION}, {MAX_RESOLUTION}] m per cell, got {}",
                short(resolution)
            )));
        }
        if origin
            .iter()
            .any(|v| !v.is_finite() || v.abs() > MAX_ORIGIN)
        {
            return Err(Error::Map(format!(
                "map origin must be finite and within {} m of 0 (where f64 still resolves \
                 millimetres), got [{}]",
                short(MAX_ORIGIN),
                origin.map(short).join(", ")
            )));
        }
        if origin[2].abs() > 1e-9 {
            return Err(Error::Map(format!(
                "map origin yaw must be 0 (rotated maps are not supported), got {}",
                origin[2]
            )));
        }
        if let Some(i) = grid
            .iter()
            .position(|&v| !matches!(v, FREE | OCCUPIED | UNKNOWN))
        {
            return Err(Error::Map(format!(
                "map cell (row {}, col {}) has value {}; expected 0 (free), 1 (occupied) or 255 (unknown)",
                i / cols,
                i % cols,
                grid[i]
            )));
        }
        if !grid.contains(&FREE) {
            return Err(Error::Map("map has no free cell (value 0)".into()));
        }
        let inverse = 1.0 / resolution;
        let power_of_two = resolution.to_bits() & ((1u64 << 52) - 1) == 0;
        Ok(Map {
            rows,
            cols,
            resolution,
            exact_inverse: (power_of_two && inverse.is_finite()).then_some(inverse),
            origin,
            grid,
        })
    }

    pub fn rows(&self) -> usize {
        self.rows
    }

    pub fn cols(&self) -> usize {
        self.cols
    }

    pub fn cells(&self) -> usize {
        self.rows * self.cols
    }

    pub fn resolution(&self) -> f64 {
        self.resolution
    }

    pub fn origin(&self) -> [f64; 3] {
        self.origin
    }

    pub fn grid(&self) -> &[u8] {
        &self.grid
    }

    /// Extent along x, metres.
    pub fn width(&self) -> f64 {
        self.cols as f64 * self.resolution
    }

    /// Extent along y, metres.
    pub fn height(&self) -> f64 {
        self.rows as f64 * self.resolution
    }

    #[inline]
    pub fn value(&self, r: usize, c: usize) -> u8 {
        self.grid[r * self.cols + c]
    }

    /// True for occupied and unknown cells: both block motion and sight.
    #[inline]
    pub fn blocks(&self, r: usize, c: usize) -> bool {
        self.grid[r * self.cols + c] != FREE
    }

    /// `metres / resolution`.
    #[inline]
    pub fn in_cells(&self, metres: f64) -> f64 {
        match self.exact_inverse {
            Some(inv) => metres * inv,
            None => self.divided(metres),
        }
    }

    /// Kept out of line: inlined, the division is computed beside the
    /// product and one of them picked, so every call paid for it.
    #[cold]
    #[inline(never)]
    fn divided(&self, metres: f64) -> f64 {
        metres / self.resolution
    }

    /// The cell holding world point (x, y), if it lies on the map.
    #[inline]
    pub fn cell_of(&self, x: f64, y: f64) -> Option<(usize, usize)> {
        self.locate(x, y).map(|(r, c, _, _)| (r, c))
    }

    /// The cell holding (x, y) and, with every cell split into `subs` x
    /// `subs` squares, the row-major index of the square holding it.
    #[inline]
    pub fn sub_cell_of(&self, x: f64, y: f64, subs: usize) -> Option<(usize, usize, usize)> {
        let (r, c, cy, cx) = self.locate(x, y)?;
        // v - i lies in [0, 1): through u32, as in `locate`, the cast costs
        // half the instructions of usize's.
        let part =
            |v: f64, i: usize| (((v - i as f64) * subs as f64) as u32 as usize).min(subs - 1);
        Some((r, c, part(cy, r) * subs + part(cx, c)))
    }

    /// The cell (r, c) holding (x, y) and the point in cell units from the
    /// map's origin (rows, then columns).
    #[inline]
    fn locate(&self, x: f64, y: f64) -> Option<(usize, usize, f64, f64)> {
        let c = self.in_cells(x - self.origin[0]);
        let r = self.in_cells(y - self.origin[1]);
        // Truncation is floor for the non-negative values that pass (NaN
        // fails). Through u32, which saturates above any grid side
        // (MAX_CELLS), the casts take half the instructions of usize's.
        let (ci, ri) = (c as u32 as usize, r as u32 as usize);
        (c >= 0.0 && r >= 0.0 && ci < self.cols && ri < self.rows).then_some((ri, ci, r, c))
    }

    /// World coordinates of the centre of cell (r, c).
    #[inline]
    pub fn centre(&self, r: usize, c: usize) -> (f64, f64) {
        (
            self.origin[0] + (c as f64 + 0.5) * self.resolution,
            self.origin[1] + (r as f64 + 0.5) * self.resolution,
        )
    }

    /// True when (x, y) lies inside the map's extent.
    pub fn contains(&self, x: f64, y: f64) -> bool {
        self.cell_of(x, y).is_some()
    }

    /// A coarser copy: each block of `factor x factor` cells becomes one
    /// cell, occupied if any cell in it is occupied, else unknown if most
    /// of it is unknown, else free. Used to bring fine ROS maps (0.05 m) to
    /// the engine's sensor resolution.
    pub fn coarsen(&self, resolution: f64) -> Result<Map> {
        if !(resolution.is_finite() && resolution > 0.0) {
            return Err(Error::Map(format!(
                "target resolution must be a finite number > 0, got {resolution}"
            )));
        }
        let ratio = resolution / self.resolution;
        let factor = ratio.round();
        if factor < 1.0 || (ratio - factor).abs() > 1e-6 * ratio.max(1.0) {
            return Err(Error::Map(format!(
                "target resolution {resolution} m must be a whole multiple of the map's {} m",
                self.resolution
            )));
        }
        let f = factor as usize;
        if f == 1 {
            return Ok(self.clone());
        }
        let (rows, cols) = (self.rows.div_ceil(f), self.cols.div_ceil(f));
        let mut grid = vec![FREE; rows * cols];
        for r in 0..rows {
            for c in 0..cols {
                let (mut occupied, mut unknown, mut total) = (false, 0usize, 0usize);
                for rr in r * f..((r + 1) * f).min(self.rows) {
                    for cc in c * f..((c + 1) * f).min(self.cols) {
                        total += 1;
                        match self.value(rr, cc) {
                            OCCUPIED => occupied = true,
                            UNKNOWN => unknown += 1,
                            _ => {}
                        }
                    }
                }
                grid[r * cols + c] = if occupied {
                    OCCUPIED
                } else if 2 * unknown > total {
                    UNKNOWN
                } else {
                    FREE
                };
            }
        }
        Map::new(rows, cols, grid, resolution, self.origin)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn small() -> Map {
        // 2 rows x 3 cols, row 0 lowest y.
        Map::new(2, 3, vec![0, 1, 0, 255, 0, 0], 0.5, [1.0, 2.0, 0.0]).unwrap()
    }

    #[test]
    fn frame_follows_the_contract() {
        let m = small();
        assert_eq!(m.cell_of(1.0, 2.0), Some((0, 0)));
        assert_eq!(m.cell_of(1.74, 2.51), Some((1, 1)));
        assert_eq!(m.cell_of(0.99, 2.0), None);
        assert_eq!(m.cell_of(2.5, 2.0), None);
        assert_eq!(m.centre(1, 2), (2.25, 2.75));
        assert!(m.blocks(0, 1) && m.blocks(1, 0) && !m.blocks(1, 1));
        assert_eq!((m.width(), m.height()), (1.5, 1.0));
    }

    #[test]
    fn bad_maps_are_named() {
        let err = |r, c, g: Vec<u8>, res, o| Map::new(r, c, g, res, o).unwrap_err().to_string();
        assert!(err(1, 2, vec![0, 7], 0.5, [0.0; 3]).contains("value 7"));
        assert!(err(1, 2, vec![1, 1], 0.5, [0.0; 3]).contains("no free cell"));
        assert!(err(1, 2, vec![0, 0], f64::NAN, [0.0; 3]).contains("resolution"));
        assert!(err(1, 2, vec![0, 0], 0.5, [f64::INFINITY, 0.0, 0.0]).contains("origin"));
        assert!(err(1, 2, vec![0, 0], 0.5, [0.0, 0.0, 0.3]).contains("yaw"));
        assert!(err(0, 2, vec![], 0.5, [0.0; 3]).contains("empty"));
        assert!(err(5000, 5000, vec![], 0.5, [0.0; 3]).contains("-cell limit"));
    }

    #[test]
    fn coarsen_keeps_obstacles() {
        let m = Map::new(2, 4, vec![0, 0, 0, 1, 255, 255, 0, 0], 0.25, [0.0; 3]).unwrap();
        let c = m.coarsen(0.5).unwrap();
        assert_eq!((c.rows(), c.cols()), (1, 2));
        assert_eq!(c.grid(), &[FREE, OCCUPIED]);
        assert!(m.coarsen(0.6).is_err());
    }
}
