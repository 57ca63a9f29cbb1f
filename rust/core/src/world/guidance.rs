//! Guidance toward uncovered cells that no candidate can see.
//!
//! When none of a robot's candidates sees a not-yet-covered cell, their
//! coverage scores all tie at zero and say nothing about where to go. The
//! guide then gives each robot a target: the uncovered components (all
//! sizes, the largest one more than there are robots) are assigned to robots nearest first, one component per
//! robot while they last, and each robot is ranked by how much nearer its
//! candidates bring it, along reachable cells, to a cell from which its
//! component is in line of sight (for the footprint sensor: next to it).
//!
//! Distance fields are kept behind an `Arc` (the clones of a planner share
//! them) and only components with uncovered cells left are handed out.
//! They are built anew when an idle robot has no live component to go to;
//! a robot that arrives where its field ends and sees nothing (that end may
//! have been computed for cells covered since) has its own component's
//! field computed anew from the cells still uncovered.
//!
//! Each thread keeps the fields it made last: a planner's playouts and the
//! replays of dropped worlds ask again and again for the same ones
//! (warehouse, 3 robots, the first 5 decisions: 2,508 builds of 52
//! distinct uncovered sets; a whole episode: 8,166 refreshes of 1,529).

use std::cell::RefCell;
use std::sync::{Arc, Weak};

use crate::bytes::{mix, Reader, Writer};
use crate::error::{Error, Result};
use crate::grid::bits::GridBits;
use crate::grid::map::Map;
use crate::sensing::or_window;
use crate::world::model::MapModel;

/// Cells of a component whose viewpoints seed its field, at most.
const SEED_CELLS: usize = 48;
/// Field value of cells from which no target can be reached.
pub const FAR: u16 = u16::MAX;
/// Fields each thread keeps, at most, and the bytes they may hold.
const RECENT_FIELDS: usize = 8;
const RECENT_BYTES: usize = 256 << 10;

thread_local! {
    /// This thread's last fields, most recent first.
    static RECENT: RefCell<Vec<Made>> = const { RefCell::new(Vec::new()) };
}

/// What fields were made from, besides the uncovered set they hold. The
/// weak references keep their targets' addresses from being reused while
/// an entry lives, so equal addresses mean the same inputs.
enum Source {
    Build {
        model: Weak<MapModel>,
        reach: Weak<GridBits>,
        targets: usize,
    },
    Refresh {
        model: Weak<MapModel>,
        from: Weak<Fields>,
        k: usize,
        avoid: usize,
    },
}

impl Source {
    /// The inputs as addresses and numbers: equal keys, equal inputs (a
    /// build's reachable set and a refresh's fields are never one
    /// allocation, so the two kinds cannot meet).
    fn key(&self) -> (usize, usize, usize, usize) {
        match self {
            Source::Build {
                model,
                reach,
                targets,
            } => (
                model.as_ptr() as usize,
                reach.as_ptr() as usize,
                *targets,
                usize::MAX,
            ),
            Source::Refresh {
                model,
                from,
                k,
                avoid,
            } => (model.as_ptr() as usize, from.as_ptr() as usize, *k, *avoid),
        }
    }

    /// False once what it names is gone: no caller can ask for it again.
    fn live(&self) -> bool {
        match self {
            Source::Build { model, reach, .. } => {
                model.strong_count() > 0 && reach.strong_count() > 0
            }
            Source::Refresh { model, from, .. } => {
                model.strong_count() > 0 && from.strong_count() > 0
            }
        }
    }
}

struct Made {
    source: Source,
    hash: u64,
    bytes: usize,
    fields: Arc<Fields>,
}

