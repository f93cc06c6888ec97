//! Circular faces (thesis §2.1.3, DESIGN §4): every face has a circumcircle, so the mesh has a
//! vertex offset (Martin et al.). Per face an auxiliary centre cᶠ and squared radius ρᶠ with
//!
//! - |vᵢ − cᶠ|² − ρᶠ = 0 for every vertex (the vertices lie on a sphere),
//! - nᶠ·(vₖ₊₁ − vₖ) = 0 and nᶠ·nᶠ = 1 (planarity, with the shared face normals),
//! - nᶠ·(cᶠ − v₀) = 0 (the centre lies in the face plane),
//!
//! all quadratic. Sphere ∩ plane is the circle; the last row removes the freedom of cᶠ to slide
//! along the circle's axis. The planarity rows are the same as [`crate::Planarity`]'s, so that
//! Circularity works alone; with Planarity present they only weight planarity a little more.
//! Triangles are always circular and get no rows.

use crate::planarity::{
    FACE_NORMALS, declare_face_normals, init_face_normals, push_face_plane_rows,
};
use bevy_ecs::prelude::*;
use nervi_core::mesh::{DVec3, PolyMesh};
use nervi_core::prelude::*;
use nervi_core::solver::{cols3, entries};

/// Block of circle centres, 3 per face (unused for triangles).
pub const FACE_CIRCLE_CENTRES: &str = "face_circle_centres";
/// Block of squared circle radii, 1 per face.
pub const FACE_CIRCLE_RADII2: &str = "face_circle_radii2";

#[derive(Component, Debug, Clone, PartialEq)]
pub struct Circularity {
    pub weight: f64,
}

impl Default for Circularity {
    fn default() -> Self {
        Self { weight: 1.0 }
    }
}

/// Least-squares circle of a polygon: centre and squared radius. The plane is the best-fit one
/// (Newell normal through the centroid); in it the algebraic (Kåsa) fit minimises
/// Σ (|pᵢ − c|² − r²)², which is linear and exact for cocircular points. The squared radius
/// is the mean squared 3D distance to the centre. `None` for degenerate (collinear) polygons.
pub fn fit_circle(points: &[DVec3]) -> Option<(DVec3, f64)> {
    let k = points.len();
    if k < 3 {
        return None;
    }
    let o = points.iter().sum::<DVec3>() / k as f64;
    let normal: DVec3 = (0..k)
        .map(|i| (points[i] - o).cross(points[(i + 1) % k] - o))
        .sum();
    let (u, w) = normal.try_normalize()?.any_orthonormal_pair();
    // In-plane coordinates around the centroid: Σx = Σy = 0, so the fit reduces to 2 × 2.
    let (mut sxx, mut sxy, mut syy, mut bx, mut by) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for p in points {
        let (x, y) = ((*p - o).dot(u), (*p - o).dot(w));
        let r2 = x * x + y * y;
        (sxx, sxy, syy) = (sxx + x * x, sxy + x * y, syy + y * y);
        (bx, by) = (bx + x * r2, by + y * r2);
    }
    let det = sxx * syy - sxy * sxy;
    if !det.is_finite() || det <= 1e-12 * (sxx + syy).powi(2) {
        return None;
    }
    // x² + y² + Dx + Ey + F = 0 with centre (−D/2, −E/2): solve [sxx sxy; sxy syy]·(D, E) = −b.
    let d = -(syy * bx - sxy * by) / det;
    let e = -(sxx * by - sxy * bx) / det;
    let centre = o - 0.5 * (d * u + e * w);
    let r2 = points
        .iter()
        .map(|p| p.distance_squared(centre))
        .sum::<f64>()
        / k as f64;
    Some((centre, r2))
}

