//! The static half of a world: the map and every table derived from it
//! once (clearance, line of sight, heatmap blocks). Worlds share it behind
//! an `Arc`, so cloning a world copies only its dynamic state.

use std::sync::{Arc, Mutex, Weak};

use rayon::prelude::*;

use crate::config::{Config, SensorKind};
use crate::error::{Error, Result};
use crate::grid::bits::GridBits;
use crate::grid::map::Map;
use crate::sensing::geometry::SUBS;
use crate::sensing::{Geometry, Sight, Visibility};
use crate::threads;

/// Side of the coverage heatmap of the encoding.
pub const HEATMAP: usize = 16;

/// Sub-cells per cell side of the clearance grid. A power of two (see
/// `sub_cell`), so even: no sub-cell centre sits where robots often stand,
/// at a cell centre, which at 0.5 m cells is exactly one radius from a
/// wall, where the bound settles nothing.
const SUB: usize = 4;

/// Largest map a world is built on, cells (1024 x 1024).
pub const MAX_MODEL_CELLS: usize = 1 << 20;

/// The sensor's geometry from each sub-cell viewpoint and its merged sight
/// lines ([`Sight`]), shared by every live model with the same range (in
/// cells) and field of view: it depends on no map, and building it takes
/// about as long as a map's tables.
fn shared_views(range_cells: f64, fov_deg: f64) -> Arc<Sight> {
    type Live = Vec<((u64, u64), Weak<Sight>)>;
    static LIVE: Mutex<Live> = Mutex::new(Vec::new());
    let key = (range_cells.to_bits(), fov_deg.to_bits());
    let mut live = LIVE.lock().unwrap_or_else(|e| e.into_inner());
    live.retain(|(_, views)| views.strong_count() > 0);
    let found = live.iter().find(|(k, _)| *k == key);
    if let Some(views) = found.and_then(|(_, views)| views.upgrade()) {
        return views;
    }
    let views = Arc::new(Sight::new(range_cells, fov_deg));
    live.push((key, Arc::downgrade(&views)));
    views
}

/// How far clearances are measured: a little beyond one step's travel.
fn clearance_cap(cfg: &Config, res: f64) -> f64 {
    cfg.robot.radius + (2.0 * res).max(cfg.robot.v_max * cfg.dt + res)
}

/// Longest sensor range, in cells.
pub const MAX_RANGE_CELLS: usize = 127;

/// Largest visibility table a world may build, bytes.
pub const MAX_TABLE_BYTES: usize = 1 << 30;

#[derive(Debug)]
pub struct MapModel {
    pub map: Map,
    pub blocked: GridBits,
    pub free: GridBits,
    /// Distance to the nearest blocked cell or map edge from the centre of
    /// each of SUB x SUB sub-cells per cell, capped a little beyond one
    /// step's travel (metres).
    clearance: Vec<f32>,
    /// The same at each cell's centre.
    centre_clearance: Vec<f32>,
    pub radius: f64,
    pub sensor: SensorKind,
    sensor_range: f64,
    fov_deg: f64,
    /// How far clearances are measured (see `clearance_cap`).
    cap: f64,
    /// The sensor geometry from each sub-cell viewpoint (see
    /// [`crate::sensing::geometry::SUBS`]), in sub-cell order, and its
    /// sight lines.
    pub views: Arc<Sight>,
    /// Line of sight per free cell (empty for the footprint sensor).
    pub visibility: Option<Visibility>,
    /// Heatmap block (row-major from the lower-left) of each cell.
    pub block_of: Vec<u8>,
    /// The columns of each bitmap word that share a heatmap block, as
    /// (bit mask, block): word w's runs are
    /// `block_runs[run_start[w]..run_start[w + 1]]`. Blocks grow along a
    /// row, so each block meets a word in one run; counting a bitmap per
    /// block is one popcount per run.
    pub block_runs: Vec<(u64, u8)>,
    pub run_start: Vec<u32>,
    /// Per cell: the index of its run among its word's runs.
    pub run_of: Vec<u8>,
}

