//! `nervi export … --gltf`: the built gridshell in a real glTF toolchain. The Khronos
//! validator (npm `gltf-validator`) must report no errors and no warnings, and three.js in
//! headless Chromium must show the panels and the members. Needs `npm ci --prefix tools/gltf`
//! and Debian's `chromium` (both in the README's test command and `.ci/run`).

mod common;
use common::*;
use nervi_build::Gridshell;
use std::path::Path;
use std::process::Command;

const SCENES: [&str; 5] = ["dome", "dome_equilibrium", "l_shape", "hypar", "saddle"];

fn node(script: &str, args: &[&Path]) -> std::process::Output {
    let root = root();
    assert!(
        root.join("tools/gltf/node_modules/gltf-validator").exists(),
        "tools/gltf/node_modules is missing: run `npm ci --prefix tools/gltf`"
    );
    Command::new("node")
        .arg(root.join("tools/gltf").join(script))
        .args(args)
        .output()
        .expect("node is missing: install nodejs (see .ci/run)")
}

/// Every bundled quad scene, solved, exports with torsion-free node axes (max < 0.5°, the
/// issue's criterion), a panel on every face and a steel mass; the validator passes them all
/// with 0 errors and 0 warnings.
#[test]
fn bundled_quad_scenes_export_torsion_free_and_valid() {
    let mut files = Vec::new();
    for name in SCENES {
        let glb = tmp(&format!("{name}.glb"));
        let report = tmp(&format!("{name}.json"));
        let scene = format!("assets/scenes/{name}.toml");
        let out = nervi(&[
            "export",
            &scene,
            "--solve",
            "--gltf",
            glb.to_str().unwrap(),
            "--json",
            report.to_str().unwrap(),
        ]);
        assert_success(&out);
        let r = json(&report);
        let axes = &r["node_axes"];
        let (before, after) = (
            axes["torsion_normals_max_deg"].as_f64().unwrap(),
            axes["torsion_max_deg"].as_f64().unwrap(),
        );
        eprintln!(
            "{name}: torsion {before:.3}° with vertex normals → {after:.2e}°, tilt ≤ {:.2}°; \
             steel {:.2} t, glass {:.0} m², {} bytes",
            axes["axis_tilt_max_deg"],
            r["takeoff"]["steel_mass_t"],
            r["takeoff"]["glass_area_m2"],
            r["glb_bytes"]
        );
        assert!(after < 0.5, "{name}: torsion {after}°");
        assert!(before > after, "{name}");
        assert_eq!(
            r["takeoff"]["panels"].as_f64(),
            r["faces"].as_f64(),
            "{name}"
        );
        assert!(
            r["takeoff"]["steel_mass_t"].as_f64().unwrap() > 1.0,
            "{name}"
        );
        files.push(glb);
    }
    let paths: Vec<&Path> = files.iter().map(|p| p.as_path()).collect();
    let out = node("validate.mjs", &paths);
    let text = String::from_utf8_lossy(&out.stdout);
    for line in text.lines() {
        let v: serde_json::Value = serde_json::from_str(line).unwrap();
        eprintln!(
            "validator {}: {} errors, {} warnings, {} infos, {} hints",
            v["file"], v["numErrors"], v["numWarnings"], v["numInfos"], v["numHints"]
        );
        assert_eq!(v["numErrors"], 0, "{line}");
        assert_eq!(v["numWarnings"], 0, "{line}");
    }
    assert_eq!(text.lines().count(), SCENES.len());
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// A broken file is what the validator is there for: a truncated GLB fails it.
#[test]
fn the_validator_rejects_a_truncated_export() {
    let glb = tmp("truncated.glb");
    assert_success(&nervi(&[
        "export",
        "assets/scenes/hypar.toml",
        "--gltf",
        glb.to_str().unwrap(),
    ]));
    let bytes = std::fs::read(&glb).unwrap();
    std::fs::write(&glb, &bytes[..bytes.len() / 2]).unwrap();
    let out = node("validate.mjs", &[&glb]);
    assert!(!out.status.success());
    let v: serde_json::Value =
        serde_json::from_str(String::from_utf8_lossy(&out.stdout).lines().next().unwrap()).unwrap();
    assert!(v["numErrors"].as_u64().unwrap() > 0, "{v}");
}

/// Background of tools/gltf/view.html (#bcd4e6).
const SKY: [i32; 3] = [0xbc, 0xd4, 0xe6];

fn off_sky(px: &[[u8; 3]]) -> f64 {
    let off = |p: &&[u8; 3]| (0..3).map(|k| (p[k] as i32 - SKY[k]).abs()).sum::<i32>() > 24;
    px.iter().filter(off).count() as f64 / px.len() as f64
}

/// Share of pixels that differ clearly between two renders of the same view.
fn changed(a: &[[u8; 3]], b: &[[u8; 3]]) -> f64 {
    let differ = |(p, q): &(&[u8; 3], &[u8; 3])| {
        (0..3)
            .map(|k| (p[k] as i32 - q[k] as i32).abs())
            .sum::<i32>()
            > 24
    };
    a.iter().zip(b).filter(differ).count() as f64 / a.len() as f64
}

/// A copy of the gridshell with only some parts.
fn only(g: &Gridshell, panels: bool, members: bool) -> Gridshell {
    let mut g = g.clone();
    if !panels {
        g.panel_mesh = Default::default();
    }
    if !members {
        g.members.clear();
        g.member_mesh = Default::default();
    }
    g.node_mesh = Default::default();
    g.support_mesh = Default::default();
    g
}

/// three.js (the web's reference glTF loader) in headless Chromium shows the export: the
/// gridshell, the panels alone and the members alone each cover a good part of the frame
/// (measured 28 %, 23 %, 4.9 %), and the members change the view of panels + members against
/// the panels alone (they show through and between the glass). The framing follows the
/// bounding box, the same in all three. The PNGs stay in the temp folder to look at.
#[test]
fn three_js_in_chromium_shows_the_panels_and_the_members() {
    let scene =
        nervi::scene::Scene::load(Path::new("assets/scenes/dome_equilibrium.toml")).unwrap();
    let x = nervi::export_cmd::export(&scene, &Default::default(), true, None, 30).unwrap();
    let variants = [
        ("all", x.gridshell.clone()),
        ("glass-and-steel", only(&x.gridshell, true, true)),
        ("panels", only(&x.gridshell, true, false)),
        ("members", only(&x.gridshell, false, true)),
    ];
    let mut shares = Vec::new();
    let mut renders = Vec::new();
    for (name, g) in variants {
        let glb = tmp(&format!("three-{name}.glb"));
        let info = nervi_gltf::ExportInfo {
            name: name.into(),
            extras: serde_json::json!({}),
        };
        std::fs::write(&glb, nervi_gltf::glb(&g, &info).unwrap()).unwrap();
        let png = tmp(&format!("three-{name}.png"));
        let args = [&glb, &png, Path::new("--size"), Path::new("1000x700")];
        let out = node("screenshot.mjs", &args);
        assert!(
            out.status.success(),
            "screenshot.mjs: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let (_, _, px) = decode_png(&png);
        let share = off_sky(&px);
        eprintln!(
            "three.js {name}: {:.1} % off the sky ({})",
            100.0 * share,
            png.display()
        );
        shares.push(share);
        renders.push(px);
    }
    let [all, _, panels, members] = shares[..] else {
        unreachable!()
    };
    assert!(all > 0.25, "the gridshell fills the frame: {all}");
    assert!(panels > 0.2, "panels visible: {panels}");
    assert!(members > 0.02, "members visible: {members}");
    let by_members = changed(&renders[1], &renders[2]);
    eprintln!("members change {:.1} % of the view", 100.0 * by_members);
    assert!(
        by_members > 0.01,
        "members visible with the glass: {by_members}"
    );
}

/// A scene's `[build]` table sets the gridshell (here: a wider glass gap and heavier minimum
/// sections than the defaults); `--gap` overrides it; bad values are named.
#[test]
fn a_scene_build_table_sets_the_gridshell_and_flags_override_it() {
    let root = root();
    let base = std::fs::read_to_string(root.join("assets/scenes/hypar.toml"))
        .unwrap()
        .replace(
            "../meshes/hypar_16x16.obj",
            root.join("assets/meshes/hypar_16x16.obj").to_str().unwrap(),
        );
    let write = |name: &str, table: &str| {
        let path = tmp(name);
        std::fs::write(&path, format!("{base}\n{table}")).unwrap();
        path
    };
    let report = |scene: &Path, extra: &[&str]| {
        let glb = tmp("build_table.glb");
        let r = tmp("build_table.json");
        let mut args = vec![
            "export",
            scene.to_str().unwrap(),
            "--gltf",
            glb.to_str().unwrap(),
            "--json",
            r.to_str().unwrap(),
        ];
        args.extend(extra);
        assert_success(&nervi(&args));
        json(&r)["takeoff"].clone()
    };
    let plain = report(&write("build_plain.toml", ""), &[]);
    let table = "[build]\ngap_m = 0.05\n[build.sizing]\nmin_width_m = 0.05\n";
    let built = write("build_table.toml", table);
    let set = report(&built, &[]);
    let t = |r: &serde_json::Value, k: &str| r[k].as_f64().unwrap();
    // Minimum sections 100 × 50 instead of 60 × 30: (100·50)/(60·30) = 2.78 times the steel
    // of the members (every member is at the minimum here; the caps grow with them).
    assert_eq!(t(&plain, "members_minimum"), t(&plain, "members"));
    let ratio = t(&set, "steel_mass_t") / t(&plain, "steel_mass_t");
    assert!(ratio > 2.6 && ratio < 3.0, "steel {ratio:.3}×");
    // Wider members and gap: less glass.
    assert!(t(&set, "glass_area_m2") < 0.97 * t(&plain, "glass_area_m2"));
    // --gap wins over the table: the table's gap of 0.05 m back to the default 0.015 m gives
    // more glass again with the same (heavier) members.
    let flagged = report(&built, &["--gap", "0.015"]);
    assert_eq!(t(&flagged, "steel_mass_t"), t(&set, "steel_mass_t"));
    assert!(t(&flagged, "glass_area_m2") > t(&set, "glass_area_m2"));
    for (table, needle) in [
        (
            "[build]\ngap_m = -1.0\n",
            "[build] build settings: gap_m must be ≥ 0",
        ),
        ("[build]\ngap = 0.05\n", "unknown field `gap`"),
    ] {
        let bad = write("build_bad.toml", table);
        let glb = tmp("build_bad.glb");
        assert_one_line_error(
            &nervi(&[
                "export",
                bad.to_str().unwrap(),
                "--gltf",
                glb.to_str().unwrap(),
            ]),
            needle,
        );
    }
}