/// The fields this thread last made from `source` for `uncovered`, or
/// `make`'s, which are kept for the next time.
fn recent(source: Source, uncovered: &GridBits, make: impl FnOnce() -> Arc<Fields>) -> Arc<Fields> {
    let hash = uncovered.words().iter().fold(0, |h, &w| mix(h, w));
    let same = |m: &Made| {
        m.hash == hash && m.source.key() == source.key() && m.fields.uncovered == *uncovered
    };
    let hit = RECENT.with_borrow_mut(|recent| {
        let at = recent.iter().position(same)?;
        recent[..=at].rotate_right(1);
        Some(recent[0].fields.clone())
    });
    if let Some(fields) = hit {
        return fields;
    }
    // Made outside the borrow, so that making may itself use the memo.
    let fields = make();
    let mut bytes = 0;
    fields.parts(|_, n| bytes += n);
    if bytes > RECENT_BYTES {
        // Too large to keep: the others stay.
        return fields;
    }
    RECENT.with_borrow_mut(|recent| {
        recent.retain(|m| m.source.live());
        recent.insert(
            0,
            Made {
                source,
                hash,
                bytes,
                fields: fields.clone(),
            },
        );
        let mut total = 0;
        let keep = recent
            .iter()
            .take(RECENT_FIELDS)
            .take_while(|m| {
                total += m.bytes;
                total <= RECENT_BYTES
            })
            .count();
        recent.truncate(keep);
    });
    fields
}

/// Distance fields of the largest uncovered components.
#[derive(Debug)]
pub struct Fields {
    uncovered: GridBits,
    /// The cells of each component, as row-major indices.
    cells: Vec<Arc<[u32]>>,
    /// One field per component: 4-connected steps over reachable cells to
    /// the nearest cell that sees the component. Shared between the
    /// versions a refresh makes.
    fields: Vec<Arc<[u16]>>,
    /// The reachable cells as a search grid (see [`Grid`]).
    grid: Arc<Grid>,
}

impl Fields {
    /// Most bytes the fields of a world on `map` with `robots` robots hold:
    /// a field per target component (one per robot and one more), the
    /// components' cells, two bitmaps and, on maps wider than a word, the
    /// padded search grid.
    pub fn max_bytes(map: &Map, robots: usize) -> usize {
        let cells = map.cells();
        let bitmap = map.rows() * map.cols().div_ceil(64) * 8;
        let padded = if map.cols() > 64 {
            (map.rows() + 2) * (map.cols() + 2) * 2
        } else {
            0
        };
        (robots + 1) * cells * 2 + cells * 4 + 2 * bitmap + padded
    }

    /// The allocations these fields hold, as (address, bytes): the struct
    /// with its bitmap and lists, then each component's cells and field and
    /// the search grid, which versions of the fields share (see
    /// [`Fields::refresh`]), so that memory accounting counts each once.
    pub fn parts(&self, mut f: impl FnMut(usize, usize)) {
        use std::mem::size_of;
        f(
            self as *const Fields as usize,
            size_of::<Fields>()
                + self.uncovered.heap_bytes()
                + (self.cells.capacity() + self.fields.capacity()) * size_of::<Arc<[u32]>>(),
        );
        for c in &self.cells {
            f(c.as_ptr() as usize, c.len() * 4);
        }
        for d in &self.fields {
            f(d.as_ptr() as usize, d.len() * 2);
        }
        let grid = &self.grid;
        f(
            Arc::as_ptr(grid) as usize,
            size_of::<Grid>() + grid.open.heap_bytes() + grid.padded.capacity() * 2,
        );
    }

    /// True when these fields were built for exactly this uncovered set.
    pub fn exact(&self, uncovered: &GridBits) -> bool {
        self.uncovered == *uncovered
    }

    /// True while component `k` still has an uncovered cell.
    pub fn alive(&self, k: usize, uncovered: &GridBits) -> bool {
        self.cells[k].iter().any(|&i| holds(uncovered, i))
    }

    /// The cells of component `k`, row-major indices.
    pub fn cells(&self, k: usize) -> &[u32] {
        &self.cells[k]
    }

    pub(crate) fn write(&self, w: &mut Writer) {
        self.uncovered.write(w);
        w.len(self.cells.len());
        for (cells, field) in self.cells.iter().zip(&self.fields) {
            w.u32s(cells);
            w.u16s(field);
        }
    }

