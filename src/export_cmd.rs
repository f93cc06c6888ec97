//! `nervi export SCENE|MESH --gltf out.glb [--solve]`: the built gridshell (`nervi_build`) as a
//! glTF 2.0 binary (`nervi_gltf`). Node axes are made torsion free first; members are sized
//! from equilibrium's axial forces where the scene has equilibrium, else from the frame
//! analysis under the scene's loads.

use crate::analyze_cmd::{analyse_design, load, spawn_solved};
use nervi_analysis::FrameAnalysis;
use nervi_build::{AxesReport, BuildSettings, Gridshell, NodeAxisSettings, optimize_node_axes};
use nervi_core::prelude::*;
use nervi_core::schema::Supports;
use serde_json::{Value, json};
use std::path::PathBuf;
use std::time::Instant;

#[derive(clap::Args, Debug, Clone)]
pub struct ExportArgs {
    /// Scene (.toml) or quad/triangle mesh (.obj: boundary fixed, the default loads).
    pub input: PathBuf,
    /// The glTF 2.0 binary to write (.glb).
    #[arg(long)]
    pub gltf: PathBuf,
    /// Solve the scene first (its constraints, up to --iterations steps).
    #[arg(long)]
    pub solve: bool,
    /// Steps for --solve (default: the scene's).
    #[arg(long)]
    pub iterations: Option<usize>,
    /// Steps of the node-axis optimization.
    #[arg(long, default_value_t = 30)]
    pub axis_iterations: usize,
    /// Clear gap between glass and members (m).
    #[arg(long)]
    pub gap: Option<f64>,
    /// Glass thickness (m).
    #[arg(long)]
    pub glass: Option<f64>,
    /// Write the report (take-off, torsion, sizes, timings) as JSON.
    #[arg(long)]
    pub json: Option<PathBuf>,
}

