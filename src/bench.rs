//! `nervi bench gp`: per-step timings of the guided projection on the noisy quad dome (with
//! `equilibrium`, under the scene loader's default loads, see `Scene::from_mesh`).
//! `nervi bench align`: per-step timings of the stress–curvature alignment.
//! `nervi bench curvature`: the total-absolute-curvature target at table 6.1's size.

use crate::scene::Scene;
use nervi_core::mesh::primitives::noisy_quad_dome;
use nervi_core::prelude::*;
use nervi_core::solver::{Ordering, SolverStates, step_design};
use serde_json::{Value, json};

pub struct GpBench {
    pub grid: usize,
    pub iterations: usize,
    pub constraints: Vec<(String, f64)>,
    pub ordering: Ordering,
}

/// Runs the benchmark; `line` receives one JSON object per step, then a summary object.
pub fn run_gp(b: &GpBench, mut line: impl FnMut(Value)) -> Result<(), String> {
    let data = noisy_quad_dome(b.grid, 20.0, 1);
    let mut scene = Scene::from_mesh("bench", data, b.constraints.clone())?;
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
            "trials": r.trials,
            "max_residual": r.max_residual,
            "step_size": r.step_size,
            "variables": s.variables,
            "rows": s.rows,
            "normal_nnz": s.normal_nnz,
            "factor_nnz": s.factor_nnz,
            "factor_flops": s.factor_flops,
        }));
        steps.push(t);
    }
    let factor_ms = factorization_ms(world, e);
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
        "ordering": format!("{:?}", b.ordering),
        "variables": s.variables,
        "rows": s.rows,
        "normal_nnz": s.normal_nnz,
        "factor_nnz": s.factor_nnz,
        "factor_flops": s.factor_flops,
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

/// The robustness table of `nervi bench gp --table`: the noisy domes of every size, noise and
/// load pair, boundary fixed, planarity + equilibrium + fairness at their default weights.
pub struct GpTable {
    pub sizes: Vec<usize>,
    /// Noise amplitudes as fractions of the cell size.
    pub noise: Vec<f64>,
    /// (self-weight kN/m, area load kN/m²) pairs.
    pub loads: Vec<(f64, f64)>,
    pub ordering: Ordering,
}

impl Default for GpTable {
    fn default() -> Self {
        Self {
            sizes: vec![10, 20, 40, 70, 100],
            noise: vec![0.05, 0.1, 0.2],
            loads: vec![(0.1, 1.0), (0.5, 1.5)],
            ordering: Ordering::Amd,
        }
    }
}

/// Steps allowed to reach the thesis criteria (issue targets): 10 up to 40×40, 20 above.
pub fn step_budget(size: usize) -> usize {
    if size <= 40 { 10 } else { 20 }
}

/// Planarity criterion of the thesis (§4.5): max planarity error below 2 %.
pub const PLANARITY_TARGET_PCT: f64 = 2.0;

/// One row of the table.
pub fn run_case(
    size: usize,
    noise: f64,
    (self_weight, area): (f64, f64),
    ordering: Ordering,
) -> Result<Value, String> {
    let data = nervi_core::mesh::primitives::noisy_dome(size, 20.0, noise, 1);
    let constraints = crate::scene::parse_constraint_list("planarity,equilibrium,fairness", None)?;
    let mut scene = Scene::from_mesh("bench", data, constraints)?;
    scene.loads.self_weight_kn_per_m = self_weight;
    scene.loads.area_kn_per_m2 = area;
    scene.settings.ordering = ordering;
    let mut app = crate::headless_app();
    let world = app.world_mut();
    let e = scene.spawn(world);
    let budget = step_budget(size);
    let start = std::time::Instant::now();
    let (mut met_at, mut monotone, mut last_merit) = (None, true, f64::INFINITY);
    let (mut planarity, mut equilibrium) = (f64::NAN, f64::NAN);
    for k in 1..=budget {
        let r = step_design(world, e).map_err(|e| e.to_string())?;
        // Merit of the design before this step (with this step's weights) against the merit
        // the last accepted step left: the energies only fade, so it must not be larger.
        if r.merit_before > last_merit * (1.0 + 1e-12) || r.merit > r.merit_before {
            monotone = false;
        }
        last_merit = r.merit;
        let m = world.get::<Metrics>(e).unwrap();
        planarity = m.get("planarity_max_pct").unwrap_or(f64::NAN);
        equilibrium = m.get("equilibrium_mean_pct").unwrap_or(f64::NAN);
        if met_at.is_none()
            && planarity < PLANARITY_TARGET_PCT
            && equilibrium < crate::report::EQUILIBRIUM_TARGET_PCT
        {
            met_at = Some(k);
        }
        if r.converged {
            break;
        }
    }
    let seconds = start.elapsed().as_secs_f64();
    let s = world.get::<SolverStats>(e).unwrap();
    Ok(json!({
        "size": size,
        "noise": noise,
        "self_weight_kn_per_m": self_weight,
        "area_kn_per_m2": area,
        "budget": budget,
        "steps_to_criteria": met_at,
        "met": met_at.is_some(),
        "steps": s.iterations,
        "planarity_max_pct": planarity,
        "equilibrium_mean_pct": equilibrium,
        "merit": s.merit,
        "merit_monotone": monotone,
        "trials": s.trials,
        "rejected_trials": s.rejected_trials,
        "factorizations": s.factorizations,
        "variables": s.variables,
        "factor_nnz": s.factor_nnz,
        "factor_flops": s.factor_flops,
        "seconds": seconds,
    }))
}

