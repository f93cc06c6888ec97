//! Closing what extraction left open, so no part of the input is lost:
//!
//! - a *boundary gap*: between two output vertices on the input boundary, the output's
//!   boundary leaves the input boundary (faces dropped next to it, or an edge cutting off a
//!   corner whose angle the lattice cannot follow). The strip between the output chain and
//!   the input boundary arc is filled with a ladder of quads and triangles, new vertices
//!   spaced about h along the arc and one on every input corner;
//! - an interior *hole*: a boundary loop of the output with no vertex on the input boundary
//!   becomes one face (split into quads later).

use crate::extract::{Extracted, manifold_faces};
use crate::surface::{ArcPoint, Surface};
use glam::DVec3;
use nervi_core::mesh::PolyMesh;

/// An output boundary edge whose input arc is longer than this times its chord cuts across
/// the input boundary.
const GAP_RATIO: f64 = 1.3;
/// Largest interior hole (in edges) closed by one face.
const MAX_HOLE: usize = 16;
/// Output boundary vertices closer than this (× h) to the input boundary are moved onto it
/// rather than joined to it by slivers.
const SNAP: f64 = 0.3;

/// Fills boundary gaps and small holes of `ex` (positions already on the surface). Returns
/// the number of faces added.
pub fn fill_gaps(ex: &mut Extracted, surface: &Surface, h: f64) -> usize {
    let Ok(mesh) = PolyMesh::new(ex.positions.len(), &ex.faces) else {
        return 0;
    };
    let before = ex.faces.len();
    for &v in mesh.boundary_loops().iter().flatten() {
        if !ex.on_boundary[v]
            && let Some(hit) = surface.on_boundary(ex.positions[v])
            && hit.point.distance(ex.positions[v]) < SNAP * h
        {
            ex.positions[v] = hit.point;
            ex.on_boundary[v] = true;
        }
    }
    for lp in mesh.boundary_loops() {
        let on: Vec<usize> = (0..lp.len()).filter(|&k| ex.on_boundary[lp[k]]).collect();
        if on.is_empty() {
            if lp.len() <= MAX_HOLE {
                ex.faces.push(lp.iter().rev().copied().collect());
            }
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
    ex.faces.len().saturating_sub(before)
}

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
                arc.push(push_vertex(ex, x, normal, k == pieces));
            }
        }
        from = to;
    }
    ladder(ex, chain, &arc);
}

fn push_vertex(ex: &mut Extracted, x: DVec3, n: DVec3, corner: bool) -> usize {
    ex.positions.push(x);
    ex.normals.push(n);
    ex.members.push(Vec::new());
    ex.on_boundary.push(true);
    ex.corner.push(corner);
    ex.positions.len() - 1
}

/// Triangles between two chains with common ends, `inner` (output side) and `outer` (input
/// boundary side), stitched by the shorter diagonal at each step (so no sliver spans an
/// oblique stretch); the cleanup pairs them into quads.
fn ladder(ex: &mut Extracted, inner: &[usize], outer: &[usize]) {
    let p = &ex.positions;
    let (m, n) = (inner.len() - 1, outer.len() - 1);
    let (mut i, mut j) = (0, 0);
    let mut faces = Vec::new();
    while i < m || j < n {
        let advance_inner = j == n
            || (i < m
                && p[inner[i + 1]].distance(p[outer[j]]) <= p[inner[i]].distance(p[outer[j + 1]]));
        // Counter-clockwise: outer forward, inner backward.
        let mut face = if advance_inner {
            i += 1;
            vec![outer[j], inner[i], inner[i - 1]]
        } else {
            j += 1;
            vec![outer[j - 1], outer[j], inner[i]]
        };
        face.dedup();
        if face.first() == face.last() && face.len() > 1 {
            face.pop();
        }
        if face.len() == 3 {
            faces.push(face);
        }
    }
    ex.faces.extend(faces);
}