    /// Fields read back; the search grid is the reachable cells' again.
    pub(crate) fn read(r: &mut Reader, model: &MapModel, reach: &GridBits) -> Result<Arc<Fields>> {
        let (rows, cols) = (model.map.rows(), model.map.cols());
        let uncovered = GridBits::read(r, rows, cols)?;
        let n = r.len(16)?;
        let (mut cells, mut fields) = (Vec::with_capacity(n), Vec::with_capacity(n));
        for _ in 0..n {
            let c = r.u32s()?;
            if c.iter().any(|&i| i as usize >= rows * cols) {
                return Err(Error::Snapshot("a guidance target lies off the map".into()));
            }
            let f = r.u16s()?;
            if f.len() != rows * cols {
                return Err(Error::Snapshot(
                    "a distance field does not fit the map".into(),
                ));
            }
            cells.push(Arc::from(c));
            fields.push(Arc::from(f));
        }
        Ok(Arc::new(Fields {
            uncovered,
            cells,
            fields,
            grid: Arc::new(Grid::new(reach)),
        }))
    }

    /// Fields for the `targets` largest components of `uncovered` (this
    /// thread's last ones for the same inputs, if it has them).
    pub fn build(
        model: &Arc<MapModel>,
        reach: &Arc<GridBits>,
        uncovered: &GridBits,
        targets: usize,
    ) -> Arc<Fields> {
        let source = Source::Build {
            model: Arc::downgrade(model),
            reach: Arc::downgrade(reach),
            targets,
        };
        recent(source, uncovered, || {
            Fields::compute(model, reach, uncovered, targets)
        })
    }

    /// [`Fields::build`] without looking at earlier builds.
    fn compute(
        model: &MapModel,
        reach: &GridBits,
        uncovered: &GridBits,
        targets: usize,
    ) -> Arc<Fields> {
        let mut cells = components(uncovered);
        cells.sort_by_key(|c| std::cmp::Reverse(c.len()));
        cells.truncate(targets);
        let grid = Arc::new(Grid::new(reach));
        let fields = cells
            .iter()
            .map(|c| field_to(model, &grid, c, None))
            .collect();
        Arc::new(Fields {
            uncovered: uncovered.clone(),
            cells,
            fields,
            grid,
        })
    }

    /// These fields with component `k` cut down to its cells still
    /// uncovered and its field computed anew, leading away from `avoid` (a
    /// robot arrived where the old one ended and saw nothing there that
    /// would count); this thread's last such fields, if it has them.
    pub fn refresh(
        this: &Arc<Fields>,
        k: usize,
        model: &Arc<MapModel>,
        uncovered: &GridBits,
        avoid: usize,
    ) -> Arc<Fields> {
        let source = Source::Refresh {
            model: Arc::downgrade(model),
            from: Arc::downgrade(this),
            k,
            avoid,
        };
        recent(source, uncovered, || {
            this.refreshed(k, model, uncovered, avoid)
        })
    }

    /// [`Fields::refresh`] without looking at earlier ones.
    fn refreshed(
        &self,
        k: usize,
        model: &MapModel,
        uncovered: &GridBits,
        avoid: usize,
    ) -> Arc<Fields> {
        let mut out = Fields {
            uncovered: uncovered.clone(),
            cells: self.cells.clone(),
            fields: self.fields.clone(),
            grid: self.grid.clone(),
        };
        let mut kept = Vec::with_capacity(self.cells[k].len());
        kept.extend(self.cells[k].iter().filter(|&&i| holds(uncovered, i)));
        out.cells[k] = kept.into();
        out.fields[k] = field_to(model, &self.grid, &out.cells[k], Some(avoid));
        Arc::new(out)
    }

    pub fn len(&self) -> usize {
        self.fields.len()
    }

    pub fn is_empty(&self) -> bool {
        self.fields.is_empty()
    }

    pub fn field(&self, k: usize) -> &[u16] {
        &self.fields[k]
    }

    /// Steps from `cell` along field `k`. A robot may stand in a cell next
    /// to an obstacle that reachability leaves out, so its neighbours count
    /// too, one step farther.
    pub fn steps_from(&self, k: usize, cell: usize, cols: usize) -> u16 {
        steps_near(&self.fields[k], cell, cols)
    }

