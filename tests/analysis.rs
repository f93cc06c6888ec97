//! The frame analysis on the bundled scenes (thesis §4.5 and §5.7) and the `nervi analyze`
//! command end to end.

mod common;
use common::*;
use nervi::analyze_cmd::analyse_scene;
use nervi::scene::Scene;
use nervi_analysis::{FrameAnalysis, FrameResults, FrameSettings, Section, Sizing};
use std::path::Path;

/// The same boundary, supports and loads with only fairness (weight 1, the scene's steps):
/// a smooth surface that nothing made carry its load axially.
fn fair_variant(scene: &Scene) -> Scene {
    let mut s = scene.clone();
    s.constraints = vec![("fairness".into(), 1.0)];
    s.tables.clear();
    s
}

fn metric(r: &FrameResults, key: &str) -> f64 {
    r.metrics().iter().find(|m| m.0 == key).unwrap().2
}

/// The thesis judges its meshes by w_a = U_axial / U (0.89–0.95 for its principal-stress
/// meshes). Post-optimized in equilibrium, the bundled quad gridshells reach w_a ≥ 0.85; the
/// fair surface through the same boundary under the same loads carries clearly more in
/// bending. Sized fully stressed from a light minimum section (RHS 60×30×3), the optimized
/// ones are also lighter. Measured (w_a optimized / fair; sized steel t optimized / fair):
/// dome 0.995 / 0.927, 3.3 / 6.5 t; L-shape 0.976 / 0.78, 3.8 / 16.4 t; saddle 0.994 / 0.24,
/// 3.4 / 4.8 t.
#[test]
fn post_optimized_gridshells_carry_their_load_axially_and_fair_ones_do_not() {
    let plain = FrameAnalysis::default();
    let sized = FrameAnalysis {
        frame: FrameSettings {
            section: Section::parse("rhs 60x30x3").unwrap(),
            ..Default::default()
        },
        sizing: Some(Sizing::default()),
    };
    for name in ["dome_equilibrium", "l_shape", "saddle"] {
        let scene = Scene::load(Path::new(&format!("assets/scenes/{name}.toml"))).unwrap();
        let fair = fair_variant(&scene);
        let opt = analyse_scene(&scene, &plain, true, None).unwrap();
        let unopt = analyse_scene(&fair, &plain, true, None).unwrap();
        let (wa, wf) = (
            opt.solution.axial_work_ratio,
            unopt.solution.axial_work_ratio,
        );
        println!("{name}: w_a {wa:.3} optimized, {wf:.3} fair");
        assert!(wa >= 0.85, "{name}: optimized w_a {wa}");
        assert!(wf <= wa - 0.05, "{name}: fair w_a {wf} vs optimized {wa}");
        // At least five times the bending share.
        assert!(1.0 - wf >= 5.0 * (1.0 - wa), "{name}: {wf} vs {wa}");
        let (so, sf) = (
            analyse_scene(&scene, &sized, true, None).unwrap(),
            analyse_scene(&fair, &sized, true, None).unwrap(),
        );
        let (mo, mf) = (metric(&so, "steel_mass_t"), metric(&sf, "steel_mass_t"));
        println!("{name}: sized steel {mo:.2} t optimized, {mf:.2} t fair");
        for r in [&so, &sf] {
            let z = r.sizing.as_ref().unwrap();
            assert!(z.converged, "{name}: sizing did not converge");
            assert!(
                r.solution.max_utilization <= 1.031,
                "{name}: {}",
                r.solution.max_utilization
            );
        }
        assert!(mo < 0.8 * mf, "{name}: {mo} t optimized vs {mf} t fair");
    }
}

#[test]
fn analyze_writes_metrics_members_and_a_model_that_reads_back() {
    let (js, csv, model) = (tmp("a.json"), tmp("members.csv"), tmp("model.json"));
    let out = nervi(&[
        "analyze",
        "assets/scenes/saddle.toml",
        "--solve",
        "--json",
        js.to_str().unwrap(),
        "--members",
        csv.to_str().unwrap(),
        "--model",
        model.to_str().unwrap(),
    ]);
    assert_success(&out);
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(table.contains("axial work ratio w_a"), "{table}");
    let v = json(&js);
    let wa = v["metrics"]["axial_work_ratio"].as_f64().unwrap();
    assert!(wa > 0.85, "{v}");
    assert!(v["metrics"]["energy_balance_rel"].as_f64().unwrap() < 1e-9);
    let rows = std::fs::read_to_string(&csv).unwrap();
    // 16 × 16 quads: 2 · 16 · 17 members, plus the header.
    assert_eq!(rows.lines().count(), 1 + 2 * 16 * 17);
    assert!(rows.starts_with("edge,a,b,length_m,section"));
    let m = json(&model);
    assert_eq!(m["format"], "nervi-frame-1");
    let member = &m["members"][0];
    for key in ["A", "Iy", "Iz", "J", "E", "G", "local_z", "nodes"] {
        assert!(
            member.get(key).is_some(),
            "model member lacks {key}: {member}"
        );
    }
    // The written model analysed on its own gives the same w_a.
    let again = nervi(&[
        "analyze",
        model.to_str().unwrap(),
        "--json",
        js.to_str().unwrap(),
    ]);
    assert_success(&again);
    let wa2 = json(&js)["metrics"]["axial_work_ratio"].as_f64().unwrap();
    assert!((wa2 - wa).abs() < 1e-12, "{wa} vs {wa2}");
}