/// Runs the table; `line` receives one JSON object per case, then a summary.
pub fn run_table(t: &GpTable, mut line: impl FnMut(Value)) -> Result<(), String> {
    let (mut cases, mut met, mut monotone) = (0, 0, 0);
    for &size in &t.sizes {
        for &noise in &t.noise {
            for &loads in &t.loads {
                let row = run_case(size, noise, loads, t.ordering)?;
                cases += 1;
                met += row["met"].as_bool().unwrap_or(false) as usize;
                monotone += row["merit_monotone"].as_bool().unwrap_or(false) as usize;
                line(row);
            }
        }
    }
    line(json!({"summary": true, "cases": cases, "met": met, "merit_monotone": monotone}));
    Ok(())
}

/// The plan of [`run_align`]'s dome.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AlignPlan {
    /// A disk of radius 10 m: `rings` rings of 3·`rings` vertices (26 rings: 2,029 vertices),
    /// long thin cells near the centre.
    Disk { rings: usize },
    /// A 20 m square of `cells` × `cells` cells split into triangles (44: 2,025 vertices).
    Square { cells: usize },
}

/// Stress–curvature alignment steps on an elliptic dome over an [`AlignPlan`], boundary
/// fixed, default loads, equilibrium + alignment + closeness + fairness. One JSON line per
/// step, then a summary with the mean step time after the first (which includes the symbolic
/// analysis). `backtrack`: the setting (`None`: the alignment's default, on).
pub fn run_align(
    plan: AlignPlan,
    iterations: usize,
    ordering: Ordering,
    backtrack: Option<bool>,
    mut line: impl FnMut(Value),
) -> Result<(), String> {
    use nervi_core::mesh::primitives::{disk, quad_grid, triangulate_quads};
    use nervi_core::solver::Constraint;
    let mut data = match plan {
        AlignPlan::Disk { rings } if rings >= 2 => disk(10.0, rings, 3 * rings),
        AlignPlan::Square { cells } if cells >= 2 => {
            triangulate_quads(&quad_grid(cells, cells, 20.0, 20.0))
        }
        AlignPlan::Disk { .. } => return Err("--rings must be at least 2".into()),
        AlignPlan::Square { .. } => return Err("--cells must be at least 2".into()),
    };
    nervi_core::mesh::primitives::lift(&mut data, |x, y| {
        4.0 - 0.02 * x * x - 0.035 * y * y + 0.01 * x * y
    });
    let vertices = data.positions.len();
    let constraints =
        crate::scene::parse_constraint_list("equilibrium,alignment,closeness,fairness", None)?;
    let mut scene = Scene::from_mesh("bench", data, constraints)?;
    scene.settings.ordering = ordering;
    scene.settings.backtrack = backtrack;
    let mut app = crate::headless_app();
    let world = app.world_mut();
    let e = scene.spawn(world);
    let mut steps = Vec::new();
    let mut first = None;
    for k in 0..iterations {
        let r = step_design(world, e).map_err(|e| e.to_string())?;
        let m = world.get::<Metrics>(e).unwrap();
        let mean = m.get("alignment_mean_deg").unwrap_or(f64::NAN);
        first.get_or_insert(mean);
        let t = r.timings;
        // Each trial's merit over the step's start, and its ε: why a step took more than one
        // factorization (null: clipped to the trust radius, no merit evaluated).
        let record = world.get::<SolverStats>(e).and_then(|s| s.history.back());
        let trial_ratios: Vec<Value> = record.map_or(Vec::new(), |h| {
            h.trials
                .iter()
                .map(|t| {
                    let ratio = t.merit / h.merit_before;
                    json!([ratio.is_finite().then_some(ratio), t.epsilon])
                })
                .collect()
        });
        line(json!({
            "step": k + 1,
            "step_ms": t.step_ms,
            "rows_ms": t.rows_ms,
            "assembly_ms": t.assembly_ms,
            "factor_ms": t.factor_ms,
            "solve_ms": t.solve_ms,
            "metrics_ms": t.metrics_ms,
            "trials": r.trials,
            "trial_merit_ratios_and_epsilon": trial_ratios,
            "alignment_mean_deg": mean,
            "equilibrium_mean_pct": m.get("equilibrium_mean_pct"),
        }));
        steps.push(r.timings.step_ms);
    }
    let steady = &steps[steps.len().min(1)..];
    let factorization_ms = factorization_ms(world, e);
    let s = world.get::<SolverStats>(e).unwrap();
    let m = world.get::<Metrics>(e).unwrap();
    let mut summary = system_summary(vertices, ordering, s, &steps, steady);
    summary.extend(json_object(json!({
        "plan": format!("{plan:?}"),
        "backtrack": backtrack.unwrap_or(nervi_alignment::Alignment::BACKTRACK),
        "factorization_ms": factorization_ms,
        "alignment_mean_deg_after_step_1": first,
        "alignment_mean_deg": m.get("alignment_mean_deg"),
        "alignment_p95_deg": m.get("alignment_p95_deg"),
        "equilibrium_mean_pct": m.get("equilibrium_mean_pct"),
        "max_displacement_pct_of_span": m.get("max_displacement_pct_of_span"),
    })));
    line(Value::Object(summary));
    Ok(())
}