/// Circularity error of a face in %: (max − min distance of its vertices from the least-squares
/// circle centre, see [`fit_circle`]) over the face's mean edge length. `None` for triangles
/// and degenerate faces.
pub fn circularity_error_pct(mesh: &PolyMesh, p: &[DVec3], f: usize) -> Option<f64> {
    let face = mesh.face(f);
    if face.len() < 4 {
        return None;
    }
    let pts: Vec<DVec3> = face.iter().map(|&v| p[v]).collect();
    let (c, _) = fit_circle(&pts)?;
    let (lo, hi) = pts
        .iter()
        .map(|q| q.distance(c))
        .fold((f64::INFINITY, 0.0f64), |(lo, hi), d| {
            (lo.min(d), hi.max(d))
        });
    let k = pts.len();
    let mean_edge = (0..k)
        .map(|i| pts[i].distance(pts[(i + 1) % k]))
        .sum::<f64>()
        / k as f64;
    (mean_edge > 0.0).then(|| 100.0 * (hi - lo) / mean_edge)
}

/// Max and mean circularity error (%) over the non-triangular, non-degenerate faces.
pub fn circularity_stats(mesh: &PolyMesh, p: &[DVec3]) -> Option<(f64, f64)> {
    nervi_core::mesh::max_and_mean(
        (0..mesh.n_faces()).filter_map(|f| circularity_error_pct(mesh, p, f)),
    )
}