/// Runs of equal blocks per bitmap word, their starts and each cell's run
/// (see [`MapModel::block_runs`]).
type BlockRuns = (Vec<(u64, u8)>, Vec<u32>, Vec<u8>);

fn block_runs(block_of: &[u8], rows: usize, cols: usize) -> BlockRuns {
    let wpr = crate::grid::bits::words_for(cols);
    let mut runs: Vec<(u64, u8)> = Vec::new();
    let mut start = Vec::with_capacity(rows * wpr + 1);
    let mut run_of = vec![0u8; rows * cols];
    for r in 0..rows {
        for q in 0..wpr {
            start.push(runs.len() as u32);
            let first = runs.len();
            for c in q * 64..cols.min(q * 64 + 64) {
                let (bit, b) = (1u64 << (c % 64), block_of[r * cols + c]);
                match runs[first..].last_mut() {
                    Some(run) if run.1 == b => run.0 |= bit,
                    _ => runs.push((bit, b)),
                }
                run_of[r * cols + c] = (runs.len() - 1 - first) as u8;
            }
        }
    }
    start.push(runs.len() as u32);
    (runs, start, run_of)
}

impl MapModel {
    pub fn new(map: Map, cfg: &Config) -> Result<Arc<MapModel>> {
        cfg.validate()?;
        let (rows, cols) = (map.rows(), map.cols());
        if rows * cols > MAX_MODEL_CELLS {
            return Err(Error::Map(format!(
                "a {rows} x {cols} map is larger than the {MAX_MODEL_CELLS}-cell limit of a world; \
                 load it at a coarser resolution (load_map(path, resolution=...))"
            )));
        }
        let mut blocked = GridBits::new(rows, cols);
        let mut free = GridBits::new(rows, cols);
        for r in 0..rows {
            for c in 0..cols {
                if map.blocks(r, c) {
                    blocked.set(r, c);
                } else {
                    free.set(r, c);
                }
            }
        }
        let radius = cfg.robot.radius;
        let res = map.resolution();
        let (cells, _) = Geometry::sizes(cfg.sensor_range / res, cfg.fov_deg);
        if cfg.sensor == SensorKind::Lidar && cells > MAX_RANGE_CELLS {
            return Err(Error::Config(format!(
                "sensor_range {} m is {cells} cells at {res} m per cell; at most {MAX_RANGE_CELLS} are \
                 supported: use a shorter range or load the map at a coarser resolution",
                cfg.sensor_range
            )));
        }
        let views = shared_views(cfg.sensor_range / res, cfg.fov_deg);
        let visibility = match cfg.sensor {
            SensorKind::Footprint => None,
            SensorKind::Lidar => {
                let bytes = Visibility::table_bytes(&views[0], free.count());
                if bytes > MAX_TABLE_BYTES {
                    return Err(Error::Map(format!(
                        "a {rows} x {cols} map at {res} m with a {} m sensor range needs {} MiB of \
                         line-of-sight tables (limit {} MiB); load it at a coarser resolution",
                        cfg.sensor_range,
                        bytes >> 20,
                        MAX_TABLE_BYTES >> 20
                    )));
                }
                Some(Visibility::build(&blocked, views.clone())?)
            }
        };
        let cap = clearance_cap(cfg, res);
        let (clearance, centre_clearance) = clearances(&map, cap)?;
        let block_of = (0..rows * cols)
            .map(|i| {
                let (r, c) = (i / cols, i % cols);
                let br = ((2 * r + 1) * HEATMAP / (2 * rows)).min(HEATMAP - 1);
                let bc = ((2 * c + 1) * HEATMAP / (2 * cols)).min(HEATMAP - 1);
                (br * HEATMAP + bc) as u8
            })
            .collect::<Vec<u8>>();
        let (block_runs, run_start, run_of) = block_runs(&block_of, rows, cols);
        Ok(Arc::new(MapModel {
            map,
            blocked,
            free,
            clearance,
            centre_clearance,
            radius,
            sensor: cfg.sensor,
            sensor_range: cfg.sensor_range,
            cap,
            fov_deg: cfg.fov_deg,
            views,
            visibility,
            block_of,
            block_runs,
            run_start,
            run_of,
        }))
    }

