//! Form-finding: positions and force densities together, with the geometric constraints.

use crate::testutil::*;
use crate::{
    Equilibrium, EquilibriumError, EquilibriumMode, EquilibriumOutputs, check_inputs,
    force_densities,
};
use nervi_core::mesh::MeshData;
use nervi_core::mesh::primitives::{
    add_noise, lift, noisy_quad_dome, quad_grid, translational_dome_height,
};
use nervi_core::prelude::*;
use nervi_core::solver::step_design;
use nervi_geometry::{Closeness, Fairness, Planarity};

fn realistic() -> Loads {
    Loads {
        self_weight_kn_per_m: 0.5,
        area_kn_per_m2: 1.5,
        point_kn: vec![],
    }
}

/// Translational dome (20 m span, 4 m rise, 12×12 cells of 1.67 m) with its interior vertices
/// moved by up to 5 cm: neither planar nor in equilibrium.
fn perturbed_dome() -> MeshData {
    let mut data = quad_grid(12, 12, 20.0, 20.0);
    lift(&mut data, translational_dome_height(20.0, 20.0, 4.0));
    let mesh = data.mesh.clone();
    add_noise(&mut data.positions, 0.05, 4, |v| mesh.is_boundary_vertex(v));
    data
}

/// The perturbed dome with a dimple of 1.5 m in its middle: a funicular shape for the same
/// loads needs tension across the dimple (a dome is convex, the dimple concave).
fn dimpled_dome() -> MeshData {
    let mut data = perturbed_dome();
    for p in &mut data.positions {
        p.z -= 1.5 * (-(p.x * p.x + p.y * p.y) / 8.0).exp();
    }
    data
}

fn post_optimization(mode: EquilibriumMode) -> (bevy_app::App, bevy_ecs::entity::Entity) {
    post_optimization_of(perturbed_dome(), mode, 0.01)
}

fn post_optimization_of(
    data: MeshData,
    mode: EquilibriumMode,
    closeness: f64,
) -> (bevy_app::App, bevy_ecs::entity::Entity) {
    let supports = Supports::boundary(&data.mesh, Support::Fixed);
    let (mut app, e) = app_with_design(data);
    app.world_mut().entity_mut(e).insert((
        supports,
        realistic(),
        Equilibrium::new(1.0, mode),
        Planarity { weight: 1.0 },
        Fairness::new(0.01),
        Closeness::new(closeness),
        nervi_geometry::FixedVertices::default(),
    ));
    (app, e)
}

/// The post-optimization of the perturbed dome (boundary fixed): planar and in equilibrium
/// within 10 steps.
#[test]
fn perturbed_dome_reaches_planarity_and_equilibrium_in_ten_steps() {
    let (mut app, e) = post_optimization(EquilibriumMode::Any);
    // Before: the perturbed input is neither planar nor in equilibrium.
    step_design(app.world_mut(), e).unwrap();
    let first = app.world().get::<SolverStats>(e).unwrap().terms.clone();
    let max = |name: &str| first.iter().find(|t| t.name == name).unwrap().max;
    assert!(
        max("equilibrium") > 0.05 && max("planarity") > 1e-3,
        "{first:?}"
    );
    let stats = run(&mut app, e, 9);
    assert_eq!(stats.iterations, 10);
    assert_eq!(
        stats.symbolic_analyses, 1,
        "the row pattern must not change between steps"
    );
    let (planarity, eq) = (
        metric(&app, e, "planarity_max_pct"),
        metric(&app, e, "equilibrium_mean_pct"),
    );
    assert!(
        planarity < 2.0 && eq < 1.0,
        "after 10 steps: {planarity} %, {eq} %"
    );
    assert!(metric(&app, e, "max_compression_kN") > 1.0);
}

