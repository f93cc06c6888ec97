//! Headless checks: render a number of frames, write a screenshot of the window, exit.
//!
//! Frames alone do not make a picture: bevy compiles render pipelines in the background
//! (seconds on a software rasterizer), drawing nothing that needs one until it is ready. So
//! the capture waits, after the requested frames, until no pipeline has been waiting for a few
//! frames in a row.

use bevy::prelude::*;
use bevy::render::render_resource::PipelineCache;
use bevy::render::view::screenshot::{Screenshot, ScreenshotCaptured};
use bevy::render::{Render, RenderApp};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

/// `--screenshot PATH --frames N`.
#[derive(Resource, Debug, Clone)]
pub struct ScreenshotPlan {
    pub path: PathBuf,
    pub frames: u32,
    frame: u32,
    settled: u32,
    requested_at: Option<u32>,
}

impl ScreenshotPlan {
    pub fn new(path: PathBuf, frames: u32) -> Self {
        Self {
            path,
            frames: frames.max(1),
            frame: 0,
            settled: 0,
            requested_at: None,
        }
    }
}

/// Frames to wait for the capture before giving up (the capture takes a few frames).
const CAPTURE_TIMEOUT_FRAMES: u32 = 300;
/// Frames to wait for pipelines before capturing anyway.
const PIPELINE_TIMEOUT_FRAMES: u32 = 3000;
/// Consecutive frames without a waiting pipeline before the capture (new meshes queue
/// specialized pipelines a frame after they first appear).
const SETTLED_FRAMES: u32 = 3;

/// Set by the render world: every queued pipeline is compiled.
#[derive(Resource, Clone, Default)]
pub struct PipelinesReady(Arc<AtomicBool>);

impl PipelinesReady {
    /// Every pipeline queued so far is compiled.
    pub fn is_ready(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }
}

fn watch_pipelines(cache: Res<PipelineCache>, ready: Res<PipelinesReady>) {
    let idle = cache.waiting_pipelines().next().is_none() && cache.pipelines().next().is_some();
    ready.0.store(idle, Ordering::Relaxed);
}

/// Adds the screenshot plan's systems (after `DefaultPlugins`). The returned handle holds
/// the capture's error once the app has run (`App::run` leaves an empty app behind, so the
/// error cannot be read from its world).
pub fn add_to(app: &mut App, plan: ScreenshotPlan) -> ScreenshotError {
    let ready = PipelinesReady::default();
    match app.get_sub_app_mut(RenderApp) {
        Some(render) => {
            render
                .insert_resource(ready.clone())
                .add_systems(Render, watch_pipelines);
        }
        None => ready.0.store(true, Ordering::Relaxed),
    }
    let errors = ScreenshotError::default();
    app.insert_resource(plan)
        .insert_resource(ready)
        .insert_resource(errors.clone())
        .add_systems(Update, screenshot_countdown);
    errors
}

/// Set when the capture could not be written; the viewer then exits with an error.
#[derive(Resource, Debug, Default, Clone)]
pub struct ScreenshotError(Arc<Mutex<Option<String>>>);

impl ScreenshotError {
    fn set(&self, e: String) {
        *self.0.lock().unwrap_or_else(|p| p.into_inner()) = Some(e);
    }

    pub fn get(&self) -> Option<String> {
        self.0.lock().unwrap_or_else(|p| p.into_inner()).clone()
    }
}

fn screenshot_countdown(
    mut commands: Commands,
    mut plan: ResMut<ScreenshotPlan>,
    errors: Res<ScreenshotError>,
    mut exit: MessageWriter<AppExit>,
    ready: Res<PipelinesReady>,
) {
    plan.frame += 1;
    if ready.0.load(Ordering::Relaxed) {
        plan.settled += 1;
    } else {
        plan.settled = 0;
    }
    let settled =
        plan.settled >= SETTLED_FRAMES || plan.frame >= plan.frames + PIPELINE_TIMEOUT_FRAMES;
    match plan.requested_at {
        None if plan.frame >= plan.frames && settled => {
            plan.requested_at = Some(plan.frame);
            let path = plan.path.clone();
            commands.spawn(Screenshot::primary_window()).observe(
                move |captured: On<ScreenshotCaptured>,
                      errors: Res<ScreenshotError>,
                      mut exit: MessageWriter<AppExit>| {
                    let result = captured
                        .image
                        .clone()
                        .try_into_dynamic()
                        .map_err(|e| e.to_string())
                        .and_then(|img| img.to_rgb8().save(&path).map_err(|e| e.to_string()));
                    if let Err(e) = result {
                        errors.set(format!(
                            "{}: cannot write the screenshot: {e}",
                            path.display()
                        ));
                    }
                    exit.write(AppExit::Success);
                },
            );
        }
        Some(at) if plan.frame > at + CAPTURE_TIMEOUT_FRAMES => {
            errors.set("the screenshot was not captured (no frame was presented)".into());
            exit.write(AppExit::error());
        }
        _ => {}
    }
}
