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
#[inline]
pub fn footprint_box(
    map: &Map,
    x: f64,
    y: f64,
    radius: f64,
) -> Option<(usize, usize, usize, usize)> {
    cell_box(map, x, y, radius, radius)
}

/// The cells (r0, r1, c0, c1) that the box of half-widths (rx, ry) about
/// (x, y) overlaps, clipped to the map; None where it misses the map. A
/// box inside another has its cells inside the other's.
#[inline]
pub fn cell_box(
    map: &Map,
    x: f64,
    y: f64,
    rx: f64,
    ry: f64,
) -> Option<(usize, usize, usize, usize)> {
    let (ox, oy) = (map.origin()[0], map.origin()[1]);
    // Truncation differs from floor only in (-1, 0), which the clip at
    // zero maps to 0 either way. Casts to i64 (and of n through u32) are
    // one instruction where usize's take several, and, saturating, clip
    // the same.
    let span = |lo: f64, hi: f64, n: usize| -> Option<(usize, usize)> {
        let (a, b) = (map.in_cells(lo), map.in_cells(hi));
        // NaN fails both tests.
        if !(b >= 0.0 && a < n as u32 as f64) {
            return None;
        }
        Some((
            (a as i64).max(0) as usize,
            (b as i64).min(n as i64 - 1) as usize,
        ))
    };
    let (c0, c1) = span(x - rx - ox, x + rx - ox, map.cols())?;
    let (r0, r1) = span(y - ry - oy, y + ry - oy, map.rows())?;
    Some((r0, r1, c0, c1))
}

/// How far `p` lies outside cell `i` of an axis whose cells start at
/// `origin` and are `res` wide (0 inside it). A disc of radius r at (x, y)
/// overlaps cell (row, col) when gap(y)² + gap(x)² < r²: the test of
/// [`footprint_rows_in`], shared so that every use agrees bit for bit.
#[inline(always)]
pub fn gap(origin: f64, res: f64, p: f64, i: usize) -> f64 {
    // Indices go to f64 through u32, one instruction where usize takes
    // several; positions are finite, so a plain maximum is f64::max.
    let max = |a: f64, b: f64| if a > b { a } else { b };
    let lo = origin + i as u32 as f64 * res;
    max(max(lo - p, 0.0), p - (lo + res))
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
        let dy = gap(oy, res, y, r);
        let (mut first, mut last) = (usize::MAX, 0);
        for c in c0..c1 + 1 {
            let dx = gap(ox, res, x, c);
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