/// The dimpled dome's own geometry needs members in tension across its dimple; compression-only
/// form-finding ends without any (in the solver's own unknowns, not only in the clipped report),
/// balanced and planar.
#[test]
fn compression_only_dome_ends_without_tension() {
    let raw = |app: &bevy_app::App, e| {
        let states = app.world().resource::<nervi_core::solver::SolverStates>();
        let gp = &states.0[&e];
        let b = gp.layout().unwrap().block(crate::FORCE_DENSITIES).unwrap();
        let w = &gp.unknowns()[b.range()];
        w.iter()
            .fold((f64::MAX, f64::MIN), |(a, b), &w| (a.min(w), b.max(w)))
    };
    // The best forces for the dimple as it is include tension (force-finding on its geometry;
    // it cannot be balanced as it is at all, the dimple must change).
    let (mut app, e) = post_optimization_of(dimpled_dome(), EquilibriumMode::Any, 0.01);
    app.world_mut().entity_mut(e).insert(force_finding());
    run(&mut app, e, 20);
    let (min, max) = raw(&app, e);
    assert!(min < -0.01 * max, "without the bound: [{min}, {max}]");
    let (mut app, e) = post_optimization_of(dimpled_dome(), EquilibriumMode::Compression, 0.01);
    run(&mut app, e, 20);
    let (planarity, eq) = (
        metric(&app, e, "planarity_max_pct"),
        metric(&app, e, "equilibrium_mean_pct"),
    );
    assert!(
        planarity < 2.0 && eq < 1.0,
        "after 20 steps: {planarity} %, {eq} %"
    );
    let (min, max) = raw(&app, e);
    assert!(min > -1e-3 * max, "raw force densities in [{min}, {max}]");
    assert!(
        force_densities(app.world(), e)
            .unwrap()
            .iter()
            .all(|&w| w >= 0.0)
    );
}

/// The `PostUpdate` system stores the outputs of the current state in the design.
#[test]
fn outputs_component_follows_the_solver_state() {
    let data = noisy_quad_dome(6, 12.0, 2);
    let supports = Supports::boundary(&data.mesh, Support::Fixed);
    let (mut app, e) = app_with_design(data);
    app.world_mut()
        .entity_mut(e)
        .insert((supports, realistic(), Equilibrium::default()));
    app.update();
    assert!(
        app.world().get::<EquilibriumOutputs>(e).is_none(),
        "no step yet, no forces"
    );
    run(&mut app, e, 3);
    app.update();
    let o = app.world().get::<EquilibriumOutputs>(e).unwrap();
    assert_eq!(o.force_densities, force_densities(app.world(), e).unwrap());
    assert!((o.equilibrium_mean_pct - metric(&app, e, "equilibrium_mean_pct")).abs() < 1e-12);
    // Vertical reactions carry the whole load (up to the residual at the free vertices).
    let rz: f64 = o.reactions.iter().map(|(_, r)| r.z).sum();
    let unbalanced: f64 = o.residuals.iter().map(|r| r.z).sum();
    assert!(
        (rz - unbalanced - o.total_load_kn).abs() < 1e-9 * o.total_load_kn,
        "{rz} {}",
        o.total_load_kn
    );
}

#[test]
fn inputs_that_cannot_mean_anything_are_refused() {
    let data = noisy_quad_dome(3, 10.0, 1);
    let (m, p) = (&data.mesh, &data.positions[..]);
    let fixed = Supports::boundary(&data.mesh, Support::Fixed);
    let ok = realistic();
    assert_eq!(
        check_inputs(m, p, None, Some(&ok)),
        Err(EquilibriumError::NoSupports)
    );
    let free = Supports::free(16);
    assert_eq!(
        check_inputs(m, p, Some(&free), Some(&ok)),
        Err(EquilibriumError::NoSupports)
    );
    let all = Supports(vec![Support::Fixed; 16]);
    assert_eq!(
        check_inputs(m, p, Some(&all), Some(&ok)),
        Err(EquilibriumError::AllSupported)
    );
    assert_eq!(
        check_inputs(m, p, Some(&fixed), None),
        Err(EquilibriumError::NoLoad)
    );
    let bad = Loads {
        point_kn: vec![(16, 1.0)],
        ..ok.clone()
    };
    assert_eq!(
        check_inputs(m, p, Some(&fixed), Some(&bad)),
        Err(EquilibriumError::PointLoadVertex {
            vertex: 16,
            vertices: 16
        })
    );
    let negative = Loads {
        area_kn_per_m2: -1.0,
        ..ok.clone()
    };
    assert!(matches!(
        check_inputs(m, p, Some(&fixed), Some(&negative)),
        Err(EquilibriumError::BadLoad {
            what: "area_kn_per_m2",
            ..
        })
    ));
    assert_eq!(check_inputs(m, p, Some(&fixed), Some(&ok)), Ok(()));
    let msg = EquilibriumError::NoSupports.to_string();
    assert!(msg.contains("supports") && !msg.contains('\n'), "{msg}");
}

