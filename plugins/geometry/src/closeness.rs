//! Closeness to a reference surface (DESIGN §4): every vertex that is not a fixed support gets
//! the row n·(v − c)/L = 0, its distance to the tangent plane at its closest point c (normal n)
//! on the reference. c and n are data, found again every step, so the row is linear in v and
//! touches only the vertex's own columns: the pattern never changes while c slides.
//!
//! The reference is the design's [`Reference`] if it has one, else the initial mesh of the solve.
//! The normal n is the barycentric blend of the reference's vertex normals at c, not the face
//! normal: on a faceted (e.g. noisy) reference the face normal jumps where the closest point
//! crosses an edge, and vertices near such kinks then oscillate between two tangent planes
//! forever (the dome example kept moving 4 mm per step).
//!
//! Its BVH is cached in the component, keyed by a hash of the reference's full content
//! (positions and faces): O(V) per step, far cheaper than the queries, and unlike a pointer it
//! stays right when the solver rebuilds its layout (new `initial` buffer) or the reference is
//! replaced.

use crate::bvh::{ClosestPoint, TriangleBvh, fan_triangles};
use bevy_ecs::prelude::*;
use nervi_core::mesh::{DVec3, PolyMesh};
use nervi_core::prelude::*;
use rayon::prelude::*;
use std::sync::{Arc, Mutex};

/// Soft target (registered as an energy). Build with [`Closeness::new`] or `default()`.
///
/// Weight 1 pulls as hard as a constraint row: against a noisy reference that keeps the noise
/// (the dome example stays at 1.9 % planarity). The default 0.01 lets planarity win while the
/// shape stays within about the noise amplitude of the reference (dome: 0.002 % planarity,
/// 114 mm max distance for 100 mm noise).
#[derive(Component)]
pub struct Closeness {
    pub weight: f64,
    cache: Mutex<Option<(u64, Arc<Surface>)>>,
}

impl Closeness {
    pub fn new(weight: f64) -> Self {
        Self {
            weight,
            cache: Mutex::new(None),
        }
    }

    /// The design's reference surface, built on first use or when it changed.
    pub fn surface(&self, design: &DesignRef) -> Arc<Surface> {
        let (mesh, positions) = match design.reference() {
            Some(r) => (&r.0.mesh, r.0.positions.as_slice()),
            None => (design.mesh, design.initial),
        };
        let key = fingerprint(mesh, positions);
        // A poisoned lock only means another thread panicked mid-update; the data is an Option.
        let mut cache = self.cache.lock().unwrap_or_else(|e| e.into_inner());
        match &*cache {
            Some((k, s)) if *k == key => s.clone(),
            _ => {
                let s = Arc::new(Surface::new(mesh, positions));
                *cache = Some((key, s.clone()));
                s
            }
        }
    }
}

/// A reference surface: its triangles, their BVH and the vertex normals.
#[derive(Debug)]
pub struct Surface {
    pub bvh: TriangleBvh,
    triangles: Vec<[usize; 3]>,
    positions: Vec<DVec3>,
    vertex_normals: Vec<DVec3>,
}

impl Surface {
    pub fn new(mesh: &PolyMesh, positions: &[DVec3]) -> Self {
        let triangles = fan_triangles(mesh);
        Self {
            bvh: TriangleBvh::new(positions, triangles.clone()),
            triangles,
            positions: positions.to_vec(),
            vertex_normals: (0..mesh.n_vertices())
                .map(|v| mesh.vertex_normal(positions, v))
                .collect(),
        }
    }

    /// The vertex normals blended with the barycentric coordinates of the closest point
    /// (the face normal where the blend degenerates).
    pub fn smooth_normal(&self, cp: &ClosestPoint) -> DVec3 {
        let [i, j, k] = self.triangles[cp.triangle];
        let [a, b, c] = [self.positions[i], self.positions[j], self.positions[k]];
        let n = (b - a).cross(c - a);
        let area2 = n.length_squared();
        let bary = |p: DVec3, q: DVec3| (q - p).cross(cp.point - p).dot(n) / area2;
        let (la, lb, lc) = (bary(b, c), bary(c, a), bary(a, b));
        let blend = la.max(0.0) * self.vertex_normals[i]
            + lb.max(0.0) * self.vertex_normals[j]
            + lc.max(0.0) * self.vertex_normals[k];
        let len = blend.length();
        if len.is_finite() && len > 1e-9 && blend.dot(cp.normal) > 0.0 {
            blend / len
        } else {
            cp.normal
        }
    }
}

