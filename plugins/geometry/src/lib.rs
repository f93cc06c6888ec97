//! Nervi's geometric constraints and energies (DESIGN §4): fixed vertices and handles,
//! closeness to a reference surface, gliding along boundary curves, fairness, planarity,
//! circular faces, conical vertices, and the shape-operator unknowns that curvature terms share. Each is one component type implementing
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
pub mod shape_operator;

pub use circular::Circularity;
pub use closeness::Closeness;
pub use conical::Conical;
pub use fairness::Fairness;
pub use fixed::{FixedVertices, HandleTargets};
pub use gliding::Gliding;
pub use planarity::{FACE_NORMALS_BLOCK, FaceNormals, Planarity};
pub use shape_operator::ShapeOperator;

use bevy_app::{App, Plugin};
use nervi_core::solver::{NerviAppExt, NerviBlockExt};

/// The factor on hard rows lives in the solver (see `Constraint::HARD`).
pub use nervi_core::solver::HARD_WEIGHT;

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
            .add_constraint::<ShapeOperator>()
            .add_energy::<Closeness>()
            .add_energy::<Fairness>()
            .add_block_mirror(FACE_NORMALS_BLOCK);
    }
}

#[cfg(test)]
pub(crate) mod testutil;
