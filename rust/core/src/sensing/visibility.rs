//! Per free cell, 360-degree line-of-sight sets as bit windows centred on
//! the cell: one from each sub-cell viewpoint, the cells seen from all of
//! them, and the cells that see this one from all of theirs. A view is a
//! window minus the blind wedge behind the heading.

use std::ops::Deref;
use std::sync::OnceLock;

use rayon::prelude::*;

use super::geometry::{Geometry, SUBS};
use crate::error::{Error, Result};
use crate::grid::bits::{or64, read64, GridBits};
use crate::grid::map::Map;
use crate::threads;

/// One sensor's geometry from each sub-cell viewpoint, in sub-cell order,
/// and (built on first use) their sight lines merged per offset. It
/// depends on no map, so one is shared by every map the sensor is used on.
#[derive(Debug)]
pub struct Sight {
    views: Vec<Geometry>,
    lines: OnceLock<Lines>,
}

impl Sight {
    pub fn new(range_cells: f64, fov_deg: f64) -> Sight {
        Sight {
            views: (0..SUBS * SUBS)
                .map(|sub| Geometry::viewed_from(range_cells, fov_deg, sub))
                .collect(),
            lines: OnceLock::new(),
        }
    }

    fn lines(&self) -> &Lines {
        self.lines.get_or_init(|| Lines::of(&self.views))
    }
}

impl Deref for Sight {
    type Target = [Geometry];

    fn deref(&self) -> &[Geometry] {
        &self.views
    }
}

/// Windows per free cell: one per sub-cell, the robust one and the seers.
const PER_CELL: usize = SUBS * SUBS + 2;

/// Per free cell: the line-of-sight windows, each kind in its own table in
/// slot order, so the robust windows that every ranking reads sit together
/// and a cell's sub-cell views, which sensing reads, sit together.
#[derive(Clone, Debug)]
pub struct Visibility {
    slot: Vec<u32>,
    /// The `SUBS`^2 sub-cell windows of each cell.
    subs: Vec<u64>,
    /// The cells seen from every sub-cell of the cell: what a robot in the
    /// cell sees wherever in it it stands.
    robust: Vec<u64>,
    /// The cells whose robust window holds the cell: where a robot can
    /// stand to see it.
    seers: Vec<u64>,
    window_len: usize,
}

const NO_SLOT: u32 = u32::MAX;

/// `len` zero words, or an error where the allocation fails (a job with a
/// capped address space) instead of an abort. Zeroed a slice at a time, so
/// that Ctrl-C is seen while a table of gigabytes is cleared.
fn zeroed(len: usize) -> Result<Vec<u64>> {
    const SLICE: usize = 1 << 20;
    let mut words = Vec::new();
    words.try_reserve_exact(len).map_err(|_| {
        Error::Map(format!(
            "could not allocate {} MiB of line-of-sight tables; load the map at a coarser \
             resolution or use a shorter sensor range",
            (len * 8) >> 20
        ))
    })?;
    while words.len() < len {
        threads::check_interrupt()?;
        words.resize((words.len() + SLICE).min(len), 0);
    }
    Ok(words)
}

impl Visibility {
    /// Bytes the tables would take for `free_cells` cells.
    pub fn table_bytes(geo: &Geometry, free_cells: usize) -> usize {
        free_cells * PER_CELL * geo.window_len() * 8
    }

