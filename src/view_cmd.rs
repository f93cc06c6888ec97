//! `nervi view SCENE.toml|MESH.obj [--screenshot out.png --frames N] [--play]
//! [--remesh-preview] [--remesh EDGE --remesh-guide GUIDE --post-optimize]`: the interactive
//! form-finding playground (`nervi_render`). Here the application supplies what the viewer
//! cannot know: how files become designs (scene files, the plugin set) and the
//! equilibrium-specific panels and overlays.

use bevy_ecs::prelude::{Entity, World};
use clap::Args;
use nervi::scene::{Scene, parse_constraint_list};
use nervi_core::mesh::DVec3;
use nervi_core::mesh::obj::read_obj;
use nervi_render::remesh::{RemeshStart, RemeshedHook};
use nervi_render::{
    Cross, CrossField, CrossFieldSource, DesignLoader, EdgeScalar, EdgeScalarSource, FaceScalar,
    FaceScalarSource, LoadedDesign, OverlaySources, ViewerConfig,
};
use std::path::{Path, PathBuf};
use std::sync::Arc;

#[derive(Args, Debug, Clone)]
pub struct ViewArgs {
    /// Scene file (.toml) or mesh (.obj; planarity, fairness and closeness are added).
    pub input: PathBuf,
    /// Render `--frames` frames, write this PNG and exit (headless checks).
    #[arg(long)]
    pub screenshot: Option<PathBuf>,
    /// Frames to render before the screenshot.
    #[arg(long, default_value_t = 30)]
    pub frames: u32,
    /// Start with the solver running.
    #[arg(long)]
    pub play: bool,
    /// Window size in pixels, WIDTHxHEIGHT.
    #[arg(long, default_value = "1440x900", value_parser = parse_size)]
    pub size: (u32, u32),
    /// Colour the faces by this face scalar instead of planarity (e.g. `misalignment`).
    #[arg(long)]
    pub faces: Option<String>,
    /// Show the faces as reflection lines (zebra stripes), which break at kinks.
    #[arg(long)]
    pub zebra: bool,
    /// Colour the members (beams) by this edge scalar instead of the axial force.
    #[arg(long)]
    pub members: Option<String>,
    /// Open the Remesh panel with the cross field (and its cones) of the remesh previewed on
    /// the design (with --play: once the solver has converged).
    #[arg(long)]
    pub remesh_preview: bool,
    /// Remesh the design at this target edge length at start-up and show the result (with
    /// --play: once the solver has converged; with --remesh-preview: after the preview).
    #[arg(long, value_name = "EDGE")]
    pub remesh: Option<f64>,
    /// The remesh guide: curvature (default), stress or alignment.
    #[arg(long, value_name = "GUIDE")]
    pub remesh_guide: Option<String>,
    /// Post-optimize the design --remesh made (play the solver on it).
    #[arg(long, requires = "remesh")]
    pub post_optimize: bool,
    /// Walk through the built gridshell (steel, glass, plinths) of the solved design instead
    /// of the playground: starting inside, outside or in the presentation orbit.
    #[arg(long, value_name = "START", num_args = 0..=1, default_missing_value = "inside",
          value_parser = ["inside", "outside", "orbit"],
          conflicts_with_all = ["remesh", "remesh_preview", "play", "faces", "members"])]
    pub walk: Option<String>,
    /// Walkthrough rendering quality: auto (low on a software rasterizer such as llvmpipe),
    /// low or high.
    #[arg(long, default_value = "auto", value_parser = ["auto", "low", "high"], requires = "walk")]
    pub quality: String,
}

fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s
        .split_once('x')
        .ok_or_else(|| format!("`{s}`: expected WIDTHxHEIGHT, e.g. 1280x800"))?;
    let parse = |v: &str| {
        v.trim()
            .parse::<u32>()
            .ok()
            .filter(|n| (64..=8192).contains(n))
    };
    match (parse(w), parse(h)) {
        (Some(w), Some(h)) => Ok((w, h)),
        _ => Err(format!("`{s}`: width and height must be 64..8192 pixels")),
    }
}

