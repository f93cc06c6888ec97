use super::*;
use nervi_core::mesh::primitives;
use nervi_core::solver::fd::{FdOptions, check_constraint};

fn noisy_paraboloid(n: usize, noise: f64) -> MeshData {
    let mut d = primitives::quad_grid(n, n, 12.0, 12.0);
    primitives::lift(&mut d, primitives::paraboloid_height(0.05, 0.08));
    primitives::add_noise(&mut d.positions, noise, 3, |_| false);
    d
}

#[test]
fn node_axis_jacobian_matches_finite_differences() {
    let mut app = App::new();
    app.add_plugins((NerviCorePlugin, NerviBuildPlugin));
    let e = spawn_design(app.world_mut(), "fd", noisy_paraboloid(4, 0.1));
    app.world_mut()
        .entity_mut(e)
        .insert(TorsionFreeAxes::default());
    let r = check_constraint::<TorsionFreeAxes>(app.world(), e, FdOptions::default());
    assert!(r.max_residual > 1e-3, "the check is not trivial: {r:?}");
    r.assert_ok(1e-6);
}

/// On a principal grid of a surface of revolution (meridians × parallels) the vertex normals
/// lie in meridian planes and the two normals of a parallel edge meet on the axis: torsion
/// free already, so the optimization has nothing to change.
#[test]
fn rotational_principal_grid_is_torsion_free_and_stays_put() {
    let d = primitives::cone_frustum_patch(6.0, 2.0, 3.0, std::f64::consts::TAU, 24, 6);
    let before = d.mesh.vertex_normals(&d.positions);
    let (max0, _) = torsion_stats(&d.mesh, &d.positions, &before);
    assert!(max0 < 1e-9, "{max0}");
    let r = optimize_node_axes(&d, NodeAxisSettings::default(), 10).unwrap();
    assert!(r.torsion_max_deg < 1e-6, "{}", r.torsion_max_deg);
    assert!(r.max_tilt_deg < 1e-4, "{}", r.max_tilt_deg);
}

/// A quad mesh with badly non-planar faces (noise 0.3 m on 1 m edges): its vertex normals
/// twist the members by up to 15°; the optimized field is torsion free (max < 0.5°, the
/// issue's criterion; measured 0.0000° in 4 steps, tilted ≤ 17° from the normals). Axes
/// through one common point are always torsion free, so the constraint can always be met; a
/// normal weight trades torsion for tilt (0.05: 2.6° left, tilt 13°).
#[test]
fn noisy_quad_mesh_gets_torsion_free_axes_near_its_normals() {
    let d = noisy_paraboloid(12, 0.3);
    let r = optimize_node_axes(&d, NodeAxisSettings::default(), 30).unwrap();
    eprintln!(
        "torsion max {:.2}° mean {:.3}° → max {:.4}° mean {:.5}°; tilt ≤ {:.2}°, {} steps",
        r.torsion_before_max_deg,
        r.torsion_before_mean_deg,
        r.torsion_max_deg,
        r.torsion_mean_deg,
        r.max_tilt_deg,
        r.iterations
    );
    assert!(
        r.torsion_before_max_deg > 2.0,
        "{}",
        r.torsion_before_max_deg
    );
    assert!(r.torsion_max_deg < 0.5, "{}", r.torsion_max_deg);
    let tilted = optimize_node_axes(
        &d,
        NodeAxisSettings {
            normal_weight: 0.05,
        },
        30,
    )
    .unwrap();
    assert!(tilted.max_tilt_deg < r.max_tilt_deg && tilted.torsion_max_deg > r.torsion_max_deg);
    assert!(r.max_tilt_deg < 20.0, "{}", r.max_tilt_deg);
    for a in &r.axes {
        assert!((a.length() - 1.0).abs() < 1e-9);
    }
    // Positions are held: the mesh is the input.
    let gs = build(
        &d.mesh,
        &d.positions,
        &r.axes,
        None,
        None,
        &BuildSettings::default(),
    )
    .unwrap();
    assert_eq!(gs.members.len(), d.mesh.n_edges());
}

#[test]
fn build_settings_on_a_design_give_it_a_gridshell_and_bad_ones_an_error() {
    let mut app = App::new();
    app.add_plugins((NerviCorePlugin, NerviBuildPlugin));
    let d = noisy_paraboloid(4, 0.0);
    let n_faces = d.mesh.n_faces();
    let e = spawn_design(app.world_mut(), "build", d);
    app.world_mut()
        .entity_mut(e)
        .insert(BuildSettings::default());
    app.world_mut().run_schedule(PostUpdate);
    let g = app.world().get::<Gridshell>(e).expect("built");
    assert_eq!(g.panel_faces.len(), n_faces);
    app.world_mut().entity_mut(e).insert(BuildSettings {
        glass_thickness_m: -1.0,
        ..Default::default()
    });
    app.world_mut().run_schedule(PostUpdate);
    let f = app.world().get::<GridshellFailed>(e).expect("refused");
    assert!(f.0.contains("glass_thickness_m"), "{}", f.0);
    assert!(app.world().get::<Gridshell>(e).is_none());
}