    /// The tables of `map` as the sensor of `sight` sees it.
    pub fn build(map: &Map, sight: &Sight) -> Result<Visibility> {
        let (rows, cols) = (map.rows(), map.cols());
        let mut slot = vec![NO_SLOT; rows * cols];
        let mut free = Vec::new();
        for r in 0..rows {
            for c in 0..cols {
                if !map.blocks(r, c) {
                    slot[r * cols + c] = free.len() as u32;
                    free.push((r, c));
                }
            }
        }
        let blocked = blocked_bits(map);
        let views = &sight.views;
        let n = views[0].window_len();
        let lines = sight.lines();
        // The line cells as offsets into this map's cells, and its cells'
        // blocked flags, for the walks along shadow edges.
        let flat: Vec<isize> = lines
            .cells
            .iter()
            .map(|&(dr, dc)| dr as isize * cols as isize + dc as isize)
            .collect();
        let blocks: Vec<bool> = (0..rows * cols)
            .map(|i| map.blocks(i / cols, i % cols))
            .collect();
        let mut subs = zeroed(free.len() * SUBS * SUBS * n)?;
        let mut robust = zeroed(free.len() * n)?;
        threads::install(|| {
            subs.par_chunks_mut(SUBS * SUBS * n)
                .zip(robust.par_chunks_mut(n))
                .zip(free.par_iter())
                .try_for_each_init(
                    || vec![0u64; 2 * n],
                    |shade, ((cell, all), &(r, c))| {
                        threads::check_interrupt()?;
                        let edges = Edges {
                            flat: &flat,
                            blocks: &blocks,
                            base: (r * cols + c) as isize,
                        };
                        lines.line_of_sight(map, &blocked, &edges, r, c, cell, shade, &views[0]);
                        all.copy_from_slice(&cell[..n]);
                        for window in cell.chunks(n).skip(1) {
                            for (a, b) in all.iter_mut().zip(window) {
                                *a &= b;
                            }
                        }
                        Ok(())
                    },
                )
        })??;
        let seers = seers_of(&views[0], &slot, cols, &free, &robust)?;
        Ok(Visibility {
            slot,
            subs,
            robust,
            seers,
            window_len: n,
        })
    }

    fn slot_of(&self, cols: usize, r: usize, c: usize) -> Option<usize> {
        let s = self.slot[r * cols + c];
        (s != NO_SLOT).then_some(s as usize)
    }

    /// What free cell (r, c) sees from sub-cell `sub`, all round; None for
    /// blocked cells.
    pub fn window(&self, cols: usize, r: usize, c: usize, sub: usize) -> Option<&[u64]> {
        debug_assert!(sub < SUBS * SUBS);
        let n = self.window_len;
        self.slot_of(cols, r, c)
            .map(|s| &self.subs[(s * SUBS * SUBS + sub) * n..][..n])
    }

    /// What free cell (r, c) sees from every one of its sub-cells.
    pub fn robust(&self, cols: usize, r: usize, c: usize) -> Option<&[u64]> {
        let n = self.window_len;
        self.slot_of(cols, r, c).map(|s| &self.robust[s * n..][..n])
    }

    /// The cells whose robust window holds free cell (r, c).
    pub fn seers(&self, cols: usize, r: usize, c: usize) -> Option<&[u64]> {
        let n = self.window_len;
        self.slot_of(cols, r, c).map(|s| &self.seers[s * n..][..n])
    }
}

/// Per free cell (`free`, in slot order): the cells whose robust window
/// holds it (line of sight between cell centres is symmetric, between
/// sub-cell viewpoints it is not). Each robust window's cells are handed
/// their seer in one pass, which costs what the windows hold, not what
/// they could.
fn seers_of(
    geo: &Geometry,
    slot: &[u32],
    cols: usize,
    free: &[(usize, usize)],
    robust: &[u64],
) -> Result<Vec<u64>> {
    let (n, words) = (geo.window_len(), geo.words);
    let rad = geo.radius as isize;
    let mut seers = zeroed(free.len() * n)?;
    for (window, &(r, c)) in robust.chunks(n).zip(free) {
        threads::check_interrupt()?;
        for (j, &word) in window.iter().enumerate() {
            let mut bits = word;
            while bits != 0 {
                let b = bits.trailing_zeros() as usize;
                bits &= bits - 1;
                let (dr, dc) = (
                    (j / words) as isize - rad,
                    (64 * (j % words) + b) as isize - rad,
                );
                // Robust windows hold cells on the map only.
                let seen = slot[(r as isize + dr) as usize * cols + (c as isize + dc) as usize];
                if seen != NO_SLOT {
                    let out = &mut seers[seen as usize * n..][..n];
                    geo.set_bit(out, -dr as i16, -dc as i16);
                }
            }
        }
    }
    Ok(seers)
}

