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
    // t lies in [0, 1] (or is NaN, which casts to 0): the cast through u32
    // gives the same floor as one to usize, in fewer instructions.
    ((t * HEADING_BINS as f64) as u32 as usize).min(HEADING_BINS - 1)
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
    /// Per heading bin: the window rows [first, last) holding offsets
    /// outside that field of view (the rest of the window is all in view).
    blind_rows: Vec<(usize, usize)>,
    /// `prefix[k]`: how many offsets lie below the k-th of `PREFIX_BINS`
    /// equal angle steps from -pi; `prefix_masks[k]` those offsets as a
    /// window. A wedge is then two masks (three across pi) and two short
    /// partial runs.
    prefix: Vec<usize>,
    prefix_masks: Vec<u64>,
}

const PREFIX_BINS: usize = 256;

/// A blind wedge: the offsets of the whole prefix steps inside it are the
/// XOR of prefix masks `masks` (and, for a wedge across pi, of the mask
/// of all offsets); the offset runs `partial` at its ends lie in steps it
/// only partly covers.
struct Wedge {
    wraps: bool,
    masks: (usize, usize),
    partial: [(usize, usize); 2],
}

/// The prefix step holding angle `a`, give or take one for rounding,
/// clamped to the table (NaN gives 0).
fn step_of(a: f64) -> usize {
    (((a + PI) * (PREFIX_BINS as f64 / (2.0 * PI))) as u32 as usize).min(PREFIX_BINS)
}

