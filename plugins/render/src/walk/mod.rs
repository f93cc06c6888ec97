//! The walkthrough of the built gridshell (`nervi view … --walk`): steel members and node caps
//! in metallic PBR, glass with transmission (IOR 1.5, a slight green tint), concrete plinths on
//! a floor, a procedural sky that glass and steel reflect, and a sun with shadows. First
//! person (WASD and mouse look, gravity, eye 1.7 m, the floor) or the presentation orbit; a
//! zebra view of the glass that shows the kinks between panels.
//!
//! The model is a [`nervi_build::Gridshell`]: its part meshes are drawn as they are, so what
//! is walked through is what `nervi export --gltf` writes.

pub mod controller;
pub mod scene;
pub mod sky;

use bevy::prelude::*;
use nervi_build::Gridshell;
use nervi_core::mesh::DVec3;
use std::path::PathBuf;

/// What the walkthrough shows.
pub struct WalkModel {
    pub label: String,
    pub gridshell: Gridshell,
    /// The gridshell's nodes (the design's vertex positions).
    pub nodes: Vec<DVec3>,
    /// Lines for the heads-up display (take-off, torsion).
    pub report: Vec<String>,
}

/// Where the walk starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WalkStart {
    /// First person under the highest node, looking across the structure.
    Inside,
    /// First person on the floor outside, facing the structure.
    Outside,
    /// The presentation orbit.
    Orbit,
}

/// Rendering quality. `Low` keeps software rasterizers (llvmpipe) interactive: no MSAA, one
/// 2048² shadow cascade, half the resolution, glass alpha blended instead of screen-space transmission.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Quality {
    /// `Low` on a CPU adapter (llvmpipe, SwiftShader), else `High`.
    #[default]
    Auto,
    Low,
    High,
}

pub struct WalkConfig {
    pub start: WalkStart,
    pub quality: Quality,
    /// Start with the glass as reflection lines (zebra).
    pub zebra: bool,
    /// Write a screenshot after this many frames and exit.
    pub screenshot: Option<(PathBuf, u32)>,
    pub window_size: (u32, u32),
}

/// Frame times of a run, for `--screenshot` runs' JSON line.
#[derive(Debug, Clone, PartialEq)]
pub struct WalkStats {
    pub quality: Quality,
    pub adapter: String,
    pub frames: usize,
    /// Median and 90th percentile of the frame time once every pipeline was compiled.
    pub median_frame_ms: f64,
    pub p90_frame_ms: f64,
}

/// Opens the walkthrough and runs until the window is closed (or the screenshot is written).
pub fn run_walkthrough(model: WalkModel, config: WalkConfig) -> Result<WalkStats, String> {
    let site = scene::site_of(&model.gridshell, &model.nodes)?;
    let title = format!("Nervi walkthrough — {}", model.label);
    let (w, h) = config.window_size;
    let mut app = crate::window_app(title, config.window_size);
    scene::add_to(&mut app, model, site, &config, w as f32 / h.max(1) as f32);
    let capture = config.screenshot.map(|(path, frames)| {
        crate::screenshot::add_to(
            &mut app,
            crate::screenshot::ScreenshotPlan::new(path, frames),
        )
    });
    let log = scene::FrameLog::default();
    app.insert_resource(log.clone());
    let exit = app.run();
    if let Some(err) = capture.and_then(|c| c.get()) {
        return Err(err);
    }
    if let AppExit::Error(code) = exit {
        return Err(format!("the walkthrough exited with code {code}"));
    }
    Ok(log.stats())
}
