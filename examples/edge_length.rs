//! How to write a Nervi constraint: uniform panel size, a plugin in one file outside `src/`.
//!
//! The component, its `Constraint` impl (everything user-facing is declared there: name,
//! description, default weight, scene table, metrics), a plugin that registers it, and tests
//! that use it the three ways a user does: from a scene file (`[constraints] edge_length = 1`
//! and its table `[edge_length] target = 1.2`), from `--constraints edge_length` with
//! `--weights`, and in the playground's panel. Nothing in `src/` names it. Run it with
//! `cargo run --release --example edge_length`.
//!
//! The constraint asks every edge to have the target length ℓ: |vᵢ − vⱼ|² − ℓ² = 0, a quadratic
//! equation, divided by L² (the design's length scale) to make it dimensionless. Without a
//! target it keeps the mean edge length of the initial shape.

use bevy_app::{App, Plugin};
use bevy_ecs::prelude::*;
use nervi::scene::{Scene, parse_constraint_list_with};
use nervi_core::mesh::primitives::noisy_quad_dome;
use nervi_core::prelude::*;
use nervi_core::solver::{TermRegistry, entries};

#[derive(Component, Default, Debug, Clone, PartialEq)]
pub struct EdgeLength {
    pub weight: f64,
    /// Target length in metres (`None`: the initial mean edge length).
    pub target: Option<f64>,
}

/// `[edge_length]` in a scene file.
#[derive(serde::Deserialize, serde::Serialize, Default)]
#[serde(deny_unknown_fields)]
struct Table {
    target: Option<f64>,
}

impl EdgeLength {
    fn target(&self, design: &DesignRef) -> f64 {
        self.target
            .unwrap_or_else(|| design.mesh.mean_edge_length(design.initial))
    }
}

impl Constraint for EdgeLength {
    const NAME: &'static str = "edge_length";
    const DESCRIPTION: &'static str = "uniform panel size: every edge of the target length";
    const DEFAULT_WEIGHT: f64 = 0.5;
    const SCENE_KEYS: &'static [&'static str] = &["target"];
    const METRICS: &'static [&'static str] = &["edge_length_max_dev_mm"];

    fn weight(&self) -> f64 {
        self.weight
    }

    fn set_weight(&mut self, weight: f64) {
        self.weight = weight;
    }

    fn from_scene(weight: f64, table: Option<&serde_json::Value>) -> Result<Self, String> {
        let t: Table = nervi_core::solver::parse_scene_table(Self::NAME, table)?;
        if let Some(l) = t.target
            && !(l.is_finite() && l > 0.0)
        {
            return Err(format!(
                "[edge_length] target = {l} must be a positive length"
            ));
        }
        Ok(Self {
            weight,
            target: t.target,
        })
    }

    fn scene_table(&self) -> Option<serde_json::Value> {
        self.target.map(|t| serde_json::json!({ "target": t }))
    }

    fn rows(&self, design: &DesignRef, x: &Vars, out: &mut Rows) {
        let mesh = design.mesh;
        let target = self.target(design);
        let inv_l2 = 1.0 / (design.length_scale * design.length_scale);
        out.par_fill(mesh.n_edges(), |e, out| {
            let [i, j] = mesh.edge(e);
            let d = x.position(j) - x.position(i);
            let e = entries::difference(x.position_cols(j), x.position_cols(i), 2.0 * d * inv_l2);
            out.push(&e, (d.length_squared() - target * target) * inv_l2);
        });
    }

    fn metrics(&self, design: &DesignRef, x: &Vars, out: &mut Metrics) {
        let (p, target) = (x.positions(), self.target(design));
        let dev = (0..design.mesh.n_edges())
            .map(|e| (design.mesh.edge_length(&p, e) - target).abs())
            .fold(0.0, f64::max);
        out.push(
            Self::NAME,
            "edge_length_max_dev_mm",
            "max edge length deviation",
            1e3 * dev,
            "mm",
        );
    }
}

/// The plugin: registration is all it takes.
pub struct EdgeLengthPlugin;

impl Plugin for EdgeLengthPlugin {
    fn build(&self, app: &mut App) {
        app.add_constraint::<EdgeLength>();
    }
}

/// The `nervi` command's plugins plus this one.
fn app() -> App {
    let mut app = nervi::headless_app();
    app.add_plugins(EdgeLengthPlugin);
    app
}

fn registry(app: &App) -> TermRegistry {
    app.world().resource::<TermRegistry>().clone()
}

/// Solves `scene` in `app` for 20 steps and returns the max deviation (mm) from `target` of
/// the input's edges and of the result's (the metric).
fn solve_scene(app: &mut App, scene: &Scene, target: f64) -> (f64, f64) {
    let (mesh, p) = (&scene.data.mesh, &scene.data.positions);
    let before = (0..mesh.n_edges())
        .map(|e| (mesh.edge_length(p, e) - target).abs())
        .fold(0.0, f64::max);
    let e = scene.spawn(app.world_mut());
    solve(app.world_mut(), e, 20, |_, _| {}).expect("solve");
    let after = app
        .world()
        .get::<Metrics>(e)
        .unwrap()
        .get("edge_length_max_dev_mm")
        .unwrap();
    (1e3 * before, after)
}

