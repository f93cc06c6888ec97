//! Nested-dissection ordering of the normal matrix's graph by METIS (`METIS_NodeND`), the
//! alternative to faer's AMD. Single-element auxiliaries (see `local_first`) are eliminated
//! first and METIS orders what they leave.
//!
//! The unknowns of one mesh element (x, y, z of a vertex, a face normal) have identical
//! neighbourhoods, so they are first merged into supervariables; METIS orders the quotient
//! graph (weighted by the members) and each element's unknowns stay together.

use super::sparse::SymmetricPattern;

/// A graph in CSR form with node weights.
struct Graph {
    ptr: Vec<usize>,
    adj: Vec<usize>,
    weight: Vec<usize>,
}

impl Graph {
    fn n(&self) -> usize {
        self.weight.len()
    }
    fn nbrs(&self, v: usize) -> &[usize] {
        &self.adj[self.ptr[v]..self.ptr[v + 1]]
    }
}

/// Symmetric adjacency (sorted, without the diagonal) of the lower-triangular pattern.
fn adjacency(p: &SymmetricPattern) -> Graph {
    let n = p.n;
    let mut ptr = vec![0usize; n + 1];
    for j in 0..n {
        for &i in &p.row_idx[p.col_ptr[j]..p.col_ptr[j + 1]] {
            if i != j {
                ptr[i + 1] += 1;
                ptr[j + 1] += 1;
            }
        }
    }
    for k in 0..n {
        ptr[k + 1] += ptr[k];
    }
    let mut fill = ptr.clone();
    let mut adj = vec![0usize; ptr[n]];
    for j in 0..n {
        for &i in &p.row_idx[p.col_ptr[j]..p.col_ptr[j + 1]] {
            if i != j {
                adj[fill[i]] = j;
                fill[i] += 1;
                adj[fill[j]] = i;
                fill[j] += 1;
            }
        }
    }
    for v in 0..n {
        adj[ptr[v]..ptr[v + 1]].sort_unstable();
    }
    Graph {
        ptr,
        adj,
        weight: vec![1; n],
    }
}

/// Merges nodes with identical closed neighbourhoods. Returns the quotient graph and, per
/// supernode, its members.
fn supervariables(g: &Graph) -> (Graph, Vec<Vec<usize>>) {
    let n = g.n();
    let closed = |v: usize| {
        let mut c: Vec<usize> = g.nbrs(v).to_vec();
        let at = c.partition_point(|&u| u < v);
        c.insert(at, v);
        c
    };
    let hash = |c: &[usize]| {
        c.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &u| {
            (h ^ u as u64).wrapping_mul(0x0100_0000_01b3)
        })
    };
    let mut keyed: Vec<(u64, usize)> = (0..n).map(|v| (hash(&closed(v)), v)).collect();
    keyed.sort_unstable();
    let mut super_of = vec![usize::MAX; n];
    let mut members: Vec<Vec<usize>> = Vec::new();
    let mut k = 0;
    while k < n {
        let mut end = k + 1;
        while end < n && keyed[end].0 == keyed[k].0 {
            end += 1;
        }
        // Equal hashes: group by exact equality (collisions are split off).
        let mut rest: Vec<usize> = keyed[k..end].iter().map(|&(_, v)| v).collect();
        while let Some(&first) = rest.first() {
            let c = closed(first);
            let (same, other): (Vec<usize>, Vec<usize>) =
                rest.iter().partition(|&&v| v == first || closed(v) == c);
            for &v in &same {
                super_of[v] = members.len();
            }
            members.push(same);
            rest = other;
        }
        k = end;
    }
    let m = members.len();
    let mut ptr = vec![0usize; m + 1];
    let mut adj = Vec::new();
    for (s, mem) in members.iter().enumerate() {
        let mut nb: Vec<usize> = g
            .nbrs(mem[0])
            .iter()
            .map(|&u| super_of[u])
            .filter(|&t| t != s)
            .collect();
        nb.sort_unstable();
        nb.dedup();
        adj.extend(nb);
        ptr[s + 1] = adj.len();
    }
    let weight = members.iter().map(Vec::len).collect();
    (Graph { ptr, adj, weight }, members)
}

