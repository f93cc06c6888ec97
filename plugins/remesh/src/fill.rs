//! Closing what extraction left open, so no part of the input is lost:
//!
//! - a *boundary gap*: between two output vertices on the input boundary, the output's
//!   boundary leaves the input boundary (faces dropped next to it, or an edge cutting off a
//!   corner whose angle the lattice cannot follow). The strip between the output chain and
//!   the input boundary arc is triangulated (the cleanup pairs the triangles into quads),
//!   new vertices spaced about h along the arc and one on every input corner;
//! - a *hole*: a small boundary loop of the output other than the one along each input
//!   boundary loop gets a patch of faces with interior vertices (`patch`), or, too small to
//!   hold one, becomes one face (split into quads later).

use crate::RemeshError;
use crate::extract::{Extracted, manifold_faces};
use crate::surface::{ArcPoint, Surface};
use glam::DVec3;
use nervi_core::mesh::PolyMesh;

/// An output boundary edge whose input arc is longer than this times its chord cuts across
/// the input boundary.
const GAP_RATIO: f64 = 1.3;
/// Largest interior hole (in edges) closed by one face while the boundary gaps are filled: a
/// larger loop may still be a boundary the gap filling reaches.
const MAX_HOLE_BEFORE_GAPS: usize = 16;
/// Largest hole closed by one face once the gaps are filled: the largest polygon the cleanup's
/// split program takes (`MAX_SPLIT_DEGREE`). One left larger is an error (`check_no_holes`).
const MAX_HOLE: usize = 64;
/// Output boundary vertices closer than this (× h) to the input boundary are moved onto it
/// rather than joined to it by slivers.
const SNAP: f64 = 0.3;

/// What a fill added: faces, and the edges of the largest hole it closed (0: none).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Filled {
    pub faces: usize,
    pub largest_hole: usize,
}

/// Fills boundary gaps and holes of `ex` (positions already on the surface, every vertex used
/// by a face).
pub fn fill_gaps(
    ex: &mut Extracted,
    surface: &Surface,
    h: f64,
    dir: &dyn Fn(DVec3) -> DVec3,
) -> Result<Filled, RemeshError> {
    let mesh = mesh_of(ex, "filling gaps")?;
    let before = ex.faces.len();
    for &v in mesh.boundary_loops().iter().flatten() {
        if !ex.on_boundary[v]
            && let Some(hit) = surface.on_boundary(ex.positions[v])
            && hit.point.distance(ex.positions[v]) < SNAP * h
            // Near a corner the closest boundary point may be the corner itself.
            && surface.corner_near(&hit, 0.5 * h).is_none()
        {
            ex.positions[v] = hit.point;
            ex.on_boundary[v] = true;
        }
    }
    // Holes and gaps in loop order (the cleanup's greedy passes see faces in this order).
    let hole = holes(ex, surface, mesh.boundary_loops(), h, MAX_HOLE_BEFORE_GAPS);
    let mut largest_hole = 0;
    for (lp, hole) in mesh.boundary_loops().iter().zip(hole) {
        if hole {
            close_loop(ex, surface, lp, h, dir);
            largest_hole = largest_hole.max(lp.len());
            continue;
        }
        let on: Vec<usize> = (0..lp.len()).filter(|&k| ex.on_boundary[lp[k]]).collect();
        if on.is_empty() {
            continue;
        }
        for (n, &k1) in on.iter().enumerate() {
            let k2 = on[(n + 1) % on.len()];
            let steps = (k2 + lp.len() - k1) % lp.len();
            if steps == 0 {
                continue;
            }
            let chain: Vec<usize> = (0..=steps).map(|i| lp[(k1 + i) % lp.len()]).collect();
            fill_one(ex, surface, &chain, h);
        }
    }
    let added = ex.faces.len() - before;
    if added > 0 {
        // Any fill face that still conflicts is dropped (new faces come last).
        ex.faces = manifold_faces(ex.positions.len(), std::mem::take(&mut ex.faces));
    }
    Ok(Filled {
        faces: ex.faces.len().saturating_sub(before),
        largest_hole,
    })
}

/// The output's topology; a failure here is a bug upstream, reported, not skipped.
fn mesh_of(ex: &Extracted, before: &str) -> Result<PolyMesh, RemeshError> {
    PolyMesh::new(ex.positions.len(), &ex.faces)
        .map_err(|e| RemeshError::Extraction(format!("before {before}: {e}")))
}

/// A face whose centre lies farther than this many lattice spacings off the surface cuts
/// across it: the lattice lost a row where the surface turns within about h (the aligned
/// bulb's equator at 1.2 m: a strip of faces 3 m tall, 0.6 h inside). Good remeshes of the
/// bundled meshes stay within 0.16 h everywhere; [`crate::pipeline::MAX_DEVIATION`] refuses
/// 0.4 h.
pub const OFF_SURFACE: f64 = 0.3;

