//! The lower-triangular CSC pattern of a symmetric matrix: what the Cholesky factor and the
//! orderings read. The guided projection's normal matrix and the frame analysis's stiffness
//! matrix both build one.

/// Lower-triangular CSC pattern: per column, sorted row indices ≥ the column, diagonal first.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SymmetricPattern {
    pub n: usize,
    pub col_ptr: Vec<usize>,
    pub row_idx: Vec<usize>,
}

impl SymmetricPattern {
    /// The pattern of the lower-triangle `entries` (row, column) of an n × n matrix, in any
    /// order, repeats allowed (they share a slot; every diagonal slot exists), and for each
    /// entry the index of its slot in the values array.
    pub fn from_entries(n: usize, entries: &[(usize, usize)]) -> (Self, Vec<usize>) {
        // Bucket by column (counting sort), then sort each short column by row: linear in the
        // entries, where one global sort of a million entries took most of an analysis.
        let mut start = vec![0usize; n + 2];
        for &(i, j) in entries {
            let (i, j) = if i >= j { (i, j) } else { (j, i) };
            assert!(i < n, "entry ({i}, {j}) outside a {n} × {n} matrix");
            start[j + 2] += 1;
        }
        for j in 0..n {
            start[j + 2] += 1; // the diagonal
            start[j + 2] += start[j + 1];
        }
        let mut bucket = vec![(0usize, usize::MAX); start[n + 1]];
        let fill = &mut start[1..];
        for j in 0..n {
            bucket[fill[j]] = (j, usize::MAX);
            fill[j] += 1;
        }
        for (k, &(i, j)) in entries.iter().enumerate() {
            let (i, j) = if i >= j { (i, j) } else { (j, i) };
            bucket[fill[j]] = (i, k);
            fill[j] += 1;
        }
        // Now start[j]..start[j + 1] is column j's bucket.
        let mut col_ptr = vec![0usize; n + 1];
        let mut row_idx = Vec::with_capacity(bucket.len());
        let mut slot = vec![0usize; entries.len()];
        for j in 0..n {
            let col = &mut bucket[start[j]..start[j + 1]];
            col.sort_unstable();
            let mut last = usize::MAX;
            for &(i, k) in col.iter() {
                if i != last {
                    row_idx.push(i);
                    last = i;
                }
                if k != usize::MAX {
                    slot[k] = row_idx.len() - 1;
                }
            }
            col_ptr[j + 1] = row_idx.len();
        }
        (
            Self {
                n,
                col_ptr,
                row_idx,
            },
            slot,
        )
    }

    pub fn nnz(&self) -> usize {
        self.row_idx.len()
    }

    /// Slot of the diagonal entry of column j.
    pub fn diag_slot(&self, j: usize) -> usize {
        self.col_ptr[j]
    }

    /// y = A x for the symmetric matrix whose lower triangle is `values`.
    pub fn mul(&self, values: &[f64], x: &[f64], y: &mut [f64]) {
        y.fill(0.0);
        for j in 0..self.n {
            let xj = x[j];
            let mut acc = 0.0;
            let range = self.col_ptr[j]..self.col_ptr[j + 1];
            for (&i, &v) in self.row_idx[range.clone()].iter().zip(&values[range]) {
                if i == j {
                    acc += v * xj;
                } else {
                    y[i] += v * xj;
                    acc += v * x[i];
                }
            }
            y[j] += acc;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn entries_share_slots_and_the_product_is_symmetric() {
        // [[2, 1, 0], [1, 3, 4], [0, 4, 5]] written as repeated upper and lower entries.
        let entries = [(0, 0), (1, 0), (0, 1), (1, 1), (2, 1), (2, 2), (1, 1)];
        let (p, slot) = SymmetricPattern::from_entries(3, &entries);
        assert_eq!(p.col_ptr, vec![0, 2, 4, 5]);
        assert_eq!(p.row_idx, vec![0, 1, 1, 2, 2]);
        assert_eq!(slot[1], slot[2]);
        assert_eq!(slot[3], slot[6]);
        let mut v = vec![0.0; p.nnz()];
        for (&s, a) in slot.iter().zip([2.0, 0.5, 0.5, 1.0, 4.0, 5.0, 2.0]) {
            v[s] += a;
        }
        let mut y = vec![0.0; 3];
        p.mul(&v, &[1.0, 2.0, 3.0], &mut y);
        assert_eq!(y, vec![4.0, 19.0, 23.0]);
    }
}
