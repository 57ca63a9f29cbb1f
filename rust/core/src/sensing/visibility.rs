//! Per free cell, 360-degree line-of-sight sets as bit windows centred on
//! the cell: one from each sub-cell viewpoint, the cells seen from all of
//! them, and the cells that see this one from all of theirs. A view is a
//! window minus the blind wedge behind the heading.

use std::ops::Deref;
use std::sync::{Arc, OnceLock};

use rayon::prelude::*;

use super::geometry::{Geometry, SUBS};
use crate::error::{Error, Result};
use crate::grid::bits::{or64, read64, span_mask, GridBits};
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

/// Windows per free cell: one per sub-cell, the robust one, the seers and
/// the two shadows.
const PER_CELL: usize = SUBS * SUBS + 4;

/// Per free cell: the line-of-sight windows, each kind in its own table in
/// slot order, so the robust windows that every ranking reads sit together.
/// A cell's sub-cell views, which sensing reads, are made the first time
/// they are asked for: robots stand in a fraction of the cells, and the
/// views cost about as much again as the rest of the tables.
#[derive(Clone, Debug)]
pub struct Visibility {
    slot: Vec<u32>,
    /// Per cell, once one of its views is asked for: its shadows (see
    /// [`Lines::cell_shadows`]).
    shadows: Vec<OnceLock<Box<[u64]>>>,
    /// The `SUBS`^2 sub-cell windows of each cell, each once asked for.
    subs: Vec<OnceLock<Box<[u64]>>>,
    /// The cells seen from every sub-cell of the cell: what a robot in the
    /// cell sees wherever in it it stands.
    robust: Vec<u64>,
    /// The cells whose robust window holds the cell: where a robot can
    /// stand to see it. Gathered once asked for.
    seers: Vec<OnceLock<Box<[u64]>>>,
    window_len: usize,
    sight: Arc<Sight>,
    /// The map's blocked cells, which the views are made from.
    blocked: GridBits,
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

