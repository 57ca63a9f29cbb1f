//! Radio links between robots: a log-distance path-loss model with a loss
//! per blocked cell on the straight line between the two robots.

use crate::config::CommParams;
use crate::grid::map::Map;

/// Received signal strength at distance `d` metres through `walls`
/// blocked cells, dBm.
pub fn rssi(p: &CommParams, d: f64, walls: u32) -> f64 {
    p.p0_dbm - 10.0 * p.exponent * d.max(1.0).log10() - p.wall_loss_db * walls as f64
}

/// Blocked cells met along the straight line from `a` to `b`, sampled
/// every quarter cell.
pub fn walls_between(map: &Map, a: (f64, f64), b: (f64, f64)) -> u32 {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let steps = ((dx.hypot(dy) / (0.25 * map.resolution())).ceil() as usize).max(1);
    let mut last = None;
    let mut walls = 0;
    for s in 0..=steps {
        let t = s as f64 / steps as f64;
        let cell = map.cell_of(a.0 + t * dx, a.1 + t * dy);
        if cell != last {
            if let Some((r, c)) = cell {
                walls += map.blocks(r, c) as u32;
            }
            last = cell;
        }
    }
    walls
}

/// True when a link from `a` to `b` holds: RSSI at least what free space
/// gives at the configured range.
pub fn linked(p: &CommParams, map: &Map, a: (f64, f64), b: (f64, f64)) -> bool {
    let d = (b.0 - a.0).hypot(b.1 - a.1);
    if d > p.range {
        return false;
    }
    rssi(p, d, walls_between(map, a, b)) >= rssi(p, p.range, 0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::map::{FREE, OCCUPIED};

    #[test]
    fn walls_weaken_links() {
        let mut g = vec![FREE; 40];
        g[5] = OCCUPIED; // row 0, col 5
        let map = Map::new(1, 40, g, 0.5, [0.0; 3]).unwrap();
        let p = CommParams::with_range(8.0);
        assert_eq!(walls_between(&map, (0.25, 0.25), (5.0, 0.25)), 1);
        assert!(
            linked(&p, &map, (0.25, 0.25), (2.0, 0.25)),
            "short, no wall"
        );
        assert!(
            !linked(&p, &map, (0.25, 0.25), (19.0, 0.25)),
            "beyond range"
        );
        // 7.5 m through one wall: 3 dB lost is more than the margin left.
        assert!(!linked(&p, &map, (0.25, 0.25), (7.75, 0.25)));
        assert!(
            linked(&p, &map, (3.0, 0.25), (10.5, 0.25)),
            "same distance, clear line"
        );
        assert!(rssi(&p, 2.0, 0) > rssi(&p, 4.0, 0));
    }
}
