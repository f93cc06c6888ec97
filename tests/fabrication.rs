//! Fabrication constraints on a freeform roof of our own making (not a surface of revolution):
//! a noisy 16 × 12 m quad grid on z = 2 sin(πx/10) cos(πy/14) + 0.04x² + 0.02xy, its boundary
//! gliding (in plan) with the four corners fixed. `planarity,conical,fairness` (and `circular`)
//! make it conical (circular): its grid must turn into a discrete principal net, 60 steps. Then
//! the default energies (fairness, closeness) must not trade that away, a noisy copy must get
//! back within 20 steps, and the offsets must exist.

mod common;
use common::*;
use std::fmt::Write;
use std::path::{Path, PathBuf};

const NX: usize = 16;
const NY: usize = 12;

/// The roof with every coordinate of every vertex moved by up to `noise` (deterministic).
fn roof_obj(noise: f64, seed: u64) -> String {
    let mut state = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    let mut uniform = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        ((state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0) * noise
    };
    let mut s = String::new();
    for j in 0..=NY {
        for i in 0..=NX {
            let (x, y) = (-8.0 + i as f64, -6.0 + j as f64);
            let pi = std::f64::consts::PI;
            let z =
                2.0 * (pi * x / 10.0).sin() * (pi * y / 14.0).cos() + 0.04 * x * x + 0.02 * x * y;
            let _ = writeln!(s, "v {} {} {}", x + uniform(), y + uniform(), z + uniform());
        }
    }
    for j in 0..NY {
        for i in 0..NX {
            let a = j * (NX + 1) + i + 1;
            let _ = writeln!(s, "f {a} {} {} {}", a + 1, a + NX + 2, a + NX + 1);
        }
    }
    s
}

/// A scene on `mesh` (boundary gliding, corners fixed) with planarity, `kind` and fairness at
/// their default weights, closeness too if asked.
fn scene(name: &str, mesh: &Path, kind: &str, closeness: bool, iterations: usize) -> PathBuf {
    let corners = [0, NX, NY * (NX + 1), NY * (NX + 1) + NX];
    let text = format!(
        "[mesh]\nfile = \"{}\"\n[supports]\nboundary = \"gliding\"\nfixed = {corners:?}\n\
         [constraints]\nplanarity = 1.0\n{kind} = 1.0\nfairness = 0.1\n{}\
         [solver]\niterations = {iterations}\n",
        mesh.display(),
        if closeness { "closeness = 0.01\n" } else { "" }
    );
    let path = tmp(name);
    std::fs::write(&path, text).unwrap();
    path
}

