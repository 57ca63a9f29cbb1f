//! Detection counts and the cells they are measured against.
//!
//! Coverable cells are the free cells the sensor can see from some cell
//! the robots can reach, facing some way. Reachable cells are the
//! navigable cells (see [`MapModel::navigable`]) 4-connected to a start
//! cell, plus the start cells themselves. Because every coverable cell is
//! seen from a cell a robot can drive into, 100 % coverage is achievable.

use std::sync::Arc;

use crate::bytes::{Reader, Writer};
use crate::error::{Error, Result};
use crate::grid::bits::GridBits;
use crate::sensing::{footprint_cells, or_window};
use crate::world::model::{MapModel, HEATMAP};

/// Counts above this value do not change the heatmap.
pub const HEAT_CLIP: u8 = 5;

/// Cells reachable from the given start cells.
pub fn reachable(model: &MapModel, starts: &[(usize, usize)]) -> GridBits {
    let (rows, cols) = (model.map.rows(), model.map.cols());
    let mut seen = GridBits::new(rows, cols);
    let mut stack: Vec<(usize, usize)> = Vec::new();
    for &(r, c) in starts {
        if !seen.get(r, c) {
            seen.set(r, c);
            stack.push((r, c));
        }
    }
    while let Some((r, c)) = stack.pop() {
        let neighbours = [
            (r.wrapping_sub(1), c),
            (r + 1, c),
            (r, c.wrapping_sub(1)),
            (r, c + 1),
        ];
        for (nr, nc) in neighbours {
            if nr < rows && nc < cols && !seen.get(nr, nc) && model.navigable(nr, nc) {
                seen.set(nr, nc);
                stack.push((nr, nc));
            }
        }
    }
    seen
}

/// Free cells seen from some reachable cell with some heading.
pub fn coverable(model: &MapModel, reachable: &GridBits) -> GridBits {
    let m = &model.map;
    let mut out = GridBits::new(m.rows(), m.cols());
    match &model.visibility {
        Some(vis) => reachable.for_each(|r, c| {
            if let Some(w) = vis.robust(m.cols(), r, c) {
                or_window(model.geometry(), w, r, c, &mut out);
            }
        }),
        None => reachable.for_each(|r, c| {
            let (x, y) = m.centre(r, c);
            footprint_cells(m, x, y, model.radius, |rr, cc| out.set(rr, cc));
        }),
    }
    out.and_assign(&model.free);
    out
}

/// `BYTES[b]`: byte i is 1 where bit i of `b` is set.
const BYTES: [u64; 256] = {
    let mut t = [0u64; 256];
    let mut b = 0;
    while b < 256 {
        let mut i = 0;
        while i < 8 {
            t[b] |= ((b as u64 >> i) & 1) << (8 * i);
            i += 1;
        }
        b += 1;
    }
    t
};

/// Zero bytes kept after the last cell's count, so that every group of
/// eight counts an increment touches is there in full.
const PAD: usize = 7;

/// Adds 1, saturating, to `counts[base + i]` for every bit i of `bits`,
/// eight counts at a time: a u64 of the counts gains the bit pattern's
/// bytes wherever a byte is below 255. `counts` has [`PAD`] bytes after
/// the last bit's count.
fn increment(counts: &mut [u8], base: usize, bits: u64) {
    const LOW7: u64 = 0x7f7f_7f7f_7f7f_7f7f;
    let mut rest = bits;
    while rest != 0 {
        let g = rest.trailing_zeros() as usize / 8;
        let byte = (rest >> (8 * g)) as u8;
        rest &= !(0xff << (8 * g));
        let at = base + 8 * g;
        let chunk: &mut [u8; 8] = (&mut counts[at..at + 8]).try_into().expect("eight bytes");
        let x = u64::from_le_bytes(*chunk);
        // High bit of each byte of x that is not 255.
        let room = (((!x & LOW7) + LOW7) | !x) & !LOW7;
        let add = BYTES[byte as usize] & (room >> 7);
        *chunk = (x + add).to_le_bytes();
    }
}

/// Of `hits` (uncovered cells of one word, just counted), those whose
/// count reached k; `near_k` is the word's old level min(k - 1, LEVELS)
/// (for k > 1).
fn crossing(k: u8, counts: &[u8], hits: u64, near_k: u64, base: usize) -> u64 {
    match k as usize {
        1 => hits,
        // Uncovered means count < k, so count >= k - 1 means k - 1.
        k if k <= LEVELS + 1 => hits & near_k,
        _ => {
            let mut out = 0;
            let mut rest = hits & near_k;
            while rest != 0 {
                let b = rest.trailing_zeros();
                out |= ((counts[base + b as usize] == k) as u64) << b;
                rest &= rest - 1;
            }
            out
        }
    }
}

