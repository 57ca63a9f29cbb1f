//! The cells a robot disc sweeps along a step's poses, as bitmap words:
//! what the step marks as swept and what footprint candidates score.

use crate::grid::bits::{read64, span_mask, GridBits};
use crate::grid::map::Map;
use crate::robot::kinematics::State;
use crate::sensing::{footprint_box, footprint_rows_in, gap};

/// Calls `f(word, bits)` for the bitmap words (`wpr` a row) that hold the
/// cells c0..=c1 of row `r`, a word at a time.
fn run_words(wpr: usize, r: usize, c0: usize, c1: usize, mut f: impl FnMut(usize, u64)) {
    let mut c = c0;
    while c <= c1 {
        let end = c1.min(c | 63);
        f(r * wpr + c / 64, span_mask(c % 64, end % 64));
        c = end + 1;
    }
}

/// Rows and columns a [`Near`] box may span: one bitmap word a row.
const NEAR: usize = 64;

/// The uncovered cells near a robot, and those it has looked at, a word
/// per row of the box its moves stay in (bit j: column `c0 + j`), so that
/// a move's swept gain visits only the uncovered cells its discs may
/// touch, each until one does, instead of every cell of every disc.
pub struct Near {
    r0: usize,
    r1: usize,
    c0: usize,
    c1: usize,
    uncovered: [u64; NEAR],
    looked: [u64; NEAR],
}

impl Near {
    /// The box of half-width `reach` around (x, y), or None when it is off
    /// the map or wider or taller than [`NEAR`] cells. Without `looked`,
    /// [`Near::swept`] must not be asked to leave out what was looked at.
    pub fn gather(
        map: &Map,
        uncovered: &GridBits,
        looked: Option<&GridBits>,
        (x, y): (f64, f64),
        reach: f64,
    ) -> Option<Near> {
        let (r0, r1, c0, c1) = footprint_box(map, x, y, reach)?;
        if r1 - r0 >= NEAR || c1 - c0 >= NEAR {
            return None;
        }
        let mut near = Near {
            r0,
            r1,
            c0,
            c1,
            uncovered: [0; NEAR],
            looked: [0; NEAR],
        };
        for r in r0..=r1 {
            near.uncovered[r - r0] = row_span(uncovered, r, c0, c1);
            if let Some(looked) = looked {
                near.looked[r - r0] = row_span(looked, r, c0, c1);
            }
        }
        Some(near)
    }

    /// Whether any cell of the box is uncovered.
    pub fn any(&self) -> bool {
        self.uncovered.iter().any(|&w| w != 0)
    }

    /// The uncovered cells in the cells (r0, r1, c0, c1), at least what
    /// [`Near::swept`] counts for a path whose discs stay in them; None when
    /// they leave this box.
    pub fn in_box(&self, (r0, r1, c0, c1): (usize, usize, usize, usize)) -> Option<u32> {
        if r0 < self.r0 || r1 > self.r1 || c0 < self.c0 || c1 > self.c1 {
            return None;
        }
        let cols = span_mask(c0 - self.c0, c1 - self.c0);
        let rows = &self.uncovered[r0 - self.r0..=r1 - self.r0];
        Some(rows.iter().map(|&w| (w & cols).count_ones()).sum())
    }

