//! Nested-dissection ordering of the normal matrix's graph, an alternative to faer's AMD.
//!
//! Separators are BFS level sets from a pseudo-peripheral node (George's automatic nested
//! dissection): any edge joins equal or adjacent levels, so a middle level splits the graph.
//! Mesh graphs are planar-like, where this gives O(n log n) fill like grid dissection does.

use super::normal::NormalPattern;

const LEAF: usize = 64;

/// Returns (fwd, inv): fwd[new] = old, inv[old] = new.
pub(crate) fn nested_dissection(p: &NormalPattern) -> (Vec<usize>, Vec<usize>) {
    let n = p.n;
    // Symmetric adjacency (without the diagonal) from the lower triangle.
    let mut deg = vec![0usize; n + 1];
    for j in 0..n {
        for &i in &p.row_idx[p.col_ptr[j]..p.col_ptr[j + 1]] {
            if i != j {
                deg[i + 1] += 1;
                deg[j + 1] += 1;
            }
        }
    }
    for k in 0..n {
        deg[k + 1] += deg[k];
    }
    let ptr = deg;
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
    let nbrs = |v: usize| &adj[ptr[v]..ptr[v + 1]];

    // part[v] = id of the subproblem v currently belongs to; level[v] = BFS level scratch.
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
            for &u in nbrs(v) {
                if part[u] == id && level[u] == usize::MAX {
                    level[u] = level[v] + 1;
                    queue.push(u);
                }
            }
        }
    };

    while let Some((id, nodes)) = stack.pop() {
        if nodes.len() <= LEAF {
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
        if reached.len() < nodes.len() {
            // Disconnected: split off what the BFS did not reach, no separator needed.
            for &v in &reached {
                level[v] = usize::MAX;
            }
            let (a, b) = (next_part, next_part + 1);
            next_part += 2;
            let mut rest = Vec::new();
            for &v in &reached {
                part[v] = a;
            }
            for &v in &nodes {
                if part[v] == id {
                    part[v] = b;
                    rest.push(v);
                }
            }
            stack.push((a, reached));
            stack.push((b, rest));
            continue;
        }
        let max_level = level[*reached.last().unwrap()];
        let mut counts = vec![0usize; max_level + 1];
        for &v in &reached {
            counts[level[v]] += 1;
        }
        let (mut acc, mut sep) = (0, 0);
        for (l, &c) in counts.iter().enumerate() {
            if acc + c > reached.len() / 2 {
                sep = l;
                break;
            }
            acc += c;
        }
        let (a, b) = (next_part, next_part + 1);
        next_part += 2;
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
            // Degenerate split (e.g. a clique): stop dissecting.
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
    let fwd: Vec<usize> = order_back.into_iter().rev().collect();
    let mut inv = vec![0; n];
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
