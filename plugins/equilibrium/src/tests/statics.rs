//! Force-finding (positions frozen) on structures whose force densities are known by hand.

use crate::testutil::*;
use crate::{AllowableStress, Equilibrium, EquilibriumMode, EquilibriumOutputs, outputs};
use bevy_app::App;
use bevy_ecs::prelude::*;
use nervi_core::mesh::primitives::quad_grid;
use nervi_core::prelude::*;

fn solved_outputs(app: &App, e: Entity) -> EquilibriumOutputs {
    outputs(app.world(), e).expect("solved design has outputs")
}

/// Square pyramid, corners fixed, apex free: by symmetry each apex bar has w = Pₐ/(4h), Pₐ the
/// apex load (point + half of 4 bars' self-weight + a third of 4 triangles' area load).
#[test]
fn pyramid_force_densities_reactions_and_volume_by_hand() {
    let (a, h, point, sw, q) = (3.0f64, 2.0f64, 10.0, 0.5, 1.5);
    let data = pyramid(a, h);
    let mut supports = Supports::free(5);
    for c in 0..4 {
        supports.0[c] = Support::Fixed;
    }
    let (mut app, e) = app_with_design(data.clone());
    app.world_mut().entity_mut(e).insert((
        supports,
        Loads {
            self_weight_kn_per_m: sw,
            area_kn_per_m2: q,
            point_kn: vec![(4, point)],
        },
        Equilibrium::default(),
        force_finding(),
    ));
    let stats = run(&mut app, e, 10);
    assert_eq!(app.world().get::<Positions>(e).unwrap().0, data.positions);
    let bar = (2.0 * a * a + h * h).sqrt(); // apex–corner length
    let tri = a * (a * a + h * h).sqrt(); // area of one side triangle
    let apex = point + 0.5 * sw * 4.0 * bar + q * 4.0 * tri / 3.0;
    let w = apex / (4.0 * h);
    let o = solved_outputs(&app, e);
    for (k, [i, j]) in data.mesh.edges().enumerate() {
        if i == 4 || j == 4 {
            assert!(
                (o.force_densities[k] - w).abs() < 1e-9,
                "{:?}",
                o.force_densities
            );
            assert!((o.axial_forces[k] - w * bar).abs() < 1e-9);
        } else {
            assert_eq!(
                o.force_densities[k], 0.0,
                "bars between supports carry nothing"
            );
        }
    }
    // Each corner: the bar pushes it out and down; the support pushes back up and in.
    let corner = 0.5 * sw * (bar + 4.0 * a) + q * 2.0 * tri / 3.0;
    assert_eq!(o.reactions.len(), 4);
    for &(v, r) in &o.reactions {
        let c = data.positions[v];
        let expected = DVec3::new(-w * c.x, -w * c.y, w * h + corner);
        assert!(
            (r - expected).length() < 1e-9,
            "corner {v}: {r} vs {expected}"
        );
    }
    let total: f64 = o.reactions.iter().map(|(_, r)| r.z).sum();
    assert!((total - (apex + 4.0 * corner)).abs() < 1e-9);
    assert!((o.total_load_kn - total).abs() < 1e-9);
    let sigma = AllowableStress::default().kn_per_m2();
    assert!((o.volume_m3 - 4.0 * w * bar * bar / sigma).abs() < 1e-15);
    // Maxwell: the apex load P = 4wh at height h and the corner reactions' horizontal parts
    // −w·(cₓ, c_y) at the corners do Σ F·x = −4wh² − 4·2a²w = −4w·bar²: all compression, so the
    // volume is the bound.
    assert!(
        (o.maxwell_bound_m3 - o.volume_m3).abs() < 1e-12 * o.volume_m3,
        "{} vs {}",
        o.maxwell_bound_m3,
        o.volume_m3
    );
    assert!((o.max_compression_kn - w * bar).abs() < 1e-9 && o.max_tension_kn == 0.0);
    assert!(metric(&app, e, "equilibrium_max_pct") < 1e-9, "{stats:?}");
    assert!((metric(&app, e, "volume_m3") - o.volume_m3).abs() < 1e-15);
}

/// 3×3 grid, boundary fixed at z = 0, the 4 inner vertices lifted to h with point load P (and
/// self-weight): horizontal balance asks equal w on opposite bars, vertical 2wh = Pᵢ, so all 12
/// bars at the inner vertices have w = Pᵢ/(2h) — a determinate system (12 equations, 12 bars).
/// The stress estimate there is diag(2wa², 2wa²).
#[test]
fn lifted_grid_force_densities_and_stress_by_hand() {
    let (cell, h, point, sw) = (2.0f64, 1.5f64, 6.0, 0.5);
    let mut data = quad_grid(3, 3, 3.0 * cell, 3.0 * cell);
    let inner = [5, 6, 9, 10];
    for v in inner {
        data.positions[v].z = h;
    }
    let (mut app, e) = app_with_design(data.clone());
    app.world_mut().entity_mut(e).insert((
        Supports::boundary(&data.mesh, Support::Fixed),
        Loads {
            self_weight_kn_per_m: sw,
            point_kn: inner.iter().map(|&v| (v, point)).collect(),
            ..Default::default()
        },
        Equilibrium::default(),
        force_finding(),
    ));
    run(&mut app, e, 10);
    let slant = (cell * cell + h * h).sqrt();
    let load = point + 0.5 * sw * (2.0 * slant + 2.0 * cell);
    let w = load / (2.0 * h);
    let o = solved_outputs(&app, e);
    let mut bars = 0;
    for (k, [i, j]) in data.mesh.edges().enumerate() {
        if inner.contains(&i) || inner.contains(&j) {
            assert!(
                (o.force_densities[k] - w).abs() < 1e-9,
                "edge {i}-{j}: {}",
                o.force_densities[k]
            );
            bars += 1;
        } else {
            assert_eq!(o.force_densities[k], 0.0);
        }
    }
    assert_eq!(bars, 12);
    for v in inner {
        let s = o.stress[v];
        let d = 2.0 * w * cell * cell;
        assert!((s.tensor[0] - d).abs() < 1e-8 && (s.tensor[1] - d).abs() < 1e-8);
        assert!(s.tensor[2].abs() < 1e-8, "{s:?}");
        assert!(o.residuals[v].length() < 1e-9);
    }
    assert!(metric(&app, e, "equilibrium_mean_pct") < 1e-9);
}

