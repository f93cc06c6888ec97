//! Background solving. The design lives in a standalone solver `World` (built by the
//! application with the same plugins as a headless solve, so the term registry matches). Each
//! frame in which the solver should run, that world is *moved* into a task on bevy's
//! `AsyncComputeTaskPool`, stepped there, and moved back when the task is done; the render world
//! only ever reads a [`Snapshot`]. Moving instead of cloning keeps the solver's cached layout,
//! symbolic factorization and auxiliary unknowns (face normals, force densities) between steps.
//! Edits made while a step is out are kept in [`Edits`] and applied when the world is home, so
//! the UI never waits for the solver.

use crate::design_state::{self, Dirty, EditableState, TermSetting};
use crate::overlays::{CrossField, EdgeScalar, FaceScalar, OverlaySources};
use crate::undo::{UndoEntry, UndoStack};
use bevy::prelude::*;
use bevy::tasks::{AsyncComputeTaskPool, Task, futures::check_ready};
use nervi_core::prelude::*;
use nervi_core::solver::{Design, LastSteps, SolverStates};
use nervi_geometry::Closeness;
use std::collections::HashMap;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

/// A design ready to view: its solver world and entity.
pub struct LoadedDesign {
    pub world: World,
    pub entity: Entity,
    /// Shown in the title and panel (file name).
    pub label: String,
}

/// What the render side sees of the design after the last step or edit.
#[derive(Resource, Clone)]
pub struct Snapshot {
    /// Bumped whenever anything drawn changes.
    pub revision: u64,
    pub label: String,
    pub mesh: Arc<PolyMesh>,
    pub positions: Vec<DVec3>,
    pub metrics: Metrics,
    pub stats: SolverStats,
    /// Force density per edge (kN/m, + compression) when the design has an equilibrium block.
    pub force_densities: Option<Vec<f64>>,
    /// Direction crosses from the registered sources that have data.
    pub crosses: Vec<CrossField>,
    /// Face colourings, one per registered source (`None` where it has no data now).
    pub face_scalars: Vec<Option<FaceScalar>>,
    /// Member colourings, one per registered source (`None` where it has no data now or its
    /// values are not one per edge).
    pub edge_scalars: Vec<Option<EdgeScalar>>,
}

impl Snapshot {
    fn read(
        world: &World,
        entity: Entity,
        label: &str,
        revision: u64,
        sources: &OverlaySources,
    ) -> Option<Self> {
        let e = world.get_entity(entity).ok()?;
        let mesh = e.get::<PolyMesh>()?.clone();
        let force_densities =
            nervi_equilibrium::force_densities(world, entity).filter(|w| w.len() == mesh.n_edges());
        Some(Self {
            revision,
            label: label.to_string(),
            positions: e.get::<Positions>()?.0.clone(),
            metrics: e.get::<Metrics>().cloned().unwrap_or_default(),
            stats: e.get::<SolverStats>().cloned().unwrap_or_default(),
            force_densities,
            crosses: sources
                .crosses
                .iter()
                .filter_map(|s| s(world, entity))
                .collect(),
            face_scalars: sources
                .faces
                .iter()
                .map(|s| (s.read)(world, entity).filter(|f| f.values.len() == mesh.n_faces()))
                .collect(),
            edge_scalars: sources
                .edges
                .iter()
                .map(|s| (s.read)(world, entity).filter(|f| f.values.len() == mesh.n_edges()))
                .collect(),
            mesh: Arc::new(mesh),
        })
    }

    /// Axial force per edge (kN, + compression): force density × current length.
    pub fn axial_forces(&self) -> Option<Vec<f64>> {
        let w = self.force_densities.as_ref()?;
        Some(
            self.mesh
                .edges()
                .zip(w)
                .map(
                    |([a, b], w)| match (self.positions.get(a), self.positions.get(b)) {
                        (Some(p), Some(q)) => w * (*p - *q).length(),
                        _ => 0.0,
                    },
                )
                .collect(),
        )
    }
}

/// The user's edits and their history.
#[derive(Resource)]
pub struct Edits {
    /// The design being edited; the host views it as soon as the solver world is home.
    pub design: Entity,
    pub state: EditableState,
    /// Each viewed design as it was first shown, for Reset.
    initial: HashMap<Entity, EditableState>,
    /// The state of each design switched away from (term switches the world cannot tell).
    parked: HashMap<Entity, EditableState>,
    pub dirty: Dirty,
    pub undo: UndoStack<UndoEntry>,
}