    /// A model of `map` for `cfg`, shared with every live env of this
    /// process that built one for the same map and sensor: building the
    /// line-of-sight tables takes tens of milliseconds, and copies of an env
    /// (pickling, deep copies, vector envs) would each pay it again.
    pub fn shared(map: Map, cfg: &Config) -> Result<Arc<MapModel>> {
        static LIVE: Mutex<Vec<Weak<MapModel>>> = Mutex::new(Vec::new());
        let live = || LIVE.lock().unwrap_or_else(|e| e.into_inner());
        let fitting = |live: &[Weak<MapModel>], map: &Map| {
            live.iter()
                .filter_map(Weak::upgrade)
                .find(|m| m.map == *map && m.fits(cfg))
        };
        let found = {
            let mut live = live();
            live.retain(|w| w.strong_count() > 0);
            fitting(&live, &map)
        };
        if let Some(model) = found {
            return Ok(model);
        }
        let model = MapModel::new(map, cfg)?;
        let mut live = live();
        // Another thread may have built the same model meanwhile: every
        // env then shares the first one.
        if let Some(first) = fitting(&live, &model.map) {
            return Ok(first);
        }
        live.push(Arc::downgrade(&model));
        Ok(model)
    }

    /// The geometry of a viewpoint at a cell's centre; every view shares
    /// its window layout.
    pub fn geometry(&self) -> &Geometry {
        &self.views[crate::sensing::geometry::CENTRE_SUB]
    }

    /// The cell holding (x, y) and the sub-cell viewpoint a sensor there
    /// views from.
    #[inline]
    pub fn viewpoint(&self, x: f64, y: f64) -> Option<(usize, usize, usize)> {
        self.map.sub_cell_of(x, y, SUBS)
    }

    /// True when this model was built for the same map and the same
    /// sensor, robot geometry and step reach as `cfg` asks for.
    pub fn fits(&self, cfg: &Config) -> bool {
        self.radius == cfg.robot.radius
            && self.sensor == cfg.sensor
            && self.sensor_range == cfg.sensor_range
            && self.fov_deg == cfg.fov_deg
            && self.cap == clearance_cap(cfg, self.map.resolution())
    }

    /// Clearance of the centre of cell (r, c).
    pub fn clearance(&self, r: usize, c: usize) -> f64 {
        self.centre_clearance[r * self.map.cols() + c] as f64
    }

    /// The sub-cell holding (x, y): its clearance and the squared distance
    /// from (x, y) to its centre.
    #[inline]
    fn sub_cell(&self, x: f64, y: f64) -> Option<(f64, f64)> {
        let m = &self.map;
        let step = m.resolution() / SUB as f64;
        // SUB is a power of two: scaling by it is exact, so this is
        // (x - ox) / step bit for bit.
        let (fc, fr) = (
            m.in_cells(x - m.origin()[0]) * SUB as f64,
            m.in_cells(y - m.origin()[1]) * SUB as f64,
        );
        let (cols, rows) = (m.cols() * SUB, m.rows() * SUB);
        // Truncation is floor for the non-negative values that pass (NaN
        // fails); casting through u32 is cheaper than to usize and, as the
        // sub-grid is far narrower than 2^32, rejects the same values.
        let (c, r) = (fc as u32 as usize, fr as u32 as usize);
        if !(fc >= 0.0 && fr >= 0.0 && c < cols && r < rows) {
            return None;
        }
        let centre = (
            m.origin()[0] + (c as f64 + 0.5) * step,
            m.origin()[1] + (r as f64 + 0.5) * step,
        );
        let d2 = (x - centre.0).powi(2) + (y - centre.1).powi(2);
        Some((self.clearance[r * cols + c] as f64, d2))
    }

