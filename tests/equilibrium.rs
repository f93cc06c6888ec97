//! End-to-end tests of the equilibrium post-optimization through the `nervi` command: the
//! bundled examples reach the thesis criteria (DESIGN §5), the force and reaction files, the
//! JSON keys, one-line errors, and the benchmark with equilibrium.
//!
//! The bundled meshes are generated here (deterministic noise); `NERVI_WRITE_MESHES=1 cargo
//! test --release --test equilibrium` rewrites them after a change of the generators.

use nervi_core::mesh::primitives::{add_noise, lift, quad_grid, translational_dome_height};
use nervi_core::mesh::{MeshData, format_obj};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn nervi(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_nervi"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run nervi")
}

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("nervi-eq-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn assert_success(out: &Output) {
    assert!(
        out.status.success(),
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// The failure is one line on stderr, no panic, exit status 1.
fn assert_one_line_error(out: &Output, needle: &str) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "stderr: {err}");
    assert!(err.starts_with("nervi: error: "), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(err.contains(needle), "expected `{needle}` in: {err}");
    assert!(!err.contains("panicked"), "{err}");
}

// ---------------------------------------------------------------------------------------------
// Bundled meshes

/// Moves every vertex for which `perturb` holds by up to `amplitude` per coordinate.
fn perturbed(
    mut data: MeshData,
    amplitude: f64,
    seed: u64,
    perturb: impl Fn(usize) -> bool,
) -> MeshData {
    add_noise(&mut data.positions, amplitude, seed, |v| !perturb(v));
    data
}

/// Translational dome over a 24 m square, rise 4.8 m (2.4 m at mid-edges, 0 at the corners),
/// 16×16 cells of 1.5 m; interior vertices moved by up to 5 cm.
fn dome_mesh() -> MeshData {
    let mut d = quad_grid(16, 16, 24.0, 24.0);
    lift(&mut d, translational_dome_height(24.0, 24.0, 4.8));
    let m = d.mesh.clone();
    perturbed(d, 0.05, 21, |v| !m.is_boundary_vertex(v))
}

/// The 30 m square [-15, 15]² without its quadrant x, y > 0, 20×20 cells of 1.5 m (300 kept),
/// on the translational dome of rise 6 m; vertices off the supported outer boundary moved by
/// up to 5 cm. The two re-entrant edges (x = 0 or y = 0 inside the square) are unsupported.
fn l_shape_mesh() -> MeshData {
    let full = quad_grid(20, 20, 30.0, 30.0);
    let faces: Vec<Vec<usize>> = full
        .mesh
        .faces()
        .enumerate()
        .filter(|(f, _)| f % 20 < 10 || f / 20 < 10)
        .map(|(_, f)| f.to_vec())
        .collect();
    let mut new_id = vec![usize::MAX; full.positions.len()];
    let mut points = Vec::new();
    for &v in faces.iter().flatten() {
        if new_id[v] == usize::MAX {
            new_id[v] = points.len();
            points.push(full.positions[v]);
        }
    }
    let faces: Vec<Vec<usize>> = faces
        .iter()
        .map(|f| f.iter().map(|&v| new_id[v]).collect())
        .collect();
    let mut d = MeshData::new(points, &faces).expect("the L-shape is a valid disk");
    lift(&mut d, translational_dome_height(30.0, 30.0, 6.0));
    let p = d.positions.clone();
    let m = d.mesh.clone();
    perturbed(d, 0.05, 22, |v| {
        !m.is_boundary_vertex(v) || is_reentrant(p[v])
    })
}

/// On the L-shape's unsupported re-entrant edges: the corner (0, 0) included, their outer
/// ends (15, 0) and (0, 15) not.
fn is_reentrant(p: nervi_core::mesh::DVec3) -> bool {
    let on = |a: f64| a.abs() < 1e-9;
    let inside = |a: f64| (-1e-9..15.0 - 1e-9).contains(&a);
    (on(p.x) && inside(p.y)) || (on(p.y) && inside(p.x))
}

/// Saddle z = (x² − y²)/40 over a 24 m square (±3.6 m at mid-edges), 16×16 cells of 1.5 m along
/// its principal directions (a translational surface); interior vertices moved by up to 4 cm.
fn saddle_mesh() -> MeshData {
    let mut d = quad_grid(16, 16, 24.0, 24.0);
    lift(&mut d, |x, y| (x * x - y * y) / 40.0);
    let m = d.mesh.clone();
    perturbed(d, 0.04, 23, |v| !m.is_boundary_vertex(v))
}

fn obj_text(header: &str, d: &MeshData) -> String {
    let mut s: String = header.lines().map(|l| format!("# {l}\n")).collect();
    s.push_str(&format_obj(&d.mesh, &d.positions));
    s
}

fn bundled_meshes() -> Vec<(&'static str, String)> {
    vec![
        (
            "assets/meshes/dome_eq_16x16.obj",
            obj_text(
                "Translational dome over a 24 m square, rise 4.8 m, 16x16 panels of 1.5 m,\n\
                 interior vertices perturbed by up to 5 cm (generated by tests/equilibrium.rs)",
                &dome_mesh(),
            ),
        ),
        (
            "assets/meshes/l_shape.obj",
            obj_text(
                "L-shaped plan: 30 m square without a 15 m quadrant, translational dome of rise\n\
                 6 m, 300 panels of 1.5 m, free vertices perturbed by up to 5 cm (tests/equilibrium.rs)",
                &l_shape_mesh(),
            ),
        ),
        (
            "assets/meshes/saddle_16x16.obj",
            obj_text(
                "Saddle z = (x^2 - y^2)/40 over a 24 m square, 16x16 panels of 1.5 m along its\n\
                 principal directions, interior vertices perturbed by up to 4 cm (tests/equilibrium.rs)",
                &saddle_mesh(),
            ),
        ),
    ]
}

#[test]
fn bundled_meshes_match_their_generators() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let write = std::env::var_os("NERVI_WRITE_MESHES").is_some();
    for (path, text) in bundled_meshes() {
        let file = root.join(path);
        if write {
            std::fs::write(&file, &text).unwrap();
        }
        let committed = std::fs::read_to_string(&file).unwrap_or_default();
        assert!(
            committed == text,
            "{path} differs from its generator (NERVI_WRITE_MESHES=1)"
        );
    }
}

