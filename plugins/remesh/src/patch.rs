//! The patch over a hole the extraction left: the hole's loop, flattened into its mean plane,
//! is triangulated (constrained Delaunay, spade) with interior vertices on a lattice of
//! spacing h along the field, lifted onto the surface; the cleanup then pairs the triangles
//! into quads. One face split along chords (the fallback: a loop of at most
//! [`MAX_ONE_FACE_HOLE`] edges, or one that folds or holds no lattice point) spans the hole
//! with edges up to its diameter, which sag off a curved surface: a 28-edge hole on the bulb
//! at 1.2 m put its remesh 0.69 % of the span off.

use crate::extract::Extracted;
use crate::surface::Surface;
use glam::{DVec2, DVec3};
use nervi_core::mesh::polygon::{contains, crossing_sides, distance_to_segment, signed_area};
use spade::{ConstrainedDelaunayTriangulation, Point2, Triangulation};

/// Loops of at most this many edges are closed by one face: it splits into two or three quads
/// of about two lattice cells. A patch there is a single vertex whose triangles pair into
/// quads other than the lattice's: on a hexagon this made the L-shaped gridshell's fair quad
/// mesh miss planarity (5.9 % after 60 post-optimization steps).
pub const MAX_ONE_FACE_HOLE: usize = 8;

/// Interior lattice points closer than this (× h) to the hole's loop are left out: the
/// triangles between them and the loop would be slivers.
const CLEARANCE: f64 = 0.5;

/// Patches the hole bounded by the output boundary loop `lp` (which runs against the faces
/// around it) with faces and new interior vertices, lattice directions `dir` at its centre.
/// Returns false, changing nothing, when the loop is short, folds in its mean plane, or holds
/// no lattice point: the caller closes it by one face.
pub fn patch_hole(
    ex: &mut Extracted,
    surface: &Surface,
    lp: &[usize],
    h: f64,
    dir: &dyn Fn(DVec3) -> DVec3,
) -> bool {
    if lp.len() <= MAX_ONE_FACE_HOLE {
        return false;
    }
    // The closing face's orientation: the loop reversed.
    let poly: Vec<usize> = lp.iter().rev().copied().collect();
    let m = poly.len();
    let pts: Vec<DVec3> = poly.iter().map(|&v| ex.positions[v]).collect();
    let centre = pts.iter().sum::<DVec3>() / m as f64;
    // Newell's normal of the closing face.
    let normal = (0..m)
        .map(|i| (pts[i] - centre).cross(pts[(i + 1) % m] - centre))
        .sum::<DVec3>()
        .normalize_or_zero();
    if normal == DVec3::ZERO {
        return false;
    }
    let d = dir(surface.on_surface(centre));
    let x = (d - d.dot(normal) * normal)
        .try_normalize()
        .unwrap_or_else(|| normal.any_orthonormal_vector());
    let y = normal.cross(x);
    let flat: Vec<DVec2> = pts
        .iter()
        .map(|&p| DVec2::new((p - centre).dot(x), (p - centre).dot(y)))
        .collect();
    if !is_simple_ccw(&flat) {
        return false;
    }
    let inner = lattice_inside(&flat, h);
    if inner.is_empty() {
        return false;
    }
    let Some(tris) = triangulate(&flat, &inner) else {
        return false;
    };
    // Heights of the loop above the plane, interpolated inward (inverse squared distance),
    // start each new vertex near the surface before the closest-point projection.
    let heights: Vec<f64> = pts.iter().map(|&p| (p - centre).dot(normal)).collect();
    let lifted: Vec<DVec3> = inner
        .iter()
        .map(|&q| {
            let (mut sw, mut sh) = (0.0, 0.0);
            for (p, &z) in flat.iter().zip(&heights) {
                let w = 1.0 / p.distance_squared(q).max(1e-12 * h * h);
                sw += w;
                sh += w * z;
            }
            surface.on_surface(centre + q.x * x + q.y * y + (sh / sw) * normal)
        })
        .collect();
    // A lift onto another sheet of the surface (a fold) turns a triangle over: keep the hole
    // for the one-face closure then.
    let at = |k: usize| if k < m { pts[k] } else { lifted[k - m] };
    let upright = tris.iter().all(|t| {
        let (a, b, c) = (at(t[0]), at(t[1]), at(t[2]));
        (b - a).cross(c - a).dot(normal) > 0.0
    });
    if !upright {
        return false;
    }
    let ids: Vec<usize> = lifted
        .iter()
        .map(|&p| ex.push_vertex(p, normal, false, false))
        .collect();
    let id = |k: usize| if k < m { poly[k] } else { ids[k - m] };
    ex.faces
        .extend(tris.iter().map(|t| t.iter().map(|&k| id(k)).collect()));
    true
}

/// Whether the polygon is counter-clockwise and no two of its sides cross or touch.
fn is_simple_ccw(p: &[DVec2]) -> bool {
    p.len() >= 3 && signed_area(p) > 0.0 && crossing_sides(p).is_none()
}

