use super::*;
use nervi_core::solver::fd::{FdOptions, check_constraint};
use nervi_core::solver::{DesignRef, Vars};

pub(crate) fn square_case(edge: f64) -> GridshellCase {
    GridshellCase::from_toml(&format!(
        r#"
        polygon = [[0, 0, 0], [10, 0, 0], [10, 10, 0], [0, 10, 0]]
        support = ["fixed", "fixed", "free", "supported"]
        rise = [1.5, 1.5, 0, 1.5]
        edge = {edge}
        quad_edge = 1.0
        panel_kn_per_m2 = 1.0
        [[handle]]
        point = [5, 5]
        z = 3.0
        "#
    ))
    .unwrap()
}

fn design(case: &GridshellCase) -> (bevy_app::App, Entity) {
    let (plan, field, start) = prepare(case).unwrap();
    let mut app = crate::solver_app();
    let e = spawn_design(app.world_mut(), "gridshell", start);
    app.world_mut()
        .entity_mut(e)
        .insert((Supports(plan.supports.clone()), field));
    (app, e)
}

#[test]
fn every_set_matches_finite_differences() {
    let case = square_case(2.0);
    let (mut app, e) = design(&case);
    app.world_mut()
        .entity_mut(e)
        .insert(FieldEquilibrium::new(1.0));
    let opts = FdOptions {
        perturbation: 0.3,
        ..FdOptions::default()
    };
    macro_rules! check {
        ($($t:ty),*) => {$(
            app.world_mut().entity_mut(e).insert(<$t>::default());
            let r = check_constraint::<$t>(app.world(), e, opts);
            r.assert_ok(1e-6);
            assert!(r.max_residual > 1e-3, "{}: {r:?}", <$t>::NAME);
        )*};
    }
    with_every_term!(check);
}

/// The layout of every height-field set and the unknowns as the solver starts them.
fn start_of(world: &World, e: Entity) -> (nervi_core::solver::Layout, Vec<f64>) {
    let ent = world.entity(e);
    let mesh = ent.get::<PolyMesh>().unwrap();
    let pos = &ent.get::<Positions>().unwrap().0;
    let field = ent.get::<HeightField>().unwrap();
    let mut b =
        nervi_core::solver::LayoutBuilder::new(mesh.n_vertices(), mesh.mean_edge_length(pos));
    field::declare(field, mesh.n_vertices(), &mut b);
    let layout = b.finish();
    let mut x = vec![0.0; layout.len()];
    for (v, p) in pos.iter().enumerate() {
        x[3 * v..3 * v + 3].copy_from_slice(&p.to_array());
    }
    field::initialize(field, &layout, &mut x);
    (layout, x)
}

/// φ of every row of `T` at `x` (the start's layout).
fn rows_of<T: Constraint>(world: &World, e: Entity, x: &[f64]) -> Vec<f64> {
    let ent = world.entity(e);
    let mesh = ent.get::<PolyMesh>().unwrap();
    let pos = &ent.get::<Positions>().unwrap().0;
    let design = DesignRef {
        entity: ent,
        mesh,
        initial: pos,
        length_scale: mesh.mean_edge_length(pos),
    };
    let (layout, _) = start_of(world, e);
    let mut rows = Rows::new();
    ent.get::<T>()
        .unwrap()
        .rows(&design, &Vars { x, layout: &layout }, &mut rows);
    rows.values().collect()
}

pub(crate) fn run(case: &GridshellCase) -> (MeshData, OptimalSurface) {
    let (plan, _, start) = prepare(case).unwrap();
    let opt = optimize(case, &plan, &start, |k, m| {
        if std::env::var("HF_TRACE").is_ok() {
            let mut s = format!("{k:3}");
            for key in SET_NAMES
                .iter()
                .map(|n| format!("{n}_rms"))
                .chain(["hf_stress_integral_knm".into(), "handles_max_mm".into()])
            {
                if let Some(v) = m.get(&key) {
                    s += &format!(
                        " {}={v:.2e}",
                        key.trim_start_matches("hf_").trim_end_matches("_rms")
                    );
                }
            }
            eprintln!("{s}");
        }
    })
    .unwrap();
    (start, opt)
}

