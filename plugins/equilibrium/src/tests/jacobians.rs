//! Finite-difference checks of every row of the equilibrium constraint, in all modes, with
//! self-weight, area and point loads on, on quads, triangles and free boundary vertices.

use crate::testutil::*;
use crate::{Equilibrium, EquilibriumMode};
use nervi_core::mesh::MeshData;
use nervi_core::mesh::primitives::{noisy_quad_dome, triangulate_quads};
use nervi_core::prelude::*;
use nervi_core::solver::fd::{FdOptions, check_constraint};

fn loads() -> Loads {
    Loads {
        self_weight_kn_per_m: 0.5,
        area_kn_per_m2: 1.5,
        point_kn: vec![(7, 4.0)],
    }
}

/// Boundary vertices alternate fixed / gliding / free, so some boundary vertices are free.
fn mixed_supports(data: &MeshData) -> Supports {
    let mut s = Supports::free(data.positions.len());
    for (k, v) in data.mesh.boundary_vertices().into_iter().enumerate() {
        s.0[v] = match k % 3 {
            0 => Support::Fixed,
            1 => Support::Gliding { z_fixed: false },
            _ => Support::Free,
        };
    }
    s
}

fn check(data: MeshData, mode: EquilibriumMode) {
    let (mesh, supports) = (data.mesh.clone(), mixed_supports(&data));
    let (mut app, e) = app_with_design(data);
    app.world_mut()
        .entity_mut(e)
        .insert((supports.clone(), loads(), Equilibrium::new(1.0, mode)));
    let r = check_constraint::<Equilibrium>(app.world(), e, FdOptions::default());
    let free = supports.count(|s| s == Support::Free);
    let active = mesh
        .edges()
        .filter(|&[a, b]| !supports.is_supported(a) || !supports.is_supported(b))
        .count();
    let sign_rows = if mode == EquilibriumMode::Any {
        0
    } else {
        active
    };
    assert_eq!(r.rows, 3 * free + sign_rows, "{mode:?}");
    // Positions and force densities only: the load is a function of the positions.
    assert_eq!(r.unknowns, 3 * mesh.n_vertices() + mesh.n_edges());
    assert!(r.max_residual > 1e-3, "check at a non-trivial point: {r:?}");
    r.assert_ok(1e-6);
}

#[test]
fn jacobians_match_finite_differences_in_every_mode() {
    for mode in [
        EquilibriumMode::Any,
        EquilibriumMode::Compression,
        EquilibriumMode::Tension,
    ] {
        check(noisy_quad_dome(4, 10.0, 3), mode);
        check(triangulate_quads(&noisy_quad_dome(3, 10.0, 5)), mode);
    }
}

#[test]
fn only_point_loads_have_rows_without_load_gradients() {
    let data = noisy_quad_dome(3, 10.0, 2);
    let supports = Supports::boundary(&data.mesh, Support::Fixed);
    let (mut app, e) = app_with_design(data);
    app.world_mut().entity_mut(e).insert((
        supports,
        Loads {
            point_kn: vec![(5, 2.0), (6, 1.0)],
            ..Default::default()
        },
        Equilibrium::default(),
    ));
    let r = check_constraint::<Equilibrium>(app.world(), e, FdOptions::default());
    // 4 interior vertices × 3 rows; unknowns: 16 positions and 24 force densities.
    assert_eq!((r.rows, r.unknowns), (12, 16 * 3 + 24));
    r.assert_ok(1e-6);
}
