//! The normal equations (HᵀH + ε²I) d = Hᵀr of one guided-projection step, for the increment
//! d = y − yₖ (so r = −ωφ(xₖ): no cancellation against large unknowns, and CG's relative
//! tolerance measures the step itself).
//!
//! The sparsity pattern depends only on which columns each row touches, so it is built once
//! (sorted pairs, no hashing) together with a scatter map: for every slot of the lower
//! triangle, the list of entry pairs (a, b) whose product lands there. Each step then fills
//! every slot independently, in parallel, without atomics and without zeroing.

use super::sparse::SymmetricPattern;
use rayon::prelude::*;

/// Hᵀr is filled in parallel from this many Jacobian entries on (the 2k-vertex alignment
/// bench has 683k) …
const PARALLEL_RHS_ENTRIES: usize = 200_000;
/// … in blocks of this many unknowns.
const RHS_BLOCK: usize = 2048;

/// Column pattern of every row of a step, concatenated over all terms.
#[derive(Debug, Default, Clone, PartialEq)]
pub(crate) struct RowPattern {
    pub cols: Vec<u32>,
    /// End offset of each row in `cols`.
    pub ends: Vec<u32>,
}

impl RowPattern {
    pub fn n_rows(&self) -> usize {
        self.ends.len()
    }

    pub fn row(&self, r: usize) -> std::ops::Range<usize> {
        let start = if r == 0 { 0 } else { self.ends[r - 1] as usize };
        start..self.ends[r] as usize
    }
}

/// Lower-triangular CSC pattern of the normal matrix and the scatter map into it.
#[derive(Debug, Clone)]
pub(crate) struct NormalPattern {
    pub csc: SymmetricPattern,
    pub diag_slot: Vec<usize>,
    /// Entry pairs grouped by slot: slot s sums w[a]·w[b] over pairs[pair_ptr[s]..pair_ptr[s+1]].
    pairs: Vec<[u32; 2]>,
    pair_ptr: Vec<u32>,
    /// Entries grouped by column (for Hᵀr) and the row of each entry.
    col_entries: Vec<u32>,
    col_entry_ptr: Vec<u32>,
    entry_row: Vec<u32>,
    /// Slot ranges of roughly equal work for the parallel fill.
    splits: Vec<usize>,
}

impl std::ops::Deref for NormalPattern {
    type Target = SymmetricPattern;
    fn deref(&self) -> &SymmetricPattern {
        &self.csc
    }
}