pub fn run(args: ViewArgs) -> Result<(), String> {
    if let Some(start) = &args.walk {
        return walk(&args, start);
    }
    let design = load(&args.input)?;
    let config = ViewerConfig {
        loader: Some(DesignLoader(Arc::new(load))),
        overlays: OverlaySources {
            faces: vec![misalignment_heat_map()],
            edges: vec![member_utilization(), member_bending_share()],
            crosses: vec![
                stress_directions(),
                curvature_directions(),
                aligned_stress_directions(),
                aligned_curvature_directions(),
            ],
        },
        screenshot: args.screenshot.map(|p| (p, args.frames)),
        play: args.play,
        window_size: args.size,
        face_scalar: args.faces,
        edge_scalar: args.members,
        zebra: args.zebra,
        remesh: RemeshStart {
            open: args.remesh_guide.is_some(),
            guide: args.remesh_guide,
            edge: args.remesh,
            preview: args.remesh_preview,
            remesh: args.remesh.is_some(),
            post_optimize: args.post_optimize,
        },
        on_remeshed: Some(RemeshedHook(Arc::new(prepare_remeshed))),
    };
    nervi_render::run_viewer(design, config)
}

/// Designs up to this size get a live frame analysis (members by utilization or bending
/// share), run whenever the solver stops on them: at 5,000 vertices one analysis takes about
/// 0.5 s (`nervi bench analysis --grid 70`).
const LIVE_ANALYSIS_MAX_VERTICES: usize = 5_000;

/// Per member, the S235 utilization of the live frame analysis (red at 1).
fn member_utilization() -> EdgeScalarSource {
    let read = Arc::new(|world: &World, entity: Entity| {
        let r = world.get::<nervi_analysis::FrameResults>(entity)?;
        Some(EdgeScalar {
            name: "utilization".into(),
            unit: String::new(),
            values: r.solution.members.iter().map(|m| m.utilization).collect(),
            full_scale: 1.0,
        })
    });
    EdgeScalarSource {
        name: "utilization".into(),
        read,
    }
}

/// Per member, the share of its strain energy not carried axially, 1 − w_a (red at 0.5).
fn member_bending_share() -> EdgeScalarSource {
    let read = Arc::new(|world: &World, entity: Entity| {
        let r = world.get::<nervi_analysis::FrameResults>(entity)?;
        Some(EdgeScalar {
            name: "bending share 1 − w_a".into(),
            unit: String::new(),
            values: r
                .solution
                .members
                .iter()
                .map(|m| 1.0 - m.axial_work_ratio)
                .collect(),
            full_scale: 0.5,
        })
    });
    EdgeScalarSource {
        name: "axial_work".into(),
        read,
    }
}

/// Prepares a remeshed design in the playground: the source's live frame analysis (if it is
/// small enough for one), and on a quad mesh the terms of a post-optimization (thesis §4.5,
/// as `nervi pipeline` sets them): `alignment`, which works on triangle meshes only, is
/// dropped and `planarity` added.
fn prepare_remeshed(world: &mut World, source: Entity, result: Entity) -> Option<String> {
    let mesh = world.get::<nervi_core::mesh::PolyMesh>(result)?;
    let small = mesh.n_vertices() <= LIVE_ANALYSIS_MAX_VERTICES;
    let quads = (0..mesh.n_faces()).any(|f| mesh.face(f).len() != 3);
    if let (true, Some(frame)) = (small, world.get::<nervi_analysis::FrameAnalysis>(source)) {
        let frame = frame.clone();
        world.entity_mut(result).insert(frame);
    }
    if !quads {
        return None;
    }
    let registry = world
        .get_resource::<nervi_core::solver::TermRegistry>()?
        .clone();
    let mut notes = Vec::new();
    let mut e = world.entity_mut(result);
    if let Some(alignment) = registry.entry("alignment")
        && alignment.get(e.as_readonly()).is_some()
    {
        alignment.remove(&mut e);
        notes.push("alignment dropped (triangle meshes only)");
    }
    if let Some(planarity) = registry.entry("planarity")
        && planarity.get(e.as_readonly()).is_none()
        && planarity.spawn(&mut e, 1.0, None).is_ok()
    {
        notes.push("planarity added");
    }
    (!notes.is_empty()).then(|| format!("for post-optimization: {}", notes.join(", ")))
}

/// Trials per step in the playground (the headless default is 8).
const INTERACTIVE_TRIALS: usize = 2;