/// Over repeated runs' summaries: the minimum, median and maximum of their mean step and
/// factorization times (a median over whole runs, as the machine's speed drifts between them).
pub fn repeat_summary(summaries: &[Value]) -> Value {
    let spread = |key: &str| {
        let mut v: Vec<f64> = summaries.iter().filter_map(|s| s[key].as_f64()).collect();
        v.sort_by(f64::total_cmp);
        match (v.first(), v.last()) {
            (Some(&min), Some(&max)) => json!({"min": min, "median": v[v.len() / 2], "max": max}),
            _ => Value::Null,
        }
    };
    json!({
        "repeats": summaries.len(),
        "mean_step_ms": spread("mean_step_ms"),
        "factorization_ms": spread("factorization_ms"),
    })
}

/// The floor of a step: one numeric factorization of the design's last normal matrix, timed
/// alone (median of 5).
fn factorization_ms(world: &mut bevy_ecs::world::World, e: bevy_ecs::entity::Entity) -> f64 {
    let mut states = world.resource_mut::<SolverStates>();
    let Some(gp) = states.0.get_mut(&e) else {
        return f64::NAN;
    };
    let mut times: Vec<f64> = (0..5).filter_map(|_| gp.time_factorization()).collect();
    times.sort_by(f64::total_cmp);
    times.get(times.len() / 2).copied().unwrap_or(f64::NAN)
}

/// The summary fields the alignment and curvature benches share: the system's size, the
/// first step and the mean of the `mean_over` steps (ms).
fn system_summary(
    vertices: usize,
    ordering: Ordering,
    s: &SolverStats,
    steps: &[f64],
    mean_over: &[f64],
) -> serde_json::Map<String, Value> {
    json_object(json!({
        "summary": true,
        "vertices": vertices,
        "ordering": format!("{ordering:?}"),
        "variables": s.variables,
        "rows": s.rows,
        "factor_nnz": s.factor_nnz,
        "factor_flops": s.factor_flops,
        "factorizations": s.factorizations,
        "steps": steps.len(),
        "first_step_ms": steps.first(),
        "mean_step_ms": mean_over.iter().sum::<f64>() / mean_over.len().max(1) as f64,
    }))
}

