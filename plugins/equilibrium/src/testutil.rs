//! Shared helpers of this crate's tests.

use bevy_app::App;
use bevy_ecs::prelude::*;
use nervi_core::mesh::MeshData;
use nervi_core::prelude::*;
use nervi_core::solver::DesignSettings;

/// An app with the core, geometry and equilibrium plugins and one design spawned from `data`.
pub fn app_with_design(data: MeshData) -> (App, Entity) {
    let mut app = App::new();
    app.add_plugins((
        NerviCorePlugin,
        nervi_geometry::NerviGeometryPlugin,
        crate::NerviEquilibriumPlugin,
    ));
    let e = spawn_design(app.world_mut(), "test", data);
    (app, e)
}

/// Runs up to `n` steps (stops early when converged) and returns the solver stats.
pub fn run(app: &mut App, e: Entity, n: usize) -> SolverStats {
    solve(app.world_mut(), e, n, |_, _| {}).expect("solve failed")
}

pub fn metric(app: &App, e: Entity, key: &str) -> f64 {
    let m = app.world().get::<Metrics>(e).unwrap();
    m.get(key)
        .unwrap_or_else(|| panic!("no metric {key} in {m:?}"))
}

/// Settings for force-finding to round-off: positions frozen, tolerances far below 1e-9.
pub fn force_finding() -> DesignSettings {
    DesignSettings(SolverSettings {
        freeze_positions: true,
        tolerance: 1e-14,
        step_tolerance: 1e-14,
        ..Default::default()
    })
}

/// Square pyramid: base corners 0..4 at (±a, ±a, 0) (CCW), apex 4 at (0, 0, h); four
/// triangles, open at the bottom. Edges: 4 bars apex–corner and 4 base bars.
pub fn pyramid(a: f64, h: f64) -> MeshData {
    let p = vec![
        DVec3::new(-a, -a, 0.0),
        DVec3::new(a, -a, 0.0),
        DVec3::new(a, a, 0.0),
        DVec3::new(-a, a, 0.0),
        DVec3::new(0.0, 0.0, h),
    ];
    let faces: Vec<Vec<usize>> = (0..4).map(|k| vec![4, k, (k + 1) % 4]).collect();
    MeshData::new(p, &faces).unwrap()
}