    /// A cell a robot can stand in with room to turn and move on: its
    /// centre is at least a quarter cell farther than the radius from any
    /// obstacle. Reachability floods through these.
    pub fn navigable(&self, r: usize, c: usize) -> bool {
        self.clearance(r, c) >= self.radius + 0.25 * self.map.resolution() - 1e-9
    }

    /// A lower bound on the distance from (x, y) to the nearest obstacle
    /// or map edge (negative off the map).
    pub fn point_clearance(&self, x: f64, y: f64) -> f64 {
        match self.sub_cell(x, y) {
            Some((clear, d2)) => clear - d2.sqrt(),
            None => -1.0,
        }
    }

    /// True when the robot disc at (x, y) overlaps the map edge or a
    /// blocked cell (touching is allowed).
    pub fn collides(&self, x: f64, y: f64) -> bool {
        match self.sub_cell(x, y) {
            Some(sub) => self.collides_in(sub, x, y),
            None => true,
        }
    }

    /// [`MapModel::collides`] for a point on the map, given its sub-cell's
    /// clearance and squared distance to that sub-cell's centre.
    fn collides_in(&self, (clear, d2): (f64, f64), x: f64, y: f64) -> bool {
        // The sub-cell centre's clearance, give or take the point's distance
        // to that centre, bounds the point's from both sides, which settles
        // most points without the exact test (1e-6 covers the f32 rounding).
        let slack = clear - self.radius - 1e-6;
        if slack > 0.0 && d2 <= slack * slack {
            return false;
        }
        let short = self.radius - clear - 1e-6;
        if short > 0.0 && d2 < short * short {
            return true;
        }
        disc_hits(&self.map, x, y, self.radius)
    }

    /// True when the robot disc stays clear at every state of `path`. A
    /// state with room to spare vouches for the states after it that lie
    /// within that room, so few states need a lookup.
    pub fn path_clear(&self, path: &[crate::robot::kinematics::State]) -> bool {
        let mut i = 0;
        while i < path.len() {
            let p = &path[i];
            // Off the map collides.
            let Some(sub) = self.sub_cell(p.x, p.y) else {
                return false;
            };
            let room = sub.0 - sub.1.sqrt() - self.radius - 1e-6;
            i += 1;
            if room <= 0.0 {
                if self.collides_in(sub, p.x, p.y) {
                    return false;
                }
                // Turning in place repeats a position: it is clear again.
                while i < path.len() && (path[i].x, path[i].y) == (p.x, p.y) {
                    i += 1;
                }
                continue;
            }
            let room2 = room * room;
            while i < path.len() && (path[i].x - p.x).powi(2) + (path[i].y - p.y).powi(2) <= room2 {
                i += 1;
            }
        }
        true
    }
}

/// Exact disc test against the map edge and blocked cells.
fn disc_hits(m: &Map, x: f64, y: f64, radius: f64) -> bool {
    let (ox, oy) = (m.origin()[0], m.origin()[1]);
    if x - radius < ox
        || y - radius < oy
        || x + radius > ox + m.width()
        || y + radius > oy + m.height()
    {
        return true;
    }
    let mut hit = false;
    crate::sensing::footprint_rows(m, x, y, radius, |r, c0, c1| {
        hit |= (c0..=c1).any(|c| m.blocks(r, c))
    });
    hit
}

