//! Solver settings and statistics components.

use super::factor::Ordering;
use super::term::TermKind;
use bevy_ecs::prelude::*;

/// Guided-projection settings (thesis eq. 4.6). The resource holds the defaults; a
/// [`DesignSettings`] component on a design overrides them for that design.
#[derive(Resource, Debug, Clone, PartialEq)]
pub struct SolverSettings {
    /// ε: weight of the regularizer ‖y − yₖ‖² (unknowns in units of the mean edge length).
    pub epsilon: f64,
    /// δ: global factor on every energy's weight (fairness, targets).
    pub delta: f64,
    /// Iteration limit of a headless solve.
    pub max_iterations: usize,
    /// Steps per frame in the interactive loop.
    pub steps_per_frame: usize,
    /// Converged when the step's largest change of a scaled unknown is below `step_tolerance`
    /// and either every constraint row's |φ| (dimensionless) is below `tolerance` or the largest
    /// |φ| changed by less than 0.1 % (no more improvement: constraints balanced by energies).
    pub tolerance: f64,
    pub step_tolerance: f64,
    pub ordering: Ordering,
    /// Factorize on all rayon threads: the elimination tree's independent subtrees side by
    /// side, then the top separators with parallel kernels (`supernodal.rs`). On 2 cores the
    /// 100×100 dome with equilibrium factorizes in 225–295 ms against 325–340 ms on one, the
    /// alignment at 2,029 vertices in ~60 against ~71 ms. (faer's own parallel factorization
    /// was slower than its sequential one here.) The factor is the same bit for bit either way.
    pub parallel_factorization: bool,
    /// Keep every vertex where it is and solve only the other unknowns (force-finding on a
    /// given geometry: the equilibrium check of someone else's design).
    pub freeze_positions: bool,
    /// Step control (see `damping.rs`). Off: every step is taken as solved (plain
    /// Gauss–Newton with the fixed ε of eq. 4.6), for comparison; a step with non-finite
    /// rows is still rejected.
    pub step_control: bool,
    /// Trials per step: a trial whose merit does not decrease enough is solved again with a
    /// larger ε (see `damping.rs`). The viewer uses fewer so that a frame stays short; a step
    /// whose trials all fail leaves the design where it was and the next step goes on from
    /// the raised ε.
    pub max_trials: usize,
    /// Before ε grows after a rejected trial, try half the step on the same factorization
    /// (see `projection.rs`). `None` (the default): as the design's terms ask
    /// ([`Constraint::BACKTRACK`](super::Constraint::BACKTRACK): the alignment does). Not on
    /// for every design: it changes the path of every plugin's solve, and the bundled Michell
    /// trusses and the L-shaped gridshell then miss their checks.
    pub backtrack: Option<bool>,
    /// Regularizing energies (fairness) keep their weight while the RMS of the constraint
    /// rows is above this (dimensionless: 0.01 is 1 % of an edge length or of the mean load)
    /// and fade in proportion below it …
    pub energy_fade_residual: f64,
    /// … down to this fraction of their weight (see `EnergySchedule` in `projection.rs`).
    pub energy_floor: f64,
    /// Trust radius: the largest move of a vertex coordinate in one step, in mean edge lengths.
    pub trust_radius: f64,
}

impl Default for SolverSettings {
    fn default() -> Self {
        Self {
            epsilon: 1e-3,
            delta: 1.0,
            max_iterations: 50,
            steps_per_frame: 1,
            tolerance: 1e-6,
            step_tolerance: 1e-5,
            ordering: Ordering::Auto,
            parallel_factorization: true,
            freeze_positions: false,
            step_control: true,
            max_trials: 8,
            backtrack: None,
            trust_radius: 1.0,
            energy_fade_residual: 0.01,
            energy_floor: 0.03,
        }
    }
}

/// Per-design solver settings. A separate type because in bevy 0.19 a `Resource` type put on
/// an ordinary entity is removed again (resources are entities marked `IsResource`).
#[derive(Component, Debug, Clone, PartialEq, Default)]
pub struct DesignSettings(pub SolverSettings);

impl SolverSettings {
    /// The settings that apply to `entity`: its [`DesignSettings`], else the resource.
    pub fn of(world: &World, entity: Entity) -> SolverSettings {
        match world.get::<DesignSettings>(entity) {
            Some(s) => s.0.clone(),
            None => world
                .get_resource::<SolverSettings>()
                .cloned()
                .unwrap_or_default(),
        }
    }
}

/// Residual of one term after the last step (dimensionless, weight not applied).
#[derive(Debug, Clone, PartialEq)]
pub struct TermResidual {
    pub name: &'static str,
    pub kind: TermKind,
    pub rows: usize,
    pub rms: f64,
    pub max: f64,
    /// This term's share of the merit: (weight · RMS)² · rows.
    pub merit: f64,
}

