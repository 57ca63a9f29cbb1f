//! The fixed-length state: 256 + 5N + 15 floats, every one in [0, 1].
//!
//! | slice | content |
//! |---|---|
//! | 0..256 | 16 x 16 heatmap, row-major from the lower-left block: mean over the block's coverable cells of min(count, 5) / 5; 1.0 for a block without coverable cells |
//! | 256..256+5N | per robot (x - ox) / width, (y - oy) / height, theta mod 2 pi / 2 pi, v / v_max, (omega + omega_max) / (2 omega_max) |
//! | last 15 | up to 5 uncovered components (4-connected coverable cells with count < k, area > 2 m^2), largest first: centroid x, y over the map size, and major-axis angle mod pi / pi; zeros where absent |
//!
//! An agent's observation puts its own pose block first and the others
//! after in index order; the state keeps robot 0 first.

use std::f64::consts::PI;

use crate::bits::GridBits;
use crate::model::HEATMAP;
use crate::world::World;

pub const HEAT_LEN: usize = HEATMAP * HEATMAP;
pub const POSE_LEN: usize = 5;
pub const MAX_COMPONENTS: usize = 5;
pub const COMPONENT_LEN: usize = 3;
/// Components at or below this area (m^2) are ignored.
pub const MIN_COMPONENT_AREA: f64 = 2.0;

/// Length of one observation for `n` robots.
pub fn obs_len(n: usize) -> usize {
    HEAT_LEN + POSE_LEN * n + MAX_COMPONENTS * COMPONENT_LEN
}

/// One uncovered component.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Component {
    pub cells: u32,
    /// Centroid, world metres.
    pub cx: f64,
    pub cy: f64,
    /// Major-axis angle in [0, pi).
    pub angle: f64,
    /// Bounding box in cells: (row0, col0, row1, col1), inclusive.
    pub bbox: (usize, usize, usize, usize),
}

/// Uncovered components larger than the area threshold, largest first
/// (ties: the one whose first cell comes first in row-major order).
///
/// Labelled by runs: each row's uncovered cells split into runs of
/// consecutive columns, runs that share a column with a run of the row
/// below are joined (union-find), and each run adds its cells' sums in
/// closed form, so the work follows the number of runs, not of cells.
pub fn components(world: &World) -> &[Component] {
    world.components()
}