/// Maxwell's lemma (thesis §5.4): in equilibrium Σₑ fₑlₑ = −Σᵢ Fᵢ·xᵢ (virtual work, Fᵢ the loads
/// and reactions), so a compression-only gridshell's fully stressed volume is |Σ F·x|/σ
/// whatever its layout; with both signs, the minority sign's members add twice their volume;
/// and a volume below the bound means broken equilibrium.
#[test]
fn maxwell_lemma_holds_on_compression_gridshells_and_mixed_signs_add_twice_the_minority() {
    let triangulated = nervi_core::mesh::primitives::triangulate_quads(&perturbed_dome());
    for (name, data) in [
        ("perturbed dome", perturbed_dome()),
        ("dimpled dome", dimpled_dome()),
        ("triangulated dome", triangulated),
    ] {
        let (mut app, e) = post_optimization_of(data, EquilibriumMode::Compression, 0.01);
        run(&mut app, e, 20);
        let o = crate::outputs(app.world(), e).unwrap();
        assert!(
            o.equilibrium_max_pct < 0.1,
            "{name}: {} %",
            o.equilibrium_max_pct
        );
        assert!(o.axial_forces.iter().all(|&f| f >= 0.0));
        let gap = (o.volume_m3 - o.maxwell_bound_m3) / o.volume_m3;
        eprintln!(
            "{name}: volume {:.6} m³, Maxwell bound {:.6} m³ (gap {gap:.2e})",
            o.volume_m3, o.maxwell_bound_m3
        );
        assert!(gap.abs() < 1e-4, "{name}: {gap}");
        assert_eq!(metric(&app, e, "maxwell_bound_m3"), o.maxwell_bound_m3);

        // Half the force densities: no longer in equilibrium, and the volume falls below
        // the bound (the loads still do their work, the members only half of it).
        let half: Vec<f64> = o.force_densities.iter().map(|w| 0.5 * w).collect();
        let world = app.world();
        let (mesh, p) = (
            world.get::<PolyMesh>(e).unwrap(),
            &world.get::<Positions>(e).unwrap().0,
        );
        let broken = crate::outputs::analyse(
            mesh,
            p,
            world.get(e),
            world.get(e),
            &half,
            Default::default(),
        );
        assert!(broken.equilibrium_mean_pct > 10.0);
        assert!(
            broken.volume_m3 < broken.maxwell_bound_m3,
            "{name}: {} vs {}",
            broken.volume_m3,
            broken.maxwell_bound_m3
        );
    }
    // Either sign on a saddle (20 m square, 5 m up and 2.5 m down at the edges' middles): it hangs
    // in tension one way, arches in compression the other. Σ fℓ = C − T (the compression and
    // tension volumes times σ) = −Σ F·x, so the volume C + T exceeds the bound |C − T| by
    // exactly twice the smaller share.
    let mut saddle = quad_grid(12, 12, 20.0, 20.0);
    lift(&mut saddle, |x, y| 0.05 * x * x - 0.025 * y * y);
    let (mut app, e) = post_optimization_of(saddle, EquilibriumMode::Any, 0.01);
    run(&mut app, e, 20);
    let o = crate::outputs(app.world(), e).unwrap();
    assert!(o.equilibrium_max_pct < 0.1, "{} %", o.equilibrium_max_pct);
    let sigma = crate::AllowableStress::default().kn_per_m2();
    let tension: f64 = o
        .axial_forces
        .iter()
        .zip(&o.lengths)
        .filter(|(f, _)| **f < 0.0)
        .map(|(f, l)| -f * l)
        .sum::<f64>()
        / sigma;
    eprintln!(
        "saddle: volume {:.6} m³, bound {:.6} m³, tension {tension:.6} m³",
        o.volume_m3, o.maxwell_bound_m3
    );
    assert!(tension > 0.1 * o.volume_m3, "tension {tension}");
    assert!(
        o.maxwell_bound_m3 > 0.1 * o.volume_m3,
        "{}",
        o.maxwell_bound_m3
    );
    let compression = o.volume_m3 - tension;
    let excess = o.volume_m3 - o.maxwell_bound_m3;
    assert!(
        (excess - 2.0 * tension.min(compression)).abs() < 1e-4 * o.volume_m3,
        "{excess} vs 2 × min({tension}, {compression})"
    );
}
