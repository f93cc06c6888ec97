//! Shared helpers of this crate's tests.

use bevy_app::App;
use bevy_ecs::prelude::*;
use nervi_core::mesh::MeshData;
use nervi_core::prelude::*;

/// An app with the core and geometry plugins and one design spawned from `data`.
pub fn app_with_design(data: MeshData) -> (App, Entity) {
    let mut app = App::new();
    app.add_plugins((NerviCorePlugin, crate::NerviGeometryPlugin));
    let e = spawn_design(app.world_mut(), "test", data);
    (app, e)
}

/// Runs up to `n` steps (stops early when converged) and returns the solver stats.
pub fn run(app: &mut App, e: Entity, n: usize) -> SolverStats {
    solve(app.world_mut(), e, n, |_, _| {}).expect("solve failed")
}

pub fn positions(app: &App, e: Entity) -> Vec<DVec3> {
    app.world().get::<Positions>(e).unwrap().0.clone()
}