/// Levels kept as bitmaps: `at_least` level j holds the cells seen at
/// least j + 1 times, for j < LEVELS.
const LEVELS: usize = HEAT_CLIP as usize;

/// Per-cell detection counts with the running totals the step, reward and
/// encoding need, kept up to date on every increment.
///
/// The totals are counted a bitmap word at a time: bitmaps of "seen at
/// least 1..=5 times" tell which cells a detection moves across a
/// threshold, and popcounts over those words (per heatmap block run, see
/// [`MapModel::block_runs`]) update the sums. The u8 counts themselves
/// are added to eight at a time.
#[derive(Clone, Debug)]
pub struct Coverage {
    k: u8,
    /// Per cell, then [`PAD`] zeros.
    counts: Vec<u8>,
    coverable: Arc<GridBits>,
    /// Coverable cells with count < k.
    uncovered: GridBits,
    /// Per grid word: its LEVELS bitmap words.
    at_least: Vec<[u64; LEVELS]>,
    n_coverable: u32,
    n_covered: u32,
    n_seen: u32,
    /// Per heatmap block: sum over coverable cells of min(count, 5).
    block_sum: Vec<u32>,
    /// Per heatmap block: number of coverable cells.
    block_cells: Arc<Vec<u32>>,
}

impl Coverage {
    pub fn new(model: &MapModel, coverable: Arc<GridBits>, k: u8) -> Coverage {
        let mut block_cells = vec![0u32; HEATMAP * HEATMAP];
        let cols = model.map.cols();
        coverable.for_each(|r, c| block_cells[model.block_of[r * cols + c] as usize] += 1);
        Coverage {
            k,
            counts: vec![0; model.map.cells() + PAD],
            n_coverable: coverable.count() as u32,
            uncovered: (*coverable).clone(),
            at_least: vec![[0; LEVELS]; coverable.words().len()],
            coverable,
            n_covered: 0,
            n_seen: 0,
            block_sum: vec![0; HEATMAP * HEATMAP],
            block_cells: Arc::new(block_cells),
        }
    }

    /// Only the counts and the coverable cells: the totals, bitmaps and
    /// heatmap follow from them and are rebuilt on reading, so a snapshot
    /// cannot hold totals that disagree with its counts.
    pub(crate) fn write(&self, w: &mut Writer) {
        w.u8(self.k);
        w.bytes(self.counts());
        self.coverable.write(w);
    }

    pub(crate) fn read(r: &mut Reader, model: &MapModel) -> Result<Coverage> {
        let (rows, cols) = (model.map.rows(), model.map.cols());
        let k = r.u8()?;
        let counts = r.bytes()?;
        if counts.len() != rows * cols {
            return Err(Error::Snapshot(format!(
                "the snapshot counts {} cells; the map has {}",
                counts.len(),
                rows * cols
            )));
        }
        let coverable = GridBits::read(r, rows, cols)?;
        if !coverable.within(&model.free) {
            return Err(Error::Snapshot(
                "the snapshot's coverable cells include blocked ones".into(),
            ));
        }
        Ok(Coverage::from_counts(
            model,
            Arc::new(coverable),
            k,
            &counts,
        ))
    }

    /// The coverage whose counts are `counts` (one per cell), with the
    /// totals, bitmaps and heatmap that adding them up would have left.
    fn from_counts(model: &MapModel, coverable: Arc<GridBits>, k: u8, counts: &[u8]) -> Coverage {
        let mut cov = Coverage::new(model, coverable, k);
        let cols = model.map.cols();
        let wpr = cov.coverable.words_per_row();
        for (i, &n) in counts.iter().enumerate().filter(|&(_, &n)| n > 0) {
            let (w, bit) = ((i / cols) * wpr + (i % cols) / 64, 1u64 << (i % cols % 64));
            for level in &mut cov.at_least[w][..(n as usize).min(LEVELS)] {
                *level |= bit;
            }
            if cov.coverable.words()[w] & bit == 0 {
                continue;
            }
            cov.n_seen += 1;
            cov.block_sum[model.block_of[i] as usize] += u32::from(n.min(HEAT_CLIP));
            if n >= k {
                cov.uncovered.words_mut()[w] &= !bit;
                cov.n_covered += 1;
            }
        }
        cov.counts[..counts.len()].copy_from_slice(counts);
        cov
    }

