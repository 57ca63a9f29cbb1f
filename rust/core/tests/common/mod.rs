//! What the integration tests share.

use robocover_core::grid::map::{Map, FREE, OCCUPIED};

/// Map from text rows, top row (highest y) first; '#' occupied.
pub fn text_map(rows: &[&str]) -> Map {
    let (h, w) = (rows.len(), rows[0].len());
    let mut g = vec![FREE; h * w];
    for (i, line) in rows.iter().enumerate() {
        for (c, ch) in line.chars().enumerate() {
            if ch == '#' {
                g[(h - 1 - i) * w + c] = OCCUPIED;
            }
        }
    }
    Map::new(h, w, g, 0.5, [0.0; 3]).unwrap()
}
