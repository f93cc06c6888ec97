//! How to write a Nervi constraint: uniform panel size.
//!
//! One file: the component, the `Constraint` impl, registration, a finite-difference test and
//! an end-to-end test. Run it with `cargo run --release -p nervi_geometry --example edge_length`.
//!
//! The constraint asks every edge to have the target length ℓ: |vᵢ − vⱼ|² − ℓ² = 0, a quadratic
//! equation, divided by L² (the design's length scale) to make it dimensionless.

use bevy_app::App;
use bevy_ecs::prelude::*;
use nervi_core::mesh::primitives::noisy_quad_dome;
use nervi_core::prelude::*;
use nervi_core::solver::entries;
use nervi_geometry::{Closeness, FixedVertices, NerviGeometryPlugin};

#[derive(Component)]
struct EdgeLength {
    weight: f64,
    /// Target length in metres.
    target: f64,
}

impl Constraint for EdgeLength {
    const NAME: &'static str = "edge_length";

    fn weight(&self) -> f64 {
        self.weight
    }

    fn rows(&self, design: &DesignRef, x: &Vars, out: &mut Rows) {
        let mesh = design.mesh;
        let inv_l2 = 1.0 / (design.length_scale * design.length_scale);
        out.par_fill(mesh.n_edges(), |e, out| {
            let [i, j] = mesh.edge(e);
            let d = x.position(j) - x.position(i);
            let e = entries::difference(x.position_cols(j), x.position_cols(i), 2.0 * d * inv_l2);
            out.push(
                &e,
                (d.length_squared() - self.target * self.target) * inv_l2,
            );
        });
    }

    fn metrics(&self, design: &DesignRef, x: &Vars, out: &mut Metrics) {
        let p = x.positions();
        let dev = (0..design.mesh.n_edges())
            .map(|e| (design.mesh.edge_length(&p, e) - self.target).abs())
            .fold(0.0, f64::max);
        out.push(
            Self::NAME,
            "edge_length_max_dev_mm",
            "max edge length deviation",
            1e3 * dev,
            "mm",
        );
    }
}

/// Solves a noisy 12×12 dome towards uniform edges and returns the max deviation (mm) before
/// and after.
fn run() -> (f64, f64) {
    let data = noisy_quad_dome(12, 12.0, 5);
    let target = data.mesh.mean_edge_length(&data.positions);
    let before = (0..data.mesh.n_edges())
        .map(|e| (data.mesh.edge_length(&data.positions, e) - target).abs())
        .fold(0.0, f64::max);
    let mut app = App::new();
    app.add_plugins((NerviCorePlugin, NerviGeometryPlugin))
        .add_constraint::<EdgeLength>();
    let supports = Supports::boundary(&data.mesh, Support::Fixed);
    let e = spawn_design(app.world_mut(), "example", data);
    app.world_mut().entity_mut(e).insert((
        supports,
        FixedVertices::default(),
        EdgeLength {
            weight: 1.0,
            target,
        },
        Closeness::new(0.1),
    ));
    solve(app.world_mut(), e, 20, |_, _| {}).expect("solve");
    let after = app
        .world()
        .get::<Metrics>(e)
        .unwrap()
        .get("edge_length_max_dev_mm")
        .unwrap();
    (1e3 * before, after)
}

fn main() {
    let (before, after) = run();
    println!("max edge length deviation: {before:.1} mm -> {after:.1} mm");
}

#[cfg(test)]
mod tests {
    use super::*;
    use nervi_core::solver::fd::{FdOptions, check_constraint};

    #[test]
    fn jacobian_matches_finite_differences() {
        let mut app = App::new();
        app.add_plugins(NerviCorePlugin)
            .add_constraint::<EdgeLength>();
        let e = spawn_design(app.world_mut(), "t", noisy_quad_dome(3, 3.0, 1));
        app.world_mut().entity_mut(e).insert(EdgeLength {
            weight: 1.0,
            target: 1.0,
        });
        check_constraint::<EdgeLength>(app.world(), e, FdOptions::default()).assert_ok(1e-6);
    }

    #[test]
    fn edges_become_uniform() {
        let (before, after) = run();
        // The boundary of a dome over a square is fixed and uniform; the interior can follow.
        assert!(after < 0.2 * before, "{before} mm -> {after} mm");
    }
}
