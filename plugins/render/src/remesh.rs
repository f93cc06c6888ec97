//! The remesh in the playground (the logic behind the Remesh panel section): the guide, edge
//! length, band and pure-quad choice become a [`RemeshRequest`] on the viewed design; the
//! solver world's `RemeshPlugin` runs it on a background thread while the panel shows its
//! stage; the result opens *beside* the source (the source stays in the solver world) as an
//! undoable design switch ([`Edits::switch_design`]), and "Post-optimize" plays the solver on
//! it. "Preview field" computes the cross field the remesh would follow
//! ([`field_preview`], on a thread) and draws it with its cones on the source until the
//! design changes or the user hides it.

use crate::design_state;
use crate::mesh_build::to_vec3;
use crate::overlays::{Cross, OverlaySources};
use crate::solver_host::{self, Edits, Snapshot, SolverHost};
use crate::viewport::LegendInfo;
use bevy::prelude::*;
use nervi_core::mesh::{DVec3, MeshData, PolyMesh};
use nervi_core::schema::Positions;
use nervi_remesh::{
    BoundaryBand, FieldPreview, Guide, RemeshError, RemeshFailed, RemeshGuide, RemeshGuides,
    RemeshMetrics, RemeshRequest, RemeshSettings, RemeshTask, RemeshedFrom, RemeshedInto,
    field_preview,
};
use std::collections::HashMap;
use std::sync::{Arc, Mutex};
use std::time::Instant;

/// The guide that needs no data (principal curvature directions of the surface).
pub const CURVATURE: &str = "curvature";

/// Default target edge length over the design's mean edge length.
pub const DEFAULT_EDGE_FACTOR: f64 = 1.5;

/// Half-length of a drawn field cross, in mean edge lengths of the design.
pub const CROSS_HALF_LENGTH: f32 = 0.4;

/// A design of one solver world: entities repeat across the worlds opened one after another.
pub type DesignKey = (u64, Entity);

/// Called with (solver world, source, result) before a remeshed design is shown: the
/// application adds what the viewer cannot know (e.g. a live frame analysis, the terms of a
/// post-optimization); a note returned is shown in the panel.
pub type RemeshedHookFn = dyn Fn(&mut World, Entity, Entity) -> Option<String> + Send + Sync;

#[derive(Resource, Clone)]
pub struct RemeshedHook(pub Arc<RemeshedHookFn>);

/// A guide as the panel lists it.
#[derive(Debug, Clone, PartialEq)]
pub struct GuideChoice {
    pub name: String,
    /// `Err`: why the viewed design has no such guide (the resolver's message).
    pub available: Result<(), String>,
}

/// What the command line asks of the panel at start-up (headless checks and screenshots).
/// The preview and the remesh wait until the solver is paused (with `--play`: converged).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RemeshStart {
    /// Start with the Remesh section open.
    pub open: bool,
    pub guide: Option<String>,
    pub edge: Option<f64>,
    /// Compute and show the field preview.
    pub preview: bool,
    /// Remesh, and show the result.
    pub remesh: bool,
    /// Then post-optimize the result.
    pub post_optimize: bool,
}

/// A remesh running, as the panel shows it.
#[derive(Debug, Clone, PartialEq)]
pub struct Progress {
    pub stage: &'static str,
    pub fraction: f64,
    pub seconds: f64,
}

/// The cross field and cones drawn on a design.
#[derive(Debug, Clone, PartialEq)]
pub struct FieldOverlay {
    pub design: DesignKey,
    /// The design's positions it was computed for (it is dropped when they change).
    pub positions: Vec<DVec3>,
    pub guide: String,
    pub crosses: Vec<Cross>,
    pub cones: Vec<DVec3>,
    /// Crosses the remesh field has (one per face of its working mesh; fewer are drawn).
    pub directions: usize,
    pub seconds: f64,
}

type PreviewResult = Arc<Mutex<Option<Result<FieldPreview, RemeshError>>>>;

/// A field preview being computed.
struct PreviewJob {
    design: DesignKey,
    positions: Vec<DVec3>,
    guide: String,
    spacing: f64,
    started: Instant,
    result: PreviewResult,
}

/// About the viewed design when it is a remesh result.
#[derive(Debug, Clone, PartialEq)]
pub struct ResultInfo {
    pub source: Entity,
    pub source_label: String,
    pub metrics: Option<RemeshMetrics>,
}