/// Removes the faces of `ex` that cut across the surface (centre more than [`OFF_SURFACE`]·h
/// off it) and touch no boundary vertex, so that [`close_holes`] patches their hole with
/// lattice vertices on the surface. Returns how many.
pub fn drop_faces_off_the_surface(ex: &mut Extracted, surface: &Surface, h: f64) -> usize {
    let before = ex.faces.len();
    let (p, on_boundary) = (&ex.positions, &ex.on_boundary);
    ex.faces.retain(|f| {
        let centre = f.iter().map(|&v| p[v]).sum::<DVec3>() / f.len() as f64;
        f.iter().any(|&v| on_boundary[v])
            || surface.on_surface(centre).distance(centre) <= OFF_SURFACE * h
    });
    before - ex.faces.len()
}

/// Closes the holes of `ex` (e.g. left by the cleanup).
pub fn close_holes(
    ex: &mut Extracted,
    surface: &Surface,
    h: f64,
    dir: &dyn Fn(DVec3) -> DVec3,
) -> Result<Filled, RemeshError> {
    let mesh = mesh_of(ex, "closing holes")?;
    let mut filled = Filled::default();
    let hole = holes(ex, surface, mesh.boundary_loops(), h, MAX_HOLE);
    for (lp, _) in mesh.boundary_loops().iter().zip(hole).filter(|(_, h)| *h) {
        let before = ex.faces.len();
        close_loop(ex, surface, lp, h, dir);
        filled.faces += ex.faces.len() - before;
        filled.largest_hole = filled.largest_hole.max(lp.len());
    }
    Ok(filled)
}

/// Fails if `ex` has a boundary loop that runs along no input boundary loop: a part of the
/// input the remesh did not cover.
pub fn check_no_holes(ex: &Extracted, surface: &Surface, h: f64) -> Result<(), RemeshError> {
    let mesh = mesh_of(ex, "the hole check")?;
    let loops = mesh.boundary_loops();
    let open = loops
        .iter()
        .zip(hole_loops(ex, surface, loops, h))
        .find_map(|(lp, hole)| hole.then_some(lp));
    let Some(lp) = open else {
        return Ok(());
    };
    let centre = lp.iter().map(|&v| ex.positions[v]).sum::<DVec3>() / lp.len() as f64;
    Err(RemeshError::Extraction(format!(
        "a hole of {} edges around ({:.3}, {:.3}, {:.3}) stays uncovered; a smaller edge \
         length may resolve the field there",
        lp.len(),
        centre.x,
        centre.y,
        centre.z
    )))
}

/// Closes a hole's boundary loop: by a patch with interior vertices where a lattice point
/// fits, else by one face (the loop the other way round).
fn close_loop(
    ex: &mut Extracted,
    surface: &Surface,
    lp: &[usize],
    h: f64,
    dir: &dyn Fn(DVec3) -> DVec3,
) {
    if !crate::patch::patch_hole(ex, surface, lp, h, dir) {
        ex.faces.push(lp.iter().rev().copied().collect());
    }
}

/// Per output boundary loop: whether it is a hole of at most `max` edges.
fn holes(ex: &Extracted, surface: &Surface, loops: &[Vec<usize>], h: f64, max: usize) -> Vec<bool> {
    hole_loops(ex, surface, loops, h)
        .into_iter()
        .zip(loops)
        .map(|(hole, lp)| hole && lp.len() <= max)
        .collect()
}

/// Per output boundary loop: whether it is a hole, i.e. not the loop that runs along an input
/// boundary loop (the one with the most length on it).
fn hole_loops(ex: &Extracted, surface: &Surface, loops: &[Vec<usize>], h: f64) -> Vec<bool> {
    // (input loop, length on it) per output loop.
    let along: Vec<Option<(usize, f64)>> = loops
        .iter()
        .map(|lp| {
            let mut on: Vec<(usize, f64)> = Vec::new();
            for i in 0..lp.len() {
                let (a, b) = (ex.positions[lp[i]], ex.positions[lp[(i + 1) % lp.len()]]);
                let mid = 0.5 * (a + b);
                if let Some(hit) = surface.on_boundary(mid)
                    && hit.point.distance(mid) <= ON_BOUNDARY * h
                {
                    match on.iter_mut().find(|(l, _)| *l == hit.at.lp) {
                        Some(e) => e.1 += a.distance(b),
                        None => on.push((hit.at.lp, a.distance(b))),
                    }
                }
            }
            on.into_iter().max_by(|x, y| x.1.total_cmp(&y.1))
        })
        .collect();
    (0..loops.len())
        .map(|k| {
            let main = along[k].is_some_and(|(l, len)| {
                along
                    .iter()
                    .enumerate()
                    .all(|(j, o)| j == k || o.is_none_or(|(m, other)| m != l || other < len))
            });
            !main
        })
        .collect()
}

