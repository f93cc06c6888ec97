//! End-to-end tests of `nervi michell` on the bundled cases.

mod common;
use common::*;

fn run(case: &str, dir: &str) -> serde_json::Value {
    let out_dir = tmp(dir);
    let out = nervi(&[
        "michell",
        &format!("assets/michell/{case}.toml"),
        "--out-dir",
        out_dir.to_str().unwrap(),
    ]);
    assert_success(&out);
    let report = json(&out_dir.join("report.json"));
    // The printed report is the written one.
    let printed: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(printed, report);
    // Progress names every step on stderr.
    let err = String::from_utf8_lossy(&out.stderr);
    for k in 1..=4 {
        assert!(err.contains(&format!("step {k}/4")), "{err}");
    }
    report
}

#[test]
fn bundled_cases_meet_their_closed_form_optima() {
    // (case, optimum derived in plugins/targets/src/michell/tests.rs)
    for (case, optimum) in [
        ("square_shear", 4.0 * 2f64.sqrt()),
        ("diamond_cross", 4.0),
        ("pure_bending", 8.0),
    ] {
        let r = run(case, case);
        let v = r["truss_volume"].as_f64().unwrap();
        // Residuals of 10⁻³ % at most (the pipeline's check) move the bound by far less than
        // 10⁻⁴ of it.
        assert!(
            v >= optimum * (1.0 - 1e-4) && v <= 1.05 * optimum,
            "{case}: {r}"
        );
        assert!(
            r["max_residual_pct"].as_f64().unwrap() < 1e-3,
            "{case}: {r}"
        );
        assert_eq!(r["maxwell_bound"].as_f64(), Some(0.0), "{case}");
        let dir = tmp(case);
        // The truss: one OBJ line per member, one CSV row per member whose forces give the
        // reported volume.
        let obj = std::fs::read_to_string(dir.join("truss.obj")).unwrap();
        let lines = obj.lines().filter(|l| l.starts_with("l ")).count();
        assert_eq!(lines as u64, r["members"].as_u64().unwrap());
        let csv = std::fs::read_to_string(dir.join("members.csv")).unwrap();
        let volume: f64 = csv
            .lines()
            .skip(1)
            .map(|l| {
                let c: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
                c[2] * c[3].abs()
            })
            .sum();
        assert!((volume - v).abs() < 1e-9 * v, "{case}: {volume} vs {v}");
        assert!(dir.join("airy.obj").exists() && dir.join("truss.png").exists());
    }
}

#[test]
fn the_centrally_loaded_span_finds_the_fan_and_arch() {
    // No closed form is claimed for this bounded domain. By hand, the fan-and-arch layout —
    // tension spokes from the load to a semicircular compression arch of radius a through the
    // pins — carries the load P with a uniform radial pull p = P/2a on the arch: arch force
    // pa = P/2 over πa, spokes Σ|f|ℓ = p·πa·a = πPa/2, in all πPa/σ = 4π = 12.566 for
    // P = 2 kN, a = 2 m. The pipeline must find a truss in equilibrium of that order.
    let r = run("three_point", "three_point");
    let v = r["truss_volume"].as_f64().unwrap();
    assert!(r["max_residual_pct"].as_f64().unwrap() < 1e-3, "{r}");
    let fan_and_arch = 4.0 * std::f64::consts::PI;
    assert!(v > 0.9 * fan_and_arch && v < 1.1 * fan_and_arch, "{r}");
}

#[test]
fn bad_cases_fail_in_one_line() {
    let path = tmp("unbalanced.toml");
    std::fs::write(
        &path,
        "polygon = [[0, 0], [1, 0], [1, 1], [0, 1]]\nsigma = 1.0\n\
         [[force]]\npoint = [1.0, 1.0]\nforce = [1.0, 0.0]\n",
    )
    .unwrap();
    let out = nervi(&[
        "michell",
        path.to_str().unwrap(),
        "--out-dir",
        tmp("unbalanced").to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("unbalanced.toml") && err.contains("not in equilibrium"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
}

/// A non-convex domain: every node and member of the L-shaped cantilever's truss stays inside
/// the L (the post-optimization's `truss_domain` rows; without them the truss left it and came
/// out 16 % below the continuum volume), and the volume is of the continuum's order.
#[test]
fn the_l_cantilever_stays_inside_its_domain() {
    let r = run("l_cantilever", "l_cantilever");
    let v = r["truss_volume"].as_f64().unwrap();
    let c = r["continuum_volume"].as_f64().unwrap();
    assert!(r["max_residual_pct"].as_f64().unwrap() < 1e-3, "{r}");
    assert!(v > 0.95 * c && v < 1.1 * c, "{r}");
    let obj = std::fs::read_to_string(tmp("l_cantilever").join("truss.obj")).unwrap();
    let nodes: Vec<[f64; 2]> = obj
        .lines()
        .filter_map(|l| l.strip_prefix("v "))
        .map(|l| {
            let c: Vec<f64> = l.split(' ').map(|x| x.parse().unwrap()).collect();
            [c[0], c[1]]
        })
        .collect();
    // The L = [0, 4] × [0, 1] ∪ [0, 1] × [0, 3].
    // Within 10 µm: the post-optimization meets its rows to 1e-3 % of the 4 m span (40 µm);
    // a node settled onto a side can end a few µm past it (1.8 µm measured).
    let inside = |[x, y]: [f64; 2]| {
        let t = 1e-5;
        (x > -t && x < 4.0 + t && y > -t && y < 1.0 + t)
            || (x > -t && x < 1.0 + t && y > -t && y < 3.0 + t)
    };
    for (k, &p) in nodes.iter().enumerate() {
        assert!(inside(p), "node {k} at {p:?} is outside the L");
    }
    for l in obj.lines().filter_map(|l| l.strip_prefix("l ")) {
        let ab: Vec<usize> = l
            .split(' ')
            .map(|x| x.parse::<usize>().unwrap() - 1)
            .collect();
        let (a, b) = (nodes[ab[0]], nodes[ab[1]]);
        let mid = [(a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0];
        assert!(inside(mid), "member {ab:?} crosses outside the L");
    }
}

#[test]
fn bench_michell_prints_a_line_per_case_and_a_summary() {
    let out = nervi(&["bench", "michell", "--edge", "0.2357"]);
    let lines = json_lines(&out);
    assert_eq!(lines.len(), 6);
    assert_eq!(lines[5]["summary"], true);
    for l in &lines[..5] {
        assert!(l["max_residual_pct"].as_f64().unwrap() < 1e-3, "{l}");
        if let Some(x) = l["excess_pct"].as_f64() {
            assert!((-1e-4..5.0).contains(&x), "{l}");
        }
    }
}