    /// The uncovered cells (less those looked at, with `less_looked`) that
    /// the disc of `radius` overlaps at some pose of `path`: what
    /// [`SweptWords::gather`] would gather, counted. None when a pose's
    /// disc box leaves this box (then count it on the whole grid).
    pub fn swept(&self, map: &Map, radius: f64, path: &[State], less_looked: bool) -> Option<u32> {
        let (ox, oy, res) = (map.origin()[0], map.origin()[1], map.resolution());
        let r2 = radius * radius;
        let mut hit = [0u64; NEAR];
        let mut last = None;
        for p in path {
            if last == Some((p.x, p.y)) {
                continue;
            }
            last = Some((p.x, p.y));
            let Some((r0, r1, c0, c1)) = footprint_box(map, p.x, p.y, radius) else {
                continue;
            };
            if r0 < self.r0 || r1 > self.r1 || c0 < self.c0 || c1 > self.c1 {
                return None;
            }
            let cols = span_mask(c0 - self.c0, c1 - self.c0);
            for r in r0..=r1 {
                let k = r - self.r0;
                let mut todo = self.uncovered[k] & !hit[k] & cols;
                if todo == 0 {
                    continue;
                }
                let dy = gap(oy, res, p.y, r);
                while todo != 0 {
                    let j = todo.trailing_zeros() as usize;
                    todo &= todo - 1;
                    let dx = gap(ox, res, p.x, self.c0 + j);
                    if dx * dx + dy * dy < r2 {
                        hit[k] |= 1 << j;
                    }
                }
            }
        }
        let rows = self.r1 - self.r0 + 1;
        let counted = hit[..rows].iter().zip(&self.looked);
        Some(match less_looked {
            true => counted.map(|(&h, &l)| (h & !l).count_ones()).sum(),
            false => counted.map(|(&h, _)| h.count_ones()).sum(),
        })
    }
}

/// Columns c0..=c1 (at most 64) of row `r` of `bits`, column c0 at bit 0.
fn row_span(bits: &GridBits, r: usize, c0: usize, c1: usize) -> u64 {
    read64(bits.row(r), c0 as isize) & span_mask(0, c1 - c0)
}

/// True when `words` (word index, bits) hold every cell of rows r0..=r1,
/// columns c0..=c1.
fn holds_box(
    words: &[(usize, u64)],
    wpr: usize,
    (r0, r1, c0, c1): (usize, usize, usize, usize),
) -> bool {
    let mut all = true;
    for r in r0..=r1 {
        run_words(wpr, r, c0, c1, |w, bits| {
            all &= words.iter().any(|e| e.0 == w && e.1 & bits == bits);
        });
    }
    all
}

/// The cells a disc sweeps along a few poses, gathered as bitmap words
/// (word index, bits): one step covers a few rows, so a handful of words.
pub struct SweptWords {
    words: [(usize, u64); 16],
    used: usize,
}

impl SweptWords {
    pub fn new() -> SweptWords {
        SweptWords {
            words: [(0, 0); 16],
            used: 0,
        }
    }

    /// Gathers the cells the disc of `radius` overlaps at `poses` (on a
    /// bitmap of `wpr` words a row), after emptying what was gathered;
    /// `from` is the position before the first pose. When the words fill,
    /// `spill` takes them and gathering starts again.
    pub fn gather(
        &mut self,
        map: &Map,
        radius: f64,
        wpr: usize,
        from: Option<(f64, f64)>,
        poses: &[State],
        mut spill: impl FnMut(&[(usize, u64)]),
    ) {
        self.used = 0;
        let mut last = from;
        for p in poses {
            // Turning in place sweeps nothing new.
            if last == Some((p.x, p.y)) {
                continue;
            }
            last = Some((p.x, p.y));
            let Some(cells) = footprint_box(map, p.x, p.y, radius) else {
                continue;
            };
            // A footprint lies in its bounding box: consecutive poses a few
            // centimetres apart mostly fill boxes already gathered whole.
            if holds_box(self.words(), wpr, cells) {
                continue;
            }
            footprint_rows_in(map, cells, p.x, p.y, radius, |r, c0, c1| {
                run_words(wpr, r, c0, c1, |w, bits| {
                    match self.words[..self.used].iter_mut().find(|e| e.0 == w) {
                        Some(e) => e.1 |= bits,
                        None => {
                            if self.used == self.words.len() {
                                spill(&self.words);
                                self.used = 0;
                            }
                            self.words[self.used] = (w, bits);
                            self.used += 1;
                        }
                    }
                });
            });
        }
    }

    /// What was gathered since the last spill.
    pub fn words(&self) -> &[(usize, u64)] {
        &self.words[..self.used]
    }
}
