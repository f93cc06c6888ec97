//! Conical vertices (thesis §2.1.3, DESIGN §4): the faces around every regular vertex are
//! tangent to a common cone of revolution, so their planes offset by a constant distance meet
//! again in a point: the mesh has a face offset (Liu et al. 2006).
//!
//! Rows: per regular vertex (interior, valence 4, four quads) the angle criterion
//! ω₁ − ω₂ + ω₃ − ω₄ = 0 (radians; ωₖ the face angles at the vertex in cyclic order), which
//! with planar faces is what conical means — the cone touches every face plane inside the
//! face's own sector — plus nᶠ·(vₖ₊₁ − vₖ)/L = 0 and nᶠ·nᶠ = 1 on every face (as
//! [`crate::Planarity`] writes them, so that Conical works alone).
//!
//! Why the angle row, although it is not quadratic, instead of the quadratic axis form
//! nₖ·aᵥ − γᵥ = 0, aᵥ·aᵥ = 1 (an auxiliary unit axis and cosine per vertex) the first version
//! used: the axis form admits spurious solutions. A flat star (one normal) or a star with a flat edge (two equal normals, and any
//! three normals lie on a circle) satisfies it whatever its angles, and stars near those —
//! gently curved surfaces with noise of the order of the bending, or any mesh that fairness
//! flattens — converge to axis-form solutions whose cone touches a face plane outside the
//! face's sector, missing the angle criterion by twice that overshoot (a freeform conical mesh
//! of 1,100 vertices ended at 31° mean, 120° max under planarity, conical, fairness and
//! closeness). Kept beside the angle rows, the axis rows also slowed the solve down: on a
//! 16 × 12 freeform roof they stalled at 0.08 % planarity with the auxiliary axes 1.8° off,
//! where the angle rows alone reach 0.003 %. The angle is smooth wherever the star is not
//! degenerate (face angles in (0, π)), and the step control absorbs its curvature; the node
//! axes of the face offset come from the geometry (`offset.rs`).
//!
//! Metrics: the angle defect, the spread of the normals' angles to their best axis, and the
//! face-offset error (the offset planes' distance from their common point at a 1 m offset,
//! see [`crate::offset`]).

use crate::planarity::{
    FACE_NORMALS, declare_face_normals, init_face_normals, push_face_plane_rows,
};
use bevy_ecs::prelude::*;
use glam::DMat3;
use nervi_core::mesh::{DVec3, PolyMesh, angle_between};
use nervi_core::prelude::*;
use nervi_core::solver::entries;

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
    nervi_core::mesh::max_and_mean((0..mesh.n_vertices()).filter_map(f))
}

/// ω₁ − ω₂ + ω₃ − ω₄ at the regular vertex `v` (radians) and its gradient with respect to `v`
/// and its four neighbours (`v` first).
fn angle_criterion(x: &Vars, mesh: &PolyMesh, v: usize) -> (f64, [(usize, DVec3); 5]) {
    let nb = mesh.vertex_neighbors(v);
    let pv = x.position(v);
    let mut grad = [(v, DVec3::ZERO); 5];
    for (k, &u) in nb.iter().enumerate().take(4) {
        grad[k + 1].0 = u;
    }
    let mut phi = 0.0;
    for k in 0..4 {
        let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
        let (i, j) = (k + 1, (k + 1) % 4 + 1);
        let (theta, ga, gb) =
            entries::angle_gradient(x.position(grad[i].0) - pv, x.position(grad[j].0) - pv);
        phi += sign * theta;
        grad[i].1 += sign * ga;
        grad[j].1 += sign * gb;
        grad[0].1 -= sign * (ga + gb);
    }
    (phi, grad)
}

/// Max and mean angle-sum defect (degrees) over the regular vertices.
pub fn conical_stats(mesh: &PolyMesh, p: &[DVec3]) -> Option<(f64, f64)> {
    stats(mesh, |v| angle_defect_deg(mesh, p, v))
}