// ---------------------------------------------------------------------------------------------
// Bundled examples

const EXAMPLES: [&str; 3] = ["dome_equilibrium", "l_shape", "saddle"];

fn scene_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("assets/scenes/{name}.toml"))
}

/// Each example, solved by `nervi solve` in 10 steps, meets the thesis criteria (DESIGN §5):
/// max planarity < 2 %, mean equilibrium error < 1 %, and reports the equilibrium keys.
#[test]
fn bundled_examples_meet_the_thesis_criteria_in_ten_steps() {
    for name in EXAMPLES {
        let js = tmp(&format!("{name}.json"));
        let scene = scene_path(name);
        let out = nervi(&[
            "solve",
            scene.to_str().unwrap(),
            "--json",
            js.to_str().unwrap(),
        ]);
        assert_success(&out);
        let table = String::from_utf8_lossy(&out.stdout);
        assert!(table.contains("mean equilibrium error"), "{table}");
        assert!(!table.contains("equilibrium not reached"), "{table}");
        let v = json(&js);
        assert!(v["iterations"].as_u64().unwrap() <= 10, "{name}: {v}");
        let planarity = v["planarity_max_pct"].as_f64().unwrap();
        let eq = v["equilibrium_mean_pct"].as_f64().unwrap();
        assert!(
            planarity < 2.0 && eq < 1.0,
            "{name}: planarity {planarity} %, equilibrium {eq} %"
        );
        for key in [
            "equilibrium_max_pct",
            "volume_m3",
            "max_compression_kN",
            "max_tension_kN",
        ] {
            assert!(v[key].as_f64().unwrap().is_finite(), "{name}: {key} in {v}");
        }
        assert!(v["equilibrium_max_pct"].as_f64().unwrap() >= eq);
        assert!(
            v["max_compression_kN"].as_f64().unwrap() > 10.0,
            "{name}: {v}"
        );
        // Spans of 24–30 m at about 1.4 kN per m² of roof: the steel weighs ~ 0.1–0.3 m³.
        let volume = v["volume_m3"].as_f64().unwrap();
        assert!(volume > 0.05 && volume < 1.0, "{name}: {volume} m³");
        assert!(v["gliding_max_mm"].as_f64().unwrap() < 1.0, "{name}: {v}");
        assert_eq!(
            v["equilibrium_worst_vertices"].as_array().unwrap().len(),
            10
        );
    }
    // The saddle hangs in one direction and arches in the other.
    let v = json(&tmp("saddle.json"));
    assert!(v["max_tension_kN"].as_f64().unwrap() > 10.0, "{v}");
}