impl Edits {
    pub fn new(design: Entity, state: EditableState) -> Self {
        Self {
            design,
            initial: HashMap::from([(design, state.clone())]),
            parked: HashMap::new(),
            state,
            dirty: Dirty::default(),
            undo: UndoStack::new(200),
        }
    }

    /// The current design as first shown (Reset).
    pub fn initial(&self) -> &EditableState {
        self.initial.get(&self.design).unwrap_or(&self.state)
    }

    fn entry(&self) -> UndoEntry {
        UndoEntry {
            design: self.design,
            state: self.state.clone(),
        }
    }

    /// Records the current state for undo; call before changing `state`.
    pub fn begin(&mut self) {
        self.undo.record(self.entry());
    }

    /// Views `design` (whose editable state in the solver world is `captured`) from now on,
    /// as an undoable step: undo returns to the current design as it is now. A design viewed
    /// before comes back with the settings it was left with, at its positions in the world.
    pub fn switch_design(&mut self, design: Entity, captured: EditableState) {
        if design == self.design {
            return;
        }
        self.begin();
        self.parked.insert(self.design, self.state.clone());
        let state = match self.parked.remove(&design) {
            Some(mut s) if s.positions.len() == captured.positions.len() => {
                s.positions = captured.positions;
                s
            }
            _ => captured,
        };
        self.initial.entry(design).or_insert_with(|| state.clone());
        self.design = design;
        self.state = state;
        self.dirty = Dirty::default();
    }

    pub fn undo(&mut self) -> bool {
        match self.undo.undo(self.entry()) {
            Some(s) => self.restore(s),
            None => false,
        }
    }

    pub fn redo(&mut self) -> bool {
        match self.undo.redo(self.entry()) {
            Some(s) => self.restore(s),
            None => false,
        }
    }

    fn restore(&mut self, s: UndoEntry) -> bool {
        if s.design != self.design {
            self.parked.insert(self.design, self.state.clone());
            self.parked.remove(&s.design);
        }
        self.design = s.design;
        self.state = s.state;
        self.dirty.merge(Dirty::ALL);
        true
    }

    pub fn term_mut(&mut self, name: &str) -> Option<&mut TermSetting> {
        self.state.terms.iter_mut().find(|t| t.name == name)
    }
}

/// Outcome of one background batch of steps.
struct StepOutcome {
    converged: bool,
    error: Option<String>,
}

/// Owner of the solver world and the playback state.
#[derive(Resource)]
pub struct SolverHost {
    /// The design viewed (follows [`Edits::design`] when the world is home).
    pub entity: Entity,
    label: String,
    /// Labels of the designs viewed, by entity (the loaded one: its file name).
    labels: HashMap<Entity, String>,
    /// Tells this solver world from the ones opened before (entities repeat across worlds).
    pub world_id: u64,
    world: Option<World>,
    task: Option<Task<(World, StepOutcome)>>,
    /// Play: step every frame until converged.
    pub running: bool,
    /// Take one batch of steps (the Step button).
    pub step_once: bool,
    /// A vertex is being dragged: step every frame regardless of `running`.
    pub dragging: bool,
    pub status: String,
    revision: u64,
}

impl SolverHost {
    pub fn busy(&self) -> bool {
        self.task.is_some()
    }

    /// Runs `f` on the solver world if it is home (not being stepped).
    pub fn with_world<R>(&mut self, f: impl FnOnce(&mut World, Entity) -> R) -> Option<R> {
        let e = self.entity;
        self.world.as_mut().map(|w| f(w, e))
    }

    /// The solver world, if it is home.
    pub fn world_ref(&self) -> Option<&World> {
        self.world.as_ref()
    }

    /// Whether the solver world is home (edits and requests can be applied now).
    pub fn is_home(&self) -> bool {
        self.world.is_some()
    }

    /// The label of the viewed design.
    pub fn label(&self) -> &str {
        &self.label
    }

    /// The label of a design of the solver world (its `Design` name if it was never viewed).
    pub fn label_of(&self, design: Entity) -> Option<String> {
        self.labels.get(&design).cloned().or_else(|| {
            self.world
                .as_ref()?
                .get::<Design>(design)
                .map(|d| d.name.clone())
        })
    }

    /// Names a design (as the panel and title show it).
    pub fn set_label(&mut self, design: Entity, label: String) {
        if design == self.entity {
            self.label.clone_from(&label);
        }
        self.labels.insert(design, label);
    }

