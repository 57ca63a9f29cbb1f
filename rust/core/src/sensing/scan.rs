//! Simulated LiDAR scans for viewers (the ROS `LaserScan` messages): the
//! range along each beam to the first cell that blocks sight, traced cell
//! by cell (Amanatides & Woo 1987, "A Fast Voxel Traversal Algorithm for
//! Ray Tracing"). A beam stops at the first occupied or unknown cell it
//! enters, the rule that blocks the engine's sight lines; where it passes
//! exactly through a cell corner, both cells beside the corner block it, as
//! in the supercover walk of sight lines. Outside the map blocks. The range
//! is the exact distance to the face of that cell.

use crate::grid::map::Map;

/// Ranges in metres from each pose (x, y, theta) along each beam angle
/// (relative to theta), pose-major; +inf where nothing blocks within
/// `range_max` (REP 117), 0 where the pose's own cell blocks.
pub fn ranges(map: &Map, poses: &[[f64; 3]], angles: &[f64], range_max: f64) -> Vec<f32> {
    let mut out = Vec::with_capacity(poses.len() * angles.len());
    for &[x, y, theta] in poses {
        out.extend(angles.iter().map(|a| beam(map, x, y, theta + a, range_max)));
    }
    out
}

/// One beam from (x, y) at angle `a`.
fn beam(map: &Map, x: f64, y: f64, a: f64, range_max: f64) -> f32 {
    let [ox, oy, _] = map.origin();
    let res = map.resolution();
    // Grid units: one cell is 1.
    let (px, py) = ((x - ox) / res, (y - oy) / res);
    let (dx, dy) = (a.cos(), a.sin());
    let limit = range_max / res;
    let (mut ix, mut iy) = (px.floor() as i64, py.floor() as i64);
    let (sx, sy) = (if dx > 0.0 { 1 } else { -1 }, if dy > 0.0 { 1 } else { -1 });
    // Distance along the beam between two vertical (horizontal) cell
    // borders, and to the next one.
    let delta = |d: f64| {
        if d != 0.0 {
            (1.0 / d).abs()
        } else {
            f64::INFINITY
        }
    };
    let first = |i: i64, s: i64, p: f64, d: f64| {
        if d != 0.0 {
            ((i + i64::from(s > 0)) as f64 - p) / d
        } else {
            f64::INFINITY
        }
    };
    let (tdx, tdy) = (delta(dx), delta(dy));
    let (mut tx, mut ty) = (first(ix, sx, px, dx), first(iy, sy, py, dy));
    let solid = |r: i64, c: i64| {
        !(0..map.rows() as i64).contains(&r)
            || !(0..map.cols() as i64).contains(&c)
            || map.blocks(r as usize, c as usize)
    };
    if solid(iy, ix) {
        return 0.0;
    }
    loop {
        let t = tx.min(ty);
        if t > limit {
            return f32::INFINITY;
        }
        let (step_x, step_y) = (tx <= ty, ty <= tx);
        let nx = ix + if step_x { sx } else { 0 };
        let ny = iy + if step_y { sy } else { 0 };
        let corner = step_x && step_y && (solid(iy, nx) || solid(ny, ix));
        if solid(ny, nx) || corner {
            return (t * res) as f32;
        }
        (ix, iy) = (nx, ny);
        if step_x {
            tx += tdx;
        }
        if step_y {
            ty += tdy;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 10 x 10 room of 0.5 m cells walled on every side.
    fn room() -> Map {
        let mut grid = vec![0u8; 100];
        for i in 0..10 {
            for j in [0, 9] {
                grid[i * 10 + j] = 1;
                grid[j * 10 + i] = 1;
            }
        }
        Map::new(10, 10, grid, 0.5, [0.0, 0.0, 0.0]).unwrap()
    }

    #[test]
    fn beams_end_on_the_faces_of_walls() {
        let map = room();
        // From the middle (2.5, 2.5) the inner wall faces are 2 m away.
        let r = ranges(
            &map,
            &[[2.5, 2.5, 0.0]],
            &[0.0, std::f64::consts::FRAC_PI_2],
            10.0,
        );
        assert_eq!(r, vec![2.0, 2.0]);
        // Toward a corner: the beam through the corner of four cells stops
        // where the first blocked cell beside the corner begins.
        let diag = ranges(
            &map,
            &[[2.5, 2.5, std::f64::consts::FRAC_PI_4]],
            &[0.0],
            10.0,
        );
        assert!(
            (diag[0] as f64 - 2.0 * 2f64.sqrt()).abs() < 1e-5,
            "{diag:?}"
        );
    }

    #[test]
    fn nothing_within_range_is_infinite_and_a_blocked_start_is_zero() {
        let map = room();
        assert_eq!(
            ranges(&map, &[[2.5, 2.5, 0.0]], &[0.0], 1.0),
            vec![f32::INFINITY]
        );
        assert_eq!(ranges(&map, &[[0.2, 0.2, 0.0]], &[0.0], 10.0), vec![0.0]);
        // Off the map counts as blocked too.
        assert_eq!(ranges(&map, &[[-3.0, 2.5, 0.0]], &[0.0], 10.0), vec![0.0]);
    }
}