/// Button presses of the panel, handled when the solver world is home.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Actions {
    pub preview: bool,
    pub hide_preview: bool,
    pub remesh: bool,
    pub post_optimize: bool,
    /// View this design of the solver world (Back to source, Show remeshed).
    pub view: Option<Entity>,
}

/// The Remesh panel's state.
#[derive(Resource)]
pub struct RemeshPanel {
    pub open: bool,
    /// `curvature` or a name of the world's `RemeshGuides`.
    pub guide: String,
    /// Curvature first, then the named guides, with their availability on the viewed design.
    pub guides: Vec<GuideChoice>,
    pub edge: f64,
    /// The default edge length of the loaded design (1.5 × its mean edge length, rounded).
    pub default_edge: f64,
    /// The boundary band is chosen from the surface's size ([`BoundaryBand::Auto`]).
    pub auto_band: bool,
    /// Width of the boundary-aligned band, in edge lengths, when not automatic.
    pub band: f64,
    pub pure_quad: bool,
    pub preview: Option<FieldOverlay>,
    pub progress: Option<Progress>,
    pub error: Option<String>,
    pub message: String,
    /// The viewed design is a remesh result.
    pub result: Option<ResultInfo>,
    /// The viewed design's last remesh result (it still exists).
    pub remeshed: Option<Entity>,
    pub actions: Actions,
    start: RemeshStart,
    job: Option<PreviewJob>,
    /// The source of the remesh running.
    pending: Option<DesignKey>,
    defaults_for: Option<u64>,
    /// The design and snapshot revision `guides`, `result` and the preview were checked at.
    checked: Option<(DesignKey, u64)>,
}

impl Default for RemeshPanel {
    fn default() -> Self {
        Self::new(RemeshStart::default())
    }
}

impl RemeshPanel {
    pub fn new(start: RemeshStart) -> Self {
        Self {
            open: start.open || start.preview || start.remesh,
            guide: start.guide.clone().unwrap_or_else(|| CURVATURE.into()),
            guides: vec![GuideChoice {
                name: CURVATURE.into(),
                available: Ok(()),
            }],
            edge: start.edge.unwrap_or(1.0),
            default_edge: 1.0,
            auto_band: true,
            band: 1.0,
            pure_quad: false,
            preview: None,
            progress: None,
            error: None,
            message: String::new(),
            result: None,
            remeshed: None,
            actions: Actions::default(),
            start,
            job: None,
            pending: None,
            defaults_for: None,
            checked: None,
        }
    }

    /// The guide chosen.
    pub fn remesh_guide(&self) -> RemeshGuide {
        if self.guide == CURVATURE {
            RemeshGuide::Curvature { radius: None }
        } else {
            RemeshGuide::Named(self.guide.clone())
        }
    }

    /// The settings chosen (`Err`: why they are not valid).
    pub fn settings(&self) -> Result<RemeshSettings, String> {
        if !(self.edge.is_finite() && self.edge > 0.0) {
            return Err("the edge length must be positive".into());
        }
        let width_ok = self.band.is_finite() && self.band >= 0.0;
        if !self.auto_band && !width_ok {
            return Err("the boundary band must be 0 or more edge lengths".into());
        }
        let mut s = RemeshSettings::new(self.edge);
        s.pure_quad = self.pure_quad;
        s.boundary_band = if self.auto_band {
            BoundaryBand::Auto
        } else {
            BoundaryBand::Width(self.band)
        };
        Ok(s)
    }

    /// The request the Remesh button puts on the design.
    pub fn request(&self) -> Result<RemeshRequest, String> {
        Ok(RemeshRequest {
            guide: self.remesh_guide(),
            settings: self.settings()?,
        })
    }

    /// A remesh runs for the viewed design's world.
    pub fn remeshing(&self) -> bool {
        self.pending.is_some()
    }

    /// A field preview is being computed.
    pub fn previewing(&self) -> bool {
        self.job.is_some()
    }
}

/// The default target edge length: [`DEFAULT_EDGE_FACTOR`] × the mean edge length, rounded
/// to two significant digits (1 for a degenerate mesh).
pub fn default_edge(mean_edge: f64) -> f64 {
    let raw = DEFAULT_EDGE_FACTOR * mean_edge;
    if !(raw.is_finite() && raw > 0.0) {
        return 1.0;
    }
    let unit = 10f64.powf(raw.log10().floor() - 1.0);
    (raw / unit).round() * unit
}