/// On z = 0.5 − 0.02(x − 5)² − 0.01(y − 5)² with ∇²φ = −p₀·Id (the start), every set of
/// C1–C6 holds exactly (the 2-ring fit is exact on a quadratic), and C8's residual at each
/// vertex is the hand-computed p₀(0.04 + 0.02) − δ(ρh + μδp₀(1 + 1/Δ)): λ = −p₀, −p₀/Δ
/// (𝕀 has eigenvalues 1 and Δ), σ = δλ.
#[test]
fn the_sets_hold_on_a_quadratic_surface_and_equilibrium_matches_the_hand_value() {
    let mut case = square_case(1.0);
    case.support = vec![SideSupport::Fixed; 4];
    case.handle.clear();
    case.mu_per_m = 0.01;
    let plan = case.plan().unwrap();
    let mut data = plan.data.clone();
    let z = |x: f64, y: f64| 0.5 - 0.02 * (x - 5.0).powi(2) - 0.01 * (y - 5.0).powi(2);
    for p in &mut data.positions {
        p.z = z(p.x, p.y);
    }
    let field =
        HeightField::new(&data.mesh, &data.positions, &plan.supports, case.loads()).unwrap();
    let mut app = crate::solver_app();
    let e = spawn_design(app.world_mut(), "gridshell", data.clone());
    app.world_mut()
        .entity_mut(e)
        .insert((Supports(plan.supports.clone()), field.clone()));
    insert_terms(app.world_mut(), e, &case);
    let (start, x) = start_of(app.world(), e);
    let max_row = |rows: Vec<f64>| rows.iter().map(|r| r.abs()).fold(0.0, f64::max);
    macro_rules! holds {
        ($($t:ty),*) => {$(
            let r = max_row(rows_of::<$t>(app.world(), e, &x));
            assert!(r < 1e-9, "{}: {r}", <$t>::NAME);
        )*};
    }
    holds!(
        FitHeight,
        FitStress,
        StressSymmetry,
        MetricSet,
        EigenvalueSet,
        EigenvectorSet
    );
    let p0 = -x[field::FieldBlocks::new(&start).unwrap().at(0).p];
    assert!(p0 > 0.0);
    let rows: Vec<f64> = (0..data.positions.len())
        .filter(|&v| !field.kind[v].supported())
        .map(|v| {
            let p = data.positions[v];
            let delta = 1.0 + (0.04 * (p.x - 5.0)).powi(2) + (0.02 * (p.y - 5.0)).powi(2);
            let d = delta.sqrt();
            let lhs = p0 * 0.06;
            let rhs = d * (1.0 + 0.01 * d * p0 * (1.0 + 1.0 / delta));
            (lhs - rhs) / field.load_scale()
        })
        .collect();
    let got = rows_of::<FieldEquilibrium>(app.world(), e, &x);
    assert_eq!(got.len(), rows.len());
    assert!(
        rows.iter().any(|r| r.abs() > 1e-3),
        "the start is in equilibrium: {rows:?}"
    );
    for (g, h) in got.iter().zip(&rows) {
        assert!((g - h).abs() < 1e-9, "{g} vs {h}");
    }
}

#[test]
fn a_handle_lifts_the_surface() {
    let mut case = square_case(1.0);
    let (_, free) = run(&case);
    case.handle[0].z = 5.0;
    let (_, lifted) = run(&case);
    let crown = |o: &OptimalSurface| {
        o.data
            .positions
            .iter()
            .map(|p| p.z)
            .fold(f64::MIN, f64::max)
    };
    assert!(
        crown(&lifted) > crown(&free) + 0.5,
        "{} vs {}",
        crown(&lifted),
        crown(&free)
    );
    assert!((crown(&lifted) - 5.0).abs() < 0.3, "{}", crown(&lifted));
}

#[test]
fn bad_cases_are_named() {
    let bad = |text: &str, want: &str| {
        let err = GridshellCase::from_toml(text).unwrap_err();
        assert!(err.contains(want), "{err}");
    };
    let base = "polygon = [[0,0,0],[4,0,0],[4,4,0],[0,4,0]]\nedge = 1\nquad_edge = 1\npanel_kn_per_m2 = 1\n";
    bad(
        &format!("{base}support = [\"free\",\"free\",\"free\",\"free\"]"),
        "no side is supported",
    );
    bad(
        &format!("{base}support = [\"fixed\"]"),
        "one entry per side",
    );
    bad(
        &format!("{base}support = [\"fixed\",\"fixed\",\"fixed\",\"glued\"]"),
        "unknown variant",
    );
    bad(
        "polygon = [[0,0,0],[4,4,0],[4,0,0],[0,4,0]]\nedge = 1\nquad_edge = 1\npanel_kn_per_m2 = 1\nsupport = [\"fixed\",\"fixed\",\"fixed\",\"fixed\"]",
        "not simple",
    );
    bad(
        &format!(
            "{base}support = [\"fixed\",\"fixed\",\"fixed\",\"fixed\"]\n[[handle]]\npoint = [9, 9]\nz = 1"
        ),
        "not inside",
    );
    let mut app = crate::solver_app();
    let e = spawn_design(
        app.world_mut(),
        "x",
        nervi_core::mesh::primitives::quad_grid(2, 2, 1.0, 1.0),
    );
    app.world_mut().entity_mut(e).insert(FitHeight::default());
    let err = nervi_core::solver::solve(app.world_mut(), e, 1, |_, _| {}).unwrap_err();
    assert!(err.to_string().contains("height-field design"), "{err}");
}

