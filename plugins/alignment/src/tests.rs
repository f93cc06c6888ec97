use super::*;
use crate::measure::principal_stress;
use bevy_app::App;
use nervi_core::mesh::primitives::{disk, lift};
use nervi_core::mesh::{DVec3, MeshData};
use nervi_core::prelude::*;
use nervi_core::solver::fd::{FdOptions, check_constraint};
use nervi_equilibrium::Equilibrium;
use nervi_geometry::{Closeness, Fairness, FixedVertices};

fn app() -> App {
    let mut app = App::new();
    app.add_plugins((
        NerviCorePlugin,
        nervi_geometry::NerviGeometryPlugin,
        nervi_equilibrium::NerviEquilibriumPlugin,
        NerviAlignmentPlugin,
    ));
    app
}

/// A dome over a disk of radius 10 (rings × 24 segments), `height` giving z.
fn disk_dome(rings: usize, height: impl Fn(f64, f64) -> f64) -> MeshData {
    let mut d = disk(10.0, rings, 24);
    lift(&mut d, height);
    d
}

/// The design of §4.4: boundary fixed, 1 kN/m² on the panels, alignment with closeness and
/// fairness at the given weights.
fn spawn(app: &mut App, data: MeshData) -> Entity {
    let e = spawn_design(app.world_mut(), "dome", data.clone());
    app.world_mut().entity_mut(e).insert((
        Supports::boundary(&data.mesh, Support::Fixed),
        Loads {
            area_kn_per_m2: 1.0,
            ..Default::default()
        },
        FixedVertices::default(),
        Equilibrium::default(),
        Alignment::default(),
        closeness(0.01),
        Fairness::new(0.01),
    ));
    e
}

fn closeness(weight: f64) -> Closeness {
    let mut c = Closeness::default();
    c.weight = weight;
    c
}

fn metric(app: &App, e: Entity, key: &str) -> f64 {
    app.world()
        .get::<Metrics>(e)
        .and_then(|m| m.get(key))
        .unwrap_or_else(|| panic!("no metric {key}"))
}

#[test]
fn jacobian_matches_finite_differences() {
    let data = disk_dome(3, |x, y| 3.0 - 0.02 * x * x - 0.035 * y * y + 0.01 * x * y);
    let mut app = app();
    let e = spawn(&mut app, data);
    let report = check_constraint::<Alignment>(app.world(), e, FdOptions::default());
    assert!(report.rows > 500, "{report:?}");
    assert!(report.pattern_stable, "{report:?}");
    assert!(report.max_error < 1e-6, "{report:?}");
}

/// On a horizontal plane the principal stress directions are the eigenvectors of S̄ itself
/// (adj swaps the values, not the vectors); on the slope z = x/2 an isotropic S̄ still has
/// the slope and the level line as principal directions (the metric I is not isotropic).
#[test]
fn principal_stress_directions_by_hand() {
    let (d, aniso) = principal_stress([3.0, 1.0, 0.0], DVec3::Z).unwrap();
    assert!(d.cross(DVec3::Y).length() < 1e-12, "{d}"); // μ₁ = 3 from adj: along y
    assert!((aniso - 0.5).abs() < 1e-12);
    let n = DVec3::new(-0.5, 0.0, 1.0).normalize();
    let (d, aniso) = principal_stress([2.0, 2.0, 0.0], n).unwrap();
    let slope = DVec3::new(1.0, 0.0, 0.5).normalize();
    assert!(
        d.cross(DVec3::Y).length() < 1e-12 || d.cross(slope).length() < 1e-12,
        "{d}"
    );
    // G⁻¹A = diag(2/1.25, 2): anisotropy 0.4/3.6.
    assert!((aniso - 0.4 / 3.6).abs() < 1e-12, "{aniso}");
    assert!(principal_stress([1.0, 1.0, 0.0], DVec3::X).is_none());
}

