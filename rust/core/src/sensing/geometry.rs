//! Line-of-sight geometry, once per sensor range: every offset inside
//! the range disc, sorted by angle, with the cells its segment enters
//! (a supercover walk: where a segment passes exactly through a cell
//! corner, both cells beside the corner count, so diagonal walls are
//! solid), and the blind wedge behind a heading.

use std::f64::consts::PI;

use crate::grid::angle::{wrap_pi, HEADING_BINS};
use crate::grid::bits::words_for;

#[derive(Clone, Copy, Debug)]
pub struct Offset {
    pub dr: i16,
    pub dc: i16,
    /// atan2(dr, dc) in (-pi, pi].
    pub angle: f64,
    /// Where the offset sits in a window: word index and bit.
    pub(super) word: u32,
    pub(super) bit: u32,
}

/// Translation-invariant tables of a sensor range and field of view.
#[derive(Clone, Debug)]
pub struct Geometry {
    /// The sensor's position in its cell (see `sub_origin`).
    pub origin: (i64, i64),
    /// Window radius in cells (see `sizes`).
    pub radius: usize,
    /// Window side: 2 * radius + 1 rows and bits.
    pub side: usize,
    /// u64 words per window row.
    pub words: usize,
    /// Half the field of view, radians.
    pub half_fov: f64,
    /// Offsets within range, sorted by angle; (0, 0) is not among them.
    pub offsets: Vec<Offset>,
    pub(super) line_start: Vec<u32>,
    pub(super) line_cells: Vec<(i16, i16)>,
    /// Per heading bin: offsets within the field of view of the bin's
    /// centre heading, as a window (side rows x words).
    pub(super) bin_masks: Vec<u64>,
    /// Per heading bin: the window rows [first, last) holding offsets
    /// outside that field of view (the rest of the window is all in view).
    pub(super) blind_rows: Vec<(usize, usize)>,
    /// `prefix[k]`: how many offsets lie below the k-th of `PREFIX_BINS`
    /// equal angle steps from -pi; `prefix_masks[k]` those offsets as a
    /// window. A wedge is then two masks (three across pi) and two short
    /// partial runs.
    pub(super) prefix: Vec<usize>,
    pub(super) prefix_masks: Vec<u64>,
}

pub(super) const PREFIX_BINS: usize = 256;

/// A blind wedge: the offsets of the whole prefix steps inside it are the
/// XOR of prefix masks `masks` (and, for a wedge across pi, of the mask
/// of all offsets); the offset runs `partial` at its ends lie in steps it
/// only partly covers.
pub(super) struct Wedge {
    wraps: bool,
    masks: (usize, usize),
    partial: [(usize, usize); 2],
}

/// The prefix step holding angle `a`, give or take one for rounding,
/// clamped to the table (NaN gives 0).
pub(super) fn step_of(a: f64) -> usize {
    (((a + PI) * (PREFIX_BINS as f64 / (2.0 * PI))) as u32 as usize).min(PREFIX_BINS)
}

/// `slice.partition_point(pred)`, walked to from `guess`: from a close
/// guess a few steps replace a binary search.
pub(super) fn partition_near<T>(slice: &[T], guess: usize, pred: impl Fn(&T) -> bool) -> usize {
    let mut i = guess.min(slice.len());
    while i > 0 && !pred(&slice[i - 1]) {
        i -= 1;
    }
    while i < slice.len() && pred(&slice[i]) {
        i += 1;
    }
    i
}

/// Sensor positions per cell side: a robot views from the centre of the
/// sub-cell square, 1 / SUBS of a cell wide, that holds its centre. Odd, so
/// that the middle sub-cell's centre is the cell's centre.
pub const SUBS: usize = 3;

/// Sub-cell coordinates are in units of 1 / SCALE cell, with the viewpoint
/// cell's centre at 0: every sub-cell centre and cell boundary is then an
/// integer.
const SCALE: i64 = 2 * SUBS as i64;

/// The centre of sub-cell `sub` (row-major, SUBS x SUBS per cell), as
/// (row, col) in 1 / SCALE cell from its cell's centre.
pub fn sub_origin(sub: usize) -> (i64, i64) {
    let at = |i: usize| 2 * i as i64 + 1 - SUBS as i64;
    (at(sub / SUBS), at(sub % SUBS))
}

/// The sub-cell of the middle: its centre is the cell's centre.
pub const CENTRE_SUB: usize = SUBS * SUBS / 2;