impl Default for Closeness {
    fn default() -> Self {
        Self::new(0.01)
    }
}

impl Clone for Closeness {
    fn clone(&self) -> Self {
        let cache = self.cache.lock().unwrap_or_else(|e| e.into_inner()).clone();
        Self {
            weight: self.weight,
            cache: Mutex::new(cache),
        }
    }
}

impl std::fmt::Debug for Closeness {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Closeness")
            .field("weight", &self.weight)
            .finish()
    }
}

impl PartialEq for Closeness {
    fn eq(&self, other: &Self) -> bool {
        self.weight == other.weight
    }
}

/// FNV-1a-style hash of the coordinates' bits and the face lists.
fn fingerprint(mesh: &PolyMesh, positions: &[DVec3]) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    let mut mix = |w: u64| h = (h ^ w).wrapping_mul(0x0000_0100_0000_01b3);
    mix(positions.len() as u64);
    for p in positions {
        p.to_array().iter().for_each(|c| mix(c.to_bits()));
    }
    for f in mesh.faces() {
        mix(f.len() as u64);
        f.iter().for_each(|&v| mix(v as u64));
    }
    h
}

/// Whether vertex `v` gets a closeness row (fixed supports are held elsewhere).
fn is_free(design: &DesignRef, v: usize) -> bool {
    design
        .supports()
        .is_none_or(|s| s.0.get(v) != Some(&Support::Fixed))
}

