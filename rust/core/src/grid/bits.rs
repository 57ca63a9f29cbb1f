//! Row-major bitmaps over the map grid, and the window operations that let
//! precomputed per-cell visibility sets meet them.
//!
//! A grid row is `words_per_row` u64 words; bit `c % 64` of word `c / 64`
//! is column `c`. Bits beyond the last column are always zero, so a whole
//! row can be ANDed or counted without masking.

use crate::bytes::{Reader, Writer};
use crate::error::{Error, Result};

#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct GridBits {
    rows: usize,
    cols: usize,
    wpr: usize,
    words: Vec<u64>,
}

/// Words needed for `bits` bits.
pub fn words_for(bits: usize) -> usize {
    bits.div_ceil(64)
}

impl GridBits {
    pub fn write(&self, w: &mut Writer) {
        w.u64s(&self.words);
    }

    /// A bitmap of `rows` x `cols` read back; bits past the last column
    /// must be clear, as every operation assumes.
    pub fn read(r: &mut Reader, rows: usize, cols: usize) -> Result<GridBits> {
        let mut out = GridBits::new(rows, cols);
        let words = r.u64s()?;
        if words.len() != out.words.len() {
            return Err(Error::Snapshot(format!(
                "a bitmap holds {} words, expected {} for {rows} x {cols} cells",
                words.len(),
                out.words.len()
            )));
        }
        out.words = words;
        let tail = cols % 64;
        if tail != 0 {
            let spare = !((1u64 << tail) - 1);
            if (0..rows).any(|r| out.row(r)[out.wpr - 1] & spare != 0) {
                return Err(Error::Snapshot(
                    "a bitmap has bits past the map's last column".into(),
                ));
            }
        }
        Ok(out)
    }

    pub fn new(rows: usize, cols: usize) -> Self {
        let wpr = words_for(cols);
        GridBits {
            rows,
            cols,
            wpr,
            words: vec![0; rows * wpr],
        }
    }

    /// Bytes of the words on the heap.
    pub fn heap_bytes(&self) -> usize {
        self.words.capacity() * 8
    }

    pub fn rows(&self) -> usize {
        self.rows
    }

    pub fn cols(&self) -> usize {
        self.cols
    }

    pub fn words_per_row(&self) -> usize {
        self.wpr
    }

    pub fn words(&self) -> &[u64] {
        &self.words
    }

    pub fn words_mut(&mut self) -> &mut [u64] {
        &mut self.words
    }

    pub fn row(&self, r: usize) -> &[u64] {
        &self.words[r * self.wpr..(r + 1) * self.wpr]
    }

    pub fn row_mut(&mut self, r: usize) -> &mut [u64] {
        &mut self.words[r * self.wpr..(r + 1) * self.wpr]
    }

    #[inline]
    pub fn get(&self, r: usize, c: usize) -> bool {
        self.words[r * self.wpr + c / 64] >> (c % 64) & 1 == 1
    }

    /// The word index and bit of cell (r, c).
    #[inline]
    pub fn word_of(&self, r: usize, c: usize) -> (usize, u64) {
        (r * self.wpr + c / 64, 1 << (c % 64))
    }

    #[inline]
    pub fn set(&mut self, r: usize, c: usize) {
        self.words[r * self.wpr + c / 64] |= 1 << (c % 64);
    }

    #[inline]
    pub fn clear(&mut self, r: usize, c: usize) {
        self.words[r * self.wpr + c / 64] &= !(1 << (c % 64));
    }

    pub fn clear_all(&mut self) {
        self.words.fill(0);
    }

    pub fn count(&self) -> usize {
        self.words.iter().map(|w| w.count_ones() as usize).sum()
    }

    pub fn count_and(&self, other: &GridBits) -> usize {
        self.words
            .iter()
            .zip(&other.words)
            .map(|(a, b)| (a & b).count_ones() as usize)
            .sum()
    }

    /// True when every cell set here is set in `other` too.
    pub fn within(&self, other: &GridBits) -> bool {
        self.words
            .iter()
            .zip(&other.words)
            .all(|(a, b)| a & !b == 0)
    }

    pub fn or_assign(&mut self, other: &GridBits) {
        for (a, b) in self.words.iter_mut().zip(&other.words) {
            *a |= b;
        }
    }

    /// Clears every cell set in `other`.
    pub fn and_not_assign(&mut self, other: &GridBits) {
        for (a, b) in self.words.iter_mut().zip(&other.words) {
            *a &= !b;
        }
    }

    pub fn and_assign(&mut self, other: &GridBits) {
        for (a, b) in self.words.iter_mut().zip(&other.words) {
            *a &= b;
        }
    }