/// Serializes the calls into METIS (see [`metis_order`]).
static METIS_LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// METIS's nested-dissection order of the quotient graph's nodes (node weights = members),
/// as `fwd[new] = old`. `None` if METIS reports an error.
fn metis_order(g: &Graph) -> Option<Vec<usize>> {
    use metis_sys::idx_t;
    let n = g.n();
    if n == 0 {
        return Some(Vec::new());
    }
    let to_idx = |v: &[usize]| -> Option<Vec<idx_t>> {
        v.iter().map(|&x| idx_t::try_from(x).ok()).collect()
    };
    let (mut xadj, mut adjncy, mut vwgt) = (to_idx(&g.ptr)?, to_idx(&g.adj)?, to_idx(&g.weight)?);
    let mut nvtxs = idx_t::try_from(n).ok()?;
    let mut options = [-1 as idx_t; metis_sys::METIS_NOPTIONS as usize];
    // SAFETY: METIS_SetDefaultOptions writes exactly METIS_NOPTIONS entries.
    unsafe { metis_sys::METIS_SetDefaultOptions(options.as_mut_ptr()) };
    options[metis_sys::moptions_et_METIS_OPTION_NUMBERING as usize] = 0;
    let (mut perm, mut iperm) = (vec![0 as idx_t; n], vec![0 as idx_t; n]);
    // METIS draws its random numbers from one global generator, reseeded at every call: two
    // calls at once (tests in one process, designs analysed side by side) interleave its
    // draws, and the order, so the factor's structure, changed from run to run.
    let _one_at_a_time = METIS_LOCK.lock().unwrap_or_else(|e| e.into_inner());
    // SAFETY: a valid CSR graph (sorted, symmetric, no self loops, 0-based) of n nodes with n
    // weights, and output arrays of n entries, as METIS_NodeND requires.
    let status = unsafe {
        metis_sys::METIS_NodeND(
            &mut nvtxs,
            xadj.as_mut_ptr(),
            adjncy.as_mut_ptr(),
            vwgt.as_mut_ptr(),
            options.as_mut_ptr(),
            perm.as_mut_ptr(),
            iperm.as_mut_ptr(),
        )
    };
    // METIS's perm[new] = old, the faer convention for `fwd`.
    (status == metis_sys::rstatus_et_METIS_OK).then(|| perm.iter().map(|&v| v as usize).collect())
}

/// (fwd, inv) of an order given as fwd[new] = old.
fn with_inverse(fwd: Vec<usize>) -> (Vec<usize>, Vec<usize>) {
    let mut inv = vec![0; fwd.len()];
    for (new, &old) in fwd.iter().enumerate() {
        inv[old] = new;
    }
    (fwd, inv)
}

/// Largest group of local unknowns whose elimination is done first: their global
/// neighbours become one clique, so a larger group would make the reduced graph dense.
const MAX_LOCAL_GROUP: usize = 64;

