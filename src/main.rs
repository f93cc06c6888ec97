//! The `nervi` command line: `solve` (headless form-finding) and `bench` (JSON timings).

#[cfg(feature = "viewer")]
mod view_cmd;

use clap::{Parser, Subcommand};
use nervi::bench::{GpBench, run_gp};
use nervi::report::{
    forces_csv, history_json, infeasibility_report, metrics_table, reactions_csv, residuals_csv,
    solve_json, worst_vertices_json,
};
use nervi::scene::{Scene, parse_constraint_list, parse_ordering};
use nervi_core::mesh::obj::{read_obj, write_obj};
use nervi_core::prelude::*;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

#[derive(Parser)]
#[command(
    name = "nervi",
    version,
    about = "Form-finding of freeform glass-and-steel gridshells"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Pipeline {
    /// Align stress and curvature (ch. 4), remesh along the aligned directions, post-optimize.
    Align(nervi::pipeline_cmd::AlignPipelineArgs),
}

#[derive(Subcommand)]
enum Command {
    /// Solve a scene (TOML) or a mesh (OBJ) headless and report the metrics.
    Solve {
        /// Scene file (.toml) or mesh (.obj).
        input: PathBuf,
        /// Write the resulting mesh (OBJ).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Write the metrics as JSON.
        #[arg(long)]
        json: Option<PathBuf>,
        /// Maximum number of iterations (default: the scene's, else 50).
        #[arg(long)]
        iterations: Option<usize>,
        /// For an OBJ input: constraints to apply, e.g. planarity,fairness,closeness.
        #[arg(long)]
        constraints: Option<String>,
        /// Weights, e.g. planarity=1,fairness=0.01.
        #[arg(long)]
        weights: Option<String>,
        /// Equilibrium: write member forces (CSV: i,j,force_density,axial_force_kN,length_m).
        #[arg(long)]
        forces: Option<PathBuf>,
        /// Equilibrium: write support reactions (CSV: vertex,rx_kN,ry_kN,rz_kN).
        #[arg(long)]
        reactions: Option<PathBuf>,
        /// Equilibrium: write the unbalanced force at every free vertex (CSV).
        #[arg(long)]
        residuals: Option<PathBuf>,
        /// Offset distance D in metres for --out-offset / --out-axes (conical: face offset,
        /// circular: vertex offset).
        #[arg(long)]
        offset: Option<f64>,
        /// Write the offset mesh at distance D (OBJ).
        #[arg(long)]
        out_offset: Option<PathBuf>,
        /// Write the node axes (CSV: vertex,ax,ay,az; unit offset directions).
        #[arg(long)]
        out_axes: Option<PathBuf>,
    },
    /// List every registered constraint and energy (name, kind, default weight, scene keys,
    /// metrics, description).
    Constraints {
        /// As JSON (an array of objects).
        #[arg(long)]
        json: bool,
    },
    /// Open the interactive form-finding playground.
    #[cfg(feature = "viewer")]
    View(view_cmd::ViewArgs),
    /// (This build has no playground: it was built without the `viewer` feature.)
    #[cfg(not(feature = "viewer"))]
    View {
        #[arg(trailing_var_arg = true, allow_hyphen_values = true, hide = true)]
        args: Vec<String>,
    },
    /// Remesh a surface into quads along principal curvature (or a given) field.
    Remesh(nervi::remesh_cmd::RemeshArgs),
    /// A material-minimizing gridshell (thesis §5.5–5.6) for a plan with boundary heights,
    /// supports and loads, compared with a fairness-only surface through the same boundary.
    Gridshell(nervi::gridshell_cmd::GridshellArgs),
    /// A volume-optimal 2D (Michell) truss for a polygon with boundary forces in equilibrium.
    Michell(nervi::michell_cmd::MichellArgs),
    /// Frame analysis of the gridshell: displacements, member forces, utilization (S235),
    /// axial work ratio, steel mass; optionally sized.
    Analyze(nervi::analyze_cmd::AnalyzeArgs),
    /// The built gridshell (torsion-free node axes, sized steel members, glass, nodes,
    /// plinths) as a glTF 2.0 binary, with its take-off.
    Export(nervi::export_cmd::ExportArgs),
    /// The thesis workflows end to end.
    Pipeline {
        #[command(subcommand)]
        what: Pipeline,
    },
    /// Benchmarks; each prints JSON lines.
    Bench {
        #[command(subcommand)]
        what: Bench,
    },
}

