//! Conical vertices (thesis §2.1.3, DESIGN §4): the faces around every regular vertex are
//! tangent to a common cone of revolution, so their planes offset by a constant distance meet
//! again in a point: the mesh has a face offset (Liu et al. 2006).
//!
//! The solver uses the axis form, because it is quadratic: per vertex an auxiliary unit axis
//! aᵥ and cosine γᵥ with nₖ·aᵥ − γᵥ = 0 for the four incident face normals and aᵥ·aᵥ − 1 = 0,
//! plus nᶠ·(vₖ₊₁ − vₖ)/L = 0 and nᶠ·nᶠ = 1 on every face (as [`crate::Planarity`] writes them,
//! so that Conical works alone; with Planarity present they only weight planarity more).
//!
//! The thesis's angle criterion ω₁ + ω₃ = ω₂ + ω₄ (face angles in cyclic order) is the
//! reported metric. On planar quads it is equivalent to the axis form only for non-degenerate
//! stars: a flat star (one normal) or a star with a flat edge (two equal normals, and any
//! three normals lie on a circle) satisfies the axis form whatever its angles, and stars near
//! those — gently curved surfaces with noise of the order of the bending — can converge to
//! axis-form solutions whose cone touches a face plane outside the face's sector, missing the
//! angle criterion by twice that overshoot. Their face offset still exists, so a second metric,
//! the spread of the normals' angles to the best axis, measures what the rows enforce.
//! Only interior vertices of valence 4 whose faces are all quads get cone rows.

use crate::planarity::{
    FACE_NORMALS, declare_face_normals, init_face_normals, push_face_plane_rows,
};
use bevy_ecs::prelude::*;
use glam::DMat3;
use nervi_core::mesh::{DVec3, PolyMesh, angle_between};
use nervi_core::prelude::*;
use nervi_core::solver::cols3;

/// Block of cone axes, 3 per vertex (unused where a vertex is not regular).
pub const VERTEX_CONE_AXES: &str = "vertex_cone_axes";
/// Block of cone cosines nₖ·aᵥ, 1 per vertex.
pub const VERTEX_CONE_COS: &str = "vertex_cone_cos";

#[derive(Component, Debug, Clone, PartialEq)]
pub struct Conical {
    pub weight: f64,
}

impl Default for Conical {
    fn default() -> Self {
        Self { weight: 1.0 }
    }
}

/// Faces around `v` in CCW order, without allocating.
fn faces_around(mesh: &PolyMesh, v: usize) -> impl Iterator<Item = usize> + '_ {
    mesh.vertex_outgoing(v).filter_map(|h| mesh.he_face(h))
}

/// Whether `v` gets cone rows: interior, valence 4, four quads.
pub fn is_regular_vertex(mesh: &PolyMesh, v: usize) -> bool {
    !mesh.is_boundary_vertex(v)
        && mesh.valence(v) == 4
        && faces_around(mesh, v).all(|f| mesh.face_degree(f) == 4)
}

/// Angle-sum defect |ω₁ + ω₃ − ω₂ − ω₄| of a regular vertex, in degrees (`None` elsewhere).
/// ωₖ is the angle at `v` between consecutive (CCW) neighbours, i.e. the face angle of the
/// face between them.
pub fn angle_defect_deg(mesh: &PolyMesh, p: &[DVec3], v: usize) -> Option<f64> {
    if !is_regular_vertex(mesh, v) {
        return None;
    }
    let nb = mesh.vertex_neighbors(v);
    let w = |k: usize| angle_between(p[nb[k]] - p[v], p[nb[(k + 1) % 4]] - p[v]);
    Some((w(0) + w(2) - w(1) - w(3)).abs().to_degrees())
}