    /// Calls `f(row, col)` for every set bit, in row-major order.
    pub fn for_each(&self, mut f: impl FnMut(usize, usize)) {
        for (i, &word) in self.words.iter().enumerate() {
            let (r, base) = (i / self.wpr, (i % self.wpr) * 64);
            let mut w = word;
            while w != 0 {
                f(r, base + w.trailing_zeros() as usize);
                w &= w - 1;
            }
        }
    }

    /// Row-major bools, one per cell.
    pub fn to_bools(&self) -> Vec<bool> {
        let mut out = vec![false; self.rows * self.cols];
        self.for_each(|r, c| out[r * self.cols + c] = true);
        out
    }
}

/// Bits j..=k of a word set (j <= k < 64).
#[inline]
pub fn span_mask(j: usize, k: usize) -> u64 {
    (u64::MAX >> (63 - (k - j))) << j
}

/// The 64 bits of `row` starting at column `start` (which may be negative
/// or run past the end; missing columns read as zero).
#[inline]
pub fn read64(row: &[u64], start: isize) -> u64 {
    if start < 0 {
        let shift = (-start) as usize;
        if shift >= 64 {
            0
        } else {
            read64(row, 0) << shift
        }
    } else {
        let (q, s) = (start as usize / 64, start as usize % 64);
        let lo = row.get(q).map_or(0, |w| w >> s);
        let hi = if s == 0 {
            0
        } else {
            row.get(q + 1).map_or(0, |w| w << (64 - s))
        };
        lo | hi
    }
}

/// ORs `value` into `row` so that its bit 0 lands on column `start`; bits
/// that fall outside the row are dropped.
#[inline]
pub fn or64(row: &mut [u64], start: isize, value: u64) {
    if start < 0 {
        let shift = (-start) as usize;
        if shift < 64 {
            or64(row, 0, value >> shift);
        }
    } else {
        let (q, s) = (start as usize / 64, start as usize % 64);
        if let Some(w) = row.get_mut(q) {
            *w |= value << s;
        }
        if s != 0 {
            if let Some(w) = row.get_mut(q + 1) {
                *w |= value >> (64 - s);
            }
        }
    }
}

/// A bitmap whose every cell is set with probability `p`, drawn row by
/// row from `rng`.
#[cfg(test)]
pub(crate) fn random_bits(rows: usize, cols: usize, p: f64, rng: &mut crate::rng::Rng) -> GridBits {
    let mut b = GridBits::new(rows, cols);
    for r in 0..rows {
        for c in 0..cols {
            if rng.next_f64() < p {
                b.set(r, c);
            }
        }
    }
    b
}

/// 4-connected components by a flood fill cell by cell, each from its
/// row-major first cell, neighbours pushed above, below, left, right, and
/// its cells in the order they are popped: the reference that the
/// component labellings are tested against.
#[cfg(test)]
pub(crate) fn flood_fill(bits: &GridBits) -> Vec<Vec<(usize, usize)>> {
    let (rows, cols) = (bits.rows(), bits.cols());
    let mut left = bits.clone();
    let mut out = Vec::new();
    for r0 in 0..rows {
        for c0 in 0..cols {
            if !left.get(r0, c0) {
                continue;
            }
            left.clear(r0, c0);
            let (mut stack, mut cells) = (vec![(r0, c0)], Vec::new());
            while let Some((r, c)) = stack.pop() {
                cells.push((r, c));
                for (nr, nc) in [
                    (r.wrapping_sub(1), c),
                    (r + 1, c),
                    (r, c.wrapping_sub(1)),
                    (r, c + 1),
                ] {
                    if nr < rows && nc < cols && left.get(nr, nc) {
                        left.clear(nr, nc);
                        stack.push((nr, nc));
                    }
                }
            }
            out.push(cells);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn set_get_count() {
        let mut b = GridBits::new(3, 70);
        b.set(0, 0);
        b.set(1, 69);
        b.set(2, 64);
        assert!(b.get(1, 69) && b.get(2, 64) && !b.get(1, 68));
        assert_eq!(b.count(), 3);
        let mut seen = vec![];
        b.for_each(|r, c| seen.push((r, c)));
        assert_eq!(seen, vec![(0, 0), (1, 69), (2, 64)]);
        b.clear(1, 69);
        assert_eq!(b.count(), 2);
    }

    #[test]
    fn windows_read_and_write_across_words() {
        let row = [0b1011u64, 1u64 << 3];
        assert_eq!(read64(&row, 0), 0b1011);
        assert_eq!(read64(&row, 1), 0b101);
        assert_eq!(read64(&row, -2), 0b101100);
        assert_eq!(read64(&row, 60) & 0xff, 1 << 7);
        let mut out = [0u64; 2];
        or64(&mut out, 62, 0b111);
        assert_eq!(out, [0b11 << 62, 0b1]);
        or64(&mut out, -1, 0b10);
        assert_eq!(out[0] & 1, 1);
    }
}