    /// The tables of a map whose blocked cells are `blocked`, as the
    /// sensor of `sight` sees it.
    pub fn build(blocked: &GridBits, sight: Arc<Sight>) -> Result<Visibility> {
        let (rows, cols) = (blocked.rows(), blocked.cols());
        let mut slot = vec![NO_SLOT; rows * cols];
        let mut free = Vec::new();
        for r in 0..rows {
            for c in 0..cols {
                if !blocked.get(r, c) {
                    slot[r * cols + c] = free.len() as u32;
                    free.push((r, c));
                }
            }
        }
        let geo = &sight.views[0];
        let n = geo.window_len();
        let lines = sight.lines();
        let mut robust = zeroed(free.len() * n)?;
        threads::install(|| {
            robust
                .par_chunks_mut(n)
                .zip(free.par_iter())
                .try_for_each_init(
                    || vec![0u64; n],
                    |some, (out, &(r, c))| {
                        threads::check_interrupt()?;
                        lines.robust(blocked, r, c, out, some, geo);
                        Ok(())
                    },
                )
        })??;
        Ok(Visibility {
            slot,
            shadows: (0..free.len()).map(|_| OnceLock::new()).collect(),
            subs: (0..free.len() * SUBS * SUBS)
                .map(|_| OnceLock::new())
                .collect(),
            robust,
            seers: (0..free.len()).map(|_| OnceLock::new()).collect(),
            window_len: n,
            sight,
            blocked: blocked.clone(),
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
        let s = self.slot_of(cols, r, c)?;
        let window = self.subs[s * SUBS * SUBS + sub].get_or_init(|| {
            let (lines, geo) = (self.sight.lines(), &self.sight.views[0]);
            let shadows =
                self.shadows[s].get_or_init(|| lines.cell_shadows(&self.blocked, r, c, geo));
            lines.sub_window(&self.blocked, r, c, sub, shadows, geo)
        });
        debug_assert_eq!(window.len(), n);
        Some(window)
    }

    /// What free cell (r, c) sees from every one of its sub-cells.
    pub fn robust(&self, cols: usize, r: usize, c: usize) -> Option<&[u64]> {
        let n = self.window_len;
        self.slot_of(cols, r, c).map(|s| &self.robust[s * n..][..n])
    }

    /// The cells whose robust window holds free cell (r, c) (line of sight
    /// between cell centres is symmetric, between sub-cell viewpoints it is
    /// not), gathered the first time they are asked for: only the guidance
    /// asks, for a few cells of each part of the map left to cover.
    pub fn seers(&self, cols: usize, r: usize, c: usize) -> Option<&[u64]> {
        let s = self.slot_of(cols, r, c)?;
        Some(self.seers[s].get_or_init(|| self.gather_seers(r, c)))
    }

    fn gather_seers(&self, r: usize, c: usize) -> Box<[u64]> {
        let geo = &self.sight.views[0];
        let (rows, cols) = (self.blocked.rows() as isize, self.blocked.cols() as isize);
        let rad = geo.radius as i16;
        let mut out = vec![0u64; self.window_len];
        for dr in -rad..=rad {
            for dc in -rad..=rad {
                let (sr, sc) = (r as isize + dr as isize, c as isize + dc as isize);
                if sr < 0 || sc < 0 || sr >= rows || sc >= cols {
                    continue;
                }
                if let Some(w) = self.robust(cols as usize, sr as usize, sc as usize) {
                    let (i, m) = geo.bit(-dr, -dc);
                    if w[i] & m != 0 {
                        geo.set_bit(&mut out, dr, dc);
                    }
                }
            }
        }
        out.into_boxed_slice()
    }
}

/// One offset's sight lines from every sub-cell whose range holds it.
#[derive(Debug)]
struct Target {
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
    /// The offsets in every sub-cell's range, as a window.
    in_every_range: Vec<u64>,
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
        // Per target: its offset, and each sub-cell's line to it.
        type Found = ((i16, i16), [Option<usize>; SUBS * SUBS]);
        let mut found: Vec<Found> = Vec::new();
        for (s, view) in views.iter().enumerate() {
            for (j, o) in view.offsets.iter().enumerate() {
                let k = pos(o.dr, o.dc);
                if target_at[k] == u32::MAX {
                    target_at[k] = found.len() as u32;
                    found.push(((o.dr, o.dc), [None; SUBS * SUBS]));
                }
                found[target_at[k] as usize].1[s] = Some(j);
                geo.set_bit(&mut ranges[s * n..(s + 1) * n], o.dr, o.dc);
            }
        }
        let mut some_of: Vec<Vec<(i16, i16)>> = vec![Vec::new(); side * side];
        let mut every_of: Vec<Vec<(i16, i16)>> = vec![Vec::new(); side * side];
        let mut cells = Vec::new();
        let mut entered = vec![0u8; side * side];
        let targets = found
            .into_iter()
            .map(|(at, own)| {
                // A line enters a cell once: a cell every line enters is
                // one entered as many times as there are lines.
                let lines = own.iter().filter(|j| j.is_some()).count();
                let mut union = Vec::new();
                for (s, j) in own.iter().enumerate() {
                    for &(dr, dc) in j.map_or(&[][..], |j| views[s].line(j)) {
                        let k = pos(dr, dc);
                        if entered[k] == 0 {
                            union.push((dr, dc));
                        }
                        entered[k] += 1;
                    }
                }
                for &(dr, dc) in &union {
                    let k = pos(dr, dc);
                    some_of[k].push(at);
                    if entered[k] as usize == lines {
                        every_of[k].push(at);
                    }
                    entered[k] = 0;
                }
                let mut t = Target {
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
        let mut in_every_range = ranges[..n].to_vec();
        for range in ranges.chunks(n).skip(1) {
            for (a, b) in in_every_range.iter_mut().zip(range) {
                *a &= b;
            }
        }
        Lines {
            targets,
            cells,
            target_at,
            some,
            every,
            shade_words,
            ranges,
            in_every_range,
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

    /// ORs into `some` the offsets that some sub-cell's line from free
    /// cell (r, c) reaches through a blocked cell, and into `every` (if
    /// given) those that every one's does.
    fn shadows(
        &self,
        blocked: &GridBits,
        r: usize,
        c: usize,
        some: &mut [u64],
        mut every: Option<&mut [u64]>,
        geo: &Geometry,
    ) {
        let (side, words) = (geo.side, geo.words);
        let on = OnMap::of(geo, blocked, r, c);
        for i in on.first..on.last {
            let row = blocked.row(r + i - geo.radius);
            for w in 0..words {
                let mut bits = read64(row, on.col0 + 64 * w as isize) & on.mask(w);
                while bits != 0 {
                    let k = i * side + 64 * w + bits.trailing_zeros() as usize;
                    bits &= bits - 1;
                    self.cast(self.some[k], words, some);
                    if let Some(every) = every.as_deref_mut() {
                        self.cast(self.every[k], words, every);
                    }
                }
            }
        }
    }

    /// Writes into `out` what free cell (r, c) sees from every one of its
    /// sub-cells: the offsets in every range, on the map, that no line
    /// reaches through a blocked cell (one that some line does, that
    /// line's sub-cell does not see). `some` is a window's worth of words.
    fn robust(
        &self,
        blocked: &GridBits,
        r: usize,
        c: usize,
        out: &mut [u64],
        some: &mut [u64],
        geo: &Geometry,
    ) {
        some.fill(0);
        self.shadows(blocked, r, c, some, None, geo);
        let on = OnMap::of(geo, blocked, r, c);
        for i in on.first..on.last {
            for w in 0..geo.words {
                let j = i * geo.words + w;
                out[j] = self.in_every_range[j] & on.mask(w) & !some[j];
            }
        }
        geo.set_bit(out, 0, 0);
    }

    /// The offsets that some sub-cell's line from free cell (r, c) reaches
    /// through a blocked cell, then those that every one's does: two
    /// windows.
    fn cell_shadows(&self, blocked: &GridBits, r: usize, c: usize, geo: &Geometry) -> Box<[u64]> {
        let n = geo.window_len();
        let mut both = vec![0u64; 2 * n];
        let (some, every) = both.split_at_mut(n);
        self.shadows(blocked, r, c, some, Some(every), geo);
        both.into_boxed_slice()
    }

    /// What free cell (r, c) sees from sub-cell `sub`, given its
    /// [`Lines::cell_shadows`]: the offsets in the sub-cell's range, on the
    /// map, that no line reaches through a blocked cell, and of those that
    /// some lines do and not every line, the ones whose line from this
    /// sub-cell is clear.
    fn sub_window(
        &self,
        blocked: &GridBits,
        r: usize,
        c: usize,
        sub: usize,
        shadows: &[u64],
        geo: &Geometry,
    ) -> Box<[u64]> {
        let (n, side, words) = (geo.window_len(), geo.side, geo.words);
        let (some, every) = shadows.split_at(n);
        let range = &self.ranges[sub * n..][..n];
        let mut window = vec![0u64; n];
        let on = OnMap::of(geo, blocked, r, c);
        // The lines to an offset on the map stay on it (inside the box of
        // the two cells), so their cells need no bounds.
        let clear = |(a, b): (u32, u32)| {
            self.cells[a as usize..b as usize].iter().all(|&(dr, dc)| {
                let (lr, lc) = (r as isize + dr as isize, c as isize + dc as isize);
                !blocked.get(lr as usize, lc as usize)
            })
        };
        for i in on.first..on.last {
            for w in 0..words {
                let j = i * words + w;
                let in_view = range[j] & on.mask(w);
                window[j] = in_view & !some[j];
                let mut edge = in_view & some[j] & !every[j];
                while edge != 0 {
                    let b = edge.trailing_zeros();
                    edge &= edge - 1;
                    let t = &self.targets[self.target_at[i * side + 64 * w + b as usize] as usize];
                    if clear(t.own[sub]) {
                        window[j] |= 1 << b;
                    }
                }
            }
        }
        geo.set_bit(&mut window, 0, 0);
        window.into_boxed_slice()
    }
}

/// The part of a window centred on cell (r, c) that lies on the map:
/// rows [first, last), and columns [lo, hi) (window column 0 is map
/// column `col0`).
struct OnMap {
    first: usize,
    last: usize,
    lo: usize,
    hi: usize,
    col0: isize,
}

impl OnMap {
    fn of(geo: &Geometry, blocked: &GridBits, r: usize, c: usize) -> OnMap {
        let (first, last) = geo.rows_on_map(r, blocked.rows());
        let rad = geo.radius as isize;
        let col0 = c as isize - rad;
        OnMap {
            first,
            last,
            lo: (-col0).max(0) as usize,
            hi: (blocked.cols() as isize - col0).min(geo.side as isize) as usize,
            col0,
        }
    }

    /// The bits of word `w` of a window row that lie on the map.
    #[inline]
    fn mask(&self, w: usize) -> u64 {
        cols_mask(self.lo, self.hi, w)
    }
}

/// The bits of word `w` of a window row that hold columns [lo, hi).
#[inline]
fn cols_mask(lo: usize, hi: usize, w: usize) -> u64 {
    let (a, b) = (lo.max(64 * w), hi.min(64 * w + 64));
    if a >= b {
        0
    } else {
        span_mask(a - 64 * w, b - 1 - 64 * w)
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
