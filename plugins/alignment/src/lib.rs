//! Stress–curvature alignment (thesis ch. 4, §4.4.1): a triangle mesh under vertical load is
//! moved as little as possible so that its principal stress directions (from the force
//! densities, eq. 4.4) and its principal curvature directions (from the face normals, eq. 4.5)
//! coincide. By Proposition 3 only such shapes admit principal meshes in equilibrium.
//!
//! One constraint, [`Alignment`], holds every auxiliary unknown and equation of §4.4.1, all of
//! degree ≤ 2; it works with `equilibrium` (the force densities and the nodal balance) and is
//! usually paired with `closeness` and `fairness`. [`measure`] computes the misalignment from
//! the geometry and the force densities alone, so that it reports what the shape is, not what
//! the auxiliary unknowns claim.

pub mod constraint;
pub mod measure;

pub use constraint::Alignment;
pub use measure::{AlignmentReport, VertexAlignment, measure};

use bevy_app::{App, Plugin};
use nervi_core::solver::NerviAppExt;

/// Registers [`Alignment`]. Add it after the equilibrium plugin: it reads the force densities
/// the equilibrium declares and initializes.
pub struct NerviAlignmentPlugin;

impl Plugin for NerviAlignmentPlugin {
    fn build(&self, app: &mut App) {
        app.add_constraint::<Alignment>();
    }
}

#[cfg(test)]
mod tests;
