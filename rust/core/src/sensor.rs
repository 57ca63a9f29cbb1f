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

use std::f64::consts::PI;

use rayon::prelude::*;

use crate::bits::{or64, read64, words_for, GridBits};
use crate::map::Map;

/// Heading bins of the precomputed field-of-view masks used to score
/// candidate trajectories (the count update itself is exact).
pub const HEADING_BINS: usize = 32;

/// `a.rem_euclid(2 pi)`, without the division for angles within one turn
/// of zero (where the remainder is `a` or `a + 2 pi`, exactly as
/// `rem_euclid` computes it).
#[inline]
pub fn rem_turn(a: f64) -> f64 {
    const TURN: f64 = 2.0 * PI;
    if (0.0..TURN).contains(&a) {
        a
    } else if a > -TURN && a < 0.0 {
        a + TURN
    } else {
        a.rem_euclid(TURN)
    }
}

/// Wraps an angle into (-pi, pi].
#[inline]
pub fn wrap_pi(a: f64) -> f64 {
    let w = rem_turn(a);
    if w > PI {
        w - 2.0 * PI
    } else {
        w
    }
}

/// The heading bin that holds heading `theta`.
#[inline]
pub fn heading_bin(theta: f64) -> usize {
    let t = rem_turn(theta) / (2.0 * PI);
    ((t * HEADING_BINS as f64) as usize).min(HEADING_BINS - 1)
}

#[derive(Clone, Copy, Debug)]
pub struct Offset {
    pub dr: i16,
    pub dc: i16,
    /// atan2(dr, dc) in (-pi, pi].
    pub angle: f64,
    /// Where the offset sits in a window: word index and bit.
    word: u32,
    bit: u32,
}

/// Translation-invariant tables of a sensor range and field of view.
#[derive(Clone, Debug)]
pub struct Geometry {
    /// Range in cells (floor of range / resolution).
    pub radius: usize,
    /// Window side: 2 * radius + 1 rows and bits.
    pub side: usize,
    /// u64 words per window row.
    pub words: usize,
    /// Half the field of view, radians.
    pub half_fov: f64,
    /// Offsets within range, sorted by angle; (0, 0) is not among them.
    pub offsets: Vec<Offset>,
    line_start: Vec<u32>,
    line_cells: Vec<(i16, i16)>,
    /// Per heading bin: offsets within the field of view of the bin's
    /// centre heading, as a window (side rows x words).
    bin_masks: Vec<u64>,
    /// `prefix[k]`: how many offsets lie below the k-th of `PREFIX_BINS`
    /// equal angle steps from -pi; `prefix_masks[k]` those offsets as a
    /// window. A wedge is then two masks and two short partial runs.
    prefix: Vec<usize>,
    prefix_masks: Vec<u64>,
}

const PREFIX_BINS: usize = 256;

/// Cells that the segment from the centre of cell (0, 0) to the centre of
/// cell (dr, dc) enters, without its two end cells, in walking order.
pub fn segment_cells(dr: i32, dc: i32) -> Vec<(i32, i32)> {
    let (ax, ay, sx, sy) = (dc.abs() as i64, dr.abs() as i64, dc.signum(), dr.signum());
    let (mut x, mut y) = (0i64, 0i64);
    let mut out = Vec::new();
    // The segment crosses x = i + 1/2 at t = (2i+1) / (2 ax) and y = j + 1/2
    // at t = (2j+1) / (2 ay); comparing the cross-multiplied numerators
    // keeps the walk exact.
    while (x, y) != (ax, ay) {
        let tx = if x < ax { (2 * x + 1) * ay } else { i64::MAX };
        let ty = if y < ay { (2 * y + 1) * ax } else { i64::MAX };
        if tx < ty {
            x += 1;
        } else if ty < tx {
            y += 1;
        } else {
            out.push((x + 1, y));
            out.push((x, y + 1));
            x += 1;
            y += 1;
        }
        out.push((x, y));
    }
    out.pop();
    out.into_iter()
        .map(|(x, y)| (sy * y as i32, sx * x as i32))
        .collect()
}