    /// Views `design` when the world is home and it is not the viewed one; the solver
    /// pauses. Returns whether the view changed.
    fn follow(&mut self, design: Entity) -> bool {
        if self.world.is_none() || design == self.entity {
            return false;
        }
        self.entity = design;
        self.label = self
            .label_of(design)
            .unwrap_or_else(|| format!("design {design}"));
        self.labels.insert(design, self.label.clone());
        self.running = false;
        self.status = "paused".into();
        true
    }
}

/// Source of [`SolverHost::world_id`].
static NEXT_WORLD: AtomicU64 = AtomicU64::new(1);

/// Prepares a loaded design and builds the resources that hold it.
pub fn host_design(
    mut design: LoadedDesign,
    sources: &OverlaySources,
) -> Result<(SolverHost, Edits, Snapshot), String> {
    let (world, e) = (&mut design.world, design.entity);
    // Closeness falls back to the solver state's initial shape, which restarts with support
    // edits: pin it to the shape as loaded instead.
    if let Ok(mut ent) = world.get_entity_mut(e)
        && ent.contains::<Closeness>()
        && !ent.contains::<Reference>()
        && let (Some(mesh), Some(p)) = (ent.get::<PolyMesh>(), ent.get::<Positions>())
    {
        let data = nervi_core::mesh::MeshData {
            mesh: mesh.clone(),
            positions: p.0.clone(),
        };
        ent.insert(Reference(data));
    }
    // The analysis the overlays draw (stress tensors, shape operators) of the loaded shape.
    let _ = world.try_run_schedule(bevy::app::PostUpdate);
    let state = design_state::capture(world, e)
        .ok_or_else(|| format!("{}: the scene has no design to view", design.label))?;
    let snapshot = Snapshot::read(world, e, &design.label, 1, sources)
        .ok_or_else(|| format!("{}: the design has no mesh", design.label))?;
    let host = SolverHost {
        entity: e,
        labels: HashMap::from([(e, design.label.clone())]),
        label: design.label,
        world_id: NEXT_WORLD.fetch_add(1, Ordering::Relaxed),
        world: Some(design.world),
        task: None,
        running: false,
        step_once: false,
        dragging: false,
        status: "paused".into(),
        revision: 1,
    };
    Ok((host, Edits::new(e, state), snapshot))
}

/// Replaces the viewed design (Open).
pub fn replace_design(
    commands: &mut Commands,
    design: LoadedDesign,
    sources: &OverlaySources,
) -> Result<(), String> {
    let (host, edits, snapshot) = host_design(design, sources)?;
    commands.insert_resource(host);
    commands.insert_resource(edits);
    commands.insert_resource(snapshot);
    commands.insert_resource(crate::camera::FrameRequest(true));
    Ok(())
}

/// Forgets the solver's cached state (Reset): the next step starts from the positions.
pub fn restart_solver(host: &mut SolverHost) {
    host.with_world(|w, e| {
        if let Some(mut s) = w.get_resource_mut::<SolverStates>() {
            s.0.remove(&e);
        }
        if let Ok(mut ent) = w.get_entity_mut(e) {
            ent.insert(SolverStats::default());
            ent.remove::<Unknowns>();
        }
    });
}

/// Collects finished steps, views the design edited, applies pending edits (then
/// [`start_steps`] starts the next steps; between the two the world is home for others).
pub(crate) fn collect_steps(
    mut host: ResMut<SolverHost>,
    mut edits: ResMut<Edits>,
    mut snapshot: ResMut<Snapshot>,
    sources: Res<OverlaySources>,
) {
    refresh(&mut host, &mut edits, &mut snapshot, &sources);
}