/// One offset's sight lines from every sub-cell whose range holds it.
#[derive(Debug)]
struct Target {
    /// Bit s: sub-cell s's range holds the offset.
    subs: u16,
    /// Each sub-cell's own line, a range of `cells` (empty where its range
    /// lacks the offset).
    own: [(u32, u32); SUBS * SUBS],
}

/// A window's rows [first, first + rows), `rows * words` words at `start`
/// of a shade table; no rows: an empty window.
#[derive(Clone, Copy, Debug, Default)]
struct Shade {
    first: u16,
    rows: u16,
    start: u32,
}

/// The sight lines of all sub-cells, merged per offset. The lines to one
/// offset differ little: when no cell that any of them enters is blocked
/// the offset is seen from every sub-cell, when a cell that all of them
/// enter is blocked from none, and only in between (along the edges of
/// shadows) are they walked one by one. Both tests are taken for all
/// offsets at once: per window position, the offsets that some line, or
/// every line, enters there are a shade, and the shades of a cell's
/// blocked neighbours, ORed, are what it may not see and what it cannot.
#[derive(Debug)]
struct Lines {
    targets: Vec<Target>,
    /// Line cells, as offsets from the viewpoint's cell.
    cells: Vec<(i16, i16)>,
    /// Per window position (row * side + column): its offset's target.
    target_at: Vec<u32>,
    /// Per window position: the offsets some line enters it on the way to.
    some: Vec<Shade>,
    /// Per window position: the offsets every line enters it on the way to.
    every: Vec<Shade>,
    shade_words: Vec<u64>,
    /// Per sub-cell: the offsets in its range, as a window.
    ranges: Vec<u64>,
}

impl Lines {
    fn of(views: &[Geometry]) -> Lines {
        assert_eq!(views.len(), SUBS * SUBS, "one geometry per sub-cell");
        let geo = &views[0];
        let (side, n) = (geo.side, geo.window_len());
        let rad = geo.radius as isize;
        let pos =
            |dr: i16, dc: i16| (dr as isize + rad) as usize * side + (dc as isize + rad) as usize;
        let mut target_at = vec![u32::MAX; side * side];
        let mut ranges = vec![0u64; SUBS * SUBS * n];
        // Per target: its offset, its sub-cells and each one's line.
        type Found = ((i16, i16), u16, [Option<usize>; SUBS * SUBS]);
        let mut found: Vec<Found> = Vec::new();
        for (s, view) in views.iter().enumerate() {
            for (j, o) in view.offsets.iter().enumerate() {
                let k = pos(o.dr, o.dc);
                if target_at[k] == u32::MAX {
                    target_at[k] = found.len() as u32;
                    found.push(((o.dr, o.dc), 0, [None; SUBS * SUBS]));
                }
                let (_, subs, own) = &mut found[target_at[k] as usize];
                *subs |= 1 << s;
                own[s] = Some(j);
                geo.set_bit(&mut ranges[s * n..(s + 1) * n], o.dr, o.dc);
            }
        }
        let mut some_of: Vec<Vec<(i16, i16)>> = vec![Vec::new(); side * side];
        let mut every_of: Vec<Vec<(i16, i16)>> = vec![Vec::new(); side * side];
        let mut cells = Vec::new();
        let targets = found
            .into_iter()
            .map(|(at, subs, own)| {
                let lines: Vec<&[(i16, i16)]> = own
                    .iter()
                    .enumerate()
                    .filter_map(|(s, j)| j.map(|j| views[s].line(j)))
                    .collect();
                let mut union: Vec<(i16, i16)> = lines.concat();
                union.sort_unstable();
                union.dedup();
                for &cell in &union {
                    some_of[pos(cell.0, cell.1)].push(at);
                    if lines.iter().all(|l| l.contains(&cell)) {
                        every_of[pos(cell.0, cell.1)].push(at);
                    }
                }
                let mut t = Target {
                    subs,
                    own: [(0, 0); SUBS * SUBS],
                };
                for (s, j) in own.iter().enumerate() {
                    if let Some(j) = j {
                        let start = cells.len() as u32;
                        cells.extend_from_slice(views[s].line(*j));
                        t.own[s] = (start, cells.len() as u32);
                    }
                }
                t
            })
            .collect();
        let mut shade_words = Vec::new();
        let mut pack = |lists: Vec<Vec<(i16, i16)>>| -> Vec<Shade> {
            lists
                .into_iter()
                .map(|offsets| {
                    let rows = offsets.iter().map(|&(dr, _)| (dr as isize + rad) as usize);
                    let (Some(first), Some(last)) = (rows.clone().min(), rows.max()) else {
                        return Shade::default();
                    };
                    let start = shade_words.len();
                    shade_words.resize(start + (last + 1 - first) * geo.words, 0);
                    for &(dr, dc) in &offsets {
                        let (i, m) = geo.bit(dr, dc);
                        shade_words[start + i - first * geo.words] |= m;
                    }
                    Shade {
                        first: first as u16,
                        rows: (last + 1 - first) as u16,
                        start: start as u32,
                    }
                })
                .collect()
        };
        let some = pack(some_of);
        let every = pack(every_of);
        Lines {
            targets,
            cells,
            target_at,
            some,
            every,
            shade_words,
            ranges,
        }
    }

