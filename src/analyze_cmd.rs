//! `nervi analyze SCENE.toml|MESH.obj|MODEL.json`: the frame analysis of a gridshell
//! (`nervi_analysis`), optionally after solving the scene, with the model, member and metric
//! outputs.

use crate::scene::{DEFAULT_LOADS, FrameSpec, Scene};
use nervi_analysis::{FrameAnalysis, FrameAnalysisFailed, FrameModel, FrameResults, Sizing};
use nervi_core::mesh::obj::read_obj;
use serde_json::{Value, json};
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug, Clone)]
pub struct AnalyzeArgs {
    /// Scene (.toml: its supports and loads), mesh (.obj: boundary fixed, the default loads)
    /// or a frame model written by --model (.json).
    pub input: PathBuf,
    /// Solve the scene first (its constraints, up to --iterations steps).
    #[arg(long)]
    pub solve: bool,
    /// Steps for --solve (default: the scene's).
    #[arg(long)]
    pub iterations: Option<usize>,
    /// Member section in mm: `rhs HxBxT`, `rect HxB`, `chs DxT`, `circle D` (H along the node
    /// axis); with --size, the minimum section. Default: the scene's `[frame]`, else rhs 120x60x5.
    #[arg(long)]
    pub section: Option<String>,
    /// Section of the boundary members (edge beams).
    #[arg(long)]
    pub boundary_section: Option<String>,
    /// rigid (default) or pinned joints.
    #[arg(long)]
    pub joints: Option<String>,
    /// What held vertices restrain: pinned (translations, default) or clamped (all six DOFs).
    #[arg(long)]
    pub supports: Option<String>,
    /// Whose self-weight: sections (ρgA, replaces the scene's kN/m; default) or scene.
    #[arg(long)]
    pub self_weight: Option<String>,
    /// Fully stressed sizing (S235), iterated with the analysis.
    #[arg(long)]
    pub size: bool,
    /// Write the metrics as JSON.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Write the members (CSV: edge, nodes, length, section, N, Vy, Vz, T, My, Mz,
    /// utilization, axial work ratio).
    #[arg(long)]
    pub members: Option<PathBuf>,
    /// Write the whole model (JSON, format `nervi-frame-1`, see README).
    #[arg(long)]
    pub model: Option<PathBuf>,
}

/// The flags as a `[frame]` table that overrides the scene's.
fn overrides(a: &AnalyzeArgs) -> FrameSpec {
    FrameSpec {
        section: a.section.clone(),
        boundary_section: a.boundary_section.clone(),
        joints: a.joints.clone(),
        supports: a.supports.clone(),
        self_weight: a.self_weight.clone(),
        size: a.size,
        members: vec![],
    }
}

pub fn run(args: AnalyzeArgs) -> Result<(), String> {
    let flags = overrides(&args);
    let ext = args
        .input
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("");
    let results = if ext == "json" {
        if args.solve {
            return Err("--solve needs a scene or mesh, not a frame model".into());
        }
        let text = std::fs::read_to_string(&args.input)
            .map_err(|e| format!("{}: {e}", args.input.display()))?;
        let v: Value =
            serde_json::from_str(&text).map_err(|e| format!("{}: {e}", args.input.display()))?;
        let model =
            FrameModel::from_json(&v).map_err(|e| format!("{}: {e}", args.input.display()))?;
        if flags
            != (FrameSpec {
                size: flags.size,
                ..Default::default()
            })
        {
            return Err(
                "a frame model carries its own sections, joints and supports: only --size applies"
                    .into(),
            );
        }
        analyse_model(model, args.size.then(Sizing::default))?
    } else {
        let scene = load(&args.input)?;
        let settings = scene
            .frame
            .settings(&flags)
            .map_err(|e| format!("{}: {e}", args.input.display()))?;
        analyse_scene(&scene, &settings, args.solve, args.iterations)?
    };
    print!("{}", table(&results));
    if let Some(w) = large_displacement_warning(&results) {
        eprintln!("nervi: warning: {w}");
    }
    if let Some(z) = results.sizing.as_ref().filter(|z| !z.converged) {
        eprintln!(
            "nervi: warning: the sizing did not settle in {} rounds (max utilization {:.3})",
            z.iterations, results.solution.max_utilization
        );
    }
    if let Some(p) = &args.json {
        write(
            p,
            &serde_json::to_string_pretty(&metrics_json(&results)).unwrap(),
        )?;
    }
    if let Some(p) = &args.members {
        write(p, &members_csv(&results))?;
    }
    if let Some(p) = &args.model {
        write(
            p,
            &serde_json::to_string_pretty(&results.model.to_json()).unwrap(),
        )?;
    }
    Ok(())
}

/// A scene file, or a mesh with the boundary fixed and the default loads (no constraints).
pub fn load(path: &Path) -> Result<Scene, String> {
    match path.extension().and_then(|e| e.to_str()) {
        Some("toml") => Scene::load(path).map_err(|e| e.to_string()),
        Some("obj") => {
            let data = read_obj(path).map_err(|e| e.to_string())?;
            let name = path
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            let mut scene = Scene::from_mesh(&name, data, vec![])?;
            (scene.loads.self_weight_kn_per_m, scene.loads.area_kn_per_m2) = DEFAULT_LOADS;
            Ok(scene)
        }
        _ => Err(format!(
            "{}: expected a scene (.toml), a mesh (.obj) or a frame model (.json)",
            path.display()
        )),
    }
}

