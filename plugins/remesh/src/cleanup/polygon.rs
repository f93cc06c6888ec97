//! Face and polygon helpers shared by every pass.

/// `a` ∋ u→v and `b` ∋ v→u glued along that edge and without it: `a` from v round to u, then
/// `b` from u round to just before v. `None` if a vertex would appear twice (the faces share
/// more than that edge) or the edge is missing.
pub(super) fn merged_polygon(
    a: &[usize],
    b: &[usize],
    (u, v): (usize, usize),
) -> Option<Vec<usize>> {
    let ia = a.iter().position(|&x| x == v)?;
    let ib = b.iter().position(|&x| x == u)?;
    if a[(ia + a.len() - 1) % a.len()] != u || b[(ib + b.len() - 1) % b.len()] != v {
        return None;
    }
    let poly: Vec<usize> = (0..a.len())
        .map(|k| a[(ia + k) % a.len()])
        .chain((1..b.len() - 1).map(|k| b[(ib + k) % b.len()]))
        .collect();
    let mut sorted = poly.clone();
    sorted.sort_unstable();
    sorted.windows(2).all(|w| w[0] != w[1]).then_some(poly)
}

/// Directed edges `face[k] → face[k+1]`.
pub(super) fn directed_edges(face: &[usize]) -> impl Iterator<Item = (usize, usize)> + '_ {
    (0..face.len()).map(move |k| (face[k], face[(k + 1) % face.len()]))
}

/// Drops repeated consecutive vertices of a face, the last-to-first pair included.
pub fn dedup_cycle(face: &mut Vec<usize>) {
    face.dedup();
    while face.len() > 1 && face.first() == face.last() {
        face.pop();
    }
}

/// At least three distinct, in-range vertices: a face this module may rewrite.
pub(super) fn is_valid(face: &[usize], n_vertices: usize) -> bool {
    let mut sorted = face.to_vec();
    sorted.sort_unstable();
    face.len() >= 3
        && sorted.last().is_some_and(|&v| v < n_vertices)
        && sorted.windows(2).all(|w| w[0] != w[1])
}