#[test]
fn optimization_lowers_the_stress_integral() {
    let case = square_case(0.7);
    let (start, opt) = run(&case);
    let integral = |m: &Metrics| m.get("hf_stress_integral_knm").unwrap();
    let first = integral(&opt.per_step[0]);
    eprintln!(
        "{} vertices: ∫|σ| {:.2} → {:.2} kN·m in {} steps, {:.1} s",
        start.positions.len(),
        first,
        opt.stress_integral,
        opt.iterations,
        opt.seconds
    );
    for s in &opt.sets {
        eprintln!("{:24} {:8.2e} {:8.2e}", s.name, s.weight, s.rms);
    }
    // Against the first step (the hydrostatic start is not in equilibrium, so its integral
    // means nothing).
    assert!(
        opt.stress_integral < 0.8 * first,
        "{first} → {}",
        opt.stress_integral
    );
}

/// Mean angle (°) between ā₁ and the principal curvature directions of z (eigenvectors of
/// the pencil (∇²z, 𝕀) from the fitted Hessian), over vertices where both fields are
/// anisotropic: C7 makes the stress directions principal curvature directions.
fn stress_curvature_misalignment(case: &GridshellCase) -> f64 {
    let (_, opt) = run(case);
    let plan = case.plan().unwrap();
    let field = HeightField::new(
        &opt.data.mesh,
        &opt.data.positions,
        &plan.supports,
        case.loads(),
    )
    .unwrap();
    let mut sum = (0.0, 0.0);
    for v in 0..opt.data.positions.len() {
        let s = &field.ring2[v];
        let d = |k: usize| -> f64 {
            s.neighbours
                .iter()
                .zip(&s.pinv[k])
                .map(|(&w, &a)| a * (opt.data.positions[w].z - opt.data.positions[v].z))
                .sum()
        };
        let (zx, zy) = (d(0), d(1));
        let hz = nalgebra::Matrix2::new(d(2), d(3), d(3), d(4));
        let metric = nalgebra::Matrix2::new(1.0 + zx * zx, zx * zy, zx * zy, 1.0 + zy * zy);
        let (k, dirs) = field::pencil_eigen(hz, metric);
        let [s1, s2] = opt.stresses[v];
        let ak = (k[0] - k[1]).abs() / (k[0].abs() + k[1].abs()).max(1e-12);
        let asg = (s1 - s2).abs() / (s1.abs() + s2.abs()).max(1e-12);
        if ak < 0.2 || asg < 0.2 || field.kind[v] != VertexKind::Interior {
            continue;
        }
        let a = opt.directions[v][0].truncate().normalize();
        let c = dirs[0].normalize();
        // A cross: the angle to the nearer of the two directions.
        let ang = a.dot(c).abs().clamp(0.0, 1.0).acos().to_degrees();
        let ang = ang.min(90.0 - ang);
        sum.0 += ang;
        sum.1 += 1.0;
    }
    assert!(sum.1 > 50.0, "only {} anisotropic vertices", sum.1);
    sum.0 / sum.1
}

#[test]
fn c7_aligns_stress_with_curvature_directions() {
    let mut case = square_case(0.7);
    case.handle.clear();
    let with = stress_curvature_misalignment(&case);
    case.alignment = false;
    let without = stress_curvature_misalignment(&case);
    eprintln!("misalignment with C7 {with:.2}°, without {without:.2}°");
    // Measured 3.4° with C7 and 12.8° without (square, edge 0.7, 40 steps): C7 holds to
    // 10⁻³ RMS, the rest is the 2-ring estimate of the curvature directions.
    assert!(with < 4.0, "{with}");
    assert!(without > 3.0 * with, "{without} vs {with}");
}

/// Mean angle (°) between the boundary tangent and the nearer principal stress direction at
/// the boundary vertices that are not corners.
fn boundary_misalignment(opt: &OptimalSurface, field: &HeightField) -> f64 {
    let angles: Vec<f64> = (0..opt.data.positions.len())
        .filter_map(|v| {
            let t = field.tangent[v]?;
            let a = opt.directions[v][0].truncate().normalize();
            let ang = a.dot(t).abs().clamp(0.0, 1.0).acos().to_degrees();
            Some(ang.min(90.0 - ang))
        })
        .collect();
    angles.iter().sum::<f64>() / angles.len() as f64
}

#[test]
fn boundary_alignment_turns_the_stress_lines_to_the_boundary() {
    let mut case = square_case(0.7);
    case.handle.clear();
    let plan = case.plan().unwrap();
    let field = HeightField::new(
        &plan.data.mesh,
        &plan.data.positions,
        &plan.supports,
        case.loads(),
    )
    .unwrap();
    let (_, off) = run(&case);
    case.boundary_alignment = true;
    let (_, on) = run(&case);
    let (off, on) = (
        boundary_misalignment(&off, &field),
        boundary_misalignment(&on, &field),
    );
    eprintln!("boundary misalignment off {off:.2}°, on {on:.2}°");
    assert!(on < 5.0 && on < 0.5 * off, "on {on}, off {off}");
}