impl NormalPattern {
    /// Builds the pattern of `n` unknowns; every diagonal slot exists (for ε²I).
    ///
    /// Column by column (in parallel): every entry a in column j pairs with every entry b of
    /// its row whose column i ≥ j; each column's list is then sorted by (i, pair). A single
    /// sort of all pairs (millions where the shape operator's rows span a whole vertex ring)
    /// took most of the symbolic analysis.
    pub fn new(n: usize, rows: &RowPattern) -> Self {
        let nnz = rows.cols.len();
        let mut entry_row = vec![0u32; nnz];
        for r in 0..rows.n_rows() {
            entry_row[rows.row(r)].fill(r as u32);
        }
        let mut col_entry_ptr = vec![0u32; n + 1];
        for &c in &rows.cols {
            col_entry_ptr[c as usize + 1] += 1;
        }
        for j in 0..n {
            col_entry_ptr[j + 1] += col_entry_ptr[j];
        }
        let mut fill = col_entry_ptr.clone();
        let mut col_entries = vec![0u32; nnz];
        for (a, &c) in rows.cols.iter().enumerate() {
            col_entries[fill[c as usize] as usize] = a as u32;
            fill[c as usize] += 1;
        }

        // Per column j: (row i, pair), and a marker pair that makes the diagonal slot exist
        // (for ε²I) even where no row touches column j. Sorted by the pair too, so the order of the products summed into a slot is fixed and the matrix (and
        // the solve) is the same bit for bit on every run.
        let columns: Vec<Vec<(u32, [u32; 2])>> = (0..n)
            .into_par_iter()
            .map(|j| {
                let mut list = vec![(j as u32, [u32::MAX, u32::MAX])];
                let entries = col_entry_ptr[j] as usize..col_entry_ptr[j + 1] as usize;
                for &a in &col_entries[entries] {
                    let row = rows.row(entry_row[a as usize] as usize);
                    for b in row {
                        let c = rows.cols[b] as usize;
                        // Both orders of a repeated column land on the diagonal; other pairs
                        // in entry order, so that each slot sums its products in the same order
                        // as the single global sort did (bit-identical steps).
                        if c == j {
                            list.push((c as u32, [a, b as u32]));
                        } else if c > j {
                            list.push((c as u32, [a.min(b as u32), a.max(b as u32)]));
                        }
                    }
                }
                list.sort_unstable();
                list
            })
            .collect();

        let mut col_ptr = vec![0usize; n + 1];
        let mut row_idx = Vec::new();
        let total: usize = columns.iter().map(Vec::len).sum();
        let mut pairs = Vec::with_capacity(total);
        let mut pair_ptr = vec![0u32];
        for (j, list) in columns.iter().enumerate() {
            let mut last = u32::MAX;
            for &(i, pair) in list {
                if i != last {
                    if last != u32::MAX {
                        pair_ptr.push(pairs.len() as u32);
                    }
                    last = i;
                    row_idx.push(i as usize);
                }
                if pair[0] != u32::MAX {
                    pairs.push(pair);
                }
            }
            pair_ptr.push(pairs.len() as u32);
            col_ptr[j + 1] = row_idx.len();
        }
        let diag_slot = (0..n).map(|j| col_ptr[j]).collect(); // i = j sorts first

        let slots = row_idx.len();
        let jobs = rayon::current_num_threads() * 8;
        let per_job = (pairs.len() + slots).div_ceil(jobs).max(1);
        let mut splits = vec![0];
        let mut acc = 0;
        for s in 0..slots {
            acc += (pair_ptr[s + 1] - pair_ptr[s]) as usize + 1;
            if acc >= per_job {
                splits.push(s + 1);
                acc = 0;
            }
        }
        if *splits.last().unwrap() != slots {
            splits.push(slots);
        }
        Self {
            csc: SymmetricPattern {
                n,
                col_ptr,
                row_idx,
            },
            diag_slot,
            pairs,
            pair_ptr,
            col_entries,
            col_entry_ptr,
            entry_row,
            splits,
        }
    }

    /// Fills `values` (lower triangle) with HᵀH + ε²I for the weighted, scaled entries `w`.
    pub fn fill_matrix(&self, w: &[f64], epsilon2: f64, values: &mut [f64]) {
        assert_eq!(values.len(), self.nnz());
        let mut parts = Vec::with_capacity(self.splits.len());
        let mut rest = &mut *values;
        for win in self.splits.windows(2) {
            let (head, tail) = rest.split_at_mut(win[1] - win[0]);
            parts.push((win[0], head));
            rest = tail;
        }
        parts.into_par_iter().for_each(|(first, out)| {
            for (k, v) in out.iter_mut().enumerate() {
                let s = first + k;
                let range = self.pair_ptr[s] as usize..self.pair_ptr[s + 1] as usize;
                *v = self.pairs[range]
                    .iter()
                    .map(|&[a, b]| w[a as usize] * w[b as usize])
                    .sum();
            }
        });
        for &d in &self.diag_slot {
            values[d] += epsilon2;
        }
    }

    /// Fills `out` with Hᵀr: in parallel blocks of [`RHS_BLOCK`] unknowns on large systems,
    /// sequentially on small ones (one pass is cheaper than waking the pool there: 0.2 against
    /// 0.4 ms at 40×40). Each entry is one sequential sum either way.
    pub fn fill_rhs(&self, w: &[f64], r: &[f64], out: &mut [f64]) {
        let column = |j: usize| -> f64 {
            let range = self.col_entry_ptr[j] as usize..self.col_entry_ptr[j + 1] as usize;
            self.col_entries[range]
                .iter()
                .map(|&a| w[a as usize] * r[self.entry_row[a as usize] as usize])
                .sum()
        };
        if self.col_entries.len() < PARALLEL_RHS_ENTRIES {
            out.iter_mut().enumerate().for_each(|(j, o)| *o = column(j));
            return;
        }
        out.par_chunks_mut(RHS_BLOCK)
            .enumerate()
            .for_each(|(b, chunk)| {
                for (k, o) in chunk.iter_mut().enumerate() {
                    *o = column(b * RHS_BLOCK + k);
                }
            });
    }
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)] // dense references read best indexed
mod tests {
    use super::*;

