//! Boundary rewrites: odd faces on the input boundary absorbed into a quad, or their boundary
//! edge collapsed.

use std::collections::HashMap;

use glam::DVec3;

use super::polygon::{dedup_cycle, directed_edges, merged_polygon};
use super::quality::{Geometry, is_good};

/// Absorbs triangles on the boundary into a neighbouring quad: where a `removable` boundary
/// vertex b (not a corner) lies only on a triangle and a quad that share an edge at b, the two
/// become one quad without b (b was a vertex of the straight boundary the lattice ran into; the
/// boundary keeps its shape, one vertex fewer). Only when that quad's corners are within
/// 25°–155°; best first.
pub fn absorb_boundary_triangles(
    positions: &[DVec3],
    normals: &[DVec3],
    mut faces: Vec<Vec<usize>>,
    removable: &[bool],
) -> Vec<Vec<usize>> {
    let geo = Geometry::new(positions, normals);
    let valid = |f: &[usize]| {
        f.iter()
            .all(|&v| v < positions.len() && v < removable.len())
    };
    let mut around: HashMap<usize, Vec<usize>> = HashMap::new();
    let mut owner: HashMap<(usize, usize), usize> = HashMap::new();
    for (f, face) in faces.iter().enumerate().filter(|(_, f)| valid(f)) {
        for (a, b) in directed_edges(face) {
            around.entry(a).or_default().push(f);
            owner.insert((a, b), f);
        }
    }
    // (score, triangle, quad, the merged quad)
    let mut candidates: Vec<(f64, usize, usize, [usize; 4])> = Vec::new();
    for (t, tri) in faces.iter().enumerate() {
        if tri.len() != 3 || !valid(tri) {
            continue;
        }
        for k in 0..3 {
            let b = tri[k];
            let Some(fs) = around.get(&b) else { continue };
            if !removable[b] || fs.len() != 2 {
                continue;
            }
            let q = if fs[0] == t { fs[1] } else { fs[0] };
            if faces[q].len() != 4 {
                continue;
            }
            // The shared edge at b, either way round.
            let (prev, next) = (tri[(k + 2) % 3], tri[(k + 1) % 3]);
            let shared = [(b, next), (prev, b)]
                .into_iter()
                .find(|&(u, v)| owner.get(&(v, u)) == Some(&q));
            let Some(edge) = shared else { continue };
            let Some(poly) = merged_polygon(tri, &faces[q], edge) else {
                continue;
            };
            let quad: Vec<usize> = poly.into_iter().filter(|&v| v != b).collect();
            let Ok(quad) = <[usize; 4]>::try_from(quad) else {
                continue;
            };
            let score = geo.quad_score(quad);
            if is_good(score) {
                candidates.push((score, t, q, quad));
            }
        }
    }
    candidates.sort_by(|a, b| b.0.total_cmp(&a.0).then((a.1, a.2).cmp(&(b.1, b.2))));
    let mut used = vec![false; faces.len()];
    let mut gone = vec![false; faces.len()];
    for (_, t, q, quad) in candidates {
        if used[t] || used[q] {
            continue;
        }
        used[t] = true;
        used[q] = true;
        gone[t] = true;
        faces[q] = quad.to_vec();
    }
    without(faces, &gone)
}

