//! Nervi core: half-edge mesh, OBJ I/O, primitives, ECS schema, variable layout,
//! the Constraint/Energy plugin API and the guided-projection solver.

pub mod curvature;
pub mod mesh;
pub mod schema;
pub mod shape_operators;
pub mod solver;

use bevy_app::{App, Plugin};

/// Everything a plugin or an application usually needs.
pub mod prelude {
    pub use crate::NerviCorePlugin;
    pub use crate::mesh::{DVec3, MeshData, MeshError, PolyMesh};
    pub use crate::schema::{
        Handles, Loads, Metric, Metrics, Positions, Reference, Support, Supports,
    };
    pub use crate::shape_operators::{CurvatureAnalysis, ShapeOperators};
    pub use crate::solver::{
        Constraint, Design, DesignRef, GuidedProjectionPlugin, Layout, LayoutBuilder, NerviAppExt,
        Rows, SolveError, SolverSettings, SolverStats, Unknowns, Vars, cols3, solve, spawn_design,
        step_design,
    };
}

/// The core plugin: solver resources, the interactive `Update` step and the `PostUpdate`
/// curvature analysis of the designs that ask for it.
pub struct NerviCorePlugin;

impl Plugin for NerviCorePlugin {
    fn build(&self, app: &mut App) {
        app.add_plugins(solver::GuidedProjectionPlugin).add_systems(
            bevy_app::PostUpdate,
            shape_operators::update_shape_operators,
        );
    }
}
