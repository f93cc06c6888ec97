//! Stress–curvature alignment (thesis ch. 4, §4.4.1): a triangle mesh under vertical load is
//! moved as little as possible so that its principal stress directions (from the force
//! densities, eq. 4.4) and its principal curvature directions (from the face normals, eq. 4.5)
//! coincide. By Proposition 3 only such shapes admit principal meshes in equilibrium.
//!
//! One constraint, [`Alignment`], holds the auxiliary unknowns and equations of §4.4.1 (all of
//! degree ≤ 2) beyond the shape operator, which is the required term
//! `nervi_geometry::ShapeOperator` (shared with the absolute-curvature target); it works with
//! `equilibrium` (the force densities and the nodal balance) and is
//! usually paired with `closeness` and `fairness`. [`measure`] computes the misalignment from
//! the geometry and the force densities alone, so that it reports what the shape is, not what
//! the auxiliary unknowns claim.

pub mod constraint;
pub mod measure;

pub use constraint::Alignment;
pub use measure::{AlignmentReport, VertexAlignment, measure};

use bevy_app::{App, Plugin, PostUpdate};
use bevy_ecs::prelude::*;
use nervi_core::mesh::PolyMesh;
use nervi_core::schema::{Positions, Supports};
use nervi_core::solver::NerviAppExt;
use nervi_equilibrium::ForceDensities;

/// The design's two frames and their misalignment at the current positions and force
/// densities (see [`measure`]), refreshed in `PostUpdate` when either changes: what the
/// viewer draws.
#[derive(Component, Debug, Clone, PartialEq, Default)]
pub struct AlignmentFrames(pub AlignmentReport);

/// Designs whose frames are out of date.
type StaleFrames = (
    With<Alignment>,
    Or<(Changed<Positions>, Changed<ForceDensities>)>,
);

/// `PostUpdate` system: refreshes [`AlignmentFrames`] of the aligned designs that changed.
pub fn update_alignment_frames(
    mut commands: Commands,
    stale: Query<
        (
            Entity,
            &PolyMesh,
            &Positions,
            &ForceDensities,
            Option<&Supports>,
        ),
        StaleFrames,
    >,
) {
    for (e, mesh, p, w, supports) in &stale {
        if p.0.len() != mesh.n_vertices() || w.0.len() != mesh.n_edges() {
            commands.entity(e).remove::<AlignmentFrames>();
            continue;
        }
        commands
            .entity(e)
            .insert(AlignmentFrames(measure(mesh, &p.0, supports, &w.0)));
    }
}

/// Registers [`Alignment`] and the `PostUpdate` refresh of [`AlignmentFrames`]. Add it after
/// the equilibrium plugin: it reads the force densities the equilibrium declares and
/// initializes.
pub struct NerviAlignmentPlugin;

impl Plugin for NerviAlignmentPlugin {
    fn build(&self, app: &mut App) {
        app.add_constraint::<nervi_geometry::ShapeOperator>()
            .add_constraint::<Alignment>()
            .add_systems(PostUpdate, update_alignment_frames);
    }
}

#[cfg(test)]
mod tests;
