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
pub(crate) mod normal;
pub(crate) mod ordering;
pub mod projection;
pub mod rows;
pub mod settings;
pub mod term;

pub use cache::TopologyCache;
pub use damping::{MAX_EPSILON, SUFFICIENT_DECREASE};
pub use factor::Ordering;
pub use layout::{Block, Layout, LayoutBuilder, POSITIONS};
pub use projection::{GuidedProjection, SolveError, StepReport};
pub use rows::{RowSink, Rows};
pub use settings::{
    Design, DesignSettings, HISTORY_CAPACITY, SolverSettings, SolverStats, StepRecord, StepTimings,
    TermResidual, Trial, Unknowns,
};
pub use term::{Constraint, DesignRef, DynTerm, NerviAppExt, TermKind, TermRegistry, Vars, cols3};

use crate::schema::{Metrics, Positions};
use bevy_app::{App, Plugin, Update};
use bevy_ecs::prelude::*;
use std::collections::HashMap;

/// Solver state of every design, by entity.
#[derive(Resource, Default)]
pub struct SolverStates(pub HashMap<Entity, GuidedProjection>);

/// Takes one guided-projection step on `entity` and writes positions, [`Metrics`],
/// [`SolverStats`] and [`Unknowns`] into it. On error nothing but `SolverStats::last_error` is changed.
pub fn step_design(world: &mut World, entity: Entity) -> Result<StepReport, SolveError> {
    world.init_resource::<SolverStates>();
    world.init_resource::<TermRegistry>();
    world.init_resource::<SolverSettings>();
    let settings = SolverSettings::of(world, entity);
    let result = world.resource_scope(|world, mut states: Mut<SolverStates>| {
        let registry = world.resource::<TermRegistry>();
        let gp = states.0.entry(entity).or_default();
        gp.step(world, entity, registry, &settings)
            .map(|(report, positions, metrics)| {
                let unknowns = Unknowns {
                    layout: gp.layout().expect("a step builds the layout").clone(),
                    values: gp.unknowns().to_vec(),
                };
                (report, positions, metrics, gp.stats().clone(), unknowns)
            })
    });
    // Edits made after this step carry a newer change tick than everything the step saw, so
    // the next step notices them (see `input_ticks` in `projection.rs`).
    world.increment_change_tick();
    match result {
        Ok((report, positions, metrics, stats, unknowns)) => {
            let mut e = world.entity_mut(entity);
            e.insert((Positions(positions), metrics, stats, unknowns));
            world.increment_change_tick();
            Ok(report)
        }
        Err(err) => {
            if let Ok(mut e) = world.get_entity_mut(entity) {
                let mut stats = e.get::<SolverStats>().cloned().unwrap_or_default();
                stats.last_error = Some(err.to_string());
                e.insert(stats);
            }
            Err(err)
        }
    }
}

/// Headless solve: up to `max_iterations` steps, stopping early when converged. `progress` is
/// called after every step with its report and the metrics at the new point.
pub fn solve(
    world: &mut World,
    entity: Entity,
    max_iterations: usize,
    mut progress: impl FnMut(&StepReport, &Metrics),
) -> Result<SolverStats, SolveError> {
    for _ in 0..max_iterations {
        let report = step_design(world, entity)?;
        let empty = Metrics::default();
        progress(&report, world.get::<Metrics>(entity).unwrap_or(&empty));
        if report.converged {
            break;
        }
    }
    Ok(world
        .get::<SolverStats>(entity)
        .cloned()
        .unwrap_or_default())
}

/// The `Update` system: `steps_per_frame` steps on every running design. A failing design is
/// paused with the error in its `SolverStats`.
pub fn guided_projection_system(world: &mut World) {
    let running: Vec<Entity> = world
        .query::<(Entity, &Design)>()
        .iter(world)
        .filter(|(_, d)| d.running)
        .map(|(e, _)| e)
        .collect();
    for entity in running {
        let steps = SolverSettings::of(world, entity).steps_per_frame;
        for _ in 0..steps.max(1) {
            match step_design(world, entity) {
                Ok(r) if r.converged => break,
                Ok(_) => {}
                Err(_) => {
                    if let Some(mut d) = world.get_mut::<Design>(entity) {
                        d.running = false;
                    }
                    break;
                }
            }
        }
    }
}

/// Spawns a design entity from a mesh and its positions.
pub fn spawn_design(world: &mut World, name: &str, data: crate::mesh::MeshData) -> Entity {
    world
        .spawn((
            Design {
                name: name.to_string(),
                running: false,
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
            .init_resource::<TermRegistry>()
            .add_systems(Update, guided_projection_system);
    }
}

#[cfg(test)]
mod tests;
