//! The numeric supernodal Cholesky factorization LLᵀ = A over faer's symbolic analysis, with
//! the elimination tree's independent subtrees factorized in parallel.
//!
//! faer's own numeric factorization (left-looking, like this one) walks the supernodes one
//! after the other and parallelizes only inside the dense kernels, which are small below the
//! top separators: on the 2-core alignment bench the second core sat idle through most of it.
//! Here the tree is cut into disjoint subtrees of similar work, factorized side by side
//! (sequential kernels); each supernode above the cut starts as soon as its children are
//! done, with parallel updates and kernels. The values are laid out exactly as faer's. The
//! triangular solves walk the same tree (see [`Schedule::solve`]) and give faer's own solve,
//! bit for bit.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::{
    LltRegularization, cholesky_in_place, cholesky_in_place_scratch,
};
use faer::linalg::matmul::matmul_with_conj;
use faer::linalg::triangular_solve::{
    solve_lower_triangular_in_place_with_conj, solve_upper_triangular_in_place_with_conj,
};
use faer::sparse::linalg::cholesky::supernodal::SymbolicSupernodalCholesky;
use faer::{Accum, Conj, MatMut, MatRef, Par};
use rayon::prelude::*;
use std::sync::Mutex;

/// Below this many multiply-adds a descendant's update is a plain loop (faer's matmul costs
/// more to set up than it saves on the many tiny blocks low in the tree).
const SMALL_UPDATE: usize = 4096;

/// Fewest columns per range when a supernode's updates are split over threads, and most
/// ranges.
const MIN_CHUNK_COLS: usize = 16;
const CHUNKS: usize = 8;

/// The order of work: disjoint subtrees, then the supernodes above them.
pub(crate) struct Schedule {
    /// Per supernode s, the supernodes d < s whose pattern has a row in s's columns, each
    /// with the position of the first such row in d's pattern and their number.
    updates_ptr: Vec<usize>,
    updates: Vec<Update>,
    /// Disjoint subtrees (supernodes ascending).
    subtrees: Vec<Vec<u32>>,
    /// Supernodes above the subtrees.
    top: Vec<TopNode>,
    /// The tree's roots, largest work first.
    roots: Vec<Task>,
    /// Per supernode, where its product L_bot·x_top starts in the forward solve's buffer.
    product_ptr: Vec<usize>,
    /// Largest number of columns of a supernode and of rows of an update block.
    max_cols: usize,
    max_update: usize,
}

/// Descendant d updates s through the rows `first..first + count` of d's pattern (those in
/// s's columns) and the rows below them.
#[derive(Clone, Copy)]
struct Update {
    d: u32,
    first: u32,
    count: u32,
}

/// A unit of work: a supernode above the cut (index into `top`), which waits for its
/// children, or a whole subtree (index into `subtrees`), factorized by one thread.
#[derive(Clone, Copy)]
enum Task {
    Top(u32),
    Subtree(u32),
}

/// A supernode above the cut and its children, largest work first.
struct TopNode {
    s: u32,
    children: Vec<Task>,
}

/// Columns `cols` of supernode s, `ls`, to be updated by s's descendants.
struct UpdateJob<'a> {
    sym: &'a SymbolicSupernodalCholesky<usize>,
    s: usize,
    cols: std::ops::Range<usize>,
    ls: &'a mut [f64],
    shared: &'a SharedValues,
}

/// Buffers of the factorizations, kept between them: a free list, as a thread waiting inside
/// a parallel update of a top supernode may take up another task meanwhile.
pub(crate) struct Workspace {
    free: Mutex<Vec<Scratch>>,
    parallel: bool,
    n: usize,
    max_cols: usize,
    max_update: usize,
}

/// Per-thread buffers: row positions inside the current supernode, an update block.
struct Scratch {
    local_row: Vec<usize>,
    rows: Vec<usize>,
    block: Vec<f64>,
    mem: MemBuffer,
}

