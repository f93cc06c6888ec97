//! Guided projection (Tang et al. 2014; thesis §4.4.2): the solver every plugin feeds.
//!
//! Each step linearizes every constraint, assembles
//! (HᵀH + δ²KᵀK + ε²I) y = Hᵀr + δ²Kᵀs + ε²yₖ in scaled unknowns y (see [`layout`]), solves it
//! with a sparse Cholesky whose symbolic analysis is kept while the pattern is, and writes the
//! positions back into the design's [`Positions`].

pub mod cache;
pub(crate) mod damping;
pub mod entries;
pub mod factor;
pub mod fd;
pub(crate) mod held;
pub mod layout;
pub mod mirror;
pub(crate) mod normal;
pub(crate) mod ordering;
pub mod projection;
pub mod rows;
pub mod settings;
pub mod sparse;
pub(crate) mod supernodal;
pub mod term;

pub use cache::TopologyCache;
pub use damping::{MAX_EPSILON, SUFFICIENT_DECREASE};
pub use factor::{AUTO_ND_FLOPS, Factor, NotPositiveDefinite, Ordering};
pub use layout::{Block, Layout, LayoutBuilder, POSITIONS};
pub use mirror::{BlockKey, BlockMirrors, BlockValues, NerviBlockExt};
pub use projection::{GuidedProjection, SolveError, StepReport};
pub use rows::{RowSink, Rows};
pub use settings::{
    Design, DesignSettings, HISTORY_CAPACITY, LastSteps, SolverSettings, SolverStats, StepRecord,
    StepTimings, TermResidual, Trial, Unknowns,
};
pub use sparse::SymmetricPattern;
pub use term::{
    Constraint, DesignRef, DynTerm, HARD_WEIGHT, NerviAppExt, TermEntry, TermKind, TermRegistry,
    Vars, cols3, parse_scene_table,
};

use crate::mesh::DVec3;
use crate::schema::{Metrics, Positions};
use bevy_app::{App, Plugin, Update};
use bevy_ecs::prelude::*;
use std::collections::HashMap;

/// Solver state of every design, by entity.
#[derive(Resource, Default)]
pub struct SolverStates(pub HashMap<Entity, GuidedProjection>);

/// Takes one guided-projection step on `entity` and writes positions (in place), [`Metrics`],
/// [`SolverStats`] (its history bounded by [`HISTORY_CAPACITY`]) and [`Unknowns`] into it,
/// then the typed block components ([`BlockMirrors`]). On error nothing but
/// `SolverStats::last_error` is changed.
pub fn step_design(world: &mut World, entity: Entity) -> Result<StepReport, SolveError> {
    world.init_resource::<SolverStates>();
    world.init_resource::<TermRegistry>();
    world.init_resource::<SolverSettings>();
    world.init_resource::<BlockMirrors>();
    let settings = SolverSettings::of(world, entity);
    let result = world.resource_scope(|world, mut states: Mut<SolverStates>| {
        let registry = world.resource::<TermRegistry>();
        let gp = states.0.entry(entity).or_default();
        gp.step(world, entity, registry, &settings)
            .map(|(report, positions, metrics, record)| {
                let layout = gp.shared_layout().expect("a step builds the layout");
                (
                    report,
                    positions,
                    metrics,
                    record,
                    gp.stats().clone(),
                    layout,
                )
            })
    });
    // Edits made after this step carry a newer change tick than everything the step saw, so
    // the next step notices them (see `input_ticks` in `projection.rs`).
    world.increment_change_tick();
    match result {
        Ok((report, positions, metrics, record, stats, layout)) => {
            write_back(world, entity, positions, metrics, record, stats, layout);
            world.increment_change_tick();
            Ok(report)
        }
        Err(err) => {
            if let Ok(mut e) = world.get_entity_mut(entity) {
                match e.get_mut::<SolverStats>() {
                    Some(mut s) => s.last_error = Some(err.to_string()),
                    None => {
                        e.insert(SolverStats {
                            last_error: Some(err.to_string()),
                            ..Default::default()
                        });
                    }
                }
            }
            Err(err)
        }
    }
}

/// Writes a step's results into the design, reusing the components' allocations.
fn write_back(
    world: &mut World,
    entity: Entity,
    positions: Vec<DVec3>,
    metrics: Metrics,
    record: StepRecord,
    stats: SolverStats,
    layout: std::sync::Arc<Layout>,
) {
    let values: Vec<f64> = {
        let states = world.resource::<SolverStates>();
        states.0[&entity].unknowns().to_vec()
    };
    let mirrors = world.resource::<BlockMirrors>().clone();
    let mut e = world.entity_mut(entity);
    match e.get_mut::<Positions>() {
        Some(mut p) if p.0.len() == positions.len() => p.0.copy_from_slice(&positions),
        _ => {
            e.insert(Positions(positions));
        }
    }
    e.insert(metrics);
    // The history lives in the component: the solver state keeps none (no copy per step).
    let mut history = e
        .get_mut::<SolverStats>()
        .map(|mut s| std::mem::take(&mut s.history))
        .unwrap_or_default();
    if stats.iterations <= 1 {
        history.clear(); // a new layout: a new solve
    }
    if history.len() == HISTORY_CAPACITY {
        history.pop_front();
    }
    history.push_back(record);
    e.insert(SolverStats { history, ..stats });
    match e.get_mut::<Unknowns>() {
        Some(mut u) => {
            u.layout = layout.clone();
            u.values.clone_from(&values);
        }
        None => {
            e.insert(Unknowns {
                layout: layout.clone(),
                values: values.clone(),
            });
        }
    }
    mirrors.write(&mut e, &layout, &values);
}

