//! Fixed vertices (supports) and handle targets. Fixed vertices are held: the solver sets them
//! to their initial positions and eliminates them from the step (no rows at all). Handles are
//! wishes: linear rows (v − target)/L = 0 per coordinate.

use bevy_ecs::prelude::*;
use nervi_core::mesh::DVec3;
use nervi_core::prelude::*;

/// Holds every `Support::Fixed` vertex exactly at its initial position, by elimination from
/// the solver's unknowns. A weight of 0 switches it off; any positive weight holds exactly.
#[derive(Component, Debug, Clone, PartialEq)]
pub struct FixedVertices {
    pub weight: f64,
}

impl Default for FixedVertices {
    fn default() -> Self {
        Self { weight: 1.0 }
    }
}

/// Pulls each vertex of the design's `Handles` to its target (weight as given: a drag is a
/// wish, not a support).
#[derive(Component, Debug, Clone, PartialEq)]
pub struct HandleTargets {
    pub weight: f64,
}

impl Default for HandleTargets {
    fn default() -> Self {
        Self { weight: 1.0 }
    }
}

fn push_targets(
    x: &Vars,
    inv_l: f64,
    targets: impl Iterator<Item = (usize, DVec3)>,
    out: &mut Rows,
) {
    for (v, t) in targets {
        let c = x.position_cols(v);
        for k in 0..3 {
            out.push_linear(x.x, &[(c[k], inv_l)], t[k] * inv_l);
        }
    }
}

fn max_distance_mm(x: &Vars, targets: impl Iterator<Item = (usize, DVec3)>) -> Option<f64> {
    targets
        .map(|(v, t)| 1e3 * (x.position(v) - t).length())
        .reduce(f64::max)
}

impl Constraint for FixedVertices {
    const NAME: &'static str = "fixed";
    const DESCRIPTION: &'static str =
        "fixed supports: held at their initial positions, eliminated from the unknowns";
    const METRICS: &'static [&'static str] = &["fixed_max_mm"];
    const HARD: bool = true;

    fn weight(&self) -> f64 {
        self.weight
    }

    fn set_weight(&mut self, weight: f64) {
        self.weight = weight;
    }

    fn held(&self, design: &DesignRef, layout: &Layout, out: &mut Vec<(usize, f64)>) {
        if let Some(s) = design.supports()
            && self.weight > 0.0
        {
            let b = layout.positions();
            for v in s.fixed() {
                for k in 0..3 {
                    out.push((b.col(v, k), design.initial[v][k]));
                }
            }
        }
    }

    fn rows(&self, _design: &DesignRef, _x: &Vars, _out: &mut Rows) {}

    fn metrics(&self, design: &DesignRef, x: &Vars, out: &mut Metrics) {
        if let Some(s) = design.supports()
            && let Some(d) = max_distance_mm(x, s.fixed().map(|v| (v, design.initial[v])))
        {
            out.push(
                Self::NAME,
                "fixed_max_mm",
                "max support displacement",
                d,
                "mm",
            );
        }
    }
}