/// Values shared by the tasks (the factor; the solve's x and products). Each supernode's
/// slice is written by the one task that owns it and read by its ancestors only after that
/// task has finished (backward solve: by its descendants, after it).
struct SharedValues {
    ptr: *mut f64,
    len: usize,
}
// SAFETY: access follows the ownership rule above; see `slice_mut` and `slice`.
unsafe impl Sync for SharedValues {}

impl Workspace {
    fn new_scratch(&self) -> Result<Scratch, String> {
        let req =
            cholesky_in_place_scratch::<f64>(self.max_cols, Par::rayon(0), Default::default());
        Ok(Scratch {
            local_row: vec![usize::MAX; self.n],
            rows: Vec::with_capacity(self.max_update + self.max_cols),
            block: Vec::new(),
            mem: MemBuffer::try_new(req).map_err(|_| "out of memory for Cholesky scratch")?,
        })
    }

    /// Runs `f` on a free set of buffers (returned clean: `local_row` all unset).
    fn with<T>(&self, f: impl FnOnce(&mut Scratch) -> Result<T, String>) -> Result<T, String> {
        let taken = self.free.lock().expect("scratch list").pop();
        let mut scratch = match taken {
            Some(s) => s,
            None => self.new_scratch()?,
        };
        let out = f(&mut scratch);
        self.free.lock().expect("scratch list").push(scratch);
        out
    }
}

/// What is done at one supernode: given the scratch pool when the supernode is above the
/// cut (its work may then run on all threads).
type Visit<'a> = dyn Fn(usize, Option<&Workspace>, &mut Scratch) -> Result<(), String> + Sync + 'a;

impl Schedule {
    /// Visits every supernode: a subtree sequentially on one thread, the subtrees and the
    /// children of a top supernode in parallel; `up`: children before parents (else parents
    /// first).
    fn walk(&self, ws: &Workspace, up: bool, visit: &Visit) -> Result<(), String> {
        if !ws.parallel {
            return self
                .roots
                .iter()
                .try_for_each(|&t| self.task(t, ws, up, visit));
        }
        self.roots
            .par_iter()
            .with_max_len(1)
            .try_for_each(|&t| self.task(t, ws, up, visit))
    }

    fn task(&self, task: Task, ws: &Workspace, up: bool, visit: &Visit) -> Result<(), String> {
        match task {
            Task::Subtree(k) => ws.with(|scratch| {
                let members = &self.subtrees[k as usize];
                if up {
                    members
                        .iter()
                        .try_for_each(|&s| visit(s as usize, None, scratch))
                } else {
                    members
                        .iter()
                        .rev()
                        .try_for_each(|&s| visit(s as usize, None, scratch))
                }
            }),
            Task::Top(k) => {
                let node = &self.top[k as usize];
                let this = || ws.with(|scratch| visit(node.s as usize, Some(ws), scratch));
                if !up {
                    this()?;
                }
                node.children
                    .par_iter()
                    .with_max_len(1)
                    .try_for_each(|&c| self.task(c, ws, up, visit))?;
                if up { this() } else { Ok(()) }
            }
        }
    }
}

impl SharedValues {
    /// SAFETY: the range belongs to a supernode that no other thread reads or writes now.
    #[allow(clippy::mut_from_ref)] // the ownership rule above stands in for the borrow
    unsafe fn slice_mut(&self, range: std::ops::Range<usize>) -> &mut [f64] {
        assert!(range.start <= range.end && range.end <= self.len);
        unsafe { std::slice::from_raw_parts_mut(self.ptr.add(range.start), range.len()) }
    }
    /// SAFETY: the range belongs to a finished supernode (no thread writes it any more).
    unsafe fn slice(&self, range: std::ops::Range<usize>) -> &[f64] {
        assert!(range.start <= range.end && range.end <= self.len);
        unsafe { std::slice::from_raw_parts(self.ptr.add(range.start), range.len()) }
    }
}

/// The factorization's dense kernels at a supernode: all threads above the cut (given the
/// scratch pool), one inside a subtree. (faer's parallel Cholesky and triangular solve give
/// the sequential bits there; the solve's kernels do not, so it keeps them sequential.)
fn kernel_par(pool: Option<&Workspace>) -> Par {
    if pool.is_some() {
        Par::rayon(0)
    } else {
        Par::Seq
    }
}

