//! `nervi gridshell CASE.toml --out-dir DIR`: the material-minimizing gridshell workflow of
//! thesis §5.5.3 on a case (`nervi_targets::gridshell`), and the comparison of fig. 5.11.
//!
//! 1. The fairness-only surface through the case's boundary and handles ("mesh B"), then the
//!    optimization of z and φ from it (C1–C8, eq. 5.17).
//! 2. Both surfaces remeshed into quads: the optimized one along its principal stress
//!    directions, the fair one along its principal curvature directions (the usual choice for
//!    planar panels).
//! 3. Both post-optimized the same way (planarity, equilibrium, fairness, closeness;
//!    `pipeline_cmd::post_optimize`) under the case's panel load, and their fully stressed
//!    steel volumes Σ|f|ℓ/σ compared.
//!
//! Writes `fair.obj`, `optimized.obj`, `stress_directions.csv`, `remeshed_{optimized,fair}.obj`,
//! `post_{optimized,fair}.{toml,obj}`, `report.json` (also printed) and `report.png` (the
//! optimized surface and both gridshells in plan, and the convergence of every solve).

use crate::pipeline_cmd::{PostStage, post_optimize, write_mesh};
use crate::scene::LoadSpec;
use nervi_core::mesh::MeshData;
use nervi_core::prelude::*;
use nervi_remesh::{Guide, RemeshSettings};
use nervi_targets::gridshell::{self, GridshellCase, OptimalSurface};
use serde_json::{Value, json};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(clap::Args)]
pub struct GridshellArgs {
    /// The case: polygon with heights, per-side support, loads, handles.
    pub case: PathBuf,
    /// Directory for the outputs (created).
    #[arg(long)]
    pub out_dir: PathBuf,
    #[command(flatten)]
    pub post: PostSettings,
}

/// How both quad gridshells are post-optimized.
#[derive(clap::Args, Debug, Clone, Copy)]
pub struct PostSettings {
    /// Post-optimization steps per quad mesh.
    #[arg(long = "post-iterations", default_value_t = POST_ITERATIONS)]
    pub iterations: usize,
    /// Weight of closeness to each gridshell's own surface in the post-optimization.
    #[arg(long, default_value_t = CLOSENESS)]
    pub closeness: f64,
}

impl Default for PostSettings {
    fn default() -> Self {
        Self {
            iterations: POST_ITERATIONS,
            closeness: CLOSENESS,
        }
    }
}

/// Post-optimization steps per quad gridshell by default: the bundled cases meet the
/// criteria at steps 7–33 (the L's re-entrant corner is the slowest).
pub const POST_ITERATIONS: usize = 60;

/// Closeness weight of the post-optimization (see `gridshell_of`).
pub const CLOSENESS: f64 = 0.1;

/// Reads and checks a case file; errors name the file.
pub fn read_case(path: &Path) -> Result<GridshellCase, String> {
    let named = |e: &dyn std::fmt::Display| format!("{}: {e}", path.display());
    let text = std::fs::read_to_string(path).map_err(|e| named(&e))?;
    let mut case = GridshellCase::from_toml(&text).map_err(|e| named(&e))?;
    if case.name.is_empty() {
        case.name = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
    }
    Ok(case)
}

pub fn run_cmd(args: GridshellArgs) -> Result<(), String> {
    let case = read_case(&args.case)?;
    let report = run(&case, &args.out_dir, args.post)?;
    println!("{report:#}");
    Ok(())
}

/// Table 5.1's statistics and per-set weights and RMS residuals.
pub fn table(opt: &OptimalSurface, vertices: usize, faces: usize) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "|V| {vertices}  |F| {faces}  variables {}  constraints {}  steps {}  time {:.2} s",
        opt.variables, opt.constraints, opt.iterations, opt.seconds
    );
    let _ = writeln!(s, "{:<24} {:>8} {:>10}", "constraint set", "weight", "RMS");
    for r in &opt.sets {
        let _ = writeln!(s, "{:<24} {:>8.2e} {:>10.2e}", r.name, r.weight, r.rms);
    }
    s
}