/// A scene or OBJ file as a design in a headless world with every plugin.
fn load(path: &Path) -> Result<LoadedDesign, String> {
    let label = path
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| path.display().to_string());
    let scene = match path.extension().and_then(|e| e.to_str()) {
        Some("toml") => Scene::load(path).map_err(|e| e.to_string())?,
        Some("obj") => {
            let data = read_obj(path).map_err(|e| e.to_string())?;
            let terms = parse_constraint_list("planarity,fairness,closeness", None)?;
            Scene::from_mesh(&label, data, terms)?
        }
        _ => {
            return Err(format!(
                "{}: expected a .toml scene or an .obj mesh",
                path.display()
            ));
        }
    };
    let mut scene = scene;
    // A frame must stay short while a vertex is dragged: at most this many trials per step
    // (a step whose trials all fail leaves the design and goes on with the raised ε).
    scene.settings.max_trials = scene.settings.max_trials.min(INTERACTIVE_TRIALS);
    let mut app = nervi::headless_app();
    let entity = scene.spawn(app.world_mut());
    if scene.data.mesh.n_vertices() <= LIVE_ANALYSIS_MAX_VERTICES {
        let frame = scene.frame.settings(&Default::default())?;
        app.world_mut().entity_mut(entity).insert(frame);
    }
    Ok(LoadedDesign {
        world: std::mem::take(app.world_mut()),
        entity,
        label,
    })
}

/// The two frames the alignment compares (the design's `AlignmentFrames`, refreshed after
/// every step), at the vertices it compares, scaled by the anisotropy: `stress` picks the
/// principal stress frame on the surface, else the eq. 4.5 curvature frame.
fn alignment_frame(world: &World, entity: Entity, stress: bool) -> Option<CrossField> {
    let report = &world.get::<nervi_alignment::AlignmentFrames>(entity)?.0;
    let mesh = world.get::<nervi_core::mesh::PolyMesh>(entity)?;
    let p = &world.get::<nervi_core::schema::Positions>(entity)?.0;
    let crosses = report
        .vertices
        .iter()
        .map(|a| {
            let n = mesh.vertex_normal(p, a.vertex);
            let (d, aniso) = if stress {
                (a.stress_direction, a.stress_anisotropy)
            } else {
                (a.curvature_direction, a.curvature_anisotropy)
            };
            let s = aniso.clamp(0.2, 1.0);
            Cross {
                at: p[a.vertex],
                dirs: [d * s, n.cross(d) * s],
            }
        })
        .collect();
    Some(CrossField {
        name: if stress {
            "principal stress (surface)".into()
        } else {
            "principal curvature (eq. 4.5)".into()
        },
        crosses,
    })
}

/// Per face, the anisotropy-weighted mean misalignment (°) of its vertices that the alignment
/// compares; white at 0°, red at 5°.
fn misalignment_heat_map() -> FaceScalarSource {
    let read = Arc::new(|world: &World, entity: Entity| {
        let report = &world.get::<nervi_alignment::AlignmentFrames>(entity)?.0;
        let mesh = world.get::<nervi_core::mesh::PolyMesh>(entity)?;
        // (angle, weight) per vertex, weighted like `alignment_mean_deg`: where either frame
        // is nearly isotropic its angle means little.
        let mut angle = vec![(0.0, 0.0); mesh.n_vertices()];
        for a in &report.vertices {
            angle[a.vertex] = (a.angle_deg, a.stress_anisotropy * a.curvature_anisotropy);
        }
        let values = (0..mesh.n_faces())
            .map(|f| {
                let (sum, weight) = mesh.face(f).iter().fold((0.0, 0.0), |(s, w), &v| {
                    (s + angle[v].0 * angle[v].1, w + angle[v].1)
                });
                if weight > 0.0 { sum / weight } else { 0.0 }
            })
            .collect();
        Some(FaceScalar {
            name: "misalignment".into(),
            unit: "°".into(),
            values,
            full_scale: 5.0,
        })
    });
    FaceScalarSource {
        name: "misalignment".into(),
        read,
    }
}

fn aligned_stress_directions() -> CrossFieldSource {
    Arc::new(|world, entity| alignment_frame(world, entity, true))
}

fn aligned_curvature_directions() -> CrossFieldSource {
    Arc::new(|world, entity| alignment_frame(world, entity, false))
}