#[test]
fn analyze_reports_mechanisms_and_bad_input_in_one_line() {
    // Pinned joints on a quad gridshell: the quads shear.
    let out = nervi(&["analyze", "assets/scenes/saddle.toml", "--joints", "pinned"]);
    assert_one_line_error(&out, "mechanism");
    assert_one_line_error(&out, "try rigid joints");
    // A model without vertical supports.
    let model = tmp("free.json");
    let m = serde_json::json!({
        "format": "nervi-frame-1",
        "joints": "rigid",
        "material": {"e": 210e6, "g": 81e6, "density": 7850.0, "fy": 235e3},
        "self_weight": true,
        "nodes": [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]],
        "members": [{"nodes": [0, 1], "section": {"shape": "circle", "d": 0.05}, "local_z": [0.0, 0.0, 1.0]}],
        "supports": [{"node": 0, "restrained": [true, true, false, true, true, true]}],
        "loads": [],
    });
    std::fs::write(&model, m.to_string()).unwrap();
    assert_one_line_error(
        &nervi(&["analyze", model.to_str().unwrap()]),
        "no vertical supports",
    );
    assert_one_line_error(
        &nervi(&[
            "analyze",
            "assets/scenes/saddle.toml",
            "--section",
            "rhs 100x50",
        ]),
        "takes 3",
    );
    assert_one_line_error(
        &nervi(&["analyze", "assets/scenes/saddle.toml", "--joints", "welded"]),
        "rigid or pinned",
    );
}

#[test]
fn a_scene_frame_table_sets_sections_and_flags_override_it() {
    let root = root();
    let base = std::fs::read_to_string(root.join("assets/scenes/saddle.toml"))
        .unwrap()
        .replace(
            "../meshes/saddle_16x16.obj",
            root.join("assets/meshes/saddle_16x16.obj")
                .to_str()
                .unwrap(),
        );
    let scene = tmp("framed.toml");
    std::fs::write(
        &scene,
        format!(
            "{base}\n[frame]\nsection = \"chs 88.9x5\"\nboundary_section = \"rhs 200x100x8\"\n\
             [[frame.members]]\nmembers = [[18, 19]]\nsection = \"rect 100x50\"\n"
        ),
    )
    .unwrap();
    let model = tmp("framed_model.json");
    assert_success(&nervi(&[
        "analyze",
        scene.to_str().unwrap(),
        "--model",
        model.to_str().unwrap(),
    ]));
    let m = json(&model);
    let label = |a: u64, b: u64| {
        m["members"]
            .as_array()
            .unwrap()
            .iter()
            .find(|x| {
                x["nodes"] == serde_json::json!([a, b]) || x["nodes"] == serde_json::json!([b, a])
            })
            .unwrap()["label"]
            .as_str()
            .unwrap()
            .to_string()
    };
    assert_eq!(label(0, 1), "rhs 200x100x8"); // on the boundary
    assert_eq!(label(18, 19), "rect 100x50");
    assert_eq!(label(19, 20), "chs 88.9x5");
    // A flag wins over the table.
    assert_success(&nervi(&[
        "analyze",
        scene.to_str().unwrap(),
        "--section",
        "chs 60x4",
        "--model",
        model.to_str().unwrap(),
    ]));
    let m = json(&model);
    assert!(
        m["members"]
            .as_array()
            .unwrap()
            .iter()
            .any(|x| x["label"] == "chs 60x4")
    );
    // A bad table is refused when the scene is loaded.
    let bad = tmp("badframe.toml");
    std::fs::write(&bad, format!("{base}\n[frame]\nsection = \"tee 10x1\"\n")).unwrap();
    assert_one_line_error(&nervi(&["analyze", bad.to_str().unwrap()]), "[frame]");
    std::fs::write(
        &bad,
        format!(
            "{base}\n[frame]\n[[frame.members]]\nmembers = [[0, 100]]\nsection = \"chs 60x4\"\n"
        ),
    )
    .unwrap();
    assert_one_line_error(&nervi(&["analyze", bad.to_str().unwrap()]), "no such edge");
}