/// Least-squares cone axis of unit normals: the unit a minimising Σ (nₖ·a − γ)², γ the mean
/// of nₖ·a, is the smallest eigenvector of the normals' covariance C. Found by inverse
/// iteration from `start` (the vertex normal), which also fixes the sign and is kept where C
/// vanishes (flat star). Exact for conical stars.
fn best_axis(normals: &[DVec3], start: DVec3) -> DVec3 {
    let mean = normals.iter().sum::<DVec3>() / normals.len().max(1) as f64;
    let c = normals.iter().fold(DMat3::ZERO, |c, n| {
        let d = *n - mean;
        c + DMat3::from_cols(d * d.x, d * d.y, d * d.z)
    });
    let trace = c.x_axis.x + c.y_axis.y + c.z_axis.z;
    let mut a = start;
    if trace > 1e-14 && start != DVec3::ZERO {
        let inv = (c + DMat3::from_diagonal(DVec3::splat(1e-9 * trace))).inverse();
        for _ in 0..8 {
            match (inv * a).try_normalize() {
                Some(b) => a = b,
                None => break,
            }
        }
        a *= a.dot(start).signum();
    }
    a
}

fn star_normals(mesh: &PolyMesh, p: &[DVec3], v: usize) -> Vec<DVec3> {
    faces_around(mesh, v)
        .map(|f| mesh.face_normal(p, f))
        .collect()
}

/// Spread (max − min) of the angles between the face normals of a regular vertex and their
/// best axis, in degrees: zero iff the face planes are tangent to a cone (`None` elsewhere).
pub fn axis_spread_deg(mesh: &PolyMesh, p: &[DVec3], v: usize) -> Option<f64> {
    if !is_regular_vertex(mesh, v) {
        return None;
    }
    let normals = star_normals(mesh, p, v);
    let a = best_axis(&normals, mesh.vertex_normal(p, v));
    let angles = normals.iter().map(|n| n.cross(a).length().atan2(n.dot(a)));
    let (lo, hi) = angles.fold((f64::INFINITY, 0.0f64), |(lo, hi), t| {
        (lo.min(t), hi.max(t))
    });
    Some((hi - lo).to_degrees())
}

/// Max and mean of a per-vertex measure over the regular vertices.
fn stats(mesh: &PolyMesh, f: impl Fn(usize) -> Option<f64>) -> Option<(f64, f64)> {
    let errs: Vec<f64> = (0..mesh.n_vertices()).filter_map(f).collect();
    if errs.is_empty() {
        return None;
    }
    let max = errs.iter().copied().fold(0.0, f64::max);
    Some((max, errs.iter().sum::<f64>() / errs.len() as f64))
}

/// Max and mean angle-sum defect (degrees) over the regular vertices.
pub fn conical_stats(mesh: &PolyMesh, p: &[DVec3]) -> Option<(f64, f64)> {
    stats(mesh, |v| angle_defect_deg(mesh, p, v))
}

impl Constraint for Conical {
    const NAME: &'static str = "conical";

    fn weight(&self) -> f64 {
        self.weight
    }

    fn variables(&self, design: &DesignRef, layout: &mut LayoutBuilder) {
        let nv = design.mesh.n_vertices();
        declare_face_normals(design.mesh, layout);
        layout.add(VERTEX_CONE_AXES, nv, 3, 1.0);
        layout.add(VERTEX_CONE_COS, nv, 1, 1.0);
    }

    fn initialize(&self, design: &DesignRef, layout: &Layout, x: &mut [f64]) {
        init_face_normals(design, layout, x);
        let (ab, gb) = (
            layout.block(VERTEX_CONE_AXES).expect("declared"),
            layout.block(VERTEX_CONE_COS).expect("declared"),
        );
        let (mesh, p) = (design.mesh, design.initial);
        for v in 0..mesh.n_vertices() {
            let normals = star_normals(mesh, p, v);
            let a = best_axis(&normals, mesh.vertex_normal(p, v));
            let gamma = normals.iter().map(|n| n.dot(a)).sum::<f64>() / normals.len().max(1) as f64;
            x[ab.col(v, 0)..ab.col(v, 0) + 3].copy_from_slice(&a.to_array());
            x[gb.col(v, 0)] = gamma;
        }
    }

