//! Nested-dissection ordering of the normal matrix's graph, an alternative to faer's AMD.
//!
//! The unknowns of one mesh element (x, y, z of a vertex, a face normal) have identical
//! neighbourhoods, so they are first merged into supervariables; dissecting the quotient graph
//! keeps each element's unknowns on one side of a separator. Separators are BFS level sets from
//! a pseudo-peripheral node (George's automatic nested dissection): any edge joins equal or
//! adjacent levels, so the level holding the median weight splits the graph.

use super::normal::NormalPattern;

/// Subgraphs of at most this many unknowns are not dissected further.
const LEAF_WEIGHT: usize = 96;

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
fn adjacency(p: &NormalPattern) -> Graph {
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

/// Nested-dissection order of the graph's nodes (separators last).
fn dissect(g: &Graph) -> Vec<usize> {
    let n = g.n();
    let mut part = vec![0u32; n];
    let mut next_part = 1u32;
    let mut level = vec![usize::MAX; n];
    let mut order_back: Vec<usize> = Vec::with_capacity(n); // filled from the end
    let mut stack: Vec<(u32, Vec<usize>)> = vec![(0, (0..n).collect())];
    let mut queue = Vec::new();

    let bfs = |start: usize, id: u32, part: &[u32], level: &mut [usize], queue: &mut Vec<usize>| {
        queue.clear();
        queue.push(start);
        level[start] = 0;
        let mut h = 0;
        while h < queue.len() {
            let v = queue[h];
            h += 1;
            for &u in g.nbrs(v) {
                if part[u] == id && level[u] == usize::MAX {
                    level[u] = level[v] + 1;
                    queue.push(u);
                }
            }
        }
    };

    while let Some((id, nodes)) = stack.pop() {
        let total: usize = nodes.iter().map(|&v| g.weight[v]).sum();
        if total <= LEAF_WEIGHT || nodes.len() < 3 {
            order_back.extend(nodes.iter().rev());
            continue;
        }
        // Pseudo-peripheral start: the last node of a BFS, twice.
        let mut start = nodes[0];
        for _ in 0..2 {
            bfs(start, id, &part, &mut level, &mut queue);
            start = *queue.last().unwrap();
            for &v in queue.iter() {
                level[v] = usize::MAX;
            }
        }
        bfs(start, id, &part, &mut level, &mut queue);
        let reached = queue.clone();
        let (a, b) = (next_part, next_part + 1);
        next_part += 2;
        if reached.len() < nodes.len() {
            // Disconnected: split off what the BFS did not reach, no separator needed.
            for &v in &reached {
                level[v] = usize::MAX;
                part[v] = a;
            }
            let rest: Vec<usize> = nodes.iter().copied().filter(|&v| part[v] == id).collect();
            for &v in &rest {
                part[v] = b;
            }
            stack.push((a, reached));
            stack.push((b, rest));
            continue;
        }
        let max_level = level[*reached.last().unwrap()];
        let mut weights = vec![0usize; max_level + 1];
        for &v in &reached {
            weights[level[v]] += g.weight[v];
        }
        let (mut acc, mut sep) = (0, 0);
        for (l, &w) in weights.iter().enumerate() {
            if acc + w > total / 2 {
                sep = l;
                break;
            }
            acc += w;
        }
        let (mut left, mut right, mut separator) = (Vec::new(), Vec::new(), Vec::new());
        for &v in &reached {
            match level[v].cmp(&sep) {
                std::cmp::Ordering::Less => left.push(v),
                std::cmp::Ordering::Greater => right.push(v),
                std::cmp::Ordering::Equal => separator.push(v),
            }
            level[v] = usize::MAX;
        }
        if left.is_empty() || right.is_empty() {
            // No split (e.g. a clique): stop dissecting.
            order_back.extend(nodes.iter().rev());
            continue;
        }
        order_back.extend(separator.iter().rev());
        for &v in &left {
            part[v] = a;
        }
        for &v in &right {
            part[v] = b;
        }
        stack.push((a, left));
        stack.push((b, right));
    }
    order_back.reverse();
    order_back
}

/// Returns (fwd, inv): fwd[new] = old, inv[old] = new.
pub(crate) fn nested_dissection(p: &NormalPattern) -> (Vec<usize>, Vec<usize>) {
    let (quotient, members) = supervariables(&adjacency(p));
    let fwd: Vec<usize> = dissect(&quotient)
        .into_iter()
        .flat_map(|s| members[s].iter().copied())
        .collect();
    let mut inv = vec![0; p.n];
    for (new, &old) in fwd.iter().enumerate() {
        inv[old] = new;
    }
    (fwd, inv)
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
        let (fwd, inv) = nested_dissection(&p);
        let mut seen = vec![false; m * m];
        for &v in &fwd {
            assert!(!seen[v]);
            seen[v] = true;
        }
        assert!(inv.iter().enumerate().all(|(old, &new)| fwd[new] == old));
        // The top separator (ordered last) is one BFS level: at most ~2 grid lines long.
        let last = &fwd[m * m - m..];
        let span = |k: usize| {
            last.iter()
                .map(move |&v| if k == 0 { v % m } else { v / m })
        };
        let spread = (0..2)
            .map(|k| span(k).max().unwrap() - span(k).min().unwrap())
            .min()
            .unwrap();
        assert!(spread >= m / 2, "separator should cut across the grid");
    }
}