/// The body of [`collect_steps`], for callers that change the edited design themselves.
pub(crate) fn refresh(
    host: &mut SolverHost,
    edits: &mut Edits,
    snapshot: &mut Snapshot,
    sources: &OverlaySources,
) {
    let mut changed = false;
    if let Some(task) = host.task.as_mut()
        && let Some((world, outcome)) = check_ready(task)
    {
        host.task = None;
        host.world = Some(world);
        if let Some(err) = outcome.error {
            host.running = false;
            host.status = format!("stopped: {err}");
        } else if outcome.converged && !host.dragging {
            if host.running {
                host.status = "converged".into();
            }
            host.running = false;
        }
        changed = true;
    }
    changed |= host.follow(edits.design);
    if host.world.is_some() && edits.dirty.any() {
        let dirty = std::mem::take(&mut edits.dirty);
        let state = edits.state.clone();
        let applied = host.with_world(|w, e| {
            let terms = design_state::apply(w, e, &state, dirty);
            // The analysis (stress tensors…) follows edits made while paused too; a world
            // without schedules fails its next step with the reason.
            let _ = w.try_run_schedule(bevy::app::PostUpdate);
            terms
        });
        if let Some(terms) = applied {
            edits.state.terms = terms;
        }
        changed = true;
    }
    if changed {
        host.revision += 1;
        let (rev, label) = (host.revision, host.label.clone());
        if let Some(s) = host
            .with_world(|w, e| Snapshot::read(w, e, &label, rev, sources))
            .flatten()
        {
            // The solver moved the vertices: that is the state the next undo returns to.
            edits.state.positions.clone_from(&s.positions);
            *snapshot = s;
        }
    }
}

/// Starts the next batch of steps when the solver should run.
pub(crate) fn start_steps(mut host: ResMut<SolverHost>, edits: Res<Edits>) {
    let wanted = host.running || host.dragging || host.step_once;
    if wanted && let Some(world) = host.world.take() {
        host.step_once = false;
        if host.running {
            host.status = "running".into();
        }
        let steps = edits.state.settings.steps_per_frame.max(1);
        let entity = host.entity;
        host.task = Some(AsyncComputeTaskPool::get().spawn(async move {
            let mut world = world;
            let outcome = step_batch(&mut world, entity, steps);
            (world, outcome)
        }));
    } else if !host.running && !host.busy() && host.status == "running" {
        host.status = "paused".into();
    }
}

/// Up to `steps` steps, as one frame of the solver world's app: its `Main` schedule runs
/// [`nervi_core::solver::guided_projection_system`] (the same system a headless app runs) and
/// the `PostUpdate` analysis (equilibrium outputs, stress tensors) the overlays read.
fn step_batch(world: &mut World, entity: Entity, steps: usize) -> StepOutcome {
    let failed = |error: String| StepOutcome {
        converged: false,
        error: Some(error),
    };
    match world.get_mut::<Design>(entity) {
        Some(mut d) => {
            d.running = true;
            d.steps_left = Some(steps);
        }
        None => return failed("the solver world lost its design".into()),
    }
    world.entity_mut(entity).remove::<LastSteps>();
    if world.try_run_schedule(bevy::app::Main).is_err() {
        return failed("the solver world has no schedule (build it from an App)".into());
    }
    if let Some(mut d) = world.get_mut::<Design>(entity) {
        d.running = false;
        d.steps_left = None;
    }
    match world.get::<LastSteps>(entity).and_then(|s| s.0.last()) {
        Some(Ok(r)) => StepOutcome {
            converged: r.converged,
            error: None,
        },
        Some(Err(e)) => failed(e.to_string()),
        None => failed("no solver system stepped the design".into()),
    }
}