impl Constraint for Closeness {
    const NAME: &'static str = "closeness";
    const DESCRIPTION: &'static str =
        "closeness to the reference surface: distance to the tangent plane at the closest point";
    const DEFAULT_WEIGHT: f64 = 0.01;
    const METRICS: &'static [&'static str] = &["closeness_max_mm", "closeness_mean_mm"];

    fn weight(&self) -> f64 {
        self.weight
    }

    fn set_weight(&mut self, weight: f64) {
        self.weight = weight;
    }

    fn rows(&self, design: &DesignRef, x: &Vars, out: &mut Rows) {
        let surface = self.surface(design);
        if surface.bvh.is_empty() {
            return;
        }
        let inv_l = 1.0 / design.length_scale;
        out.par_fill(design.mesh.n_vertices(), |v, out| {
            if !is_free(design, v) {
                return;
            }
            let p = x.position(v);
            let cp = surface.bvh.closest_point(p);
            let (n, c) = (surface.smooth_normal(&cp) * inv_l, x.position_cols(v));
            out.push(
                &[(c[0], n.x), (c[1], n.y), (c[2], n.z)],
                n.dot(p - cp.point),
            );
        });
    }

    fn metrics(&self, design: &DesignRef, x: &Vars, out: &mut Metrics) {
        let bvh = &self.surface(design).bvh;
        if bvh.is_empty() {
            return;
        }
        let d: Vec<f64> = (0..design.mesh.n_vertices())
            .into_par_iter()
            .filter(|&v| is_free(design, v))
            .map(|v| bvh.closest_point(x.position(v)).distance)
            .collect();
        let Some((max, mean)) = nervi_core::mesh::max_and_mean(d) else {
            return;
        };
        out.push(
            Self::NAME,
            "closeness_max_mm",
            "max distance to reference",
            1e3 * max,
            "mm",
        );
        out.push(
            Self::NAME,
            "closeness_mean_mm",
            "mean distance to reference",
            1e3 * mean,
            "mm",
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planarity::planarity_stats;
    use crate::testutil::*;
    use crate::{Fairness, FixedVertices, Planarity};
    use nervi_core::mesh::MeshData;
    use nervi_core::mesh::primitives::{
        add_noise, dome_height, lift, noisy_quad_dome, quad_grid, translational_dome_height,
    };
    use nervi_core::solver::fd::{FdOptions, check_constraint};

    /// `noisy_quad_dome` without the noise.
    fn clean_dome(n: usize, span: f64) -> MeshData {
        let mut d = quad_grid(n, n, span, span);
        lift(&mut d, translational_dome_height(span, span, span / 5.0));
        d
    }

    fn metric(app: &bevy_app::App, e: Entity, key: &str) -> f64 {
        let m = app.world().get::<Metrics>(e).unwrap();
        m.get(key)
            .unwrap_or_else(|| panic!("no metric {key} in {m:?}"))
    }

    /// A tilted plane z = 0.3x + 0.1y: the foot point slides in the plane and every blended
    /// normal is the plane's, so n·(v − c) is exactly linear and the rows match finite
    /// differences to round-off. (On a curved reference the row is a projection step: foot
    /// point and normal are data within a step, re-found at the next one, so they are not
    /// differentiated — see `smooth_normal_blends_vertex_normals`.)
    #[test]
    fn jacobian_matches_finite_differences() {
        let tilt = |d: &mut MeshData| lift(d, |x, y| 0.3 * x + 0.1 * y);
        let mut input = quad_grid(4, 4, 10.0, 10.0);
        tilt(&mut input);
        let mesh = input.mesh.clone();
        add_noise(&mut input.positions, 0.5, 3, |v| mesh.is_boundary_vertex(v));
        let mut reference = quad_grid(6, 6, 14.0, 14.0);
        tilt(&mut reference);
        let (mut app, e) = app_with_design(input);
        let mut s = Supports::free(25);
        s.0[0] = Support::Fixed;
        app.world_mut()
            .entity_mut(e)
            .insert((Closeness::default(), Reference(reference), s));
        let r = check_constraint::<Closeness>(app.world(), e, FdOptions::default());
        assert_eq!(r.rows, 24); // 25 vertices, one fixed
        assert!(r.max_residual > 1e-2, "{r:?}");
        r.assert_ok(1e-8);
    }

    #[test]
    fn smooth_normal_blends_vertex_normals() {
        let d = clean_dome(4, 10.0);
        let s = Surface::new(&d.mesh, &d.positions);
        // At a reference vertex the blend is that vertex's normal, whichever face is closest.
        for v in [6, 12, 18] {
            let cp = s.bvh.closest_point(d.positions[v]);
            let n = s.smooth_normal(&cp);
            assert!(
                (n - d.mesh.vertex_normal(&d.positions, v)).length() < 1e-9,
                "{v}"
            );
        }
        // Mid-edge between vertices 12 and 13: the average of their normals, from either face.
        let q = 0.5 * (d.positions[12] + d.positions[13]);
        let expect = (d.mesh.vertex_normal(&d.positions, 12)
            + d.mesh.vertex_normal(&d.positions, 13))
        .normalize();
        let n = s.smooth_normal(&s.bvh.closest_point(q));
        assert!((n - expect).length() < 1e-9, "{n} vs {expect}");
    }

    #[test]
    fn noisy_dome_returns_onto_reference() {
        let (n, span) = (12, 20.0);
        let (mut app, e) = app_with_design(noisy_quad_dome(n, span, 4));
        app.world_mut()
            .entity_mut(e)
            .insert((Closeness::default(), Reference(clean_dome(n, span))));
        run(&mut app, e, 1);
        // After one step the vertices sit on tangent planes: the max distance is then set by
        // the curvature, and it shrinks from step to step.
        let first = metric(&app, e, "closeness_max_mm");
        let start = {
            let bvh = TriangleBvh::from_mesh(&clean_dome(n, span));
            let noisy = noisy_quad_dome(n, span, 4).positions;
            noisy
                .iter()
                .map(|p| bvh.closest_point(*p).distance)
                .fold(0.0, f64::max)
                * 1e3
        };
        assert!(start > 50.0, "{start}");
        run(&mut app, e, 9);
        let last = metric(&app, e, "closeness_max_mm");
        eprintln!("closeness max: start {start} mm, 1 step {first} mm, 10 steps {last} mm");
        assert!(last < 0.01 * start, "{start} -> {first} -> {last} mm");
        assert!(metric(&app, e, "closeness_mean_mm") <= last);
    }

    /// A dome whose whole boundary is flat (z = 0): the product dome `dome_height`, noised like
    /// `noisy_quad_dome`.
    fn noisy_flat_boundary_dome(n: usize, span: f64, seed: u64) -> MeshData {
        let mut d = quad_grid(n, n, span, span);
        lift(&mut d, dome_height(span, span, span / 5.0));
        let mesh = d.mesh.clone();
        add_noise(&mut d.positions, 0.1 * span / n as f64, seed, |v| {
            mesh.is_boundary_vertex(v)
        });
        d
    }

    /// Boundary fixed, planarity, closeness to the noisy input and a little fairness. Returns
    /// the app, the entity and the input positions.
    fn planarize(data: MeshData, closeness: f64) -> (bevy_app::App, Entity, Vec<DVec3>) {
        let before = data.positions.clone();
        let supports = Supports::boundary(&data.mesh, Support::Fixed);
        let reference = Reference(data.clone());
        let (mut app, e) = app_with_design(data);
        app.world_mut().entity_mut(e).insert((
            supports,
            reference,
            FixedVertices::default(),
            Planarity { weight: 1.0 },
            Closeness::new(closeness),
            Fairness::new(0.01),
        ));
        (app, e, before)
    }

    fn max_moved(before: &[DVec3], after: &[DVec3]) -> f64 {
        before
            .iter()
            .zip(after)
            .map(|(a, b)| a.distance(*b))
            .fold(0.0, f64::max)
    }

    /// The planarity issue: planarity alone drifts far from the input, closeness to it (weight
    /// 0.003, with fairness 0.01) keeps every vertex within 2 % of the span.
    #[test]
    fn noisy_dome_planarized_within_20_steps_stays_close() {
        let (n, span) = (24, 20.0);
        let data = noisy_quad_dome(n, span, 11);
        assert!(planarity_stats(&data.mesh, &data.positions).unwrap().0 > 10.0);
        let (mut app, e, before) = planarize(data, 0.003);
        let (mut reached, mut moved) = (None, 0.0f64);
        for step in 1..=20 {
            run(&mut app, e, 1);
            moved = moved.max(max_moved(&before, &positions(&app, e)));
            if reached.is_none() && metric(&app, e, "planarity_max_pct") < 0.1 {
                reached = Some(step);
            }
        }
        let max = metric(&app, e, "planarity_max_pct");
        eprintln!(
            "planarity < 0.1 % after {reached:?} steps; after 20: max {max} %, mean {} %, \
             moved at most {moved} m, closeness max {} mm",
            metric(&app, e, "planarity_mean_pct"),
            metric(&app, e, "closeness_max_mm")
        );
        assert!(reached.is_some() && max < 0.1, "max planarity {max}%");
        assert!(moved < 0.02 * span, "moved {moved} m");
    }

    /// A flat, straight, fixed boundary forbids planar quads on a dome (which is why
    /// `noisy_quad_dome` is a translational dome with arched edges): the corner quad has three
    /// vertices in z = 0, so it lies in z = 0; then so does its neighbour along the boundary
    /// (two fixed vertices and one in z = 0), and ring by ring the whole mesh. A sound planar
    /// solution is flat; the only other way out is a degenerate one, where the interior corner
    /// vertex slides onto the boundary line and the corner quad folds into a segment. Planarity
    /// without closeness takes one of the two (the damped step goes the second way); closeness
    /// keeps the rise, and the faces stay non-planar.
    #[test]
    fn square_dome_keeps_its_rise_only_with_closeness() {
        let zmax =
            |app: &bevy_app::App, e| positions(app, e).iter().map(|p| p.z).fold(0.0, f64::max);
        let data = noisy_flat_boundary_dome(24, 20.0, 11);
        let corner = data.mesh.face(0).to_vec();
        let (mut app, e, _) = planarize(data, 0.0);
        run(&mut app, e, 40);
        let p = positions(&app, e);
        let smallest_corner_deg = (0..4)
            .map(|k| {
                let (a, b, c) = (p[corner[(k + 3) % 4]], p[corner[k]], p[corner[(k + 1) % 4]]);
                nervi_core::mesh::angle_between(a - b, c - b).to_degrees()
            })
            .fold(180.0, f64::min);
        let (z, planarity) = (zmax(&app, e), metric(&app, e, "planarity_max_pct"));
        // Planar to 0.1 % (a twist of ~2 mm per quad: summed over the 12 quads from a corner to
        // the centre, ~2.4 cm, far from the 4 m rise).
        assert!(planarity < 0.1, "{planarity} %");
        assert!(
            z < 0.01 || smallest_corner_deg < 10.0,
            "planar, {z} m high, and a sound corner quad ({smallest_corner_deg}°)"
        );
        let (mut app, e, _) = planarize(noisy_flat_boundary_dome(24, 20.0, 11), 0.003);
        for _ in 0..10 {
            run(&mut app, e, 1);
            assert!(zmax(&app, e) > 2.5, "{}", zmax(&app, e));
        }
    }
}
