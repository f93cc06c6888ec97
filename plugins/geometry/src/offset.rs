//! Offset meshes and node axes (thesis §2.1.3): what conical and circular meshes are for.
//!
//! - A conical mesh has a *face offset*: every face plane moved by d along its normal, and the
//!   planes around a vertex still meet in one point, v + d·a/γ on the cone axis a. The offset
//!   vertex is the least-squares point of those planes; its distance from them is the offset
//!   error, zero exactly for a conical vertex (the cone on the faces' side: the normals are
//!   the faces' own).
//! - A circular mesh has a *vertex offset*: unit node axes nᵢ with nⱼ the mirror image of nᵢ
//!   in the bisector plane of every edge ij, so that vᵢ + d·nᵢ is circular again for every d.
//!   They are propagated from one vertex along a spanning tree; around a circular face the
//!   mirrors compose to the identity, and the angle by which they miss it (the holonomy of a
//!   test vector) is the vertex-offset error.
//!
//! The node axes (the offset direction at each vertex) are what a gridshell's nodes are built
//! around: member symmetry planes contain them, and they are torsion free by construction.

use nervi_core::mesh::{DVec3, PolyMesh};

/// Regularization of the least-squares plane intersection towards v + d·n (a star of fewer
/// than three independent planes leaves the point free along their common direction).
const REGULARIZATION: f64 = 1e-6;

/// The face offset at distance `d`: per vertex the least-squares point of its faces' planes
/// moved by `d`, and the largest distance of that point from one of them (m). Where fewer than
/// three faces meet (the boundary), the planes leave the point free along a line or in a
/// plane; there the offset edges to neighbours already placed are also asked to stay parallel
/// to the mesh's edges (the defining property of an offset: corresponding edges parallel), so
/// that the faces at the boundary get the same face angles as the mesh's.
pub fn face_offset(mesh: &PolyMesh, p: &[DVec3], d: f64) -> (Vec<DVec3>, Vec<f64>) {
    let normals: Vec<DVec3> = (0..mesh.n_faces())
        .map(|f| mesh.face_normal(p, f))
        .collect();
    let planes = |v: usize| -> Vec<(DVec3, f64)> {
        mesh.vertex_outgoing(v)
            .filter_map(|h| mesh.he_face(h))
            .map(|f| (normals[f], normals[f].dot(p[v]) + d))
            .collect()
    };
    let n = mesh.n_vertices();
    let (mut x, mut err) = (vec![DVec3::ZERO; n], vec![0.0; n]);
    let mut placed = vec![false; n];
    // Vertices with three or more faces first, then the rest in rounds from placed neighbours.
    let mut rounds: Vec<Vec<usize>> = vec![(0..n).filter(|&v| planes(v).len() >= 3).collect()];
    for _ in 0..3 {
        rounds.push((0..n).filter(|&v| planes(v).len() < 3).collect());
    }
    for (round, vertices) in rounds.iter().enumerate() {
        let mut now = Vec::new();
        for &v in vertices {
            let from_placed = mesh.vertex_neighbors(v).into_iter().any(|u| placed[u]);
            if placed[v] || (round > 0 && round < rounds.len() - 1 && !from_placed) {
                continue;
            }
            let ps = planes(v);
            let start = p[v] + d * mesh.vertex_normal(p, v);
            let mut m = glam::DMat3::from_diagonal(DVec3::splat(REGULARIZATION));
            let mut rhs = REGULARIZATION * start;
            for &(nf, c) in &ps {
                m += glam::DMat3::from_cols(nf * nf.x, nf * nf.y, nf * nf.z);
                rhs += nf * c;
            }
            if round > 0 {
                // |(x − xᵤ) × ê|² for placed neighbours u, ê along the mesh's edge u → v.
                for u in mesh.vertex_neighbors(v).into_iter().filter(|&u| placed[u]) {
                    if let Some(e) = (p[v] - p[u]).try_normalize() {
                        let proj = glam::DMat3::IDENTITY
                            - glam::DMat3::from_cols(e * e.x, e * e.y, e * e.z);
                        m += proj;
                        rhs += proj * x[u];
                    }
                }
            }
            let xv = if m.determinant().abs() > 1e-300 {
                m.inverse() * rhs
            } else {
                start
            };
            x[v] = xv;
            err[v] = ps
                .iter()
                .map(|&(nf, c)| (nf.dot(xv) - c).abs())
                .fold(0.0, f64::max);
            now.push(v);
        }
        for v in now {
            placed[v] = true;
        }
    }
    (x, err)
}

/// `n` mirrored in the bisector plane of the edge from `a` to `b`.
fn mirror(n: DVec3, a: DVec3, b: DVec3) -> DVec3 {
    match (b - a).try_normalize() {
        Some(e) => n - 2.0 * n.dot(e) * e,
        None => n,
    }
}

