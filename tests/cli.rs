//! End-to-end tests of the `nervi` command on the bundled examples and on bad input.

mod common;
use common::*;

#[test]
fn dome_scene_is_planarized_and_reported() {
    let (obj, js) = (tmp("dome.obj"), tmp("dome.json"));
    let out = nervi(&[
        "solve",
        "assets/scenes/dome.toml",
        "--out",
        obj.to_str().unwrap(),
        "--json",
        js.to_str().unwrap(),
    ]);
    assert_success(&out);
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(table.contains("max planarity error"), "{table}");
    let v = json(&js);
    for key in ["iterations", "converged", "seconds", "variables", "rows"] {
        assert!(v.get(key).is_some(), "missing {key} in {v}");
    }
    let max = v["planarity_max_pct"].as_f64().unwrap();
    assert!(max < 0.1, "planarity {max}%");
    assert!(v["planarity_mean_pct"].as_f64().unwrap() <= max);
    // 361 interior vertices × 3 + 400 face normals × 3: the 80 fixed boundary vertices are
    // held, not unknowns.
    assert_eq!(v["variables"].as_u64(), Some(361 * 3 + 400 * 3));
    // The reference is the noisy input itself (noise up to 0.1 m per coordinate): the planar
    // result stays within about the noise, far inside 2 % of the 20 m span.
    assert!(v["closeness_max_mm"].as_f64().unwrap() < 200.0, "{v}");
    // The written mesh is the solved one: re-solving it from scratch starts planar.
    let again = nervi(&[
        "solve",
        obj.to_str().unwrap(),
        "--constraints",
        "planarity",
        "--iterations",
        "1",
        "--json",
        js.to_str().unwrap(),
    ]);
    assert_success(&again);
    assert!(json(&js)["planarity_max_pct"].as_f64().unwrap() < 0.1);
}

#[test]
fn hypar_scene_glides_and_keeps_corners() {
    let js = tmp("hypar.json");
    let out = nervi(&[
        "solve",
        "assets/scenes/hypar.toml",
        "--json",
        js.to_str().unwrap(),
    ]);
    assert_success(&out);
    let v = json(&js);
    assert!(v["planarity_max_pct"].as_f64().unwrap() < 0.5, "{v}");
    assert!(v["fixed_max_mm"].as_f64().unwrap() < 1.0, "{v}");
    assert!(v["gliding_max_mm"].as_f64().unwrap() < 1.0, "{v}");
}

#[test]
fn obj_input_with_constraint_list_and_weights() {
    let js = tmp("obj.json");
    let out = nervi(&[
        "solve",
        "assets/meshes/dome_20x20.obj",
        "--constraints",
        "planarity,fairness,closeness",
        "--weights",
        "fairness=0.01,closeness=0.01",
        "--iterations",
        "15",
        "--json",
        js.to_str().unwrap(),
    ]);
    assert_success(&out);
    let v = json(&js);
    assert!(v["planarity_max_pct"].as_f64().unwrap() < 0.1, "{v}");
    assert!(v["iterations"].as_u64().unwrap() <= 15);
}