/// [`components`] of any bitmap over `map`.
pub fn components_of(map: &crate::map::Map, bits: &GridBits) -> Vec<Component> {
    let res = map.resolution();
    let min_cells = MIN_COMPONENT_AREA / (res * res);
    let runs = row_runs(bits);
    // Union-find over runs; runs are in row-major order.
    let mut parent: Vec<u32> = (0..runs.len() as u32).collect();
    fn root(parent: &mut [u32], mut i: u32) -> u32 {
        while parent[i as usize] != i {
            parent[i as usize] = parent[parent[i as usize] as usize];
            i = parent[i as usize];
        }
        i
    }
    let mut below = 0..0;
    let mut start = 0;
    while start < runs.len() {
        let row = runs[start].0;
        let end = start + runs[start..].iter().take_while(|r| r.0 == row).count();
        if below.end > below.start && runs[below.start].0 + 1 == row {
            let mut j = below.start;
            for i in start..end {
                let (_, a, b) = runs[i];
                while j < below.end && runs[j].2 < a {
                    j += 1;
                }
                let mut k = j;
                while k < below.end && runs[k].1 <= b {
                    let (ri, rk) = (root(&mut parent, i as u32), root(&mut parent, k as u32));
                    // The earlier run stays the root, so a root is its
                    // component's first run.
                    let (lo, hi) = (ri.min(rk), ri.max(rk));
                    parent[hi as usize] = lo;
                    k += 1;
                }
            }
        }
        below = start..end;
        start = end;
    }
    #[derive(Clone, Copy)]
    struct Sums {
        n: f64,
        sx: f64,
        sy: f64,
        sxx: f64,
        syy: f64,
        sxy: f64,
        bbox: (usize, usize, usize, usize),
    }
    let mut sums: Vec<Option<Sums>> = vec![None; runs.len()];
    for (i, &(r, a, b)) in runs.iter().enumerate() {
        let g = root(&mut parent, i as u32) as usize;
        let (af, bf) = (a as f64, b as f64);
        let len = bf - af + 1.0;
        let sum_c = len * (af + bf) / 2.0;
        let sum_c2 =
            (bf * (bf + 1.0) * (2.0 * bf + 1.0) - (af - 1.0) * af * (2.0 * af - 1.0)) / 6.0;
        let sx = res * (sum_c + 0.5 * len);
        let sxx = res * res * (sum_c2 + sum_c + 0.25 * len);
        let y = (r as f64 + 0.5) * res;
        let s = sums[g].get_or_insert(Sums {
            n: 0.0,
            sx: 0.0,
            sy: 0.0,
            sxx: 0.0,
            syy: 0.0,
            sxy: 0.0,
            bbox: (r, a, r, b),
        });
        s.n += len;
        s.sx += sx;
        s.sy += len * y;
        s.sxx += sxx;
        s.syy += len * y * y;
        s.sxy += y * sx;
        s.bbox = (
            s.bbox.0.min(r),
            s.bbox.1.min(a),
            s.bbox.2.max(r),
            s.bbox.3.max(b),
        );
    }
    let mut found: Vec<Component> = sums
        .into_iter()
        .flatten()
        .filter(|s| s.n > min_cells)
        .map(|s| {
            let (mx, my) = (s.sx / s.n, s.sy / s.n);
            let (vxx, vyy, vxy) = (
                s.sxx / s.n - mx * mx,
                s.syy / s.n - my * my,
                s.sxy / s.n - mx * my,
            );
            // Major axis of the 2x2 covariance, in closed form.
            let angle = (0.5 * (2.0 * vxy).atan2(vxx - vyy)).rem_euclid(PI);
            Component {
                cells: s.n as u32,
                cx: map.origin()[0] + mx,
                cy: map.origin()[1] + my,
                angle: if angle >= PI { 0.0 } else { angle },
                bbox: s.bbox,
            }
        })
        .collect();
    // Roots are first runs, so the list is in row-major order of first
    // cells; a stable sort keeps that order among equal sizes.
    found.sort_by_key(|c| std::cmp::Reverse(c.cells));
    found
}

/// Runs of consecutive set bits per row: (row, first col, last col).
fn row_runs(bits: &GridBits) -> Vec<(usize, usize, usize)> {
    let mut runs = Vec::new();
    for r in 0..bits.rows() {
        let row = bits.row(r);
        let mut open: Option<usize> = None;
        for (w, &x) in row.iter().enumerate() {
            let mut at = 0u32;
            while at < 64 {
                let shifted = x >> at;
                if open.is_none() {
                    if shifted == 0 {
                        break;
                    }
                    at += shifted.trailing_zeros();
                    open = Some(w * 64 + at as usize);
                } else {
                    let ones = (!shifted).trailing_zeros().min(64 - at);
                    at += ones;
                    if at < 64 {
                        runs.push((
                            r,
                            open.take().expect("a run is open"),
                            w * 64 + at as usize - 1,
                        ));
                    }
                }
            }
        }
        if let Some(a) = open {
            runs.push((r, a, bits.cols() - 1));
        }
    }
    runs
}

/// The parts every agent's observation shares.
struct Shared {
    heat: [f32; HEAT_LEN],
    comps: [f32; MAX_COMPONENTS * COMPONENT_LEN],
}

fn shared(world: &World) -> Shared {
    let cov = world.coverage();
    let mut heat = [0f32; HEAT_LEN];
    heat.copy_from_slice(cov.heatmap());
    let map = &world.model().map;
    let (ox, oy) = (map.origin()[0], map.origin()[1]);
    let mut comps = [0f32; MAX_COMPONENTS * COMPONENT_LEN];
    for (slot, c) in comps.chunks_exact_mut(COMPONENT_LEN).zip(components(world)) {
        slot[0] = ((c.cx - ox) / map.width()) as f32;
        slot[1] = ((c.cy - oy) / map.height()) as f32;
        slot[2] = (c.angle / PI) as f32;
    }
    Shared { heat, comps }
}