    /// ORs `shade` into `window`.
    #[inline]
    fn cast(&self, shade: Shade, words: usize, window: &mut [u64]) {
        let len = shade.rows as usize * words;
        let at = shade.first as usize * words;
        let from = &self.shade_words[shade.start as usize..][..len];
        for (w, s) in window[at..at + len].iter_mut().zip(from) {
            *w |= s;
        }
    }

    /// Writes into `windows` (one per sub-cell, zeroed) what free cell
    /// (r, c) sees from each of its sub-cells; `blocked` holds the map's
    /// blocked cells and `scratch` is two windows' worth of words.
    #[allow(clippy::too_many_arguments)]
    fn line_of_sight(
        &self,
        map: &Map,
        blocked: &GridBits,
        edges: &Edges,
        r: usize,
        c: usize,
        windows: &mut [u64],
        scratch: &mut [u64],
        geo: &Geometry,
    ) {
        let (n, side, words) = (geo.window_len(), geo.side, geo.words);
        let rad = geo.radius as isize;
        let (some, every) = scratch.split_at_mut(n);
        some.fill(0);
        every.fill(0);
        let (first, last) = geo.rows_on_map(r, map.rows());
        let col0 = c as isize - rad;
        // The window's columns on the map, per word of a row.
        let lo = (rad - c as isize).max(0) as usize;
        let hi = (map.cols() as isize - col0).min(side as isize) as usize;
        let on_map = |w: usize| cols_mask(lo, hi, w);
        for i in first..last {
            let row = blocked.row((r as isize - rad + i as isize) as usize);
            for w in 0..words {
                let mut bits = read64(row, col0 + 64 * w as isize) & on_map(w);
                while bits != 0 {
                    let k = i * side + 64 * w + bits.trailing_zeros() as usize;
                    bits &= bits - 1;
                    self.cast(self.some[k], words, some);
                    self.cast(self.every[k], words, every);
                }
            }
        }
        let (i0, m0) = geo.bit(0, 0);
        for (window, range) in windows.chunks_mut(n).zip(self.ranges.chunks(n)) {
            for i in first..last {
                for w in 0..words {
                    let j = i * words + w;
                    window[j] = range[j] & on_map(w) & !some[j];
                }
            }
            window[i0] |= m0;
        }
        // The lines to an offset on the map stay on it (inside the box of
        // the two cells), so their flat offsets need no bounds.
        let clear = |(a, b): (u32, u32)| {
            edges.flat[a as usize..b as usize]
                .iter()
                .all(|&o| !edges.blocks[(edges.base + o) as usize])
        };
        for i in first..last {
            for w in 0..words {
                let j = i * words + w;
                let mut edge = some[j] & !every[j] & on_map(w);
                while edge != 0 {
                    let b = edge.trailing_zeros();
                    edge &= edge - 1;
                    let t = &self.targets[self.target_at[i * side + 64 * w + b as usize] as usize];
                    for s in 0..SUBS * SUBS {
                        if t.subs >> s & 1 == 1 && clear(t.own[s]) {
                            windows[s * n + j] |= 1 << b;
                        }
                    }
                }
            }
        }
    }
}