/// The mean edge length of the example dome (the length the constraint keeps by default).
fn mean_edge() -> f64 {
    let d = noisy_quad_dome(12, 12.0, 5);
    d.mesh.mean_edge_length(&d.positions)
}

fn main() {
    let mut app = app();
    let list = parse_constraint_list_with(&registry(&app), "edge_length,closeness", None)
        .expect("registered");
    let scene = Scene::from_mesh_with(
        "example",
        noisy_quad_dome(12, 12.0, 5),
        list,
        &registry(&app),
    )
    .expect("scene");
    let (before, after) = solve_scene(&mut app, &scene, mean_edge());
    println!("max edge length deviation: {before:.1} mm -> {after:.1} mm");
}

#[cfg(test)]
mod tests {
    use super::*;
    use nervi_core::solver::fd::{FdOptions, check_constraint};

    fn tmp(name: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("nervi-example-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir.join(name)
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let mut app = app();
        let e = spawn_design(app.world_mut(), "t", noisy_quad_dome(3, 3.0, 1));
        app.world_mut().entity_mut(e).insert(EdgeLength {
            weight: 1.0,
            target: Some(1.0),
        });
        check_constraint::<EdgeLength>(app.world(), e, FdOptions::default()).assert_ok(1e-6);
    }

    /// A scene file names it in `[constraints]` and gives its table; the loader knows it from
    /// the registry alone, and a bad table is a one-line error at load time.
    #[test]
    fn works_from_a_scene_file() {
        let mut app = app();
        let path = tmp("edge_length.toml");
        let target = mean_edge();
        let text = format!(
            "[mesh]\nprimitive = \"noisy_quad_dome\"\nn = 12\nspan = 12.0\nseed = 5\n\
             [supports]\nboundary = \"fixed\"\n\
             [constraints]\nedge_length = 1.0\ncloseness = 0.1\n\
             [edge_length]\ntarget = {target}\n"
        );
        std::fs::write(&path, &text).unwrap();
        let scene = Scene::load_with(&path, &registry(&app)).expect("loads");
        assert_eq!(scene.tables["edge_length"]["target"], target);
        let (before, after) = solve_scene(&mut app, &scene, target);
        assert!(after < 0.3 * before, "{before} mm -> {after} mm");
        // Without the plugin the name is unknown; a bad table is refused.
        let err = Scene::load(&path).unwrap_err().to_string();
        assert!(err.contains("unknown constraint `edge_length`"), "{err}");
        std::fs::write(
            &path,
            text.replace(&format!("target = {target}"), "target = -1"),
        )
        .unwrap();
        let err = Scene::load_with(&path, &registry(&app))
            .unwrap_err()
            .to_string();
        assert!(err.contains("[edge_length] target = -1"), "{err}");
    }

    /// `--constraints edge_length,closeness --weights edge_length=2`: the default weight and
    /// the name come from the registration.
    #[test]
    fn works_from_the_constraint_list() {
        let mut app = app();
        let r = registry(&app);
        let list = parse_constraint_list_with(&r, "edge_length,closeness", None).unwrap();
        assert_eq!(
            list[0],
            ("edge_length".to_string(), 0.5),
            "the declared default"
        );
        let list =
            parse_constraint_list_with(&r, "edge_length,closeness", Some("edge_length=2")).unwrap();
        assert_eq!(list[0].1, 2.0);
        let scene = Scene::from_mesh_with("t", noisy_quad_dome(12, 12.0, 5), list, &r).unwrap();
        let (before, after) = solve_scene(&mut app, &scene, mean_edge());
        assert!(after < 0.3 * before, "{before} mm -> {after} mm");
        assert!(
            r.entry("edge_length")
                .unwrap()
                .description
                .contains("panel size")
        );
    }

    /// The playground's panel lists it with its weight and writes a new weight back.
    #[cfg(feature = "viewer")]
    #[test]
    fn appears_in_the_panel() {
        use nervi_render::design_state::{Dirty, apply, capture};
        let mut app = app();
        let r = registry(&app);
        let list = parse_constraint_list_with(&r, "edge_length", None).unwrap();
        let scene = Scene::from_mesh_with("t", noisy_quad_dome(4, 4.0, 5), list, &r).unwrap();
        let e = scene.spawn(app.world_mut());
        let mut state = capture(app.world(), e).unwrap();
        let t = state
            .terms
            .iter_mut()
            .find(|t| t.name == "edge_length")
            .unwrap();
        assert_eq!(t.weight, 0.5);
        assert!(t.description.contains("panel size"));
        t.weight = 3.0;
        let dirty = Dirty {
            terms: true,
            ..Default::default()
        };
        apply(app.world_mut(), e, &state, dirty);
        assert_eq!(app.world().get::<EdgeLength>(e).unwrap().weight, 3.0);
    }

    /// Another type under a name already taken is refused at registration.
    #[derive(Component, Default)]
    struct Impostor;

    impl Constraint for Impostor {
        const NAME: &'static str = "planarity";
        const DESCRIPTION: &'static str = "not planarity";
        fn weight(&self) -> f64 {
            1.0
        }
        fn set_weight(&mut self, _: f64) {}
        fn rows(&self, _: &DesignRef, _: &Vars, _: &mut Rows) {}
    }

    #[test]
    #[should_panic(expected = "two constraints are registered as `planarity`")]
    fn a_taken_name_is_an_error() {
        app().add_constraint::<Impostor>();
    }
}