/// The inputs are neither planar nor in equilibrium (not even with the best force densities
/// for their geometry: force-finding with positions frozen); the iterations at which each
/// example first meets both criteria are printed (`--nocapture`).
#[test]
fn bundled_inputs_start_far_from_the_criteria() {
    use nervi::scene::Scene;
    use nervi_core::prelude::*;
    let metric = |app: &bevy_app::App, e, key: &str| {
        app.world().get::<Metrics>(e).unwrap().get(key).unwrap()
    };
    for name in EXAMPLES {
        let scene = Scene::load(&scene_path(name)).unwrap();
        let (planarity, _) =
            nervi_geometry::planarity::planarity_stats(&scene.data.mesh, &scene.data.positions)
                .unwrap();
        assert!(planarity > 2.0, "{name}: input planarity {planarity} %");
        let mut frozen = scene.clone();
        frozen.settings.freeze_positions = true;
        let mut app = nervi::headless_app();
        let e = frozen.spawn(app.world_mut());
        nervi_core::solver::solve(app.world_mut(), e, 5, |_| {}).unwrap();
        let best = metric(&app, e, "equilibrium_mean_pct");
        assert!(
            best > 10.0,
            "{name}: the input is nearly in equilibrium ({best} %)"
        );
        let mut app = nervi::headless_app();
        let e = scene.spawn(app.world_mut());
        let first = (1..=10).find(|_| {
            nervi_core::solver::step_design(app.world_mut(), e).unwrap();
            metric(&app, e, "planarity_max_pct") < 2.0
                && metric(&app, e, "equilibrium_mean_pct") < 1.0
        });
        eprintln!(
            "{name}: input planarity {planarity:.2} %, best input equilibrium {best:.1} %; \
             criteria met at step {first:?}: planarity {:.3} %, equilibrium {:.3} %",
            metric(&app, e, "planarity_max_pct"),
            metric(&app, e, "equilibrium_mean_pct")
        );
        assert!(first.is_some(), "{name}");
    }
}

// ---------------------------------------------------------------------------------------------
// Output files

fn csv(path: &Path) -> (String, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().to_string();
    let rows = lines
        .map(|l| l.split(',').map(|c| c.parse::<f64>().unwrap()).collect())
        .collect();
    (header, rows)
}

/// `--forces` lists every edge of the written mesh with w, f = w·l and l; `--reactions` every
/// supported vertex; with `--residuals` they balance the total load exactly.
#[test]
fn forces_reactions_and_residuals_files_match_the_solved_mesh() {
    let (obj, js) = (tmp("dome_out.obj"), tmp("dome_out.json"));
    let (forces, reactions, residuals) =
        (tmp("edges.csv"), tmp("supports.csv"), tmp("residuals.csv"));
    let scene = scene_path("dome_equilibrium");
    assert_success(&nervi(&[
        "solve",
        scene.to_str().unwrap(),
        "--out",
        obj.to_str().unwrap(),
        "--json",
        js.to_str().unwrap(),
        "--forces",
        forces.to_str().unwrap(),
        "--reactions",
        reactions.to_str().unwrap(),
        "--residuals",
        residuals.to_str().unwrap(),
    ]));
    let mesh = nervi_core::mesh::read_obj(&obj).unwrap();
    let (header, edges) = csv(&forces);
    assert_eq!(header, "i,j,force_density,axial_force_kN,length_m");
    assert_eq!(edges.len(), mesh.mesh.n_edges());
    let mut max_force: f64 = 0.0;
    for (row, [a, b]) in edges.iter().zip(mesh.mesh.edges()) {
        let (i, j) = (row[0] as usize, row[1] as usize);
        assert_eq!((i, j), (a, b));
        let l = mesh.positions[i].distance(mesh.positions[j]);
        assert!((row[4] - l).abs() < 1e-12, "{row:?} vs {l}");
        assert!((row[3] - row[2] * row[4]).abs() < 1e-9 * row[3].abs().max(1.0));
        max_force = max_force.max(row[3]);
    }
    let v = json(&js);
    assert!((max_force - v["max_compression_kN"].as_f64().unwrap()).abs() < 1e-9);
    let (header, supports) = csv(&reactions);
    assert_eq!(header, "vertex,rx_kN,ry_kN,rz_kN");
    // The 16×16 grid's 64 boundary vertices (gliding, corners fixed) are the supports.
    assert_eq!(supports.len(), 64);
    let (header, free) = csv(&residuals);
    assert_eq!(header, "vertex,rx_kN,ry_kN,rz_kN,residual_pct");
    assert_eq!(free.len(), 289 - 64);
    // Σ reactions − Σ residuals = the total load, upwards (the bars' forces cancel in pairs).
    let sum = |rows: &[Vec<f64>], k: usize| rows.iter().map(|r| r[k]).sum::<f64>();
    let total = v["total_load_kN"].as_f64().unwrap();
    assert!((sum(&supports, 3) - sum(&free, 3) - total).abs() < 1e-6 * total);
    for k in [1, 2] {
        assert!((sum(&supports, k) - sum(&free, k)).abs() < 1e-6 * total);
    }
    let mean_pct = sum(&free, 4) / free.len() as f64;
    assert!((mean_pct - v["equilibrium_mean_pct"].as_f64().unwrap()).abs() < 1e-9);
}