impl Geometry {
    /// The (radius in cells, half field of view) a range and field of view
    /// give, without building the tables.
    pub fn sizes(range_cells: f64, fov_deg: f64) -> (usize, f64) {
        (
            (range_cells + 1e-9).floor() as usize,
            fov_deg.to_radians() / 2.0,
        )
    }

    pub fn new(range_cells: f64, fov_deg: f64) -> Geometry {
        let (radius, half_fov) = Geometry::sizes(range_cells, fov_deg);
        let side = 2 * radius + 1;
        let words = words_for(side);
        let limit = range_cells * range_cells + 1e-9;
        let mut offsets = Vec::new();
        let rad = radius as i32;
        for dr in -rad..=rad {
            for dc in -rad..=rad {
                if (dr, dc) != (0, 0) && ((dr * dr + dc * dc) as f64) <= limit {
                    let (row, col) = ((dr + rad) as usize, (dc + rad) as usize);
                    offsets.push(Offset {
                        dr: dr as i16,
                        dc: dc as i16,
                        angle: (dr as f64).atan2(dc as f64),
                        word: (row * words + col / 64) as u32,
                        bit: (col % 64) as u32,
                    });
                }
            }
        }
        // Ties in angle are ordered by distance so the order is total.
        offsets.sort_by(|a, b| {
            a.angle
                .total_cmp(&b.angle)
                .then((a.dr.abs() + a.dc.abs()).cmp(&(b.dr.abs() + b.dc.abs())))
        });
        let mut line_start = Vec::with_capacity(offsets.len() + 1);
        let mut line_cells = Vec::new();
        for o in &offsets {
            line_start.push(line_cells.len() as u32);
            for (r, c) in segment_cells(o.dr as i32, o.dc as i32) {
                line_cells.push((r as i16, c as i16));
            }
        }
        line_start.push(line_cells.len() as u32);
        let prefix: Vec<usize> = (0..=PREFIX_BINS)
            .map(|k| {
                let bound = -PI + k as f64 * 2.0 * PI / PREFIX_BINS as f64;
                if k == PREFIX_BINS {
                    offsets.len()
                } else {
                    offsets.partition_point(|o| o.angle < bound)
                }
            })
            .collect();
        let mut geo = Geometry {
            radius,
            side,
            words,
            half_fov,
            offsets,
            line_start,
            line_cells,
            bin_masks: vec![0; HEADING_BINS * side * words],
            prefix_masks: vec![0; (PREFIX_BINS + 1) * side * words],
            prefix,
        };
        let n = side * words;
        for k in 1..=PREFIX_BINS {
            let (done, rest) = geo.prefix_masks.split_at_mut(k * n);
            let mask = &mut rest[..n];
            mask.copy_from_slice(&done[(k - 1) * n..]);
            for o in &geo.offsets[geo.prefix[k - 1]..geo.prefix[k]] {
                mask[o.word as usize] |= 1u64 << o.bit;
            }
        }
        for b in 0..HEADING_BINS {
            let heading = (b as f64 + 0.5) * 2.0 * PI / HEADING_BINS as f64;
            let mut mask = vec![0u64; side * words];
            geo.set_bit(&mut mask, 0, 0);
            for o in &geo.offsets {
                if wrap_pi(o.angle - heading).abs() <= half_fov {
                    geo.set_bit(&mut mask, o.dr, o.dc);
                }
            }
            geo.bin_masks[b * side * words..(b + 1) * side * words].copy_from_slice(&mask);
        }
        geo
    }

    pub fn window_len(&self) -> usize {
        self.side * self.words
    }

    #[inline]
    fn bit(&self, dr: i16, dc: i16) -> (usize, u64) {
        let row = (dr as isize + self.radius as isize) as usize;
        let col = (dc as isize + self.radius as isize) as usize;
        (row * self.words + col / 64, 1u64 << (col % 64))
    }

    #[inline]
    fn set_bit(&self, window: &mut [u64], dr: i16, dc: i16) {
        let (i, m) = self.bit(dr, dc);
        window[i] |= m;
    }