impl Constraint for Conical {
    const NAME: &'static str = "conical";
    const DESCRIPTION: &'static str = "conical vertices: the faces around each vertex touch a cone (angle criterion), so the mesh has a face offset";
    const METRICS: &'static [&'static str] = &[
        "conical_max_deg",
        "conical_mean_deg",
        "conical_axis_max_deg",
        "conical_offset_max_mm",
    ];

    fn weight(&self) -> f64 {
        self.weight
    }

    fn set_weight(&mut self, weight: f64) {
        self.weight = weight;
    }

    fn variables(&self, design: &DesignRef, layout: &mut LayoutBuilder) {
        declare_face_normals(design.mesh, layout);
    }

    fn initialize(&self, design: &DesignRef, layout: &Layout, x: &mut [f64]) {
        init_face_normals(design, layout, x);
    }

    fn rows(&self, design: &DesignRef, x: &Vars, out: &mut Rows) {
        let mesh = design.mesh;
        let nb = x.block(FACE_NORMALS);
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
            let (phi, grad) = angle_criterion(x, mesh, v);
            let mut e = Vec::with_capacity(15);
            for (u, g) in grad {
                e.extend(entries::vec3(x.position_cols(u), g));
            }
            out.push(&e, phi);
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
        let (_, err) = crate::offset::face_offset(mesh, &p, 1.0);
        if let Some((max, _)) = stats(mesh, |v| is_regular_vertex(mesh, v).then(|| err[v])) {
            out.push(
                Self::NAME,
                "conical_offset_max_mm",
                "max face-offset error at 1 m",
                1e3 * max,
                "mm",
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
        // 16 quads × (4 edges + 1) planarity rows, 1 angle row per interior vertex.
        assert_eq!(r.rows, 16 * 5 + 9);
        r.assert_ok(1e-6);
    }

    #[test]
    fn surfaces_of_revolution_are_conical() {
        // Meridian/parallel meshes are principal meshes: the angle sums balance, and every row
        // holds at the initial point.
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

    /// The axis form's spurious solutions, rejected: a flat quad grid whose interior vertices
    /// are moved in its plane is planar and satisfies every axis-form row (one normal, a = n,
    /// γ = 1), yet its stars miss the angle criterion by degrees. The angle rows see that, and
    /// the solver makes the stars conical (ω₁ + ω₃ = ω₂ + ω₄) while the grid stays flat.
    #[test]
    fn flat_stars_that_satisfy_the_axis_form_are_made_conical() {
        let mut data = quad_grid(4, 4, 4.0, 4.0);
        let mesh = data.mesh.clone();
        nervi_core::mesh::primitives::add_noise(&mut data.positions, 0.25, 9, |v| {
            mesh.is_boundary_vertex(v)
        });
        for p in &mut data.positions {
            p.z = 0.0;
        }
        let (before, _) = conical_stats(&mesh, &data.positions).unwrap();
        assert!(before > 5.0, "{before}");
        let spread = (0..mesh.n_vertices())
            .filter_map(|v| axis_spread_deg(&mesh, &data.positions, v))
            .fold(0.0, f64::max);
        assert!(spread < 1e-9, "the axis form holds: {spread}");
        let supports = Supports::boundary(&mesh, Support::Fixed);
        let (mut app, e) = app_with_design(data);
        app.world_mut().entity_mut(e).insert((
            supports,
            Conical::default(),
            FixedVertices::default(),
        ));
        // At the start only the angle rows are off, by the defect (ω₁ − ω₂ + ω₃ − ω₄ per star).
        let opts = FdOptions {
            perturbation: 0.0,
            ..FdOptions::default()
        };
        let r = check_constraint::<Conical>(app.world(), e, opts);
        r.assert_ok(1e-6);
        assert!((r.max_residual - before.to_radians()).abs() < 1e-9, "{r:?}");
        run(&mut app, e, 20);
        let p = positions(&app, e);
        let (after, _) = conical_stats(&mesh, &p).unwrap();
        assert!(after < 1e-3, "{before}° -> {after}°");
        assert!(p.iter().all(|q| q.z.abs() < 1e-9), "stays flat");
    }

    /// Noise of 3 % of the edge length on a torus patch of meridians and parallels.
    #[test]
    fn noisy_torus_becomes_conical_and_stays_near_the_torus() {
        let (data, supports) = noisy_torus(0.03);
        let (initial_max, _) = conical_stats(&data.mesh, &data.positions).unwrap();
        let initial_dist = torus_distance(&data.positions);
        let (mut app, e) = app_with_design(data);
        app.world_mut().entity_mut(e).insert((
            supports,
            Conical::default(),
            FixedVertices::default(),
            Fairness::new(1e-4),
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
        assert!(max < 1e-3, "max conical defect {max}°");
        assert!(spread < 0.01, "axis spread {spread}°");
        // Exactly conical needs more than removing the noise (the axis form alone stopped at
        // spurious stars near the input, 0.5° off): the mesh stays within twice the noise of
        // the torus, with nothing but weak fairness holding it there.
        assert!(dist < 2.0 * initial_dist, "{dist}");
    }
}