fn stress_csv(opt: &OptimalSurface) -> String {
    let mut s =
        String::from("vertex,x,y,z,sigma1_kn_per_m,sigma2_kn_per_m,a1x,a1y,a1z,a2x,a2y,a2z\n");
    for (v, p) in opt.data.positions.iter().enumerate() {
        let [a, b] = opt.directions[v];
        let [s1, s2] = opt.stresses[v];
        let _ = writeln!(
            s,
            "{v},{},{},{},{s1},{s2},{},{},{},{},{},{}",
            p.x, p.y, p.z, a.x, a.y, a.z, b.x, b.y, b.z
        );
    }
    s
}

/// One quad gridshell of the comparison: remesh, post-optimization, volume.
fn gridshell_of(
    dir: &Path,
    label: &str,
    surface: &MeshData,
    supports: &[Support],
    guide: &Guide,
    case: &GridshellCase,
    post_settings: PostSettings,
) -> Result<(Value, crate::pipeline_cmd::PostOptimized), String> {
    let t = Instant::now();
    eprintln!("step 2/3: remeshing the {label} surface along its principal directions");
    let settings = RemeshSettings::new(case.quad_edge);
    let remeshed = nervi_remesh::remesh(surface, guide, supports, &settings)
        .map_err(|e| format!("step 2, {label} surface: remesh: {e}"))?;
    let remesh_s = t.elapsed().as_secs_f64();
    let mesh = format!("remeshed_{label}.obj");
    write_mesh(dir, &mesh, &remeshed.data)?;
    eprintln!("step 3/3: post-optimizing the {label} gridshell");
    let post = post_optimize(
        dir,
        &PostStage {
            name: &format!("post_{label}"),
            mesh: &mesh,
            reference: &format!("{label}.obj"),
            about: format!(
                "Post-optimization of the {label} surface of `{}` by `nervi gridshell` (thesis §5.5.3, step 3).",
                case.name
            ),
            hold_next_to_corners: true,
            // The continuum optimization has placed the members; the post-optimization
            // should only correct it (thesis fig. 5.6d). At 0.01 (the alignment
            // pipeline's) the square's optimized gridshell left its surface by 1.2 m to make
            // its corner quads planar and came out 51 % heavier (0.0093 against 0.0062 m³
            // at 0.1).
            closeness: post_settings.closeness,
        },
        &remeshed,
        LoadSpec {
            self_weight_kn_per_m: 0.0,
            area_kn_per_m2: case.panel_kn_per_m2,
            point_kn: Vec::new(),
        },
        Some(
            toml::from_str(&format!(
                "mode = \"any\"\nsigma_mpa = {:?}\nsafety_factor = 1.0",
                case.sigma_mpa
            ))
            .map_err(|e| e.to_string())?,
        ),
        post_settings.iterations,
    )?;
    let get = |k: &str| post.metrics.get(k);
    let report = json!({
        "remesh": crate::remesh_cmd::metrics_json(&remeshed.metrics),
        "remesh_seconds": remesh_s,
        "post_iterations": post.stats.iterations,
        "post_seconds": post.seconds,
        "criteria_met_at_step": post.criteria_met_at,
        "planarity_max_pct": get("planarity_max_pct"),
        "equilibrium_mean_pct": get("equilibrium_mean_pct"),
        "volume_m3": get("volume_m3"),
        "maxwell_bound_m3": get("maxwell_bound_m3"),
        "vertices": post.mesh.positions.len(),
        "faces": post.mesh.mesh.n_faces(),
    });
    Ok((report, post))
}

fn fair_is_flat(fair: &MeshData) -> bool {
    let (lo, hi) = nervi_core::mesh::bounding_box(&fair.positions);
    hi.z - lo.z <= 1e-9 * (hi - lo).length()
}