/// Multiply-adds of supernode s: k columns over r rows below them, Σᵢ₌₁..ₖ (i + r)².
pub(crate) fn work(sym: &SymbolicSupernodalCholesky<usize>, s: usize) -> f64 {
    let c = (sym.supernode_end()[s] - sym.supernode_begin()[s]) as f64;
    let r = sym.supernode(s).pattern().len() as f64;
    c * (c + 1.0) * (2.0 * c + 1.0) / 6.0 + r * c * (c + 1.0) + r * r * c
}

/// Bounds of the column ranges of a supernode whose updates are computed separately: about
/// equal work (column j updates s_nrows − j rows), at least [`MIN_CHUNK_COLS`] columns each,
/// at most [`CHUNKS`].
fn column_ranges(s_nrows: usize, s_ncols: usize) -> Vec<usize> {
    let chunks = CHUNKS.min(s_ncols / MIN_CHUNK_COLS).max(1);
    let total = (s_nrows * s_ncols) as f64 - (s_ncols * s_ncols) as f64 / 2.0;
    let mut bounds = vec![0];
    let mut acc = 0.0;
    for j in 0..s_ncols {
        acc += (s_nrows - j) as f64;
        if acc >= total * bounds.len() as f64 / chunks as f64 && j + 1 < s_ncols {
            bounds.push(j + 1);
        }
    }
    bounds.push(s_ncols);
    bounds.dedup();
    bounds
}

