//! Nervi's geometric constraints and energies (DESIGN §4): fixed vertices and handles,
//! closeness to a reference surface, gliding along boundary curves, fairness, planarity,
//! circular faces and conical vertices. Each is one component type implementing
//! [`nervi_core::solver::Constraint`], registered by [`NerviGeometryPlugin`].

/// The closest-point tree lives in the core (shared with remeshing).
pub use nervi_core::mesh::bvh;
pub mod circular;
pub mod closeness;
pub mod conical;
pub mod fairness;
pub mod fixed;
pub mod gliding;
pub mod offset;
pub mod planarity;

pub use circular::Circularity;
pub use closeness::Closeness;
pub use conical::Conical;
pub use fairness::Fairness;
pub use fixed::{FixedVertices, HandleTargets};
pub use gliding::Gliding;
pub use planarity::Planarity;

use bevy_app::{App, Plugin};
use nervi_core::solver::NerviAppExt;

/// Weight factor of hard rows (gliding supports) relative to weight 1: they count 100² = 10⁴
/// times as much in the least-squares step, so they hold to ~10⁻⁴ of an edge length per step.
/// Fixed vertices need no factor: they are held and eliminated (see `fixed.rs`).
pub const HARD_WEIGHT: f64 = 100.0;

/// Registers every geometric constraint and energy. Closeness and fairness are energies: they
/// are targets that never reach zero, so they do not take part in the convergence test.
pub struct NerviGeometryPlugin;

impl Plugin for NerviGeometryPlugin {
    fn build(&self, app: &mut App) {
        app.add_constraint::<FixedVertices>()
            .add_constraint::<HandleTargets>()
            .add_constraint::<Gliding>()
            .add_constraint::<Planarity>()
            .add_constraint::<Circularity>()
            .add_constraint::<Conical>()
            .add_energy::<Closeness>()
            .add_energy::<Fairness>();
    }
}

#[cfg(test)]
pub(crate) mod testutil;