fn json_object(v: Value) -> serde_json::Map<String, Value> {
    match v {
        Value::Object(m) => m,
        _ => unreachable!("json! of an object literal"),
    }
}

/// `nervi bench curvature`: total absolute curvature minimization (thesis §6.5) of the bumpy
/// saddle of `smooth_saddle.toml` (bumps vanishing on the boundary) over a 16 m square on
/// N × N cells triangulated (N = 52: 2,809 vertices, table 6.1's
/// 2,784-vertex size), boundary fixed, `absolute_curvature` + `fairness`. One JSON line per
/// step, then a summary with the total seconds.
pub fn run_curvature(
    grid: usize,
    iterations: usize,
    ordering: Ordering,
    mut line: impl FnMut(Value),
) -> Result<(), String> {
    use nervi_core::mesh::primitives::{quad_grid, triangulate_quads};
    use std::f64::consts::PI;
    if grid < 2 || iterations == 0 {
        return Err("--grid must be at least 2 and --iterations positive".into());
    }
    let mut data = triangulate_quads(&quad_grid(grid, grid, 16.0, 16.0));
    for p in &mut data.positions {
        let (x, y) = (p.x, p.y);
        p.z = 0.02 * (x * x - y * y)
            + 0.3 * (PI * (x + 8.0) / 4.0).sin() * (PI * (y + 8.0) / 4.0).sin();
    }
    let vertices = data.positions.len();
    let constraints = crate::scene::parse_constraint_list("absolute_curvature,fairness", None)?;
    let mut scene = Scene::from_mesh("bench", data, constraints)?;
    scene.settings.max_iterations = iterations;
    scene.settings.ordering = ordering;
    let mut app = crate::headless_app();
    let world = app.world_mut();
    let e = scene.spawn(world);
    let start = std::time::Instant::now();
    let mut steps = Vec::new();
    for k in 0..iterations {
        let r = step_design(world, e).map_err(|e| e.to_string())?;
        let m = world.get::<Metrics>(e).unwrap();
        line(json!({
            "step": k + 1,
            "step_ms": r.timings.step_ms,
            "rows_ms": r.timings.rows_ms,
            "assembly_ms": r.timings.assembly_ms,
            "factor_ms": r.timings.factor_ms,
            "symbolic_ms": r.timings.symbolic_ms,
            "trials": r.trials,
            "total_absolute_curvature": m.get("total_absolute_curvature"),
        }));
        steps.push(r.timings.step_ms);
    }
    let seconds = start.elapsed().as_secs_f64();
    let s = world.get::<SolverStats>(e).unwrap();
    let m = world.get::<Metrics>(e).unwrap();
    let mut summary = system_summary(vertices, ordering, s, &steps, &steps);
    summary.extend(json_object(json!({
        "seconds": seconds,
        "total_absolute_curvature_initial": m.get("total_absolute_curvature_initial"),
        "total_absolute_curvature": m.get("total_absolute_curvature"),
        "mesh_energy": m.get("mesh_energy"),
        "saddle_vertices": m.get("saddle_vertices"),
        "good_saddles_pct": m.get("good_saddles_pct"),
    })));
    line(Value::Object(summary));
    Ok(())
}

/// `nervi bench analysis`: the frame analysis of an N × N quad dome (N = 100: 10,201 vertices,
/// 20,200 members, rigid joints, boundary pinned, 1.5 kN/m² plus the sections' weight), and
/// optionally its fully stressed sizing. One JSON line with the timings (ms) and sizes.
pub fn run_analysis(grid: usize, size: bool, mut line: impl FnMut(Value)) -> Result<(), String> {
    use nervi_analysis::{FrameAnalysis, FrameSettings, Sizing};
    let (data, supports, loads) = loaded_quad_dome(grid, 0.5);
    let settings = FrameAnalysis {
        frame: FrameSettings::default(),
        sizing: size.then(Sizing::default),
    };
    let t = std::time::Instant::now();
    let r = nervi_analysis::run(
        &data.mesh,
        &data.positions,
        Some(&supports),
        Some(&loads),
        None,
        &settings,
    )?;
    let total_ms = t.elapsed().as_secs_f64() * 1e3;
    let s = &r.solution;
    line(json!({
        "grid": grid,
        "vertices": data.mesh.n_vertices(),
        "members": r.model.members.len(),
        "free_dofs": s.free_dofs,
        "factor_nnz": s.factor_nnz,
        "sizing": size,
        "sizing_iterations": r.sizing.as_ref().map(|z| z.iterations),
        "total_ms": total_ms,
        "last_analysis_ms": {
            "symbolic": s.timings.symbolic_ms,
            "assembly": s.timings.assembly_ms,
            "factor": s.timings.factor_ms,
            "solve": s.timings.solve_ms,
            "total_without_symbolic": s.timings.total_ms,
        },
        "axial_work_ratio": s.axial_work_ratio,
        "max_utilization": s.max_utilization,
        "energy_balance_rel": (s.strain_energy - s.external_work).abs() / s.strain_energy,
    }));
    Ok(())
}

