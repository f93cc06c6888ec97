//! Sparse Cholesky of the normal matrix (faer), with the symbolic analysis kept while the
//! pattern is unchanged.

use super::sparse::SymmetricPattern;
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::cholesky::{
    CholeskySymbolicParams, LltRef, SymbolicCholesky, SymbolicCholeskyRaw, SymmetricOrdering,
    factorize_symbolic_cholesky,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par, Side};

/// Fill-reducing ordering of the unknowns before factorization.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Ordering {
    /// Both analysed once per layout; nested dissection where its factor has at most
    /// [`AUTO_ND_FILL`] of AMD's non-zeros, else AMD.
    #[default]
    Auto,
    /// faer's approximate minimum degree.
    Amd,
    /// METIS nested dissection (see `ordering.rs`).
    NestedDissection,
}

/// Nested dissection must save this much fill to be chosen by [`Ordering::Auto`]: on the
/// quad-dome grids its factor is 0.84–0.99 of AMD's and the steps are no faster; on the
/// alignment at 676 vertices 0.83 (it was 0.67, and the steps 1.7× faster, while the shape
/// operator had face-normal and edge unknowns).
pub const AUTO_ND_FILL: f64 = 0.75;

/// A numeric Cholesky factor LLᵀ = P N Pᵀ of the normal matrix.
pub struct Factor {
    symbolic: SymbolicCholesky<usize>,
    values: Vec<f64>,
    mem: MemBuffer,
    par: Par,
}

/// The matrix was not numerically positive definite.
#[derive(Debug, Clone, Copy)]
pub struct NotPositiveDefinite;

/// faer's parallelism: all rayon threads when asked for (and there are several), else one.
fn par(parallel: bool) -> Par {
    if parallel && rayon::current_num_threads() > 1 {
        Par::rayon(0)
    } else {
        Par::Seq
    }
}

impl Factor {
    pub fn analyse(
        pattern: &SymmetricPattern,
        ordering: Ordering,
        parallel: bool,
    ) -> Result<Self, String> {
        if ordering == Ordering::Auto {
            // Side by side: METIS costs about as much as AMD's analysis, and mostly loses.
            let (amd, nd) = rayon::join(
                || Self::analyse(pattern, Ordering::Amd, parallel),
                || Self::analyse(pattern, Ordering::NestedDissection, parallel),
            );
            let amd = amd?;
            return match nd {
                Ok(nd) if (nd.nnz() as f64) <= AUTO_ND_FILL * amd.nnz() as f64 => Ok(nd),
                _ => Ok(amd),
            };
        }
        let par = par(parallel);
        let n = pattern.n;
        // SAFETY-free: the pattern is built sorted, in bounds and without duplicates.
        let sym =
            SymbolicSparseColMatRef::new_checked(n, n, &pattern.col_ptr, None, &pattern.row_idx);
        let perm;
        let ord = match ordering {
            Ordering::Amd | Ordering::Auto => SymmetricOrdering::Amd,
            Ordering::NestedDissection => {
                perm = super::ordering::nested_dissection(pattern)?;
                SymmetricOrdering::Custom(faer::perm::PermRef::new_checked(&perm.0, &perm.1, n))
            }
        };
        let symbolic =
            factorize_symbolic_cholesky(sym, Side::Lower, ord, CholeskySymbolicParams::default())
                .map_err(|e| format!("symbolic Cholesky failed: {e:?}"))?;
        let scratch = symbolic
            .factorize_numeric_llt_scratch::<f64>(par, Default::default())
            .or(symbolic.solve_in_place_scratch::<f64>(1, par));
        let mem = MemBuffer::try_new(scratch).map_err(|_| "out of memory for Cholesky scratch")?;
        let values = vec![0.0; symbolic.len_val()];
        Ok(Self {
            symbolic,
            values,
            mem,
            par,
        })
    }

    /// Non-zeros of the factor L.
    pub fn nnz(&self) -> usize {
        self.symbolic.len_val()
    }

    /// Multiply-adds of one numeric factorization: Σⱼ cⱼ² over the column counts cⱼ of L (a
    /// supernode of k columns over r rows below them: Σᵢ₌₁..ₖ (i + r)²).
    pub fn flops(&self) -> f64 {
        match self.symbolic.raw() {
            SymbolicCholeskyRaw::Simplicial(s) => s
                .col_ptr()
                .windows(2)
                .map(|w| ((w[1] - w[0]) as f64).powi(2))
                .sum(),
            SymbolicCholeskyRaw::Supernodal(s) => (0..s.n_supernodes())
                .map(|k| {
                    let c = (s.supernode_end()[k] - s.supernode_begin()[k]) as f64;
                    let r = s.supernode(k).pattern().len() as f64;
                    c * (c + 1.0) * (2.0 * c + 1.0) / 6.0 + r * c * (c + 1.0) + r * r * c
                })
                .sum(),
        }
    }

