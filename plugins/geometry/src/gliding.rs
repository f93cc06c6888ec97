//! Gliding supports (DESIGN §2, §4): a `Support::Gliding` vertex slides along the boundary
//! polylines of the reference (the design's [`Reference`] if any, else the initial mesh) in
//! plan, with its height free or, for `z_fixed`, held at its initial value.
//!
//! Row: n·(v − c)/L = 0 in (x, y), where c is the closest point of the plan polylines (found
//! again every step) and n the in-plan normal of that segment; beyond a segment's end, where c
//! is a polyline corner, n points from c to v instead: the gradient of the distance, equal to
//! the segment normal where the two regions meet. So φ is the true distance there too, and a
//! vertex pushed past a corner along a segment's extension is not taken for converged.
//! Segments that are vertical (points in plan) are skipped: their neighbours end at the same
//! plan point. The closest segment is found by brute force: boundaries are short.

use bevy_ecs::prelude::*;
use glam::DVec2;
use nervi_core::prelude::*;

/// Holds every `Support::Gliding` vertex on the boundary polylines. Like the fixed supports,
/// it is hard: the solver weights its rows `HARD_WEIGHT × weight`.
#[derive(Component, Debug, Clone, PartialEq)]
pub struct Gliding {
    pub weight: f64,
}

impl Default for Gliding {
    fn default() -> Self {
        Self { weight: 1.0 }
    }
}

/// Closest point of the plan polylines to a plan point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanFoot {
    pub point: DVec2,
    /// Unit row direction (see module docs).
    pub normal: DVec2,
    pub distance: f64,
}

/// Plan segments of the boundary loops of the reference (see module docs).
pub fn boundary_segments(design: &DesignRef) -> Vec<[DVec2; 2]> {
    let (mesh, p) = match design.reference() {
        Some(r) => (&r.0.mesh, r.0.positions.as_slice()),
        None => (design.mesh, design.initial),
    };
    let tiny = 1e-9 * design.length_scale;
    let mut segs = Vec::new();
    for lp in mesh.boundary_loops() {
        for (k, &i) in lp.iter().enumerate() {
            let j = lp[(k + 1) % lp.len()];
            let (Some(a), Some(b)) = (p.get(i), p.get(j)) else {
                continue;
            };
            let (a, b) = (a.truncate(), b.truncate());
            if a.is_finite() && b.is_finite() && a.distance(b) > tiny {
                segs.push([a, b]);
            }
        }
    }
    segs
}

/// The closest point of `segs` to `q`, `None` without segments.
pub fn closest_on_segments(segs: &[[DVec2; 2]], q: DVec2) -> Option<PlanFoot> {
    let mut best: Option<(f64, DVec2, usize, bool)> = None;
    for (s, &[a, b]) in segs.iter().enumerate() {
        let d = b - a;
        let len2 = d.length_squared();
        if len2 == 0.0 || !len2.is_finite() {
            continue;
        }
        let t = (q - a).dot(d) / len2;
        // Exact end points, so that neighbouring segments tie exactly at a shared corner.
        let (c, inside) = if t <= 0.0 {
            (a, false)
        } else if t >= 1.0 {
            (b, false)
        } else {
            (a + d * t, true)
        };
        let d2 = (q - c).length_squared();
        if best.is_none_or(|(b2, ..)| d2 < b2) {
            best = Some((d2, c, s, inside));
        }
    }
    let (d2, c, s, inside) = best?;
    let [a, b] = segs[s];
    let perp = (b - a).perp().normalize();
    let r = q - c;
    let normal = if inside || r.length() <= 1e-12 * (b - a).length() {
        perp
    } else {
        // Same side convention as `perp`, so n is continuous where the regions meet.
        let n = r.normalize();
        if n.dot(perp) < 0.0 { -n } else { n }
    };
    Some(PlanFoot {
        point: c,
        normal,
        distance: d2.sqrt(),
    })
}

fn gliding(design: &DesignRef, v: usize) -> Option<bool> {
    match design.supports()?.0.get(v)? {
        Support::Gliding { z_fixed } => Some(*z_fixed),
        _ => None,
    }
}