fn blocked_bits(map: &Map) -> GridBits {
    let mut out = GridBits::new(map.rows(), map.cols());
    for r in 0..map.rows() {
        for c in 0..map.cols() {
            if map.blocks(r, c) {
                out.set(r, c);
            }
        }
    }
    out
}

/// A map's line cells as flat offsets, its blocked flags, and the flat
/// index of the viewpoint's cell.
struct Edges<'a> {
    flat: &'a [isize],
    blocks: &'a [bool],
    base: isize,
}

/// The bits of word `w` of a window row that hold columns [lo, hi).
#[inline]
fn cols_mask(lo: usize, hi: usize, w: usize) -> u64 {
    let (a, b) = (lo.max(64 * w), hi.min(64 * w + 64));
    if a >= b {
        0
    } else {
        (u64::MAX >> (64 - (b - a))) << (a - 64 * w)
    }
}

/// ORs a window centred on cell (r, c) into a grid bitmap.
pub fn or_window(geo: &Geometry, window: &[u64], r: usize, c: usize, out: &mut GridBits) {
    let rad = geo.radius as isize;
    let col0 = c as isize - rad;
    let (first, last) = geo.rows_on_map(r, out.rows());
    if geo.words == 1 && out.words_per_row() == 1 {
        // One word per row on both sides (as in InSight::Packed).
        let top = (r as isize - rad + first as isize) as usize;
        let rows = &mut out.words_mut()[top..];
        for (w, g) in window[first..last].iter().zip(rows) {
            *g |= if col0 >= 0 { w << col0 } else { w >> -col0 };
        }
        return;
    }
    for i in first..last {
        let gr = r as isize - rad + i as isize;
        let row = out.row_mut(gr as usize);
        for w in 0..geo.words {
            let v = window[i * geo.words + w];
            if v != 0 {
                or64(row, col0 + 64 * w as isize, v);
            }
        }
    }
}

/// ORs into `out` the cells of `window` (centred on (r, c)) in the field
/// of view of heading bin `bin`, as candidate scores see it; `scratch` is a
/// window's worth of words.
pub fn or_bin_view(
    geo: &Geometry,
    window: &[u64],
    bin: usize,
    r: usize,
    c: usize,
    scratch: &mut [u64],
    out: &mut GridBits,
) {
    for ((s, w), m) in scratch.iter_mut().zip(window).zip(geo.bin_mask(bin)) {
        *s = w & m;
    }
    or_window(geo, scratch, r, c, out);
}

/// True when some cell of `bits` not in `minus` lies inside `window`
/// (centred on (r, c)).
pub fn any_in_window(
    geo: &Geometry,
    window: &[u64],
    r: usize,
    c: usize,
    bits: &GridBits,
    minus: Option<&GridBits>,
) -> bool {
    let rad = geo.radius as isize;
    let col0 = c as isize - rad;
    let (first, last) = geo.rows_on_map(r, bits.rows());
    (first..last).any(|i| {
        let gr = (r as isize - rad + i as isize) as usize;
        let row = bits.row(gr);
        (0..geo.words).any(|w| {
            let at = col0 + 64 * w as isize;
            let taken = minus.map_or(0, |m| read64(m.row(gr), at));
            window[i * geo.words + w] & read64(row, at) & !taken != 0
        })
    })
}