fn write_pose(world: &World, i: usize, out: &mut [f32]) {
    let map = &world.model().map;
    let p = &world.config().robot;
    let s = &world.robots()[i];
    let unit = |v: f64| v.clamp(0.0, 1.0) as f32;
    out[0] = unit((s.x - map.origin()[0]) / map.width());
    out[1] = unit((s.y - map.origin()[1]) / map.height());
    out[2] = unit(crate::sensor::rem_turn(s.theta) / (2.0 * PI));
    out[3] = unit(s.v / p.v_max);
    out[4] = unit((s.omega + p.omega_max) / (2.0 * p.omega_max));
}

/// Writes the observation of every robot (ego first), `n` rows of
/// `obs_len(n)`.
pub fn observations(world: &World, out: &mut [f32]) {
    let n = world.n_robots();
    let len = obs_len(n);
    let sh = shared(world);
    for (ego, row) in out.chunks_exact_mut(len).enumerate().take(n) {
        write(world, &sh, ego, row);
    }
}

/// Writes the state (robot 0 first), `obs_len(n)` floats.
pub fn state(world: &World, out: &mut [f32]) {
    let sh = shared(world);
    write(world, &sh, usize::MAX, out);
}

fn write(world: &World, sh: &Shared, ego: usize, out: &mut [f32]) {
    let n = world.n_robots();
    out[..HEAT_LEN].copy_from_slice(&sh.heat);
    let order = (ego < n)
        .then_some(ego)
        .into_iter()
        .chain((0..n).filter(|&i| i != ego));
    for (slot, i) in order.enumerate() {
        let at = HEAT_LEN + POSE_LEN * slot;
        write_pose(world, i, &mut out[at..at + POSE_LEN]);
    }
    out[HEAT_LEN + POSE_LEN * n..].copy_from_slice(&sh.comps);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::{Map, FREE};
    use crate::rng::Rng;

    /// Flood fill, cell by cell: the reference the run labelling must match.
    fn flood(bits: &GridBits) -> Vec<(u32, (usize, usize, usize, usize), f64, f64)> {
        let (rows, cols) = (bits.rows(), bits.cols());
        let mut left = bits.clone();
        let mut out = Vec::new();
        for r0 in 0..rows {
            for c0 in 0..cols {
                if !left.get(r0, c0) {
                    continue;
                }
                left.clear(r0, c0);
                let mut stack = vec![(r0, c0)];
                let (mut n, mut sx, mut sy, mut bbox) = (0u32, 0.0, 0.0, (r0, c0, r0, c0));
                while let Some((r, c)) = stack.pop() {
                    n += 1;
                    sx += c as f64 + 0.5;
                    sy += r as f64 + 0.5;
                    bbox = (bbox.0.min(r), bbox.1.min(c), bbox.2.max(r), bbox.3.max(c));
                    for (nr, nc) in [
                        (r.wrapping_sub(1), c),
                        (r + 1, c),
                        (r, c.wrapping_sub(1)),
                        (r, c + 1),
                    ] {
                        if nr < rows && nc < cols && left.get(nr, nc) {
                            left.clear(nr, nc);
                            stack.push((nr, nc));
                        }
                    }
                }
                out.push((n, bbox, sx / n as f64, sy / n as f64));
            }
        }
        out.sort_by(|a, b| b.0.cmp(&a.0));
        out
    }

    #[test]
    fn run_labelling_matches_a_flood_fill() {
        let mut rng = Rng::new(5);
        for (rows, cols) in [(12, 20), (9, 70), (30, 130)] {
            let map = Map::new(rows, cols, vec![FREE; rows * cols], 1.0, [0.0; 3]).unwrap();
            for density in [0.3, 0.55, 0.8] {
                let mut bits = GridBits::new(rows, cols);
                for r in 0..rows {
                    for c in 0..cols {
                        if rng.next_f64() < density {
                            bits.set(r, c);
                        }
                    }
                }
                let want: Vec<_> = flood(&bits).into_iter().filter(|c| c.0 > 2).collect();
                let got = components_of(&map, &bits);
                assert_eq!(got.len(), want.len(), "{rows}x{cols} at {density}");
                for (g, w) in got.iter().zip(&want) {
                    assert_eq!((g.cells, g.bbox), (w.0, w.1));
                    assert!((g.cx - w.2).abs() < 1e-9 && (g.cy - w.3).abs() < 1e-9);
                }
            }
        }
    }
}