/// Clearances from the centre of each of SUB x SUB sub-cells per cell
/// (row-major over the sub-cell grid) and from each cell's centre, capped
/// at `cap`; 0 in blocked cells. A cell's points share the blocked cells
/// near them, gathered once.
fn clearances(m: &Map, cap: f64) -> Result<(Vec<f32>, Vec<f32>)> {
    let (rows, cols, res) = (m.rows(), m.cols(), m.resolution());
    let (ox, oy) = (m.origin()[0], m.origin()[1]);
    let step = res / SUB as f64;
    let mut subs = vec![0f32; rows * cols * SUB * SUB];
    let mut centres = vec![0f32; rows * cols];
    // A row of cells at a time: its SUB rows of sub-cells and its centres.
    threads::install(|| {
        subs.par_chunks_mut(SUB * cols * SUB)
            .zip(centres.par_chunks_mut(cols))
            .enumerate()
            .for_each_init(Vec::new, |near, (r, (sub_rows, centre_row))| {
                for (c, centre) in centre_row.iter_mut().enumerate() {
                    if m.blocks(r, c) {
                        continue;
                    }
                    blocked_near(m, r, c, cap, near);
                    let at = |x: f64, y: f64| clearance_among(m, near, x, y, cap) as f32;
                    let (x, y) = m.centre(r, c);
                    *centre = at(x, y);
                    for (i, fr) in (r * SUB..(r + 1) * SUB).enumerate() {
                        for fc in c * SUB..(c + 1) * SUB {
                            let (x, y) =
                                (ox + (fc as f64 + 0.5) * step, oy + (fr as f64 + 0.5) * step);
                            sub_rows[i * cols * SUB + fc] = at(x, y);
                        }
                    }
                }
            })
    })?;
    Ok((subs, centres))
}

/// The lower-left corners of the blocked cells that a point of cell (r, c)
/// could be within `cap` of, into `out`.
fn blocked_near(m: &Map, r: usize, c: usize, cap: f64, out: &mut Vec<(f64, f64)>) {
    let (rows, cols, res) = (m.rows() as isize, m.cols() as isize, m.resolution());
    let (ox, oy) = (m.origin()[0], m.origin()[1]);
    let reach = (cap / res).ceil() as isize + 1;
    out.clear();
    for dr in -reach..=reach {
        for dc in -reach..=reach {
            let (rr, cc) = (r as isize + dr, c as isize + dc);
            if rr < 0 || cc < 0 || rr >= rows || cc >= cols || !m.blocks(rr as usize, cc as usize) {
                continue;
            }
            out.push((ox + cc as f64 * res, oy + rr as f64 * res));
        }
    }
}