/// The points of the lattice hℤ² (through the origin, the loop's centre) inside the polygon
/// and at least [`CLEARANCE`]·h from its sides.
fn lattice_inside(p: &[DVec2], h: f64) -> Vec<DVec2> {
    let (lo, hi) = p.iter().fold((DVec2::MAX, DVec2::MIN), |(lo, hi), &q| {
        (lo.min(q), hi.max(q))
    });
    let range = |a: f64, b: f64| (a / h).floor() as i64..=(b / h).ceil() as i64;
    let m = p.len();
    let mut out = Vec::new();
    for j in range(lo.y, hi.y) {
        for i in range(lo.x, hi.x) {
            let q = DVec2::new(i as f64 * h, j as f64 * h);
            let clear =
                (0..m).all(|k| distance_to_segment(q, p[k], p[(k + 1) % m]) >= CLEARANCE * h);
            if clear && contains(p, q) {
                out.push(q);
            }
        }
    }
    out
}

/// Counter-clockwise triangles (indices: the polygon's vertices, then `inner`) of the
/// constrained Delaunay triangulation inside the polygon. `None` if spade merged two points
/// or a side cannot be a constraint.
fn triangulate(poly: &[DVec2], inner: &[DVec2]) -> Option<Vec<[usize; 3]>> {
    let m = poly.len();
    let mut cdt = ConstrainedDelaunayTriangulation::<Point2<f64>>::new();
    let mut handles = Vec::with_capacity(m + inner.len());
    for q in poly.iter().chain(inner) {
        handles.push(cdt.insert(Point2::new(q.x, q.y)).ok()?);
    }
    if cdt.num_vertices() != handles.len() {
        return None;
    }
    for i in 0..m {
        let (a, b) = (handles[i], handles[(i + 1) % m]);
        if !cdt.can_add_constraint(a, b) {
            return None;
        }
        cdt.add_constraint(a, b);
    }
    let index: std::collections::HashMap<_, usize> =
        handles.iter().enumerate().map(|(k, &h)| (h, k)).collect();
    let all: Vec<DVec2> = poly.iter().chain(inner).copied().collect();
    let tris: Vec<[usize; 3]> = cdt
        .inner_faces()
        .map(|f| f.vertices().map(|v| index[&v.fix()]))
        .filter(|t| {
            let c = (all[t[0]] + all[t[1]] + all[t[2]]) / 3.0;
            contains(poly, c)
        })
        .collect();
    Some(tris)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A regular 24-gon of side h: the patch covers exactly its area, with interior vertices
    /// and no sliver near the loop.
    #[test]
    fn regular_polygon_is_covered_by_its_triangles() {
        let (m, h) = (24, 1.0);
        let r = h / (2.0 * (std::f64::consts::PI / m as f64).sin());
        let poly: Vec<DVec2> = (0..m)
            .map(|k| {
                let a = std::f64::consts::TAU * k as f64 / m as f64;
                r * DVec2::new(a.cos(), a.sin())
            })
            .collect();
        assert!(is_simple_ccw(&poly));
        let inner = lattice_inside(&poly, h);
        // The disk of radius r − h/2 ≈ 3.33 holds 37 lattice points.
        assert_eq!(inner.len(), 37);
        let tris = triangulate(&poly, &inner).unwrap();
        let all: Vec<DVec2> = poly.iter().chain(&inner).copied().collect();
        let area: f64 = tris
            .iter()
            .map(|t| 0.5 * (all[t[1]] - all[t[0]]).perp_dot(all[t[2]] - all[t[0]]))
            .sum();
        let polygon: f64 = 0.5
            * (0..m)
                .map(|i| poly[i].perp_dot(poly[(i + 1) % m]))
                .sum::<f64>();
        assert!(
            (area - polygon).abs() < 1e-9 * polygon,
            "{area} vs {polygon}"
        );
        assert!(
            tris.iter().all(|t| {
                (all[t[1]] - all[t[0]]).perp_dot(all[t[2]] - all[t[0]]) > 0.05 * h * h
            })
        );
        // Euler: a disk triangulated with V vertices (B on the boundary) has 2V − B − 2 faces.
        assert_eq!(tris.len(), 2 * all.len() - m - 2);
    }

    #[test]
    fn folded_or_clockwise_loops_are_refused() {
        let square = [
            DVec2::new(0.0, 0.0),
            DVec2::new(1.0, 0.0),
            DVec2::new(1.0, 1.0),
            DVec2::new(0.0, 1.0),
        ];
        assert!(is_simple_ccw(&square));
        let cw: Vec<DVec2> = square.iter().rev().copied().collect();
        assert!(!is_simple_ccw(&cw));
        let bow = [square[0], square[2], square[1], square[3]];
        assert!(!is_simple_ccw(&bow));
    }
}
