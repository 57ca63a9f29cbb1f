//! Detection counts and the cells they are measured against.
//!
//! Coverable cells are the free cells the sensor can see from some cell
//! the robots can reach, facing some way. Reachable cells are the
//! navigable cells (see [`MapModel::navigable`]) 4-connected to a start
//! cell, plus the start cells themselves. Because every coverable cell is
//! seen from a cell a robot can drive into, 100 % coverage is achievable.

use std::sync::Arc;

use crate::bits::GridBits;
use crate::model::{MapModel, HEATMAP};
use crate::sensor::{footprint_cells, or_window};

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
            if let Some(w) = vis.window(m.cols(), r, c) {
                or_window(&model.geometry, w, r, c, &mut out);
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

/// Per-cell detection counts with the running totals the step, reward and
/// encoding need, kept up to date on every increment.
#[derive(Clone, Debug)]
pub struct Coverage {
    k: u8,
    counts: Vec<u8>,
    coverable: Arc<GridBits>,
    /// Coverable cells with count < k.
    uncovered: GridBits,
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
            counts: vec![0; model.map.cells()],
            n_coverable: coverable.count() as u32,
            uncovered: (*coverable).clone(),
            coverable,
            n_covered: 0,
            n_seen: 0,
            block_sum: vec![0; HEATMAP * HEATMAP],
            block_cells: Arc::new(block_cells),
        }
    }

    /// Adds one detection to every cell of `seen`.
    pub fn add(&mut self, model: &MapModel, seen: &GridBits) {
        let cols = model.map.cols();
        let wpr = seen.words_per_row();
        let coverable = self.coverable.words();
        for (w, (&bits, &cov)) in seen.words().iter().zip(coverable).enumerate() {
            if bits == 0 {
                continue;
            }
            let base = (w / wpr) * cols + (w % wpr) * 64;
            // Cells outside the coverable set only count.
            let mut rest = bits & !cov;
            while rest != 0 {
                let i = base + rest.trailing_zeros() as usize;
                self.counts[i] = self.counts[i].saturating_add(1);
                rest &= rest - 1;
            }
            let mut hits = bits & cov;
            let mut newly_covered = 0u64;
            // Branch-free: which of these thresholds a count crosses is data,
            // not control flow the predictor could learn.
            while hits != 0 {
                let b = hits.trailing_zeros();
                let i = base + b as usize;
                let old = self.counts[i];
                self.counts[i] = old + (old < u8::MAX) as u8;
                self.block_sum[model.block_of[i] as usize] += (old < HEAT_CLIP) as u32;
                self.n_seen += (old == 0) as u32;
                newly_covered |= ((old == self.k - 1) as u64) << b;
                hits &= hits - 1;
            }
            self.n_covered += newly_covered.count_ones();
            self.uncovered.words_mut()[w] &= !newly_covered;
        }
    }

    pub fn k(&self) -> u8 {
        self.k
    }

    pub fn counts(&self) -> &[u8] {
        &self.counts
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

    /// Heatmap value of block `b`: mean of min(count, 5) / 5 over its
    /// coverable cells, 1.0 for a block without any.
    pub fn heat(&self, b: usize) -> f32 {
        match self.block_cells[b] {
            0 => 1.0,
            n => self.block_sum[b] as f32 / (HEAT_CLIP as f32 * n as f32),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;
    use crate::map::{Map, FREE, OCCUPIED};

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