fn write_scene(name: &str, text: &str) -> PathBuf {
    let path = tmp(name);
    std::fs::write(&path, text).unwrap();
    path
}

/// Force-finding through the CLI on the square pyramid (corners fixed, apex 2 m above a 6 m
/// square, 10 kN on the apex): w = P/(4h) = 1.25 kN/m on the four apex bars, 0 on the base.
#[test]
fn pyramid_force_finding_by_hand() {
    let obj = tmp("pyramid.obj");
    std::fs::write(
        &obj,
        "v -3 -3 0\nv 3 -3 0\nv 3 3 0\nv -3 3 0\nv 0 0 2\nf 5 1 2\nf 5 2 3\nf 5 3 4\nf 5 4 1\n",
    )
    .unwrap();
    let scene = write_scene(
        "pyramid.toml",
        &format!(
            "[mesh]\nfile = \"{}\"\n[supports]\nboundary = \"fixed\"\n[loads]\npoint_kn = [[4, 10.0]]\n\
             [constraints]\nequilibrium = 1.0\n[solver]\nfreeze_positions = true\ntolerance = 1e-13\n\
             step_tolerance = 1e-13\n",
            obj.display()
        ),
    );
    let (forces, reactions) = (tmp("pyramid_edges.csv"), tmp("pyramid_supports.csv"));
    assert_success(&nervi(&[
        "solve",
        scene.to_str().unwrap(),
        "--forces",
        forces.to_str().unwrap(),
        "--reactions",
        reactions.to_str().unwrap(),
    ]));
    let (_, edges) = csv(&forces);
    assert_eq!(edges.len(), 8);
    let bar = 22f64.sqrt(); // √(3² + 3² + 2²)
    for e in &edges {
        if e[0] == 4.0 || e[1] == 4.0 {
            assert!((e[2] - 1.25).abs() < 1e-9, "{e:?}");
            assert!((e[3] - 1.25 * bar).abs() < 1e-9, "{e:?}");
        } else {
            assert_eq!(e[2], 0.0, "{e:?}");
        }
    }
    // Each corner: 2.5 kN up, and w·3 = 3.75 kN inwards in x and in y.
    let (_, supports) = csv(&reactions);
    for r in &supports {
        assert!((r[3] - 2.5).abs() < 1e-9, "{r:?}");
        assert!(
            (r[1].abs() - 3.75).abs() < 1e-9 && (r[2].abs() - 3.75).abs() < 1e-9,
            "{r:?}"
        );
    }
}

/// A flat grid cannot carry a vertical load: the CLI solves, says so and lists the vertices
/// with what is left unbalanced (all of their load), instead of failing or hiding it.
#[test]
fn infeasible_geometry_is_reported_per_vertex() {
    let scene = write_scene(
        "flat.toml",
        "[mesh]\nprimitive = \"quad_grid\"\nn = 4\nspan = 8.0\n[supports]\nboundary = \"fixed\"\n\
         [loads]\narea_kn_per_m2 = 1.5\n[constraints]\nequilibrium = 1.0\n\
         [solver]\nfreeze_positions = true\niterations = 5\n",
    );
    let (js, residuals) = (tmp("flat.json"), tmp("flat_residuals.csv"));
    let out = nervi(&[
        "solve",
        scene.to_str().unwrap(),
        "--json",
        js.to_str().unwrap(),
        "--residuals",
        residuals.to_str().unwrap(),
    ]);
    assert_success(&out);
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(table.contains("equilibrium not reached"), "{table}");
    assert!(table.contains("6.0000 kN unbalanced (100.00 %)"), "{table}");
    let v = json(&js);
    assert!((v["equilibrium_mean_pct"].as_f64().unwrap() - 100.0).abs() < 1e-9);
    let (_, free) = csv(&residuals);
    assert_eq!(free.len(), 9);
    for r in &free {
        assert!(
            (r[3] + 6.0).abs() < 1e-9 && (r[4] - 100.0).abs() < 1e-9,
            "{r:?}"
        );
    }
}

// ---------------------------------------------------------------------------------------------
// Bad input, OBJ input, benchmark