    /// Dense reference HᵀH + ε²I.
    fn dense(n: usize, rows: &RowPattern, w: &[f64], eps2: f64) -> Vec<Vec<f64>> {
        let mut m = vec![vec![0.0; n]; n];
        for r in 0..rows.n_rows() {
            let mut h = vec![0.0; n];
            for a in rows.row(r) {
                h[rows.cols[a] as usize] += w[a];
            }
            for i in 0..n {
                for j in 0..n {
                    m[i][j] += h[i] * h[j];
                }
            }
        }
        for (i, row) in m.iter_mut().enumerate() {
            row[i] += eps2;
        }
        m
    }

    #[test]
    fn large_right_hand_side_in_parallel_blocks_matches_the_entry_sums() {
        // 300k entries: above PARALLEL_RHS_ENTRIES, so filled block by block.
        let (n, rows_n, per_row) = (5000u32, 75_000, 4);
        let mut seed = 7u64;
        let mut next = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            seed >> 33
        };
        let mut rows = RowPattern::default();
        let (mut w, mut r) = (Vec::new(), Vec::new());
        for _ in 0..rows_n {
            for _ in 0..per_row {
                rows.cols.push((next() % n as u64) as u32);
                w.push((next() % 1000) as f64 / 500.0 - 1.0);
            }
            rows.ends.push(rows.cols.len() as u32);
            r.push((next() % 1000) as f64 / 100.0 - 5.0);
        }
        assert!(rows.cols.len() >= PARALLEL_RHS_ENTRIES);
        let p = NormalPattern::new(n as usize, &rows);
        let mut b = vec![f64::NAN; n as usize];
        p.fill_rhs(&w, &r, &mut b);
        let mut expected = vec![0.0; n as usize];
        for k in 0..rows.n_rows() {
            for a in rows.row(k) {
                expected[rows.cols[a] as usize] += w[a] * r[k];
            }
        }
        for (j, (got, want)) in b.iter().zip(&expected).enumerate() {
            assert!(
                (got - want).abs() <= 1e-12 * (1.0 + want.abs()),
                "{j}: {got} {want}"
            );
        }
    }

    #[test]
    fn matches_dense_normal_matrix_with_repeated_columns() {
        let rows = RowPattern {
            cols: vec![0, 2, 3, 1, 1, 4, 4, 0, 2],
            ends: vec![3, 5, 6, 9],
        };
        let w = [1.0, -2.0, 0.5, 3.0, 1.5, 2.0, -1.0, 0.25, 4.0];
        let n = 6; // column 5 touched by no row: only ε² on its diagonal
        let p = NormalPattern::new(n, &rows);
        let mut vals = vec![f64::NAN; p.nnz()];
        p.fill_matrix(&w, 0.01, &mut vals);
        let d = dense(n, &rows, &w, 0.01);
        for j in 0..n {
            for s in p.col_ptr[j]..p.col_ptr[j + 1] {
                let i = p.row_idx[s];
                assert!(i >= j);
                assert!((vals[s] - d[i][j]).abs() < 1e-12, "({i},{j})");
            }
        }
        let x = [1.0, -1.0, 2.0, 0.5, 3.0, -2.0];
        let mut y = [0.0; 6];
        p.mul(&vals, &x, &mut y);
        for i in 0..n {
            let e: f64 = (0..n).map(|j| d[i][j] * x[j]).sum();
            assert!((y[i] - e).abs() < 1e-12);
        }
        let r = [1.0, 2.0, -1.0, 0.5];
        let mut b = [0.0; 6];
        p.fill_rhs(&w, &r, &mut b);
        // column 1: entries 3 and 4 (row 1, r=2): (3 + 1.5)·2
        assert!((b[1] - 9.0).abs() < 1e-12);
        assert_eq!(b[5], 0.0);
    }
}