/// The guide of `guide` on `design` (named ones through the world's [`RemeshGuides`]).
pub fn resolve_guide(world: &World, design: Entity, guide: &RemeshGuide) -> Result<Guide, String> {
    match guide {
        RemeshGuide::Curvature { radius } => Ok(Guide::Curvature { radius: *radius }),
        RemeshGuide::Field(g) => Ok(g.clone()),
        RemeshGuide::Named(name) => {
            let guides = world.get_resource::<RemeshGuides>();
            let resolve = guides.and_then(|g| g.0.get(name)).ok_or_else(|| {
                let known = guides.map(|g| g.names().join(", ")).unwrap_or_default();
                format!("unknown guide `{name}` (known: {CURVATURE}, {known})")
            })?;
            let e = world
                .get_entity(design)
                .map_err(|_| "the design is gone".to_string())?;
            resolve(e)
        }
    }
}

/// Curvature, then every named guide of the world, with whether `design` has its data.
pub fn guide_choices(world: &World, design: Entity) -> Vec<GuideChoice> {
    let names = world
        .get_resource::<RemeshGuides>()
        .map(|g| g.names())
        .unwrap_or_default();
    std::iter::once(CURVATURE.to_string())
        .chain(names)
        .map(|name| {
            let guide = if name == CURVATURE {
                RemeshGuide::Curvature { radius: None }
            } else {
                RemeshGuide::Named(name.clone())
            };
            let available = resolve_guide(world, design, &guide).map(|_| ());
            GuideChoice { name, available }
        })
        .collect()
}

/// The crosses to draw of a field preview: the working mesh is finer than the design, so
/// only points at least `spacing` from every point kept before are drawn, each with the
/// field's direction and the normal × it as unit vectors, lifted off the surface by 5 % of
/// `spacing`.
pub fn preview_crosses(preview: &FieldPreview, spacing: f64) -> Vec<Cross> {
    let spacing = if spacing.is_finite() && spacing > 0.0 {
        spacing
    } else {
        1.0
    };
    let cell = |p: DVec3| {
        let c = (p / spacing).floor();
        (c.x as i64, c.y as i64, c.z as i64)
    };
    let mut kept: HashMap<(i64, i64, i64), Vec<DVec3>> = HashMap::new();
    let mut out = Vec::new();
    for ((&at, &n), &d) in preview
        .points
        .iter()
        .zip(&preview.normals)
        .zip(&preview.directions)
    {
        let n = n.normalize_or_zero();
        let d = (d - n * d.dot(n)).normalize_or_zero();
        if d == DVec3::ZERO || !at.is_finite() {
            continue;
        }
        let (i, j, k) = cell(at);
        let near = (-1..=1).any(|a| {
            (-1..=1).any(|b| {
                (-1..=1).any(|c| {
                    kept.get(&(i + a, j + b, k + c))
                        .is_some_and(|ps| ps.iter().any(|q| q.distance(at) < spacing))
                })
            })
        });
        if near {
            continue;
        }
        kept.entry((i, j, k)).or_default().push(at);
        out.push(Cross {
            at: at + 0.05 * spacing * n,
            dirs: [d, n.cross(d)],
        });
    }
    out
}

fn mesh_data(world: &World, design: Entity) -> Option<MeshData> {
    Some(MeshData {
        mesh: world.get::<PolyMesh>(design)?.clone(),
        positions: world.get::<Positions>(design)?.0.clone(),
    })
}

/// Starts the field preview of the chosen guide and settings on `design` (a thread).
fn start_preview(
    world: &World,
    design: Entity,
    key: DesignKey,
    panel: &RemeshPanel,
    spacing: f64,
) -> Result<PreviewJob, String> {
    let settings = panel.settings()?;
    let guide = resolve_guide(world, design, &panel.remesh_guide())
        .map_err(|m| format!("guide `{}`: {m}", panel.guide))?;
    let data = mesh_data(world, design).ok_or("the design has no mesh")?;
    let positions = data.positions.clone();
    let result: PreviewResult = Arc::new(Mutex::new(None));
    let out = result.clone();
    std::thread::Builder::new()
        .name("nervi-field-preview".into())
        .spawn(move || {
            let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                field_preview(&data, &guide, &settings)
            }))
            .unwrap_or_else(|_| {
                Err(RemeshError::DegenerateField(
                    "internal error in the field preview".into(),
                ))
            });
            *out.lock().unwrap_or_else(|p| p.into_inner()) = Some(r);
        })
        .map_err(|e| format!("cannot start the field preview: {e}"))?;
    Ok(PreviewJob {
        design: key,
        positions,
        guide: panel.guide.clone(),
        spacing,
        started: Instant::now(),
        result,
    })
}