    fn line(&self, j: usize) -> &[(i16, i16)] {
        &self.line_cells[self.line_start[j] as usize..self.line_start[j + 1] as usize]
    }

    /// Clears from `window` the offsets outside every field of view whose
    /// heading lies in [lo, hi] (radians, hi >= lo): the blind wedge is
    /// the open interval (hi + h, lo - h + 2 pi).
    pub fn clear_blind(&self, window: &mut [u64], lo: f64, hi: f64) {
        let blind = 2.0 * PI - 2.0 * self.half_fov - (hi - lo);
        if blind <= 0.0 {
            return;
        }
        let start = wrap_pi(hi + self.half_fov);
        let end = start + blind;
        if end > PI {
            self.clear_run(window, start, PI + 1.0);
            self.clear_run(window, -PI - 1.0, end - 2.0 * PI);
        } else {
            self.clear_run(window, start, end);
        }
    }

    /// Clears the offsets with angle in the open interval (lo, hi).
    fn clear_run(&self, window: &mut [u64], lo: f64, hi: f64) {
        let i0 = self.offsets.partition_point(|o| o.angle <= lo);
        let i1 = self.offsets.partition_point(|o| o.angle < hi);
        if i1 <= i0 {
            return;
        }
        // Whole prefix steps inside [i0, i1): k0 is the first step boundary
        // at or after i0, k1 the last at or before i1.
        let k0 = self.prefix.partition_point(|&p| p < i0);
        let k1 = self.prefix.partition_point(|&p| p <= i1) - 1;
        let clear_one = |window: &mut [u64], run: &[Offset]| {
            for o in run {
                window[o.word as usize] &= !(1u64 << o.bit);
            }
        };
        if k0 >= k1 {
            clear_one(window, &self.offsets[i0..i1]);
            return;
        }
        let n = self.window_len();
        let (upper, lower) = (
            &self.prefix_masks[k1 * n..][..n],
            &self.prefix_masks[k0 * n..][..n],
        );
        for ((w, u), l) in window.iter_mut().zip(upper).zip(lower) {
            *w &= !(u & !l);
        }
        clear_one(window, &self.offsets[i0..self.prefix[k0]]);
        clear_one(window, &self.offsets[self.prefix[k1]..i1]);
    }

    fn bin_mask(&self, bin: usize) -> &[u64] {
        let n = self.window_len();
        &self.bin_masks[bin * n..(bin + 1) * n]
    }
}

/// Per free cell: the 360-degree line-of-sight window.
#[derive(Clone, Debug)]
pub struct Visibility {
    slot: Vec<u32>,
    windows: Vec<u64>,
    window_len: usize,
}

const NO_SLOT: u32 = u32::MAX;

impl Visibility {
    /// Bytes the tables would take for `free_cells` cells.
    pub fn table_bytes(geo: &Geometry, free_cells: usize) -> usize {
        free_cells * geo.window_len() * 8
    }

    pub fn build(map: &Map, geo: &Geometry) -> Visibility {
        let (rows, cols) = (map.rows(), map.cols());
        let mut slot = vec![NO_SLOT; rows * cols];
        let mut free = Vec::new();
        for r in 0..rows {
            for c in 0..cols {
                if !map.blocks(r, c) {
                    slot[r * cols + c] = free.len() as u32;
                    free.push((r, c));
                }
            }
        }
        let n = geo.window_len();
        let mut windows = vec![0u64; free.len() * n];
        windows
            .par_chunks_mut(n.max(1))
            .zip(free.par_iter())
            .for_each(|(window, &(r, c))| line_of_sight(map, geo, r, c, window));
        Visibility {
            slot,
            windows,
            window_len: n,
        }
    }

    /// The 360-degree window of free cell (r, c); None for blocked cells.
    pub fn window(&self, cols: usize, r: usize, c: usize) -> Option<&[u64]> {
        let s = self.slot[r * cols + c];
        (s != NO_SLOT).then(|| &self.windows[s as usize * self.window_len..][..self.window_len])
    }
}