/// An N × N quad dome of `edge` m cells (rise a fifth of the span), boundary fixed, 1.5 kN/m².
fn loaded_quad_dome(
    grid: usize,
    edge: f64,
) -> (
    nervi_core::mesh::MeshData,
    nervi_core::schema::Supports,
    nervi_core::schema::Loads,
) {
    use nervi_core::mesh::primitives::{dome_height, lift, quad_grid};
    use nervi_core::schema::{Loads, Support, Supports};
    let span = edge * grid as f64;
    let mut data = quad_grid(grid, grid, span, span);
    lift(&mut data, dome_height(span, span, 0.2 * span));
    let supports = Supports::boundary(&data.mesh, Support::Fixed);
    let loads = Loads {
        area_kn_per_m2: 1.5,
        ..Default::default()
    };
    (data, supports, loads)
}

/// `nervi bench export`: the built gridshell of an N × N quad dome (N = 100: 10,000 faces,
/// 20,200 members) written as GLB. The member forces come from the frame analysis (timed on
/// its own); `export_ms` is node axes + build + glTF + writing the file.
pub fn run_export(grid: usize, mut line: impl FnMut(Value)) -> Result<(), String> {
    use nervi_analysis::FrameAnalysis;
    use nervi_build::{BuildSettings, NodeAxisSettings, build, optimize_node_axes};
    use std::time::Instant;
    let (data, supports, loads) = loaded_quad_dome(grid, 1.5);
    let t = Instant::now();
    let r = nervi_analysis::run(
        &data.mesh,
        &data.positions,
        Some(&supports),
        Some(&loads),
        None,
        &FrameAnalysis::default(),
    )?;
    let forces: Vec<f64> = r.solution.members.iter().map(|m| m.n).collect();
    let forces_ms = t.elapsed().as_secs_f64() * 1e3;
    let ms = |t: Instant| t.elapsed().as_secs_f64() * 1e3;
    let t0 = Instant::now();
    let axes = optimize_node_axes(&data, NodeAxisSettings::default(), 30)?;
    let axes_ms = ms(t0);
    let t = Instant::now();
    let g = build(
        &data.mesh,
        &data.positions,
        &axes.axes,
        Some(&forces),
        Some(&supports),
        &BuildSettings::default(),
    )?;
    let build_ms = ms(t);
    let t = Instant::now();
    let info = nervi_gltf::ExportInfo {
        name: "bench".into(),
        extras: json!({}),
    };
    let bytes = nervi_gltf::glb(&g, &info)?;
    let gltf_ms = ms(t);
    let t = Instant::now();
    let path = std::env::temp_dir().join(format!("nervi-bench-export-{}.glb", std::process::id()));
    std::fs::write(&path, &bytes).map_err(|e| format!("{}: {e}", path.display()))?;
    let write_ms = ms(t);
    let _ = std::fs::remove_file(&path);
    line(json!({
        "grid": grid,
        "faces": data.mesh.n_faces(),
        "members": g.members.len(),
        "glb_bytes": bytes.len(),
        "forces_ms": forces_ms,
        "node_axes_ms": axes_ms,
        "node_axis_steps": axes.iterations,
        "torsion_before_max_deg": axes.torsion_before_max_deg,
        "torsion_max_deg": axes.torsion_max_deg,
        "build_ms": build_ms,
        "gltf_ms": gltf_ms,
        "write_ms": write_ms,
        "export_ms": ms(t0),
        "steel_mass_t": g.steel_mass_kg / 1000.0,
    }));
    Ok(())
}

