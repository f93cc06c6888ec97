//! The playground on an OBJ mesh without the `nervi` application (for working on the viewer
//! itself): boundary fixed, planarity + fairness + closeness, and with `--equilibrium` the
//! equilibrium constraint under self-weight and an area load.
//!
//! `cargo run --release -p nervi_render --example playground -- assets/meshes/dome_20x20.obj
//! [--equilibrium] [--play] [--screenshot out.png --frames 30]`

use bevy_app::App;
use nervi_core::mesh::obj::read_obj;
use nervi_core::prelude::*;
use nervi_geometry::{Closeness, Fairness, FixedVertices, Planarity};
use nervi_render::{LoadedDesign, ViewerConfig};
use std::path::PathBuf;

fn main() -> Result<(), String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mesh = args.iter().find(|a| a.ends_with(".obj")).ok_or(
        "usage: playground MESH.obj [--equilibrium] [--play] [--screenshot PNG --frames N]",
    )?;
    let value = |flag: &str| {
        args.iter()
            .position(|a| a == flag)
            .and_then(|i| args.get(i + 1))
            .cloned()
    };
    let equilibrium = args.iter().any(|a| a == "--equilibrium");
    let data = read_obj(std::path::Path::new(mesh)).map_err(|e| e.to_string())?;
    let mut app = App::new();
    app.add_plugins((
        nervi_core::NerviCorePlugin,
        nervi_geometry::NerviGeometryPlugin,
        nervi_equilibrium::NerviEquilibriumPlugin,
    ));
    let world = app.world_mut();
    let e = spawn_design(world, "playground", data.clone());
    let supports = Supports::boundary(&data.mesh, Support::Fixed);
    world.entity_mut(e).insert((
        supports,
        Loads {
            self_weight_kn_per_m: 0.5,
            area_kn_per_m2: 1.5,
            point_kn: Vec::new(),
        },
        FixedVertices::default(),
        Planarity { weight: 1.0 },
        Fairness::new(0.01),
        Closeness::new(0.01),
    ));
    if equilibrium {
        world
            .entity_mut(e)
            .insert(nervi_equilibrium::Equilibrium::default());
    }
    let design = LoadedDesign {
        world: std::mem::take(world),
        entity: e,
        label: mesh.clone(),
    };
    let config = ViewerConfig {
        screenshot: value("--screenshot").map(|p| {
            let frames = value("--frames").and_then(|f| f.parse().ok()).unwrap_or(30);
            (PathBuf::from(p), frames)
        }),
        play: args.iter().any(|a| a == "--play"),
        window_size: (1024, 640),
        ..Default::default()
    };
    nervi_render::run_viewer(design, config)
}