/// Distance (× h) within which an output edge counts as lying on the input boundary.
const ON_BOUNDARY: f64 = 0.25;

/// Fills the strip between `chain` (output boundary, first and last vertex on the input
/// boundary) and the input boundary arc between its ends, if they differ.
fn fill_one(ex: &mut Extracted, surface: &Surface, chain: &[usize], h: f64) {
    let (a, b) = (chain[0], chain[chain.len() - 1]);
    let (Some(ha), Some(hb)) = (
        surface.on_boundary(ex.positions[a]),
        surface.on_boundary(ex.positions[b]),
    ) else {
        return;
    };
    let (pa, pb) = (ha.at, hb.at);
    if pa.lp != pb.lp {
        return;
    }
    let total = surface.loop_length(pa.lp);
    let length = (pb.s - pa.s).rem_euclid(total);
    let chord = ex.positions[a].distance(ex.positions[b]);
    let corners = surface.corners_along(pa, length);
    let gap = chain.len() > 2 || length > GAP_RATIO * chord + 1e-9 * h || !corners.is_empty();
    let chain_length: f64 = chain
        .windows(2)
        .map(|w| ex.positions[w[0]].distance(ex.positions[w[1]]))
        .sum();
    // A forward arc much longer than the chain is the wrong way round the loop.
    if !gap || length > 3.0 * chain_length + 4.0 * h {
        return;
    }
    let normal = (ex.normals[a] + ex.normals[b]).normalize_or_zero();
    let mut arc = vec![a];
    let mut stops = corners.clone();
    stops.push(length);
    let mut from = 0.0;
    for (i, &to) in stops.iter().enumerate() {
        let pieces = ((to - from) / h).round().max(1.0) as usize;
        for k in 1..=pieces {
            let d = from + (to - from) * k as f64 / pieces as f64;
            if i == stops.len() - 1 && k == pieces {
                arc.push(b);
            } else {
                let x = surface.point_at(ArcPoint {
                    lp: pa.lp,
                    s: pa.s + d,
                });
                arc.push(ex.push_vertex(x, normal, true, k == pieces));
            }
        }
        from = to;
    }
    triangulate_gap(ex, chain, &arc, normal);
}

/// Triangulates the gap polygon between `inner` (output side) and `outer` (input boundary
/// side), both running from the same first to the same last vertex, by ear clipping in the
/// tangent plane, best-shaped ear first (the cleanup then pairs the triangles into quads).
/// A gap whose polygon folds in that plane (no valid ear) is zipped in 3D instead
/// ([`zip_gap`]).
fn triangulate_gap(ex: &mut Extracted, inner: &[usize], outer: &[usize], normal: DVec3) {
    // Counter-clockwise: outer forward, then inner backward.
    let mut poly: Vec<usize> = outer.to_vec();
    poly.extend(inner[1..inner.len() - 1].iter().rev());
    if poly.len() < 3 {
        return;
    }
    let x = normal.any_orthonormal_vector();
    let y = normal.cross(x);
    let flat = |v: usize| {
        let p = ex.positions[v];
        glam::DVec2::new(p.dot(x), p.dot(y))
    };
    let pts: Vec<glam::DVec2> = poly.iter().map(|&v| flat(v)).collect();
    let mut left: Vec<usize> = (0..poly.len()).collect();
    let mut tris = Vec::new();
    while left.len() > 3 {
        let k = left.len();
        let best = (0..k)
            .filter_map(|i| {
                let (a, b, c) = (left[(i + k - 1) % k], left[i], left[(i + 1) % k]);
                let inside = left.iter().any(|&o| {
                    o != a && o != b && o != c && in_triangle(pts[o], pts[a], pts[b], pts[c])
                });
                let q = ear_quality(pts[a], pts[b], pts[c]);
                (q > 0.0 && !inside).then_some((q, i))
            })
            .max_by(|p, q| p.0.total_cmp(&q.0));
        let Some((_, i)) = best else {
            zip_gap(ex, inner, outer);
            return;
        };
        tris.push([left[(i + k - 1) % k], left[i], left[(i + 1) % k]]);
        left.remove(i);
    }
    if ear_quality(pts[left[0]], pts[left[1]], pts[left[2]]) <= 0.0 {
        zip_gap(ex, inner, outer);
        return;
    }
    tris.push([left[0], left[1], left[2]]);
    ex.faces
        .extend(tris.iter().map(|t| t.iter().map(|&i| poly[i]).collect()));
}