/// A bundled asset folder: the one of the checkout it runs in, else the one it was built in.
pub fn assets_dir(relative: &str) -> Result<std::path::PathBuf, String> {
    [
        std::path::PathBuf::from(relative),
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(relative),
    ]
    .into_iter()
    .find(|d| d.is_dir())
    .ok_or_else(|| format!("{relative} not found: run from the Nervi checkout"))
}

/// `nervi bench gridshell`: one JSON line per bundled gridshell case (assets/gridshell): the
/// optimization's size and seconds, both quad gridshells' criteria and steel volumes, the
/// saving; then a summary.
pub fn run_gridshell(
    post: crate::gridshell_cmd::PostSettings,
    mut line: impl FnMut(Value),
) -> Result<(), String> {
    let dir = assets_dir("assets/gridshell")?;
    let out = std::env::temp_dir().join(format!("nervi-bench-gridshell-{}", std::process::id()));
    let mut total = 0.0;
    let mut worst_saving = f64::INFINITY;
    for name in crate::gridshell_cmd::CASES {
        let case = crate::gridshell_cmd::read_case(&dir.join(format!("{name}.toml")))?;
        let r = crate::gridshell_cmd::run(&case, &out.join(name), post)
            .map_err(|e| format!("{name}: {e}"))?;
        total += r["seconds"].as_f64().unwrap_or(0.0);
        worst_saving = worst_saving.min(r["volume_saving_pct"].as_f64().unwrap_or(f64::NAN));
        line(json!({
            "case": name,
            "vertices": r["triangulation"]["vertices"],
            "variables": r["optimization"]["variables"],
            "constraints": r["optimization"]["constraints"],
            "optimization_seconds": r["optimization"]["seconds"],
            "stress_integral_knm": r["optimization"]["stress_integral_knm"],
            "optimized": {
                "volume_m3": r["optimized"]["volume_m3"],
                "planarity_max_pct": r["optimized"]["planarity_max_pct"],
                "equilibrium_mean_pct": r["optimized"]["equilibrium_mean_pct"],
                "criteria_met_at_step": r["optimized"]["criteria_met_at_step"],
            },
            "fair": {
                "volume_m3": r["fair"]["volume_m3"],
                "planarity_max_pct": r["fair"]["planarity_max_pct"],
                "equilibrium_mean_pct": r["fair"]["equilibrium_mean_pct"],
                "criteria_met_at_step": r["fair"]["criteria_met_at_step"],
            },
            "volume_saving_pct": r["volume_saving_pct"],
            "seconds": r["seconds"],
        }));
    }
    let _ = std::fs::remove_dir_all(&out);
    line(
        json!({"summary": true, "cases": crate::gridshell_cmd::CASES.len(), "worst_saving_pct": worst_saving, "total_seconds": total}),
    );
    Ok(())
}

/// The bundled Michell cases with their optima (derived in `nervi_targets::michell::tests`;
/// `None`: no closed form claimed).
pub const MICHELL_CASES: [(&str, Option<f64>); 5] = [
    ("diamond_cross", Some(4.0)),
    ("square_shear", Some(4.0 * std::f64::consts::SQRT_2)),
    ("pure_bending", Some(8.0)),
    ("three_point", None),
    ("l_cantilever", None),
];

/// `nervi bench michell`: one JSON line per bundled case (volume, its excess over the optimum,
/// residual, sizes, seconds per step), then a summary with the total seconds.
pub fn run_michell(edge: Option<f64>, mut line: impl FnMut(Value)) -> Result<(), String> {
    use nervi_targets::michell::run;
    let dir = assets_dir("assets/michell")?;
    let mut total = 0.0;
    for (name, optimum) in MICHELL_CASES {
        let case = crate::michell_cmd::read_case(&dir.join(format!("{name}.toml")), edge)?;
        let r = run(&case, &|_| {}).map_err(|e| format!("{name}: {e}"))?;
        let mut row = crate::michell_cmd::report(&case, &r);
        let v = r.truss.volume(case.sigma);
        row["case"] = json!(name);
        row["optimum"] = json!(optimum);
        row["excess_pct"] = json!(optimum.map(|o| 100.0 * (v / o - 1.0)));
        total += r.seconds.iter().sum::<f64>();
        line(row);
    }
    line(json!({"summary": true, "cases": MICHELL_CASES.len(), "total_seconds": total}));
    Ok(())
}
