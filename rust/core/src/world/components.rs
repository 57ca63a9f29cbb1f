//! Connected components of a bitmap (the uncovered coverable cells):
//! what the observation's last 15 numbers describe and what guidance
//! shares out.

use std::cell::RefCell;
use std::f64::consts::PI;
use std::ops::Range;

use crate::grid::bits::GridBits;
use crate::grid::map::Map;

/// Components at or below this area (m^2) are ignored.
pub const MIN_COMPONENT_AREA: f64 = 2.0;

/// One uncovered component.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Component {
    pub cells: u32,
    /// Centroid, world metres.
    pub cx: f64,
    pub cy: f64,
    /// Major-axis angle in [0, pi).
    pub angle: f64,
    /// Bounding box in cells: (row0, col0, row1, col1), inclusive.
    pub bbox: (usize, usize, usize, usize),
}

/// The 4-connected components of `bits` larger than the area threshold, largest first
/// (ties: the one whose first cell comes first in row-major order).
///
/// Labelled by runs: each row's uncovered cells split into runs of
/// consecutive columns, runs that share a column with a run of the row
/// below are joined (union-find), and each run adds its cells' sums in
/// closed form, so the work follows the number of runs, not of cells.
pub fn components_of(map: &Map, bits: &GridBits) -> Vec<Component> {
    SCRATCH.with_borrow_mut(|(runs, sums)| label(map, bits, runs, sums))
}

thread_local! {
    /// Runs and sums of [`label`], kept to save their allocation and
    /// growth: components are labelled on most steps.
    static SCRATCH: RefCell<(Vec<Run>, Vec<Sums>)> = const { RefCell::new((Vec::new(), Vec::new())) };
}

fn label(map: &Map, bits: &GridBits, runs: &mut Vec<Run>, sums: &mut Vec<Sums>) -> Vec<Component> {
    runs.clear();
    sums.clear();
    // The runs of the row before.
    let mut below = 0..0;
    for (r, row) in bits.words().chunks_exact(bits.words_per_row()).enumerate() {
        if row.iter().all(|&w| w == 0) {
            below = 0..0;
            continue;
        }
        let start = runs.len();
        row_runs(row, r as u32, runs);
        join(runs, below, start);
        below = start..runs.len();
    }
    // Union-find over runs, which are in row-major order: a root is its
    // component's first run and every parent comes before its child, so
    // one pass in run order finds each run's component, the runs before
    // it already holding their components' indices in `parent`.
    let res = map.resolution();
    for i in 0..runs.len() {
        let p = runs[i].parent as usize;
        let id = if p == i {
            sums.push(Sums::new(&runs[i]));
            sums.len() - 1
        } else {
            runs[p].parent as usize
        };
        runs[i].parent = id as u32;
        sums[id].add(&runs[i], res);
    }
    let min_cells = MIN_COMPONENT_AREA / (res * res);
    let mut found: Vec<Component> = sums
        .iter()
        .filter(|s| s.cells as f64 > min_cells)
        .map(|s| s.component(map))
        .collect();
    // Components are in row-major order of first cells; a stable sort
    // keeps that order among equal sizes.
    found.sort_by_key(|c| std::cmp::Reverse(c.cells));
    found
}

/// Consecutive set bits of one row: columns `a..=b` of row `row`, with
/// the run's union-find parent.
#[derive(Clone, Copy, Debug)]
struct Run {
    row: u32,
    a: u32,
    b: u32,
    parent: u32,
}

/// Appends the runs of one bitmap row, left to right, each its own root.
fn row_runs(row: &[u64], r: u32, runs: &mut Vec<Run>) {
    let mut push = |a: u32, b: u32| {
        let parent = runs.len() as u32;
        runs.push(Run {
            row: r,
            a,
            b,
            parent,
        });
    };
    // Start of a run that reached the end of the previous word.
    let mut open: Option<u32> = None;
    for (w, &word) in row.iter().enumerate() {
        let at = 64 * w as u32;
        if word & 1 == 0 {
            if let Some(a) = open.take() {
                push(a, at - 1);
            }
        }
        let mut x = word;
        while x != 0 {
            // Adding the lowest set bit carries through the lowest run.
            let t = x.wrapping_add(x & x.wrapping_neg());
            let run = x & !t;
            x &= t;
            let a = open.take().unwrap_or(at + run.trailing_zeros());
            if run >> 63 == 1 {
                open = Some(a);
            } else {
                push(a, at + 63 - run.leading_zeros());
            }
        }
    }
    // Bits past the last column are zero, so a run still open ends there.
    if let Some(a) = open {
        push(a, 64 * row.len() as u32 - 1);
    }
}

/// Joins each run from `start` on (one row) with the runs of `below`
/// (the row before) that share a column with it.
fn join(runs: &mut [Run], below: Range<usize>, start: usize) {
    let mut j = below.start;
    for i in start..runs.len() {
        let Run { a, b, .. } = runs[i];
        while j < below.end && runs[j].b < a {
            j += 1;
        }
        // The last run joined may reach under the next run too, so `j`
        // stays on it.
        let mut k = j;
        while k < below.end && runs[k].a <= b {
            let (ri, rk) = (root(runs, i as u32), root(runs, k as u32));
            // The earlier run stays the root, so a root is its
            // component's first run.
            runs[ri.max(rk) as usize].parent = ri.min(rk);
            k += 1;
        }
    }
}

fn root(runs: &mut [Run], mut i: u32) -> u32 {
    while runs[i as usize].parent != i {
        runs[i as usize].parent = runs[runs[i as usize].parent as usize].parent;
        i = runs[i as usize].parent;
    }
    i
}

