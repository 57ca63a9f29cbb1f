//! The cells a robot disc sweeps along a step's poses, as bitmap words:
//! what the step marks as swept and what footprint candidates score.

use crate::grid::bits::GridBits;
use crate::grid::map::Map;
use crate::robot::kinematics::State;
use crate::sensing::{footprint_box, footprint_rows_in};

/// Calls `f(word, bits)` for the bitmap words (`wpr` a row) that hold the
/// cells c0..=c1 of row `r`, a word at a time.
fn run_words(wpr: usize, r: usize, c0: usize, c1: usize, mut f: impl FnMut(usize, u64)) {
    let mut c = c0;
    while c <= c1 {
        let end = c1.min(c | 63);
        f(r * wpr + c / 64, (u64::MAX >> (63 - (end - c))) << (c % 64));
        c = end + 1;
    }
}

/// True when `bits` holds a cell of the box of half-width `reach` around
/// (x, y): a disc that never leaves that box sweeps nothing of `bits`
/// when this is false.
pub fn any_in_box(map: &Map, bits: &GridBits, x: f64, y: f64, reach: f64) -> bool {
    let Some((r0, r1, c0, c1)) = footprint_box(map, x, y, reach) else {
        return false;
    };
    let (wpr, words) = (bits.words_per_row(), bits.words());
    let mut any = false;
    for r in r0..=r1 {
        run_words(wpr, r, c0, c1, |w, mask| any |= words[w] & mask != 0);
    }
    any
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