/// The finished preview job as the overlay (or its error).
fn finish_preview(job: PreviewJob, preview: FieldPreview) -> FieldOverlay {
    FieldOverlay {
        design: job.design,
        crosses: preview_crosses(&preview, job.spacing),
        cones: preview.cones,
        directions: preview.directions.len(),
        positions: job.positions,
        guide: job.guide,
        seconds: job.started.elapsed().as_secs_f64(),
    }
}

/// What the panel learns from the viewed design: its guides, whether it is a remesh result,
/// its last result.
fn read_design(world: &World, design: Entity, host: &SolverHost, panel: &mut RemeshPanel) {
    panel.guides = guide_choices(world, design);
    panel.result = world.get::<RemeshedFrom>(design).map(|f| ResultInfo {
        source: f.0,
        source_label: host
            .label_of(f.0)
            .unwrap_or_else(|| "the source".to_string()),
        metrics: world.get::<RemeshMetrics>(design).cloned(),
    });
    panel.remeshed = world
        .get::<RemeshedInto>(design)
        .map(|r| r.0)
        .filter(|&r| world.get_entity(r).is_ok());
}

/// The Remesh panel's work each frame, between collecting the solver's steps and starting the
/// next (the only time the solver world is home while it plays): the panel's actions, the
/// remesh plugin's systems while a remesh runs, its progress, failure or result.
pub(crate) fn drive_remesh(
    mut panel: ResMut<RemeshPanel>,
    mut host: ResMut<SolverHost>,
    mut edits: ResMut<Edits>,
    mut snapshot: ResMut<Snapshot>,
    sources: Res<OverlaySources>,
    hook: Option<Res<RemeshedHook>>,
) {
    let panel = &mut *panel;
    let key = (host.world_id, host.entity);
    if panel.defaults_for != Some(host.world_id) {
        // A new world (start-up or Open): nothing of the last one applies.
        if panel.defaults_for.is_some() {
            panel.preview = None;
            panel.job = None;
            panel.pending = None;
            panel.progress = None;
            panel.error = None;
        }
        panel.defaults_for = Some(host.world_id);
        let mean = snapshot.mesh.mean_edge_length(&snapshot.positions);
        panel.default_edge = default_edge(mean);
        panel.edge = panel.start.edge.take().unwrap_or(panel.default_edge);
    }
    poll_preview(panel);
    if let Some(p) = &panel.preview
        && (p.design != key || p.positions != snapshot.positions)
    {
        panel.preview = None;
        panel.message = "field preview cleared: the design changed".into();
    }
    if std::mem::take(&mut panel.actions.hide_preview) {
        panel.preview = None;
        panel.job = None;
    }
    if std::mem::take(&mut panel.actions.post_optimize) {
        host.running = true;
        panel.message = "post-optimizing the remeshed design".into();
    }
    if !host.is_home() {
        return;
    }
    if panel.checked != Some((key, snapshot.revision)) {
        panel.checked = Some((key, snapshot.revision));
        let host_ref = &*host;
        if let Some(world) = host_ref.world_ref() {
            read_design(world, key.1, host_ref, panel);
        }
    }
    // Start-up requests fire once the solver is paused (with --play: converged), the
    // remesh after the preview.
    if !host.running && !panel.remeshing() && !panel.previewing() {
        if std::mem::take(&mut panel.start.preview) {
            panel.actions.preview = true;
        } else if std::mem::take(&mut panel.start.remesh) {
            panel.actions.remesh = true;
        }
    }
    let spacing = f64::from(mean_edge(&snapshot));
    let actions = std::mem::take(&mut panel.actions);
    // A vertex being dragged belongs to the viewed design: the result waits for the release.
    let dragging = host.dragging;
    let outcome = host.with_world(|world, design| {
        let mut outcome = Outcome::default();
        if actions.preview {
            match start_preview(world, design, key, panel, spacing) {
                Ok(job) => {
                    panel.job = Some(job);
                    panel.error = None;
                }
                Err(m) => panel.error = Some(m),
            }
        }
        if actions.remesh && panel.pending.is_none() {
            // A guide the design lacks fails in the plugin, with the resolver's message.
            match panel.request() {
                Ok(request) => {
                    world
                        .entity_mut(design)
                        .remove::<(RemeshedInto, RemeshFailed)>()
                        .insert(request);
                    panel.pending = Some(key);
                    panel.error = None;
                    panel.message.clear();
                }
                Err(m) => panel.error = Some(m),
            }
        }
        if let Some(view) = actions.view
            && view != design
            && world.get_entity(view).is_ok()
        {
            outcome.switch = design_state::capture(world, view).map(|s| (view, s));
        }
        if let Some((_, source)) = panel.pending.filter(|p| p.0 == key.0 && !dragging) {
            // The remesh plugin's systems (the solver's own do nothing while it is paused).
            let _ = world.try_run_schedule(bevy::app::Update);
            if let Some(t) = world.get::<RemeshTask>(source) {
                panel.progress = Some(Progress {
                    stage: t.stage().label(),
                    fraction: t.fraction(),
                    seconds: t.seconds(),
                });
            } else if let Some(f) = world.get::<RemeshFailed>(source) {
                panel.error = Some(format!("remesh failed: {}", f.0));
                panel.pending = None;
                panel.progress = None;
            } else if let Some(&RemeshedInto(result)) = world.get::<RemeshedInto>(source) {
                panel.pending = None;
                panel.progress = None;
                outcome.note = hook.as_ref().and_then(|h| (h.0)(world, source, result));
                // The analysis the overlays draw, of the new design as remeshed.
                let _ = world.try_run_schedule(bevy::app::PostUpdate);
                let seconds = world.get::<RemeshMetrics>(result).map(|m| m.seconds);
                outcome.remeshed = Some((source, result, seconds));
                outcome.switch = design_state::capture(world, result).map(|s| (result, s));
            } else {
                panel.error = Some("the remesh plugin did not start the request".into());
                panel.pending = None;
                panel.progress = None;
            }
        }
        outcome
    });
    let Some(outcome) = outcome else { return };
    if let Some((source, result, seconds)) = outcome.remeshed {
        let source_label = host.label_of(source).unwrap_or_default();
        host.set_label(result, format!("{source_label} (remeshed)"));
        panel.message = format!(
            "remeshed in {:.1} s: the result opened beside the source",
            seconds.unwrap_or_default()
        );
        if let Some(note) = &outcome.note {
            panel.message = format!("{}; {note}", panel.message);
        }
    }
    if let Some((design, state)) = outcome.switch {
        edits.switch_design(design, state);
        solver_host::refresh(&mut host, &mut edits, &mut snapshot, &sources);
        if outcome.remeshed.is_some() && std::mem::take(&mut panel.start.post_optimize) {
            host.running = true;
            panel.message.push_str("; post-optimizing");
        }
    }
}

