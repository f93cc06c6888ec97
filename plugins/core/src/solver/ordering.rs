//! Nested-dissection ordering of the normal matrix's graph by METIS (`METIS_NodeND`), the
//! alternative to faer's AMD.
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

/// Returns (fwd, inv): fwd[new] = old, inv[old] = new. `Err` if METIS fails.
pub(crate) fn nested_dissection(p: &SymmetricPattern) -> Result<(Vec<usize>, Vec<usize>), String> {
    let (quotient, members) = supervariables(&adjacency(p));
    let order = metis_order(&quotient).ok_or("METIS could not order the normal matrix")?;
    let fwd: Vec<usize> = order
        .into_iter()
        .flat_map(|s| members[s].iter().copied())
        .collect();
    let mut inv = vec![0; p.n];
    for (new, &old) in fwd.iter().enumerate() {
        inv[old] = new;
    }
    Ok((fwd, inv))
}

#[cfg(test)]
mod tests {
    use super::super::normal::{NormalPattern, RowPattern};
    use super::*;

    #[test]
    fn grid_dissection_is_a_permutation_with_separator_last() {
        // 5-point Laplacian-like pattern on a 30×30 grid.
        let m = 30;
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
        let p = NormalPattern::new(m * m, &rows);
        let (fwd, inv) = nested_dissection(&p).unwrap();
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
}
