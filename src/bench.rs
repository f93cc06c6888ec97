//! `nervi bench gp`: per-step timings of the guided projection on the noisy quad dome (with
//! `equilibrium`, under the scene loader's default loads, see `Scene::from_mesh`).

use crate::scene::Scene;
use nervi_core::mesh::primitives::noisy_quad_dome;
use nervi_core::prelude::*;
use nervi_core::solver::{Ordering, SolverStates, step_design};
use serde_json::{Value, json};

pub struct GpBench {
    pub grid: usize,
    pub iterations: usize,
    pub constraints: Vec<(String, f64)>,
    pub reuse: bool,
    pub ordering: Ordering,
}

/// Runs the benchmark; `line` receives one JSON object per step, then a summary object.
pub fn run_gp(b: &GpBench, mut line: impl FnMut(Value)) -> Result<(), String> {
    let data = noisy_quad_dome(b.grid, 20.0, 1);
    let mut scene = Scene::from_mesh("bench", data, b.constraints.clone())?;
    scene.settings.reuse_factorization = b.reuse;
    scene.settings.ordering = b.ordering;
    let mut app = crate::headless_app();
    let world = app.world_mut();
    let e = scene.spawn(world);
    let mut steps = Vec::new();
    for k in 0..b.iterations {
        let r = step_design(world, e).map_err(|e| e.to_string())?;
        let s = world.get::<SolverStats>(e).unwrap();
        let t = r.timings;
        line(json!({
            "step": k + 1,
            "rows_ms": t.rows_ms,
            "assembly_ms": t.assembly_ms,
            "symbolic_ms": t.symbolic_ms,
            "factor_ms": t.factor_ms,
            "solve_ms": t.solve_ms,
            "metrics_ms": t.metrics_ms,
            "step_ms": t.step_ms,
            "refactored": r.refactored,
            "cg_iterations": r.cg_iterations,
            "max_residual": r.max_residual,
            "step_size": r.step_size,
            "variables": s.variables,
            "rows": s.rows,
            "normal_nnz": s.normal_nnz,
            "factor_nnz": s.factor_nnz,
        }));
        steps.push(t);
    }
    // The floor: one numeric factorization of the last matrix, timed alone (median of 3).
    let mut factor = {
        let mut states = world.resource_mut::<SolverStates>();
        let gp = states.0.get_mut(&e).expect("stepped design has a state");
        (0..3)
            .filter_map(|_| gp.time_factorization())
            .collect::<Vec<_>>()
    };
    factor.sort_by(f64::total_cmp);
    let factor_ms = factor.get(1).copied().unwrap_or(f64::NAN);
    let n = steps.len().max(1) as f64;
    // Steady state excludes step 1 (symbolic analysis, first factorization).
    let steady: Vec<_> = steps.iter().skip(1).collect();
    let mean = |f: &dyn Fn(&nervi_core::solver::StepTimings) -> f64,
                v: &[&nervi_core::solver::StepTimings]| {
        v.iter().map(|t| f(t)).sum::<f64>() / v.len().max(1) as f64
    };
    let amortized = mean(&|t| t.step_ms, &steady);
    let refactored_steps: Vec<_> = steady
        .iter()
        .copied()
        .filter(|t| t.factor_ms > 0.0)
        .collect();
    let refactor_step = mean(&|t| t.step_ms, &refactored_steps);
    let s = world.get::<SolverStats>(e).unwrap();
    let m = world.get::<Metrics>(e).unwrap();
    line(json!({
        "summary": true,
        "grid": b.grid,
        "constraints": b.constraints.iter().map(|(c, _)| c.clone()).collect::<Vec<_>>(),
        "reuse_factorization": b.reuse,
        "ordering": format!("{:?}", b.ordering),
        "variables": s.variables,
        "rows": s.rows,
        "normal_nnz": s.normal_nnz,
        "factor_nnz": s.factor_nnz,
        "steps": steps.len(),
        "factorizations": s.factorizations,
        "first_step_ms": steps.first().map(|t| t.step_ms),
        "amortized_step_ms": amortized,
        "refactoring_step_ms": if refactored_steps.is_empty() { Value::Null } else { json!(refactor_step) },
        "numeric_factor_ms": factor_ms,
        // A refactoring step against its own numeric factorization (same matrix, same moment).
        "step_over_own_factor": if refactored_steps.is_empty() { Value::Null } else {
            json!(refactored_steps.iter().map(|t| t.step_ms / t.factor_ms).sum::<f64>() / refactored_steps.len() as f64)
        },
        "step_over_factor": refactor_step / factor_ms,
        "amortized_over_factor": amortized / factor_ms,
        "mean_rows_ms": mean(&|t| t.rows_ms, &steady),
        "mean_assembly_ms": mean(&|t| t.assembly_ms, &steady),
        "total_ms": steps.iter().map(|t| t.step_ms).sum::<f64>(),
        "mean_step_ms_all": steps.iter().map(|t| t.step_ms).sum::<f64>() / n,
        "planarity_max_pct": m.get("planarity_max_pct"),
        "equilibrium_mean_pct": m.get("equilibrium_mean_pct"),
    }));
    Ok(())
}
