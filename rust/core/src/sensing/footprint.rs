//! The footprint sensor: the cells a robot disc overlaps, no occlusion.

use crate::grid::map::Map;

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
pub fn footprint_rows(map: &Map, x: f64, y: f64, radius: f64, f: impl FnMut(usize, usize, usize)) {
    if let Some(cells) = footprint_box(map, x, y, radius) {
        footprint_rows_in(map, cells, x, y, radius, f);
    }
}

/// The cells (r0, r1, c0, c1) of the disc's bounding box, rows r0..=r1 and
/// columns c0..=c1, clipped to the map; None where the box misses the map.
/// Every cell of the footprint lies in it.
pub fn footprint_box(
    map: &Map,
    x: f64,
    y: f64,
    radius: f64,
) -> Option<(usize, usize, usize, usize)> {
    let (ox, oy) = (map.origin()[0], map.origin()[1]);
    // Truncation is floor once the lower ends are clipped at zero. Casts
    // through u32 (maps are far narrower than 2^32 cells) are cheaper than
    // to usize and, saturating, clip the same.
    let span = |lo: f64, hi: f64, n: usize| -> Option<(usize, usize)> {
        let (a, b) = (map.in_cells(lo), map.in_cells(hi));
        // NaN fails both tests.
        if !(b >= 0.0 && a < n as f64) {
            return None;
        }
        Some((a.max(0.0) as u32 as usize, (b as u32 as usize).min(n - 1)))
    };
    let (c0, c1) = span(x - radius - ox, x + radius - ox, map.cols())?;
    let (r0, r1) = span(y - radius - oy, y + radius - oy, map.rows())?;
    Some((r0, r1, c0, c1))
}

/// [`footprint_rows`] of the disc whose [`footprint_box`] is `cells`.
pub fn footprint_rows_in(
    map: &Map,
    (r0, r1, c0, c1): (usize, usize, usize, usize),
    x: f64,
    y: f64,
    radius: f64,
    mut f: impl FnMut(usize, usize, usize),
) {
    let (ox, oy, res) = (map.origin()[0], map.origin()[1], map.resolution());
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
