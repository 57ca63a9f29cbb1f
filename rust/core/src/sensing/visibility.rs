//! Per free cell, 360-degree line-of-sight sets as bit windows centred on
//! the cell: one from each sub-cell viewpoint, the cells seen from all of
//! them, and the cells that see this one from all of theirs. A view is a
//! window minus the blind wedge behind the heading.

use rayon::prelude::*;

use super::geometry::{Geometry, SUBS};
use crate::error::{Error, Result};
use crate::grid::bits::{or64, read64, GridBits};
use crate::grid::map::Map;
use crate::threads;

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

    /// `views` holds one geometry per sub-cell, in sub-cell order.
    pub fn build(map: &Map, views: &[Geometry]) -> Result<Visibility> {
        assert_eq!(views.len(), SUBS * SUBS, "one geometry per sub-cell");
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
        let n = views[0].window_len();
        let lines = Lines::of(views, cols)?;
        let blocked: Vec<bool> = (0..rows * cols)
            .map(|i| map.blocks(i / cols, i % cols))
            .collect();
        let mut subs = zeroed(free.len() * SUBS * SUBS * n)?;
        let mut robust = zeroed(free.len() * n)?;
        threads::install(|| {
            subs.par_chunks_mut(SUBS * SUBS * n)
                .zip(robust.par_chunks_mut(n))
                .zip(free.par_iter())
                .try_for_each(|((cell, all), &(r, c))| {
                    threads::check_interrupt()?;
                    lines.line_of_sight(map, &blocked, r, c, cell, &views[0]);
                    all.copy_from_slice(&cell[..n]);
                    for window in cell.chunks(n).skip(1) {
                        for (a, b) in all.iter_mut().zip(window) {
                            *a &= b;
                        }
                    }
                    Ok(())
                })
        })??;
        let robust_of = |r: usize, c: usize| {
            let s = slot[r * cols + c];
            (s != NO_SLOT).then(|| &robust[s as usize * n..][..n])
        };
        let mut seers = zeroed(free.len() * n)?;
        threads::install(|| {
            seers
                .par_chunks_mut(n)
                .zip(free.par_iter())
                .try_for_each(|(out, &(r, c))| {
                    threads::check_interrupt()?;
                    gather_seers(&views[0], rows, cols, r, c, robust_of, out);
                    Ok(())
                })
        })??;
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

/// Writes into `out` the cells (r + dr, c + dc) whose robust window
/// (`robust_of`) holds (r, c): line of sight between cell centres is
/// symmetric, between sub-cell viewpoints it is not.
fn gather_seers<'a>(
    geo: &Geometry,
    rows: usize,
    cols: usize,
    r: usize,
    c: usize,
    robust_of: impl Fn(usize, usize) -> Option<&'a [u64]>,
    out: &mut [u64],
) {
    let rad = geo.radius as i16;
    for dr in -rad..=rad {
        for dc in -rad..=rad {
            let (sr, sc) = (r as isize + dr as isize, c as isize + dc as isize);
            if sr < 0 || sc < 0 || sr >= rows as isize || sc >= cols as isize {
                continue;
            }
            if let Some(w) = robust_of(sr as usize, sc as usize) {
                let (i, m) = geo.bit(-dr, -dc);
                if w[i] & m != 0 {
                    geo.set_bit(out, dr, dc);
                }
            }
        }
    }
}

/// One offset's sight lines from every sub-cell whose range holds it.
struct Target {
    dr: i16,
    dc: i16,
    /// Bit s: sub-cell s's range holds the offset.
    subs: u16,
    /// `cells` ranges: what some line enters, what every line enters, and
    /// each sub-cell's own line (empty where its range lacks the offset).
    union: (u32, u32),
    common: (u32, u32),
    own: [(u32, u32); SUBS * SUBS],
}

/// The sight lines of all sub-cells, merged per offset, as flat offsets on
/// a map of known width. The lines to one offset differ little: when no
/// cell that any of them enters is blocked the offset is seen from every
/// sub-cell, when a cell that all of them enter is blocked from none, and
/// only in between are they walked one by one. That keeps building nine
/// views per cell within a few times the cost of one.
struct Lines {
    targets: Vec<Target>,
    cells: Vec<isize>,
}