#[test]
fn bad_input_gives_one_line_errors() {
    assert_one_line_error(&nervi(&["solve", "no/such/scene.toml"]), "cannot read");
    let bad_key = tmp("bad_key.toml");
    std::fs::write(&bad_key, "[mesh]\nprimitive = \"quad_grid\"\ncolour = 3\n").unwrap();
    assert_one_line_error(&nervi(&["solve", bad_key.to_str().unwrap()]), "colour");
    let bad_radius = tmp("bad_radius.toml");
    std::fs::write(
        &bad_radius,
        "[mesh]\nprimitive = \"quad_grid\"\n[analysis]\ncurvature_radius = -1.0\n",
    )
    .unwrap();
    assert_one_line_error(
        &nervi(&["solve", bad_radius.to_str().unwrap()]),
        "curvature_radius",
    );
    let bad_constraint = tmp("bad_constraint.toml");
    std::fs::write(
        &bad_constraint,
        "[mesh]\nprimitive = \"quad_grid\"\n[constraints]\nplanarty = 1.0\n",
    )
    .unwrap();
    assert_one_line_error(
        &nervi(&["solve", bad_constraint.to_str().unwrap()]),
        "unknown constraint `planarty`",
    );
    let broken = tmp("broken.obj");
    std::fs::write(&broken, "v 0 0 0\nv 1 0 0\nv 0 1 nan\nf 1 2 3\n").unwrap();
    assert_one_line_error(
        &nervi(&[
            "solve",
            broken.to_str().unwrap(),
            "--constraints",
            "planarity",
        ]),
        ":3:",
    );
    let nonmanifold = tmp("nonmanifold.obj");
    std::fs::write(
        &nonmanifold,
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 -1 0\nv 1 1 1\nf 1 2 3\nf 2 1 4\nf 1 2 5\n",
    )
    .unwrap();
    assert_one_line_error(
        &nervi(&[
            "solve",
            nonmanifold.to_str().unwrap(),
            "--constraints",
            "planarity",
        ]),
        "non-manifold",
    );
    assert_one_line_error(
        &nervi(&["solve", "assets/meshes/dome_20x20.obj"]),
        "needs --constraints",
    );
    // Alignment is the membrane model of a triangle mesh, and needs the force densities.
    assert_one_line_error(
        &nervi(&[
            "solve",
            "assets/meshes/dome_20x20.obj",
            "--constraints",
            "equilibrium,alignment",
        ]),
        "works on triangle meshes",
    );
    assert_one_line_error(
        &nervi(&[
            "solve",
            "assets/meshes/align_elliptic_dome.obj",
            "--constraints",
            "alignment",
        ]),
        "needs `equilibrium`",
    );
    // Weights so large that the normal matrix overflows: a solver failure, reported.
    assert_one_line_error(
        &nervi(&[
            "solve",
            "assets/meshes/dome_20x20.obj",
            "--constraints",
            "planarity",
            "--weights",
            "planarity=1e300",
        ]),
        "solver failed",
    );
}

#[test]
fn bench_prints_json_lines_with_timings() {
    let out = nervi(&["bench", "gp", "--grid", "10", "--iterations", "3"]);
    let lines = json_lines(&out);
    assert_eq!(lines.len(), 4);
    for l in &lines[..3] {
        for key in [
            "rows_ms",
            "assembly_ms",
            "factor_ms",
            "solve_ms",
            "step_ms",
            "factor_nnz",
        ] {
            assert!(l[key].is_number(), "{key} in {l}");
        }
        // 9×9 interior vertices (the fixed boundary is held) and 10×10 face normals.
        assert_eq!(l["variables"].as_u64(), Some(3 * (81 + 100)));
    }
    assert_eq!(lines[3]["summary"], true);
    assert!(lines[3]["numeric_factor_ms"].as_f64().unwrap() > 0.0);
}

/// Two alignment steps on a 4 × 4-cell square plan.
const SMALL_ALIGN_BENCH: [&str; 8] = [
    "bench",
    "align",
    "--plan",
    "square",
    "--cells",
    "4",
    "--iterations",
    "2",
];

#[test]
fn bench_align_on_a_square_plan() {
    let out = nervi(&SMALL_ALIGN_BENCH);
    let lines = json_lines(&out);
    assert_eq!(lines.len(), 3);
    for l in &lines[..2] {
        assert!(l["trials"].as_u64().unwrap() >= 1, "{l}");
    }
    let s = &lines[2];
    assert_eq!(s["vertices"].as_u64(), Some(25), "{s}");
    assert_eq!(s["plan"], "Square { cells: 4 }");
    // Σ cⱼ² over the columns of L: at least one per non-zero, at most n per non-zero.
    let (flops, nnz, n) = (
        s["factor_flops"].as_f64().unwrap(),
        s["factor_nnz"].as_f64().unwrap(),
        s["variables"].as_f64().unwrap(),
    );
    assert!(flops >= nnz && flops <= n * nnz, "{flops} {nnz} {n}");
    assert_one_line_error(
        &nervi(&["bench", "align", "--plan", "hexagon"]),
        "--plan hexagon",
    );
    let small = nervi(&["bench", "align", "--plan", "square", "--cells", "1"]);
    assert_one_line_error(&small, "error: --cells must be at least 2");
}