impl Constraint for Gliding {
    const NAME: &'static str = "gliding";
    const DESCRIPTION: &'static str =
        "gliding supports slide along the boundary curves in plan (heights kept where asked); hard";
    const METRICS: &'static [&'static str] = &["gliding_max_mm"];
    const HARD: bool = true;

    fn weight(&self) -> f64 {
        self.weight
    }

    fn set_weight(&mut self, weight: f64) {
        self.weight = weight;
    }

    fn rows(&self, design: &DesignRef, x: &Vars, out: &mut Rows) {
        if design.supports().is_none() {
            return;
        }
        let segs = boundary_segments(design);
        let inv_l = 1.0 / design.length_scale;
        out.par_fill(design.mesh.n_vertices(), |v, out| {
            let Some(z_fixed) = gliding(design, v) else {
                return;
            };
            let (p, c) = (x.position(v), x.position_cols(v));
            if let Some(f) = closest_on_segments(&segs, p.truncate()) {
                let n = f.normal * inv_l;
                out.push(&[(c[0], n.x), (c[1], n.y)], n.dot(p.truncate() - f.point));
            }
            if z_fixed {
                out.push_linear(x.x, &[(c[2], inv_l)], design.initial[v].z * inv_l);
            }
        });
    }

    fn metrics(&self, design: &DesignRef, x: &Vars, out: &mut Metrics) {
        if design.supports().is_none() {
            return;
        }
        let segs = boundary_segments(design);
        let max = (0..design.mesh.n_vertices())
            .filter(|&v| gliding(design, v).is_some())
            .filter_map(|v| closest_on_segments(&segs, x.position(v).truncate()))
            .map(|f| f.distance)
            .reduce(f64::max);
        if let Some(max) = max {
            out.push(
                Self::NAME,
                "gliding_max_mm",
                "max distance to boundary (plan)",
                1e3 * max,
                "mm",
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::*;
    use crate::{Fairness, FixedVertices, HandleTargets};
    use nervi_core::mesh::primitives::{dome_height, lift, quad_grid};
    use nervi_core::mesh::{DVec3, MeshData};
    use nervi_core::solver::fd::{FdOptions, check_constraint};

    #[test]
    fn closest_point_on_corner_and_segment() {
        // Unit square, CCW.
        let p = [DVec2::ZERO, DVec2::X, DVec2::ONE, DVec2::Y];
        let segs: Vec<_> = (0..4).map(|k| [p[k], p[(k + 1) % 4]]).collect();
        let f = closest_on_segments(&segs, DVec2::new(0.3, -0.2)).unwrap();
        assert_eq!((f.point, f.distance), (DVec2::new(0.3, 0.0), 0.2));
        assert!((f.normal.abs() - DVec2::Y).length() < 1e-15);
        // Beyond the corner (1, 0): distance to the corner, direction from it.
        let f = closest_on_segments(&segs, DVec2::new(1.3, -0.4)).unwrap();
        assert_eq!(f.point, DVec2::X);
        assert!((f.distance - 0.5).abs() < 1e-15);
        assert!((f.normal.abs() - DVec2::new(0.6, 0.8)).length() < 1e-15);
        assert_eq!(closest_on_segments(&[], DVec2::ZERO), None);
        assert_eq!(
            closest_on_segments(&[[DVec2::X, DVec2::X]], DVec2::ZERO),
            None
        );
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let mut g = quad_grid(3, 3, 3.0, 3.0);
        lift(&mut g, dome_height(3.0, 3.0, 1.0));
        g.positions[5].z += 0.3; // an interior vertex
        let mut s = Supports::free(16);
        s.0[1] = Support::Gliding { z_fixed: true };
        s.0[3] = Support::Gliding { z_fixed: false }; // a corner
        s.0[8] = Support::Gliding { z_fixed: true };
        s.0[5] = Support::Gliding { z_fixed: true }; // interior: pulled to the boundary
        s.0[0] = Support::Fixed;
        let (mut app, e) = app_with_design(g);
        app.world_mut()
            .entity_mut(e)
            .insert((s, Gliding::default()));
        let r = check_constraint::<Gliding>(app.world(), e, FdOptions::default());
        assert_eq!(r.rows, 4 + 3);
        assert!(r.max_residual > 1e-2, "{r:?}");
        r.assert_ok(1e-8);
    }

    fn gliding_boundary(data: &MeshData, z_fixed: bool) -> Supports {
        Supports::boundary(&data.mesh, Support::Gliding { z_fixed })
    }

    fn metric(app: &bevy_app::App, e: Entity, key: &str) -> f64 {
        app.world().get::<Metrics>(e).unwrap().get(key).unwrap()
    }

    #[test]
    fn dragged_boundary_vertex_slides_along_its_edge() {
        // 6×6 grid over [-3, 3]²; vertex 2 is (-1, -3) on the bottom edge. Its target is 1.2 m
        // along the edge, 0.3 m outside it and 0.5 m up.
        for z_fixed in [true, false] {
            let g = quad_grid(6, 6, 6.0, 6.0);
            let s = gliding_boundary(&g, z_fixed);
            let target = DVec3::new(0.2, -3.3, 0.5);
            let (mut app, e) = app_with_design(g);
            app.world_mut().entity_mut(e).insert((
                s,
                Gliding::default(),
                Handles(vec![(2, target)]),
                HandleTargets::default(),
                Fairness::new(0.01),
            ));
            run(&mut app, e, 10);
            assert!(metric(&app, e, "gliding_max_mm") < 0.1);
            let p = positions(&app, e)[2];
            // Off the line by ~0.3 m / HARD_WEIGHT²: the handle is a weight-1 row.
            assert!((p.y + 3.0).abs() < 1e-4, "{p}");
            assert!(p.x > 0.1 && p.x < 0.2 + 1e-6, "moved along the edge: {p}");
            if z_fixed {
                assert!(p.z.abs() < 1e-4, "{p}");
            } else {
                assert!(p.z > 0.3 && p.z < 0.5, "{p}");
            }
        }
    }

    /// L-shaped plan (a 6×6 grid over [-3, 3]² without the cells in x, y > 0): a vertex on the
    /// inner edge y = 0 is pulled to a point nearest to the other inner edge, x = 0, so it has
    /// to turn the re-entrant corner (0, 0).
    #[test]
    fn vertex_turns_the_reentrant_corner_of_an_l_shape() {
        let full = quad_grid(6, 6, 6.0, 6.0);
        let keep = |i: usize, j: usize| i < 3 || j < 3;
        let faces: Vec<Vec<usize>> = full
            .mesh
            .faces()
            .enumerate()
            .filter(|(f, _)| keep(f % 6, f / 6))
            .map(|(_, f)| f.to_vec())
            .collect();
        // Drop the vertices no face uses.
        let mut new_id = vec![usize::MAX; full.positions.len()];
        let mut pts = Vec::new();
        for &v in faces.iter().flatten() {
            if new_id[v] == usize::MAX {
                new_id[v] = pts.len();
                pts.push(full.positions[v]);
            }
        }
        let faces: Vec<Vec<usize>> = faces
            .iter()
            .map(|f| f.iter().map(|&v| new_id[v]).collect())
            .collect();
        let l = MeshData::new(pts, &faces).unwrap();
        assert_eq!(l.mesh.boundary_loops().len(), 1);
        let find = |x: f64, y: f64| {
            l.positions
                .iter()
                .position(|p| p.distance(DVec3::new(x, y, 0.0)) < 1e-12)
                .unwrap()
        };
        let v = find(1.0, 0.0);
        let mut s = gliding_boundary(&l, true);
        s.0[find(-3.0, -3.0)] = Support::Fixed; // else the mesh may slide round its boundary
        let target = DVec3::new(-0.3, 1.5, 0.0);
        let (mut app, e) = app_with_design(l);
        app.world_mut().entity_mut(e).insert((
            s,
            Gliding::default(),
            FixedVertices::default(),
            Handles(vec![(v, target)]),
            HandleTargets::default(),
            Fairness::new(0.01),
        ));
        run(&mut app, e, 20);
        assert!(metric(&app, e, "gliding_max_mm") < 0.1);
        let p = positions(&app, e);
        assert!(
            p[v].x.abs() < 1e-4 && (p[v].y - 1.5).abs() < 1e-3,
            "on x = 0 now: {}",
            p[v]
        );
    }
}
