//! The metrics table and JSON summary of a solve.

use nervi_core::prelude::*;
use serde_json::{Map, Value, json};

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
    o.insert("epsilon".into(), json!(stats.epsilon));
    o.insert("factorizations".into(), json!(stats.factorizations));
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
