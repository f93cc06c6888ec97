//! The input surface as the output sees it: closest points on the working mesh, and its
//! boundary as arc-length-parametrized loops with their corners.

use crate::closest::{TriangleTree, closest_on_segment};
use crate::extract::Extracted;
use crate::prepare::Working;
use glam::DVec3;

/// A point on a boundary loop: loop index and arc length from the loop's first vertex.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArcPoint {
    pub lp: usize,
    pub s: f64,
}

/// The closest boundary point of [`Surface::on_boundary`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoundaryHit {
    pub point: DVec3,
    pub at: ArcPoint,
    /// The working-mesh boundary edge it lies on.
    pub edge: [usize; 2],
}

/// Where output vertices go: boundary vertices onto the input boundary polyline, corners onto
/// their corner, the rest onto the nearest point of the surface.
pub struct Surface<'a> {
    w: &'a Working,
    tree: &'a TriangleTree,
    /// Boundary edges of the working mesh as (a, b) vertex pairs, loop by loop.
    boundary: Vec<[usize; 2]>,
    /// Per boundary edge: its loop and its position in the loop.
    edge_at: Vec<(usize, usize)>,
    /// Per loop: arc length at each of its vertices, then the loop's total length.
    arc: Vec<Vec<f64>>,
    /// Working vertices that are boundary corners of the lattice.
    corner: &'a [bool],
    boundary_tree: TriangleTree,
}

impl<'a> Surface<'a> {
    pub fn new(w: &'a Working, tree: &'a TriangleTree, corner: &'a [bool]) -> Self {
        let p = &w.data.positions;
        let loops = w.data.mesh.boundary_loops();
        let mut boundary = Vec::new();
        let mut edge_at = Vec::new();
        let mut arc = Vec::with_capacity(loops.len());
        for (l, lp) in loops.iter().enumerate() {
            let mut s = vec![0.0];
            for i in 0..lp.len() {
                let (a, b) = (lp[i], lp[(i + 1) % lp.len()]);
                boundary.push([a, b]);
                edge_at.push((l, i));
                s.push(s[i] + p[a].distance(p[b]));
            }
            arc.push(s);
        }
        // Degenerate triangles (a, b, b) make the segment tree reuse the triangle tree.
        let boundary_tree =
            TriangleTree::from_soup(boundary.iter().map(|&[a, b]| [p[a], p[b], p[b]]).collect());
        Self {
            w,
            tree,
            boundary,
            edge_at,
            arc,
            corner,
            boundary_tree,
        }
    }

    pub fn on_surface(&self, x: DVec3) -> DVec3 {
        self.tree.closest(x).map_or(x, |c| c.point)
    }

    /// Closest point on the boundary: where it lies on its loop, and on which working edge.
    pub fn on_boundary(&self, x: DVec3) -> Option<BoundaryHit> {
        let c = self.boundary_tree.closest(x)?;
        let [a, b] = self.boundary[c.triangle];
        let p = &self.w.data.positions;
        let point = closest_on_segment(x, p[a], p[b]);
        let (lp, i) = self.edge_at[c.triangle];
        Some(BoundaryHit {
            point,
            at: ArcPoint {
                lp,
                s: self.arc[lp][i] + point.distance(p[a]),
            },
            edge: [a, b],
        })
    }

    /// The corner at an end of `hit`'s edge within `radius` of it, if any.
    pub fn corner_near(&self, hit: &BoundaryHit, radius: f64) -> Option<DVec3> {
        let p = &self.w.data.positions;
        hit.edge
            .iter()
            .map(|&v| p[v])
            .zip(hit.edge.map(|v| self.corner[v]))
            .find(|&(x, corner)| corner && x.distance(hit.point) < radius)
            .map(|(x, _)| x)
    }

    /// The closest boundary point to `x` (`x` itself on a closed surface).
    pub fn onto_boundary(&self, x: DVec3) -> DVec3 {
        self.on_boundary(x).map_or(x, |b| b.point)
    }

    /// Total length of boundary loop `lp`.
    pub fn loop_length(&self, lp: usize) -> f64 {
        *self.arc[lp].last().unwrap_or(&0.0)
    }

    /// The boundary point at arc length `s` (taken modulo the loop length).
    pub fn point_at(&self, at: ArcPoint) -> DVec3 {
        let s = &self.arc[at.lp];
        let lp = &self.w.data.mesh.boundary_loops()[at.lp];
        let p = &self.w.data.positions;
        let t =
            at.s.rem_euclid(self.loop_length(at.lp).max(f64::MIN_POSITIVE));
        let i = s
            .partition_point(|&x| x <= t)
            .saturating_sub(1)
            .min(lp.len() - 1);
        let (a, b) = (p[lp[i]], p[lp[(i + 1) % lp.len()]]);
        let len = s[i + 1] - s[i];
        let f = if len > 0.0 { (t - s[i]) / len } else { 0.0 };
        a.lerp(b, f.clamp(0.0, 1.0))
    }

    /// Corners strictly inside the forward arc from `from` to `from.s + length`, as arc
    /// lengths measured from `from`, in order.
    pub fn corners_along(&self, from: ArcPoint, length: f64) -> Vec<f64> {
        let lp = &self.w.data.mesh.boundary_loops()[from.lp];
        let total = self.loop_length(from.lp);
        let tol = 1e-9 * total.max(1.0);
        let mut out: Vec<f64> = lp
            .iter()
            .enumerate()
            .filter(|&(_, &v)| self.corner[v])
            .map(|(i, _)| (self.arc[from.lp][i] - from.s).rem_euclid(total))
            .filter(|&d| d > tol && d < length - tol)
            .collect();
        out.sort_by(f64::total_cmp);
        out
    }

    pub fn project(&self, ex: &Extracted, v: usize) -> DVec3 {
        let x = ex.positions[v];
        if ex.corner[v] {
            // The corner member nearest to the cluster centre.
            let p = &self.w.data.positions;
            return ex.members[v]
                .iter()
                .filter(|&&u| self.corner[u])
                .map(|&u| p[u])
                .min_by(|a, b| a.distance(x).total_cmp(&b.distance(x)))
                .unwrap_or(x);
        }
        if ex.on_boundary[v] {
            return self.onto_boundary(x);
        }
        self.on_surface(x)
    }
}