/// One solve of the damped step within a step (see `damping.rs`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Trial {
    pub epsilon: f64,
    /// Merit at the trial point (∞ where a row was not finite there).
    pub merit: f64,
    /// Merit decrease the linearization promised.
    pub predicted_decrease: f64,
    /// The step was shortened to the trust radius.
    pub clipped: bool,
    /// Half the solved step, tried after the full one was rejected (no new factorization).
    pub halved: bool,
    pub accepted: bool,
}

/// What one step did, kept in [`SolverStats::history`].
#[derive(Debug, Clone, PartialEq)]
pub struct StepRecord {
    pub iteration: usize,
    /// Merit (weighted sum of squared rows, energies included) before and after the step.
    pub merit_before: f64,
    pub merit: f64,
    /// ε after the step's control update.
    pub epsilon: f64,
    pub trials: Vec<Trial>,
    pub step_size: f64,
    /// RMS residual of every term after the step, in [`SolverStats::terms`] order.
    pub term_rms: Vec<f64>,
}

impl StepRecord {
    pub fn accepted(&self) -> bool {
        self.trials.iter().any(|t| t.accepted)
    }
}

/// Steps kept in [`SolverStats::history`]: a playground left running does not grow it.
pub const HISTORY_CAPACITY: usize = 500;

/// Wall-clock milliseconds of the parts of one step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepTimings {
    pub rows_ms: f64,
    pub assembly_ms: f64,
    /// Symbolic analysis (only when the pattern changed).
    pub symbolic_ms: f64,
    pub factor_ms: f64,
    pub solve_ms: f64,
    pub metrics_ms: f64,
    pub step_ms: f64,
}

/// What the solver did, for the UI, the CLI and the benchmarks.
#[derive(Component, Debug, Clone, PartialEq, Default)]
pub struct SolverStats {
    pub iterations: usize,
    pub converged: bool,
    pub variables: usize,
    pub rows: usize,
    pub normal_nnz: usize,
    pub factor_nnz: usize,
    /// Multiply-adds of one factorization ([`crate::solver::Factor::flops`]).
    pub factor_flops: f64,
    /// ε in use (raised above the setting by the step control or when a factorization was
    /// not positive definite).
    pub epsilon: f64,
    pub epsilon_raises: usize,
    /// Merit after the last step.
    pub merit: f64,
    /// Trials of every step so far, and how many of them were rejected.
    pub trials: usize,
    pub rejected_trials: usize,
    pub factorizations: usize,
    pub symbolic_analyses: usize,
    /// Largest change of a scaled unknown in the last step.
    pub step_size: f64,
    pub last: StepTimings,
    pub terms: Vec<TermResidual>,
    /// The last [`HISTORY_CAPACITY`] steps (for convergence plots and `--json`).
    pub history: std::collections::VecDeque<StepRecord>,
    pub last_error: Option<String>,
}

/// All unknowns of the design after the last step, with their layout: the auxiliary variable
/// blocks (face normals, force densities, …) as components see them, by block name.
#[derive(Component, Debug, Clone, PartialEq)]
pub struct Unknowns {
    /// Shared with the solver state (the layout changes only when it is rebuilt).
    pub layout: std::sync::Arc<super::layout::Layout>,
    pub values: Vec<f64>,
}

fn forget_solver_state(
    mut world: bevy_ecs::world::DeferredWorld,
    ctx: bevy_ecs::lifecycle::HookContext,
) {
    if let Some(mut states) = world.get_resource_mut::<super::SolverStates>() {
        states.0.remove(&ctx.entity);
    }
}

impl Unknowns {
    /// The values of block `name` (physical units), if the layout has it.
    pub fn block(&self, name: &str) -> Option<&[f64]> {
        self.layout.block(name).map(|b| &self.values[b.range()])
    }
}

/// Marks an entity as a design the solver works on; `running` makes the `Update` system
/// ([`super::guided_projection_system`]) step it. Removing it (or despawning the entity) drops
/// the design's solver state.
#[derive(Component, Debug, Clone, PartialEq, Default)]
#[component(on_remove = forget_solver_state)]
pub struct Design {
    pub name: String,
    pub running: bool,
    /// Steps the system may still take before it stops the design (`None`: no limit).
    pub steps_left: Option<usize>,
}

/// What the `Update` system did to a design in its last run: one result per step taken
/// (at most `steps_per_frame`; a batch ends early on convergence or an error).
#[derive(Component, Debug, Clone, PartialEq, Default)]
pub struct LastSteps(pub Vec<Result<super::StepReport, super::SolveError>>);