impl Schedule {
    /// Cuts the tree into at least 4 subtrees per thread, none above 1/(4·threads) of the
    /// work, where the tree allows.
    pub fn new(sym: &SymbolicSupernodalCholesky<usize>, threads: usize) -> Self {
        let ns = sym.n_supernodes();
        let n = sym.nrows();
        let mut supernode_of = vec![0u32; n];
        for s in 0..ns {
            supernode_of[sym.supernode_begin()[s]..sym.supernode_end()[s]].fill(s as u32);
        }
        // Descendant lists (row-major structure of the supernodal factor) and the tree.
        let mut lists: Vec<Vec<Update>> = vec![Vec::new(); ns];
        let mut parent = vec![u32::MAX; ns];
        let mut max_update = 0;
        for (d, parent) in parent.iter_mut().enumerate() {
            let pattern = sym.supernode(d).pattern();
            if let Some(&first) = pattern.first() {
                *parent = supernode_of[first];
            }
            let mut last = u32::MAX;
            for (k, &row) in pattern.iter().enumerate() {
                let s = supernode_of[row];
                if s != last {
                    lists[s as usize].push(Update {
                        d: d as u32,
                        first: k as u32,
                        count: 0,
                    });
                    last = s;
                }
                lists[s as usize].last_mut().expect("just pushed").count += 1;
            }
            max_update = max_update.max(pattern.len());
        }
        let mut updates_ptr = vec![0];
        let mut updates = Vec::new();
        for l in &lists {
            updates.extend_from_slice(l);
            updates_ptr.push(updates.len());
        }
        let mut children: Vec<Vec<u32>> = vec![Vec::new(); ns];
        let mut subtree_work: Vec<f64> = (0..ns).map(|s| work(sym, s)).collect();
        for s in 0..ns {
            if parent[s] != u32::MAX {
                children[parent[s] as usize].push(s as u32);
                subtree_work[parent[s] as usize] += subtree_work[s]; // parents come later
            }
        }
        let total: f64 = (0..ns)
            .filter(|&s| parent[s] == u32::MAX)
            .map(|s| subtree_work[s])
            .sum();
        let threads = threads.max(1);
        let limit = total / (4 * threads) as f64;
        let mut roots: Vec<u32> = (0..ns as u32)
            .filter(|&s| parent[s as usize] == u32::MAX)
            .collect();
        let mut top = Vec::new();
        if threads > 1 {
            // Split the largest subtree until all are small enough and there are enough.
            while let Some((k, &largest)) = roots
                .iter()
                .enumerate()
                .max_by(|a, b| subtree_work[*a.1 as usize].total_cmp(&subtree_work[*b.1 as usize]))
            {
                let enough = roots.len() >= 4 * threads;
                if subtree_work[largest as usize] <= limit && enough {
                    break;
                }
                if children[largest as usize].is_empty() {
                    break;
                }
                roots.swap_remove(k);
                top.push(largest);
                roots.extend_from_slice(&children[largest as usize]);
            }
        }
        let by_work =
            |a: &u32, b: &u32| subtree_work[*b as usize].total_cmp(&subtree_work[*a as usize]);
        roots.sort_unstable_by(by_work);
        top.sort_unstable();
        let mut task_of = vec![None; ns];
        for (k, &r) in roots.iter().enumerate() {
            task_of[r as usize] = Some(Task::Subtree(k as u32));
        }
        for (k, &t) in top.iter().enumerate() {
            task_of[t as usize] = Some(Task::Top(k as u32));
        }
        let tasks = |list: &[u32]| -> Vec<Task> {
            let mut list = list.to_vec();
            list.sort_unstable_by(by_work);
            list.iter()
                .map(|&c| task_of[c as usize].expect("a child of a top supernode is a task"))
                .collect()
        };
        let forest: Vec<u32> = (0..ns as u32)
            .filter(|&s| parent[s as usize] == u32::MAX)
            .collect();
        let top_nodes = top
            .iter()
            .map(|&t| TopNode {
                s: t,
                children: tasks(&children[t as usize]),
            })
            .collect();
        let subtrees = roots
            .iter()
            .map(|&r| {
                let mut members = vec![r];
                let mut k = 0;
                while k < members.len() {
                    members.extend_from_slice(&children[members[k] as usize]);
                    k += 1;
                }
                members.sort_unstable();
                members
            })
            .collect();
        let max_cols = (0..ns)
            .map(|s| sym.supernode_end()[s] - sym.supernode_begin()[s])
            .max()
            .unwrap_or(0);
        Self {
            updates_ptr,
            updates,
            subtrees,
            top: top_nodes,
            roots: tasks(&forest),
            product_ptr: std::iter::once(0)
                .chain((0..ns).scan(0, |acc, s| {
                    *acc += sym.supernode(s).pattern().len();
                    Some(*acc)
                }))
                .collect(),
            max_cols,
            max_update,
        }
    }

    /// Whether the tree was cut (some supernodes wait for parallel subtrees).
    #[cfg(test)]
    pub fn split(&self) -> bool {
        !self.top.is_empty() && self.subtrees.len() > 1
    }

    /// Buffers for `threads` threads (1: sequential) on an n × n matrix: one set per thread
    /// and one for the caller to begin with; more are made if the tasks ever need them.
    pub fn workspace(&self, n: usize, threads: usize) -> Result<Workspace, String> {
        let ws = Workspace {
            free: Mutex::new(Vec::new()),
            parallel: threads > 1,
            n,
            max_cols: self.max_cols,
            max_update: self.max_update,
        };
        let sets = if threads > 1 { threads + 1 } else { 1 };
        let sets = (0..sets)
            .map(|_| ws.new_scratch())
            .collect::<Result<_, _>>()?;
        *ws.free.lock().expect("scratch list") = sets;
        Ok(ws)
    }

    /// Factorizes the matrix whose lower triangle (CSC, sorted rows, in the factor's order)
    /// is `a` = (col_ptr, row_idx, values), into faer's supernodal layout `l`. `Err` names a
    /// supernode whose pivot is not positive.
    pub fn factorize(
        &self,
        sym: &SymbolicSupernodalCholesky<usize>,
        a: (&[usize], &[usize], &[f64]),
        l: &mut [f64],
        workspace: &Workspace,
    ) -> Result<(), String> {
        assert_eq!(l.len(), sym.len_val());
        let shared = SharedValues {
            ptr: l.as_mut_ptr(),
            len: l.len(),
        };
        self.walk(workspace, true, &|s, pool, scratch| {
            self.supernode(sym, s, a, &shared, pool, scratch)
        })
    }