    fn rows(&self, design: &DesignRef, x: &Vars, out: &mut Rows) {
        let mesh = design.mesh;
        let (nb, ab, gb) = (
            x.block(FACE_NORMALS),
            x.block(VERTEX_CONE_AXES),
            x.block(VERTEX_CONE_COS),
        );
        let inv_l = 1.0 / design.length_scale;
        out.par_fill(mesh.n_faces(), |f, out| {
            let face = mesh.face(f);
            if face.len() >= 4 {
                push_face_plane_rows(x, nb, f, inv_l, out, face);
            }
        });
        out.par_fill(mesh.n_vertices(), |v, out| {
            if !is_regular_vertex(mesh, v) {
                return;
            }
            let (a, ac) = (x.vec3(ab, v), cols3(ab, v));
            let gc = gb.col(v, 0);
            for f in faces_around(mesh, v) {
                let (n, nc) = (x.vec3(nb, f), cols3(nb, f));
                out.push(
                    &[
                        (nc[0], a.x),
                        (nc[1], a.y),
                        (nc[2], a.z),
                        (ac[0], n.x),
                        (ac[1], n.y),
                        (ac[2], n.z),
                        (gc, -1.0),
                    ],
                    n.dot(a) - x.x[gc],
                );
            }
            out.push(
                &[(ac[0], 2.0 * a.x), (ac[1], 2.0 * a.y), (ac[2], 2.0 * a.z)],
                a.length_squared() - 1.0,
            );
        });
    }

    fn metrics(&self, design: &DesignRef, x: &Vars, out: &mut Metrics) {
        let (mesh, p) = (design.mesh, x.positions());
        if let Some((max, mean)) = conical_stats(mesh, &p) {
            out.push(
                Self::NAME,
                "conical_max_deg",
                "max conical angle defect",
                max,
                "°",
            );
            out.push(
                Self::NAME,
                "conical_mean_deg",
                "mean conical angle defect",
                mean,
                "°",
            );
        }
        if let Some((max, _)) = stats(mesh, |v| axis_spread_deg(mesh, &p, v)) {
            out.push(
                Self::NAME,
                "conical_axis_max_deg",
                "max cone-axis spread",
                max,
                "°",
            );
        }
    }
}
#[cfg(test)]
mod tests {
    use super::*;
    use crate::circular::tests::{noisy_torus, solve_printing, torus_distance};
    use crate::testutil::*;
    use crate::{Fairness, FixedVertices};
    use nervi_core::mesh::primitives::{
        cone_frustum_patch, noisy_quad_dome, quad_grid, torus_patch,
    };
    use nervi_core::solver::fd::{FdOptions, check_constraint};

    #[test]
    fn jacobian_matches_finite_differences() {
        let (mut app, e) = app_with_design(noisy_quad_dome(4, 10.0, 3));
        app.world_mut().entity_mut(e).insert(Conical::default());
        let r = check_constraint::<Conical>(app.world(), e, FdOptions::default());
        assert!(r.max_residual > 1e-3, "{}", r.max_residual);
        // 16 quads × (4 edges + 1) planarity rows, 9 interior vertices × (4 + 1) cone rows.
        assert_eq!(r.rows, 16 * 5 + 9 * 5);
        r.assert_ok(1e-6);
    }

    #[test]
    fn surfaces_of_revolution_are_conical() {
        // Meridian/parallel meshes are principal meshes: the angle sums balance, and the
        // initialized axes satisfy every row (they are exact least-squares axes).
        let torus = torus_patch(3.0, 1.0, (0.0, 1.5), (-2.5, 2.0), 6, 7);
        let cone = cone_frustum_patch(3.0, 1.0, 2.0, 2.0, 8, 4);
        for data in [torus, cone] {
            let (max, _) = conical_stats(&data.mesh, &data.positions).unwrap();
            assert!(max < 1e-9, "{max}");
            let (mut app, e) = app_with_design(data);
            app.world_mut().entity_mut(e).insert(Conical::default());
            let opts = FdOptions {
                perturbation: 0.0,
                ..FdOptions::default()
            };
            let r = check_constraint::<Conical>(app.world(), e, opts);
            r.assert_ok(1e-6);
            assert!(r.max_residual < 1e-12, "residual {}", r.max_residual);
        }
        let noisy = noisy_quad_dome(4, 10.0, 3);
        let spread = (0..noisy.mesh.n_vertices())
            .filter_map(|v| axis_spread_deg(&noisy.mesh, &noisy.positions, v))
            .fold(0.0, f64::max);
        let (defect, _) = conical_stats(&noisy.mesh, &noisy.positions).unwrap();
        assert!(spread > 1.0 && defect > 1.0, "{spread} {defect}");
    }