    /// Adds one detection to every cell of `seen`.
    pub fn add(&mut self, model: &MapModel, seen: &GridBits) {
        let cols = model.map.cols();
        let wpr = seen.words_per_row();
        // The level whose old word [`crossing`] needs (any, for k = 1).
        let before_k = (self.k as usize).clamp(2, LEVELS + 1) - 2;
        let coverable = self.coverable.words();
        let words = seen.words().iter().zip(coverable).zip(&mut self.at_least);
        for (w, ((&bits, &cov), levels)) in words.enumerate() {
            if bits == 0 {
                continue;
            }
            let base = match wpr {
                1 => w * cols,
                _ => (w / wpr) * cols + (w % wpr) * 64,
            };
            increment(&mut self.counts, base, bits);
            let (once, clipped, near_k) = (levels[0], levels[LEVELS - 1], levels[before_k]);
            // Top level down, so each level meets the old one below it.
            for j in (1..LEVELS).rev() {
                levels[j] |= bits & levels[j - 1];
            }
            levels[0] |= bits;
            let hits = bits & cov;
            self.n_seen += (hits & !once).count_ones();
            // Blocks gain where counts were below the clip: run by run,
            // from the lowest such cell's run.
            let mut warm = hits & !clipped;
            let runs = &model.block_runs[model.run_start[w] as usize..];
            while warm != 0 {
                let run = model.run_of[base + warm.trailing_zeros() as usize];
                let (mask, b) = runs[run as usize];
                self.block_sum[b as usize] += (warm & mask).count_ones();
                warm &= !mask;
            }
            let uncovered = &mut self.uncovered.words_mut()[w];
            let newly_covered = crossing(self.k, &self.counts, *uncovered & hits, near_k, base);
            self.n_covered += newly_covered.count_ones();
            *uncovered &= !newly_covered;
        }
    }

    /// Bytes of this coverage's own heap (the shared tables excluded).
    pub fn heap_bytes(&self) -> usize {
        self.counts.capacity()
            + self.uncovered.heap_bytes()
            + self.at_least.capacity() * std::mem::size_of::<[u64; LEVELS]>()
            + self.block_sum.capacity() * 4
    }

    pub fn k(&self) -> u8 {
        self.k
    }

    pub fn counts(&self) -> &[u8] {
        &self.counts[..self.counts.len() - PAD]
    }

    pub fn coverable(&self) -> &GridBits {
        &self.coverable
    }

    pub fn uncovered(&self) -> &GridBits {
        &self.uncovered
    }

    pub fn n_coverable(&self) -> u32 {
        self.n_coverable
    }

    pub fn n_covered(&self) -> u32 {
        self.n_covered
    }

    /// Covered fraction at level k.
    pub fn cpr(&self) -> f64 {
        self.n_covered as f64 / self.n_coverable.max(1) as f64
    }

    /// Covered fraction at level 1.
    pub fn coverage_k1(&self) -> f64 {
        self.n_seen as f64 / self.n_coverable.max(1) as f64
    }

