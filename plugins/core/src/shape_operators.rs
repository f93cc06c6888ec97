//! The curvature shape operator (thesis eq. 4.3) of a design as an ECS component, refreshed in
//! `PostUpdate` when the positions or the mesh change, for the designs that ask for it with a
//! [`CurvatureAnalysis`] (the ball operator costs a few edge-length balls per vertex, so it is
//! opt-in). The alignment plugin and the viewer read [`ShapeOperators`] instead of recomputing.

use crate::curvature::{
    CurvatureError, PrincipalCurvature, principal_from_operator, shape_operators,
};
use crate::mesh::PolyMesh;
use crate::schema::Positions;
use bevy_ecs::prelude::*;
use glam::DMat3;

/// Asks for the design's [`ShapeOperators`] with a ball of `radius` metres.
#[derive(Component, Debug, Clone, Copy, PartialEq)]
pub struct CurvatureAnalysis {
    radius: f64,
}

impl CurvatureAnalysis {
    /// A ball of `radius` metres; a few mean edge lengths suits field design (one ring is noisy).
    pub fn new(radius: f64) -> Result<Self, CurvatureError> {
        if radius > 0.0 && radius.is_finite() {
            Ok(Self { radius })
        } else {
            Err(CurvatureError::BadRadius(radius))
        }
    }

    pub fn radius(&self) -> f64 {
        self.radius
    }
}

/// Per-vertex shape operators W (symmetric 3×3) and the principal curvatures they give,
/// tangent to the area-weighted vertex normals, at the design's current positions.
#[derive(Component, Debug, Clone, PartialEq, Default)]
pub struct ShapeOperators {
    /// The ball radius they were computed with, m.
    pub radius: f64,
    pub operators: Vec<DMat3>,
    pub principal: Vec<PrincipalCurvature>,
}

impl ShapeOperators {
    pub fn compute(
        mesh: &PolyMesh,
        p: &[crate::mesh::DVec3],
        radius: f64,
    ) -> Result<Self, CurvatureError> {
        let operators = shape_operators(mesh, p, radius)?;
        let principal = operators
            .iter()
            .enumerate()
            .map(|(v, w)| principal_from_operator(w, mesh.vertex_normal(p, v)))
            .collect();
        Ok(Self {
            radius,
            operators,
            principal,
        })
    }
}

/// Designs whose shape operators are out of date.
type StaleCurvature = (
    Or<(
        Changed<Positions>,
        Changed<PolyMesh>,
        Changed<CurvatureAnalysis>,
    )>,
    With<CurvatureAnalysis>,
);

/// `PostUpdate` system: recomputes [`ShapeOperators`] of the designs with a
/// [`CurvatureAnalysis`] whose positions, mesh or radius changed. Positions that do not fit the
/// mesh (an edit half applied) remove the component rather than leave a stale one.
pub fn update_shape_operators(
    mut commands: Commands,
    stale: Query<(Entity, &PolyMesh, &Positions, &CurvatureAnalysis), StaleCurvature>,
) {
    for (e, mesh, p, analysis) in &stale {
        match ShapeOperators::compute(mesh, &p.0, analysis.radius) {
            Ok(ops) => commands.entity(e).insert(ops),
            Err(_) => commands.entity(e).remove::<ShapeOperators>(),
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::primitives::{sphere_patch, triangulate_quads};
    use bevy_app::{App, PostUpdate};

    #[test]
    fn a_bad_radius_is_refused() {
        for r in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert!(matches!(
                CurvatureAnalysis::new(r),
                Err(CurvatureError::BadRadius(_))
            ));
        }
    }

    /// On a sphere of radius 5 the refreshed component gives κ₁ = κ₂ = 1/5 away from the
    /// boundary, and it follows the positions: scaled ×2, the curvature halves.
    #[test]
    fn the_component_follows_the_positions() {
        let data = triangulate_quads(&sphere_patch(5.0, 24));
        let boundary = data.mesh.boundary_vertices();
        // Vertices at least one ball radius (at the first scale) from the boundary.
        let interior: Vec<usize> = (0..data.mesh.n_vertices())
            .filter(|&v| {
                boundary
                    .iter()
                    .all(|&b| data.positions[b].distance(data.positions[v]) > 1.5)
            })
            .collect();
        assert!(interior.len() > 20, "{} interior vertices", interior.len());
        let mut app = App::new();
        app.add_plugins(crate::NerviCorePlugin);
        let e = crate::solver::spawn_design(app.world_mut(), "sphere", data.clone());
        app.world_mut()
            .entity_mut(e)
            .insert(CurvatureAnalysis::new(1.5).unwrap());
        app.world_mut().run_schedule(PostUpdate);
        let interior_mean_k = |world: &World| {
            let ops = world.get::<ShapeOperators>(e).expect("computed");
            interior
                .iter()
                .map(|&v| 0.5 * (ops.principal[v].k1 + ops.principal[v].k2))
                .sum::<f64>()
                / interior.len() as f64
        };
        let k = interior_mean_k(app.world());
        assert!((k - 0.2).abs() < 0.01, "mean curvature {k}, expected 0.2");

        for x in &mut app.world_mut().get_mut::<Positions>(e).unwrap().0 {
            *x *= 2.0;
        }
        app.world_mut()
            .entity_mut(e)
            .insert(CurvatureAnalysis::new(3.0).unwrap());
        app.world_mut().run_schedule(PostUpdate);
        let k = interior_mean_k(app.world());
        assert!((k - 0.1).abs() < 0.005, "mean curvature {k}, expected 0.1");

        // Positions that no longer fit the mesh leave no stale operators behind.
        app.world_mut().get_mut::<Positions>(e).unwrap().0.pop();
        app.world_mut().run_schedule(PostUpdate);
        assert!(app.world().get::<ShapeOperators>(e).is_none());
    }
}