/// A rotationally symmetric membrane in equilibrium is aligned already (radial and hoop
/// directions both ways). The paraboloid of revolution is first brought into equilibrium under
/// its area load (form-finding moves it by ~9 % of the span: it is not funicular for that
/// load); the alignment then ends below 2° in equilibrium, and no vertex moves by more than
/// 1 % of the span (the criterion).
///
/// On this disk mesh (every quad's diagonal turns the same way) the form-found shape measures
/// ~14° after a first step without the tangential rows: the chiral diagonals carry a rotated
/// stress tensor, and the vertices then slide along the surface by ~4 % of the span to fix it.
/// The rows that keep unsupported vertices on their normal lines (`tangential_weight`, 1 by
/// default) make the force densities and the normal offsets do the work instead.
#[test]
fn an_aligned_dome_barely_moves() {
    let form_found = || {
        let data = disk_dome(8, |x, y| 4.0 * (1.0 - (x * x + y * y) / 100.0));
        let mut app = app();
        let e = spawn(&mut app, data);
        app.world_mut().entity_mut(e).remove::<Alignment>();
        solve(app.world_mut(), e, 20, |_, _| {}).unwrap();
        assert!(metric(&app, e, "equilibrium_mean_pct") < 0.01);
        (app, e)
    };
    // Without the tangential rows the vertices slide (the gap this test used to report).
    let (mut app, e) = form_found();
    let sliding = Alignment {
        tangential_weight: 0.0,
        ..Default::default()
    };
    app.world_mut().entity_mut(e).insert(sliding);
    solve(app.world_mut(), e, 20, |_, _| {}).unwrap();
    let slid = metric(&app, e, "max_displacement_pct_of_span");
    assert!(slid > 3.0, "without tangential rows: {slid} %");

    let (mut app, e) = form_found();
    app.world_mut().entity_mut(e).insert(Alignment::default());
    let mut before = None;
    let stats = solve(app.world_mut(), e, 20, |_, m| {
        before.get_or_insert(m.get("alignment_mean_deg").unwrap());
    })
    .unwrap();
    let (moved, mean, p95) = (
        metric(&app, e, "max_displacement_pct_of_span"),
        metric(&app, e, "alignment_mean_deg"),
        metric(&app, e, "alignment_p95_deg"),
    );
    eprintln!(
        "aligned dome: after step 1 {before:?}°, after {} steps moved {moved:.3} % of the span (off the surface: {:.1} mm), misalignment mean {mean:.3}°, p95 {p95:.3}°, {} vertices, equilibrium {:.4} %",
        stats.iterations,
        metric(&app, e, "closeness_max_mm"),
        metric(&app, e, "alignment_vertices"),
        metric(&app, e, "equilibrium_mean_pct")
    );
    assert!(metric(&app, e, "alignment_vertices") >= 20.0);
    let off_surface_pct = 100.0 * metric(&app, e, "closeness_max_mm") / 1000.0 / 20.0;
    assert!(
        off_surface_pct < 1.0,
        "{off_surface_pct} % of the span off the surface"
    );
    assert!(
        moved < 1.0,
        "moved {moved} % of the span (without tangential rows {slid} %)"
    );
    assert!(mean < 2.0, "mean misalignment {mean}°");
    assert!(metric(&app, e, "equilibrium_mean_pct") < 1.0);
}