    /// Heatmap values per block: mean of min(count, 5) / 5 over the
    /// block's coverable cells, 1.0 for a block without any. Worked out
    /// when asked for: only observations read it, and a planner's steps,
    /// which never do, would pay a division per block they see into.
    pub fn heatmap(&self) -> impl ExactSizeIterator<Item = f32> + '_ {
        self.block_sum
            .iter()
            .zip(self.block_cells.iter())
            .map(|(&sum, &cells)| {
                // Divided for an empty block too (0 / 0) and then replaced,
                // so that the loop has no branch to keep it from vectorising;
                // through i32, which vectorises (block counts lie far below
                // 2^31, where the two conversions agree).
                let mean = sum as i32 as f32 / (HEAT_CLIP as f32 * cells as i32 as f32);
                if cells == 0 {
                    1.0
                } else {
                    mean
                }
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;
    use crate::grid::map::{Map, FREE, OCCUPIED};

    #[test]
    fn closed_room_is_not_coverable() {
        // 8 x 12 cells; a sealed 2 x 2 room at cols 8..=11 (walls around).
        let (rows, cols) = (8, 12);
        let mut g = vec![FREE; rows * cols];
        for r in 0..rows {
            for c in 0..cols {
                if c == 7 || (c > 7 && (r == 2 || r == 5)) {
                    g[r * cols + c] = OCCUPIED;
                }
            }
        }
        let model = MapModel::new(
            Map::new(rows, cols, g, 0.5, [0.0; 3]).unwrap(),
            &Config::default(),
        )
        .unwrap();
        let reach = reachable(&model, &[(3, 2)]);
        assert!(reach.get(3, 2) && reach.get(4, 3) && !reach.get(3, 9));
        let cov = coverable(&model, &reach);
        assert!(cov.get(0, 0) && cov.get(7, 6));
        assert!(!cov.get(3, 9) && !cov.get(4, 10), "sealed room");
        assert!(!cov.get(3, 7), "walls are never coverable");
    }

    /// The totals recomputed from the counts alone, as the contract
    /// defines them: (covered, seen at least once, heatmap).
    fn reference(model: &MapModel, cov: &Coverage) -> (u32, u32, Vec<f32>) {
        let (counts, k) = (cov.counts(), cov.k());
        let cols = model.map.cols();
        let (mut covered, mut seen) = (0, 0);
        let mut sum = vec![0u32; HEATMAP * HEATMAP];
        let mut cells = vec![0u32; HEATMAP * HEATMAP];
        cov.coverable().for_each(|r, c| {
            let (n, b) = (counts[r * cols + c], model.block_of[r * cols + c] as usize);
            covered += (n >= k) as u32;
            seen += (n >= 1) as u32;
            sum[b] += n.min(HEAT_CLIP) as u32;
            cells[b] += 1;
        });
        let heat = sum
            .iter()
            .zip(&cells)
            .map(|(&s, &n)| {
                if n == 0 {
                    1.0
                } else {
                    s as f32 / (HEAT_CLIP as f32 * n as f32)
                }
            })
            .collect();
        (covered, seen, heat)
    }

    #[test]
    fn word_totals_match_the_counts() {
        // 70 columns: two words per row, the second one partial.
        let (rows, cols) = (9, 70);
        let model = MapModel::new(
            Map::new(rows, cols, vec![FREE; rows * cols], 0.5, [0.0; 3]).unwrap(),
            &Config::default(),
        )
        .unwrap();
        let mut rng = crate::rng::Rng::new(7);
        let mut coverable = GridBits::new(rows, cols);
        for i in 0..rows * cols {
            if rng.below(4) != 0 {
                coverable.set(i / cols, i % cols);
            }
        }
        let coverable = Arc::new(coverable);
        // k below, at and above the levels kept as bitmaps.
        for k in [1, 2, 6, 7, 9] {
            let mut cov = Coverage::new(&model, coverable.clone(), k);
            for _ in 0..40 {
                let mut seen = GridBits::new(rows, cols);
                for i in 0..rows * cols {
                    if rng.below(3) == 0 {
                        seen.set(i / cols, i % cols);
                    }
                }
                cov.add(&model, &seen);
                let (covered, once, heat) = reference(&model, &cov);
                assert_eq!((cov.n_covered(), cov.n_seen), (covered, once), "k = {k}");
                assert_eq!(cov.heatmap().collect::<Vec<_>>(), heat, "k = {k}");
                let mut uncovered = (*coverable).clone();
                cov.coverable().for_each(|r, c| {
                    if cov.counts()[r * cols + c] >= k {
                        uncovered.clear(r, c);
                    }
                });
                assert_eq!(cov.uncovered(), &uncovered, "k = {k}");
                // What a snapshot's reader rebuilds from the counts.
                let again = Coverage::from_counts(&model, coverable.clone(), k, cov.counts());
                assert_eq!(again.counts, cov.counts, "k = {k}");
                assert_eq!(again.uncovered, cov.uncovered, "k = {k}");
                assert_eq!(again.at_least, cov.at_least, "k = {k}");
                assert_eq!((again.n_covered, again.n_seen), (cov.n_covered, cov.n_seen));
                assert_eq!(again.block_sum, cov.block_sum, "k = {k}");
                let bits = |c: &Coverage| c.heatmap().map(f32::to_bits).collect::<Vec<_>>();
                assert_eq!(bits(&again), bits(&cov), "k = {k}");
            }
        }
    }

    #[test]
    fn increments_saturate_and_stay_in_their_cells() {
        let mut counts = vec![0u8; 21 + PAD];
        counts[3] = 254;
        counts[4] = 255;
        let bits = [0, 1, 3, 4, 16, 20].iter().fold(0u64, |b, i| b | 1 << i);
        increment(&mut counts, 0, bits);
        increment(&mut counts, 0, bits);
        let mut want = vec![0u8; 21 + PAD];
        for i in [0, 1, 16, 20] {
            want[i] = 2;
        }
        want[3] = 255;
        want[4] = 255;
        assert_eq!(counts, want);
    }

    #[test]
    fn counts_cross_k_once() {
        let model = MapModel::new(
            Map::new(2, 2, vec![FREE; 4], 0.5, [0.0; 3]).unwrap(),
            &Config::default(),
        )
        .unwrap();
        let mut cov_bits = GridBits::new(2, 2);
        cov_bits.set(0, 0);
        cov_bits.set(1, 1);
        let mut cov = Coverage::new(&model, Arc::new(cov_bits), 2);
        let mut seen = GridBits::new(2, 2);
        seen.set(0, 0);
        seen.set(0, 1);
        cov.add(&model, &seen);
        assert_eq!((cov.cpr(), cov.coverage_k1()), (0.0, 0.5));
        cov.add(&model, &seen);
        cov.add(&model, &seen);
        assert_eq!((cov.cpr(), cov.coverage_k1()), (0.5, 0.5));
        assert_eq!(cov.counts(), &[3, 3, 0, 0]);
        assert!(!cov.uncovered().get(0, 0) && cov.uncovered().get(1, 1));
    }
}
