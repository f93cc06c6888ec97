//! `nervi pipeline align`: the thesis workflow of §4.3.3 end to end.
//!
//! 1. Align: solve the input scene (a triangle mesh with `equilibrium` and `alignment`).
//! 2. Remesh the aligned surface into quads along its aligned principal directions (the stress
//!    direction at every compared vertex, weighted by the smaller of the two anisotropies).
//! 3. Post-optimize the quad mesh (§4.5): planarity, equilibrium, fairness and closeness to the
//!    aligned surface, supported boundary vertices gliding along the boundary (heights kept)
//!    and corners fixed, the input's loads.
//!
//! 4. Frame analysis of the post-optimized gridshell (`nervi_analysis`, default sections and
//!    settings as `nervi analyze`): axial work ratio, utilization, steel mass; its members go
//!    to `members.csv`.
//!
//! Every stage's mesh, the post-optimization scene, `report.json` and `report.png` (the three
//! stages in plan and the convergence plots) go to the output folder.

use crate::report::metrics_table;
use crate::scene::{LoadSpec, Scene, SceneFile, SupportSpec};
use bevy_ecs::entity::Entity;
use nervi_core::mesh::obj::write_obj;
use nervi_core::mesh::{DVec3, MeshData};
use nervi_core::prelude::*;
use nervi_remesh::RemeshSettings;
use serde_json::{Value, json};
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(clap::Args, Debug)]
pub struct AlignPipelineArgs {
    /// A scene with a triangle mesh, `equilibrium` and `alignment`.
    pub scene: PathBuf,
    /// Target edge length of the quad mesh, m.
    #[arg(long)]
    pub edge: f64,
    /// Folder for the stage meshes, the post-optimization scene and report.json.
    #[arg(long)]
    pub out_dir: PathBuf,
    /// Alignment steps (default: the scene's `[solver] iterations`).
    #[arg(long)]
    pub iterations: Option<usize>,
    /// Post-optimization steps.
    #[arg(long, default_value_t = 10)]
    pub post_iterations: usize,
    /// Boundary band of the remesh: `auto`, edge lengths, or `free` (see `nervi remesh --band`).
    #[arg(long, default_value_t = nervi_remesh::BoundaryBand::Auto, value_parser = nervi_remesh::BoundaryBand::parse)]
    pub band: nervi_remesh::BoundaryBand,
}

/// One solve with a progress bar; the metrics after every step.
pub fn solve_stage(
    label: &str,
    scene: &Scene,
    iterations: usize,
) -> Result<(bevy_app::App, Entity, SolverStats, Vec<Metrics>, f64), String> {
    let mut app = crate::headless_app();
    let world = app.world_mut();
    let e = scene.spawn(world);
    let bar = crate::report::step_bar(iterations, &format!("{label:>8} "))?;
    let start = Instant::now();
    let mut per_step = Vec::new();
    let result = nervi_core::solver::solve(world, e, iterations, |r, m| {
        bar.set_position(r.iteration as u64);
        bar.set_message(format!("merit {:.3e}", r.merit));
        per_step.push(m.clone());
    });
    bar.finish_and_clear();
    let stats = result.map_err(|e| format!("{label}: solver failed: {e}"))?;
    Ok((app, e, stats, per_step, start.elapsed().as_secs_f64()))
}

/// The per-step values of `keys` as arrays, for the report.
pub fn trace(per_step: &[Metrics], keys: &[&str]) -> Value {
    let mut o = serde_json::Map::new();
    for k in keys {
        o.insert(
            k.to_string(),
            json!(per_step.iter().map(|m| m.get(k)).collect::<Vec<_>>()),
        );
    }
    Value::Object(o)
}

/// Names of one post-optimization's files.
pub struct PostStage<'a> {
    /// The scene's file stem and progress label.
    pub name: &'a str,
    /// The remeshed mesh's file in the output folder (already written).
    pub mesh: &'a str,
    /// The surface it stays close to (already written).
    pub reference: &'a str,
    /// The scene file's header comment.
    pub about: String,
    /// Supported nodes next to a corner along the boundary are held where the remesh put
    /// them instead of gliding: gliding, they can slide into a re-entrant corner and
    /// collapse its quads (the L-shaped gridshell: two nodes slid 1 m onto the corner,
    /// planarity stuck at 10 %).
    pub hold_next_to_corners: bool,
    /// Weight of closeness to the reference surface.
    pub closeness: f64,
}

/// A solved post-optimization.
pub struct PostOptimized {
    pub app: bevy_app::App,
    pub entity: Entity,
    pub stats: SolverStats,
    pub metrics: Metrics,
    pub per_step: Vec<Metrics>,
    pub mesh: MeshData,
    pub seconds: f64,
    /// First step with max planarity < 2 % and mean equilibrium < 1 % (thesis §4.5).
    pub criteria_met_at: Option<usize>,
}