#[derive(Subcommand)]
enum Bench {
    /// Guided-projection steps on the noisy N×N quad dome.
    Gp {
        #[arg(long, default_value_t = 40)]
        grid: usize,
        #[arg(long, default_value_t = 20)]
        iterations: usize,
        #[arg(long, default_value = "planarity,fairness")]
        constraints: String,
        #[arg(long)]
        weights: Option<String>,
        /// auto, amd or nested_dissection.
        #[arg(long, default_value = "auto")]
        ordering: String,
        /// Instead of timings: the robustness table over sizes × noise × loads (planarity,
        /// equilibrium, fairness; steps to the thesis criteria, final values, seconds).
        #[arg(long)]
        table: bool,
        /// Sizes of the table (cells per side).
        #[arg(long, value_delimiter = ',', default_values_t = [10, 20, 40, 70, 100])]
        sizes: Vec<usize>,
        /// Noise amplitudes of the table, fractions of a cell.
        #[arg(long, value_delimiter = ',', default_values_t = [0.05, 0.1, 0.2])]
        noise: Vec<f64>,
    },
    /// Stress–curvature alignment steps on an elliptic dome over a disk (26 rings: 2,029
    /// vertices) or a square (44 × 44 cells: 2,025 vertices).
    Align {
        /// disk (rings of 3 × rings vertices: long, thin cells near the centre) or square (N × N
        /// cells split into triangles).
        #[arg(long, default_value = "disk")]
        plan: String,
        #[arg(long, default_value_t = 26)]
        rings: usize,
        /// Cells per side of the square plan.
        #[arg(long, default_value_t = 44)]
        cells: usize,
        #[arg(long, default_value_t = 10)]
        iterations: usize,
        /// auto, amd or nested_dissection.
        #[arg(long, default_value = "auto")]
        ordering: String,
        /// Raise ε after a rejected trial without trying half the step first
        /// (`[solver] backtrack = false`; the alignment backtracks by default).
        #[arg(long)]
        no_backtrack: bool,
        /// Run the whole bench this many times (fresh solver each) and end with the
        /// minimum, median and maximum of the runs' mean steps: this machine's speed drifts.
        #[arg(long, default_value_t = 1)]
        repeat: usize,
    },
    /// Total absolute curvature minimization of a bumpy saddle on N × N triangulated cells
    /// (N = 52: 2,809 vertices, the size of the thesis's table 6.1, 18 iterations).
    Curvature {
        #[arg(long, default_value_t = 52)]
        grid: usize,
        #[arg(long, default_value_t = 18)]
        iterations: usize,
        /// auto, amd or nested_dissection.
        #[arg(long, default_value = "auto")]
        ordering: String,
    },
    /// The material-minimizing gridshells of the bundled cases (assets/gridshell): the
    /// optimization's seconds, both quad gridshells' steel volumes and the saving.
    Gridshell {
        #[command(flatten)]
        post: nervi::gridshell_cmd::PostSettings,
    },
    /// The 2D Michell trusses of the bundled cases (assets/michell): volumes against their
    /// optima and the seconds of each step.
    Michell {
        /// Member length (default: each case's).
        #[arg(long)]
        edge: Option<f64>,
    },
    /// Frame analysis of an N × N quad dome (N = 100: 10,201 vertices, 20,200 members).
    Analysis {
        #[arg(long, default_value_t = 100)]
        grid: usize,
        /// Also run the fully stressed sizing.
        #[arg(long)]
        size: bool,
    },
    /// Built gridshell and GLB export of an N × N quad dome (N = 100: 10,000 faces).
    Export {
        #[arg(long, default_value_t = 100)]
        grid: usize,
    },
    /// Quad remeshing of the analytic 12 m × 8 m roof on N × 2N/3 cells (N = 122: 19,764 triangles).
    Remesh {
        /// paraboloid (default grid 122, edge 0.3) or wave (the 16 m wave roof with nine
        /// umbilics: grid 80, edge 0.6).
        #[arg(long, value_enum, default_value = "paraboloid")]
        roof: nervi::remesh_cmd::BenchRoof,
        #[arg(long)]
        grid: Option<usize>,
        #[arg(long)]
        edge: Option<f64>,
        /// Boundary band: `auto`, edge lengths, or `free` (see `nervi remesh --band`).
        #[arg(long, default_value_t = nervi_remesh::BoundaryBand::Auto, value_parser = nervi_remesh::BoundaryBand::parse)]
        band: nervi_remesh::BoundaryBand,
    },
}

