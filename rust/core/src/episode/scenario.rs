//! Built-in scenarios: a map, a start zone, a team size and an episode
//! length each.

use crate::error::{Error, Result};
use crate::grid::map::{Map, FREE, OCCUPIED};
use crate::rng::Rng;

/// An axis-aligned rectangle in world metres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rect {
    pub x0: f64,
    pub y0: f64,
    pub x1: f64,
    pub y1: f64,
}

const fn rect(x0: f64, y0: f64, x1: f64, y1: f64) -> Rect {
    Rect { x0, y0, x1, y1 }
}

#[derive(Clone, Debug)]
pub struct Scenario {
    pub name: &'static str,
    pub description: &'static str,
    pub default_robots: usize,
    /// Where reset draws the start poses.
    pub start_zone: Rect,
    /// True when reset(seed) draws a new map too.
    pub procedural: bool,
}

pub const SCENARIOS: [Scenario; 5] = [
    Scenario {
        name: "warehouse",
        description: "20 m x 20 m storage hall: eight shelf racks in four rows, a cross aisle, a loading strip",
        default_robots: 3,
        start_zone: rect(1.0, 1.0, 19.0, 3.5),
        procedural: false,
    },
    Scenario {
        name: "open",
        description: "20 m x 20 m open floor with four pillars",
        default_robots: 3,
        start_zone: rect(7.0, 7.0, 13.0, 13.0),
        procedural: false,
    },
    Scenario {
        name: "maze",
        description: "20.5 m x 20.5 m maze of 2 m corridors",
        default_robots: 3,
        start_zone: rect(0.5, 0.5, 20.0, 2.5),
        procedural: false,
    },
    Scenario {
        name: "office",
        description: "24 m x 16 m office: a central corridor, twelve rooms with 1.5 m doors",
        default_robots: 3,
        start_zone: rect(1.0, 7.0, 23.0, 9.0),
        procedural: false,
    },
    Scenario {
        name: "random",
        description: "20 m x 20 m hall with random boxes, a new layout for every seed",
        default_robots: 3,
        start_zone: rect(1.0, 1.0, 19.0, 3.0),
        procedural: true,
    },
];

pub fn names() -> Vec<&'static str> {
    SCENARIOS.iter().map(|s| s.name).collect()
}

pub fn get(name: &str) -> Result<&'static Scenario> {
    SCENARIOS.iter().find(|s| s.name == name).ok_or_else(|| {
        Error::Config(format!(
            "unknown scenario {name:?}; expected one of {}",
            names().join(", ")
        ))
    })
}

const RES: f64 = 0.5;

/// A grid under construction, drawn in metres.
struct Canvas {
    rows: usize,
    cols: usize,
    grid: Vec<u8>,
}

impl Canvas {
    fn new(width: f64, height: f64) -> Canvas {
        let (cols, rows) = (
            (width / RES).round() as usize,
            (height / RES).round() as usize,
        );
        Canvas {
            rows,
            cols,
            grid: vec![FREE; rows * cols],
        }
    }

    /// Paints the cells whose centres lie in [x0, x1) x [y0, y1).
    fn fill(&mut self, r: Rect, value: u8) {
        for row in 0..self.rows {
            for col in 0..self.cols {
                let (x, y) = ((col as f64 + 0.5) * RES, (row as f64 + 0.5) * RES);
                if x >= r.x0 && x < r.x1 && y >= r.y0 && y < r.y1 {
                    self.grid[row * self.cols + col] = value;
                }
            }
        }
    }

    fn walls(&mut self) {
        let (w, h) = (self.cols as f64 * RES, self.rows as f64 * RES);
        self.fill(rect(0.0, 0.0, w, RES), OCCUPIED);
        self.fill(rect(0.0, h - RES, w, h), OCCUPIED);
        self.fill(rect(0.0, 0.0, RES, h), OCCUPIED);
        self.fill(rect(w - RES, 0.0, w, h), OCCUPIED);
    }

    fn into_map(self) -> Map {
        Map::new(self.rows, self.cols, self.grid, RES, [0.0; 3]).expect("built-in maps are valid")
    }
}

/// The random scenario's hall side, metres, unless `map_size` says otherwise.
const RANDOM_SIZE: f64 = 20.0;