/// Step 3 of §4.3.3 (and of §5.5.3): planarity, equilibrium, fairness and closeness to the
/// reference, supported boundary vertices gliding along the boundary with their heights kept
/// and corners fixed. Written as `NAME.toml` next to the meshes and solved as `nervi solve`
/// would.
pub fn post_optimize(
    dir: &Path,
    stage: &PostStage,
    remeshed: &nervi_remesh::RemeshOutput,
    loads: LoadSpec,
    equilibrium_table: Option<toml::Value>,
    iterations: usize,
) -> Result<PostOptimized, String> {
    let post_scene = dir.join(format!("{}.toml", stage.name));
    let mut spec = SceneFile::default();
    spec.mesh.file = Some(stage.mesh.into());
    spec.mesh.reference = Some(stage.reference.into());
    let m = &remeshed.data.mesh;
    let next_to_corner = |v: usize| {
        m.vertex_outgoing(v)
            .any(|h| m.is_boundary_edge(m.he_edge(h)) && remeshed.corner[m.he_target(h)])
    };
    let (mut fixed, mut gliding_z) = (Vec::new(), Vec::new());
    for (v, s) in remeshed.supports.iter().enumerate() {
        match s {
            Support::Free => {}
            _ if remeshed.corner[v] => fixed.push(v),
            _ if stage.hold_next_to_corners && next_to_corner(v) => fixed.push(v),
            _ => gliding_z.push(v),
        }
    }
    spec.supports = SupportSpec {
        boundary: Some("free".into()),
        fixed,
        gliding: Vec::new(),
        gliding_z_fixed: gliding_z,
        free: Vec::new(),
    };
    spec.loads = loads;
    spec.constraints = [
        ("planarity", 1.0),
        ("equilibrium", 1.0),
        ("fairness", 0.01),
        ("closeness", stage.closeness),
    ]
    .into_iter()
    .map(|(c, w)| (c.to_string(), w))
    .collect();
    if let Some(t) = equilibrium_table {
        spec.tables.insert("equilibrium".into(), t);
    }
    spec.solver.iterations = Some(iterations);
    // A fresh remesh starts far from equilibrium (its initial force fit is off by 100–300 %
    // on the bundled roofs), where full Gauss–Newton steps overshoot the bilinear
    // equilibrium rows: half a rejected step, on the same factorization, got the bulb's
    // post-optimization to the criteria in 10 steps where raising ε alone needed 11.
    spec.solver.backtrack = Some(true);
    spec.save(&post_scene, &stage.about)?;
    let post = Scene::load(&post_scene).map_err(|e| e.to_string())?;
    let (app, e, stats, per_step, seconds) = solve_stage(stage.name, &post, iterations)?;
    let metrics = app.world().get::<Metrics>(e).cloned().unwrap_or_default();
    let mesh = post.solved_data(app.world(), e)?;
    write_mesh(dir, &format!("{}.obj", stage.name), &mesh)?;
    let criteria_met_at = per_step
        .iter()
        .position(|m| {
            m.get("planarity_max_pct").is_some_and(|p| p < 2.0)
                && m.get("equilibrium_mean_pct").is_some_and(|q| q < 1.0)
        })
        .map(|i| i + 1);
    Ok(PostOptimized {
        app,
        entity: e,
        stats,
        metrics,
        per_step,
        mesh,
        seconds,
        criteria_met_at,
    })
}

pub fn write_mesh(dir: &Path, name: &str, data: &MeshData) -> Result<PathBuf, String> {
    let path = dir.join(name);
    write_obj(&path, &data.mesh, &data.positions).map_err(|e| e.to_string())?;
    Ok(path)
}