    /// Solves L Lᵀ x = b in place, `x` in the factor's order, for the factor `l` of
    /// [`Schedule::factorize`]. The kernel calls, and the order in which each entry receives
    /// its terms, are those of faer's supernodal solve (the same bits), but the tree's
    /// subtrees run in parallel: forward, a supernode first subtracts its descendants'
    /// products (in ascending order, as faer's loop applies them) and leaves its own in
    /// `products`; backward, parents go first. The dense kernels stay sequential even above
    /// the cut: faer's parallel triangular solve and matrix–vector product split their sums
    /// by thread, and the solution (so every trajectory) would then depend on the number of
    /// cores; for one right-hand side they gain little.
    pub fn solve(
        &self,
        sym: &SymbolicSupernodalCholesky<usize>,
        l: &[f64],
        x: &mut [f64],
        products: &mut Vec<f64>,
        workspace: &Workspace,
    ) {
        assert_eq!(l.len(), sym.len_val());
        assert_eq!(x.len(), sym.nrows());
        products.resize(self.product_ptr[sym.n_supernodes()], 0.0);
        let vptr = sym.col_ptr_for_val();
        let shared_x = SharedValues {
            ptr: x.as_mut_ptr(),
            len: x.len(),
        };
        let shared_p = SharedValues {
            ptr: products.as_mut_ptr(),
            len: products.len(),
        };
        let blocks = |s: usize| {
            let (start, end) = (sym.supernode_begin()[s], sym.supernode_end()[s]);
            let pattern = sym.supernode(s).pattern();
            let lmat = MatRef::from_column_major_slice(
                &l[vptr[s]..vptr[s + 1]],
                end - start + pattern.len(),
                end - start,
            );
            let (top, bot) = lmat.split_at_row(end - start);
            (start..end, pattern, top, bot)
        };
        let forward: &Visit = &|s, _, _| {
            let (cols, pattern, top, bot) = blocks(s);
            // SAFETY: s's entries of x and of the products are s's alone; the descendants'
            // products are finished.
            let xs = unsafe { shared_x.slice_mut(cols.clone()) };
            for u in &self.updates[self.updates_ptr[s]..self.updates_ptr[s + 1]] {
                let d = u.d as usize;
                let d_pattern = sym.supernode(d).pattern();
                let pd = unsafe { shared_p.slice(self.product_ptr[d]..self.product_ptr[d + 1]) };
                for idx in u.first as usize..(u.first + u.count) as usize {
                    xs[d_pattern[idx] - cols.start] -= pd[idx];
                }
            }
            let mut xs = MatMut::from_column_major_slice_mut(xs, cols.len(), 1);
            solve_lower_triangular_in_place_with_conj(top, Conj::No, xs.as_mut(), Par::Seq);
            let ps = unsafe { shared_p.slice_mut(self.product_ptr[s]..self.product_ptr[s + 1]) };
            matmul_with_conj(
                MatMut::from_column_major_slice_mut(ps, pattern.len(), 1),
                Accum::Replace,
                bot,
                Conj::No,
                xs.as_ref(),
                Conj::No,
                1.0,
                Par::Seq,
            );
            Ok(())
        };
        let backward: &Visit = &|s, _, scratch| {
            let (cols, pattern, top, bot) = blocks(s);
            // SAFETY: the rows of s's pattern belong to its ancestors, finished before it.
            scratch.block.clear();
            scratch.block.extend(
                pattern
                    .iter()
                    .map(|&i| unsafe { shared_x.slice(i..i + 1)[0] }),
            );
            // SAFETY: s's entries of x are s's alone.
            let xs = unsafe { shared_x.slice_mut(cols.clone()) };
            let mut xs = MatMut::from_column_major_slice_mut(xs, cols.len(), 1);
            matmul_with_conj(
                xs.as_mut(),
                Accum::Add,
                bot.transpose(),
                Conj::Yes,
                MatRef::from_column_major_slice(&scratch.block, pattern.len(), 1),
                Conj::No,
                -1.0,
                Par::Seq,
            );
            solve_upper_triangular_in_place_with_conj(
                top.transpose(),
                Conj::Yes,
                xs.as_mut(),
                Par::Seq,
            );
            Ok(())
        };
        let done = self
            .walk(workspace, true, forward)
            .and_then(|_| self.walk(workspace, false, backward));
        // The visits cannot fail; only a new scratch set can, out of memory (as any allocation).
        done.expect("out of memory for the solve's scratch");
    }