/// An elliptic paraboloid over a disk, with a twist: curvature and stress directions start
/// apart and end within 2° (mean) in 20 iterations, in equilibrium.
#[test]
fn a_misaligned_dome_ends_aligned() {
    let data = disk_dome(8, |x, y| 4.0 - 0.02 * x * x - 0.035 * y * y + 0.01 * x * y);
    let mut app = app();
    let e = spawn(&mut app, data.clone());
    let mut first = None;
    let stats = solve(app.world_mut(), e, 20, |_, m| {
        first.get_or_insert(m.get("alignment_mean_deg").unwrap());
    })
    .unwrap();
    // The input's misalignment, with the force densities of its best equilibrium.
    let mean = metric(&app, e, "alignment_mean_deg");
    eprintln!(
        "misaligned dome: after step 1 {first:?}°, after {} steps {mean:.3}° (p95 {:.3}°), moved {:.3} %, equilibrium {:.4} %",
        stats.iterations,
        metric(&app, e, "alignment_p95_deg"),
        metric(&app, e, "max_displacement_pct_of_span"),
        metric(&app, e, "equilibrium_mean_pct")
    );
    // The PostUpdate component holds the measure of the final state.
    let frames = &app.world().get::<AlignmentFrames>(e).expect("frames").0;
    assert!(
        (frames.mean_deg - mean).abs() < 1e-9,
        "{} vs {mean}",
        frames.mean_deg
    );
    assert!(
        first.unwrap() > 10.0,
        "the input was aligned already: {first:?}°"
    );
    assert!(mean < 2.0, "mean misalignment {mean}°");
    assert!(metric(&app, e, "alignment_vertices") >= 50.0);
    assert!(metric(&app, e, "equilibrium_mean_pct") < 1.0);
}

/// The default ordering keeps AMD unless nested dissection (with the per-vertex auxiliaries
/// eliminated first) needs at most `AUTO_ND_FLOPS` of its multiply-adds. On the alignment at
/// 676 vertices it needs 0.95 of AMD's, so AMD is kept (at 2,029 vertices 0.69: nested
/// dissection).
#[test]
fn auto_ordering_follows_the_flops_rule() {
    use nervi_core::solver::{DesignSettings, Ordering};
    let flops = |ordering| {
        let mut data = disk(10.0, 15, 45);
        lift(&mut data, |x, y| {
            4.0 - 0.02 * x * x - 0.035 * y * y + 0.01 * x * y
        });
        let mut app = app();
        let e = spawn(&mut app, data);
        let settings = SolverSettings {
            ordering,
            ..Default::default()
        };
        app.world_mut()
            .entity_mut(e)
            .insert(DesignSettings(settings));
        solve(app.world_mut(), e, 1, |_, _| {})
            .unwrap()
            .factor_flops
    };
    let (auto, amd, nd) = (
        flops(Ordering::Auto),
        flops(Ordering::Amd),
        flops(Ordering::NestedDissection),
    );
    assert!(nd < amd, "nd {nd}, amd {amd}");
    let expected = if nd <= nervi_core::solver::AUTO_ND_FLOPS * amd {
        nd
    } else {
        amd
    };
    assert_eq!(auto, expected, "auto {auto}, amd {amd}, nd {nd}");
}

#[test]
fn alignment_without_equilibrium_is_refused() {
    let data = disk_dome(3, |x, y| 3.0 - 0.02 * (x * x + y * y));
    let mut app = app();
    let e = spawn(&mut app, data);
    app.world_mut().entity_mut(e).remove::<Equilibrium>();
    match solve(app.world_mut(), e, 1, |_, _| {}) {
        Err(SolveError::BadInput(m)) => assert!(m.contains("needs `equilibrium`"), "{m}"),
        other => panic!("{other:?}"),
    }
}

#[test]
fn the_scene_table_sets_the_tangential_weight_and_refuses_bad_values() {
    let t = serde_json::json!({ "tangential_weight": 4.0 });
    let a = Alignment::from_scene(2.0, Some(&t)).unwrap();
    assert_eq!((a.weight, a.tangential_weight), (2.0, 4.0));
    assert_eq!(a.scene_table(), Some(t));
    assert_eq!(
        Alignment::from_scene(1.0, None).unwrap(),
        Alignment::default()
    );
    let bad = serde_json::json!({ "tangential_weight": -1.0 });
    let err = Alignment::from_scene(1.0, Some(&bad)).unwrap_err();
    assert!(err.contains("[alignment] tangential_weight = -1"), "{err}");
    let unknown = serde_json::json!({ "tangent": 1.0 });
    assert!(Alignment::from_scene(1.0, Some(&unknown)).is_err());
}