impl Constraint for HandleTargets {
    const NAME: &'static str = "handles";
    const DESCRIPTION: &'static str = "handles: dragged vertices pulled to their targets";
    const METRICS: &'static [&'static str] = &["handles_max_mm"];

    fn weight(&self) -> f64 {
        self.weight
    }

    fn set_weight(&mut self, weight: f64) {
        self.weight = weight;
    }

    fn rows(&self, design: &DesignRef, x: &Vars, out: &mut Rows) {
        if let Some(h) = design.handles() {
            push_targets(x, 1.0 / design.length_scale, h.0.iter().copied(), out);
        }
    }

    fn metrics(&self, design: &DesignRef, x: &Vars, out: &mut Metrics) {
        if let Some(h) = design.handles()
            && let Some(d) = max_distance_mm(x, h.0.iter().copied())
        {
            out.push(Self::NAME, "handles_max_mm", "max handle distance", d, "mm");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Fairness;
    use crate::testutil::*;
    use nervi_core::mesh::primitives::quad_grid;
    use nervi_core::solver::fd::{FdOptions, check_constraint};

    #[test]
    fn handle_jacobian_matches_finite_differences_and_fixed_vertices_are_held() {
        let g = quad_grid(3, 3, 3.0, 3.0);
        let initial = g.positions.clone();
        let mut s = Supports::free(16);
        s.0[0] = Support::Fixed;
        s.0[5] = Support::Fixed;
        let (mut app, e) = app_with_design(g);
        app.world_mut().entity_mut(e).insert((
            s,
            FixedVertices::default(),
            Handles(vec![(10, DVec3::new(0.1, 0.2, 1.0))]),
            HandleTargets::default(),
        ));
        let r = check_constraint::<HandleTargets>(app.world(), e, FdOptions::default());
        assert_eq!(r.rows, 3);
        r.assert_ok(1e-8);
        // The handle pulls vertex 10 up; fairness-free, the fixed vertices cannot follow at all.
        run(&mut app, e, 3);
        let p = positions(&app, e);
        assert_eq!((p[0], p[5]), (initial[0], initial[5]), "held exactly");
        assert!((p[10].z - 1.0).abs() < 1e-6, "{}", p[10]);
        let stats = app.world().get::<SolverStats>(e).unwrap();
        assert_eq!(
            stats.variables,
            3 * 16 - 6,
            "fixed vertices are not unknowns"
        );
        assert_eq!(
            app.world().get::<Metrics>(e).unwrap().get("fixed_max_mm"),
            Some(0.0)
        );
    }

    #[test]
    fn dragged_vertex_reaches_target_while_supports_hold() {
        // Flat 6×6 grid, boundary fixed, centre vertex dragged 1 m up, fairness spreads it.
        let g = quad_grid(6, 6, 6.0, 6.0);
        let s = Supports::boundary(&g.mesh, Support::Fixed);
        let centre = 3 + 3 * 7;
        let target = g.positions[centre] + DVec3::Z;
        let (mut app, e) = app_with_design(g);
        app.world_mut().entity_mut(e).insert((
            s,
            FixedVertices::default(),
            Handles(vec![(centre, target)]),
            HandleTargets { weight: 10.0 },
            Fairness::new(0.1),
        ));
        run(&mut app, e, 10);
        let m = app.world().get::<Metrics>(e).unwrap();
        assert!(m.get("fixed_max_mm").unwrap() < 1.0, "{:?}", m);
        assert!(m.get("handles_max_mm").unwrap() < 10.0, "{:?}", m);
        let p = positions(&app, e);
        // Neighbours of the centre were lifted by fairness, but less than the centre.
        let nb = p[centre + 1].z;
        assert!(nb > 0.2 && nb < 0.99, "{nb}");
    }

    #[test]
    fn supports_changed_mid_solve_hold_the_vertices_where_they_are_then() {
        // Drag vertex 10 up, then release the handle and fix it: inserting the new supports
        // is all it takes (change detection), it stays at its dragged height, not the
        // height the solver state was first built from.
        let g = quad_grid(3, 3, 3.0, 3.0);
        let mut s = Supports::free(16);
        s.0[0] = Support::Fixed;
        let (mut app, e) = app_with_design(g);
        app.world_mut().entity_mut(e).insert((
            s.clone(),
            FixedVertices::default(),
            Handles(vec![(10, DVec3::new(1.0, 2.0, 1.0))]),
            HandleTargets::default(),
            Fairness::new(0.1),
        ));
        run(&mut app, e, 3);
        let dragged = positions(&app, e)[10];
        assert!(dragged.z > 0.5, "{dragged}");
        s.0[10] = Support::Fixed;
        app.world_mut()
            .entity_mut(e)
            .insert((s, Handles(Vec::new())));
        run(&mut app, e, 5);
        let p = positions(&app, e)[10];
        assert_eq!(
            p, dragged,
            "the newly fixed vertex is held where it was fixed"
        );
    }
}