/// The scene's design (solved first when asked), analysed through the ECS plugin.
pub fn analyse_scene(
    scene: &Scene,
    settings: &FrameAnalysis,
    solve: bool,
    iterations: Option<usize>,
) -> Result<FrameResults, String> {
    let (mut app, e) = spawn_solved(scene, solve, iterations)?;
    analyse_design(&mut app, e, settings)
}

/// A headless app with the scene's design, solved first (its constraints, up to `iterations`
/// or the scene's steps) when asked.
pub fn spawn_solved(
    scene: &Scene,
    solve: bool,
    iterations: Option<usize>,
) -> Result<(bevy_app::App, bevy_ecs::entity::Entity), String> {
    let mut app = crate::headless_app();
    let world = app.world_mut();
    let e = scene.spawn(world);
    if solve {
        if scene.constraints.is_empty() {
            return Err(format!("{}: --solve needs constraints", scene.name));
        }
        let n = iterations.unwrap_or(scene.settings.max_iterations);
        let bar = crate::report::step_bar(n, "solving ")?;
        let solved = nervi_core::solver::solve(world, e, n, |r, _| {
            bar.set_position(r.iteration as u64);
            bar.set_message(format!("merit {:.3e}", r.merit));
        });
        bar.finish_and_clear();
        solved.map_err(|e| format!("solver failed: {e}"))?;
    }
    Ok((app, e))
}

/// Runs the analysis plugin on design `e` of `app` once and returns its results.
pub fn analyse_design(
    app: &mut bevy_app::App,
    e: bevy_ecs::entity::Entity,
    settings: &FrameAnalysis,
) -> Result<FrameResults, String> {
    app.world_mut().entity_mut(e).insert(settings.clone());
    app.world_mut().run_schedule(bevy_app::PostUpdate);
    let world = app.world();
    if let Some(f) = world.get::<FrameAnalysisFailed>(e) {
        return Err(format!("frame analysis: {}", f.0));
    }
    world
        .get::<FrameResults>(e)
        .cloned()
        .ok_or_else(|| "frame analysis: the analysis plugin did not run".into())
}

fn analyse_model(model: FrameModel, sizing: Option<Sizing>) -> Result<FrameResults, String> {
    match sizing {
        None => {
            let solution =
                nervi_analysis::analyze(&model).map_err(|e| format!("frame analysis: {e}"))?;
            Ok(FrameResults {
                model,
                solution,
                sizing: None,
            })
        }
        Some(s) => {
            let r = nervi_analysis::sizing::size(&model, &s)
                .map_err(|e| format!("frame analysis: {e}"))?;
            Ok(FrameResults {
                model: r.model.clone(),
                solution: r.solution.clone(),
                sizing: Some(r),
            })
        }
    }
}

/// Displacements beyond 1 % of the span void the small-displacement assumption of a linear
/// analysis: said, not hidden.
pub fn large_displacement_warning(r: &FrameResults) -> Option<String> {
    let nodes = &r.model.nodes;
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for p in nodes {
        for k in 0..3 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    let span = (0..3).map(|k| hi[k] - lo[k]).fold(0.0, f64::max);
    let d = r.solution.max_displacement;
    (d > 0.01 * span).then(|| {
        format!(
            "the largest displacement is {:.0} mm, {:.1} % of the {span:.1} m span: beyond the \
             linear analysis's small displacements (size the members: --size)",
            1e3 * d,
            100.0 * d / span
        )
    })
}

/// The metrics as an aligned text table.
pub fn table(r: &FrameResults) -> String {
    let mut s = String::new();
    for (_, label, value, unit) in r.metrics() {
        s.push_str(&format!("{label:<28} {value:>14.6} {unit}\n"));
    }
    s
}

/// Metrics, timings and per-member figures as JSON.
pub fn metrics_json(r: &FrameResults) -> Value {
    let mut metrics = serde_json::Map::new();
    for (key, _, value, _) in r.metrics() {
        metrics.insert(key.into(), json!(value));
    }
    let t = r.solution.timings;
    json!({
        "metrics": metrics,
        "joints": r.model.joints,
        "free_dofs": r.solution.free_dofs,
        "factor_nnz": r.solution.factor_nnz,
        "timings_ms": {"assembly": t.assembly_ms, "symbolic": t.symbolic_ms, "factor": t.factor_ms, "solve": t.solve_ms, "total": t.total_ms},
        "displacements": r.solution.displacements,
        "reactions": r.model.supports.iter().map(|s| json!({"node": s.node, "reaction": r.solution.reactions[s.node]})).collect::<Vec<_>>(),
        "member_axial_work_ratio": r.solution.members.iter().map(|m| m.axial_work_ratio).collect::<Vec<_>>(),
        "member_utilization": r.solution.members.iter().map(|m| m.utilization).collect::<Vec<_>>(),
    })
}

/// One CSV row per member.
pub fn members_csv(r: &FrameResults) -> String {
    let mut s = String::from(
        "edge,a,b,length_m,section,area_mm2,n_kn,vy_kn,vz_kn,t_knm,my_knm,mz_knm,utilization,axial_work_ratio\n",
    );
    for (i, (m, res)) in r.model.members.iter().zip(&r.solution.members).enumerate() {
        s.push_str(&format!(
            "{i},{},{},{:.6},{},{:.3},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6}\n",
            m.nodes[0],
            m.nodes[1],
            res.length,
            m.section.label(),
            m.section.properties().a * 1e6,
            res.n,
            res.vy,
            res.vz,
            res.t,
            res.my,
            res.mz,
            res.utilization,
            res.axial_work_ratio
        ));
    }
    s
}

fn write(path: &Path, text: &str) -> Result<(), String> {
    std::fs::write(path, text).map_err(|e| format!("{}: {e}", path.display()))
}