    /// Assembles, updates and factorizes supernode `s` (its descendants are done). Given the
    /// scratch pool (a supernode above the subtrees, several threads), the updates run in
    /// parallel over ranges of its columns and the dense kernels on all threads.
    fn supernode(
        &self,
        sym: &SymbolicSupernodalCholesky<usize>,
        s: usize,
        (a_ptr, a_rows, a_vals): (&[usize], &[usize], &[f64]),
        shared: &SharedValues,
        pool: Option<&Workspace>,
        scratch: &mut Scratch,
    ) -> Result<(), String> {
        let vptr = sym.col_ptr_for_val();
        let (s_start, s_end) = (sym.supernode_begin()[s], sym.supernode_end()[s]);
        let s_pattern = sym.supernode(s).pattern();
        let s_ncols = s_end - s_start;
        let s_nrows = s_ncols + s_pattern.len();
        for (k, &row) in s_pattern.iter().enumerate() {
            scratch.local_row[row] = s_ncols + k;
        }
        // SAFETY: s is owned by this task; nothing else touches it until it returns.
        let ls = unsafe { shared.slice_mut(vptr[s]..vptr[s + 1]) };
        ls.fill(0.0);
        for j in s_start..s_end {
            let col = (j - s_start) * s_nrows;
            for k in a_ptr[j]..a_ptr[j + 1] {
                let i = a_rows[k];
                if i < j {
                    continue;
                }
                let r = if i < s_end {
                    i - s_start
                } else {
                    scratch.local_row[i]
                };
                ls[col + r] += a_vals[k];
            }
        }
        // The column ranges depend on s alone, so the arithmetic (and the factor, bit for
        // bit) is the same whatever the number of threads.
        let bounds = column_ranges(s_nrows, s_ncols);
        let mut jobs = Vec::with_capacity(bounds.len());
        let mut rest = &mut *ls;
        for w in bounds.windows(2) {
            let (head, tail) = rest.split_at_mut((w[1] - w[0]) * s_nrows);
            jobs.push(UpdateJob {
                sym,
                s,
                cols: w[0]..w[1],
                ls: head,
                shared,
            });
            rest = tail;
        }
        let par = kernel_par(pool);
        if let (Some(pool), true) = (pool, jobs.len() > 1) {
            jobs.into_par_iter().try_for_each(|job| {
                pool.with(|local| {
                    for (k, &row) in s_pattern.iter().enumerate() {
                        local.local_row[row] = s_ncols + k;
                    }
                    self.update(job, local);
                    for &row in s_pattern {
                        local.local_row[row] = usize::MAX;
                    }
                    Ok(())
                })
            })?;
        } else {
            for job in jobs {
                self.update(job, scratch);
            }
        }
        for &row in s_pattern {
            scratch.local_row[row] = usize::MAX;
        }
        // SAFETY: as above; the update's borrows have ended.
        let ls = unsafe { shared.slice_mut(vptr[s]..vptr[s + 1]) };
        let lmat = MatMut::from_column_major_slice_mut(ls, s_nrows, s_ncols);
        let (mut l_top, l_bot) = lmat.split_at_row_mut(s_ncols);
        cholesky_in_place(
            l_top.as_mut(),
            LltRegularization::default(),
            par,
            MemStack::new(&mut scratch.mem),
            Default::default(),
        )
        .map_err(|_| format!("pivot of supernode {s} not positive"))?;
        faer::linalg::triangular_solve::solve_lower_triangular_in_place(
            l_top.as_ref(),
            l_bot.transpose_mut(),
            par,
        );
        Ok(())
    }