    pub fn factorize(
        &mut self,
        pattern: &SymmetricPattern,
        matrix: &[f64],
    ) -> Result<(), NotPositiveDefinite> {
        let n = pattern.n;
        let sym =
            SymbolicSparseColMatRef::new_checked(n, n, &pattern.col_ptr, None, &pattern.row_idx);
        let a = SparseColMatRef::new(sym, matrix);
        self.symbolic
            .factorize_numeric_llt::<f64>(
                &mut self.values,
                a,
                Side::Lower,
                LltRegularization::default(),
                self.par,
                MemStack::new(&mut self.mem),
                Default::default(),
            )
            .map(|_| ())
            .map_err(|_| NotPositiveDefinite)
    }

    /// Overwrites `rhs` with N⁻¹ rhs.
    pub fn solve_in_place(&mut self, rhs: &mut [f64]) {
        let n = rhs.len();
        let l = LltRef::new(&self.symbolic, &self.values);
        l.solve_in_place_with_conj(
            Conj::No,
            MatMut::from_column_major_slice_mut(rhs, n, 1),
            self.par,
            MemStack::new(&mut self.mem),
        );
    }
}

#[cfg(test)]
mod tests {
    use super::super::normal::{NormalPattern, RowPattern};
    use super::*;

    /// A 1D chain: rows y_i − y_{i+1} = 0 plus y_0 = 1 (weight w0), regularized.
    fn chain(n: usize) -> (NormalPattern, Vec<f64>, Vec<f64>) {
        let mut rows = RowPattern::default();
        let mut w = Vec::new();
        for i in 0..n - 1 {
            rows.cols.extend([i as u32, i as u32 + 1]);
            rows.ends.push(rows.cols.len() as u32);
            w.extend([1.0, -1.0]);
        }
        rows.cols.push(0);
        rows.ends.push(rows.cols.len() as u32);
        w.push(3.0);
        let p = NormalPattern::new(n, &rows);
        let mut r = vec![0.0; n - 1];
        r.push(3.0); // 3·y0 = 3
        let mut vals = vec![0.0; p.nnz()];
        p.fill_matrix(&w, 1e-12, &mut vals);
        let mut b = vec![0.0; n];
        p.fill_rhs(&w, &r, &mut b);
        (p, vals, b)
    }

    #[test]
    fn cholesky_solves_the_chain_with_every_ordering() {
        for ordering in [Ordering::Auto, Ordering::Amd, Ordering::NestedDissection] {
            let (p, vals, b) = chain(200);
            let mut f = Factor::analyse(&p, ordering, true).unwrap();
            f.factorize(&p, &vals).unwrap();
            let mut y = b.clone();
            f.solve_in_place(&mut y);
            let mut ny = vec![0.0; y.len()];
            p.mul(&vals, &y, &mut ny);
            let err = ny
                .iter()
                .zip(&b)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(err < 1e-9, "{ordering:?}: residual {err}");
            // All unknowns tied to y0 = 1 up to the tiny regularization.
            assert!((y[199] - 1.0).abs() < 1e-3, "{}", y[199]);
        }
    }

    #[test]
    fn flops_of_a_chain_and_of_a_dense_matrix() {
        // A chain's factor is bidiagonal: 1 + 2² per column but the last.
        let (p, _, _) = chain(200);
        let f = Factor::analyse(&p, Ordering::Amd, false).unwrap();
        assert_eq!(f.flops(), 199.0 * 4.0 + 1.0);
        // A dense n × n factor: Σ_{c=1..n} c² = n(n+1)(2n+1)/6, whichever form faer picks.
        let n = 120;
        let mut rows = RowPattern::default();
        rows.cols.extend(0..n as u32);
        rows.ends.push(n as u32);
        let p = NormalPattern::new(n, &rows);
        let f = Factor::analyse(&p, Ordering::Amd, false).unwrap();
        let n = n as f64;
        assert_eq!(f.flops(), n * (n + 1.0) * (2.0 * n + 1.0) / 6.0);
    }

    #[test]
    fn indefinite_matrix_is_reported() {
        let (p, mut vals, _) = chain(10);
        for &d in &p.diag_slot {
            vals[d] = -1.0;
        }
        let mut f = Factor::analyse(&p, Ordering::Amd, false).unwrap();
        assert!(f.factorize(&p, &vals).is_err());
    }
}