/// `--repeat N` runs the whole bench N times and ends with the spread of the runs' means.
#[test]
fn bench_align_repeats_and_summarizes_the_runs() {
    let args = SMALL_ALIGN_BENCH;
    let out = nervi(&[&args[..], &["--repeat", "3"]].concat());
    let lines = json_lines(&out);
    assert_eq!(
        lines.len(),
        3 * 3 + 1,
        "three runs of two steps and a summary, then the spread"
    );
    let means: Vec<f64> = lines
        .iter()
        .filter(|l| l["summary"] == true)
        .map(|l| l["mean_step_ms"].as_f64().unwrap())
        .collect();
    assert_eq!(means.len(), 3);
    let mut sorted = means.clone();
    sorted.sort_by(f64::total_cmp);
    let spread = &lines[9]["mean_step_ms"];
    assert_eq!(lines[9]["repeats"].as_u64(), Some(3));
    assert_eq!(spread["min"].as_f64(), Some(sorted[0]), "{spread}");
    assert_eq!(spread["median"].as_f64(), Some(sorted[1]), "{spread}");
    assert_eq!(spread["max"].as_f64(), Some(sorted[2]), "{spread}");
    assert!(lines[9]["factorization_ms"]["median"].as_f64().unwrap() > 0.0);
    assert_one_line_error(
        &nervi(&[&args[..], &["--repeat", "0"]].concat()),
        "--repeat must be at least 1",
    );
}

/// `[analysis] curvature_radius` keeps the design's shape operators (eq. 4.3) current: after a
/// solve they are those of the final positions, not of the input.
#[test]
fn scene_curvature_analysis_follows_the_solve() {
    use nervi_core::curvature::vertex_curvatures;
    use nervi_core::prelude::*;
    let dome = root().join("assets/meshes/dome_20x20.obj");
    let scene = tmp("dome_curvature.toml");
    std::fs::write(
        &scene,
        format!(
            "[mesh]\nfile = {:?}\n[supports]\nboundary = \"fixed\"\n\
             [constraints]\nplanarity = 1.0\nfairness = 0.01\n[analysis]\ncurvature_radius = 3.0\n",
            dome.display().to_string()
        ),
    )
    .unwrap();
    let scene = nervi::scene::Scene::load(&scene).unwrap();
    let mut app = nervi::headless_app();
    let e = scene.spawn(app.world_mut());
    nervi_core::solver::solve(app.world_mut(), e, 5, |_, _| {}).unwrap();
    let world = app.world();
    let p = &world.get::<Positions>(e).unwrap().0;
    let moved = p
        .iter()
        .zip(&scene.data.positions)
        .map(|(a, b)| a.distance(*b))
        .fold(0.0, f64::max);
    assert!(moved > 1e-3, "the solve moved the dome by {moved} m only");
    let ops = world.get::<ShapeOperators>(e).expect("shape operators");
    let fresh = vertex_curvatures(&scene.data.mesh, p, 3.0).unwrap();
    assert_eq!(ops.radius, 3.0);
    for (a, b) in ops.principal.iter().zip(&fresh) {
        assert!((a.k1 - b.k1).abs() < 1e-12 && (a.k2 - b.k2).abs() < 1e-12);
    }
    // A dome: positive Gaussian curvature inside (both κ of one sign, well above the noise).
    let mesh = &scene.data.mesh;
    let interior: Vec<usize> = (0..mesh.n_vertices())
        .filter(|&v| !mesh.is_boundary_vertex(v))
        .collect();
    let synclastic = interior
        .iter()
        .filter(|&&v| ops.principal[v].k1 * ops.principal[v].k2 > 0.0)
        .count();
    assert!(
        synclastic * 10 > interior.len() * 9,
        "{synclastic} of {} synclastic",
        interior.len()
    );
}