fn line_of_sight(map: &Map, geo: &Geometry, r: usize, c: usize, window: &mut [u64]) {
    let (rows, cols) = (map.rows() as i32, map.cols() as i32);
    let (r, c) = (r as i32, c as i32);
    geo.set_bit(window, 0, 0);
    'offsets: for (j, o) in geo.offsets.iter().enumerate() {
        let (tr, tc) = (r + o.dr as i32, c + o.dc as i32);
        if tr < 0 || tc < 0 || tr >= rows || tc >= cols {
            continue;
        }
        for &(lr, lc) in geo.line(j) {
            if map.blocks((r + lr as i32) as usize, (c + lc as i32) as usize) {
                continue 'offsets;
            }
        }
        geo.set_bit(window, o.dr, o.dc);
    }
}

/// ORs a window centred on cell (r, c) into a grid bitmap.
pub fn or_window(geo: &Geometry, window: &[u64], r: usize, c: usize, out: &mut GridBits) {
    let rad = geo.radius as isize;
    let col0 = c as isize - rad;
    // Only the window rows that lie on the map.
    let first = (rad - r as isize).max(0) as usize;
    let last = (out.rows() as isize - r as isize + rad).min(geo.side as isize) as usize;
    if geo.words == 1 && out.words_per_row() == 1 {
        // One word per row on both sides (as in count_in_view).
        let top = (r as isize - rad + first as isize) as usize;
        let rows = &mut out.words_mut()[top..];
        for (w, g) in window[first..last].iter().zip(rows) {
            *g |= if col0 >= 0 { w << col0 } else { w >> -col0 };
        }
        return;
    }
    for i in first..last {
        let gr = r as isize - rad + i as isize;
        let row = out.row_mut(gr as usize);
        for w in 0..geo.words {
            let v = window[i * geo.words + w];
            if v != 0 {
                or64(row, col0 + 64 * w as isize, v);
            }
        }
    }
}

/// Number of cells of `weights` inside `window` (centred on (r, c)) and
/// inside the field-of-view mask of heading bin `bin`.
pub fn count_in_view(
    geo: &Geometry,
    window: &[u64],
    bin: usize,
    r: usize,
    c: usize,
    weights: &GridBits,
) -> u32 {
    let rad = geo.radius as isize;
    let col0 = c as isize - rad;
    let mask = geo.bin_mask(bin);
    // Only the window rows that lie on the map.
    let first = (rad - r as isize).max(0) as usize;
    let last = (weights.rows() as isize - r as isize + rad).min(geo.side as isize) as usize;
    let ww = geo.words;
    let mut n = 0;
    if ww == 1 && weights.words_per_row() == 1 {
        // One word per row on both sides: the common case of maps up to
        // 64 cells wide with windows up to 63 cells.
        let rows = &weights.words()[(r as isize - rad + first as isize) as usize..];
        for ((w, m), g) in window[first..last].iter().zip(&mask[first..last]).zip(rows) {
            let aligned = if col0 >= 0 { g >> col0 } else { g << -col0 };
            n += (w & m & aligned).count_ones();
        }
        return n;
    }
    for i in first..last {
        let row = weights.row((r as isize - rad + i as isize) as usize);
        for w in 0..ww {
            let k = i * ww + w;
            let v = window[k] & mask[k];
            if v != 0 {
                n += (v & read64(row, col0 + 64 * w as isize)).count_ones();
            }
        }
    }
    n
}

/// True when some cell of `bits` lies inside `window` (centred on (r, c)).
pub fn any_in_window(geo: &Geometry, window: &[u64], r: usize, c: usize, bits: &GridBits) -> bool {
    let rad = geo.radius as isize;
    let col0 = c as isize - rad;
    let first = (rad - r as isize).max(0) as usize;
    let last = (bits.rows() as isize - r as isize + rad).min(geo.side as isize) as usize;
    (first..last).any(|i| {
        let row = bits.row((r as isize - rad + i as isize) as usize);
        (0..geo.words).any(|w| window[i * geo.words + w] & read64(row, col0 + 64 * w as isize) != 0)
    })
}