/// Cell count, moment sums (world metres from the map origin) and
/// bounding box (row0, col0, row1, col1) of one component, added to run
/// by run in row-major order.
struct Sums {
    cells: u32,
    sx: f64,
    sy: f64,
    sxx: f64,
    syy: f64,
    sxy: f64,
    bbox: [u32; 4],
}

impl Sums {
    fn new(first: &Run) -> Sums {
        Sums {
            cells: 0,
            sx: 0.0,
            sy: 0.0,
            sxx: 0.0,
            syy: 0.0,
            sxy: 0.0,
            bbox: [first.row, first.a, first.row, first.b],
        }
    }

    /// Adds a run's cells, its column sums in closed form.
    fn add(&mut self, run: &Run, res: f64) {
        let (af, bf) = (run.a as f64, run.b as f64);
        let len = bf - af + 1.0;
        let sum_c = len * (af + bf) / 2.0;
        let sum_c2 =
            (bf * (bf + 1.0) * (2.0 * bf + 1.0) - (af - 1.0) * af * (2.0 * af - 1.0)) / 6.0;
        let sx = res * (sum_c + 0.5 * len);
        let sxx = res * res * (sum_c2 + sum_c + 0.25 * len);
        let y = (run.row as f64 + 0.5) * res;
        self.cells += run.b - run.a + 1;
        self.sx += sx;
        self.sy += len * y;
        self.sxx += sxx;
        self.syy += len * y * y;
        self.sxy += y * sx;
        // Rows only grow: the first run has the first row, this one the last.
        self.bbox[1] = self.bbox[1].min(run.a);
        self.bbox[2] = run.row;
        self.bbox[3] = self.bbox[3].max(run.b);
    }

    fn component(&self, map: &Map) -> Component {
        let n = self.cells as f64;
        let (mx, my) = (self.sx / n, self.sy / n);
        let (vxx, vyy, vxy) = (
            self.sxx / n - mx * mx,
            self.syy / n - my * my,
            self.sxy / n - mx * my,
        );
        // Major axis of the 2x2 covariance, in closed form. Half the
        // atan2 lies in [-pi/2, pi/2], where its rem_euclid(pi) is itself
        // or itself plus pi.
        let half = 0.5 * (2.0 * vxy).atan2(vxx - vyy);
        let angle = if half < 0.0 { half + PI } else { half };
        Component {
            cells: self.cells,
            cx: map.origin()[0] + mx,
            cy: map.origin()[1] + my,
            angle: if angle >= PI { 0.0 } else { angle },
            bbox: self.bbox.map(|v| v as usize).into(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::bits::{flood_fill, random_bits};
    use crate::grid::map::FREE;
    use crate::rng::Rng;

    /// Cells, bounding box and centroid (in cells) of one component.
    type Found = (u32, (usize, usize, usize, usize), f64, f64);

    /// Flood fill, cell by cell: the reference the run labelling must match.
    fn flood(bits: &GridBits) -> Vec<Found> {
        let mut out: Vec<Found> = flood_fill(bits)
            .iter()
            .map(|cells| {
                let (r0, c0) = cells[0];
                let (mut sx, mut sy, mut bbox) = (0.0, 0.0, (r0, c0, r0, c0));
                for &(r, c) in cells {
                    sx += c as f64 + 0.5;
                    sy += r as f64 + 0.5;
                    bbox = (bbox.0.min(r), bbox.1.min(c), bbox.2.max(r), bbox.3.max(c));
                }
                let n = cells.len() as f64;
                (cells.len() as u32, bbox, sx / n, sy / n)
            })
            .collect();
        out.sort_by_key(|a| std::cmp::Reverse(a.0));
        out
    }

    #[test]
    fn row_runs_cross_words_and_reach_the_last_column() {
        let check = |row: &[u64], want: &[(u32, u32)]| {
            // One run of an earlier row already there.
            let first = Run {
                row: 0,
                a: 0,
                b: 0,
                parent: 0,
            };
            let mut runs = vec![first];
            row_runs(row, 3, &mut runs);
            let got: Vec<_> = runs[1..].iter().map(|r| (r.a, r.b)).collect();
            assert_eq!(got, want, "{row:x?}");
            for (i, r) in runs.iter().enumerate().skip(1) {
                assert_eq!((r.row, r.parent as usize), (3, i));
            }
        };
        let top = 1u64 << 63;
        check(&[u64::MAX, u64::MAX], &[(0, 127)]);
        check(&[u64::MAX, 0], &[(0, 63)]);
        check(&[top, 1], &[(63, 64)]);
        check(&[0, 1], &[(64, 64)]);
        check(
            &[top | 0b101, top | 0b10],
            &[(0, 0), (2, 2), (63, 63), (65, 65), (127, 127)],
        );
    }

    #[test]
    fn run_labelling_matches_a_flood_fill() {
        let mut rng = Rng::new(5);
        for (rows, cols) in [(12, 20), (9, 70), (30, 130)] {
            let map = Map::new(rows, cols, vec![FREE; rows * cols], 1.0, [0.0; 3]).unwrap();
            for density in [0.3, 0.55, 0.8] {
                let bits = random_bits(rows, cols, density, &mut rng);
                let want: Vec<_> = flood(&bits).into_iter().filter(|c| c.0 > 2).collect();
                let got = components_of(&map, &bits);
                assert_eq!(got.len(), want.len(), "{rows}x{cols} at {density}");
                for (g, w) in got.iter().zip(&want) {
                    assert_eq!((g.cells, g.bbox), (w.0, w.1));
                    assert!((g.cx - w.2).abs() < 1e-9 && (g.cy - w.3).abs() < 1e-9);
                }
            }
        }
    }
}
