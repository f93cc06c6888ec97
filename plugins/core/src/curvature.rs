//! Principal curvatures from the normal-cycle shape operator (Cohen-Steiner & Morvan 2003;
//! thesis eq. 4.3): at each vertex, W = 1/|B| Σₑ β(e) |e ∩ B| ēēᵀ over the edges of the
//! surface patch inside the ball B of radius r around the vertex.
//!
//! Conventions:
//! - β(e) is the signed dihedral angle, positive where the surface bends away from its normal
//!   (convex seen from the normal side), so κ > 0 on a sphere with outward normals.
//! - The edge tensor's eigenvector of the larger tangent eigenvalue is the direction of the
//!   *minimum* curvature: an edge folds the surface across itself, so the directions are
//!   swapped. [`PrincipalCurvature`] holds them already swapped back.
//! - κ₁ ≥ κ₂ (signed); d₁, d₂ are unit tangent vectors, d₁ × d₂ = ±n.
//!
//! A one-ring ball is too noisy for field design; use a radius of a few edge lengths
//! (about the target quad size for remeshing).

use crate::mesh::{DVec3, MeshError, PolyMesh};
use glam::{DMat3, DVec2};
use rayon::prelude::*;

/// Principal curvatures and directions at a point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PrincipalCurvature {
    /// Maximum (signed) curvature.
    pub k1: f64,
    /// Minimum (signed) curvature.
    pub k2: f64,
    /// Unit direction of `k1`, tangent.
    pub d1: DVec3,
    /// Unit direction of `k2`, tangent.
    pub d2: DVec3,
    /// Unit normal the directions are tangent to.
    pub normal: DVec3,
}