pub fn run_align(args: AlignPipelineArgs) -> Result<(), String> {
    if !(args.edge > 0.0 && args.edge.is_finite()) {
        return Err(format!("--edge {}: must be a positive length", args.edge));
    }
    let source = SceneFile::load(&args.scene).map_err(|e| e.to_string())?;
    let scene = Scene::load(&args.scene).map_err(|e| e.to_string())?;
    for needed in ["equilibrium", "alignment"] {
        if !scene.constraints.iter().any(|(c, _)| c == needed) {
            return Err(format!(
                "{}: the pipeline needs `{needed}` in [constraints]",
                args.scene.display()
            ));
        }
    }
    let dir = &args.out_dir;
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;

    // 1. Align.
    let iterations = args.iterations.unwrap_or(scene.settings.max_iterations);
    let (mut app, e, stats, align_steps, align_s) = solve_stage("align", &scene, iterations)?;
    let per_step = &align_steps;
    let metrics = app.world().get::<Metrics>(e).cloned().unwrap_or_default();
    print!("1. alignment\n{}", metrics_table(&stats, &metrics));
    let aligned = scene.solved_data(app.world(), e)?;
    write_mesh(dir, "aligned.obj", &aligned)?;
    let align_json = json!({
        "iterations": stats.iterations,
        "seconds": align_s,
        "metrics": metrics.0.iter().map(|m| (m.key.clone(), json!(m.value))).collect::<serde_json::Map<_, _>>(),
        "trace": trace(per_step, &["alignment_mean_deg", "alignment_p95_deg", "equilibrium_mean_pct", "max_displacement_pct_of_span"]),
    });

    // 2. Remesh along the aligned directions (the remesh plugin's `alignment` guide).
    let start = Instant::now();
    let remeshed = crate::remesh_cmd::run_plugin(
        &mut app,
        e,
        nervi_remesh::RemeshGuide::Named("alignment".into()),
        RemeshSettings {
            boundary_band: args.band,
            ..RemeshSettings::new(args.edge)
        },
    )?;
    let remesh_s = start.elapsed().as_secs_f64();
    print!("2. remesh\n{}", remeshed.metrics);
    write_mesh(dir, "remeshed.obj", &remeshed.data)?;

    // 3. Post-optimize: a scene written next to the meshes, then solved as `nervi solve` would.
    let nearest = |x: DVec3| crate::remesh_cmd::nearest_vertex(&remeshed.data.positions, x);
    let loads = LoadSpec {
        self_weight_kn_per_m: scene.loads.self_weight_kn_per_m,
        area_kn_per_m2: scene.loads.area_kn_per_m2,
        point_kn: scene
            .loads
            .point_kn
            .iter()
            .map(|&(v, kn)| (nearest(aligned.positions[v]), kn))
            .collect(),
    };
    let post = post_optimize(
        dir,
        &PostStage {
            name: "post",
            mesh: "remeshed.obj",
            reference: "aligned.obj",
            about: format!(
                "Post-optimization of {} by `nervi pipeline align` (step 3 of thesis §4.3.3).",
                args.scene.display()
            ),
            hold_next_to_corners: false,
            closeness: 0.01,
        },
        &remeshed,
        loads,
        source.tables.get("equilibrium").cloned(),
        args.post_iterations,
    )?;
    print!(
        "3. post-optimization\n{}",
        metrics_table(&post.stats, &post.metrics)
    );
    let (app, e, per_step, post_mesh, met_at) = (
        post.app,
        post.entity,
        post.per_step,
        post.mesh,
        post.criteria_met_at,
    );
    let post_json = json!({
        "iterations": post.stats.iterations,
        "seconds": post.seconds,
        "criteria_met_at_step": met_at,
        "metrics": post.metrics.0.iter().map(|m| (m.key.clone(), json!(m.value))).collect::<serde_json::Map<_, _>>(),
        "trace": trace(&per_step, &["planarity_max_pct", "equilibrium_mean_pct"]),
    });
    let mut app = app;
    let t = Instant::now();
    let frame =
        crate::analyze_cmd::analyse_design(&mut app, e, &nervi_analysis::FrameAnalysis::default())
            .map_err(|m| format!("4. frame analysis of the post-optimized mesh: {m}"))?;
    let frame_s = t.elapsed().as_secs_f64();
    print!("4. frame analysis\n{}", crate::analyze_cmd::table(&frame));
    std::fs::write(
        dir.join("members.csv"),
        crate::analyze_cmd::members_csv(&frame),
    )
    .map_err(|e| format!("{}: cannot write: {e}", dir.join("members.csv").display()))?;
    let mut frame_json = crate::analyze_cmd::metrics_json(&frame);
    frame_json["seconds"] = json!(frame_s);
    let report_json = json!({
        "input": args.scene.display().to_string(),
        "edge": args.edge,
        "align": align_json,
        "remesh": { "seconds": remesh_s, "band": remeshed.metrics.band, "metrics": crate::remesh_cmd::metrics_json(&remeshed.metrics) },
        "post": post_json,
        "frame_analysis": frame_json,
        "criteria_met": met_at.is_some(),
    });
    crate::pipeline_plot::write_report_png(
        &dir.join("report.png"),
        [
            ("1. aligned (plan)", &aligned),
            ("2. remeshed", &remeshed.data),
            ("3. post-optimized", &post_mesh),
        ],
        &align_steps,
        &per_step,
    )?;
    let path = dir.join("report.json");
    std::fs::write(&path, format!("{report_json:#}\n"))
        .map_err(|e| format!("{}: cannot write: {e}", path.display()))?;
    match met_at {
        Some(k) => println!(
            "thesis criteria (max planarity < 2 %, mean equilibrium < 1 %) met at post-optimization step {k}"
        ),
        None => println!("thesis criteria not met in {} steps", args.post_iterations),
    }
    Ok(())
}