    /// A live component for each robot: nearest pairs first, each component
    /// to one robot while there are enough, then the nearest one. `cells` are
    /// the robots' cell indices; None for a robot no live target can be
    /// reached from.
    pub fn assign(&self, cells: &[usize], alive: &[bool]) -> Vec<Option<usize>> {
        let mut pairs: Vec<(u16, usize, usize)> = Vec::with_capacity(cells.len() * self.len());
        for (i, &cell) in cells.iter().enumerate() {
            for (k, f) in self.fields.iter().enumerate() {
                let d = steps_near(f, cell, self.uncovered.cols());
                if alive[k] && d != FAR {
                    pairs.push((d, i, k));
                }
            }
        }
        pairs.sort_unstable();
        let mut out = vec![None; cells.len()];
        let mut taken = vec![false; self.fields.len()];
        for &(_, i, k) in &pairs {
            if out[i].is_none() && !taken[k] {
                out[i] = Some(k);
                taken[k] = true;
            }
        }
        for &(_, i, k) in &pairs {
            if out[i].is_none() {
                out[i] = Some(k);
            }
        }
        out
    }
}

/// Steps over the cells of `open` to row-major cell `cell` (FAR where
/// unreached): the field a route planner steers a robot along.
pub fn field_to_cell(open: &GridBits, cell: usize) -> Arc<[u16]> {
    let mut seeds = GridBits::new(open.rows(), open.cols());
    seeds.set(cell / open.cols(), cell % open.cols());
    seeds.and_assign(open);
    Grid::new(open).distances(&seeds)
}

/// True when row-major cell `i` is set in `bits`.
fn holds(bits: &GridBits, i: u32) -> bool {
    // u32 operands keep the division narrow.
    let cols = bits.cols() as u32;
    bits.get((i / cols) as usize, (i % cols) as usize)
}

/// The field at `cell`, or one more than its lowest 8-neighbour where the
/// cell itself is off the field.
pub fn steps_near(field: &[u16], cell: usize, cols: usize) -> u16 {
    if field[cell] != FAR {
        return field[cell];
    }
    let rows = field.len() / cols;
    let (r, c) = (cell / cols, cell % cols);
    let mut best = FAR;
    for dr in -1..=1isize {
        for dc in -1..=1isize {
            // Off the map's first row or column wraps past the last.
            let (nr, nc) = (r.wrapping_add_signed(dr), c.wrapping_add_signed(dc));
            if nr < rows && nc < cols {
                best = best.min(field[nr * cols + nc]);
            }
        }
    }
    best.saturating_add(1)
}

/// Steps over reachable cells to the nearest cell other than `avoid` that
/// sees one of `cells`.
fn field_to(model: &MapModel, grid: &Grid, cells: &[u32], avoid: Option<usize>) -> Arc<[u16]> {
    let (rows, cols) = (model.map.rows(), model.map.cols());
    let mut seeds = GridBits::new(rows, cols);
    match &model.visibility {
        // Line of sight to a spread of the component's cells is enough to
        // lead a robot there; large components need not be seen whole.
        // Line of sight is symmetric between free cells.
        Some(vis) => {
            let stride = cells.len().div_ceil(SEED_CELLS).max(1);
            for &i in cells.iter().step_by(stride) {
                let (r, c) = (i as usize / cols, i as usize % cols);
                if let Some(w) = vis.seers(cols, r, c) {
                    or_window(model.geometry(), w, r, c, &mut seeds);
                }
            }
        }
        // A footprint covers the cell it stands in: the field leads into
        // the nearest uncovered cell itself.
        None => {
            for &i in cells {
                seeds.set(i as usize / cols, i as usize % cols);
            }
        }
    }
    seeds.and_assign(&grid.open);
    if let Some(cell) = avoid {
        seeds.clear(cell / cols, cell % cols);
    }
    grid.distances(&seeds)
}

/// The reachable cells, as a breadth-first search runs on them.
#[derive(Debug)]
struct Grid {
    open: GridBits,
    /// On maps wider than one word a row: the map with a one-cell border,
    /// each cell UNSEEN where it is open and WALL elsewhere, so a queue
    /// step needs neither bounds checks nor a second lookup. Empty on
    /// narrower maps, which are searched on `open` a level at a time.
    padded: Vec<u16>,
}