#[test]
fn equilibrium_scenes_that_cannot_mean_anything_are_refused_in_one_line() {
    let base = "[mesh]\nprimitive = \"noisy_quad_dome\"\nn = 6\nspan = 12.0\n";
    let cases = [
        (
            format!("{base}[loads]\narea_kn_per_m2 = 1.5\n[constraints]\nequilibrium = 1.0\n"),
            "equilibrium needs supports",
        ),
        (
            format!("{base}[supports]\nboundary = \"fixed\"\n[constraints]\nequilibrium = 1.0\n"),
            "equilibrium needs a load",
        ),
        (
            format!(
                "{base}[supports]\nboundary = \"fixed\"\n[loads]\narea_kn_per_m2 = -1\n\
                 [constraints]\nequilibrium = 1.0\n"
            ),
            "area_kn_per_m2 = -1",
        ),
        (
            format!("{base}[constraints]\nplanarity = 1.0\n[equilibrium]\nmode = \"any\"\n"),
            "no `equilibrium`",
        ),
        (
            format!(
                "{base}[supports]\nboundary = \"fixed\"\n[loads]\narea_kn_per_m2 = 1\n\
                 [constraints]\nequilibrium = 1.0\n[equilibrium]\nmode = \"pull\"\n"
            ),
            "expected any, compression or tension",
        ),
        (
            format!("{base}[constraints]\nequilibrium = 1.0\n[equilibrium]\nsigma = 235\n"),
            "sigma",
        ),
        (
            format!(
                "{base}[supports]\nboundary = \"fixed\"\n[loads]\narea_kn_per_m2 = 1\n\
                 [constraints]\nequilibrium = 1.0\n[equilibrium]\nsafety_factor = 0\n"
            ),
            "safety_factor = 0",
        ),
    ];
    for (k, (text, needle)) in cases.iter().enumerate() {
        let scene = write_scene(&format!("bad{k}.toml"), text);
        assert_one_line_error(&nervi(&["solve", scene.to_str().unwrap()]), needle);
    }
    let forces = tmp("nothing.csv");
    assert_one_line_error(
        &nervi(&[
            "solve",
            "assets/scenes/dome.toml",
            "--forces",
            forces.to_str().unwrap(),
        ]),
        "need the `equilibrium` constraint",
    );
}

/// An OBJ with `--constraints equilibrium,…` gets the boundary fixed and the default loads
/// (0.5 kN/m, 1.5 kN/m²).
#[test]
fn obj_input_with_equilibrium_uses_the_default_loads() {
    let (js, obj) = (tmp("saddle_obj.json"), tmp("saddle_obj.obj"));
    assert_success(&nervi(&[
        "solve",
        "assets/meshes/saddle_16x16.obj",
        "--constraints",
        "equilibrium,planarity,fairness",
        "--weights",
        "fairness=0.01",
        "--iterations",
        "8",
        "--json",
        js.to_str().unwrap(),
        "--out",
        obj.to_str().unwrap(),
    ]));
    let v = json(&js);
    // Lumping keeps the totals: 0.5 kN/m × all member lengths + 1.5 kN/m² × all panel areas.
    let m = nervi_core::mesh::read_obj(&obj).unwrap();
    let members: f64 = (0..m.mesh.n_edges())
        .map(|e| m.mesh.edge_length(&m.positions, e))
        .sum();
    let expected = 0.5 * members + 1.5 * m.mesh.total_area(&m.positions);
    let total = v["total_load_kN"].as_f64().unwrap();
    assert!(
        (total - expected).abs() < 1e-9 * expected,
        "{total} vs {expected}"
    );
    assert!(v["equilibrium_mean_pct"].as_f64().unwrap() < 1.0, "{v}");
    assert_eq!(
        v["fixed_max_mm"].as_f64().map(|d| d < 1.0),
        Some(true),
        "boundary fixed"
    );
}

#[test]
fn bench_with_equilibrium_prints_json_lines() {
    let out = nervi(&[
        "bench",
        "gp",
        "--grid",
        "10",
        "--iterations",
        "3",
        "--constraints",
        "planarity,equilibrium,fairness",
    ]);
    assert_success(&out);
    let lines: Vec<serde_json::Value> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 4);
    // 121 vertices and 100 face normals (3 each), 220 force densities and member lengths, 100
    // vector areas (3) and areas.
    assert_eq!(
        lines[0]["variables"].as_u64(),
        Some(3 * 121 + 3 * 100 + 2 * 220 + 4 * 100)
    );
    let summary = &lines[3];
    assert_eq!(summary["summary"], true);
    assert!(
        summary["equilibrium_mean_pct"]
            .as_f64()
            .unwrap()
            .is_finite()
    );
    assert!(summary["numeric_factor_ms"].as_f64().unwrap() > 0.0);
}