    /// Subtracts from columns `cols` of supernode s (`ls`, those columns only) the updates of
    /// its descendants. `scratch.local_row` holds s's row positions.
    fn update(&self, job: UpdateJob, scratch: &mut Scratch) {
        // The loops below are plain element-wise arithmetic (no fused multiply-add), so the
        // AVX2 build computes the same bits with twice the vector width.
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2.
            unsafe { self.update_avx2(job, scratch) };
            return;
        }
        self.update_with(job, scratch);
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn update_avx2(&self, job: UpdateJob, scratch: &mut Scratch) {
        self.update_with(job, scratch);
    }

    #[inline(always)]
    fn update_with(&self, job: UpdateJob, scratch: &mut Scratch) {
        let UpdateJob {
            sym,
            s,
            cols,
            ls,
            shared,
        } = job;
        let vptr = sym.col_ptr_for_val();
        let (s_start, s_end) = (sym.supernode_begin()[s], sym.supernode_end()[s]);
        let s_ncols = s_end - s_start;
        let s_nrows = s_ncols + sym.supernode(s).pattern().len();
        let whole = cols.start == 0 && cols.end == s_ncols;
        let (c_start, c_end) = (s_start + cols.start, s_start + cols.end);
        for u in &self.updates[self.updates_ptr[s]..self.updates_ptr[s + 1]] {
            let d = u.d as usize;
            let d_pattern = sym.supernode(d).pattern();
            let (first, mid) = if whole {
                (u.first as usize, u.count as usize)
            } else {
                let inside = &d_pattern[u.first as usize..(u.first + u.count) as usize];
                let a = inside.partition_point(|&r| r < c_start);
                let b = inside.partition_point(|&r| r < c_end);
                (u.first as usize + a, b - a)
            };
            if mid == 0 {
                continue;
            }
            let d_ncols = sym.supernode_end()[d] - sym.supernode_begin()[d];
            let d_nrows = d_ncols + d_pattern.len();
            let m = d_pattern.len() - first;
            // SAFETY: d is a descendant of s, finished before s started.
            let ld = unsafe { shared.slice(vptr[d]..vptr[d + 1]) };
            scratch.rows.clear();
            scratch.rows.extend(d_pattern[first..].iter().map(|&r| {
                if r < s_end {
                    r - s_start
                } else {
                    scratch.local_row[r]
                }
            }));
            // block = L_d[rows from c_start] · L_d[rows in cols]ᵀ, m × mid, column-major.
            scratch.block.clear();
            scratch.block.resize(m * mid, 0.0);
            let top = d_ncols + first;
            if m * mid * d_ncols <= SMALL_UPDATE {
                for k in 0..d_ncols {
                    let col = &ld[k * d_nrows + top..k * d_nrows + top + m];
                    for jj in 0..mid {
                        let ljk = col[jj];
                        let out = &mut scratch.block[jj * m..(jj + 1) * m];
                        for (o, &c) in out[jj..].iter_mut().zip(&col[jj..]) {
                            *o += c * ljk;
                        }
                    }
                }
            } else {
                let ld = MatRef::from_column_major_slice(ld, d_nrows, d_ncols);
                faer::linalg::matmul::matmul(
                    MatMut::from_column_major_slice_mut(&mut scratch.block, m, mid),
                    Accum::Replace,
                    ld.subrows(top, m),
                    ld.subrows(top, mid).transpose(),
                    1.0,
                    Par::Seq,
                );
            }
            let rows = &scratch.rows[..m];
            for jj in 0..mid {
                // Column rows[jj] of s, within `cols`; rows below it in the same column.
                let column = &mut ls[(rows[jj] - cols.start) * s_nrows..][..s_nrows];
                let block = &scratch.block[jj * m + jj..(jj + 1) * m];
                for (&r, &b) in rows[jj..].iter().zip(block) {
                    column[r] -= b;
                }
            }
        }
    }
}
