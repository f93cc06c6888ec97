//! Sparse Cholesky of the normal matrix (faer), with the symbolic analysis kept while the
//! pattern is unchanged.

use super::sparse::SymmetricPattern;
use super::supernodal::{self, Schedule, Workspace};
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::LltRegularization;
use faer::sparse::linalg::cholesky::{
    CholeskySymbolicParams, LltRef, SymbolicCholesky, SymbolicCholeskyRaw, SymmetricOrdering,
    factorize_symbolic_cholesky,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par, Side};
use rayon::prelude::*;

/// Fill-reducing ordering of the unknowns before factorization.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Ordering {
    /// Both analysed once per layout; nested dissection where its factorization takes at
    /// most [`AUTO_ND_FLOPS`] of AMD's multiply-adds, else AMD.
    #[default]
    Auto,
    /// faer's approximate minimum degree.
    Amd,
    /// METIS nested dissection of what is left once the single-element auxiliaries are
    /// eliminated (see `ordering.rs`).
    NestedDissection,
}

/// Nested dissection must need at most this fraction of AMD's multiply-adds to be chosen by
/// [`Ordering::Auto`]. Measured with `nervi bench`: the 100 × 100 quad dome with
/// equilibrium needs 0.93 of AMD's and factorizes no faster (265 against 230–265 ms); with
/// planarity and fairness 0.51, 75 against 109 ms; the alignment at 2,029 vertices 0.69
/// (disk) and 0.78 (square), 56–58 against 63–66 ms and 45–54 against 49–61 ms. Nested
/// dissection's balanced tree also parallelizes better.
pub const AUTO_ND_FLOPS: f64 = 0.85;

/// A numeric Cholesky factor LLᵀ = P N Pᵀ of the normal matrix.
///
/// A supernodal factor keeps the permuted pattern and, per permuted slot, the slot of N it
/// copies (faer would rebuild PNPᵀ at every factorization), and is factorized by
/// [`super::supernodal`], parallel over the elimination tree. A simplicial one (small
/// systems) is faer's throughout, solves included; supernodal factors are solved on the
/// factor's tree (`Schedule::solve`), with faer's results bit for bit.
pub struct Factor {
    symbolic: SymbolicCholesky<usize>,
    n: usize,
    /// Set for a supernodal factor: [`super::supernodal`] factorizes it.
    permuted: Option<Permuted>,
    values: Vec<f64>,
    mem: MemBuffer,
    par: Par,
}

/// P N Pᵀ of a supernodal factor, in the order the factorization reads it.
struct Permuted {
    pattern: SymmetricPattern,
    /// Per slot of `pattern`, the slot of N it holds.
    gather: Vec<usize>,
    values: Vec<f64>,
    schedule: Schedule,
    workspace: Workspace,
    /// The solve's right-hand side in the factor's order, and its products (see
    /// [`Schedule::solve`]).
    x: Vec<f64>,
    products: Vec<f64>,
}

impl Permuted {
    /// The lower triangle of P N Pᵀ (`inv[old] = new`) and where each slot comes from.
    fn new(
        pattern: &SymmetricPattern,
        inv: &[usize],
        schedule: Schedule,
        workspace: Workspace,
    ) -> Self {
        let n = pattern.n;
        let entries: Vec<(usize, usize)> = (0..n)
            .flat_map(|j| {
                pattern.row_idx[pattern.col_ptr[j]..pattern.col_ptr[j + 1]]
                    .iter()
                    .map(move |&i| (inv[i], inv[j]))
            })
            .collect();
        let (permuted, slot) = SymmetricPattern::from_entries(n, &entries);
        let mut gather = vec![usize::MAX; permuted.nnz()];
        for (k, &s) in slot.iter().enumerate() {
            gather[s] = k;
        }
        Self {
            values: vec![0.0; permuted.nnz()],
            pattern: permuted,
            gather,
            schedule,
            workspace,
            x: vec![0.0; n],
            products: Vec::new(),
        }
    }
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
    /// Symbolic analysis of `pattern` with `ordering`.
    pub fn analyse(
        pattern: &SymmetricPattern,
        ordering: Ordering,
        parallel: bool,
    ) -> Result<Self, String> {
        Self::analyse_with_locals(pattern, ordering, parallel, None)
    }