/// The built gridshell of a scene and how it was found.
pub struct Built {
    pub gridshell: Gridshell,
    /// The (solved) design's vertex positions, the gridshell's nodes.
    pub positions: Vec<nervi_core::mesh::DVec3>,
    pub axes: AxesReport,
    pub forces_from: &'static str,
    pub vertices: usize,
    pub faces: usize,
    /// Seconds for the solve, the member forces, the node axes and the build.
    pub seconds: [(&'static str, f64); 4],
}

/// Everything one export computed.
pub struct Export {
    pub gridshell: Gridshell,
    pub axes: AxesReport,
    pub forces_from: &'static str,
    pub glb: Vec<u8>,
    pub report: Value,
}

pub fn run(args: ExportArgs) -> Result<(), String> {
    if args.gltf.extension().and_then(|e| e.to_str()) != Some("glb") {
        return Err(format!(
            "{}: --gltf writes a binary glTF; name it .glb",
            args.gltf.display()
        ));
    }
    let scene = load(&args.input)?;
    let mut settings = scene.build;
    if let Some(g) = args.gap {
        settings.gap_m = g;
    }
    if let Some(t) = args.glass {
        settings.glass_thickness_m = t;
    }
    let x = export(
        &scene,
        &settings,
        args.solve,
        args.iterations,
        args.axis_iterations,
    )?;
    std::fs::write(&args.gltf, &x.glb).map_err(|e| format!("{}: {e}", args.gltf.display()))?;
    print!("{}", table(&x));
    println!(
        "wrote {} ({:.1} MB)",
        args.gltf.display(),
        x.glb.len() as f64 / 1e6
    );
    if let Some(p) = &args.json {
        std::fs::write(p, format!("{:#}\n", x.report))
            .map_err(|e| format!("{}: {e}", p.display()))?;
    }
    Ok(())
}

/// Solves (if asked), finds the member forces and node axes, and builds the gridshell.
pub fn build_gridshell(
    scene: &crate::scene::Scene,
    settings: &BuildSettings,
    solve: bool,
    iterations: Option<usize>,
    axis_iterations: usize,
) -> Result<Built, String> {
    let t0 = Instant::now();
    let (mut app, e) = spawn_solved(scene, solve, iterations)?;
    let solve_s = t0.elapsed().as_secs_f64();
    let t = Instant::now();
    let (forces, forces_from) = if scene.has_equilibrium() {
        let o = nervi_equilibrium::outputs(app.world(), e)
            .ok_or("the scene has equilibrium but its solve left no force densities")?;
        (o.axial_forces, "equilibrium")
    } else {
        let r = analyse_design(&mut app, e, &FrameAnalysis::default())?;
        (
            r.solution.members.iter().map(|m| m.n).collect(),
            "frame analysis",
        )
    };
    let forces_s = t.elapsed().as_secs_f64();
    let world = app.world();
    let data = nervi_core::mesh::MeshData {
        mesh: world.get::<PolyMesh>(e).expect("design mesh").clone(),
        positions: world
            .get::<Positions>(e)
            .expect("design positions")
            .0
            .clone(),
    };
    let (mesh, p) = (&data.mesh, &data.positions);
    let supports = world.get::<Supports>(e).cloned();

    let t = Instant::now();
    let axes = optimize_node_axes(&data, NodeAxisSettings::default(), axis_iterations)?;
    let axes_s = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let g = nervi_build::build(
        mesh,
        p,
        &axes.axes,
        Some(&forces),
        supports.as_ref(),
        settings,
    )?;
    let build_s = t.elapsed().as_secs_f64();
    Ok(Built {
        gridshell: g,
        positions: data.positions,
        axes,
        forces_from,
        vertices: mesh.n_vertices(),
        faces: mesh.n_faces(),
        seconds: [
            ("solve", solve_s),
            ("forces", forces_s),
            ("node_axes", axes_s),
            ("build", build_s),
        ],
    })
}

/// Builds the gridshell (see [`build_gridshell`]) and writes it as a GLB.
pub fn export(
    scene: &crate::scene::Scene,
    settings: &BuildSettings,
    solve: bool,
    iterations: Option<usize>,
    axis_iterations: usize,
) -> Result<Export, String> {
    let t0 = Instant::now();
    let Built {
        gridshell: g,
        axes,
        forces_from,
        vertices,
        faces,
        seconds,
        ..
    } = build_gridshell(scene, settings, solve, iterations, axis_iterations)?;
    let mut takeoff = serde_json::Map::new();
    for (k, _, v, _) in g.takeoff() {
        takeoff.insert(k.into(), json!(v));
    }
    let torsion = json!({
        "torsion_normals_max_deg": axes.torsion_before_max_deg,
        "torsion_normals_mean_deg": axes.torsion_before_mean_deg,
        "torsion_max_deg": axes.torsion_max_deg,
        "torsion_mean_deg": axes.torsion_mean_deg,
        "axis_tilt_max_deg": axes.max_tilt_deg,
        "axis_iterations": axes.iterations,
    });
    let info = nervi_gltf::ExportInfo {
        name: scene.name.clone(),
        extras: json!({
            "source": scene.name,
            "units": "m",
            "member_forces_from": forces_from,
            "takeoff": takeoff,
            "node_axes": torsion,
        }),
    };
    let t = Instant::now();
    let glb = nervi_gltf::glb(&g, &info)?;
    let gltf_s = t.elapsed().as_secs_f64();
    let mut seconds: serde_json::Map<String, Value> =
        seconds.iter().map(|&(k, v)| (k.into(), json!(v))).collect();
    seconds.insert("gltf".into(), json!(gltf_s));
    seconds.insert("total".into(), json!(t0.elapsed().as_secs_f64()));
    let report = json!({
        "scene": scene.name,
        "vertices": vertices,
        "faces": faces,
        "member_forces_from": forces_from,
        "takeoff": takeoff,
        "node_axes": torsion,
        "glb_bytes": glb.len(),
        "seconds": seconds,
    });
    Ok(Export {
        gridshell: g,
        axes,
        forces_from,
        glb,
        report,
    })
}

fn table(x: &Export) -> String {
    let mut s = String::new();
    let a = &x.axes;
    s.push_str(&format!(
        "node axes: torsion max {:.3}° mean {:.4}° (vertex normals: max {:.3}° mean {:.4}°), \
         tilt ≤ {:.2}°, {} steps\n",
        a.torsion_max_deg,
        a.torsion_mean_deg,
        a.torsion_before_max_deg,
        a.torsion_before_mean_deg,
        a.max_tilt_deg,
        a.iterations
    ));
    s.push_str(&format!("members sized from {} forces\n", x.forces_from));
    for (_, label, v, unit) in x.gridshell.takeoff() {
        s.push_str(&format!("  {label:<34} {v:>12.3} {unit}\n"));
    }
    if !x.gridshell.no_panel.is_empty() {
        s.push_str(&format!(
            "warning: {} faces are too small for a panel at this gap: {:?}\n",
            x.gridshell.no_panel.len(),
            &x.gridshell.no_panel[..x.gridshell.no_panel.len().min(10)]
        ));
    }
    s
}