/// The map of scenario `name`; `seed` matters only for procedural ones,
/// `size` (the hall's side in metres) only for `random`.
pub fn build_map(name: &str, seed: u64, size: Option<f64>) -> Result<Map> {
    let s = get(name)?;
    Ok(match s.name {
        "warehouse" => warehouse(),
        "open" => open(),
        "maze" => maze(),
        "office" => office(),
        _ => random(seed, size.unwrap_or(RANDOM_SIZE)),
    })
}

/// Where scenario `s` draws its start poses on a map of side `size`
/// (`random` only; its strip along the bottom wall stretches with the hall).
pub fn start_zone(s: &Scenario, size: Option<f64>) -> Rect {
    match size {
        Some(side) if s.procedural => {
            let side = (side / RES).round() * RES;
            Rect {
                x1: side - 1.0,
                ..s.start_zone
            }
        }
        _ => s.start_zone,
    }
}

fn warehouse() -> Map {
    let mut m = Canvas::new(20.0, 20.0);
    m.walls();
    // Racks 1 m deep, 2.5 m aisles between the rows, a 2 m cross aisle.
    for y in [5.0, 8.5, 12.0, 15.5] {
        m.fill(rect(2.5, y, 9.0, y + 1.0), OCCUPIED);
        m.fill(rect(11.0, y, 17.5, y + 1.0), OCCUPIED);
    }
    m.into_map()
}

fn open() -> Map {
    let mut m = Canvas::new(20.0, 20.0);
    m.walls();
    for (x, y) in [(5.0, 5.0), (14.0, 5.0), (5.0, 14.0), (14.0, 14.0)] {
        m.fill(rect(x, y, x + 1.0, y + 1.0), OCCUPIED);
    }
    m.into_map()
}

fn maze() -> Map {
    // 8 x 8 maze cells, each a 2 m corridor square plus a 0.5 m wall.
    const N: usize = 8;
    const CELL: f64 = 2.5;
    let size = N as f64 * CELL + RES;
    let mut m = Canvas::new(size, size);
    m.fill(rect(0.0, 0.0, size, size), OCCUPIED);
    // A depth-first maze from a fixed seed: the layout is part of the scenario.
    let mut rng = Rng::new(0x6d617a65);
    let mut visited = [[false; N]; N];
    let mut stack = vec![(0usize, 0usize)];
    visited[0][0] = true;
    let open_cell = |m: &mut Canvas, i: usize, j: usize| {
        let (x, y) = (i as f64 * CELL + RES, j as f64 * CELL + RES);
        m.fill(rect(x, y, x + CELL - RES, y + CELL - RES), FREE);
    };
    open_cell(&mut m, 0, 0);
    while let Some(&(i, j)) = stack.last() {
        let mut next = Vec::new();
        for (di, dj) in [(1i32, 0i32), (-1, 0), (0, 1), (0, -1)] {
            let (ni, nj) = (i as i32 + di, j as i32 + dj);
            if ni >= 0
                && nj >= 0
                && (ni as usize) < N
                && (nj as usize) < N
                && !visited[ni as usize][nj as usize]
            {
                next.push((ni as usize, nj as usize));
            }
        }
        if next.is_empty() {
            stack.pop();
            continue;
        }
        let (ni, nj) = next[rng.below(next.len())];
        visited[ni][nj] = true;
        open_cell(&mut m, ni, nj);
        // Knock down the wall between the two cells.
        let (x0, y0) = (i.min(ni) as f64 * CELL + RES, j.min(nj) as f64 * CELL + RES);
        if ni != i {
            m.fill(rect(x0, y0, x0 + 2.0 * CELL - RES, y0 + CELL - RES), FREE);
        } else {
            m.fill(rect(x0, y0, x0 + CELL - RES, y0 + 2.0 * CELL - RES), FREE);
        }
        stack.push((ni, nj));
    }
    // The bottom row of cells is one open hall, so the whole start zone is
    // one connected strip.
    m.fill(rect(RES, RES, size - RES, CELL), FREE);
    m.into_map()
}