    /// As [`Factor::analyse`]; `local` marks unknowns that are auxiliaries of one mesh element
    /// (see [`super::ordering::local_first`]), which nested dissection orders first.
    pub fn analyse_with_locals(
        pattern: &SymmetricPattern,
        ordering: Ordering,
        parallel: bool,
        local: Option<&[bool]>,
    ) -> Result<Self, String> {
        if ordering == Ordering::Auto {
            // Side by side: METIS costs about as much as AMD's analysis, and mostly loses.
            let (amd, nd) = rayon::join(
                || Self::analyse_with_locals(pattern, Ordering::Amd, parallel, None),
                || Self::analyse_with_locals(pattern, Ordering::NestedDissection, parallel, local),
            );
            let amd = amd?;
            return match nd {
                Ok(nd) if nd.flops() <= AUTO_ND_FLOPS * amd.flops() => Ok(nd),
                _ => Ok(amd),
            };
        }
        let n = pattern.n;
        let perm;
        let ord = match ordering {
            Ordering::Amd | Ordering::Auto => SymmetricOrdering::Amd,
            Ordering::NestedDissection => {
                let none = vec![false; n];
                perm = super::ordering::local_first(pattern, local.unwrap_or(&none))?;
                SymmetricOrdering::Custom(faer::perm::PermRef::new_checked(&perm.0, &perm.1, n))
            }
        };
        let par = par(parallel);
        // SAFETY-free: the pattern is built sorted, in bounds and without duplicates.
        let sym =
            SymbolicSparseColMatRef::new_checked(n, n, &pattern.col_ptr, None, &pattern.row_idx);
        let symbolic =
            factorize_symbolic_cholesky(sym, Side::Lower, ord, CholeskySymbolicParams::default())
                .map_err(|e| format!("symbolic Cholesky failed: {e:?}"))?;
        // Supernodal factors are factorized here, on the matrix permuted by a precomputed
        // gather; simplicial ones (small systems) by faer, which permutes at each call (a
        // negligible copy there, and their results stay as they were, bit for bit).
        let permuted = match (symbolic.raw(), symbolic.perm()) {
            (SymbolicCholeskyRaw::Supernodal(s), Some(perm)) => {
                let threads = if parallel {
                    rayon::current_num_threads()
                } else {
                    1
                };
                let schedule = Schedule::new(s, threads);
                let workspace = schedule.workspace(n, threads)?;
                Some(Permuted::new(pattern, perm.arrays().1, schedule, workspace))
            }
            _ => None,
        };
        let scratch = symbolic
            .factorize_numeric_llt_scratch::<f64>(par, Default::default())
            .or(symbolic.solve_in_place_scratch::<f64>(1, par));
        let mem = MemBuffer::try_new(scratch).map_err(|_| "out of memory for Cholesky scratch")?;
        let values = vec![0.0; symbolic.len_val()];
        Ok(Self {
            symbolic,
            n,
            permuted,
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
            SymbolicCholeskyRaw::Supernodal(s) => {
                (0..s.n_supernodes()).map(|k| supernodal::work(s, k)).sum()
            }
        }
    }

    /// Factorizes the matrix whose lower triangle on `pattern` (the analysed one) is `matrix`.
    pub fn factorize(
        &mut self,
        pattern: &SymmetricPattern,
        matrix: &[f64],
    ) -> Result<(), NotPositiveDefinite> {
        assert_eq!(pattern.nnz(), matrix.len());
        assert_eq!(pattern.n, self.n, "not the analysed pattern");
        let (Some(p), SymbolicCholeskyRaw::Supernodal(s)) =
            (&mut self.permuted, self.symbolic.raw())
        else {
            let sym = SymbolicSparseColMatRef::new_checked(
                self.n,
                self.n,
                &pattern.col_ptr,
                None,
                &pattern.row_idx,
            );
            return self
                .symbolic
                .factorize_numeric_llt::<f64>(
                    &mut self.values,
                    SparseColMatRef::new(sym, matrix),
                    Side::Lower,
                    LltRegularization::default(),
                    self.par,
                    MemStack::new(&mut self.mem),
                    Default::default(),
                )
                .map(|_| ())
                .map_err(|_| NotPositiveDefinite);
        };
        let gather = &p.gather;
        p.values
            .par_chunks_mut(1 << 14)
            .enumerate()
            .for_each(|(c, out)| {
                for (k, v) in out.iter_mut().enumerate() {
                    let from = gather[(c << 14) + k];
                    *v = if from == usize::MAX {
                        0.0
                    } else {
                        matrix[from]
                    };
                }
            });
        let a = (
            &p.pattern.col_ptr[..],
            &p.pattern.row_idx[..],
            &p.values[..],
        );
        p.schedule
            .factorize(s, a, &mut self.values, &p.workspace)
            .map_err(|_| NotPositiveDefinite)
    }

    /// Overwrites `rhs` with N⁻¹ rhs.
    pub fn solve_in_place(&mut self, rhs: &mut [f64]) {
        let n = rhs.len();
        assert_eq!(n, self.n);
        if let (Some(p), SymbolicCholeskyRaw::Supernodal(s), Some(perm)) = (
            &mut self.permuted,
            self.symbolic.raw(),
            self.symbolic.perm(),
        ) {
            let (fwd, inv) = perm.arrays();
            for (x, &from) in p.x.iter_mut().zip(fwd) {
                *x = rhs[from];
            }
            p.schedule
                .solve(s, &self.values, &mut p.x, &mut p.products, &p.workspace);
            for (r, &to) in rhs.iter_mut().zip(inv) {
                *r = p.x[to];
            }
            return;
        }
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

    /// Factorizes, solves N y = b and returns y with the largest entry of |N y − b|.
    fn solve_and_residual(
        f: &mut Factor,
        p: &NormalPattern,
        vals: &[f64],
        b: &[f64],
    ) -> (Vec<f64>, f64) {
        f.factorize(p, vals).unwrap();
        let mut y = b.to_vec();
        f.solve_in_place(&mut y);
        let mut ny = vec![0.0; y.len()];
        p.mul(vals, &y, &mut ny);
        let err = ny
            .iter()
            .zip(b)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        (y, err)
    }

    #[test]
    fn cholesky_solves_the_chain_with_every_ordering() {
        for ordering in [Ordering::Auto, Ordering::Amd, Ordering::NestedDissection] {
            let (p, vals, b) = chain(200);
            let mut f = Factor::analyse(&p, ordering, true).unwrap();
            let (y, err) = solve_and_residual(&mut f, &p, &vals, &b);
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

    /// Rows over an m × m grid of nodes with two unknowns each, every row spanning a node's
    /// 3 × 3 neighbourhood with pseudo-random weights: supernodal, with a wide top separator.
    fn grid_rows(m: usize) -> (NormalPattern, Vec<f64>, Vec<f64>) {
        let mut rows = RowPattern::default();
        let mut w = Vec::new();
        let mut seed = 12345u64;
        let mut next = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64) - 0.5
        };
        for j in 0..m {
            for i in 0..m {
                for k in 0..2 {
                    for dj in -1i64..=1 {
                        for di in -1i64..=1 {
                            let (a, b) = (i as i64 + di, j as i64 + dj);
                            if a < 0 || b < 0 || a >= m as i64 || b >= m as i64 {
                                continue;
                            }
                            let node = (a as usize + b as usize * m) as u32;
                            rows.cols.extend([2 * node, 2 * node + 1]);
                            w.extend([next(), next()]);
                        }
                    }
                    let last = w.len() - 2 + k;
                    w[last] += 4.0;
                    rows.ends.push(rows.cols.len() as u32);
                }
            }
        }
        let n = 2 * m * m;
        let p = NormalPattern::new(n, &rows);
        let mut vals = vec![0.0; p.nnz()];
        p.fill_matrix(&w, 1e-3, &mut vals);
        let b: Vec<f64> = (0..n).map(|_| next()).collect();
        (p, vals, b)
    }

    #[test]
    fn parallel_supernodal_factor_solves_and_matches_the_sequential_one_bit_for_bit() {
        // Large enough for faer's parallel dense kernels in the top supernodes (at 40 × 40
        // nodes a parallel solve that split its sums by thread still passed).
        let (p, vals, b) = grid_rows(150);
        let mut solutions = Vec::new();
        for parallel in [true, false] {
            let mut f = Factor::analyse(&p, Ordering::NestedDissection, parallel).unwrap();
            assert!(
                matches!(f.symbolic.raw(), SymbolicCholeskyRaw::Supernodal(_)),
                "the test needs a supernodal factor"
            );
            let schedule = &f.permuted.as_ref().unwrap().schedule;
            if parallel && rayon::current_num_threads() > 1 {
                assert!(schedule.split(), "the tree is cut into subtrees");
            }
            let (y, err) = solve_and_residual(&mut f, &p, &vals, &b);
            assert!(err < 1e-10, "parallel {parallel}: residual {err}");
            // The tree-parallel solve gives faer's own sequential supernodal solve, bit for bit.
            let mut by_faer = b.clone();
            LltRef::new(&f.symbolic, &f.values).solve_in_place_with_conj(
                Conj::No,
                MatMut::from_column_major_slice_mut(&mut by_faer, p.n, 1),
                Par::Seq,
                MemStack::new(&mut f.mem),
            );
            assert_eq!(y, by_faer, "parallel {parallel}");
            solutions.push((y, f.values.clone()));
        }
        assert!(solutions[0].1 == solutions[1].1, "the factors differ");
        assert!(solutions[0].0 == solutions[1].0, "the solutions differ");
    }

    #[test]
    fn indefinite_supernodal_matrix_is_reported() {
        let (p, mut vals, _) = grid_rows(30);
        let d = p.diag_slot[p.n / 2];
        vals[d] = -1e3;
        let mut f = Factor::analyse(&p, Ordering::Amd, true).unwrap();
        assert!(matches!(
            f.symbolic.raw(),
            SymbolicCholeskyRaw::Supernodal(_)
        ));
        assert!(f.factorize(&p, &vals).is_err());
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
