//! The metrics table and JSON summary of a solve, and the equilibrium's CSV files.

use nervi_core::mesh::PolyMesh;
use nervi_core::prelude::*;
use nervi_equilibrium::EquilibriumOutputs;
use serde_json::{Map, Value, json};
use std::fmt::Write;

/// A progress bar over `steps` solver steps, `label` before it (drawn on a terminal only:
/// indicatif hides itself otherwise).
pub fn step_bar(steps: usize, label: &str) -> Result<indicatif::ProgressBar, String> {
    let bar = indicatif::ProgressBar::new(steps as u64);
    let template = format!("{label}{{bar:30}} {{pos}}/{{len}} steps  {{msg}}");
    bar.set_style(indicatif::ProgressStyle::with_template(&template).map_err(|e| e.to_string())?);
    Ok(bar)
}

/// Mean equilibrium error at which the thesis calls a post-optimization successful (§4.5).
pub const EQUILIBRIUM_TARGET_PCT: f64 = 1.0;

/// `nervi constraints --json`: every registered term.
pub fn constraints_json(registry: &nervi_core::solver::TermRegistry) -> Value {
    Value::Array(
        registry
            .entries()
            .iter()
            .map(|e| {
                json!({
                    "name": e.name,
                    "kind": e.kind_name(),
                    "default_weight": e.default_weight,
                    "scene_keys": e.scene_keys,
                    "metrics": e.metrics,
                    "description": e.description,
                })
            })
            .collect(),
    )
}

/// `nervi constraints`: one block per registered term.
pub fn constraints_table(registry: &nervi_core::solver::TermRegistry) -> String {
    let mut s = String::new();
    for e in registry.entries() {
        let _ = writeln!(
            s,
            "{:<12} {:<21} default weight {}\n    {}",
            e.name,
            e.kind_name(),
            e.default_weight,
            e.description
        );
        if !e.scene_keys.is_empty() {
            let _ = writeln!(s, "    [{}] {}", e.name, e.scene_keys.join(", "));
        }
        if !e.metrics.is_empty() {
            let _ = writeln!(s, "    metrics: {}", e.metrics.join(", "));
        }
    }
    s
}

/// The JSON object written by `nervi solve --json`.
pub fn solve_json(stats: &SolverStats, metrics: &Metrics, seconds: f64) -> Value {
    let mut o = Map::new();
    o.insert("iterations".into(), json!(stats.iterations));
    o.insert("converged".into(), json!(stats.converged));
    o.insert("seconds".into(), json!(seconds));
    o.insert("variables".into(), json!(stats.variables));
    o.insert("rows".into(), json!(stats.rows));
    o.insert("normal_nnz".into(), json!(stats.normal_nnz));
    o.insert("factor_nnz".into(), json!(stats.factor_nnz));
    o.insert("factor_flops".into(), json!(stats.factor_flops));
    o.insert("epsilon".into(), json!(stats.epsilon));
    o.insert("factorizations".into(), json!(stats.factorizations));
    o.insert("merit".into(), json!(stats.merit));
    o.insert("trials".into(), json!(stats.trials));
    o.insert("rejected_trials".into(), json!(stats.rejected_trials));
    o.insert("last_step_size".into(), json!(stats.step_size));
    for m in &metrics.0 {
        o.insert(m.key.clone(), json!(m.value));
    }
    let terms: Vec<Value> = stats
        .terms
        .iter()
        .map(|t| json!({"name": t.name, "rows": t.rows, "rms": t.rms, "max": t.max}))
        .collect();
    o.insert("residuals".into(), Value::Array(terms));
    Value::Object(o)
}

/// The `history` array of `--json`: per step the merit before and after, ε, every trial
/// (ε, merit, predicted decrease, accepted), the step size, the RMS residual per term and the
/// metrics at the new point (`metrics[k]` after step k + 1; the stats keep the last
/// `HISTORY_CAPACITY` steps).
pub fn history_json(stats: &SolverStats, metrics: &[Metrics]) -> Value {
    let steps: Vec<Value> = stats
        .history
        .iter()
        .map(|h| {
            let trials: Vec<Value> = h
                .trials
                .iter()
                .map(|t| {
                    json!({
                        "epsilon": t.epsilon,
                        "merit": finite_or_null(t.merit),
                        "predicted_decrease": t.predicted_decrease,
                        "clipped": t.clipped,
                        "accepted": t.accepted,
                    })
                })
                .collect();
            let rms: Map<String, Value> = stats
                .terms
                .iter()
                .zip(&h.term_rms)
                .map(|(t, r)| (t.name.to_string(), json!(r)))
                .collect();
            let mut o = json!({
                "step": h.iteration,
                "merit_before": h.merit_before,
                "merit": h.merit,
                "epsilon": h.epsilon,
                "accepted": h.accepted(),
                "trials": trials,
                "step_size": h.step_size,
                "rms": rms,
            });
            if let Some(m) = h.iteration.checked_sub(1).and_then(|k| metrics.get(k)) {
                o["metrics"] =
                    m.0.iter()
                        .map(|m| (m.key.clone(), json!(m.value)))
                        .collect();
            }
            o
        })
        .collect();
    Value::Array(steps)
}