/// Distance from (x, y) to the nearest of the blocked cells `near` (their
/// lower-left corners) or the map's edge, capped at `cap`.
fn clearance_among(m: &Map, near: &[(f64, f64)], x: f64, y: f64, cap: f64) -> f64 {
    let res = m.resolution();
    let (ox, oy) = (m.origin()[0], m.origin()[1]);
    let edge = [x - ox, y - oy, ox + m.width() - x, oy + m.height() - y];
    let mut best = edge.iter().copied().fold(cap, f64::min);
    for &(x0, y0) in near {
        let gx = (x0 - x).max(0.0).max(x - (x0 + res));
        let gy = (y0 - y).max(0.0).max(y - (y0 + res));
        // hypot(gx, gy) is at least the larger of the two, and exactly it
        // where the other is 0: most cells settle without it.
        if gx.max(gy) >= best {
            continue;
        }
        best = best.min(if gx == 0.0 {
            gy
        } else if gy == 0.0 {
            gx
        } else {
            gx.hypot(gy)
        });
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::map::{FREE, OCCUPIED};

    fn corridor() -> Arc<MapModel> {
        // 5 rows x 6 cols at 0.5 m, a pillar at (2, 3).
        let mut g = vec![FREE; 30];
        g[2 * 6 + 3] = OCCUPIED;
        MapModel::new(
            Map::new(5, 6, g, 0.5, [0.0; 3]).unwrap(),
            &Config::default(),
        )
        .unwrap()
    }

    #[test]
    fn clearance_and_collisions() {
        let m = corridor();
        assert!((m.clearance(2, 2) - 0.25).abs() < 1e-6);
        assert!((m.clearance(0, 0) - 0.25).abs() < 1e-6, "map edge counts");
        assert!((m.clearance(2, 1) - 0.75).abs() < 1e-6);
        assert!(!m.navigable(2, 2) && m.navigable(2, 1));
        assert!(!m.collides(0.75, 1.25));
        assert!(
            m.collides(1.3, 1.25),
            "disc reaches the pillar's left face at x = 1.5"
        );
        assert!(!m.collides(1.25, 1.25), "touching is allowed");
        assert!(m.collides(0.2, 1.0), "past the map edge");
        assert!(m.collides(-1.0, 1.0));
        // Near the pillar the exact test decides, far from it the bound.
        for k in 0..200 {
            let x = 0.26 + k as f64 * 0.0125;
            let exact = disc_hits(&m.map, x, 1.25, m.radius);
            assert_eq!(m.collides(x, 1.25), exact, "x = {x}");
        }
    }

    #[test]
    fn clearances_are_the_distance_to_the_nearest_blocked_cell_or_edge() {
        // Every point against every blocked cell: gathering only the
        // blocked cells near each cell must give the same values, bit for bit.
        let (rows, cols, res) = (16, 18, 0.5);
        let mut rng = crate::rng::Rng::new(7);
        let g: Vec<u8> = (0..rows * cols)
            .map(|_| if rng.below(14) == 0 { OCCUPIED } else { FREE })
            .collect();
        let map = Map::new(rows, cols, g, res, [-1.0, 2.0, 0.0]).unwrap();
        let cap = clearance_cap(&Config::default(), res);
        let (subs, centres) = clearances(&map, cap).unwrap();
        let all: Vec<(f64, f64)> = (0..rows * cols)
            .filter(|&i| map.blocks(i / cols, i % cols))
            .map(|i| {
                (
                    -1.0 + (i % cols) as f64 * res,
                    2.0 + (i / cols) as f64 * res,
                )
            })
            .collect();
        let exact = |r: usize, c: usize, x: f64, y: f64| {
            if map.blocks(r, c) {
                0.0
            } else {
                clearance_among(&map, &all, x, y, cap) as f32
            }
        };
        let step = res / SUB as f64;
        for fr in 0..rows * SUB {
            for fc in 0..cols * SUB {
                let (x, y) = (
                    -1.0 + (fc as f64 + 0.5) * step,
                    2.0 + (fr as f64 + 0.5) * step,
                );
                let want = exact(fr / SUB, fc / SUB, x, y);
                assert_eq!(
                    subs[fr * cols * SUB + fc].to_bits(),
                    want.to_bits(),
                    "({fr}, {fc})"
                );
            }
        }
        for r in 0..rows {
            for c in 0..cols {
                let (x, y) = map.centre(r, c);
                assert_eq!(centres[r * cols + c].to_bits(), exact(r, c, x, y).to_bits());
            }
        }
        // Points whose nearest wall is more than two cells away, short of
        // the cap: the farthest cells gathered decide those.
        let far = subs
            .iter()
            .filter(|&&d| d as f64 > 2.0 * res && (d as f64) < cap);
        assert!(far.count() > 10);
    }

    #[test]
    fn path_clear_agrees_with_every_point() {
        use crate::robot::kinematics::State;
        let m = corridor();
        for y in [0.3, 0.75, 1.0, 1.25, 1.6, 2.2] {
            let path: Vec<State> = (0..30)
                .map(|k| State::at_rest(0.3 + 0.09 * k as f64, y, 0.0))
                .collect();
            let each = path.iter().all(|s| !m.collides(s.x, s.y));
            assert_eq!(m.path_clear(&path), each, "y = {y}");
        }
    }

    #[test]
    fn heatmap_blocks_follow_cell_centres() {
        // 40 cells a side: blocks of 2.5 cells, by where each centre falls.
        let m = MapModel::new(
            Map::new(40, 40, vec![FREE; 1600], 0.5, [0.0; 3]).unwrap(),
            &Config::default(),
        )
        .unwrap();
        let block = |r: usize, c: usize| m.block_of[r * 40 + c] as usize;
        assert_eq!((block(0, 0), block(1, 1), block(2, 2)), (0, 0, 17));
        assert_eq!(block(2, 0), 16);
        assert_eq!(block(39, 39), HEATMAP * HEATMAP - 1);
        // A map smaller than the heatmap leaves some blocks empty.
        assert_eq!(corridor().block_of[0], 17);
    }
}