#[derive(Default)]
struct Outcome {
    /// (source, result, seconds) of a remesh that finished.
    remeshed: Option<(Entity, Entity, Option<f64>)>,
    /// View this design, with its state in the world.
    switch: Option<(Entity, design_state::EditableState)>,
    /// The application's note on the remeshed design.
    note: Option<String>,
}

fn poll_preview(panel: &mut RemeshPanel) {
    let done = panel
        .job
        .as_ref()
        .and_then(|j| j.result.lock().unwrap_or_else(|p| p.into_inner()).take());
    let Some(done) = done else { return };
    let job = panel.job.take().expect("polled");
    match done {
        Ok(preview) => {
            let overlay = finish_preview(job, preview);
            panel.message = format!(
                "field of `{}`: {} cone(s), {} directions ({:.1} s)",
                overlay.guide,
                overlay.cones.len(),
                overlay.directions,
                overlay.seconds
            );
            panel.preview = Some(overlay);
        }
        Err(e) => panel.error = Some(format!("field preview: {e}")),
    }
}

fn mean_edge(s: &Snapshot) -> f32 {
    let l = s.mesh.mean_edge_length(&s.positions) as f32;
    if s.positions.len() == s.mesh.n_vertices() && l.is_finite() && l > 0.0 {
        l
    } else {
        1.0
    }
}