impl Lines {
    fn of(views: &[Geometry], cols: usize) -> Result<Lines> {
        let geo = &views[0];
        let side = geo.side;
        let flat = |&(r, c): &(i16, i16)| r as isize * cols as isize + c as isize;
        let mut at = vec![u32::MAX; side * side];
        let mut targets: Vec<(Target, [Option<usize>; SUBS * SUBS])> = Vec::new();
        for (s, view) in views.iter().enumerate() {
            for (j, o) in view.offsets.iter().enumerate() {
                let k = (o.dr as isize + geo.radius as isize) as usize * side
                    + (o.dc as isize + geo.radius as isize) as usize;
                if at[k] == u32::MAX {
                    at[k] = targets.len() as u32;
                    let t = Target {
                        dr: o.dr,
                        dc: o.dc,
                        subs: 0,
                        union: (0, 0),
                        common: (0, 0),
                        own: [(0, 0); SUBS * SUBS],
                    };
                    targets.push((t, [None; SUBS * SUBS]));
                }
                let (t, own) = &mut targets[at[k] as usize];
                t.subs |= 1 << s;
                own[s] = Some(j);
            }
        }
        let mut cells = Vec::new();
        let push = |cells: &mut Vec<isize>, line: &[isize]| {
            let start = cells.len() as u32;
            cells.extend_from_slice(line);
            (start, cells.len() as u32)
        };
        let targets = targets
            .into_iter()
            .map(|(mut t, own)| {
                threads::check_interrupt()?;
                let lines: Vec<Vec<isize>> = own
                    .iter()
                    .enumerate()
                    .filter_map(|(s, j)| j.map(|j| views[s].line(j).iter().map(flat).collect()))
                    .collect();
                let mut union: Vec<isize> = lines.concat();
                union.sort_unstable();
                union.dedup();
                let common: Vec<isize> = union
                    .iter()
                    .copied()
                    .filter(|cell| lines.iter().all(|l| l.contains(cell)))
                    .collect();
                t.union = push(&mut cells, &union);
                t.common = push(&mut cells, &common);
                let mut lines = lines.into_iter();
                for (s, j) in own.iter().enumerate() {
                    if j.is_some() {
                        t.own[s] = push(&mut cells, &lines.next().unwrap_or_default());
                    }
                }
                Ok(t)
            })
            .collect::<Result<_>>()?;
        Ok(Lines { targets, cells })
    }

    /// Writes into `windows` (one per sub-cell) what free cell (r, c) sees
    /// from each of its sub-cells; `blocked` is the map's, row-major.
    fn line_of_sight(
        &self,
        map: &Map,
        blocked: &[bool],
        r: usize,
        c: usize,
        windows: &mut [u64],
        geo: &Geometry,
    ) {
        let n = geo.window_len();
        let (rows, cols) = (map.rows() as i32, map.cols() as i32);
        let base = (r * map.cols() + c) as isize;
        let any_blocked = |(a, b): (u32, u32)| {
            self.cells[a as usize..b as usize]
                .iter()
                .any(|&o| blocked[(base + o) as usize])
        };
        let (i, m) = geo.bit(0, 0);
        for s in 0..SUBS * SUBS {
            windows[s * n + i] |= m;
        }
        let (r, c) = (r as i32, c as i32);
        for t in &self.targets {
            let (tr, tc) = (r + t.dr as i32, c + t.dc as i32);
            if tr < 0 || tc < 0 || tr >= rows || tc >= cols {
                continue;
            }
            let seen_by = if !any_blocked(t.union) {
                t.subs
            } else if any_blocked(t.common) {
                0
            } else {
                (0..SUBS * SUBS)
                    .filter(|&s| t.subs >> s & 1 == 1 && !any_blocked(t.own[s]))
                    .fold(0u16, |m, s| m | 1 << s)
            };
            let (i, m) = geo.bit(t.dr, t.dc);
            for s in 0..SUBS * SUBS {
                if seen_by >> s & 1 == 1 {
                    windows[s * n + i] |= m;
                }
            }
        }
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