/// Headless solve: up to `max_iterations` steps, stopping early when converged. Each step is
/// one run of the world's `Main` schedule with the design running for one step, so it goes
/// through [`guided_projection_system`] and the `PostUpdate` analysis exactly as an app frame
/// does (the world must come from an `App` with [`GuidedProjectionPlugin`]). `progress` is
/// called after every step with its report and the metrics at the new point.
pub fn solve(
    world: &mut World,
    entity: Entity,
    max_iterations: usize,
    mut progress: impl FnMut(&StepReport, &Metrics),
) -> Result<SolverStats, SolveError> {
    let was_running = design_mut(world, entity)?.running;
    let result = (|| {
        for _ in 0..max_iterations {
            let mut d = design_mut(world, entity)?;
            d.running = true;
            d.steps_left = Some(1);
            world.entity_mut(entity).remove::<LastSteps>();
            world.try_run_schedule(bevy_app::Main).map_err(|_| {
                SolveError::Internal(
                    "the world has no Main schedule: build it with App::new() and \
                     NerviCorePlugin"
                        .into(),
                )
            })?;
            let report = world
                .get::<LastSteps>(entity)
                .and_then(|s| s.0.last().cloned())
                .ok_or_else(|| {
                    SolveError::Internal(
                        "no guided-projection system stepped the design: add NerviCorePlugin"
                            .into(),
                    )
                })??;
            let empty = Metrics::default();
            progress(&report, world.get::<Metrics>(entity).unwrap_or(&empty));
            if report.converged {
                break;
            }
        }
        Ok(())
    })();
    if let Ok(mut d) = design_mut(world, entity) {
        d.running = was_running;
        d.steps_left = None;
    }
    result?;
    Ok(world
        .get::<SolverStats>(entity)
        .cloned()
        .unwrap_or_default())
}

fn design_mut(world: &mut World, entity: Entity) -> Result<Mut<'_, Design>, SolveError> {
    world
        .get_mut::<Design>(entity)
        .ok_or(SolveError::NotADesign(entity))
}

/// The `Update` system: up to `steps_per_frame` steps (and no more than
/// [`Design::steps_left`]) on every running design, their results in [`LastSteps`]. A design
/// that fails is paused, the error in its `SolverStats` and `LastSteps`; one that runs out of
/// steps is paused too.
pub fn guided_projection_system(world: &mut World) {
    let running: Vec<(Entity, Option<usize>)> = world
        .query::<(Entity, &Design)>()
        .iter(world)
        .filter(|(_, d)| d.running)
        .map(|(e, d)| (e, d.steps_left))
        .collect();
    for (entity, steps_left) in running {
        let steps = SolverSettings::of(world, entity).steps_per_frame.max(1);
        let steps = steps_left.map_or(steps, |left| steps.min(left));
        let mut results = Vec::with_capacity(steps);
        for _ in 0..steps {
            let result = step_design(world, entity);
            let go_on = matches!(&result, Ok(r) if !r.converged);
            results.push(result);
            if !go_on {
                break;
            }
        }
        let failed = matches!(results.last(), Some(Err(_)));
        if let Ok(mut e) = world.get_entity_mut(entity) {
            if let Some(mut d) = e.get_mut::<Design>() {
                if let Some(left) = d.steps_left.as_mut() {
                    *left = left.saturating_sub(results.len());
                    d.running &= *left > 0;
                }
                d.running &= !failed;
            }
            e.insert(LastSteps(results));
        }
    }
}

/// Spawns a design entity from a mesh and its positions.
pub fn spawn_design(world: &mut World, name: &str, data: crate::mesh::MeshData) -> Entity {
    world
        .spawn((
            Design {
                name: name.to_string(),
                ..Default::default()
            },
            data.mesh,
            Positions(data.positions),
            Metrics::default(),
            SolverStats::default(),
        ))
        .id()
}

/// Registers the solver's resources and its `Update` system.
pub struct GuidedProjectionPlugin;

impl Plugin for GuidedProjectionPlugin {
    fn build(&self, app: &mut App) {
        app.init_resource::<SolverSettings>()
            .init_resource::<SolverStates>()
            .init_resource::<BlockMirrors>()
            .init_resource::<TermRegistry>()
            .add_systems(Update, guided_projection_system);
    }
}

#[cfg(test)]
mod tests;