    #[test]
    fn moved_neighbour_gives_hand_computed_defect() {
        // 2 × 2 grid, centre vertex 4 at the origin, neighbours at unit distance; neighbour 5
        // moved to (1, s, h). Then ω₂ = ω₃ = 90° and the two angles at edge 4–5 are
        // acos(∓q), q = s/√(1 + s² + h²), so |ω₁ + ω₃ − ω₂ − ω₄| = 2 asin q.
        let mut data = quad_grid(2, 2, 2.0, 2.0);
        let (s, h) = (0.2, 0.5);
        data.positions[5] = DVec3::new(1.0, s, h);
        let q: f64 = s / (1.0 + s * s + h * h).sqrt();
        let d = angle_defect_deg(&data.mesh, &data.positions, 4).unwrap();
        assert!((d - 2.0 * q.asin().to_degrees()).abs() < 1e-12, "{d}");
        assert!((d - 20.284).abs() < 1e-3, "{d}");
        assert_eq!(angle_defect_deg(&data.mesh, &data.positions, 5), None); // boundary
        let (max, mean) = conical_stats(&data.mesh, &data.positions).unwrap();
        assert_eq!((max, mean), (d, d));
        // The two faces at edge 4–3 stay coplanar (a flat edge), and any three normals lie on a
        // circle: the axis form holds while the angle criterion misses by 20°, the degenerate case
        // of the module docs. Same for the fully flat star (h = 0), which misses by 2 atan s.
        assert!(axis_spread_deg(&data.mesh, &data.positions, 4).unwrap() < 1e-9);
        data.positions[5].z = 0.0;
        let d = angle_defect_deg(&data.mesh, &data.positions, 4).unwrap();
        assert!((d - 2.0 * s.atan().to_degrees()).abs() < 1e-12, "{d}");
        assert_eq!(axis_spread_deg(&data.mesh, &data.positions, 4), Some(0.0));
    }

    /// Noise of 3 % of the edge length: at 10 % (the circular test's level) the noise tilts the
    /// faces as much as the curvature bends them, the stars' Gauss images are scrambled, and the
    /// nearest axis-form solutions miss the angle criterion (see the module docs).
    #[test]
    fn noisy_torus_becomes_conical_and_stays_on_the_torus() {
        let (data, supports) = noisy_torus(0.03);
        let (initial_max, _) = conical_stats(&data.mesh, &data.positions).unwrap();
        let initial_dist = torus_distance(&data.positions);
        let (mut app, e) = app_with_design(data);
        app.world_mut().entity_mut(e).insert((
            supports,
            Conical::default(),
            FixedVertices::default(),
            Fairness { weight: 1e-4 },
        ));
        let max = solve_printing(&mut app, e, 20, "conical_max_deg");
        let m = app.world().get::<Metrics>(e).unwrap();
        let spread = m.get("conical_axis_max_deg").unwrap();
        let dist = torus_distance(&positions(&app, e));
        eprintln!(
            "conical max {initial_max:.3}° -> {max:.2e}° (mean {:.2e}°), axis spread {spread:.2e}°, \
             torus distance {initial_dist:.3} -> {dist:.3} m",
            m.get("conical_mean_deg").unwrap()
        );
        assert!(initial_max > 5.0, "{initial_max}");
        assert!(max < 0.5, "max conical defect {max}°");
        assert!(spread < 0.01, "axis spread {spread}°");
        assert!(dist < 0.75 * initial_dist, "{dist}");
    }
}