const UNSEEN: u16 = FAR;
const WALL: u16 = FAR - 1;

impl Grid {
    fn new(open: &GridBits) -> Grid {
        let (rows, cols) = (open.rows(), open.cols());
        let mut padded = Vec::new();
        if open.words_per_row() > 1 {
            padded = vec![WALL; (rows + 2) * (cols + 2)];
            open.for_each(|r, c| padded[(r + 1) * (cols + 2) + c + 1] = UNSEEN);
        }
        Grid {
            open: open.clone(),
            padded,
        }
    }

    /// Breadth-first steps from `seeds` (all open), FAR where unreached;
    /// paths longer than a field can count (FAR - 1 steps) stay unreached.
    fn distances(&self, seeds: &GridBits) -> Arc<[u16]> {
        if self.padded.is_empty() {
            distances_by_rows(&self.open, seeds)
        } else {
            self.distances_by_cells(seeds)
        }
    }

    /// [`Grid::distances`] cell by cell, with a queue: on wide maps a
    /// level's rows are many words, most of them with no frontier cell.
    fn distances_by_cells(&self, seeds: &GridBits) -> Arc<[u16]> {
        let (rows, cols) = (self.open.rows(), self.open.cols());
        let width = cols + 2;
        let mut dist = self.padded.clone();
        // Each cell enters the queue once, so it never outgrows the grid.
        let mut queue = vec![0u32; rows * cols];
        let mut tail = 0;
        seeds.for_each(|r, c| {
            let i = (r + 1) * width + c + 1;
            dist[i] = 0;
            queue[tail] = i as u32;
            tail += 1;
        });
        let mut head = 0;
        while head < tail {
            let i = queue[head] as usize;
            head += 1;
            // A cell FAR - 1 steps away is not expanded, so that value can
            // mark walls as well.
            let d = dist[i] + 1;
            if d == FAR {
                continue;
            }
            for j in [i - width, i + width, i - 1, i + 1] {
                if dist[j] == UNSEEN {
                    dist[j] = d;
                    queue[tail] = j as u32;
                    tail += 1;
                }
            }
        }
        (0..rows)
            .flat_map(|r| (0..cols).map(move |c| (r, c)))
            .map(|(r, c)| match self.open.get(r, c) {
                true => dist[(r + 1) * width + c + 1],
                false => FAR,
            })
            .collect()
    }
}

/// [`Grid::distances`] on a map whose rows fit one word, a whole level at
/// a time: the next level is the frontier shifted one cell each way,
/// within the open cells not reached yet. A cell costs the write of its
/// distance and a level a few operations per row the frontier spans,
/// where a queue would pay for every cell's four neighbours.
fn distances_by_rows(open: &GridBits, seeds: &GridBits) -> Arc<[u16]> {
    let (rows, cols) = (open.rows(), open.cols());
    let mut out: Arc<[u16]> = std::iter::repeat_n(FAR, rows * cols).collect();
    let dist = Arc::get_mut(&mut out).expect("a new Arc is not shared");
    let mark = |dist: &mut [u16], r: usize, mut bits: u64, d: u16| {
        while bits != 0 {
            dist[r * cols + bits.trailing_zeros() as usize] = d;
            bits &= bits - 1;
        }
    };
    // A zero row past the last one stands for the map edge below.
    let mut front = seeds.words().to_vec();
    front.push(0);
    let mut unreached: Vec<u64> = open
        .words()
        .iter()
        .zip(seeds.words())
        .map(|(o, s)| o & !s)
        .collect();
    // The frontier lies in rows lo..hi.
    let (mut lo, mut hi) = (rows, 0);
    for (r, &bits) in front[..rows].iter().enumerate() {
        if bits != 0 {
            mark(dist, r, bits, 0);
            (lo, hi) = (lo.min(r), r + 1);
        }
    }
    for d in 1..FAR {
        if lo >= hi {
            break;
        }
        let first = lo.saturating_sub(1);
        let span = first..(hi + 1).min(rows);
        (lo, hi) = (rows, 0);
        // The frontier is updated in place, top row first: the old
        // frontier of the row above is kept aside.
        let front = &mut front[first..=span.end];
        let mut above = 0;
        for (j, left) in unreached[span].iter_mut().enumerate() {
            let here = front[j];
            let new = (above | front[j + 1] | here << 1 | here >> 1) & *left;
            above = here;
            front[j] = new;
            if new != 0 {
                *left ^= new;
                mark(dist, first + j, new, d);
                (lo, hi) = (lo.min(first + j), first + j + 1);
            }
        }
    }
    out
}

