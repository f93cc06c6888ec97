//! `nervi remesh`: principal-direction quad remeshing of an OBJ surface (or of a solved scene
//! along its principal stress directions).
//!
//! FIELD.json: `{"vertex_directions": [[x, y, z], …], "vertex_weights": [w, …]}` (one per
//! input vertex) or the same with `face_` (one per input face); weights are optional (1).

use crate::scene::{SceneFile, SupportSpec};
use indicatif::{ProgressBar, ProgressStyle};
use nervi_core::mesh::obj::{read_obj, write_obj};
use nervi_core::mesh::{DVec3, MeshData, PolyMesh};
use nervi_core::schema::{Positions, Support, Supports};
use nervi_remesh::{
    BoundaryBand, BoundaryCorners, Guide, RemeshGuide, RemeshMetrics, RemeshOutput, RemeshRequest,
    RemeshSettings, remesh, remesh_now,
};
use serde_json::{Value, json};
use std::path::{Path, PathBuf};

#[derive(clap::Args)]
pub struct RemeshArgs {
    /// Input surface (.obj, triangles or polygons, manifold), or a scene (.toml) with
    /// equilibrium for --guide stress.
    pub input: PathBuf,
    /// curvature, stress, or a FIELD.json with per-vertex or per-face directions.
    #[arg(long, default_value = "curvature")]
    pub guide: String,
    /// Target edge length (model units).
    #[arg(long)]
    pub edge: f64,
    /// Radius of the curvature estimate (default: the edge length, at least two mean input
    /// edge lengths); larger smooths noise.
    #[arg(long)]
    pub radius: Option<f64>,
    /// The boundary band where the cross field turns onto the boundary: `auto` (16 % of the
    /// surface's inradius, 1–2 edge lengths), a width in edge lengths (0: only the faces on
    /// the boundary), or `free`: no band, the lattice crosses the boundary at the field's
    /// angle (cut cells there stay triangles or pentagons).
    #[arg(long, default_value_t = BoundaryBand::Auto, value_parser = BoundaryBand::parse)]
    pub band: BoundaryBand,
    /// Only quads (default: quad-dominant).
    #[arg(long)]
    pub pure_quad: bool,
    /// Write the quad mesh (OBJ).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Write a scene for the remeshed OBJ (needs --out): carried supports, and the input
    /// scene's loads and constraints (or planarity + closeness + fairness for an OBJ).
    #[arg(long)]
    pub scene: Option<PathBuf>,
    /// Write the metrics as JSON.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

pub fn run(args: RemeshArgs) -> Result<(), String> {
    let is_scene = args.input.extension().and_then(|e| e.to_str()) == Some("toml");
    if args.scene.is_some() && args.out.is_none() {
        return Err("--scene needs --out: the scene refers to the remeshed OBJ".into());
    }
    let mut app = crate::headless_app();
    // The source design: a scene solved for its stress directions, or a bare OBJ with (as in
    // `nervi solve`) the whole boundary fixed.
    let (source, data, guide) = match (is_scene, args.guide.as_str()) {
        (true, "stress") => {
            let (e, data) = solved_stress_design(&mut app, &args.input)?;
            (e, data, RemeshGuide::Named("stress".into()))
        }
        (true, _) => {
            return Err(format!(
                "{}: a scene is remeshed along its principal stress directions only \
                 (--guide stress); give an OBJ for other guides",
                args.input.display()
            ));
        }
        (false, _) => {
            let data =
                read_obj(&args.input).map_err(|e| format!("{}: {e}", args.input.display()))?;
            let guide = parse_guide(&args.guide, args.radius, &data)?;
            let name = args
                .input
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            let e =
                crate::scene::Scene::from_mesh(&name, data.clone(), vec![])?.spawn(app.world_mut());
            (e, data, guide)
        }
    };
    let mut settings = RemeshSettings::new(args.edge);
    settings.pure_quad = args.pure_quad;
    settings.boundary_band = args.band;
    let result = run_plugin(&mut app, source, guide, settings)?;
    print!("{}", result.metrics);
    if let Some(path) = &args.out {
        write_obj(path, &result.data.mesh, &result.data.positions).map_err(|e| e.to_string())?;
    }
    if let (Some(scene), Some(obj)) = (&args.scene, &args.out) {
        let source = is_scene.then_some(args.input.as_path());
        remeshed_scene(source, &args.input, &data, &result, obj, scene)?;
    }
    if let Some(path) = &args.json {
        let mut v = metrics_json(&result.metrics);
        let of = |kind| vertices_with(&result.supports, |s| s == kind);
        v["supported_vertices"] = json!(vertices_with(&result.supports, |s| s != Support::Free));
        v["supports"] = json!({
            "fixed": of(Support::Fixed),
            "gliding": of(Support::Gliding { z_fixed: false }),
            "gliding_z_fixed": of(Support::Gliding { z_fixed: true }),
        });
        std::fs::write(path, format!("{v:#}\n"))
            .map_err(|e| format!("{}: cannot write: {e}", path.display()))?;
    }
    Ok(())
}

/// Remeshes design `source` of `app` through the remesh plugin (the one code path of the
/// command line, the pipeline and the playground), with a spinner naming the stage, and
/// returns the remeshed design's mesh, supports, corners and metrics.
pub fn run_plugin(
    app: &mut bevy_app::App,
    source: bevy_ecs::entity::Entity,
    guide: RemeshGuide,
    settings: RemeshSettings,
) -> Result<RemeshOutput, String> {
    let bar = ProgressBar::new_spinner();
    bar.set_style(
        ProgressStyle::with_template("{spinner} remesh: {msg}").map_err(|e| e.to_string())?,
    );
    let result = remesh_now(
        app,
        source,
        RemeshRequest { guide, settings },
        |stage, s| {
            bar.set_message(format!("{} ({s:.1} s)", stage.label()));
            bar.tick();
        },
    );
    bar.finish_and_clear();
    let e = result.map_err(|m| format!("remesh: {m}"))?;
    let w = app.world();
    let get = || -> Option<RemeshOutput> {
        Some(RemeshOutput {
            data: MeshData {
                mesh: w.get::<PolyMesh>(e)?.clone(),
                positions: w.get::<Positions>(e)?.0.clone(),
            },
            supports: w.get::<Supports>(e)?.0.clone(),
            corner: w.get::<BoundaryCorners>(e)?.0.clone(),
            metrics: w.get::<RemeshMetrics>(e)?.clone(),
        })
    };
    get().ok_or_else(|| "remesh: the remeshed design is incomplete".into())
}

/// Solves the scene (which must have `equilibrium`) so that its design carries the stress
/// estimate the `stress` guide reads; returns the design and its solved mesh.
fn solved_stress_design(
    app: &mut bevy_app::App,
    path: &Path,
) -> Result<(bevy_ecs::entity::Entity, MeshData), String> {
    let scene = crate::scene::Scene::load(path).map_err(|e| e.to_string())?;
    if !scene.constraints.iter().any(|(c, _)| c == "equilibrium") {
        return Err(format!(
            "{}: --guide stress needs the `equilibrium` constraint in the scene",
            path.display()
        ));
    }
    let world = app.world_mut();
    let e = scene.spawn(world);
    nervi_core::solver::solve(world, e, scene.settings.max_iterations, |_, _| {})
        .map_err(|e| format!("solver failed: {e}"))?;
    Ok((e, scene.solved_data(world, e)?))
}

/// Writes the scene of the remeshed mesh, ready for `nervi solve` (the post-optimization of
/// thesis step 4): the carried supports; from a source scene its loads, constraints and
/// settings (point loads and handles moved to the nearest output vertex); from a bare OBJ
/// planarity, closeness to that OBJ and fairness, as in `assets/scenes/dome.toml`.
fn remeshed_scene(
    source: Option<&Path>,
    input: &Path,
    data: &MeshData,
    result: &nervi_remesh::RemeshOutput,
    obj: &Path,
    scene: &Path,
) -> Result<(), String> {
    let dir = scene.parent().unwrap_or(Path::new("."));
    let mut spec = match source {
        Some(path) => SceneFile::load(path).map_err(|e| e.to_string())?,
        None => {
            let mut spec = SceneFile::default();
            spec.mesh.reference = Some(relative_path(dir, input)?);
            spec.constraints = [("planarity", 1.0), ("closeness", 0.01), ("fairness", 0.01)]
                .into_iter()
                .map(|(c, w)| (c.to_string(), w))
                .collect();
            spec.solver.iterations = Some(50);
            spec
        }
    };
    // The stress remesh follows the solved surface: closeness to the remeshed mesh itself.
    if source.is_some() {
        spec.mesh.reference = None;
    }
    spec.mesh.file = Some(relative_path(dir, obj)?);
    let nearest = |v: usize| nearest_vertex(&result.data.positions, data.positions[v]);
    for load in &mut spec.loads.point_kn {
        load.0 = nearest(load.0);
    }
    for h in &mut spec.handles {
        h.vertex = nearest(h.vertex);
    }
    let of = |kind| vertices_with(&result.supports, |s| s == kind);
    spec.supports = SupportSpec {
        boundary: Some("free".into()),
        fixed: of(Support::Fixed),
        gliding: of(Support::Gliding { z_fixed: false }),
        gliding_z_fixed: of(Support::Gliding { z_fixed: true }),
        free: Vec::new(),
    };
    spec.save(
        scene,
        &format!(
            "Remeshed from {} by `nervi remesh` (mean edge {:.3}),\n\
             supports carried over from the input boundary.\n\
             Post-optimize with `nervi solve {}`.",
            input.display(),
            result.metrics.edge_length_mean,
            scene.display()
        ),
    )
}

pub(crate) use nervi_remesh::plugin::nearest_vertex;

/// The vertices whose support satisfies `pick`, in order.
fn vertices_with(supports: &[Support], pick: impl Fn(Support) -> bool) -> Vec<usize> {
    (0..supports.len()).filter(|&v| pick(supports[v])).collect()
}

/// `to` relative to the directory `dir` (both made absolute first).
fn relative_path(dir: &Path, to: &Path) -> Result<PathBuf, String> {
    let abs = |p: &Path| -> Result<PathBuf, String> {
        let base = if p.as_os_str().is_empty() {
            Path::new(".")
        } else {
            p
        };
        std::path::absolute(base).map_err(|e| format!("{}: {e}", p.display()))
    };
    let (dir, to) = (abs(dir)?, abs(to)?);
    let (d, t): (Vec<_>, Vec<_>) = (dir.components().collect(), to.components().collect());
    let common = d.iter().zip(&t).take_while(|(a, b)| a == b).count();
    let mut rel = PathBuf::new();
    for _ in common..d.len() {
        rel.push("..");
    }
    for c in &t[common..] {
        rel.push(c);
    }
    Ok(rel)
}

/// The roofs of `nervi bench remesh`, with their exact height derivatives.
#[derive(Debug, Clone, Copy, PartialEq, clap::ValueEnum)]
pub enum BenchRoof {
    /// z = −(0.06 x² + 0.025 y²)/2 over 12 m × 8 m (`nervi_remesh::bench_roof`).
    Paraboloid,
    /// The 16 m × 16 m wave roof with nine umbilics (`nervi_remesh::wave_roof`).
    Wave,
}

impl BenchRoof {
    /// Default input cells per side and edge length.
    pub fn defaults(self) -> (usize, f64) {
        match self {
            Self::Paraboloid => (122, 0.3),
            Self::Wave => (80, 0.6),
        }
    }

