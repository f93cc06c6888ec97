//! Linearized equations written by constraints and energies.
//!
//! A term writes each equation φ(x) = 0 as its gradient entries ∇φ(xₖ) and its value φ(xₖ);
//! the solver turns that into the row ∇φᵀx = ∇φᵀxₖ − φ(xₖ) (Taylor, thesis §4.4.2). Rows are kept
//! in chunks so that a term can fill them in parallel and the buffers are reused between steps.

use rayon::prelude::*;

/// A contiguous run of rows (one per parallel job).
#[derive(Debug, Default, Clone)]
pub(crate) struct Chunk {
    pub cols: Vec<u32>,
    pub vals: Vec<f64>,
    /// End offset of each row in `cols`/`vals`.
    pub ends: Vec<u32>,
    pub phi: Vec<f64>,
}

impl Chunk {
    fn clear(&mut self) {
        self.cols.clear();
        self.vals.clear();
        self.ends.clear();
        self.phi.clear();
    }

    fn push(&mut self, entries: &[(usize, f64)], phi: f64) {
        // Two exact-size extends: one capacity check each, not one per entry.
        self.cols.extend(entries.iter().map(|&(c, _)| c as u32));
        self.vals.extend(entries.iter().map(|&(_, v)| v));
        self.ends.push(self.cols.len() as u32);
        self.phi.push(phi);
    }
}

/// The rows of one term for one step.
#[derive(Debug, Default, Clone)]
pub struct Rows {
    pub(crate) chunks: Vec<Chunk>,
    /// Chunks in use this step (the rest keep their allocation for later steps).
    pub(crate) used: usize,
}

impl Rows {
    pub fn new() -> Self {
        Self::default()
    }

    pub(crate) fn clear(&mut self) {
        for c in &mut self.chunks[..self.used] {
            c.clear();
        }
        self.used = 0;
    }

    fn open_chunk(&mut self) -> &mut Chunk {
        if self.used == self.chunks.len() {
            self.chunks.push(Chunk::default());
        }
        self.used += 1;
        &mut self.chunks[self.used - 1]
    }

    /// Appends the equation φ(x) = 0 linearized at the current point: `entries` are
    /// (column, ∂φ/∂x_column) (a column may repeat; entries are summed) and `phi` is φ(xₖ).
    pub fn push(&mut self, entries: &[(usize, f64)], phi: f64) {
        if self.used == 0 {
            self.open_chunk();
        }
        self.chunks[self.used - 1].push(entries, phi);
    }

    /// Appends the linear equation Σ aᵢ xᵢ = target, evaluated at `x`.
    pub fn push_linear(&mut self, x: &[f64], entries: &[(usize, f64)], target: f64) {
        let value: f64 = entries.iter().map(|&(c, a)| a * x[c]).sum();
        self.push(entries, value - target);
    }

    /// Calls `fill(i, rows)` for every item `i` in `0..n_items`, in parallel, keeping the order
    /// of the rows as if it had run sequentially.
    pub fn par_fill(&mut self, n_items: usize, fill: impl Fn(usize, &mut RowSink) + Sync) {
        const MIN_ITEMS_PER_JOB: usize = 256;
        let jobs = (rayon::current_num_threads() * 4)
            .min(n_items.div_ceil(MIN_ITEMS_PER_JOB))
            .max(1);
        let per_job = n_items.div_ceil(jobs);
        let first = self.used;
        for _ in 0..jobs {
            self.open_chunk();
        }
        self.chunks[first..first + jobs]
            .par_iter_mut()
            .enumerate()
            .for_each(|(j, chunk)| {
                let mut sink = RowSink { chunk };
                for i in j * per_job..((j + 1) * per_job).min(n_items) {
                    fill(i, &mut sink);
                }
            });
    }

    /// Number of rows written this step.
    pub fn len(&self) -> usize {
        self.chunks[..self.used].iter().map(|c| c.phi.len()).sum()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Number of gradient entries written this step.
    pub fn nnz(&self) -> usize {
        self.chunks[..self.used].iter().map(|c| c.cols.len()).sum()
    }

    /// φ(xₖ) of every row, in order.
    pub fn values(&self) -> impl Iterator<Item = f64> + '_ {
        self.chunks[..self.used]
            .iter()
            .flat_map(|c| c.phi.iter().copied())
    }

    /// Every row as (entries, φ), in order (for tests and diagnostics).
    pub fn iter(&self) -> impl Iterator<Item = (Vec<(usize, f64)>, f64)> + '_ {
        self.chunks[..self.used].iter().flat_map(|c| {
            (0..c.phi.len()).map(move |r| {
                let start = if r == 0 { 0 } else { c.ends[r - 1] as usize };
                let end = c.ends[r] as usize;
                let e = (start..end)
                    .map(|k| (c.cols[k] as usize, c.vals[k]))
                    .collect();
                (e, c.phi[r])
            })
        })
    }
}

/// Where a parallel job of [`Rows::par_fill`] writes its rows.
pub struct RowSink<'a> {
    chunk: &'a mut Chunk,
}

impl RowSink<'_> {
    /// See [`Rows::push`].
    pub fn push(&mut self, entries: &[(usize, f64)], phi: f64) {
        self.chunk.push(entries, phi);
    }

    /// See [`Rows::push_linear`].
    pub fn push_linear(&mut self, x: &[f64], entries: &[(usize, f64)], target: f64) {
        let value: f64 = entries.iter().map(|&(c, a)| a * x[c]).sum();
        self.chunk.push(entries, value - target);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn par_fill_keeps_sequential_order_and_reuses_buffers() {
        let mut rows = Rows::new();
        for _ in 0..2 {
            rows.clear();
            rows.push(&[(0, 1.0)], 0.5);
            rows.par_fill(1000, |i, s| {
                s.push(&[(i, 2.0), (i + 1, -1.0)], i as f64);
            });
            assert_eq!(rows.len(), 1001);
            assert_eq!(rows.nnz(), 2001);
            let v: Vec<f64> = rows.values().collect();
            assert_eq!(v[0], 0.5);
            assert!(v[1..].iter().enumerate().all(|(i, &p)| p == i as f64));
            let (e, phi) = rows.iter().nth(501).unwrap();
            assert_eq!(e, vec![(500, 2.0), (501, -1.0)]);
            assert_eq!(phi, 500.0);
        }
    }

    #[test]
    fn push_linear_evaluates_residual() {
        let mut rows = Rows::new();
        rows.push_linear(&[1.0, 2.0, 3.0], &[(0, 1.0), (2, 2.0)], 5.0);
        assert_eq!(rows.values().next(), Some(2.0));
    }
}
