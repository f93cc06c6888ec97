//! `nervi gridshell` on the bundled cases: the optimized gridshell against the fairness-only
//! one through the same boundary (thesis fig. 5.11), both remeshed and post-optimized.

mod common;
use common::*;

fn case(name: &str) -> serde_json::Value {
    let dir = tmp(&format!("gridshell-{name}"));
    let out = nervi(&[
        "gridshell",
        &format!("assets/gridshell/{name}.toml"),
        "--out-dir",
        dir.to_str().unwrap(),
    ]);
    assert_success(&out);
    let report = json(&dir.join("report.json"));
    let printed: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(printed, report);
    let err = String::from_utf8_lossy(&out.stderr);
    for k in 1..=3 {
        assert!(err.contains(&format!("step {k}/3")), "{err}");
    }
    // Table 5.1: every set's weight and RMS.
    assert!(
        err.contains("hf_eigenvectors") && err.contains("RMS"),
        "{err}"
    );
    for f in [
        "fair.obj",
        "optimized.obj",
        "stress_directions.csv",
        "remeshed_optimized.obj",
        "post_optimized.obj",
        "post_fair.obj",
        "report.png",
    ] {
        assert!(dir.join(f).is_file(), "{f} missing");
    }
    report
}

#[test]
fn a_broken_case_fails_in_one_line_naming_the_file() {
    let dir = tmp("gridshell-broken");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("broken.toml");
    std::fs::write(&path, "polygon = [[0,0,0],[4,0,0],[4,4,0]]\nsupport = [\"free\",\"free\",\"free\"]\nedge = 1\nquad_edge = 1\npanel_kn_per_m2 = 1\n").unwrap();
    let out = nervi(&[
        "gridshell",
        path.to_str().unwrap(),
        "--out-dir",
        dir.to_str().unwrap(),
    ]);
    assert_one_line_error(&out, "no side is supported");
    assert!(String::from_utf8_lossy(&out.stderr).contains("broken.toml"));
}

fn volume(r: &serde_json::Value, which: &str) -> f64 {
    r[which]["volume_m3"].as_f64().unwrap()
}

/// Each bundled case: both gridshells meet the thesis criteria (max planarity < 2 %, mean
/// equilibrium < 1 %) and the optimized one is ≥ 30 % lighter (the bar; fig. 5.11
/// reports the fair one 60 % heavier, i.e. a 37.5 % saving).
fn check(name: &str) {
    let r = case(name);
    for which in ["optimized", "fair"] {
        assert!(
            r[which]["criteria_met_at_step"].as_u64().is_some(),
            "{name} {which}: planarity {} %, equilibrium {} %",
            r[which]["planarity_max_pct"],
            r[which]["equilibrium_mean_pct"]
        );
        // Pure compression under vertical load: the volume is Maxwell's bound (no member in
        // tension adds to it), which checks the post-optimized forces' equilibrium.
        let bound = r[which]["maxwell_bound_m3"].as_f64().unwrap();
        assert!(
            volume(&r, which) >= bound * (1.0 - 1e-6),
            "{name} {which}: below Maxwell's bound"
        );
    }
    let saving = 1.0 - volume(&r, "optimized") / volume(&r, "fair");
    assert!(saving >= 0.30, "{name}: saving {:.1} %", 100.0 * saving);
}

#[test]
fn square_gridshell_is_30_percent_lighter_than_the_fair_one() {
    check("square");
}

#[test]
fn l_shaped_gridshell_is_30_percent_lighter_than_the_fair_one() {
    check("l_shape");
}

#[test]
fn free_edge_gridshell_is_30_percent_lighter_than_the_fair_one() {
    check("free_edge");
}

/// A flat circular boundary: the fair surface is the flat plate, which carries nothing, so
/// the comparison is withheld and says why; the optimization still finds a dome from it.
#[test]
fn a_flat_boundary_withholds_the_comparison_and_still_gets_a_dome() {
    let dir = tmp("gridshell-flat");
    std::fs::create_dir_all(&dir).unwrap();
    let polygon: Vec<String> = (0..24)
        .map(|k| {
            let t = std::f64::consts::TAU * k as f64 / 24.0;
            format!("[{:.4}, {:.4}, 0]", 5.0 * t.cos(), 5.0 * t.sin())
        })
        .collect();
    let path = dir.join("flat.toml");
    std::fs::write(
        &path,
        format!(
            "polygon = [{}]\nsupport = [{}]\nedge = 0.6\nquad_edge = 1.2\npanel_kn_per_m2 = 1\n",
            polygon.join(", "),
            vec!["\"fixed\""; 24].join(", ")
        ),
    )
    .unwrap();
    let out = nervi(&[
        "gridshell",
        path.to_str().unwrap(),
        "--out-dir",
        dir.to_str().unwrap(),
    ]);
    assert_success(&out);
    let r = json(&dir.join("report.json"));
    assert!(r["volume_saving_pct"].is_null(), "{r}");
    let why = r["comparison_withheld"].as_str().unwrap();
    assert!(why.contains("fair") && why.contains("flat"), "{why}");
    assert!(
        r["optimized"]["criteria_met_at_step"].as_u64().is_some(),
        "{r}"
    );
    let obj = std::fs::read_to_string(dir.join("optimized.obj")).unwrap();
    let crown = obj
        .lines()
        .filter(|l| l.starts_with("v "))
        .map(|l| l.split_whitespace().nth(3).unwrap().parse::<f64>().unwrap())
        .fold(f64::MIN, f64::max);
    assert!(crown > 1.0, "crown {crown}");
}

#[test]
fn bench_gridshell_prints_a_line_per_case_and_a_summary() {
    let out = nervi(&["bench", "gridshell"]);
    let lines = json_lines(&out);
    assert_eq!(lines.len(), 4);
    assert_eq!(lines[3]["summary"], true);
    assert!(
        lines[3]["worst_saving_pct"].as_f64().unwrap() >= 30.0,
        "{}",
        lines[3]
    );
    for l in &lines[..3] {
        assert!(l["vertices"].as_u64().unwrap() > 1000, "{l}");
        assert!(l["optimization_seconds"].as_f64().unwrap() > 0.0, "{l}");
        assert!(
            l["optimized"]["criteria_met_at_step"].as_u64().is_some(),
            "{l}"
        );
    }
}