/// Orders the `local` unknowns first, group by group (a group is a connected set of local
/// unknowns), then the rest by METIS nested dissection of the graph that eliminating the
/// groups leaves: each group's global neighbours joined into a clique. Returns (fwd, inv).
pub(crate) fn local_first(
    p: &SymmetricPattern,
    local: &[bool],
) -> Result<(Vec<usize>, Vec<usize>), String> {
    let g = adjacency(p);
    let n = p.n;
    let mut group = vec![usize::MAX; n];
    let mut groups: Vec<Vec<usize>> = Vec::new();
    let mut local = local.to_vec();
    for v in 0..n {
        if !local[v] || group[v] != usize::MAX {
            continue;
        }
        let id = groups.len();
        let mut members = vec![v];
        group[v] = id;
        let mut k = 0;
        while k < members.len() && members.len() <= MAX_LOCAL_GROUP {
            for &u in g.nbrs(members[k]) {
                if local[u] && group[u] == usize::MAX {
                    group[u] = id;
                    members.push(u);
                }
            }
            k += 1;
        }
        if members.len() > MAX_LOCAL_GROUP {
            // Too large to eliminate as one clique: these unknowns join the global graph.
            for &u in &members {
                local[u] = false;
                group[u] = usize::MAX;
            }
            continue;
        }
        groups.push(members);
    }
    let globals: Vec<usize> = (0..n).filter(|&v| !local[v]).collect();
    let mut gidx = vec![usize::MAX; n];
    for (k, &v) in globals.iter().enumerate() {
        gidx[v] = k;
    }
    let m = globals.len();
    let mut adj: Vec<Vec<u32>> = globals
        .iter()
        .map(|&v| {
            g.nbrs(v)
                .iter()
                .filter(|&&u| !local[u])
                .map(|&u| gidx[u] as u32)
                .collect()
        })
        .collect();
    for members in &groups {
        let mut nb: Vec<u32> = members
            .iter()
            .flat_map(|&v| g.nbrs(v).iter())
            .filter(|&&u| !local[u])
            .map(|&u| gidx[u] as u32)
            .collect();
        nb.sort_unstable();
        nb.dedup();
        for &a in &nb {
            adj[a as usize].extend(nb.iter().filter(|&&b| b != a));
        }
    }
    let mut col_ptr = vec![0usize; m + 1];
    let mut row_idx = Vec::new();
    for (k, list) in adj.iter_mut().enumerate() {
        list.sort_unstable();
        list.dedup();
        row_idx.extend(list.iter().map(|&u| u as usize));
        col_ptr[k + 1] = row_idx.len();
    }
    let reduced = Graph {
        ptr: col_ptr,
        adj: row_idx,
        weight: vec![1; m],
    };
    let (quotient, members) = supervariables(&reduced);
    let order = metis_order(&quotient).ok_or("METIS could not order the normal matrix")?;
    let perm = order.into_iter().flat_map(|s| members[s].iter().copied());
    let fwd: Vec<usize> = groups
        .iter()
        .flatten()
        .copied()
        .chain(perm.map(|k| globals[k]))
        .collect();
    Ok(with_inverse(fwd))
}

#[cfg(test)]
mod tests {
    use super::super::normal::{NormalPattern, RowPattern};
    use super::*;

    /// 5-point Laplacian-like pattern on an m × m grid.
    fn grid(m: usize) -> NormalPattern {
        let mut rows = RowPattern::default();
        for j in 0..m {
            for i in 0..m {
                let v = (i + j * m) as u32;
                if i + 1 < m {
                    rows.cols.extend([v, v + 1]);
                    rows.ends.push(rows.cols.len() as u32);
                }
                if j + 1 < m {
                    rows.cols.extend([v, v + m as u32]);
                    rows.ends.push(rows.cols.len() as u32);
                }
            }
        }
        NormalPattern::new(m * m, &rows)
    }

    #[test]
    fn grid_dissection_is_a_permutation_with_separator_last() {
        let m = 30;
        let p = grid(m);
        let (fwd, inv) = local_first(&p, &vec![false; m * m]).unwrap();
        let mut seen = vec![false; m * m];
        for &v in &fwd {
            assert!(!seen[v]);
            seen[v] = true;
        }
        assert!(inv.iter().enumerate().all(|(old, &new)| fwd[new] == old));
        // The top separator (ordered last) cuts across the grid.
        let last = &fwd[m * m - m..];
        let span = |k: usize| {
            last.iter()
                .map(move |&v| if k == 0 { v % m } else { v / m })
        };
        let spread = (0..2)
            .map(|k| span(k).max().unwrap() - span(k).min().unwrap())
            .max()
            .unwrap();
        assert!(spread >= m / 2, "separator should cut across the grid");
    }

    /// The order does not depend on what else runs: METIS's one random generator, shared by
    /// calls on several threads, had made it change from run to run (half of the runs of
    /// this crate's tests under load).
    #[test]
    fn concurrent_orderings_are_the_order_of_a_lone_one() {
        let m = 60;
        let p = grid(m);
        let local = vec![false; m * m];
        let alone = local_first(&p, &local).unwrap();
        std::thread::scope(|scope| {
            let runs: Vec<_> = (0..4)
                .map(|_| {
                    scope.spawn(|| {
                        (0..4)
                            .map(|_| local_first(&p, &local).unwrap())
                            .collect::<Vec<_>>()
                    })
                })
                .collect();
            for run in runs {
                for order in run.join().unwrap() {
                    assert!(order == alone, "a concurrent ordering differs");
                }
            }
        });
    }
}