fn finite_or_null(v: f64) -> Value {
    if v.is_finite() { json!(v) } else { Value::Null }
}

/// A plain-text table of the metrics, grouped by the constraint that reports them.
pub fn metrics_table(stats: &SolverStats, metrics: &Metrics) -> String {
    let mut s = String::new();
    s.push_str(&format!(
        "{:<12} {:<32} {:>14}\n",
        "constraint", "metric", "value"
    ));
    for m in &metrics.0 {
        s.push_str(&format!(
            "{:<12} {:<32} {:>11.4} {}\n",
            m.source, m.label, m.value, m.unit
        ));
    }
    s.push_str(&format!(
        "{} iterations, {}; {} unknowns, {} rows; ε = {:e}\n",
        stats.iterations,
        if stats.converged {
            "converged"
        } else {
            "not converged"
        },
        stats.variables,
        stats.rows,
        stats.epsilon
    ));
    s
}

/// `--forces`: a header, then one line per mesh edge `i,j,force_density,axial_force_kN,length_m`
/// (0-based vertex indices, force density in kN/m, + compression).
pub fn forces_csv(mesh: &PolyMesh, o: &EquilibriumOutputs) -> String {
    let mut s = String::from("i,j,force_density,axial_force_kN,length_m\n");
    for (e, [i, j]) in mesh.edges().enumerate() {
        let (w, f, l) = (o.force_densities[e], o.axial_forces[e], o.lengths[e]);
        let _ = writeln!(s, "{i},{j},{w},{f},{l}");
    }
    s
}

/// `--reactions`: a header, then `vertex,rx_kN,ry_kN,rz_kN` per supported vertex (the force
/// the support exerts on the structure; rz > 0 holds it up).
pub fn reactions_csv(o: &EquilibriumOutputs) -> String {
    let mut s = String::from("vertex,rx_kN,ry_kN,rz_kN\n");
    for (v, r) in &o.reactions {
        let _ = writeln!(s, "{v},{},{},{}", r.x, r.y, r.z);
    }
    s
}

/// `--residuals`: a header, then `vertex,rx_kN,ry_kN,rz_kN,residual_pct` per free vertex: the
/// unbalanced force Σⱼ wᵢⱼ(vᵢ − vⱼ) + pᵢ and its size relative to the mean vertex load.
pub fn residuals_csv(o: &EquilibriumOutputs) -> String {
    let mut s = String::from("vertex,rx_kN,ry_kN,rz_kN,residual_pct\n");
    for (v, r) in o.residuals.iter().enumerate() {
        if o.free[v] {
            let _ = writeln!(s, "{v},{},{},{},{}", r.x, r.y, r.z, o.residual_pct(v));
        }
    }
    s
}

/// The worst free vertices, for the JSON report.
pub fn worst_vertices_json(o: &EquilibriumOutputs, k: usize) -> Value {
    let list: Vec<Value> = o
        .worst_vertices(k)
        .into_iter()
        .map(|(v, kn, pct)| json!({"vertex": v, "residual_kN": kn, "residual_pct": pct}))
        .collect();
    Value::Array(list)
}

/// When the mean equilibrium error misses the target: a few lines naming the worst vertices.
pub fn infeasibility_report(o: &EquilibriumOutputs) -> Option<String> {
    if o.equilibrium_mean_pct < EQUILIBRIUM_TARGET_PCT {
        return None;
    }
    let mut s = format!(
        "equilibrium not reached: mean error {:.3} % (target < {EQUILIBRIUM_TARGET_PCT} %), max {:.3} % \
         of the mean vertex load {:.4} kN; worst free vertices:\n",
        o.equilibrium_mean_pct, o.equilibrium_max_pct, o.mean_vertex_load_kn
    );
    for (v, kn, pct) in o.worst_vertices(5) {
        let _ = writeln!(s, "  vertex {v:>6}: {kn:.4} kN unbalanced ({pct:.2} %)");
    }
    s.push_str("  (--residuals FILE lists every free vertex)\n");
    Some(s)
}
