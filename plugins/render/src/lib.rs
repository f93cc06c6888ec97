//! Nervi viewer: the real-time form-finding playground (DESIGN §1, `nervi view`).
//!
//! The design is solved in its own headless `World` in the background ([`solver_host`]); the
//! bevy app here draws a [`solver_host::Snapshot`] of it ([`viewport`], [`overlays`]), turns
//! mouse and keys into edits ([`interaction`]) that are undoable ([`undo`],
//! [`design_state`]), and shows the egui side panel ([`panel`]). Pure logic (colour maps,
//! picking, camera framing, undo, mesh buffers) is separate from the systems and unit-tested.

pub mod camera;
pub mod colormap;
pub mod design_state;
pub mod interaction;
pub mod mesh_build;
pub mod overlays;
mod panel;
pub mod picking;
pub mod remesh;
pub mod screenshot;
pub mod solver_host;
pub mod undo;
pub mod viewport;
pub mod walk;
pub mod zebra;

pub use overlays::{
    Cross, CrossField, CrossFieldSource, EdgeScalar, EdgeScalarReader, EdgeScalarSource,
    FaceScalar, FaceScalarReader, FaceScalarSource, OverlaySources,
};
pub use solver_host::LoadedDesign;

use bevy::prelude::*;
use bevy::window::{PresentMode, WindowResolution};
use bevy_egui::{EguiPlugin, EguiPrimaryContextPass};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Loads a scene or mesh file into a solver world (the application knows the file formats
/// and the plugin set; the viewer does not).
#[derive(Resource, Clone)]
pub struct DesignLoader(pub Arc<LoadFn>);

pub type LoadFn = dyn Fn(&Path) -> Result<LoadedDesign, String> + Send + Sync;

/// How to run the viewer.
pub struct ViewerConfig {
    pub loader: Option<DesignLoader>,
    pub overlays: OverlaySources,
    /// Write a screenshot after this many frames and exit.
    pub screenshot: Option<(PathBuf, u32)>,
    /// Start with the solver running.
    pub play: bool,
    pub window_size: (u32, u32),
    /// Start with the faces coloured by the face scalar of this name (if the design has it).
    pub face_scalar: Option<String>,
    /// Start with the beams coloured by the edge scalar of this name (if the design has it;
    /// `axial_force`, the default, is the force colouring).
    pub edge_scalar: Option<String>,
    /// Start with the reflection-line (zebra) view of the faces.
    pub zebra: bool,
    /// Remesh panel actions at start-up (`--remesh-preview`, `--remesh EDGE`, …).
    pub remesh: remesh::RemeshStart,
    /// Prepares each remeshed design before it is shown.
    pub on_remeshed: Option<remesh::RemeshedHook>,
}

impl Default for ViewerConfig {
    fn default() -> Self {
        Self {
            loader: None,
            overlays: OverlaySources::default(),
            screenshot: None,
            play: false,
            window_size: (1440, 900),
            face_scalar: None,
            edge_scalar: None,
            zebra: false,
            remesh: Default::default(),
            on_remeshed: None,
        }
    }
}

/// The viewer's systems and resources (needs `DefaultPlugins` and `EguiPlugin`).
pub struct NerviRenderPlugin;

impl Plugin for NerviRenderPlugin {
    fn build(&self, app: &mut App) {
        app.add_plugins(zebra::ZebraPlugin);
        use camera::*;
        app.init_resource::<FrameRequest>()
            .init_resource::<PointerCapture>()
            .init_resource::<viewport::ViewSettings>()
            .init_resource::<viewport::LegendInfo>()
            .init_resource::<viewport::PanelWidth>()
            .init_resource::<overlays::Hover>()
            .init_resource::<overlays::OverlaySources>()
            .init_resource::<interaction::Tool>()
            .init_resource::<interaction::Drag>()
            .init_resource::<panel::PanelState>()
            .init_resource::<remesh::RemeshPanel>()
            .add_systems(Startup, viewport::setup_viewport)
            .add_systems(EguiPrimaryContextPass, panel::side_panel)
            .add_systems(
                Update,
                (
                    interaction::update_pointer_capture,
                    interaction::keyboard_shortcuts,
                    interaction::pointer_interaction,
                    camera_controls,
                    solver_host::collect_steps,
                    remesh::drive_remesh,
                    solver_host::start_steps,
                    viewport::fit_camera,
                    apply_orbit,
                    viewport::update_design_meshes,
                    overlays::draw_overlays,
                    remesh::draw_field_preview,
                )
                    .chain(),
            );
    }
}

/// An app with bevy's default plugins on one `width × height` window (scale factor 1, no
/// vsync, quiet logs) and egui: the playground's and the walkthrough's base.
pub(crate) fn window_app(title: String, (w, h): (u32, u32)) -> App {
    let mut app = App::new();
    app.add_plugins(
        DefaultPlugins
            .set(WindowPlugin {
                primary_window: Some(Window {
                    title,
                    resolution: WindowResolution::new(w, h).with_scale_factor_override(1.0),
                    present_mode: PresentMode::AutoNoVsync,
                    ..default()
                }),
                ..default()
            })
            .set(bevy::log::LogPlugin {
                level: bevy::log::Level::WARN,
                filter: "wgpu=error,naga=warn,bevy_render=warn,bevy_winit=warn".into(),
                ..default()
            }),
    )
    .add_plugins(EguiPlugin::default());
    app
}

/// Opens the playground on `design` and runs until the window is closed (or the screenshot
/// is written).
pub fn run_viewer(design: LoadedDesign, config: ViewerConfig) -> Result<(), String> {
    let title = format!("Nervi — {}", design.label);
    if let Some(g) = &config.remesh.guide {
        let names = design
            .world
            .get_resource::<nervi_remesh::RemeshGuides>()
            .map(|r| r.names())
            .unwrap_or_default();
        if g != remesh::CURVATURE && !names.contains(g) {
            return Err(format!(
                "--remesh-guide {g}: no such guide (the viewer has: {}{})",
                remesh::CURVATURE,
                names.iter().map(|k| format!(", {k}")).collect::<String>()
            ));
        }
    }
    let (host, mut edits, snapshot) = solver_host::host_design(design, &config.overlays)?;
    edits.dirty = Default::default();
    let mut host = host;
    host.running = config.play;
    let face_names: Vec<&str> = config
        .overlays
        .faces
        .iter()
        .map(|s| s.name.as_str())
        .collect();
    let face_scalar = pick_source(
        "--faces",
        "planarity",
        &[],
        &face_names,
        config.face_scalar.as_deref(),
    )?;
    let edge_names: Vec<&str> = config
        .overlays
        .edges
        .iter()
        .map(|s| s.name.as_str())
        .collect();
    let edge_scalar = pick_source(
        "--members",
        "axial_force",
        &["axial", "force"],
        &edge_names,
        config.edge_scalar.as_deref(),
    )?;
    let mut app = window_app(title, config.window_size);
    app.add_plugins(NerviRenderPlugin)
        .insert_resource(config.overlays)
        .insert_resource(viewport::ViewSettings {
            face_scalar,
            // The members coloured, the faces step back unless a face colouring was asked for.
            plain_faces: edge_scalar.is_some() && config.face_scalar.is_none(),
            edge_scalar,
            zebra: config.zebra,
            ..Default::default()
        })
        .insert_resource(remesh::RemeshPanel::new(config.remesh))
        .insert_resource(host)
        .insert_resource(edits)
        .insert_resource(snapshot)
        .insert_resource(camera::FrameRequest(true));
    if let Some(loader) = config.loader {
        app.insert_resource(loader);
    }
    if let Some(hook) = config.on_remeshed {
        app.insert_resource(hook);
    }
    let capture = config.screenshot.map(|(path, frames)| {
        screenshot::add_to(&mut app, screenshot::ScreenshotPlan::new(path, frames))
    });
    let exit = app.run();
    if let Some(err) = capture.and_then(|c| c.get()) {
        return Err(err);
    }
    match exit {
        AppExit::Success => Ok(()),
        AppExit::Error(code) => Err(format!("the viewer exited with code {code}")),
    }
}

/// The index among the registered `names` of the colouring `wanted` by `flag`: `None` for
/// the built-in `default` (or one of its `aliases`, or no flag), an error listing every name
/// for an unknown one.
pub fn pick_source(
    flag: &str,
    default: &str,
    aliases: &[&str],
    names: &[&str],
    wanted: Option<&str>,
) -> Result<Option<usize>, String> {
    let Some(name) = wanted else {
        return Ok(None);
    };
    if name == default || aliases.contains(&name) {
        return Ok(None);
    }
    names
        .iter()
        .position(|&s| s == name)
        .map(Some)
        .ok_or_else(|| {
            format!(
                "{flag} {name}: no such colouring (the viewer has: {default}{})",
                names.iter().map(|k| format!(", {k}")).collect::<String>()
            )
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn colourings_are_picked_by_name_or_refused_with_the_list() {
        let names = ["utilization", "axial_work"];
        let pick = |w| pick_source("--members", "axial_force", &["axial"], &names, w);
        assert_eq!(pick(None), Ok(None));
        assert_eq!(pick(Some("axial_force")), Ok(None));
        assert_eq!(pick(Some("axial")), Ok(None));
        assert_eq!(pick(Some("axial_work")), Ok(Some(1)));
        let err = pick(Some("stress")).unwrap_err();
        assert!(
            err.contains("--members stress")
                && err.contains("axial_force, utilization, axial_work"),
            "{err}"
        );
    }
}