/// `slice.partition_point(pred)`, walked to from `guess`: from a close
/// guess a few steps replace a binary search.
fn partition_near<T>(slice: &[T], guess: usize, pred: impl Fn(&T) -> bool) -> usize {
    let mut i = guess.min(slice.len());
    while i > 0 && !pred(&slice[i - 1]) {
        i -= 1;
    }
    while i < slice.len() && pred(&slice[i]) {
        i += 1;
    }
    i
}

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
            blind_rows: vec![(0, 0); HEADING_BINS],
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
            let (mut first, mut last) = (side, 0);
            for o in &geo.offsets {
                if wrap_pi(o.angle - heading).abs() <= half_fov {
                    geo.set_bit(&mut mask, o.dr, o.dc);
                } else {
                    let row = (o.dr as isize + radius as isize) as usize;
                    (first, last) = (first.min(row), last.max(row + 1));
                }
            }
            geo.bin_masks[b * side * words..(b + 1) * side * words].copy_from_slice(&mask);
            geo.blind_rows[b] = (first, last.max(first));
        }
        geo
    }

    /// The window rows [first, last) that lie on a map of `rows` rows when
    /// the window is centred on row `r`.
    #[inline]
    pub fn rows_on_map(&self, r: usize, rows: usize) -> (usize, usize) {
        let rad = self.radius as isize;
        let first = (rad - r as isize).max(0) as usize;
        let last = (rows as isize - r as isize + rad).min(self.side as isize) as usize;
        (first, last)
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

    /// Writes into `out` the offsets of `window` inside some field of view
    /// whose heading lies in [lo, hi] (radians, hi >= lo): `window` less
    /// the blind wedge, the open interval (hi + h, lo - h + 2 pi), in one
    /// pass over the window.
    pub fn clear_blind(&self, window: &[u64], lo: f64, hi: f64, out: &mut [u64]) {
        let Some(wedge) = self.wedge(lo, hi) else {
            out.copy_from_slice(window);
            return;
        };
        let (a, b) = (
            self.prefix_mask(wedge.masks.0),
            self.prefix_mask(wedge.masks.1),
        );
        let rows = out.iter_mut().zip(window).zip(a.iter().zip(b));
        if wedge.wraps {
            let all = self.prefix_mask(PREFIX_BINS);
            for (((o, w), (a, b)), all) in rows.zip(all) {
                *o = w & !(a ^ b ^ all);
            }
        } else {
            for ((o, w), (a, b)) in rows {
                *o = w & !(a ^ b);
            }
        }
        for &(i0, i1) in &wedge.partial {
            for o in &self.offsets[i0..i1] {
                out[o.word as usize] &= !(1u64 << o.bit);
            }
        }
    }

    /// The blind wedge of headings [lo, hi] (see `clear_blind`), or None
    /// when it holds no offset.
    fn wedge(&self, lo: f64, hi: f64) -> Option<Wedge> {
        let blind = 2.0 * PI - 2.0 * self.half_fov - (hi - lo);
        if blind <= 0.0 {
            return None;
        }
        let start = wrap_pi(hi + self.half_fov);
        let end = start + blind;
        let offsets = &self.offsets;
        // The offsets with angle in (start, end), found near the prefix step
        // each angle falls in; a wedge past pi is the run from start up and
        // the run from -pi to end - 2 pi.
        let wraps = end > PI;
        let hi_angle = if wraps { end - 2.0 * PI } else { end };
        let i0 = partition_near(offsets, self.prefix[step_of(start)], |o| o.angle <= start);
        let i1 = partition_near(offsets, self.prefix[step_of(hi_angle)], |o| {
            o.angle < hi_angle
        });
        // Whole prefix steps: k0 is the first step boundary at or after i0,
        // k1 the last at or before i1.
        let k0 = partition_near(&self.prefix, step_of(start), |&p| p < i0);
        let k1 = partition_near(&self.prefix, step_of(hi_angle) + 1, |&p| p <= i1) - 1;
        if wraps {
            // Steps [k0, all) and [0, k1), disjoint: their masks XOR.
            return Some(Wedge {
                wraps,
                masks: (k0, k1),
                partial: [(i0, self.prefix[k0]), (self.prefix[k1], i1)],
            });
        }
        if i1 <= i0 {
            return None;
        }
        Some(if k0 >= k1 {
            Wedge {
                wraps,
                masks: (0, 0),
                partial: [(i0, i1), (0, 0)],
            }
        } else {
            Wedge {
                wraps,
                masks: (k1, k0),
                partial: [(i0, self.prefix[k0]), (self.prefix[k1], i1)],
            }
        })
    }

    fn prefix_mask(&self, k: usize) -> &[u64] {
        let n = self.window_len();
        &self.prefix_masks[k * n..][..n]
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
    let (first, last) = geo.rows_on_map(r, out.rows());
    if geo.words == 1 && out.words_per_row() == 1 {
        // One word per row on both sides (as in InSight::Packed).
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

/// The cells of a bitmap inside one cell's line-of-sight window, gathered
/// once so that the views of several headings from that cell (candidates
/// turning in place end in one cell) each take a short count.
// Built on the stack once per cell and never moved: boxing the packed
// rows would only add an allocation.
#[allow(clippy::large_enum_variant)]
pub enum InSight<'a> {
    /// One word per row on both sides, the common case of maps up to 64
    /// cells wide with windows up to 63 cells: the cells, row-aligned with
    /// the window (rows off the map stay empty), and their number.
    Packed {
        rows: [u64; 64],
        first: usize,
        last: usize,
        total: u32,
    },
    /// Otherwise every count walks the window and the bitmap.
    Wide {
        window: &'a [u64],
        r: usize,
        c: usize,
        weights: &'a GridBits,
    },
}

impl<'a> InSight<'a> {
    /// The cells of `weights` inside `window` (centred on (r, c)).
    /// `window` holds only offsets within range and the centre, as every
    /// visibility window does: a view's count is then the window's total
    /// less its blind rows.
    pub fn new(
        geo: &Geometry,
        window: &'a [u64],
        r: usize,
        c: usize,
        weights: &'a GridBits,
    ) -> InSight<'a> {
        if geo.words != 1 || weights.words_per_row() != 1 {
            return InSight::Wide {
                window,
                r,
                c,
                weights,
            };
        }
        let rad = geo.radius as isize;
        let col0 = c as isize - rad;
        let (first, last) = geo.rows_on_map(r, weights.rows());
        let on_map = &weights.words()[(r as isize - rad + first as isize) as usize..];
        let mut rows = [0u64; 64];
        let mut total = 0;
        for ((out, w), g) in rows[first..last]
            .iter_mut()
            .zip(&window[first..last])
            .zip(on_map)
        {
            let aligned = if col0 >= 0 { g >> col0 } else { g << -col0 };
            *out = w & aligned;
            total += out.count_ones();
        }
        InSight::Packed {
            rows,
            first,
            last,
            total,
        }
    }

    /// How many of the cells lie in the field of view of heading bin `bin`.
    pub fn count(&self, geo: &Geometry, bin: usize) -> u32 {
        match self {
            // All but those in the bin's blind rows that its mask leaves out.
            InSight::Packed {
                rows,
                first,
                last,
                total,
            } => {
                if *total == 0 {
                    return 0;
                }
                let (lo, hi) = geo.blind_rows[bin];
                let (lo, hi) = (lo.max(*first), hi.min(*last));
                if lo >= hi {
                    return *total;
                }
                let mask = &geo.bin_mask(bin)[lo..hi];
                let blind: u32 = rows[lo..hi]
                    .iter()
                    .zip(mask)
                    .map(|(v, m)| (v & !m).count_ones())
                    .sum();
                total - blind
            }
            &InSight::Wide {
                window,
                r,
                c,
                weights,
            } => count_in_view(geo, window, bin, r, c, weights),
        }
    }
}

/// Number of cells of `weights` inside `window` (centred on (r, c)) and
/// inside the field-of-view mask of heading bin `bin`.
fn count_in_view(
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
    let (first, last) = geo.rows_on_map(r, weights.rows());
    let ww = geo.words;
    let mut n = 0;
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
    let (first, last) = geo.rows_on_map(r, bits.rows());
    (first..last).any(|i| {
        let row = bits.row((r as isize - rad + i as isize) as usize);
        (0..geo.words).any(|w| window[i * geo.words + w] & read64(row, col0 + 64 * w as isize) != 0)
    })
}

/// Calls `f(r, c)` for every cell whose area the disc of `radius` at
/// (x, y) overlaps (distance from the centre to the cell below `radius`).
pub fn footprint_cells(map: &Map, x: f64, y: f64, radius: f64, mut f: impl FnMut(usize, usize)) {
    footprint_rows(map, x, y, radius, |r, c0, c1| {
        for c in c0..=c1 {
            f(r, c)
        }
    });
}

/// The cells of [`footprint_cells`], in the same order, a row at a time:
/// calls `f(r, c0, c1)` for every row the disc overlaps, with the columns
/// c0..=c1 it overlaps there. A cell's distance to the centre falls and
/// then rises along a row, so those columns are one run.
pub fn footprint_rows(
    map: &Map,
    x: f64,
    y: f64,
    radius: f64,
    mut f: impl FnMut(usize, usize, usize),
) {
    let (ox, oy, res) = (map.origin()[0], map.origin()[1], map.resolution());
    // Cell span of the disc's bounding box, clipped to the map; truncation
    // is floor once the lower ends are clipped at zero. Casts through u32
    // (maps are far narrower than 2^32 cells) are cheaper than to usize
    // and, saturating, clip the same.
    let span = |lo: f64, hi: f64, n: usize| -> Option<(usize, usize)> {
        let (a, b) = (map.in_cells(lo), map.in_cells(hi));
        // NaN fails both tests.
        if !(b >= 0.0 && a < n as f64) {
            return None;
        }
        Some((a.max(0.0) as u32 as usize, (b as u32 as usize).min(n - 1)))
    };
    let Some((c0, c1)) = span(x - radius - ox, x + radius - ox, map.cols()) else {
        return;
    };
    let Some((r0, r1)) = span(y - radius - oy, y + radius - oy, map.rows()) else {
        return;
    };
    let r2 = radius * radius;
    for r in r0..r1 + 1 {
        let cy0 = oy + r as f64 * res;
        let dy = (cy0 - y).max(0.0).max(y - (cy0 + res));
        let (mut first, mut last) = (usize::MAX, 0);
        for c in c0..c1 + 1 {
            let cx0 = ox + c as f64 * res;
            let dx = (cx0 - x).max(0.0).max(x - (cx0 + res));
            if dx * dx + dy * dy < r2 {
                first = first.min(c);
                last = c;
            }
        }
        if first <= last {
            f(r, first, last);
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
        let mut w = vec![0; geo.window_len()];
        geo.clear_blind(vis.window(map.cols(), r, c).unwrap(), lo, hi, &mut w);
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

    #[test]
    fn partition_near_is_partition_point() {
        let mut rng = crate::rng::Rng::new(3);
        for _ in 0..200 {
            let mut v: Vec<u32> = (0..rng.below(40)).map(|_| rng.below(30) as u32).collect();
            v.sort();
            for _ in 0..10 {
                let (t, guess) = (rng.below(32) as u32, rng.below(v.len() + 3));
                assert_eq!(
                    partition_near(&v, guess, |&x| x < t),
                    v.partition_point(|&x| x < t)
                );
            }
        }
    }

    /// Every cell of the window: the disc and the centre.
    fn full_window(geo: &Geometry) -> Vec<u64> {
        let mut w = vec![0; geo.window_len()];
        geo.set_bit(&mut w, 0, 0);
        for o in &geo.offsets {
            geo.set_bit(&mut w, o.dr, o.dc);
        }
        w
    }

    #[test]
    fn clear_blind_removes_exactly_the_open_wedge() {
        let mut rng = crate::rng::Rng::new(7);
        for (range, fov) in [
            (10.0, 270.0),
            (20.0, 270.0),
            (4.2, 120.0),
            (40.0, 200.0),
            (3.0, 360.0),
        ] {
            let geo = Geometry::new(range, fov);
            let full = full_window(&geo);
            let mut out = vec![0; geo.window_len()];
            for k in 0..400 {
                // Random sweeps, some landing on offset angles and on pi.
                let lo = match k % 4 {
                    0 => geo.offsets[rng.below(geo.offsets.len())].angle - geo.half_fov,
                    1 => PI - geo.half_fov,
                    _ => rng.uniform(-PI, PI),
                };
                let hi = lo
                    + if k % 3 == 0 {
                        0.0
                    } else {
                        rng.uniform(0.0, 1.5)
                    };
                geo.clear_blind(&full, lo, hi, &mut out);
                let blind = 2.0 * PI - 2.0 * geo.half_fov - (hi - lo);
                let start = wrap_pi(hi + geo.half_fov);
                let end = start + blind;
                let mut want = full.clone();
                for o in &geo.offsets {
                    let hidden = blind > 0.0
                        && if end > PI {
                            o.angle > start || o.angle < end - 2.0 * PI
                        } else {
                            o.angle > start && o.angle < end
                        };
                    if hidden {
                        want[o.word as usize] &= !(1u64 << o.bit);
                    }
                }
                assert_eq!(out, want, "range {range}, fov {fov}, [{lo}, {hi}]");
            }
        }
    }

    #[test]
    fn in_sight_counts_match_a_cell_by_cell_count() {
        let mut rng = crate::rng::Rng::new(9);
        // Packed (one word a row both sides) and wide (two-word windows or rows).
        for (range, rows, cols) in [
            (10.0, 40, 40),
            (20.0, 30, 64),
            (10.0, 40, 100),
            (40.0, 50, 50),
        ] {
            let geo = Geometry::new(range, 270.0);
            let mut weights = GridBits::new(rows, cols);
            for r in 0..rows {
                for c in 0..cols {
                    if rng.below(3) == 0 {
                        weights.set(r, c);
                    }
                }
            }
            for _ in 0..30 {
                let (r, c) = (rng.below(rows), rng.below(cols));
                let mut window = vec![0; geo.window_len()];
                let kept: Vec<(i16, i16)> = std::iter::once((0, 0))
                    .chain(geo.offsets.iter().map(|o| (o.dr, o.dc)))
                    .filter(|_| rng.below(4) != 0)
                    .collect();
                for &(dr, dc) in &kept {
                    geo.set_bit(&mut window, dr, dc);
                }
                let sight = InSight::new(&geo, &window, r, c, &weights);
                for bin in 0..HEADING_BINS {
                    let heading = (bin as f64 + 0.5) * 2.0 * PI / HEADING_BINS as f64;
                    let want = kept
                        .iter()
                        .filter(|&&(dr, dc)| {
                            let (tr, tc) = (r as isize + dr as isize, c as isize + dc as isize);
                            let in_view = (dr, dc) == (0, 0)
                                || wrap_pi((dr as f64).atan2(dc as f64) - heading).abs()
                                    <= geo.half_fov;
                            in_view
                                && (0..rows as isize).contains(&tr)
                                && (0..cols as isize).contains(&tc)
                                && weights.get(tr as usize, tc as usize)
                        })
                        .count() as u32;
                    assert_eq!(
                        sight.count(&geo, bin),
                        want,
                        "range {range}, cell ({r}, {c}), bin {bin}"
                    );
                }
            }
        }
    }

    #[test]
    fn footprint_rows_match_a_cell_by_cell_test() {
        let mut rng = crate::rng::Rng::new(13);
        for (res, origin) in [
            (0.5, [0.0, 0.0, 0.0]),
            (0.3, [-1.1, 0.7, 0.0]),
            (0.05, [2.0, -3.0, 0.0]),
        ] {
            let map = Map::new(12, 15, vec![FREE; 180], res, origin).unwrap();
            let (w, h) = (map.width(), map.height());
            for _ in 0..300 {
                let x = origin[0] + rng.uniform(-0.2 * w, 1.2 * w);
                let y = origin[1] + rng.uniform(-0.2 * h, 1.2 * h);
                let radius = rng.uniform(0.01, 1.5 * res);
                let mut got = vec![];
                footprint_rows(&map, x, y, radius, |r, c0, c1| {
                    got.extend((c0..=c1).map(|c| (r, c)))
                });
                let mut want = vec![];
                for r in 0..map.rows() {
                    for c in 0..map.cols() {
                        let (cx0, cy0) = (origin[0] + c as f64 * res, origin[1] + r as f64 * res);
                        let dx = (cx0 - x).max(0.0).max(x - (cx0 + res));
                        let dy = (cy0 - y).max(0.0).max(y - (cy0 + res));
                        if dx * dx + dy * dy < radius * radius {
                            want.push((r, c));
                        }
                    }
                }
                assert_eq!(got, want, "({x}, {y}), radius {radius}, resolution {res}");
            }
        }
    }
}