/// Node axes of the vertex offset: unit normals propagated by mirroring from the vertex
/// nearest the centroid (its vertex normal) along a breadth-first tree. Every vertex of a
/// connected mesh gets one; vertices of other components start from their own normals.
pub fn vertex_offset_axes(mesh: &PolyMesh, p: &[DVec3]) -> Vec<DVec3> {
    let n = mesh.n_vertices();
    let mut axes: Vec<Option<DVec3>> = vec![None; n];
    let centroid = p.iter().sum::<DVec3>() / n.max(1) as f64;
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| p[a].distance(centroid).total_cmp(&p[b].distance(centroid)));
    let mut queue = std::collections::VecDeque::new();
    for &seed in &order {
        if axes[seed].is_some() {
            continue;
        }
        axes[seed] = Some(mesh.vertex_normal(p, seed));
        queue.push_back(seed);
        while let Some(v) = queue.pop_front() {
            let nv = axes[v].expect("queued vertices have axes");
            for u in mesh.vertex_neighbors(v) {
                if axes[u].is_none() {
                    axes[u] = Some(mirror(nv, p[v], p[u]));
                    queue.push_back(u);
                }
            }
        }
    }
    axes.into_iter().map(|a| a.unwrap_or(DVec3::Z)).collect()
}

/// The vertex-offset error of face `f` in degrees: a test vector mirrored around the face's
/// edges comes back turned by this angle (0 for a circular face). The test vector is tilted
/// 45° from the face normal (the normal itself is kept by every bisector plane).
pub fn vertex_offset_defect_deg(mesh: &PolyMesh, p: &[DVec3], f: usize) -> f64 {
    let face = mesh.face(f);
    let normal = mesh.face_normal(p, f);
    let (u, _) = normal.any_orthonormal_pair();
    let start = (normal + u).normalize();
    let k = face.len();
    let end = (0..k).fold(start, |t, i| mirror(t, p[face[i]], p[face[(i + 1) % k]]));
    nervi_core::mesh::angle_between(start, end).to_degrees()
}

/// The vertex offset at distance `d` along the node axes.
pub fn vertex_offset(mesh: &PolyMesh, p: &[DVec3], d: f64) -> Vec<DVec3> {
    vertex_offset_axes(mesh, p)
        .iter()
        .zip(p)
        .map(|(a, v)| *v + d * *a)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::circular::circularity_stats;
    use crate::planarity::planarity_stats;
    use nervi_core::mesh::primitives::{cone_frustum_patch, noisy_quad_dome, torus_patch};

    /// A torus patch of meridians and parallels is both conical and circular: both offsets
    /// exist exactly, and the vertex offset is circular (and planar) again.
    #[test]
    fn torus_patch_has_both_offsets() {
        let t = torus_patch(3.0, 1.0, (0.0, 1.5), (-2.5, 2.0), 6, 7);
        let (x, err) = face_offset(&t.mesh, &t.positions, 1.0);
        let interior: Vec<usize> = (0..t.mesh.n_vertices())
            .filter(|&v| !t.mesh.is_boundary_vertex(v))
            .collect();
        // Up to the regularization's bias (below 1 µm at 1 m).
        assert!(interior.iter().all(|&v| err[v] < 1e-6), "{err:?}");
        // Offset by 1 m: every interior offset vertex is 1 m from its face planes.
        for &v in &interior {
            assert!(x[v].distance(t.positions[v]) >= 1.0 - 1e-6);
        }
        let defect = (0..t.mesh.n_faces())
            .map(|f| vertex_offset_defect_deg(&t.mesh, &t.positions, f))
            .fold(0.0, f64::max);
        assert!(defect < 1e-9, "{defect}");
        let off = vertex_offset(&t.mesh, &t.positions, 0.5);
        let (circ, _) = circularity_stats(&t.mesh, &off).unwrap();
        let (plan, _) = planarity_stats(&t.mesh, &off).unwrap();
        assert!(circ < 1e-9 && plan < 1e-9, "{circ} {plan}");
        // Away from the seed the axes are still unit and the offset is 0.5 m away.
        assert!(
            off.iter()
                .zip(&t.positions)
                .all(|(a, b)| (a.distance(*b) - 0.5).abs() < 1e-12)
        );
    }

    /// (The face offset of a gently curved noisy star nearly exists anyway: four normals close
    /// together nearly lie on a circle, with the apex far away. That is the axis form's
    /// weakness the angle criterion of `conical.rs` removes.)
    #[test]
    fn noisy_faces_have_no_vertex_offset_and_a_frustum_has_a_face_offset() {
        let d = noisy_quad_dome(6, 10.0, 2);
        let defect = (0..d.mesh.n_faces())
            .map(|f| vertex_offset_defect_deg(&d.mesh, &d.positions, f))
            .fold(0.0, f64::max);
        assert!(defect > 0.1, "{defect}");
        // A cone frustum of rulings and parallels is conical: its face offset exists.
        let c = cone_frustum_patch(3.0, 1.0, 2.0, 2.0, 8, 4);
        let (_, err) = face_offset(&c.mesh, &c.positions, 1.0);
        let worst = (0..c.mesh.n_vertices())
            .filter(|&v| !c.mesh.is_boundary_vertex(v))
            .map(|v| err[v])
            .fold(0.0, f64::max);
        assert!(worst < 1e-6, "{worst}"); // the regularization bias, 1 µm at 1 m
    }
}