impl Constraint for Circularity {
    const NAME: &'static str = "circular";
    const DESCRIPTION: &'static str =
        "circular faces: every face on a circle, so the mesh has a vertex offset";
    const METRICS: &'static [&'static str] = &[
        "circular_max_pct",
        "circular_mean_pct",
        "circular_offset_max_deg",
    ];

    fn weight(&self) -> f64 {
        self.weight
    }

    fn set_weight(&mut self, weight: f64) {
        self.weight = weight;
    }

    fn variables(&self, design: &DesignRef, layout: &mut LayoutBuilder) {
        let (nf, l) = (design.mesh.n_faces(), design.length_scale);
        declare_face_normals(design.mesh, layout);
        layout.add(FACE_CIRCLE_CENTRES, nf, 3, l);
        layout.add(FACE_CIRCLE_RADII2, nf, 1, l * l);
    }

    fn initialize(&self, design: &DesignRef, layout: &Layout, x: &mut [f64]) {
        init_face_normals(design, layout, x);
        let (cb, rb) = (
            layout.block(FACE_CIRCLE_CENTRES).expect("declared"),
            layout.block(FACE_CIRCLE_RADII2).expect("declared"),
        );
        let mesh = design.mesh;
        for f in 0..mesh.n_faces() {
            let pts: Vec<DVec3> = mesh.face(f).iter().map(|&v| design.initial[v]).collect();
            // Degenerate faces start from the centroid; the rows pull them apart or not.
            let (c, r2) = fit_circle(&pts).unwrap_or_else(|| {
                let c = mesh.face_centroid(design.initial, f);
                let r2 = pts.iter().map(|p| p.distance_squared(c)).sum::<f64>() / pts.len() as f64;
                (c, r2)
            });
            x[cb.col(f, 0)..cb.col(f, 0) + 3].copy_from_slice(&c.to_array());
            x[rb.col(f, 0)] = r2;
        }
    }

    fn rows(&self, design: &DesignRef, x: &Vars, out: &mut Rows) {
        let mesh = design.mesh;
        let (nb, cb, rb) = (
            x.block(FACE_NORMALS),
            x.block(FACE_CIRCLE_CENTRES),
            x.block(FACE_CIRCLE_RADII2),
        );
        let inv_l = 1.0 / design.length_scale;
        let inv_l2 = inv_l * inv_l;
        out.par_fill(mesh.n_faces(), |f, out| {
            let face = mesh.face(f);
            if face.len() < 4 {
                return;
            }
            push_face_plane_rows(x, nb, f, inv_l, out, face);
            let (c, cc) = (x.vec3(cb, f), cols3(cb, f));
            let rc = rb.col(f, 0);
            // Sphere rows (|vᵢ − c|² − ρ)/L².
            for &v in face {
                let d = x.position(v) - c;
                let mut e = [(rc, -inv_l2); 7];
                e[..6].copy_from_slice(&entries::difference(
                    x.position_cols(v),
                    cc,
                    2.0 * inv_l2 * d,
                ));
                out.push(&e, (d.length_squared() - x.x[rc]) * inv_l2);
            }
            // Centre in the face plane: n·(c − v₀)/L.
            let v0 = (x.position_cols(face[0]), x.position(face[0]));
            let (e, phi) =
                entries::dot_difference((cols3(nb, f), x.vec3(nb, f)), (cc, c), v0, inv_l);
            out.push(&e, phi);
        });
    }

    fn metrics(&self, design: &DesignRef, x: &Vars, out: &mut Metrics) {
        let (mesh, p) = (design.mesh, x.positions());
        let defect = (0..mesh.n_faces())
            .filter(|&f| mesh.face_degree(f) > 3)
            .map(|f| crate::offset::vertex_offset_defect_deg(mesh, &p, f))
            .reduce(f64::max);
        if let Some(d) = defect {
            out.push(
                Self::NAME,
                "circular_offset_max_deg",
                "max vertex-offset defect",
                d,
                "°",
            );
        }
        if let Some((max, mean)) = circularity_stats(design.mesh, &p) {
            out.push(
                Self::NAME,
                "circular_max_pct",
                "max circularity error",
                max,
                "%",
            );
            out.push(
                Self::NAME,
                "circular_mean_pct",
                "mean circularity error",
                mean,
                "%",
            );
        }
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::testutil::*;
    use crate::{Fairness, FixedVertices};
    use bevy_app::App;
    use nervi_core::mesh::primitives::{add_noise, noisy_quad_dome, quad_grid, torus_patch};
    use nervi_core::solver::fd::{FdOptions, check_constraint};

    /// Row residuals at the initialized point (no perturbation) and the Jacobian check there.
    fn residual_at_start(data: MeshData) -> f64 {
        let (mut app, e) = app_with_design(data);
        app.world_mut().entity_mut(e).insert(Circularity::default());
        let opts = FdOptions {
            perturbation: 0.0,
            ..FdOptions::default()
        };
        let r = check_constraint::<Circularity>(app.world(), e, opts);
        r.assert_ok(1e-6);
        r.max_residual
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let (mut app, e) = app_with_design(noisy_quad_dome(4, 10.0, 3));
        app.world_mut().entity_mut(e).insert(Circularity::default());
        let r = check_constraint::<Circularity>(app.world(), e, FdOptions::default());
        assert!(r.max_residual > 1e-3, "{}", r.max_residual);
        assert_eq!(r.rows, 16 * (4 + 1 + 4 + 1));
        r.assert_ok(1e-6);
    }

    #[test]
    fn rectangles_and_revolution_trapezoids_are_circular() {
        // Rectangles, and the isosceles trapezoids of a meridian/parallel torus mesh, are cyclic:
        // the metric vanishes and the initialized rows are already satisfied.
        let grid = quad_grid(4, 3, 4.0, 2.0);
        let torus = torus_patch(3.0, 1.0, (0.0, 1.5), (-1.0, 2.0), 6, 5);
        for data in [grid, torus] {
            let (max, mean) = circularity_stats(&data.mesh, &data.positions).unwrap();
            assert!(max < 1e-9 && mean <= max, "{max}");
            let res = residual_at_start(data);
            assert!(res < 1e-12, "residual {res}");
        }
    }

    #[test]
    fn kite_error_matches_hand_value() {
        // Kite (−1,0) (0,−1) (2,0) (0,1): not cyclic. By symmetry the Kåsa centre is (a, 0);
        // minimising (1−D+F)² + 2(1+F)² + (4+2D+F)² gives D = −21/19, so a = 21/38. Distances:
        // 59/38 (max), √1885/38 (min); mean edge (√2 + √5)/2.
        let p = [[-1.0, 0.0], [0.0, -1.0], [2.0, 0.0], [0.0, 1.0]]
            .map(|[x, y]| DVec3::new(x, y, 0.5))
            .to_vec();
        let data = MeshData::new(p, &[vec![0, 1, 2, 3]]).unwrap();
        let (c, _) = fit_circle(&data.positions).unwrap();
        assert!(c.distance(DVec3::new(21.0 / 38.0, 0.0, 0.5)) < 1e-14, "{c}");
        let expected = 100.0 * (59.0 - 1885f64.sqrt()) / 38.0 / (0.5 * (2f64.sqrt() + 5f64.sqrt()));
        let e = circularity_error_pct(&data.mesh, &data.positions, 0).unwrap();
        assert!((e - expected).abs() < 1e-12, "{e} vs {expected}");
        assert!((e - 22.469).abs() < 1e-3, "{e}");
        assert!(residual_at_start(data) > 0.1);
    }

    /// Interior noise on a meridian/parallel torus patch (the clean patch is circular and
    /// conical, so a solution with this fixed boundary exists near the start), boundary fixed.
    pub(crate) fn noisy_torus(relative_noise: f64) -> (MeshData, Supports) {
        let mut data = torus_patch(10.0, 4.0, (0.0, 1.5), (-1.0, 1.0), 10, 10);
        let mesh = data.mesh.clone();
        let amp = relative_noise * mesh.mean_edge_length(&data.positions);
        add_noise(&mut data.positions, amp, 9, |v| mesh.is_boundary_vertex(v));
        let supports = Supports::boundary(&mesh, Support::Fixed);
        (data, supports)
    }

    /// Largest distance of a vertex from the torus (R, r) = (10, 4) of [`noisy_torus`].
    pub(crate) fn torus_distance(p: &[DVec3]) -> f64 {
        p.iter()
            .map(|q| ((q.truncate().length() - 10.0).hypot(q.z) - 4.0).abs())
            .fold(0.0, f64::max)
    }

    /// Runs `steps` steps, printing `key` per step; returns the last value.
    pub(crate) fn solve_printing(app: &mut App, e: Entity, steps: usize, key: &str) -> f64 {
        for _ in 0..steps {
            let s = run(app, e, 1);
            let m = app.world().get::<Metrics>(e).unwrap();
            let v = m.get(key).unwrap();
            eprintln!(
                "step {} {key} {v:.3e} (step size {:.1e})",
                s.iterations, s.step_size
            );
        }
        app.world().get::<Metrics>(e).unwrap().get(key).unwrap()
    }

    #[test]
    fn noisy_torus_becomes_circular_and_stays_on_the_torus() {
        let (data, supports) = noisy_torus(0.1);
        let (initial_max, _) = circularity_stats(&data.mesh, &data.positions).unwrap();
        let initial_dist = torus_distance(&data.positions);
        let (mut app, e) = app_with_design(data);
        app.world_mut().entity_mut(e).insert((
            supports,
            Circularity::default(),
            FixedVertices::default(),
            Fairness::new(0.001),
        ));
        let max = solve_printing(&mut app, e, 20, "circular_max_pct");
        let dist = torus_distance(&positions(&app, e));
        eprintln!(
            "circular max {initial_max:.3}% -> {max:.2e}%, torus distance {initial_dist:.3} -> {dist:.3} m"
        );
        assert!(initial_max > 5.0, "{initial_max}");
        assert!(max < 0.5, "max circularity {max}%");
        assert!(dist < 0.5 * initial_dist, "{dist}");
    }

    /// The benchmark dome (translational, arched edges) with its boundary fixed becomes circular
    /// and keeps its shape. (With a flat fixed boundary it could only do so by flattening: a
    /// planar boundary polyline is a curvature line only where the surface meets its plane at a
    /// constant angle, Joachimsthal, and at the corners that angle must be 0.)
    #[test]
    fn noisy_dome_with_fixed_boundary_becomes_circular() {
        let data = noisy_quad_dome(10, 20.0, 5);
        let rise = data.positions[60].z;
        let supports = Supports::boundary(&data.mesh, Support::Fixed);
        let (mut app, e) = app_with_design(data);
        app.world_mut().entity_mut(e).insert((
            supports,
            Circularity::default(),
            FixedVertices::default(),
            Fairness::new(0.001),
        ));
        let max = solve_printing(&mut app, e, 20, "circular_max_pct");
        let z = positions(&app, e)[60].z;
        eprintln!("circular max {max:.2e}%, centre height {rise:.3} -> {z:.3} m");
        assert!(max < 0.5, "max circularity {max}%");
        assert!(z > 0.85 * rise, "centre height {rise} -> {z}");
    }
}