/// The whole workflow on `case`; the report.
pub fn run(case: &GridshellCase, dir: &Path, post: PostSettings) -> Result<Value, String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let t0 = Instant::now();
    eprintln!("step 1/3: triangulating the plan; the fairness-only surface; the optimization");
    let (plan, _, fair) = gridshell::prepare(case)?;
    write_mesh(dir, "fair.obj", &fair)?;
    let bar = crate::report::step_bar(case.steps, "optimize ")?;
    let opt = gridshell::optimize(case, &plan, &fair, |k, m| {
        bar.set_position(k as u64);
        if let Some(v) = m.get("hf_stress_integral_knm") {
            bar.set_message(format!("∫|σ| {v:.1} kN·m"));
        }
    })?;
    bar.finish_and_clear();
    write_mesh(dir, "optimized.obj", &opt.data)?;
    let csv = dir.join("stress_directions.csv");
    std::fs::write(&csv, stress_csv(&opt)).map_err(|e| format!("{}: {e}", csv.display()))?;
    eprint!(
        "step 1/3: optimized surface (table 5.1)\n{}",
        table(&opt, fair.positions.len(), fair.mesh.n_faces())
    );
    let (optimized, post_a) = gridshell_of(
        dir,
        "optimized",
        &opt.data,
        &opt.supports,
        &Guide::Principal {
            directions: opt.directions.iter().map(|d| d[0]).collect(),
            principal: opt.stresses.clone(),
        },
        case,
        post,
    )?;
    let (fairness, post_b) = gridshell_of(
        dir,
        "fair",
        &fair,
        &plan.supports,
        &Guide::Curvature { radius: None },
        case,
        post,
    )?;
    let (va, vb) = (
        optimized["volume_m3"].as_f64().unwrap_or(f64::NAN),
        fairness["volume_m3"].as_f64().unwrap_or(f64::NAN),
    );
    // A volume means something only in equilibrium with planar faces: otherwise the
    // comparison is withheld, and said why, rather than printed.
    let unmet: Vec<&str> = [("optimized", &optimized), ("fair", &fairness)]
        .into_iter()
        .filter(|(_, g)| g["criteria_met_at_step"].is_null())
        .map(|(l, _)| l)
        .collect();
    let comparison = if unmet.is_empty() {
        Value::Null
    } else {
        let why = format!(
            "no volume comparison: the {} gridshell did not reach max planarity < 2 % and mean equilibrium < 1 % in {} steps{}",
            unmet.join(" and the "),
            post.iterations,
            if fair_is_flat(&fair) && unmet.contains(&"fair") {
                " (the fair surface is flat: a flat boundary without handles carries no vertical load)"
            } else {
                ""
            }
        );
        eprintln!("warning: {why}");
        json!(why)
    };
    let saving = |v: f64| {
        if unmet.is_empty() {
            json!(v)
        } else {
            Value::Null
        }
    };
    let report = json!({
        "case": case.name,
        "triangulation": { "vertices": fair.positions.len(), "faces": fair.mesh.n_faces() },
        "optimization": {
            "variables": opt.variables,
            "constraints": opt.constraints,
            "iterations": opt.iterations,
            "seconds": opt.seconds,
            "stress_integral_knm": opt.stress_integral,
            "continuum_volume_m3": opt.stress_integral / case.sigma_kn_per_m2(),
            "sets": opt.sets.iter().map(|s| json!({"set": s.name, "weight": s.weight, "rms": s.rms})).collect::<Vec<_>>(),
        },
        "optimized": optimized,
        "fair": fairness,
        "volume_saving_pct": saving(100.0 * (1.0 - va / vb)),
        "fair_heavier_pct": saving(100.0 * (vb / va - 1.0)),
        "comparison_withheld": comparison,
        "post_closeness": post.closeness,
        "seconds": t0.elapsed().as_secs_f64(),
    });
    crate::pipeline_plot::write_gridshell_png(
        &dir.join("report.png"),
        [
            ("1. optimized surface", &opt.data),
            ("3. optimized gridshell", &post_a.mesh),
            ("3. fair gridshell", &post_b.mesh),
        ],
        &opt.per_step,
        [&post_a.per_step, &post_b.per_step],
    )?;
    let path = dir.join("report.json");
    std::fs::write(&path, format!("{report:#}\n"))
        .map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(report)
}

/// The bundled cases (`assets/gridshell`).
pub const CASES: &[&str] = &["square", "l_shape", "free_edge"];