/// Saves the current shape as OBJ.
pub fn save_obj(snapshot: &Snapshot, path: &std::path::Path) -> Result<(), String> {
    nervi_core::mesh::write_obj(path, &snapshot.mesh, &snapshot.positions)
        .map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::overlays::EdgeScalarSource;
    use bevy::ecs::system::RunSystemOnce;
    use nervi_core::mesh::primitives::quad_grid;

    fn design() -> LoadedDesign {
        let mut app = bevy_app::App::new();
        app.add_plugins((
            nervi_core::NerviCorePlugin,
            nervi_geometry::NerviGeometryPlugin,
        ));
        let world = app.world_mut();
        let entity = spawn_design(world, "grid", quad_grid(3, 3, 3.0, 3.0));
        LoadedDesign {
            world: std::mem::take(world),
            entity,
            label: "grid".into(),
        }
    }

    /// Edge length over the longest edge, as an application would register a member scalar.
    fn relative_length() -> EdgeScalarSource {
        EdgeScalarSource {
            name: "length".into(),
            read: Arc::new(|world, entity| {
                let mesh = world.get::<PolyMesh>(entity)?;
                let p = &world.get::<Positions>(entity)?.0;
                let l: Vec<f64> = mesh.edges().map(|[a, b]| (p[a] - p[b]).length()).collect();
                let max = l.iter().copied().fold(0.0, f64::max);
                Some(EdgeScalar {
                    name: "length".into(),
                    unit: String::new(),
                    values: l.iter().map(|v| v / max).collect(),
                    full_scale: 1.0,
                })
            }),
        }
    }

    fn sources() -> OverlaySources {
        let no_data = EdgeScalarSource {
            name: "none".into(),
            read: Arc::new(|_, _| None),
        };
        let wrong_length = EdgeScalarSource {
            name: "short".into(),
            read: Arc::new(|_, _| {
                Some(EdgeScalar {
                    values: vec![0.5; 3],
                    full_scale: 1.0,
                    ..Default::default()
                })
            }),
        };
        OverlaySources {
            edges: vec![relative_length(), no_data, wrong_length],
            ..Default::default()
        }
    }

    #[test]
    fn snapshot_carries_registered_edge_scalars() {
        let (_, _, snapshot) = host_design(design(), &sources()).unwrap();
        let n = snapshot.mesh.n_edges();
        assert_eq!(snapshot.edge_scalars.len(), 3, "one slot per source");
        let s = snapshot.edge_scalars[0].as_ref().expect("length has data");
        assert_eq!((s.name.as_str(), s.values.len()), ("length", n));
        // A unit grid: every edge is as long as the longest.
        assert!(s.values.iter().all(|v| (v - 1.0).abs() < 1e-12), "{s:?}");
        assert!(snapshot.edge_scalars[1].is_none(), "no data");
        assert!(snapshot.edge_scalars[2].is_none(), "not one value per edge");
    }

    #[test]
    fn edits_refresh_the_edge_scalars() {
        let sources = sources();
        let (host, mut edits, snapshot) = host_design(design(), &sources).unwrap();
        let revision = snapshot.revision;
        // Stretch the corner vertex 0 outwards: its two edges get longer than the rest.
        edits.state.positions[0] -= DVec3::new(1.0, 1.0, 0.0);
        edits.dirty.positions = true;
        let mut world = World::new();
        world.insert_resource(host);
        world.insert_resource(edits);
        world.insert_resource(snapshot);
        world.insert_resource(sources);
        world.run_system_once(collect_steps).unwrap();
        world.run_system_once(start_steps).unwrap();
        let snapshot = world.resource::<Snapshot>();
        assert!(snapshot.revision > revision);
        let s = snapshot.edge_scalars[0].as_ref().unwrap();
        let at_corner: Vec<f64> = snapshot
            .mesh
            .edges()
            .zip(&s.values)
            .filter(|([a, b], _)| *a == 0 || *b == 0)
            .map(|(_, &v)| v)
            .collect();
        assert_eq!(at_corner.len(), 2);
        assert!(at_corner.iter().all(|&v| (v - 1.0).abs() < 1e-12));
        let shorter = s.values.iter().filter(|&&v| v < 0.99).count();
        assert_eq!(shorter, s.values.len() - 2, "{:?}", s.values);
    }

    #[test]
    fn a_design_switch_is_undone_and_redone_like_an_edit() {
        let mut world = World::new();
        let (source, result) = (world.spawn_empty().id(), world.spawn_empty().id());
        let loaded = design();
        let a = design_state::capture(&loaded.world, loaded.entity).unwrap();
        let mut b = a.clone();
        b.positions.truncate(4);
        let mut edits = Edits::new(source, a.clone());
        // An edit on the source, then the switch to the result.
        edits.begin();
        edits.state.handles.0.push((1, DVec3::ONE));
        let edited = edits.state.clone();
        edits.switch_design(result, b.clone());
        assert_eq!((edits.design, &edits.state), (result, &b));
        assert_eq!(
            edits.initial(),
            &b,
            "Reset on the result returns to it as remeshed"
        );
        assert!(
            !edits.dirty.any(),
            "the world already holds the result's state"
        );
        assert!(edits.undo());
        assert_eq!((edits.design, &edits.state), (source, &edited));
        assert_eq!(edits.dirty, Dirty::ALL, "the source is restored as it was");
        assert_eq!(edits.initial(), &a);
        assert!(edits.redo());
        assert_eq!((edits.design, &edits.state), (result, &b));
        // Switching back (not undoing) brings the source's settings at its world positions.
        let mut moved = a.clone();
        moved.positions[0] = DVec3::splat(9.0);
        edits.switch_design(source, moved.clone());
        assert_eq!(edits.design, source);
        assert_eq!(edits.state.handles, edited.handles);
        assert_eq!(edits.state.positions, moved.positions);
        assert!(edits.undo());
        assert_eq!(edits.design, result);
    }
}