impl PrincipalCurvature {
    /// |κ₁ − κ₂|: how well the principal directions are defined (0 at umbilics).
    pub fn anisotropy(&self) -> f64 {
        (self.k1 - self.k2).abs()
    }
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CurvatureError {
    #[error("curvature radius must be positive and finite, got {0}")]
    BadRadius(f64),
    #[error(transparent)]
    Mesh(#[from] MeshError),
}

/// Per-vertex normal-cycle shape operators W (symmetric 3×3, eq. 4.3) for a ball of `radius`.
///
/// The ball is grown over the mesh from the vertex (so it never jumps across a gap to another
/// sheet) and clipped exactly: edge lengths and face areas inside the ball.
pub fn shape_operators(
    mesh: &PolyMesh,
    p: &[DVec3],
    radius: f64,
) -> Result<Vec<DMat3>, CurvatureError> {
    if !(radius > 0.0 && radius.is_finite()) {
        return Err(CurvatureError::BadRadius(radius));
    }
    mesh.check_positions(p)?;
    let edges = edge_tensors(mesh, p);
    let ops = (0..mesh.n_vertices())
        .into_par_iter()
        .map_init(
            || Scratch::new(mesh),
            |s, v| ball_operator(mesh, p, &edges, radius, v, s),
        )
        .collect();
    Ok(ops)
}

/// Principal curvatures per vertex, tangent to the area-weighted vertex normal.
pub fn vertex_curvatures(
    mesh: &PolyMesh,
    p: &[DVec3],
    radius: f64,
) -> Result<Vec<PrincipalCurvature>, CurvatureError> {
    let ops = shape_operators(mesh, p, radius)?;
    Ok(ops
        .iter()
        .enumerate()
        .map(|(v, w)| principal_from_operator(w, mesh.vertex_normal(p, v)))
        .collect())
}

/// Principal curvatures per face from the mean of its vertices' operators (tensors average
/// correctly, unlike directions), tangent to the face normal.
pub fn face_curvatures(mesh: &PolyMesh, p: &[DVec3], ops: &[DMat3]) -> Vec<PrincipalCurvature> {
    (0..mesh.n_faces())
        .map(|f| {
            let face = mesh.face(f);
            let w = face.iter().map(|&v| ops[v]).fold(DMat3::ZERO, |a, b| a + b)
                * (1.0 / face.len() as f64);
            principal_from_operator(&w, mesh.face_normal(p, f))
        })
        .collect()
}

/// Principal curvatures from a normal-cycle operator restricted to the plane normal to `n`.
pub fn principal_from_operator(w: &DMat3, n: DVec3) -> PrincipalCurvature {
    let n = if n.length_squared() > 0.0 {
        n.normalize()
    } else {
        DVec3::Z
    };
    // Restrict to the tangent plane, then make n a clearly separated eigenvector so a zero
    // principal curvature (cylinder) cannot mix the normal into the tangent eigenvectors.
    let proj = DMat3::IDENTITY - outer(n, n);
    let wt = proj * *w * proj;
    let lift = 2.0 * frobenius(w) + f64::MIN_POSITIVE.sqrt();
    let (vals, vecs) = symmetric_eigen3(&(wt + outer(n, n) * lift));
    let normal_idx = (0..3)
        .max_by(|&a, &b| vecs[a].dot(n).abs().total_cmp(&vecs[b].dot(n).abs()))
        .unwrap_or(2);
    let mut tangent: Vec<(f64, DVec3)> = (0..3)
        .filter(|&k| k != normal_idx)
        .map(|k| (vals[k], vecs[k]))
        .collect();
    tangent.sort_by(|a, b| b.0.total_cmp(&a.0));
    let (lam_big, e_big) = tangent[0];
    let lam_small = tangent[1].0;
    let e_big = tangent_unit(e_big, n);
    // Swap back: the eigenvector of the larger value points along the smaller curvature.
    let d1 = n.cross(e_big).normalize_or_zero();
    PrincipalCurvature {
        k1: lam_big,
        k2: lam_small,
        d1,
        d2: e_big,
        normal: n,
    }
}

/// Eigen-decomposition of a symmetric 3×3 matrix (nalgebra's `SymmetricEigen`): eigenvalues
/// and orthonormal eigenvectors (unsorted, `vecs[k]` belongs to `vals[k]`).
pub fn symmetric_eigen3(a: &DMat3) -> ([f64; 3], [DVec3; 3]) {
    // Symmetrize: callers may pass a matrix with round-off asymmetry.
    let m = nalgebra::Matrix3::from_fn(|i, j| 0.5 * (a.col(j)[i] + a.col(i)[j]));
    let eig = nalgebra::SymmetricEigen::new(m);
    let vals = [0, 1, 2].map(|k| eig.eigenvalues[k]);
    let vecs = [0, 1, 2].map(|k| {
        let c = eig.eigenvectors.column(k);
        DVec3::new(c[0], c[1], c[2])
    });
    (vals, vecs)
}

/// Eigen-decomposition of the symmetric 2×2 matrix [[xx, xy], [xy, yy]] in closed form: the
/// eigenvalues, larger first, and the unit eigenvector of the larger (the other is its
/// perpendicular). The one place for it: the stress estimates and the Airy potential's
/// principal directions both call it.
pub fn symmetric_eigen2(xx: f64, xy: f64, yy: f64) -> ([f64; 2], glam::DVec2) {
    let mean = 0.5 * (xx + yy);
    let radius = (0.25 * (xx - yy) * (xx - yy) + xy * xy).sqrt();
    let angle = 0.5 * (2.0 * xy).atan2(xx - yy);
    (
        [mean + radius, mean - radius],
        glam::DVec2::new(angle.cos(), angle.sin()),
    )
}

fn outer(a: DVec3, b: DVec3) -> DMat3 {
    DMat3::from_cols(a * b.x, a * b.y, a * b.z)
}

fn frobenius(m: &DMat3) -> f64 {
    (m.x_axis.length_squared() + m.y_axis.length_squared() + m.z_axis.length_squared()).sqrt()
}

/// `v` projected into the plane normal to `n`, unit; any tangent if `v` is (nearly) normal.
fn tangent_unit(v: DVec3, n: DVec3) -> DVec3 {
    let t = v - n * v.dot(n);
    if t.length_squared() > 1e-24 {
        t.normalize()
    } else {
        n.any_orthonormal_vector()
    }
}

/// Per edge: β(e) ēēᵀ (zero on the boundary), the part of the operator that does not depend
/// on the ball.
fn edge_tensors(mesh: &PolyMesh, p: &[DVec3]) -> Vec<DMat3> {
    (0..mesh.n_edges())
        .into_par_iter()
        .map(|e| {
            let [Some(f0), Some(f1)] = mesh.edge_faces(e) else {
                return DMat3::ZERO;
            };
            let h = mesh.edge_halfedge(e);
            let d = p[mesh.he_target(h)] - p[mesh.he_origin(h)];
            let (n0, n1) = (mesh.face_normal(p, f0), mesh.face_normal(p, f1));
            let c = n0.cross(n1);
            // f0 lies left of h: with outward normals a convex fold gives (n0 × n1)·d > 0.
            let beta = c.length().atan2(n0.dot(n1)) * c.dot(d).signum();
            let u = d.normalize_or_zero();
            outer(u, u) * beta
        })
        .collect()
}

/// Visit marks reused across vertices (one per rayon worker).
struct Scratch {
    vertex: Vec<u32>,
    face: Vec<u32>,
    edge: Vec<u32>,
    stamp: u32,
    stack: Vec<usize>,
}

impl Scratch {
    fn new(mesh: &PolyMesh) -> Self {
        Self {
            vertex: vec![0; mesh.n_vertices()],
            face: vec![0; mesh.n_faces()],
            edge: vec![0; mesh.n_edges()],
            stamp: 0,
            stack: Vec::new(),
        }
    }
}

fn ball_operator(
    mesh: &PolyMesh,
    p: &[DVec3],
    edges: &[DMat3],
    r: f64,
    v: usize,
    s: &mut Scratch,
) -> DMat3 {
    s.stamp += 1;
    let stamp = s.stamp;
    let q = p[v];
    let mut sum = DMat3::ZERO;
    let mut area = 0.0;
    s.vertex[v] = stamp;
    s.stack.clear();
    s.stack.push(v);
    while let Some(u) = s.stack.pop() {
        for h in mesh.vertex_outgoing(u) {
            let Some(f) = mesh.he_face(h) else { continue };
            if s.face[f] == stamp {
                continue;
            }
            s.face[f] = stamp;
            area += polygon_ball_area(mesh.face(f), p, q, r);
            for e in mesh.face_edges(f) {
                if s.edge[e] != stamp {
                    s.edge[e] = stamp;
                    let [a, b] = mesh.edge(e);
                    let len = segment_in_ball(p[a], p[b], q, r);
                    if len > 0.0 {
                        sum += edges[e] * len;
                    }
                }
            }
            for &w in mesh.face(f) {
                if s.vertex[w] != stamp && p[w].distance_squared(q) < r * r {
                    s.vertex[w] = stamp;
                    s.stack.push(w);
                }
            }
        }
    }
    if area > 0.0 {
        sum * (1.0 / area)
    } else {
        DMat3::ZERO
    }
}

/// Length of the segment `a b` inside the ball (q, r).
fn segment_in_ball(a: DVec3, b: DVec3, q: DVec3, r: f64) -> f64 {
    let d = b - a;
    let len2 = d.length_squared();
    if len2 == 0.0 {
        return 0.0;
    }
    let f = a - q;
    let (bb, cc) = (f.dot(d), f.length_squared() - r * r);
    let disc = bb * bb - len2 * cc;
    if disc <= 0.0 {
        return 0.0;
    }
    let sq = disc.sqrt();
    let t0 = ((-bb - sq) / len2).max(0.0);
    let t1 = ((-bb + sq) / len2).min(1.0);
    (t1 - t0).max(0.0) * len2.sqrt()
}

/// Area of a (fan-triangulated) polygon inside the ball (q, r).
fn polygon_ball_area(face: &[usize], p: &[DVec3], q: DVec3, r: f64) -> f64 {
    let o = p[face[0]];
    face[1..]
        .windows(2)
        .map(|w| triangle_ball_area(o, p[w[0]], p[w[1]], q, r))
        .sum()
}

/// Exact area of triangle ∩ ball: the ball cuts the triangle's plane in a disc.
fn triangle_ball_area(a: DVec3, b: DVec3, c: DVec3, q: DVec3, r: f64) -> f64 {
    let n = (b - a).cross(c - a);
    let n_len = n.length();
    if n_len == 0.0 {
        return 0.0;
    }
    let n = n / n_len;
    let dist = (q - a).dot(n);
    if dist.abs() >= r {
        return 0.0;
    }
    let rho = (r * r - dist * dist).sqrt();
    let centre = q - n * dist;
    let x = (b - a).normalize();
    let y = n.cross(x);
    let to2 = |pt: DVec3| {
        let d = pt - centre;
        DVec2::new(d.dot(x), d.dot(y))
    };
    let (a2, b2, c2) = (to2(a), to2(b), to2(c));
    (disc_sector_triangle(a2, b2, rho)
        + disc_sector_triangle(b2, c2, rho)
        + disc_sector_triangle(c2, a2, rho))
    .abs()
}

/// Signed area of (triangle O a b) ∩ (disc at O of radius r); summing it over a polygon's
/// edges gives the polygon ∩ disc area.
fn disc_sector_triangle(a: DVec2, b: DVec2, r: f64) -> f64 {
    // A point at the centre (the ball is often centred on a triangle corner) spans no
    // sector; its round-off direction must not produce a spurious angle.
    let tiny = 1e-9 * r;
    let sector = |u: DVec2, v: DVec2| {
        if u.length() < tiny || v.length() < tiny {
            0.0
        } else {
            0.5 * r * r * u.perp_dot(v).atan2(u.dot(v))
        }
    };
    let d = b - a;
    let dd = d.length_squared();
    if dd == 0.0 {
        return 0.0;
    }
    let (bb, cc) = (a.dot(d), a.length_squared() - r * r);
    let disc = bb * bb - dd * cc;
    if disc <= 0.0 {
        return sector(a, b);
    }
    let sq = disc.sqrt();
    let (t0, t1) = ((-bb - sq) / dd, (-bb + sq) / dd);
    if t1 <= 0.0 || t0 >= 1.0 {
        return sector(a, b);
    }
    let p0 = a + d * t0.max(0.0);
    let p1 = a + d * t1.min(1.0);
    sector(a, p0) + 0.5 * p0.perp_dot(p1) + sector(p1, b)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::MeshData;
    use crate::mesh::primitives::{
        cylinder_patch, hypar_height, lift, paraboloid_height, quad_grid, sphere_patch,
        torus_patch, triangulate_quads,
    };

    /// Analytic principal curvatures (our sign convention) and the κ₁ direction, if defined.
    struct Truth {
        k1: f64,
        k2: f64,
        d1: Option<DVec3>,
    }

    /// Max |Δκ| and max angle (degrees) of d₁ over vertices at least `margin` from the boundary.
    fn errors(
        data: &MeshData,
        radius: f64,
        margin: f64,
        truth: impl Fn(DVec3) -> Truth,
    ) -> (f64, f64) {
        let curv = vertex_curvatures(&data.mesh, &data.positions, radius).unwrap();
        let boundary: Vec<DVec3> = data
            .mesh
            .boundary_vertices()
            .iter()
            .map(|&v| data.positions[v])
            .collect();
        let (mut dk, mut da) = (0.0f64, 0.0f64);
        for (v, c) in curv.iter().enumerate() {
            let x = data.positions[v];
            if boundary.iter().any(|b| b.distance(x) < margin) {
                continue;
            }
            let t = truth(x);
            dk = dk.max((c.k1 - t.k1).abs()).max((c.k2 - t.k2).abs());
            if let Some(d) = t.d1 {
                let cos = c.d1.dot(d.normalize()).abs().min(1.0);
                da = da.max(cos.acos().to_degrees());
            }
            assert!(c.d1.dot(c.normal).abs() < 1e-9 && c.d2.dot(c.normal).abs() < 1e-9);
            assert!((c.d1.dot(c.d2)).abs() < 1e-9 && c.k1 >= c.k2);
        }
        (dk, da)
    }

    /// Height field z = f(x, y) with upward normal: κ = −eigenvalues of I⁻¹ II.
    fn height_truth(fx: f64, fy: f64, fxx: f64, fxy: f64, fyy: f64) -> Truth {
        let w = (1.0 + fx * fx + fy * fy).sqrt();
        let (e, f, g) = (1.0 + fx * fx, fx * fy, 1.0 + fy * fy);
        let (l, m, n) = (fxx / w, fxy / w, fyy / w);
        let det = e * g - f * f;
        let s11 = (g * l - f * m) / det;
        let s12 = (g * m - f * n) / det;
        let s21 = (e * m - f * l) / det;
        let s22 = (e * n - f * m) / det;
        let (half_tr, d) = (0.5 * (s11 + s22), s11 * s22 - s12 * s21);
        let root = (half_tr * half_tr - d).max(0.0).sqrt();
        let lam_min = half_tr - root;
        let v1 = DVec2::new(s12, lam_min - s11);
        let v2 = DVec2::new(lam_min - s22, s21);
        let v = if v1.length() > v2.length() { v1 } else { v2 };
        let dir = DVec3::new(1.0, 0.0, fx) * v.x + DVec3::new(0.0, 1.0, fy) * v.y;
        Truth {
            k1: -lam_min,
            k2: -(half_tr + root),
            d1: (root > 1e-9).then_some(dir),
        }
    }

    fn grid_surface(n: usize, size: f64, h: impl Fn(f64, f64) -> f64) -> MeshData {
        let mut d = quad_grid(n, n, size, size);
        lift(&mut d, h);
        triangulate_quads(&d)
    }

    /// Errors at n and 4n cells, radius shrinking like √h so both error terms
    /// (curvature variation ~ r, discretization ~ h/r) go to zero.
    fn refinement(
        n: usize,
        extent: f64,
        build: impl Fn(usize) -> MeshData,
        truth: impl Fn(DVec3) -> Truth + Copy,
    ) -> [(f64, f64); 2] {
        [n, 4 * n].map(|k| {
            let h = extent / k as f64;
            // 4 edge lengths on the coarse mesh, 8 on the fine one.
            let r = 4.0 * (h * extent / n as f64).sqrt();
            errors(&build(k), r, 0.3 * extent, truth)
        })
    }

    #[test]
    fn symmetric_eigen_decomposition() {
        let a = DMat3::from_cols_array(&[4.0, 1.0, -2.0, 1.0, 2.0, 0.5, -2.0, 0.5, -3.0]);
        let (vals, vecs) = symmetric_eigen3(&a);
        for k in 0..3 {
            assert!((a * vecs[k] - vecs[k] * vals[k]).length() < 1e-12);
            assert!((vecs[k].length() - 1.0).abs() < 1e-12);
            assert!(vecs[k].dot(vecs[(k + 1) % 3]).abs() < 1e-12);
        }
        let trace: f64 = vals.iter().sum();
        assert!((trace - 3.0).abs() < 1e-12);
        // Repeated eigenvalues and an already diagonal matrix.
        let (vals, _) = symmetric_eigen3(&DMat3::from_diagonal(DVec3::new(2.0, 2.0, -1.0)));
        assert_eq!(vals, [2.0, 2.0, -1.0]);
    }

    #[test]
    fn ball_clipping_is_exact() {
        // Unit right triangle, ball of radius 0.5 at the right-angle corner: a quarter disc.
        let (a, b, c) = (DVec3::ZERO, DVec3::X, DVec3::Y);
        let quarter = triangle_ball_area(a, b, c, DVec3::ZERO, 0.5);
        assert!((quarter - std::f64::consts::PI * 0.25 / 4.0).abs() < 1e-14);
        // Ball off the plane by 0.3: the disc has radius 0.4.
        let off = triangle_ball_area(a, b, c, DVec3::new(0.0, 0.0, 0.3), 0.5);
        assert!((off - std::f64::consts::PI * 0.16 / 4.0).abs() < 1e-14);
        assert_eq!(
            triangle_ball_area(a, b, c, DVec3::new(5.0, 5.0, 0.0), 1.0),
            0.0
        );
        let whole = triangle_ball_area(a, b, c, DVec3::splat(0.2), 10.0);
        assert!((whole - 0.5).abs() < 1e-12);
        assert!(
            (segment_in_ball(-DVec3::X, DVec3::X * 3.0, DVec3::Y * 0.6, 1.0) - 1.6).abs() < 1e-14
        );
        assert_eq!(
            segment_in_ball(DVec3::X * 2.0, DVec3::X * 3.0, DVec3::ZERO, 1.0),
            0.0
        );
    }

    #[test]
    fn bad_radius_is_an_error() {
        let d = triangulate_quads(&quad_grid(2, 2, 1.0, 1.0));
        for r in [0.0, -1.0, f64::NAN] {
            assert!(matches!(
                vertex_curvatures(&d.mesh, &d.positions, r),
                Err(CurvatureError::BadRadius(_))
            ));
        }
    }

    #[test]
    fn flat_plane_has_zero_curvature() {
        let d = triangulate_quads(&quad_grid(6, 6, 1.0, 1.0));
        for c in vertex_curvatures(&d.mesh, &d.positions, 0.3).unwrap() {
            assert!(c.k1.abs() < 1e-12 && c.k2.abs() < 1e-12);
            assert!((c.normal - DVec3::Z).length() < 1e-12);
        }
    }

    #[test]
    fn sphere_is_umbilic_with_positive_curvature() {
        // Cap of the unit sphere, outward normals: κ₁ = κ₂ = 1.
        let e = refinement(
            16,
            1.0,
            |n| triangulate_quads(&sphere_patch(1.0, n)),
            |_| Truth {
                k1: 1.0,
                k2: 1.0,
                d1: None,
            },
        );
        assert!(e[1].0 < e[0].0 && e[1].0 < 0.01, "{e:?}");
    }

    #[test]
    fn cylinder_curvature_and_directions() {
        // Radius 2 over 2 rad, outward normals: κ₁ = 1/2 around, κ₂ = 0 along the axis.
        let e = refinement(
            12,
            4.0,
            |n| triangulate_quads(&cylinder_patch(2.0, 4.0, 2.0, n, n)),
            |x| Truth {
                k1: 0.5,
                k2: 0.0,
                d1: Some(DVec3::new(-x.y, x.x, 0.0)),
            },
        );
        assert!(e[1].0 < e[0].0 && e[1].0 < 0.003, "{e:?}");
        assert!(e[1].1 < 0.01, "{e:?}");
    }

    #[test]
    fn paraboloid_curvature_and_directions() {
        let (a, b) = (0.6, 0.2);
        let e = refinement(
            16,
            4.0,
            |n| grid_surface(n, 4.0, paraboloid_height(a, b)),
            |x| height_truth(a * x.x, b * x.y, a, 0.0, b),
        );
        assert!(e[1].0 < e[0].0 && e[1].0 < 0.04, "{e:?}");
        assert!(e[1].1 < e[0].1 && e[1].1 < 1.0, "{e:?}");
    }

    #[test]
    fn hypar_curvature_and_directions() {
        let c = 0.4;
        let e = refinement(
            16,
            4.0,
            |n| grid_surface(n, 4.0, hypar_height(c)),
            |x| height_truth(c * x.y, c * x.x, 0.0, c, 0.0),
        );
        assert!(e[1].0 < e[0].0 && e[1].0 < 0.02, "{e:?}");
        assert!(e[1].1 < e[0].1 && e[1].1 < 0.05, "{e:?}");
    }

    #[test]
    fn torus_curvature_and_directions() {
        // Outer part of a torus R = 3, r = 1: κ = 1/r along the meridian, cos v/(R + r cos v)
        // along the parallel.
        let (big, small) = (3.0, 1.0);
        let e = refinement(
            12,
            1.6,
            |n| triangulate_quads(&torus_patch(big, small, (-0.5, 0.5), (-0.8, 0.8), n, n)),
            |x| {
                let rho = x.truncate().length();
                let (cos_v, sin_v) = ((rho - big) / small, x.z / small);
                let u = x.y.atan2(x.x);
                Truth {
                    k1: 1.0 / small,
                    k2: cos_v / (big + small * cos_v),
                    d1: Some(DVec3::new(-sin_v * u.cos(), -sin_v * u.sin(), cos_v)),
                }
            },
        );
        assert!(e[1].0 < e[0].0 && e[1].0 < 0.01, "{e:?}");
        assert!(e[1].1 < e[0].1 && e[1].1 < 0.01, "{e:?}");
    }
}