/// 4-connected components of a bitmap as row-major cell indices, in the
/// order of their first cells (row-major), each in depth-first discovery
/// order from its first cell, neighbours pushed above, below, left, right.
/// The order matters: a large component's field is seeded from every few
/// of its cells in this order.
fn components(bits: &GridBits) -> Vec<Arc<[u32]>> {
    let (rows, cols, wpr) = (bits.rows(), bits.cols(), bits.words_per_row());
    let mut left = bits.words().to_vec();
    // Clears bit `bit` of word `w` of `left`; true when it was set.
    let take = |left: &mut [u64], w: usize, bit: usize| {
        let was = left[w] >> bit & 1 == 1;
        left[w] &= !(1 << bit);
        was
    };
    let mut out = Vec::new();
    let (mut stack, mut cells) = (Vec::new(), Vec::new());
    for w0 in 0..left.len() {
        while left[w0] != 0 {
            let bit = left[w0].trailing_zeros() as usize;
            left[w0] &= left[w0] - 1;
            stack.push((w0 / wpr, (w0 % wpr) * 64 + bit));
            while let Some((r, c)) = stack.pop() {
                cells.push((r * cols + c) as u32);
                let w = r * wpr + c / 64;
                if r > 0 && take(&mut left, w - wpr, c % 64) {
                    stack.push((r - 1, c));
                }
                if r + 1 < rows && take(&mut left, w + wpr, c % 64) {
                    stack.push((r + 1, c));
                }
                if c > 0 && take(&mut left, r * wpr + (c - 1) / 64, (c - 1) % 64) {
                    stack.push((r, c - 1));
                }
                if c + 1 < cols && take(&mut left, r * wpr + (c + 1) / 64, (c + 1) % 64) {
                    stack.push((r, c + 1));
                }
            }
            out.push(Arc::from(cells.as_slice()));
            cells.clear();
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;
    use crate::grid::bits::{flood_fill, random_bits};
    use crate::grid::map::{Map, FREE, OCCUPIED};
    use crate::rng::Rng;

    /// Breadth-first steps cell by cell, with a queue.
    fn reference_distances(open: &GridBits, seeds: &GridBits) -> Vec<u16> {
        let (rows, cols) = (open.rows(), open.cols());
        let mut dist = vec![FAR; rows * cols];
        let mut queue = std::collections::VecDeque::new();
        seeds.for_each(|r, c| {
            dist[r * cols + c] = 0;
            queue.push_back((r, c));
        });
        while let Some((r, c)) = queue.pop_front() {
            let d = dist[r * cols + c] + 1;
            if d == FAR {
                continue;
            }
            for (nr, nc) in [
                (r.wrapping_sub(1), c),
                (r + 1, c),
                (r, c.wrapping_sub(1)),
                (r, c + 1),
            ] {
                if nr < rows && nc < cols && open.get(nr, nc) && dist[nr * cols + nc] == FAR {
                    dist[nr * cols + nc] = d;
                    queue.push_back((nr, nc));
                }
            }
        }
        dist
    }

    #[test]
    fn distances_agree_with_a_queue_search() {
        let mut rng = Rng::new(7);
        // One word per row, a full word, and rows spanning two and three words.
        for (rows, cols) in [(1, 1), (40, 40), (23, 64), (17, 65), (12, 130)] {
            for density in [0.0, 0.3, 0.45] {
                let mut open = GridBits::new(rows, cols);
                let mut seeds = GridBits::new(rows, cols);
                for r in 0..rows {
                    for c in 0..cols {
                        if rng.next_f64() >= density {
                            open.set(r, c);
                            if rng.below(40) == 0 {
                                seeds.set(r, c);
                            }
                        }
                    }
                }
                let want = reference_distances(&open, &seeds);
                assert_eq!(
                    *Grid::new(&open).distances(&seeds),
                    *want,
                    "{rows} x {cols} at {density}"
                );
            }
        }
    }

    #[test]
    fn components_come_in_flood_fill_order() {
        let mut rng = Rng::new(11);
        for (rows, cols) in [(1, 1), (40, 40), (23, 64), (17, 65), (12, 130)] {
            for density in [0.3, 0.6, 0.9] {
                let bits = random_bits(rows, cols, density, &mut rng);
                let got: Vec<Vec<u32>> = components(&bits).iter().map(|c| c.to_vec()).collect();
                let want: Vec<Vec<u32>> = flood_fill(&bits)
                    .iter()
                    .map(|cells| cells.iter().map(|&(r, c)| (r * cols + c) as u32).collect())
                    .collect();
                assert_eq!(got, want, "{rows} x {cols} at {density}");
            }
        }
    }

    #[test]
    fn distances_stop_at_the_longest_countable_path() {
        // Corridors one cell longer than a field counts, searched both ways:
        // down a column (rows of one word) and along a row (many words).
        let n = FAR as usize + 2;
        for (rows, cols) in [(n, 1), (1, n)] {
            let mut open = GridBits::new(rows, cols);
            (0..n).for_each(|i| open.set(i % rows, i % cols));
            let mut seeds = GridBits::new(rows, cols);
            seeds.set(0, 0);
            let got = Grid::new(&open).distances(&seeds);
            assert_eq!(*got, *reference_distances(&open, &seeds));
            assert_eq!((got[n - 3], got[n - 2]), (FAR - 1, FAR), "{rows} x {cols}");
        }
    }

    /// 6 x 12 at 0.5 m, a wall at col 5 with a gap at the top row, and
    /// its free cells as the reachable ones.
    fn walled() -> (Arc<MapModel>, Arc<GridBits>) {
        let (rows, cols) = (6, 12);
        let mut g = vec![FREE; rows * cols];
        for r in 0..rows - 1 {
            g[r * cols + 5] = OCCUPIED;
        }
        let cfg = Config {
            sensor_range: 1.0,
            ..Config::default()
        };
        let model = MapModel::new(Map::new(rows, cols, g, 0.5, [0.0; 3]).unwrap(), &cfg).unwrap();
        let reach = model.free.clone();
        (model, Arc::new(reach))
    }

    #[test]
    fn fields_lead_around_walls_and_targets_are_shared_out() {
        let (model, reach) = walled();
        let (rows, cols) = (model.map.rows(), model.map.cols());
        let mut uncovered = GridBits::new(rows, cols);
        uncovered.set(0, 10);
        uncovered.set(0, 1);
        let fields = Fields::build(&model, &reach, &uncovered, 4);
        assert_eq!(fields.len(), 2);
        // From (0, 3) the target at (0, 10) is reached over the top gap.
        let far = fields.field(0)[3].min(fields.field(1)[3]);
        let near = fields.field(0)[3].max(fields.field(1)[3]);
        assert!(far <= 2 && near > 8, "{far} {near}");
        // Two robots, one each side: each gets the target on its side.
        let a = fields.assign(&[3, 9], &[true, true]);
        assert_ne!(a[0], a[1]);
        let k = (0..2).find(|&k| fields.cells(k) == [1]).unwrap();
        assert!(fields.exact(&uncovered) && fields.alive(k, &uncovered));
        uncovered.clear(0, 1);
        assert!(!fields.exact(&uncovered) && !fields.alive(k, &uncovered));
        assert!(fields.alive(1 - k, &uncovered));
        // Only live components are handed out.
        let mut alive = [true, true];
        alive[k] = false;
        assert_eq!(
            fields.assign(&[3, 9], &alive),
            vec![Some(1 - k), Some(1 - k)]
        );
    }

    #[test]
    fn fields_are_reused_for_the_same_inputs_only() {
        let (model, reach) = walled();
        let (rows, cols) = (model.map.rows(), model.map.cols());
        let set = |cells: &[(usize, usize)]| {
            let mut bits = GridBits::new(rows, cols);
            cells.iter().for_each(|&(r, c)| bits.set(r, c));
            bits
        };
        let first = set(&[(0, 1), (0, 10)]);
        let built = Fields::build(&model, &reach, &first, 4);
        assert!(Arc::ptr_eq(
            &built,
            &Fields::build(&model, &reach, &first, 4)
        ));
        // Another count of targets, another model with the same map, or
        // another set: built anew, as a build without the memo would be.
        let fewer = Fields::build(&model, &reach, &first, 1);
        assert!(!Arc::ptr_eq(&built, &fewer) && fewer.len() == 1);
        let (twin, twin_reach) = walled();
        assert!(!Arc::ptr_eq(
            &built,
            &Fields::build(&twin, &reach, &first, 4)
        ));
        assert!(!Arc::ptr_eq(
            &built,
            &Fields::build(&model, &twin_reach, &first, 4)
        ));
        let second = set(&[(0, 1), (4, 10)]);
        let other = Fields::build(&model, &reach, &second, 4);
        let fresh = Fields::compute(&model, &reach, &second, 4);
        assert!(other.exact(&second));
        for k in 0..fresh.len() {
            assert_eq!(
                (other.cells(k), other.field(k)),
                (fresh.cells(k), fresh.field(k))
            );
        }
        // Refreshes likewise: the same fields, component, set and cell.
        let k = (0..built.len()).find(|&k| built.cells(k) == [1]).unwrap();
        let left = set(&[(0, 10)]);
        let again = Fields::refresh(&built, k, &model, &left, 3);
        assert!(Arc::ptr_eq(
            &again,
            &Fields::refresh(&built, k, &model, &left, 3)
        ));
        let elsewhere = Fields::refresh(&built, k, &model, &left, 4);
        assert!(!Arc::ptr_eq(&again, &elsewhere));
        let fresh = built.refreshed(k, &model, &left, 4);
        assert_eq!(
            (elsewhere.cells(k), elsewhere.field(k)),
            (fresh.cells(k), fresh.field(k))
        );
        // The most recent fields are kept, and no more of them.
        assert!(Arc::ptr_eq(
            &built,
            &Fields::build(&model, &reach, &first, 4)
        ));
        for c in 0..RECENT_FIELDS {
            Fields::build(&model, &reach, &set(&[(2, c % cols), (3, c / cols)]), 4);
        }
        assert!(!Arc::ptr_eq(
            &built,
            &Fields::build(&model, &reach, &first, 4)
        ));
    }

    #[test]
    fn the_memo_keeps_to_its_bounds() {
        let kept = || RECENT.with_borrow(|r| r.len());
        let (model, reach) = walled();
        let mut small = GridBits::new(model.map.rows(), model.map.cols());
        small.set(0, 1);
        let built = Fields::build(&model, &reach, &small, 4);
        assert_eq!(kept(), 1);
        // Fields larger than the whole budget are handed out, not kept, and
        // the others stay.
        let cfg = Config {
            sensor_range: 1.0,
            ..Config::default()
        };
        let n = 200;
        let open = MapModel::new(
            Map::new(n, n, vec![FREE; n * n], 0.5, [0.0; 3]).unwrap(),
            &cfg,
        );
        let open = open.unwrap();
        let everywhere = Arc::new(open.free.clone());
        let mut corners = GridBits::new(n, n);
        for (r, c) in [(0, 0), (0, n - 1), (n - 1, 0), (n - 1, n - 1)] {
            corners.set(r, c);
        }
        let large = Fields::build(&open, &everywhere, &corners, 4);
        assert!(
            large.len() == 4
                && !Arc::ptr_eq(&large, &Fields::build(&open, &everywhere, &corners, 4))
        );
        assert!(Arc::ptr_eq(
            &built,
            &Fields::build(&model, &reach, &small, 4)
        ));
        assert_eq!(kept(), 1);
        // Fields of a model that is gone are dropped at the next build.
        drop((built, model, reach));
        let (other, other_reach) = walled();
        Fields::build(&other, &other_reach, &small, 4);
        assert_eq!(kept(), 1);
    }
}