/// Calls `f(r, c)` for every cell whose area the disc of `radius` at
/// (x, y) overlaps (distance from the centre to the cell below `radius`).
pub fn footprint_cells(map: &Map, x: f64, y: f64, radius: f64, mut f: impl FnMut(usize, usize)) {
    let (ox, oy, res) = (map.origin()[0], map.origin()[1], map.resolution());
    // Cell span of the disc's bounding box, clipped to the map; truncation
    // is floor once the lower ends are clipped at zero.
    let span = |lo: f64, hi: f64, n: usize| -> Option<(usize, usize)> {
        let (a, b) = (map.in_cells(lo), map.in_cells(hi));
        if b < 0.0 || a >= n as f64 || a.is_nan() || b.is_nan() {
            return None;
        }
        Some((a.max(0.0) as usize, (b as usize).min(n - 1)))
    };
    let Some((c0, c1)) = span(x - radius - ox, x + radius - ox, map.cols()) else {
        return;
    };
    let Some((r0, r1)) = span(y - radius - oy, y + radius - oy, map.rows()) else {
        return;
    };
    let r2 = radius * radius;
    for r in r0..=r1 {
        let cy0 = oy + r as f64 * res;
        let dy = (cy0 - y).max(0.0).max(y - (cy0 + res));
        for c in c0..=c1 {
            let cx0 = ox + c as f64 * res;
            let dx = (cx0 - x).max(0.0).max(x - (cx0 + res));
            if dx * dx + dy * dy < r2 {
                f(r, c);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::{FREE, OCCUPIED};

    /// Independent reference: the closed cell square [2i-1, 2i+1] x
    /// [2j-1, 2j+1] (doubled coordinates, centre at (2i, 2j)) meets the
    /// segment from (0, 0) to (2 dc, 2 dr), decided with integer
    /// orientation tests.
    fn segment_meets_cell(dr: i64, dc: i64, i: i64, j: i64) -> bool {
        let (ex, ey) = (2 * dc, 2 * dr);
        let (x0, x1, y0, y1) = (2 * i - 1, 2 * i + 1, 2 * j - 1, 2 * j + 1);
        if ex.max(0) < x0 || ex.min(0) > x1 || ey.max(0) < y0 || ey.min(0) > y1 {
            return false;
        }
        let side = |x: i64, y: i64| (ex * y - ey * x).signum();
        let s = [side(x0, y0), side(x1, y0), side(x0, y1), side(x1, y1)];
        !(s.iter().all(|&v| v > 0) || s.iter().all(|&v| v < 0))
    }

    #[test]
    fn rem_turn_is_rem_euclid() {
        let turn = 2.0 * PI;
        for a in [
            0.0,
            -0.0,
            1e-300,
            -1e-300,
            3.0,
            -3.0,
            turn,
            -turn,
            turn - 1e-12,
            -turn + 1e-12,
            7.5,
            -7.5,
            100.0,
            f64::NAN,
        ] {
            assert_eq!(rem_turn(a).to_bits(), a.rem_euclid(turn).to_bits(), "{a}");
        }
    }

    #[test]
    fn supercover_matches_exact_intersection() {
        for dr in -9i32..=9 {
            for dc in -9i32..=9 {
                if (dr, dc) == (0, 0) {
                    continue;
                }
                let mut walked: Vec<_> = segment_cells(dr, dc);
                walked.sort();
                let mut exact = vec![];
                for j in -9..=9 {
                    for i in -9..=9 {
                        if (j, i) != (0, 0)
                            && (j, i) != (dr, dc)
                            && segment_meets_cell(dr as i64, dc as i64, i as i64, j as i64)
                        {
                            exact.push((j, i));
                        }
                    }
                }
                exact.sort();
                assert_eq!(walked, exact, "offset ({dr}, {dc})");
            }
        }
    }

    #[test]
    fn hand_checked_segments() {
        assert_eq!(segment_cells(0, 3), vec![(0, 1), (0, 2)]);
        // Through the corner between (0, 1) and (1, 0).
        assert_eq!(segment_cells(1, 1), vec![(0, 1), (1, 0)]);
        assert_eq!(segment_cells(1, 2), vec![(0, 1), (1, 1)]);
        assert_eq!(segment_cells(0, 1), vec![]);
    }

    fn grid(rows: &[&str]) -> Map {
        // Text rows top (highest y) first; '#' occupied.
        let (h, w) = (rows.len(), rows[0].len());
        let mut g = vec![FREE; h * w];
        for (i, line) in rows.iter().enumerate() {
            for (c, ch) in line.chars().enumerate() {
                if ch == '#' {
                    g[(h - 1 - i) * w + c] = OCCUPIED;
                }
            }
        }
        Map::new(h, w, g, 1.0, [0.0; 3]).unwrap()
    }

    fn seen(
        map: &Map,
        geo: &Geometry,
        r: usize,
        c: usize,
        lo: f64,
        hi: f64,
    ) -> Vec<(usize, usize)> {
        let vis = Visibility::build(map, geo);
        let mut w = vis.window(map.cols(), r, c).unwrap().to_vec();
        geo.clear_blind(&mut w, lo, hi);
        let mut out = GridBits::new(map.rows(), map.cols());
        or_window(geo, &w, r, c, &mut out);
        let mut v = vec![];
        out.for_each(|r, c| v.push((r, c)));
        v
    }

    #[test]
    fn wall_hides_what_is_behind_it() {
        // Viewer at row 1, col 0; a wall at col 2 of rows 0..=2.
        let map = grid(&["..#..", "..#..", "..#.."]);
        let geo = Geometry::new(10.0, 360.0);
        let v = seen(&map, &geo, 1, 0, 0.0, 0.0);
        assert!(v.contains(&(1, 2)), "the wall's face is seen");
        assert!(!v.contains(&(1, 3)) && !v.contains(&(0, 4)) && !v.contains(&(2, 3)));
        assert!(v.contains(&(0, 1)) && v.contains(&(2, 1)));
    }

    #[test]
    fn diagonal_walls_are_solid_and_range_holds() {
        let map = grid(&["...", ".#.", "#.."]);
        let geo = Geometry::new(10.0, 360.0);
        // From (0, 0)... (row 0 is the bottom row "#.." so use (0, 1)).
        let v = seen(&map, &geo, 0, 1, 0.0, 0.0);
        // (1, 0) sits past the corner between (0, 0) '#' and (1, 1) '#'.
        assert!(!v.contains(&(1, 0)));
        let short = Geometry::new(1.0, 360.0);
        let v = seen(&map, &short, 0, 1, 0.0, 0.0);
        assert!(v.contains(&(0, 2)));
        assert!(
            !v.contains(&(1, 2)),
            "diagonal neighbour lies beyond range 1"
        );
    }

    #[test]
    fn field_of_view_is_centred_on_heading() {
        let map = grid(&["........."; 9]);
        let geo = Geometry::new(10.0, 270.0);
        // Heading +x: the blind wedge is the 90 degrees around -x.
        let v = seen(&map, &geo, 4, 4, 0.0, 0.0);
        assert!(v.contains(&(4, 8)) && v.contains(&(8, 4)) && v.contains(&(0, 4)));
        assert!(!v.contains(&(4, 0)) && !v.contains(&(5, 0)));
        // Exactly 135 degrees is inside the field of view.
        assert!(v.contains(&(8, 0)) && v.contains(&(0, 0)));
        // A sweep of headings widens the view.
        let v = seen(&map, &geo, 4, 4, 0.0, PI / 4.0);
        assert!(v.contains(&(5, 0)) && !v.contains(&(3, 0)));
    }

    #[test]
    fn footprint_disc() {
        let map = grid(&["....", "....", "...."]);
        let mut cells = vec![];
        footprint_cells(&map, 1.0, 1.0, 0.25, |r, c| cells.push((r, c)));
        assert_eq!(cells, vec![(0, 0), (0, 1), (1, 0), (1, 1)]);
        cells.clear();
        footprint_cells(&map, 1.5, 1.5, 0.25, |r, c| cells.push((r, c)));
        assert_eq!(cells, vec![(1, 1)]);
    }
}
