//! End-to-end tests of the guided projection's step control on hard inputs: noisy domes reach
//! the thesis criteria (max planarity < 2 %, mean equilibrium < 1 %, §4.5) within their step
//! budget with a merit that never rises, and designs that cannot be balanced stay bounded and
//! are reported.

mod common;
use common::*;
use std::fmt::Write;

/// An (n+1)² grid OBJ over [−5, 5]² on the height `z(x, y)`, with the heights of the interior
/// vertices moved by `noise` (uniform in ±noise, deterministic).
fn grid_obj(n: usize, noise: f64, z: impl Fn(f64, f64) -> f64) -> String {
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut uniform = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    let mut s = String::new();
    for j in 0..=n {
        for i in 0..=n {
            let (x, y) = (
                -5.0 + 10.0 * i as f64 / n as f64,
                -5.0 + 10.0 * j as f64 / n as f64,
            );
            let inside = i > 0 && j > 0 && i < n && j < n;
            let dz = if inside { noise * uniform() } else { 0.0 };
            let _ = writeln!(s, "v {x} {y} {}", z(x, y) + dz);
        }
    }
    for j in 0..n {
        for i in 0..n {
            let a = j * (n + 1) + i + 1;
            let _ = writeln!(s, "f {a} {} {} {}", a + 1, a + n + 2, a + n + 1);
        }
    }
    s
}

fn write(name: &str, text: &str) -> std::path::PathBuf {
    let path = tmp(name);
    std::fs::write(&path, text).unwrap();
    path
}

/// The step of the `history` at which both criteria first hold, if any.
fn criteria_step(v: &serde_json::Value) -> Option<u64> {
    v["history"].as_array().unwrap().iter().find_map(|h| {
        let m = &h["metrics"];
        let ok = m["planarity_max_pct"].as_f64().unwrap() < 2.0
            && m["equilibrium_mean_pct"].as_f64().unwrap() < 1.0;
        ok.then(|| h["step"].as_u64().unwrap())
    })
}

/// Merit before each step ≤ merit after the step before, and every step ends no higher than it
/// started.
fn assert_merit_never_rises(v: &serde_json::Value) {
    let h = v["history"].as_array().unwrap();
    let mut last = f64::INFINITY;
    for s in h {
        let (before, after) = (
            s["merit_before"].as_f64().unwrap(),
            s["merit"].as_f64().unwrap(),
        );
        assert!(before <= last * (1.0 + 1e-12) && after <= before, "{s}");
        last = after;
    }
}

/// The issue's own example: the paraboloid z = 3(1 − (x² + y²)/50) on 40×40 cells of 0.25 m,
/// heights noisy by ±5 cm (a fifth of a cell), boundary fixed, planarity + equilibrium +
/// fairness under the default loads. Plain Gauss–Newton diverged here from step 2.
#[test]
fn noisy_paraboloid_40_reaches_the_criteria_within_ten_steps() {
    let obj = write(
        "paraboloid40.obj",
        &grid_obj(40, 0.05, |x, y| 3.0 * (1.0 - (x * x + y * y) / 50.0)),
    );
    let js = tmp("paraboloid40.json");
    let out = nervi(&[
        "solve",
        obj.to_str().unwrap(),
        "--constraints",
        "planarity,equilibrium,fairness",
        "--iterations",
        "10",
        "--json",
        js.to_str().unwrap(),
    ]);
    assert_success(&out);
    let v = json(&js);
    let step = criteria_step(&v);
    assert!(step.is_some_and(|s| s <= 10), "criteria at {step:?}: {v}");
    assert_merit_never_rises(&v);
    assert!(v["planarity_max_pct"].as_f64().unwrap() < 2.0);
    assert!(v["equilibrium_mean_pct"].as_f64().unwrap() < 1.0);
    // The initial fit is reported, and it was far from balanced (the noise).
    assert!(
        v["equilibrium_initial_fit_pct"].as_f64().unwrap() > 10.0,
        "{v}"
    );
    // Every step says what its trials did.
    let first = &v["history"][0];
    assert!(!first["trials"].as_array().unwrap().is_empty(), "{first}");
    assert!(first["epsilon"].as_f64().unwrap() > 0.0);
}

/// The benchmark family at 20×20 with noise of 20 % of a cell, under both load pairs: the
/// criteria within 10 steps, the merit never rising (the bench checks it step by step).
#[test]
fn bench_table_dome_20_with_20_percent_noise_meets_the_criteria() {
    let out = nervi(&["bench", "gp", "--table", "--sizes", "20", "--noise", "0.2"]);
    let lines = json_lines(&out);
    assert_eq!(lines.len(), 3, "two load pairs and the summary");
    for row in &lines[..2] {
        assert_eq!(row["size"], 20);
        assert!(
            row["steps_to_criteria"].as_u64().is_some_and(|s| s <= 10),
            "{row}"
        );
        assert!(row["planarity_max_pct"].as_f64().unwrap() < 2.0, "{row}");
        assert!(row["equilibrium_mean_pct"].as_f64().unwrap() < 1.0, "{row}");
        assert_eq!(row["merit_monotone"], true, "{row}");
    }
    assert_eq!(lines[2]["met"], 2);
}

/// A flat grid under vertical load (nothing can be balanced without a rise, and at w = 0 the
/// flat grid is a stationary point) and the hypar z = xy/5 gridded along its rulings (straight
/// grid lines carry no vertical load): both stay bounded, end with the "not reached" report,
/// and the merit never rises.
#[test]
fn designs_that_cannot_be_balanced_stay_bounded_and_are_reported() {
    for (name, z) in [
        ("flat", (|_, _| 0.0) as fn(f64, f64) -> f64),
        ("hypar", |x, y| x * y / 5.0),
    ] {
        let obj = write(&format!("{name}.obj"), &grid_obj(20, 0.0, z));
        let (js, res) = (
            tmp(&format!("{name}.json")),
            tmp(&format!("{name}.obj.out")),
        );
        let out = nervi(&[
            "solve",
            obj.to_str().unwrap(),
            "--constraints",
            "planarity,equilibrium,fairness",
            "--iterations",
            "20",
            "--json",
            js.to_str().unwrap(),
            "--out",
            res.to_str().unwrap(),
        ]);
        assert_success(&out);
        let table = String::from_utf8_lossy(&out.stdout);
        assert!(table.contains("equilibrium not reached"), "{name}: {table}");
        let v = json(&js);
        assert_merit_never_rises(&v);
        // Bounded: every vertex within the 10 m span of where it started.
        let text = std::fs::read_to_string(&res).unwrap();
        let moved = text
            .lines()
            .filter(|l| l.starts_with("v "))
            .zip(grid_obj(20, 0.0, z).lines())
            .map(|(a, b)| {
                let p = |l: &str| -> Vec<f64> {
                    l.split_whitespace()
                        .skip(1)
                        .map(|c| c.parse().unwrap())
                        .collect()
                };
                let (a, b) = (p(a), p(b));
                (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>().sqrt()
            })
            .fold(0.0, f64::max);
        assert!(moved.is_finite() && moved < 10.0, "{name}: moved {moved} m");
    }
}