    fn mesh(self, n: usize) -> MeshData {
        match self {
            Self::Paraboloid => nervi_remesh::bench_roof(n),
            Self::Wave => nervi_remesh::wave_roof(n),
        }
    }

    fn height(self, x: f64, y: f64) -> [f64; 6] {
        match self {
            Self::Paraboloid => {
                let (a, b) = (-0.06, -0.025);
                [(a * x * x + b * y * y) / 2.0, a * x, b * y, a, 0.0, b]
            }
            Self::Wave => nervi_remesh::wave_roof_height(x, y),
        }
    }
}

/// Relative anisotropy above which the exact principal directions count as defined (the
/// guide's full confidence, `UMBILIC_HIGH` in `nervi_remesh::guide`).
const DEFINED_ANISOTROPY: f64 = 0.5;

/// For `nervi bench remesh`: remeshes a benchmark roof of `2 n²`-ish triangles at `edge` and
/// returns the metrics (with the wall time in `seconds`) as one JSON object, plus the
/// alignment against the roof's exact principal directions (`exact_alignment_*`: edges more
/// than one edge length inside the plan's bounding box, where the relative anisotropy is at
/// least 0.5).
pub fn bench(roof: BenchRoof, n: usize, edge: f64, band: BoundaryBand) -> Result<Value, String> {
    if n == 0 {
        return Err("--grid must be positive".into());
    }
    let data = roof.mesh(n);
    let triangles = data.mesh.n_faces();
    let start = std::time::Instant::now();
    let r = remesh(
        &data,
        &Guide::Curvature { radius: None },
        &[],
        &RemeshSettings {
            boundary_band: band,
            ..RemeshSettings::new(edge)
        },
    )
    .map_err(|e| e.to_string())?;
    let seconds = start.elapsed().as_secs_f64();
    let (lo, hi) = nervi_core::mesh::bounding_box(&data.positions);
    let exact = nervi_remesh::metrics::alignment_against(&r.data, |q| {
        let inside =
            q.x > lo.x + edge && q.x < hi.x - edge && q.y > lo.y + edge && q.y < hi.y - edge;
        let f = roof.height(q.x, q.y);
        let (d, anisotropy) = nervi_remesh::graph_principal_direction(f);
        let normal = DVec3::new(-f[1], -f[2], 1.0).normalize();
        (inside && anisotropy >= DEFINED_ANISOTROPY).then_some((d, normal))
    });
    let mut v = metrics_json(&r.metrics);
    v["roof"] = json!(format!("{roof:?}").to_lowercase());
    v["input_triangles"] = json!(triangles);
    v["total_seconds"] = json!(seconds);
    v["exact_alignment_mean_deg"] = json!(exact.mean_deg);
    v["exact_alignment_p95_deg"] = json!(exact.p95_deg);
    v["exact_alignment_max_deg"] = json!(exact.max_deg);
    v["exact_alignment_edges"] = json!(exact.edges);
    Ok(v)
}

fn parse_guide(guide: &str, radius: Option<f64>, data: &MeshData) -> Result<RemeshGuide, String> {
    if let Some(r) = radius
        && !(r.is_finite() && r > 0.0)
    {
        return Err(format!("--radius {r} must be a positive length"));
    }
    match guide {
        "curvature" => Ok(RemeshGuide::Curvature { radius }),
        "stress" => Err(
            "--guide stress needs a scene with equilibrium (SCENE.toml), not a bare mesh: \
             the stress directions come from solving its force densities"
                .into(),
        ),
        path => read_field(Path::new(path), data).map(RemeshGuide::Field),
    }
}

fn read_field(path: &Path, data: &MeshData) -> Result<Guide, String> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        format!(
            "--guide {}: expected curvature, stress or a field JSON file ({e})",
            path.display()
        )
    })?;
    let v: Value = serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
    let (per, n) = if v.get("vertex_directions").is_some() {
        ("vertex", data.positions.len())
    } else if v.get("face_directions").is_some() {
        ("face", data.mesh.n_faces())
    } else {
        return Err(format!(
            "{}: needs \"vertex_directions\" or \"face_directions\"",
            path.display()
        ));
    };
    let dirs = v[format!("{per}_directions")]
        .as_array()
        .ok_or_else(|| format!("{}: {per}_directions must be an array", path.display()))?
        .iter()
        .enumerate()
        .map(|(i, d)| {
            let c: Option<Vec<f64>> = d
                .as_array()
                .map(|a| a.iter().filter_map(Value::as_f64).collect());
            match c.as_deref() {
                Some([x, y, z]) => Ok(DVec3::new(*x, *y, *z)),
                _ => Err(format!(
                    "{}: {per} direction {i} is not [x, y, z]",
                    path.display()
                )),
            }
        })
        .collect::<Result<Vec<_>, _>>()?;
    let weights = match v.get(format!("{per}_weights")) {
        None => vec![1.0; dirs.len()],
        Some(w) => w
            .as_array()
            .and_then(|a| a.iter().map(Value::as_f64).collect::<Option<Vec<_>>>())
            .ok_or_else(|| format!("{}: {per}_weights must be numbers", path.display()))?,
    };
    if dirs.len() != n || weights.len() != n {
        return Err(format!(
            "{}: {} directions and {} weights for {n} {per}s",
            path.display(),
            dirs.len(),
            weights.len()
        ));
    }
    if dirs.iter().all(|d| d.length_squared() == 0.0) || weights.iter().all(|&w| w == 0.0) {
        return Err(format!(
            "{}: the field is degenerate (all zero)",
            path.display()
        ));
    }
    Ok(if per == "vertex" {
        Guide::VertexField {
            directions: dirs,
            weights,
        }
    } else {
        Guide::FaceField {
            directions: dirs,
            weights,
        }
    })
}

pub fn metrics_json(m: &RemeshMetrics) -> Value {
    json!({
        "vertices": m.vertices,
        "faces": m.faces,
        "quad_fraction": m.quad_fraction,
        "singular_vertices": m.singular_vertices,
        "field_cones": m.field_cones,
        "alignment_mean_deg": m.alignment_mean_deg,
        "alignment_p95_deg": m.alignment_p95_deg,
        "alignment_max_deg": m.alignment_max_deg,
        "alignment_edges": m.alignment_edges,
        "field_alignment_mean_deg": m.field_alignment_mean_deg,
        "field_alignment_p95_deg": m.field_alignment_p95_deg,
        "largest_filled_hole": m.largest_filled_hole,
        "band": m.band,
        "edge_length_mean": m.edge_length_mean,
        "edge_length_cv": m.edge_length_cv,
        "min_corner_angle_deg": m.min_corner_angle_deg,
        "max_corner_angle_deg": m.max_corner_angle_deg,
        "hausdorff_relative": m.hausdorff_relative,
        "flipped_faces": m.flipped_faces,
        "folded_vertices": m.folded_vertices,
        "seconds": m.seconds,
    })
}