fn office() -> Map {
    let mut m = Canvas::new(24.0, 16.0);
    m.walls();
    // Corridor y in [7, 9]; rooms below (y < 6.5) and above (y > 9.5).
    m.fill(rect(0.0, 6.5, 24.0, 7.0), OCCUPIED);
    m.fill(rect(0.0, 9.0, 24.0, 9.5), OCCUPIED);
    for i in 0..6 {
        let x = i as f64 * 4.0;
        if i > 0 {
            m.fill(rect(x, 0.0, x + 0.5, 6.5), OCCUPIED);
            m.fill(rect(x, 9.5, x + 0.5, 16.0), OCCUPIED);
        }
        // Doors 1.5 m wide.
        m.fill(rect(x + 1.5, 6.5, x + 3.0, 7.0), FREE);
        m.fill(rect(x + 1.5, 9.0, x + 3.0, 9.5), FREE);
    }
    m.into_map()
}

/// A square hall of side `size` m (rounded to whole cells) with random
/// boxes: 10 to 16 on the default 20 m, as many per square metre on other
/// sizes, kept off a 1.5 m margin by the side walls and out of the start
/// strip's 4.5 m at the bottom and a 1.5 m margin at the top.
fn random(seed: u64, size: f64) -> Map {
    let mut rng = Rng::new(seed);
    let mut m = Canvas::new(size, size);
    let side = m.cols as f64 * RES;
    m.walls();
    let density = (side / RANDOM_SIZE).powi(2);
    let boxes = (10.0 * density).round() as usize + rng.below((7.0 * density).round() as usize);
    for _ in 0..boxes {
        let (w, h) = (
            1.0 + rng.below(7) as f64 * 0.5,
            1.0 + rng.below(7) as f64 * 0.5,
        );
        let x = 1.5 + rng.below(((side - 3.0 - w) / 0.5) as usize) as f64 * 0.5;
        let y = 4.5 + rng.below(((side - 6.0 - h) / 0.5) as usize) as f64 * 0.5;
        m.fill(rect(x, y, x + w, y + h), OCCUPIED);
    }
    m.into_map()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_scenario_builds_with_its_zone_free() {
        for s in &SCENARIOS {
            let m = build_map(s.name, 3, None).unwrap();
            let z = s.start_zone;
            let (r, c) = m.cell_of((z.x0 + z.x1) / 2.0, (z.y0 + z.y1) / 2.0).unwrap();
            assert!(!m.blocks(r, c), "{} start zone centre is blocked", s.name);
            assert!(m.grid().iter().filter(|&&v| v == FREE).count() > 200);
        }
        assert_eq!(build_map("warehouse", 0, None).unwrap().rows(), 40);
        assert!(get("nope").unwrap_err().to_string().contains("warehouse"));
    }

    #[test]
    fn random_layouts_follow_the_seed() {
        assert_eq!(
            build_map("random", 1, None).unwrap(),
            build_map("random", 1, None).unwrap()
        );
        assert_ne!(
            build_map("random", 1, None).unwrap(),
            build_map("random", 2, None).unwrap()
        );
        assert_eq!(
            build_map("warehouse", 1, None).unwrap(),
            build_map("warehouse", 2, None).unwrap()
        );
        // The default size is the 20 m hall, box for box.
        assert_eq!(
            build_map("random", 5, Some(20.0)).unwrap(),
            build_map("random", 5, None).unwrap()
        );
    }

    #[test]
    fn random_halls_grow_with_map_size() {
        // The free share inside the walls (which take a larger share of a
        // small hall), averaged over a few layouts.
        let inner_free = |size: Option<f64>| {
            let shares: Vec<f64> = (0..5)
                .map(|seed| {
                    let m = build_map("random", seed, size).unwrap();
                    let (rows, cols) = (m.rows(), m.cols());
                    let inner = (1..rows - 1)
                        .flat_map(|r| (1..cols - 1).map(move |c| (r, c)))
                        .filter(|&(r, c)| m.grid()[r * cols + c] == FREE)
                        .count();
                    inner as f64 / ((rows - 2) * (cols - 2)) as f64
                })
                .collect();
            shares.iter().sum::<f64>() / shares.len() as f64
        };
        let big = build_map("random", 4, Some(100.0)).unwrap();
        assert_eq!((big.rows(), big.cols()), (200, 200));
        // Boxes keep their density.
        assert!((inner_free(Some(100.0)) - inner_free(None)).abs() < 0.05);
        let zone = start_zone(get("random").unwrap(), Some(100.0));
        assert_eq!((zone.x0, zone.x1, zone.y1), (1.0, 99.0, 3.0));
        assert_eq!(
            start_zone(get("maze").unwrap(), Some(100.0)),
            get("maze").unwrap().start_zone
        );
    }
}
