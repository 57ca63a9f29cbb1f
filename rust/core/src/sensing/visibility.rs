//! Per free cell, the 360-degree line-of-sight set as a bit window
//! centred on the cell; a view is that window minus the blind wedge behind
//! the heading.

use rayon::prelude::*;

use super::geometry::Geometry;
use crate::grid::bits::{or64, read64, GridBits};
use crate::grid::map::Map;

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

/// ORs into `out` the cells of `window` (centred on (r, c)) in the field
/// of view of heading bin `bin`, as candidate scores see it; `scratch` is a
/// window's worth of words.
pub fn or_bin_view(
    geo: &Geometry,
    window: &[u64],
    bin: usize,
    r: usize,
    c: usize,
    scratch: &mut [u64],
    out: &mut GridBits,
) {
    for ((s, w), m) in scratch.iter_mut().zip(window).zip(geo.bin_mask(bin)) {
        *s = w & m;
    }
    or_window(geo, scratch, r, c, out);
}

/// True when some cell of `bits` not in `minus` lies inside `window`
/// (centred on (r, c)).
pub fn any_in_window(
    geo: &Geometry,
    window: &[u64],
    r: usize,
    c: usize,
    bits: &GridBits,
    minus: Option<&GridBits>,
) -> bool {
    let rad = geo.radius as isize;
    let col0 = c as isize - rad;
    let (first, last) = geo.rows_on_map(r, bits.rows());
    (first..last).any(|i| {
        let gr = (r as isize - rad + i as isize) as usize;
        let row = bits.row(gr);
        (0..geo.words).any(|w| {
            let at = col0 + 64 * w as isize;
            let taken = minus.map_or(0, |m| read64(m.row(gr), at));
            window[i * geo.words + w] & read64(row, at) & !taken != 0
        })
    })
}
