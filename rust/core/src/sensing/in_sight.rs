//! Counting a bitmap's cells in view: the cells of one line-of-sight
//! window gathered once, then counted per heading.

use super::geometry::Geometry;
use crate::grid::bits::{read64, GridBits};

/// The cells of a bitmap inside one cell's line-of-sight window, gathered
/// once so that the views of several headings from that cell (candidates
/// turning in place end in one cell) each take a short count.
pub enum InSight<'a> {
    /// One word per row on both sides, the common case of maps up to 64
    /// cells wide with windows up to 63 cells: the cells of the window
    /// rows first.. on the map, row-aligned with the window, and their
    /// number.
    Packed {
        rows: &'a [u64],
        first: usize,
        total: u32,
    },
    /// Otherwise every count walks the window and the bitmap.
    Wide {
        window: &'a [u64],
        r: usize,
        c: usize,
        weights: &'a GridBits,
        minus: Option<&'a GridBits>,
    },
}

impl<'a> InSight<'a> {
    /// The cells of `weights` (less those of `minus`) inside `window`
    /// (centred on (r, c)). `window` holds only offsets within range and
    /// the centre, as every visibility window does: a view's count is then
    /// the window's total less its blind rows. The packed rows are kept in
    /// `rows`, which the caller reuses from cell to cell: a fresh array
    /// would be zeroed and moved each time.
    pub fn new(
        geo: &Geometry,
        window: &'a [u64],
        r: usize,
        c: usize,
        weights: &'a GridBits,
        minus: Option<&'a GridBits>,
        rows: &'a mut [u64; 64],
    ) -> InSight<'a> {
        if geo.words != 1 || weights.words_per_row() != 1 {
            return InSight::Wide {
                window,
                r,
                c,
                weights,
                minus,
            };
        }
        let rad = geo.radius as isize;
        let col0 = c as isize - rad;
        let (first, last) = geo.rows_on_map(r, weights.rows());
        let top = (r as isize - rad + first as isize) as usize;
        let on_map = &weights.words()[top..];
        let rows = &mut rows[first..last];
        let mut total = 0;
        let align = |g: u64| if col0 >= 0 { g >> col0 } else { g << -col0 };
        for (k, ((out, w), g)) in rows
            .iter_mut()
            .zip(&window[first..last])
            .zip(on_map)
            .enumerate()
        {
            let taken = minus.map_or(0, |m| align(m.words()[top + k]));
            *out = w & align(*g) & !taken;
            total += out.count_ones();
        }
        InSight::Packed { rows, first, total }
    }

    /// How many of the cells lie in the field of view of heading bin `bin`.
    pub fn count(&self, geo: &Geometry, bin: usize) -> u32 {
        match *self {
            // All but those in the bin's blind rows that its mask leaves out.
            InSight::Packed { rows, first, total } => {
                if total == 0 {
                    return 0;
                }
                let (lo, hi) = geo.blind_rows[bin];
                let (lo, hi) = (lo.max(first), hi.min(first + rows.len()));
                if lo >= hi {
                    return total;
                }
                let mask = &geo.bin_mask(bin)[lo..hi];
                let blind: u32 = rows[lo - first..hi - first]
                    .iter()
                    .zip(mask)
                    .map(|(v, m)| (v & !m).count_ones())
                    .sum();
                total - blind
            }
            InSight::Wide {
                window,
                r,
                c,
                weights,
                minus,
            } => count_in_view(geo, window, bin, r, c, weights, minus),
        }
    }
}

/// Number of cells of `weights` (less those of `minus`) inside `window`
/// (centred on (r, c)) and inside the field-of-view mask of heading bin
/// `bin`.
fn count_in_view(
    geo: &Geometry,
    window: &[u64],
    bin: usize,
    r: usize,
    c: usize,
    weights: &GridBits,
    minus: Option<&GridBits>,
) -> u32 {
    let rad = geo.radius as isize;
    let col0 = c as isize - rad;
    let mask = geo.bin_mask(bin);
    let (first, last) = geo.rows_on_map(r, weights.rows());
    let ww = geo.words;
    let mut n = 0;
    for i in first..last {
        let gr = (r as isize - rad + i as isize) as usize;
        let row = weights.row(gr);
        for w in 0..ww {
            let k = i * ww + w;
            let v = window[k] & mask[k];
            if v != 0 {
                let at = col0 + 64 * w as isize;
                let taken = minus.map_or(0, |m| read64(m.row(gr), at));
                n += (v & read64(row, at) & !taken).count_ones();
            }
        }
    }
    n
}