/// A flat grid cannot carry a vertical load: the solve stays finite and reports the whole load
/// as residual at every free vertex (100 % of the mean vertex load), with w = 0.
#[test]
fn flat_grid_is_reported_infeasible_without_nans() {
    let data = quad_grid(4, 4, 8.0, 8.0);
    let (mut app, e) = app_with_design(data.clone());
    app.world_mut().entity_mut(e).insert((
        Supports::boundary(&data.mesh, Support::Fixed),
        Loads {
            area_kn_per_m2: 1.5,
            ..Default::default()
        },
        Equilibrium::default(),
        force_finding(),
    ));
    run(&mut app, e, 5);
    let o = solved_outputs(&app, e);
    assert!(
        o.force_densities.iter().all(|w| w.abs() < 1e-12),
        "{:?}",
        o.force_densities
    );
    // Every interior vertex carries 4 quarter cells of 4 m²: 6 kN, all of it unbalanced.
    assert_eq!(o.free_vertices, 9);
    for v in 0..25 {
        if !data.mesh.is_boundary_vertex(v) {
            assert!((o.residuals[v] - DVec3::new(0.0, 0.0, -6.0)).length() < 1e-9);
        }
    }
    assert!((metric(&app, e, "equilibrium_mean_pct") - 100.0).abs() < 1e-9);
    assert!((o.equilibrium_max_pct - 100.0).abs() < 1e-9);
    assert_eq!(o.worst_vertices(3).len(), 3);
}

/// The pyramid cannot hang: tension-only leaves the apex unbalanced (w → 0⁻, 100 % error),
/// compression-only reproduces the hand answer.
#[test]
fn sign_modes_on_the_pyramid() {
    for (mode, expect_pct) in [
        (EquilibriumMode::Compression, 0.0),
        (EquilibriumMode::Tension, 100.0),
    ] {
        let data = pyramid(3.0, 2.0);
        let mut supports = Supports::free(5);
        (0..4).for_each(|c| supports.0[c] = Support::Fixed);
        let (mut app, e) = app_with_design(data);
        app.world_mut().entity_mut(e).insert((
            supports,
            Loads {
                point_kn: vec![(4, 8.0)],
                ..Default::default()
            },
            Equilibrium::new(1.0, mode),
            force_finding(),
        ));
        run(&mut app, e, 30);
        let o = solved_outputs(&app, e);
        let pct = metric(&app, e, "equilibrium_mean_pct");
        assert!(
            (pct - expect_pct).abs() < 1.0,
            "{mode:?}: {pct} %, w = {:?}",
            o.force_densities
        );
        match mode {
            EquilibriumMode::Tension => {
                assert!(
                    o.force_densities.iter().all(|&w| w <= 1e-12),
                    "{:?}",
                    o.force_densities
                )
            }
            _ => assert!(
                (o.force_densities[0] - 1.0).abs() < 1e-6,
                "{:?}",
                o.force_densities
            ),
        }
    }
}

/// Without supports nothing carries the load to the ground: the bars' forces cancel in pairs,
/// so the residuals sum to the total load and their mean is at least the mean load (100 %).
/// The solve stays finite, frozen or not.
#[test]
fn design_without_supports_reports_at_least_the_whole_load() {
    for frozen in [true, false] {
        let data = nervi_core::mesh::primitives::noisy_quad_dome(4, 10.0, 1);
        let (mut app, e) = app_with_design(data);
        app.world_mut().entity_mut(e).insert((
            Loads {
                self_weight_kn_per_m: 0.5,
                area_kn_per_m2: 1.5,
                point_kn: vec![],
            },
            Equilibrium::default(),
        ));
        if frozen {
            app.world_mut().entity_mut(e).insert(force_finding());
        }
        run(&mut app, e, 5);
        let o = solved_outputs(&app, e);
        assert!(o.force_densities.iter().all(|w| w.is_finite()));
        let total: DVec3 = o.residuals.iter().sum();
        assert!((total + DVec3::Z * o.total_load_kn).length() < 1e-9 * o.total_load_kn);
        assert!(
            o.equilibrium_mean_pct >= 100.0 - 1e-9,
            "{}",
            o.equilibrium_mean_pct
        );
        assert!(o.reactions.is_empty());
    }
}