/// The fallback for a gap whose polygon folds in the tangent plane (its output chain crosses
/// itself there, seen on a twisted dome): a strip of triangles zipped between the two chains
/// in 3D, each step advancing along the chain whose next vertex gives the shorter diagonal.
/// It needs no plane, so the gap is closed instead of left as a slit into the surface.
fn zip_gap(ex: &mut Extracted, inner: &[usize], outer: &[usize]) {
    let d = |a: usize, b: usize| ex.positions[a].distance(ex.positions[b]);
    let (m, n) = (inner.len() - 1, outer.len() - 1);
    let (mut i, mut j) = (0, 0);
    let mut tris = Vec::new();
    while i < m || j < n {
        let along_outer =
            i == m || (j < n && d(inner[i], outer[j + 1]) <= d(inner[i + 1], outer[j]));
        // Same orientation as the ear clipping's polygon (outer forward, inner backward).
        let t = if along_outer {
            j += 1;
            [outer[j - 1], outer[j], inner[i]]
        } else {
            i += 1;
            [inner[i], inner[i - 1], outer[j]]
        };
        if t[0] != t[1] && t[1] != t[2] && t[0] != t[2] {
            tris.push(t.to_vec());
        }
    }
    ex.faces.extend(tris);
}

/// Smallest angle of the triangle (radians), or 0 if it is clockwise or degenerate.
fn ear_quality(a: glam::DVec2, b: glam::DVec2, c: glam::DVec2) -> f64 {
    if (b - a).perp_dot(c - a) <= 0.0 {
        return 0.0;
    }
    let angle = |p: glam::DVec2, q: glam::DVec2, r: glam::DVec2| {
        let (u, v) = (q - p, r - p);
        u.perp_dot(v).abs().atan2(u.dot(v))
    };
    angle(a, b, c).min(angle(b, c, a)).min(angle(c, a, b))
}

fn in_triangle(p: glam::DVec2, a: glam::DVec2, b: glam::DVec2, c: glam::DVec2) -> bool {
    let s = |u: glam::DVec2, v: glam::DVec2| (v - u).perp_dot(p - u);
    s(a, b) >= 0.0 && s(b, c) >= 0.0 && s(c, a) >= 0.0
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::closest::TriangleTree;
    use crate::metrics::triangles;
    use crate::prepare::working_mesh;
    use nervi_core::mesh::primitives::quad_grid;

    /// On the plane z = 0 (4 × 4 unit quads): an interior vertex lifted 2 h puts its four faces'
    /// centres 0.5 h off, and they go, leaving a hole for `close_holes`; lifted 1 h (0.25 h
    /// off) they stay; a face with a boundary vertex stays however far off.
    #[test]
    fn faces_cutting_across_the_surface_are_dropped_unless_they_touch_the_boundary() {
        let plane = quad_grid(4, 4, 4.0, 4.0);
        let w = working_mesh(&plane, 0.5).unwrap();
        let tree = TriangleTree::from_soup(triangles(&w.data.mesh, &w.data.positions));
        let corner = vec![false; w.data.positions.len()];
        let surface = Surface::new(&w, &tree, &corner);
        let extracted = |lift: &[(usize, f64)]| {
            let mut positions = plane.positions.clone();
            for &(v, dz) in lift {
                positions[v].z += dz;
            }
            let n = positions.len();
            Extracted {
                positions,
                normals: vec![DVec3::Z; n],
                faces: (0..plane.mesh.n_faces())
                    .map(|f| plane.mesh.face(f).to_vec())
                    .collect(),
                members: vec![Vec::new(); n],
                on_boundary: (0..n).map(|v| plane.mesh.is_boundary_vertex(v)).collect(),
                corner: vec![false; n],
            }
        };
        let centre = plane
            .positions
            .iter()
            .position(|p| p.length() < 1e-12)
            .unwrap();
        let edge = plane
            .positions
            .iter()
            .position(|p| (*p - DVec3::new(2.0, 0.0, 0.0)).length() < 1e-12)
            .unwrap();
        let mut ex = extracted(&[(centre, 2.0)]);
        assert_eq!(drop_faces_off_the_surface(&mut ex, &surface, 1.0), 4);
        assert_eq!(ex.faces.len(), 12);
        assert!(ex.faces.iter().all(|f| !f.contains(&centre)));
        let mut ex = extracted(&[(centre, 1.0)]);
        assert_eq!(drop_faces_off_the_surface(&mut ex, &surface, 1.0), 0);
        let mut ex = extracted(&[(edge, 4.0)]);
        assert_eq!(drop_faces_off_the_surface(&mut ex, &surface, 1.0), 0);
    }
}