/// The remesh field's crosses: orange, one colour for all four directions (they are
/// equivalent), unlike the two-coloured stress and curvature crosses.
pub const FIELD_COLOR: Color = Color::srgb(0.95, 0.45, 0.0);
/// Cones (singular points of the field).
pub const CONE_COLOR: Color = Color::srgb(0.90, 0.0, 0.75);

/// Draws the field preview on the design it was computed for.
pub(crate) fn draw_field_preview(
    mut gizmos: Gizmos,
    panel: Res<RemeshPanel>,
    host: Res<SolverHost>,
    legend: Res<LegendInfo>,
) {
    let Some(p) = &panel.preview else { return };
    if p.design != (host.world_id, host.entity) {
        return;
    }
    let l = legend.mean_edge_length;
    for c in &p.crosses {
        let at = to_vec3(c.at);
        for d in c.dirs {
            let d = CROSS_HALF_LENGTH * l * to_vec3(d);
            gizmos.line(at - d, at + d, FIELD_COLOR);
        }
    }
    // A cone: a ball of circles with a star through it, larger than the crosses.
    for &c in &p.cones {
        let at = to_vec3(c);
        for r in [0.55, 0.4, 0.25] {
            gizmos.sphere(Isometry3d::from_translation(at), r * l, CONE_COLOR);
        }
        for d in [Vec3::X, Vec3::Y, Vec3::Z] {
            gizmos.line(at - 0.7 * l * d, at + 0.7 * l * d, CONE_COLOR);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_edge_is_one_and_a_half_mean_edges_rounded() {
        assert_eq!(default_edge(1.0), 1.5);
        assert!((default_edge(0.8) - 1.2).abs() < 1e-12);
        assert!((default_edge(2.13) - 3.2).abs() < 1e-12);
        assert!((default_edge(0.0123) - 0.018).abs() < 1e-12);
        assert!((default_edge(10.0) - 15.0).abs() < 1e-12);
        assert_eq!(default_edge(0.0), 1.0);
        assert_eq!(default_edge(f64::NAN), 1.0);
    }

    #[test]
    fn the_panel_builds_the_request() {
        let mut panel = RemeshPanel::new(RemeshStart::default());
        panel.edge = 1.2;
        // The CLI's default, until a width is asked for.
        assert_eq!(
            panel.request().unwrap().settings.boundary_band,
            BoundaryBand::Auto
        );
        panel.auto_band = false;
        panel.band = 0.5;
        panel.pure_quad = true;
        let r = panel.request().unwrap();
        assert_eq!(r.guide, RemeshGuide::Curvature { radius: None });
        let mut want = RemeshSettings::new(1.2);
        want.pure_quad = true;
        want.boundary_band = BoundaryBand::Width(0.5);
        assert_eq!(r.settings, want);
        panel.guide = "alignment".into();
        assert_eq!(
            panel.request().unwrap().guide,
            RemeshGuide::Named("alignment".into())
        );
        panel.edge = 0.0;
        assert!(panel.request().unwrap_err().contains("edge length"));
        panel.edge = 1.0;
        panel.band = -1.0;
        assert!(panel.request().unwrap_err().contains("band"));
    }

    #[test]
    fn start_up_flags_choose_the_guide_and_edge() {
        let panel = RemeshPanel::new(RemeshStart {
            guide: Some("stress".into()),
            edge: Some(2.5),
            remesh: true,
            ..Default::default()
        });
        assert!(panel.open, "a start-up remesh opens the section");
        assert_eq!(panel.remesh_guide(), RemeshGuide::Named("stress".into()));
        assert_eq!(panel.edge, 2.5);
    }

    /// A flat 4 × 4 patch of points 0.25 apart with a field at 30° to x.
    fn flat_preview() -> FieldPreview {
        let d = DVec3::new(30f64.to_radians().cos(), 30f64.to_radians().sin(), 0.0);
        let mut p = FieldPreview::default();
        for i in 0..4 {
            for j in 0..4 {
                p.points.push(DVec3::new(
                    0.1 + 0.25 * i as f64,
                    0.1 + 0.25 * j as f64,
                    0.0,
                ));
                p.normals.push(DVec3::Z);
                // Not quite tangent: the cross is projected into the tangent plane.
                p.directions.push(d + DVec3::new(0.0, 0.0, 0.2));
            }
        }
        p.cones.push(DVec3::new(0.5, 0.5, 0.0));
        p
    }

    #[test]
    fn preview_crosses_are_thinned_tangent_and_orthogonal() {
        let p = flat_preview();
        let all = preview_crosses(&p, 0.2);
        assert_eq!(all.len(), 16, "the points are 0.25 apart");
        let thinned = preview_crosses(&p, 0.5);
        assert_eq!(thinned.len(), 4, "every other point in both directions");
        for (a, b) in thinned.iter().zip(&thinned[1..]) {
            assert!(a.at.distance(b.at) >= 0.5 - 1e-12);
        }
        let d = DVec3::new(30f64.to_radians().cos(), 30f64.to_radians().sin(), 0.0);
        for c in &thinned {
            let [a, b] = c.dirs;
            assert!((a - d).length() < 1e-12, "{a:?}");
            assert!((b - DVec3::Z.cross(d)).length() < 1e-12, "{b:?}");
            assert!((c.at.z - 0.025).abs() < 1e-12, "lifted along the normal");
        }
        // Degenerate directions are left out, a bad spacing falls back to 1.
        let mut bad = p.clone();
        bad.directions[0] = DVec3::Z;
        assert_eq!(preview_crosses(&bad, 0.2).len(), 15);
        assert_eq!(preview_crosses(&p, f64::NAN), preview_crosses(&p, 1.0));
    }

    mod flow {
        use super::super::*;
        use crate::solver_host::{LoadedDesign, collect_steps, host_design, start_steps};
        use bevy::ecs::system::RunSystemOnce;
        use nervi_core::mesh::primitives::{lift, paraboloid_height, quad_grid, triangulate_quads};
        use nervi_core::prelude::*;
        use nervi_geometry::{Closeness, Fairness, FixedVertices};

        /// A shallow triangulated roof with fixed edges, fairness and closeness, in a world
        /// with the remesh plugin and a named guide that never has data.
        fn roof() -> (World, Entity) {
            let mut app = bevy_app::App::new();
            app.add_plugins((
                nervi_core::NerviCorePlugin,
                nervi_geometry::NerviGeometryPlugin,
                nervi_remesh::RemeshPlugin,
            ));
            let mut d = quad_grid(12, 8, 12.0, 8.0);
            lift(&mut d, paraboloid_height(-0.06, -0.025));
            let d = triangulate_quads(&d);
            let world = app.world_mut();
            let supports = Supports::boundary(&d.mesh, Support::Fixed);
            let e = spawn_design(world, "roof", d);
            world.entity_mut(e).insert((
                supports,
                FixedVertices::default(),
                Fairness::new(0.02),
                Closeness::new(0.05),
            ));
            world
                .resource_mut::<RemeshGuides>()
                .0
                .insert("broken".into(), Arc::new(|_| Err("no data here".into())));
            (std::mem::take(world), e)
        }

        fn viewer() -> (World, Entity) {
            let (world, entity) = roof();
            let sources = OverlaySources::default();
            let design = LoadedDesign {
                world,
                entity,
                label: "roof".into(),
            };
            let (host, edits, snapshot) = host_design(design, &sources).unwrap();
            let mut w = World::new();
            w.insert_resource(host);
            w.insert_resource(edits);
            w.insert_resource(snapshot);
            w.insert_resource(sources);
            w.insert_resource(RemeshPanel::default());
            (w, entity)
        }

        /// One viewer frame of the systems that touch the solver world.
        fn frame(w: &mut World) {
            w.run_system_once(collect_steps).unwrap();
            w.run_system_once(drive_remesh).unwrap();
            w.run_system_once(start_steps).unwrap();
        }

        fn until(w: &mut World, what: &str, done: impl Fn(&World) -> bool) {
            for _ in 0..3000 {
                frame(w);
                if done(w) {
                    return;
                }
                std::thread::sleep(std::time::Duration::from_millis(5));
            }
            panic!("timed out waiting for {what}");
        }

        fn panel(w: &mut World) -> Mut<'_, RemeshPanel> {
            w.resource_mut::<RemeshPanel>()
        }

        #[test]
        fn preview_remesh_undo_redo_and_post_optimize() {
            bevy::tasks::AsyncComputeTaskPool::get_or_init(bevy::tasks::TaskPool::new);
            let (mut w, source) = viewer();
            frame(&mut w);
            let s = w.resource::<Snapshot>();
            let expected = default_edge(s.mesh.mean_edge_length(&s.positions));
            let source_faces = s.mesh.n_faces();
            let p = w.resource::<RemeshPanel>();
            assert_eq!((p.edge, p.default_edge), (expected, expected));
            let names: Vec<_> = p.guides.iter().map(|g| g.name.as_str()).collect();
            assert_eq!(names, ["curvature", "broken"]);
            assert_eq!(p.guides[1].available, Err("no data here".to_string()));

            // Preview: crosses and cones on the source, dropped when the design moves.
            panel(&mut w).actions.preview = true;
            until(&mut w, "the field preview", |w| {
                w.resource::<RemeshPanel>().preview.is_some()
            });
            let p = w.resource::<RemeshPanel>();
            let overlay = p.preview.as_ref().unwrap();
            assert_eq!(overlay.design.1, source);
            assert!(overlay.crosses.len() > 20, "{}", overlay.crosses.len());
            assert!(overlay.directions >= overlay.crosses.len());
            assert!(p.error.is_none(), "{:?}", p.error);
            {
                let mut edits = w.resource_mut::<Edits>();
                edits.begin();
                edits.state.positions[50].z += 0.3;
                edits.dirty.positions = true;
            }
            frame(&mut w);
            assert!(w.resource::<RemeshPanel>().preview.is_none());
            let source_positions = w.resource::<Snapshot>().positions.clone();

            // A guide without data: the resolver's message in the panel.
            panel(&mut w).guide = "broken".into();
            panel(&mut w).actions.remesh = true;
            until(&mut w, "the failure", |w| {
                w.resource::<RemeshPanel>().error.is_some()
            });
            let p = w.resource::<RemeshPanel>();
            assert!(
                p.error.as_ref().unwrap().contains("no data here"),
                "{:?}",
                p.error
            );
            assert!(!p.remeshing());

            // The remesh: progress, then the result opens beside the source.
            panel(&mut w).guide = CURVATURE.into();
            panel(&mut w).actions.remesh = true;
            frame(&mut w);
            assert!(w.resource::<RemeshPanel>().remeshing());
            until(&mut w, "the remeshed design", |w| {
                w.resource::<Edits>().design != source
            });
            let result = w.resource::<Edits>().design;
            let host = w.resource::<SolverHost>();
            assert_eq!(host.entity, result);
            assert_eq!(host.label(), "roof (remeshed)");
            let world = host.world_ref().unwrap();
            assert_eq!(
                world.get::<RemeshedFrom>(result),
                Some(&RemeshedFrom(source))
            );
            assert!(world.get::<PolyMesh>(source).is_some(), "the source stays");
            let s = w.resource::<Snapshot>();
            assert_ne!(s.mesh.n_faces(), source_faces);
            assert_eq!(s.label, "roof (remeshed)");
            frame(&mut w);
            let p = w.resource::<RemeshPanel>();
            assert!(p.progress.is_none() && p.error.is_none(), "{:?}", p.error);
            let info = p.result.as_ref().expect("the result's panel");
            assert_eq!((info.source, info.source_label.as_str()), (source, "roof"));
            assert!(info.metrics.as_ref().is_some_and(|m| m.faces > 0));

            // Undo returns to the source as it was, redo to the result.
            assert!(w.resource_mut::<Edits>().undo());
            frame(&mut w);
            assert_eq!(w.resource::<SolverHost>().entity, source);
            assert_eq!(w.resource::<Snapshot>().positions, source_positions);
            assert_eq!(w.resource::<Snapshot>().label, "roof");
            frame(&mut w);
            assert!(w.resource::<RemeshPanel>().result.is_none());
            assert_eq!(w.resource::<RemeshPanel>().remeshed, Some(result));
            assert!(w.resource_mut::<Edits>().redo());
            frame(&mut w);
            assert_eq!(w.resource::<SolverHost>().entity, result);

            // Post-optimize: the solver runs on the result with its carried terms.
            panel(&mut w).actions.post_optimize = true;
            until(&mut w, "post-optimization steps", |w| {
                w.resource::<Snapshot>().stats.iterations > 0
            });
            let host = w.resource::<SolverHost>();
            assert_eq!(host.entity, result);
            assert!(
                w.resource::<Snapshot>().stats.last_error.is_none(),
                "{:?}",
                w.resource::<Snapshot>().stats.last_error
            );
        }
    }
}