/// Collapses a boundary edge of odd faces (triangles, pentagons): its two ends become one
/// vertex (at `boundary_point(u, v)`, or on the end that is a `corner`); a triangle vanishes, a
/// pentagon becomes a quad, the neighbours keep their degree — a lattice line that ended on the
/// boundary now ends in a boundary vertex. Only where the two ends share no neighbour but a
/// triangle's apex, and every quad around keeps its corners within 25°–155°; best first.
/// Moves `positions`.
pub fn collapse_odd_boundary_edges(
    positions: &mut [DVec3],
    normals: &[DVec3],
    mut faces: Vec<Vec<usize>>,
    removable: &[bool],
    corner: &[bool],
    boundary_point: &dyn Fn(usize, usize) -> DVec3,
) -> Vec<Vec<usize>> {
    let n = positions.len();
    let valid = |f: &[usize]| {
        f.iter()
            .all(|&v| v < n && v < removable.len() && v < corner.len())
    };
    let mut directed: HashMap<(usize, usize), usize> = HashMap::new();
    let mut around: Vec<Vec<usize>> = vec![Vec::new(); n];
    let mut neighbours: Vec<Vec<usize>> = vec![Vec::new(); n];
    for (f, face) in faces.iter().enumerate().filter(|(_, f)| valid(f)) {
        for (a, b) in directed_edges(face) {
            directed.insert((a, b), f);
            around[a].push(f);
            neighbours[a].push(b);
            neighbours[b].push(a);
        }
    }
    // (score, triangle, kept vertex, dropped vertex, new position of the kept one)
    let mut candidates: Vec<(f64, usize, usize, usize, DVec3)> = Vec::new();
    for (t, tri) in faces.iter().enumerate() {
        let d = tri.len();
        if !(d == 3 || d == 5) || !valid(tri) {
            continue;
        }
        for k in 0..d {
            let (u, v) = (tri[k], tri[(k + 1) % d]);
            // Both ends on the input boundary (a corner stays where it is), one free to move.
            let on = |x: usize| removable[x] || corner[x];
            if directed.contains_key(&(v, u))
                || !(on(u) && on(v))
                || !(removable[u] || removable[v])
            {
                continue;
            }
            let common = neighbours[u]
                .iter()
                .filter(|x| **x != v && neighbours[v].contains(x))
                .collect::<std::collections::BTreeSet<_>>();
            let apex = (d == 3).then(|| tri[(k + 2) % 3]);
            let link_ok = match apex {
                Some(w) => common.len() == 1 && common.contains(&w),
                None => common.is_empty(),
            };
            if !link_ok {
                continue;
            }
            let (keep, drop, at) = match (removable[u], removable[v]) {
                (true, true) => (u, v, boundary_point(u, v)),
                (false, _) => (u, v, positions[u]),
                (_, false) => (v, u, positions[v]),
            };
            if !at.is_finite() {
                continue;
            }
            let geo = Geometry {
                moved: Some((keep, at)),
                ..Geometry::new(positions, normals)
            };
            let affected: Vec<usize> = around[u]
                .iter()
                .chain(&around[v])
                .copied()
                .filter(|&f| f != t || d > 3)
                .collect::<std::collections::BTreeSet<_>>()
                .into_iter()
                .collect();
            let score = affected
                .iter()
                .map(|&f| {
                    let mut face: Vec<usize> = faces[f]
                        .iter()
                        .map(|&x| if x == drop { keep } else { x })
                        .collect();
                    dedup_cycle(&mut face);
                    match <[usize; 4]>::try_from(face) {
                        Ok(q) => geo.quad_score(q),
                        Err(_) => f64::NEG_INFINITY,
                    }
                })
                .fold(f64::INFINITY, f64::min);
            if is_good(score) {
                candidates.push((score, t, keep, drop, at));
            }
        }
    }
    candidates.sort_by(|a, b| b.0.total_cmp(&a.0).then((a.1, a.2).cmp(&(b.1, b.2))));
    let mut touched = vec![false; faces.len()];
    let mut gone = vec![false; faces.len()];
    for (_, t, keep, drop, at) in candidates {
        let affected: Vec<usize> = around[keep].iter().chain(&around[drop]).copied().collect();
        if affected.iter().any(|&f| touched[f]) {
            continue;
        }
        for &f in &affected {
            touched[f] = true;
            let face = &mut faces[f];
            for x in face.iter_mut() {
                if *x == drop {
                    *x = keep;
                }
            }
            dedup_cycle(face);
        }
        gone[t] = faces[t].len() < 3;
        positions[keep] = at;
    }
    without(faces, &gone)
}

/// `faces` without those marked `gone`, in order.
fn without(faces: Vec<Vec<usize>>, gone: &[bool]) -> Vec<Vec<usize>> {
    faces
        .into_iter()
        .zip(gone)
        .filter(|(_, g)| !**g)
        .map(|(f, _)| f)
        .collect()
}