/// Cells that the segment from `origin` (in the cell (0, 0), see
/// `sub_origin`) to the centre of cell (dr, dc) enters, without its two
/// end cells, in walking order.
pub fn segment_cells(origin: (i64, i64), dr: i32, dc: i32) -> Vec<(i32, i32)> {
    let (y0, x0) = origin;
    let (ey, ex) = (dr as i64 * SCALE, dc as i64 * SCALE);
    // Mirrored into the first quadrant: the walk runs from (x0, y0) to
    // (ax, ay) cells with rising x and y.
    let (sx, sy) = (if ex < x0 { -1 } else { 1 }, if ey < y0 { -1 } else { 1 });
    let (x0, y0) = (sx * x0, sy * y0);
    let (ax, ay) = ((dc as i64).abs(), (dr as i64).abs());
    let (lx, ly) = (ax * SCALE - x0, ay * SCALE - y0);
    let half = SCALE / 2;
    let (mut x, mut y) = (0i64, 0i64);
    let mut out = Vec::new();
    // The segment crosses the boundary x = (x + 1/2) cells after a fraction
    // (boundary - x0) / lx of its length; comparing the cross-multiplied
    // numerators keeps the walk exact.
    while (x, y) != (ax, ay) {
        let tx = if x < ax {
            (x * SCALE + half - x0) * ly
        } else {
            i64::MAX
        };
        let ty = if y < ay {
            (y * SCALE + half - y0) * lx
        } else {
            i64::MAX
        };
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
        .map(|(x, y)| ((sy * y) as i32, (sx * x) as i32))
        .collect()
}

impl Geometry {
    /// The (window radius in cells, half field of view) a range and field
    /// of view give, without building the tables: the radius reaches every
    /// cell centre in range of any sub-cell centre.
    pub fn sizes(range_cells: f64, fov_deg: f64) -> (usize, f64) {
        let reach = (SUBS - 1) as f64 / SCALE as f64;
        (
            (range_cells + reach + 1e-9).floor() as usize,
            fov_deg.to_radians() / 2.0,
        )
    }

    /// The tables of a sensor at the centre of its cell.
    pub fn new(range_cells: f64, fov_deg: f64) -> Geometry {
        Geometry::viewed_from(range_cells, fov_deg, CENTRE_SUB)
    }

    /// The tables of a sensor at the centre of sub-cell `sub`: offsets are
    /// still cells relative to the viewpoint's cell, their range, angle and
    /// sight lines measured from the sub-cell centre.
    pub fn viewed_from(range_cells: f64, fov_deg: f64, sub: usize) -> Geometry {
        let (radius, half_fov) = Geometry::sizes(range_cells, fov_deg);
        let side = 2 * radius + 1;
        let words = words_for(side);
        let origin = sub_origin(sub);
        let (oy, ox) = (
            origin.0 as f64 / SCALE as f64,
            origin.1 as f64 / SCALE as f64,
        );
        let limit = range_cells * range_cells + 1e-9;
        let mut offsets = Vec::new();
        let rad = radius as i32;
        for dr in -rad..=rad {
            for dc in -rad..=rad {
                let (y, x) = (dr as f64 - oy, dc as f64 - ox);
                if (dr, dc) != (0, 0) && x * x + y * y <= limit {
                    let (row, col) = ((dr + rad) as usize, (dc + rad) as usize);
                    offsets.push(Offset {
                        dr: dr as i16,
                        dc: dc as i16,
                        angle: y.atan2(x),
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
            for (r, c) in segment_cells(origin, o.dr as i32, o.dc as i32) {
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
            origin,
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
    pub(super) fn bit(&self, dr: i16, dc: i16) -> (usize, u64) {
        let row = (dr as isize + self.radius as isize) as usize;
        let col = (dc as isize + self.radius as isize) as usize;
        (row * self.words + col / 64, 1u64 << (col % 64))
    }

    #[inline]
    pub(super) fn set_bit(&self, window: &mut [u64], dr: i16, dc: i16) {
        let (i, m) = self.bit(dr, dc);
        window[i] |= m;
    }

    pub(super) fn line(&self, j: usize) -> &[(i16, i16)] {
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
    pub(super) fn wedge(&self, lo: f64, hi: f64) -> Option<Wedge> {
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

    pub(super) fn prefix_mask(&self, k: usize) -> &[u64] {
        let n = self.window_len();
        &self.prefix_masks[k * n..][..n]
    }

    pub(super) fn bin_mask(&self, bin: usize) -> &[u64] {
        let n = self.window_len();
        &self.bin_masks[bin * n..(bin + 1) * n]
    }
}