/// Principal curvature directions from the design's `ShapeOperators` (a scene with
/// `[analysis] curvature_radius`), scaled by |κ| over the 90th percentile of |κ| (at most 1),
/// so that a few noisy vertices do not shrink every cross.
fn curvature_directions() -> CrossFieldSource {
    Arc::new(|world, entity| {
        let ops = world.get::<nervi_core::prelude::ShapeOperators>(entity)?;
        let mut magnitudes: Vec<f64> = ops
            .principal
            .iter()
            .flat_map(|c| [c.k1.abs(), c.k2.abs()])
            .filter(|k| k.is_finite())
            .collect();
        magnitudes.sort_by(f64::total_cmp);
        let scale = *magnitudes.get(magnitudes.len() * 9 / 10)?;
        if scale <= 0.0 {
            return None;
        }
        let positions = world.get::<nervi_core::schema::Positions>(entity)?;
        let crosses = ops
            .principal
            .iter()
            .zip(&positions.0)
            .map(|(c, &at)| Cross {
                at,
                dirs: [(c.d1, c.k1), (c.d2, c.k2)].map(|(d, k)| d * (k.abs() / scale).min(1.0)),
            })
            .collect();
        Some(CrossField {
            name: "principal curvature".into(),
            crosses,
        })
    })
}

/// Principal directions of the projected stress estimate (eq. 4.4, the `StressTensors`
/// component the equilibrium plugin refreshes after every step) at the free vertices, drawn in
/// plan and scaled by |principal value| over the largest one.
fn stress_directions() -> CrossFieldSource {
    Arc::new(|world, entity| {
        // An aligned design shows the surface frames instead (see `alignment_frame`).
        if world.get::<nervi_alignment::Alignment>(entity).is_some() {
            return None;
        }
        let stress = &world.get::<nervi_equilibrium::StressTensors>(entity)?.0;
        let max = stress
            .iter()
            .flat_map(|s| s.principal)
            .filter(|v| v.is_finite())
            .fold(0.0f64, |m, v| m.max(v.abs()));
        if max <= 0.0 {
            return None;
        }
        let positions = world.get::<nervi_core::schema::Positions>(entity)?;
        let crosses = stress
            .iter()
            .zip(&positions.0)
            .filter(|(s, _)| s.principal.iter().any(|v| *v != 0.0))
            .map(|(s, &at)| Cross {
                at,
                dirs: [0, 1].map(|k| {
                    let d = s.directions[k] * (s.principal[k].abs() / max);
                    DVec3::new(d.x, d.y, 0.0)
                }),
            })
            .collect();
        Some(CrossField {
            name: "principal stress".into(),
            crosses,
        })
    })
}

/// `--walk`: solves the scene (when it has constraints), builds its gridshell like
/// `nervi export` and opens the walkthrough.
fn walk(args: &ViewArgs, start: &str) -> Result<(), String> {
    use nervi_render::walk::{Quality, WalkConfig, WalkModel, WalkStart};
    let scene = nervi::analyze_cmd::load(&args.input)?;
    let solve = !scene.constraints.is_empty();
    eprintln!(
        "{}: {}building the gridshell …",
        scene.name,
        if solve { "solving, " } else { "" }
    );
    let built = nervi::export_cmd::build_gridshell(&scene, &scene.build, solve, None, 30)?;
    let g = &built.gridshell;
    let mut report = vec![format!(
        "{} vertices, {} faces · member forces from {}",
        built.vertices, built.faces, built.forces_from
    )];
    report.extend(
        g.takeoff()
            .into_iter()
            .map(|(_, label, v, unit)| match unit {
                "" => format!("{label}: {v:.0}"),
                _ => format!("{label}: {v:.2} {unit}"),
            }),
    );
    report.push(format!(
        "node axes: torsion max {:.3}° (vertex normals {:.2}°)",
        built.axes.torsion_max_deg, built.axes.torsion_before_max_deg
    ));
    let model = WalkModel {
        label: scene.name.clone(),
        gridshell: built.gridshell,
        nodes: built.positions,
        report,
    };
    let config = WalkConfig {
        start: match start {
            "outside" => WalkStart::Outside,
            "orbit" => WalkStart::Orbit,
            _ => WalkStart::Inside,
        },
        quality: match args.quality.as_str() {
            "low" => Quality::Low,
            "high" => Quality::High,
            _ => Quality::Auto,
        },
        zebra: args.zebra,
        screenshot: args.screenshot.clone().map(|p| (p, args.frames)),
        window_size: args.size,
    };
    let headless = config.screenshot.is_some();
    let stats = nervi_render::walk::run_walkthrough(model, config)?;
    if headless {
        println!(
            "{}",
            serde_json::json!({
                "walk": start,
                "quality": format!("{:?}", stats.quality).to_lowercase(),
                "adapter": stats.adapter,
                "frames": stats.frames,
                "median_frame_ms": stats.median_frame_ms,
                "p90_frame_ms": stats.p90_frame_ms,
            })
        );
    }
    Ok(())
}