fn main() -> ExitCode {
    // A bug must still end in one line, not a backtrace.
    std::panic::set_hook(Box::new(|info| {
        eprintln!("nervi: internal error: {info}");
    }));
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("nervi: error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<(), String> {
    match cli.command {
        Command::Solve {
            input,
            out,
            json,
            iterations,
            constraints,
            weights,
            forces,
            reactions,
            residuals,
            offset,
            out_offset,
            out_axes,
        } => solve(
            &input,
            Outputs {
                mesh: out,
                json,
                forces,
                reactions,
                residuals,
                offset,
                out_offset,
                out_axes,
            },
            iterations,
            constraints,
            weights,
        ),
        Command::Pipeline {
            what: Pipeline::Align(args),
        } => nervi::pipeline_cmd::run_align(args),
        Command::Bench {
            what:
                Bench::Gp {
                    grid,
                    iterations,
                    constraints,
                    weights,
                    ordering,
                    table,
                    sizes,
                    noise,
                },
        } => {
            if table {
                let t = nervi::bench::GpTable {
                    sizes,
                    noise,
                    ordering: parse_ordering(&ordering)?,
                    ..Default::default()
                };
                if t.sizes.contains(&0) || t.noise.iter().any(|n| !(n.is_finite() && *n >= 0.0)) {
                    return Err("--sizes must be positive and --noise finite and ≥ 0".into());
                }
                return nervi::bench::run_table(&t, |v| println!("{v}"));
            }
            if grid == 0 || iterations == 0 {
                return Err("--grid and --iterations must be positive".into());
            }
            let b = GpBench {
                grid,
                iterations,
                constraints: parse_constraint_list(&constraints, weights.as_deref())?,
                ordering: parse_ordering(&ordering)?,
            };
            run_gp(&b, |v| println!("{v}"))
        }
        Command::Bench {
            what:
                Bench::Align {
                    plan,
                    rings,
                    cells,
                    iterations,
                    ordering,
                    no_backtrack,
                    repeat,
                },
        } => {
            let plan = match plan.as_str() {
                "disk" => nervi::bench::AlignPlan::Disk { rings },
                "square" => nervi::bench::AlignPlan::Square { cells },
                other => return Err(format!("--plan {other}: expected disk or square")),
            };
            let ordering = parse_ordering(&ordering)?;
            if repeat == 0 {
                return Err("--repeat must be at least 1".into());
            }
            let mut summaries = Vec::new();
            for _ in 0..repeat {
                let backtrack = no_backtrack.then_some(false);
                nervi::bench::run_align(plan, iterations, ordering, backtrack, |v| {
                    println!("{v}");
                    if v["summary"] == true {
                        summaries.push(v);
                    }
                })?;
            }
            if repeat > 1 {
                println!("{}", nervi::bench::repeat_summary(&summaries));
            }
            Ok(())
        }
        Command::Bench {
            what:
                Bench::Curvature {
                    grid,
                    iterations,
                    ordering,
                },
        } => nervi::bench::run_curvature(grid, iterations, parse_ordering(&ordering)?, |v| {
            println!("{v}")
        }),
        Command::Bench {
            what: Bench::Gridshell { post },
        } => nervi::bench::run_gridshell(post, |v| println!("{v}")),
        Command::Bench {
            what: Bench::Michell { edge },
        } => nervi::bench::run_michell(edge, |v| println!("{v}")),
        Command::Bench {
            what: Bench::Analysis { grid, size },
        } => {
            if grid == 0 {
                return Err("--grid must be positive".into());
            }
            nervi::bench::run_analysis(grid, size, |v| println!("{v}"))
        }
        Command::Bench {
            what: Bench::Export { grid },
        } => {
            if grid == 0 {
                return Err("--grid must be positive".into());
            }
            nervi::bench::run_export(grid, |v| println!("{v}"))
        }
        Command::Bench {
            what:
                Bench::Remesh {
                    roof,
                    grid,
                    edge,
                    band,
                },
        } => {
            let (n, h) = roof.defaults();
            println!(
                "{}",
                nervi::remesh_cmd::bench(roof, grid.unwrap_or(n), edge.unwrap_or(h), band)?
            );
            Ok(())
        }
        Command::Export(args) => nervi::export_cmd::run(args),
        #[cfg(feature = "viewer")]
        Command::View(args) => view_cmd::run(args),
        Command::Constraints { json } => {
            let registry = nervi::scene::registry();
            if json {
                println!("{:#}", nervi::report::constraints_json(&registry));
            } else {
                print!("{}", nervi::report::constraints_table(&registry));
            }
            Ok(())
        }
        #[cfg(not(feature = "viewer"))]
        Command::View { .. } => Err(
            "this nervi was built without the playground (cargo feature `viewer`); \
             build it with `cargo build --release` to use `nervi view`"
                .into(),
        ),
        Command::Remesh(args) => nervi::remesh_cmd::run(args),
        Command::Michell(args) => nervi::michell_cmd::run_cmd(args),
        Command::Gridshell(args) => nervi::gridshell_cmd::run_cmd(args),
        Command::Analyze(args) => nervi::analyze_cmd::run(args),
    }
}

fn load(
    input: &Path,
    constraints: Option<String>,
    weights: Option<String>,
) -> Result<Scene, String> {
    let ext = input.extension().and_then(|e| e.to_str()).unwrap_or("");
    match ext {
        "toml" => {
            if constraints.is_some() || weights.is_some() {
                return Err(
                    "--constraints/--weights apply to OBJ input; a scene lists its own".into(),
                );
            }
            Scene::load(input).map_err(|e| e.to_string())
        }
        "obj" => {
            let list = constraints.ok_or(
                "an OBJ input needs --constraints, e.g. --constraints planarity,fairness,closeness",
            )?;
            let data = read_obj(input).map_err(|e| e.to_string())?;
            let name = input
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            Scene::from_mesh(
                &name,
                data,
                parse_constraint_list(&list, weights.as_deref())?,
            )
        }
        _ => Err(format!(
            "{}: expected a .toml scene or an .obj mesh",
            input.display()
        )),
    }
}

/// Files `nervi solve` writes.
struct Outputs {
    offset: Option<f64>,
    out_offset: Option<PathBuf>,
    out_axes: Option<PathBuf>,
    mesh: Option<PathBuf>,
    json: Option<PathBuf>,
    forces: Option<PathBuf>,
    reactions: Option<PathBuf>,
    residuals: Option<PathBuf>,
}

/// Which offset a conical (face offset) or circular (vertex offset) design has.
#[derive(Debug, Clone, Copy)]
enum OffsetKind {
    Face,
    Vertex,
}

/// The offset `--out-offset`/`--out-axes` ask for, checked before the solve.
fn offset_request(scene: &Scene, files: &Outputs) -> Result<Option<(OffsetKind, f64)>, String> {
    let wants = files.out_offset.is_some() || files.out_axes.is_some();
    let d = match (files.offset, wants) {
        (None, false) => return Ok(None),
        (Some(_), false) => {
            return Err("--offset needs --out-offset OFFSET.obj or --out-axes AXES.csv".into());
        }
        (None, true) => return Err("--out-offset and --out-axes need --offset D (metres)".into()),
        (Some(d), true) if !(d.is_finite() && d != 0.0) => {
            return Err(format!(
                "--offset {d}: expected a non-zero distance in metres"
            ));
        }
        (Some(d), true) => d,
    };
    let has = |n: &str| scene.constraints.iter().any(|(c, _)| c == n);
    match (has("conical"), has("circular")) {
        (true, false) => Ok(Some((OffsetKind::Face, d))),
        (false, true) => Ok(Some((OffsetKind::Vertex, d))),
        (true, true) => Err(
            "--offset: the design is both conical (face offset) and circular (vertex offset); \
             solve it with one of them"
                .into(),
        ),
        (false, false) => Err(
            "--offset needs `conical` (face offset) or `circular` (vertex offset) among the \
             constraints"
                .into(),
        ),
    }
}

fn write(path: &Path, text: &str) -> Result<(), String> {
    std::fs::write(path, text).map_err(|e| format!("{}: cannot write: {e}", path.display()))
}

fn solve(
    input: &Path,
    files: Outputs,
    iterations: Option<usize>,
    constraints: Option<String>,
    weights: Option<String>,
) -> Result<(), String> {
    let scene = load(input, constraints, weights)?;
    if scene.constraints.is_empty() {
        return Err(format!("{}: no constraints to solve", input.display()));
    }
    let wants_forces = [&files.forces, &files.reactions, &files.residuals]
        .iter()
        .any(|f| f.is_some());
    if wants_forces && !scene.has_equilibrium() {
        return Err(format!(
            "{}: --forces, --reactions and --residuals need the `equilibrium` constraint",
            input.display()
        ));
    }
    let offset_kind = offset_request(&scene, &files)?;
    let max_iterations = iterations.unwrap_or(scene.settings.max_iterations);
    let mut app = nervi::headless_app();
    let world = app.world_mut();
    let e = scene.spawn(world);
    let bar = nervi::report::step_bar(max_iterations, "")?;
    let start = Instant::now();
    let mut per_step = Vec::new();
    let result = nervi_core::solver::solve(world, e, max_iterations, |r, m| {
        bar.set_position(r.iteration as u64);
        bar.set_message(format!(
            "merit {:.3e}, ε {:.1e}, residual {:.2e}, step {:.2e}",
            r.merit, r.epsilon, r.max_residual, r.step_size
        ));
        per_step.push(m.clone());
    });
    bar.finish_and_clear();
    let stats = result.map_err(|e| format!("solver failed: {e}"))?;
    let seconds = start.elapsed().as_secs_f64();
    let metrics = world.get::<Metrics>(e).cloned().unwrap_or_default();
    print!("{}", metrics_table(&stats, &metrics));
    let statics = if scene.has_equilibrium() {
        nervi_equilibrium::outputs(world, e)
    } else {
        None
    };
    if let Some(o) = &statics
        && let Some(report) = infeasibility_report(o)
    {
        print!("{report}");
    }
    if let Some(path) = &files.mesh {
        let p = &world.get::<Positions>(e).expect("design has positions").0;
        write_obj(path, &scene.data.mesh, p).map_err(|e| e.to_string())?;
    }
    if let Some((kind, d)) = offset_kind {
        let p = &world.get::<Positions>(e).expect("design has positions").0;
        let mesh = &scene.data.mesh;
        let moved = match kind {
            OffsetKind::Face => nervi_geometry::offset::face_offset(mesh, p, d).0,
            OffsetKind::Vertex => nervi_geometry::offset::vertex_offset(mesh, p, d),
        };
        if let Some(path) = &files.out_offset {
            write_obj(path, mesh, &moved).map_err(|e| e.to_string())?;
        }
        if let Some(path) = &files.out_axes {
            let mut text = String::from("vertex,ax,ay,az\n");
            for (v, (a, b)) in p.iter().zip(&moved).enumerate() {
                let n = ((*b - *a) / d).normalize_or_zero();
                text.push_str(&format!("{v},{},{},{}\n", n.x, n.y, n.z));
            }
            write(path, &text)?;
        }
    }
    if let Some(path) = &files.json {
        let mut v = solve_json(&stats, &metrics, seconds);
        v["history"] = history_json(&stats, &per_step);
        if let Some(o) = &statics {
            v["equilibrium_worst_vertices"] = worst_vertices_json(o, 10);
        }
        write(path, &format!("{v:#}\n"))?;
    }
    if wants_forces && statics.is_none() {
        return Err("the solve left no force densities to write".into());
    }
    if let Some(o) = &statics {
        for (path, text) in [
            (&files.forces, forces_csv(&scene.data.mesh, o)),
            (&files.reactions, reactions_csv(o)),
            (&files.residuals, residuals_csv(o)),
        ] {
            if let Some(path) = path {
                write(path, &text)?;
            }
        }
    }
    Ok(())
}