fn solve(scene: &Path, out: &Path, extra: &[&str]) -> serde_json::Value {
    let js = scene.with_extension("json");
    let mut args = vec![
        "solve",
        scene.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--json",
        js.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    assert_success(&nervi(&args));
    json(&js)
}

/// The first step at which `key` < `limit` and planarity < 0.05 %.
fn reached(v: &serde_json::Value, key: &str, limit: f64) -> Option<u64> {
    v["history"].as_array().unwrap().iter().find_map(|h| {
        let m = &h["metrics"];
        (m[key].as_f64().unwrap() < limit && m["planarity_max_pct"].as_f64().unwrap() < 0.05)
            .then(|| h["step"].as_u64().unwrap())
    })
}

/// (metric key, limit) of each fabrication constraint: the 0.1° and 0.1 %.
fn target(kind: &str) -> (&'static str, f64) {
    match kind {
        "conical" => ("conical_max_deg", 0.1),
        _ => ("circular_max_pct", 0.1),
    }
}

/// The roof's vertices moved by up to 5 cm in every coordinate but the boundary's (their
/// supports hold them on the boundary curves), as text of the mesh in `path`.
fn noisy_copy(path: &Path, seed: u64) -> String {
    let mut state = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    let mut uniform = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        ((state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0) * 0.05
    };
    let mut k = 0;
    let mut out = String::new();
    for line in std::fs::read_to_string(path).unwrap().lines() {
        if let Some(rest) = line.strip_prefix("v ") {
            let (i, j) = (k % (NX + 1), k / (NX + 1));
            k += 1;
            let c: Vec<f64> = rest
                .split_whitespace()
                .map(|t| t.parse().unwrap())
                .collect();
            let inside = i > 0 && i < NX && j > 0 && j < NY;
            let d: Vec<f64> = (0..3)
                .map(|_| if inside { uniform() } else { 0.0 })
                .collect();
            let _ = writeln!(out, "v {} {} {}", c[0] + d[0], c[1] + d[1], c[2] + d[2]);
        } else {
            let _ = writeln!(out, "{line}");
        }
    }
    out
}

/// Builds the conical (circular) roof: 60 steps of planarity, the constraint and fairness.
/// `tag` keeps the files of tests running at the same time apart.
fn build(kind: &str, tag: &str) -> PathBuf {
    let noisy = tmp(&format!("{tag}_roof_noisy_{kind}.obj"));
    std::fs::write(&noisy, roof_obj(0.05, 3)).unwrap();
    let made = tmp(&format!("{tag}_roof_{kind}.obj"));
    let v = solve(
        &scene(&format!("{tag}_make_{kind}.toml"), &noisy, kind, false, 60),
        &made,
        &[],
    );
    let (key, limit) = target(kind);
    assert!(v[key].as_f64().unwrap() < limit, "{kind}: {v}");
    assert!(
        v["planarity_max_pct"].as_f64().unwrap() < 0.05,
        "{kind}: {v}"
    );
    made
}

#[test]
fn freeform_conical_and_circular_meshes_keep_their_promise_under_the_default_energies() {
    for kind in ["conical", "circular"] {
        let (key, limit) = target(kind);
        let made = build(kind, "keep");
        // The default energies with closeness to it: it stays conical (circular) and planar.
        let kept = tmp(&format!("roof_{kind}_kept.obj"));
        let v = solve(
            &scene(&format!("keep_{kind}.toml"), &made, kind, true, 20),
            &kept,
            &[],
        );
        assert!(v[key].as_f64().unwrap() < limit, "{kind}: {v}");
        assert!(
            v["planarity_max_pct"].as_f64().unwrap() < 0.05,
            "{kind}: {v}"
        );
        // A noisy copy (5 cm on 1 m cells) with the default energies: back within 20 steps.
        let noisy = tmp(&format!("roof_{kind}_noisy_copy.obj"));
        std::fs::write(&noisy, noisy_copy(&made, 7)).unwrap();
        let again = tmp(&format!("roof_{kind}_again.obj"));
        let v = solve(
            &scene(&format!("again_{kind}.toml"), &noisy, kind, true, 20),
            &again,
            &[],
        );
        let step = reached(&v, key, limit);
        assert!(
            step.is_some_and(|s| s <= 20),
            "{kind}: reached at {step:?}: {v}"
        );
    }
}

/// Planarity under fairness (and closeness) on a mesh that is already planar: it stays planar
/// to well below the 0.05 % the fabrication issue asks (fairness fades with the residual).
#[test]
fn planar_mesh_stays_planar_under_fairness() {
    let made = build("conical", "planar");
    for (name, constraints) in [
        ("p_fair", "planarity,fairness"),
        ("p_fair_close", "planarity,fairness,closeness"),
    ] {
        let js = tmp(&format!("{name}.json"));
        assert_success(&nervi(&[
            "solve",
            made.to_str().unwrap(),
            "--constraints",
            constraints,
            "--iterations",
            "20",
            "--json",
            js.to_str().unwrap(),
        ]));
        let p = json(&js)["planarity_max_pct"].as_f64().unwrap();
        assert!(p < 0.05, "{constraints}: {p} %");
    }
}

/// `--offset D --out-offset --out-axes`: the face offset of the conical roof has its face
/// planes exactly D away from the roof's, the vertex offset of the circular roof is circular
/// again, and the node axes are unit vectors.
#[test]
fn offsets_of_the_conical_and_circular_roofs() {
    let noisy = tmp("roof_noisy_o.obj");
    std::fs::write(&noisy, roof_obj(0.05, 3)).unwrap();
    for kind in ["conical", "circular"] {
        let (off, axes) = (
            tmp(&format!("{kind}_off.obj")),
            tmp(&format!("{kind}_axes.csv")),
        );
        let made = tmp(&format!("{kind}_for_offset.obj"));
        let v = solve(
            &scene(&format!("o_{kind}.toml"), &noisy, kind, false, 60),
            &made,
            &[
                "--offset",
                "0.5",
                "--out-offset",
                off.to_str().unwrap(),
                "--out-axes",
                axes.to_str().unwrap(),
            ],
        );
        eprintln!(
            "{kind}: offset error {:?} mm, defect {:?}°",
            v["conical_offset_max_mm"], v["circular_offset_max_deg"]
        );
        if kind == "conical" {
            assert!(v["conical_offset_max_mm"].as_f64().unwrap() < 1.0, "{v}");
        } else {
            assert!(v["circular_offset_max_deg"].as_f64().unwrap() < 0.1, "{v}");
        }
        let text = std::fs::read_to_string(&axes).unwrap();
        let rows: Vec<Vec<f64>> = text
            .lines()
            .skip(1)
            .map(|l| l.split(',').skip(1).map(|c| c.parse().unwrap()).collect())
            .collect();
        assert_eq!(rows.len(), (NX + 1) * (NY + 1));
        assert!(
            rows.iter()
                .all(|a| (a.iter().map(|c| c * c).sum::<f64>() - 1.0).abs() < 1e-9)
        );
        // The offset mesh keeps the promise: measured as it is (positions frozen), its faces
        // are planar and conical (circular) again.
        let frozen = tmp(&format!("{kind}_off.toml"));
        std::fs::write(
            &frozen,
            format!(
                "[mesh]\nfile = \"{}\"\n[constraints]\nplanarity = 1.0\n{kind} = 1.0\n\
                 [solver]\nfreeze_positions = true\niterations = 1\n",
                off.display()
            ),
        )
        .unwrap();
        let w = solve(&frozen, &tmp(&format!("{kind}_off_again.obj")), &[]);
        assert!(
            w["planarity_max_pct"].as_f64().unwrap() < 0.01,
            "{kind}: {w}"
        );
        // Its stars are conical again, up to how well nearly parallel planes locate their
        // common point: on the flattest stars of this roof 0.0006° in the mesh become ~0.13° in
        // the offset (the planes' own error stays below 0.01 mm).
        if kind == "conical" {
            assert!(w["conical_max_deg"].as_f64().unwrap() < 0.5, "{w}");
            assert!(w["conical_mean_deg"].as_f64().unwrap() < 0.05, "{w}");
        } else {
            assert!(w["circular_max_pct"].as_f64().unwrap() < 0.1, "{w}");
        }
    }
}

#[test]
fn offset_requests_without_a_fabrication_constraint_are_one_line_errors() {
    let mesh = tmp("roof_plain.obj");
    std::fs::write(&mesh, roof_obj(0.0, 1)).unwrap();
    let out = tmp("x.obj");
    assert_one_line_error(
        &nervi(&[
            "solve",
            mesh.to_str().unwrap(),
            "--constraints",
            "planarity",
            "--offset",
            "1",
            "--out-offset",
            out.to_str().unwrap(),
        ]),
        "needs `conical` (face offset) or `circular` (vertex offset)",
    );
    assert_one_line_error(
        &nervi(&[
            "solve",
            mesh.to_str().unwrap(),
            "--constraints",
            "planarity,conical",
            "--out-offset",
            out.to_str().unwrap(),
        ]),
        "need --offset D",
    );
}
