//! Text pictures of a world (the `ansi` render mode).

use crate::sensor::wrap_pi;
use crate::world::World;

/// The map as text, top row = highest y: `#` occupied, `?` unknown, a
/// blank for free cells that are not coverable, `.` for coverable cells not
/// yet seen, `1`-`9` for detection counts (`+` above 9), and an arrow per
/// robot showing its heading. A header line gives the step and coverage.
pub fn ansi(world: &World) -> String {
    let map = &world.model().map;
    let (rows, cols) = (map.rows(), map.cols());
    let counts = world.coverage().counts();
    let coverable = world.coverage().coverable();
    let mut cells: Vec<char> = (0..rows * cols)
        .map(|i| {
            let (r, c) = (i / cols, i % cols);
            match map.value(r, c) {
                crate::map::OCCUPIED => '#',
                crate::map::UNKNOWN => '?',
                _ if !coverable.get(r, c) => ' ',
                _ => match counts[i] {
                    0 => '.',
                    n @ 1..=9 => (b'0' + n) as char,
                    _ => '+',
                },
            }
        })
        .collect();
    const ARROWS: [char; 8] = ['→', '↗', '↑', '↖', '←', '↙', '↓', '↘'];
    for s in world.robots() {
        if let Some((r, c)) = map.cell_of(s.x, s.y) {
            let octant =
                ((wrap_pi(s.theta) / (std::f64::consts::PI / 4.0)).round() as i64).rem_euclid(8);
            cells[r * cols + c] = ARROWS[octant as usize];
        }
    }
    let m = world.metrics();
    let mut out = format!(
        "step {}  cpr {:.1} %  (k = {})  k1 {:.1} %  contacts {}\n",
        m.steps,
        100.0 * m.cpr,
        world.config().k,
        100.0 * m.coverage_k1,
        m.contacts
    );
    for r in (0..rows).rev() {
        out.extend(&cells[r * cols..(r + 1) * cols]);
        out.push('\n');
    }
    out
}
