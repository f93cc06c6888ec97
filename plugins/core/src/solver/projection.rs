//! One design's guided-projection state and its step (thesis §4.4.2, eq. 4.6), with the step
//! control of DESIGN §3.4: the merit M(x) = Σ (ωφ(x))² over every row of every term (energies
//! with δ·ω) is the quantity each step linearizes; a trial step is taken only when M decreases
//! by a fair share of what the linearization promised, else ε grows and the same matrix is
//! factorized again (see `damping.rs`). Held unknowns (fixed supports) are eliminated
//! (`held.rs`).

use super::damping::{Damping, SUFFICIENT_DECREASE};
use super::factor::{Factor, Ordering};
use super::held::Elimination;
use super::layout::{Layout, LayoutBuilder};
use super::normal::{NormalPattern, RowPattern};
use super::rows::Rows;
use super::settings::{SolverSettings, SolverStats, StepRecord, StepTimings, TermResidual, Trial};
use super::term::{DesignRef, DynTerm, TermKind, TermRegistry, Vars};
use crate::mesh::{DVec3, PolyMesh};
use crate::schema::{Metrics, Positions};
use bevy_ecs::change_detection::Tick;
use bevy_ecs::component::ComponentId;
use bevy_ecs::prelude::*;
use rayon::prelude::*;
use std::time::Instant;

/// Why a step could not be taken. Nothing is written into the design when this happens.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SolveError {
    #[error("entity {0:?} is not a design (it needs PolyMesh and Positions components)")]
    NotADesign(Entity),
    #[error("the design has {positions} positions but its mesh has {vertices} vertices")]
    PositionCount { positions: usize, vertices: usize },
    #[error("the design's positions contain a non-finite coordinate at vertex {0}")]
    NonFinitePosition(usize),
    #[error("{0}")]
    BadInput(String),
    #[error("the design has no constraint or energy to solve")]
    NoTerms,
    #[error("constraint `{term}` produced a non-finite row (at row {row}); check its inputs")]
    NonFiniteRow { term: &'static str, row: usize },
    #[error("constraint `{term}` has a non-finite or negative weight {weight}")]
    BadWeight { term: &'static str, weight: f64 },
    #[error("constraint `{term}` holds unknown {column}, which does not exist or is not finite")]
    BadHeld { term: &'static str, column: usize },
    #[error(
        "the normal matrix stayed singular after raising the regularizer ε to {epsilon:e}; \
         the constraints are contradictory or degenerate"
    )]
    Singular { epsilon: f64 },
    #[error("the step produced non-finite unknowns (ill-conditioned system)")]
    NonFiniteStep,
    #[error("{0}")]
    Internal(String),
}

/// Per-step figures returned to callers (CLI progress, benchmarks).
#[derive(Debug, Clone, PartialEq)]
pub struct StepReport {
    pub iteration: usize,
    pub timings: StepTimings,
    pub converged: bool,
    pub step_size: f64,
    /// Largest |φ| over constraint rows after the step.
    pub max_residual: f64,
    /// Merit before and after the step (equal when no trial was accepted).
    pub merit_before: f64,
    pub merit: f64,
    pub epsilon: f64,
    pub trials: usize,
    pub accepted: bool,
}

/// A factorization that is not positive definite raises ε at most this many times.
const MAX_INDEFINITE_RAISES: usize = 8;

/// Cached state of one design's solver: layout, patterns, symbolic and numeric factor, buffers.
#[derive(Default)]
pub struct GuidedProjection {
    signature: Vec<usize>,
    topology: u64,
    /// Change tick of the design's `Supports` when the layout was built: supports hold the
    /// shape the state was built from, so changed supports rebuild it from the positions.
    supports_tick: Option<Tick>,
    layout: Option<std::sync::Arc<Layout>>,
    scales: Vec<f64>,
    x: Vec<f64>,
    x_trial: Vec<f64>,
    initial: Vec<DVec3>,
    length_scale: f64,
    rows: Vec<Rows>,
    trial_rows: Vec<Rows>,
    held: Vec<(usize, f64)>,
    held_mask: Vec<bool>,
    /// `rows` hold the rows at `x` for the design's components as `input_ticks` recorded.
    rows_valid: bool,
    input_ticks: Vec<(ComponentId, Tick)>,
    elimination: Elimination,
    system: System,
    stats: SolverStats,
    damping: Damping,
    schedule: EnergySchedule,
    last_max_residual: f64,
}

/// The fading of the regularizing energies (thesis §4.4.2: the fairness weight is reduced as
/// iterations proceed). They keep the early, large steps of a design far from its constraints
/// smooth and the mesh sound; near a solution they must not trade away constraints that can be
/// met. So their weights are multiplied by σ = clamp(r / `energy_fade_residual`,
/// `energy_floor`, 1), r the RMS of the constraint rows at the start of the step: full weight
/// while the constraints are far from met, fading with the residual below that. σ never rises
/// while the design is not edited, so the merit, which includes the energies, only falls; an
/// edit (positions moved from outside, handles changed, a new layout) starts it at 1 again.
/// (A schedule by step count alone, σ = ½ᵏ, let a 920-vertex roof degenerate into slivers by
/// step 5 while its equilibrium error was still 38 %.)
#[derive(Debug, Clone)]
struct EnergySchedule {
    factor: f64,
    handles: Option<crate::schema::Handles>,
}

impl Default for EnergySchedule {
    fn default() -> Self {
        Self {
            factor: 1.0,
            handles: None,
        }
    }
}

impl EnergySchedule {
    /// σ for this step, given the constraint rows' RMS `r` (`None`: no constraint rows).
    fn update(&mut self, r: Option<f64>, settings: &SolverSettings) -> f64 {
        if let Some(r) = r.filter(|r| r.is_finite()) {
            let target = (r / settings.energy_fade_residual).clamp(settings.energy_floor, 1.0);
            self.factor = self.factor.min(target);
        }
        self.factor
    }
}

/// The linear algebra of a step: rows over the compact unknowns, the normal matrix, its factor.
#[derive(Default)]
struct System {
    pattern_scratch: RowPattern,
    row_pattern: RowPattern,
    normal: Option<NormalPattern>,
    factor: Option<Factor>,
    /// Weighted, scaled entries of every row (aligned with `row_pattern.cols`).
    w: Vec<f64>,
    /// −ωφ of every row.
    r: Vec<f64>,
    matrix: Vec<f64>,
    b: Vec<f64>,
    y: Vec<f64>,
    factorizations: usize,
    indefinite_raises: usize,
}

struct Term<'w> {
    term: &'w dyn DynTerm,
    kind: TermKind,
    /// Effective weight ω of its rows (δ·weight for energies, times σ for regularizers).
    weight: f64,
    base_weight: f64,
    regularizer: bool,
}

/// Merit and per-term residuals of rows evaluated at one point.
struct Evaluation {
    merit: f64,
    residuals: Vec<TermResidual>,
}

/// Every term's rows at `vars`, in parallel.
fn compute_rows(rows: &mut Vec<Rows>, terms: &[Term], design: &DesignRef, vars: &Vars) {
    rows.resize_with(terms.len(), Rows::new);
    rows.par_iter_mut()
        .zip(terms.par_iter())
        .for_each(|(rows, t)| {
            rows.clear();
            t.term.rows(design, vars, rows);
        });
}

/// The merit Σ (ωφ)² of `rows` and every term's residual statistics. A non-finite value makes
/// the merit non-finite.
fn evaluate(rows: &[Rows], terms: &[Term]) -> Evaluation {
    let mut merit = 0.0;
    let residuals = rows
        .iter()
        .zip(terms)
        .map(|(rows, t)| {
            let (mut sum2, mut max, mut n) = (0.0f64, 0.0f64, 0usize);
            for phi in rows.values() {
                sum2 += phi * phi;
                max = max.max(phi.abs());
                n += 1;
            }
            let share = t.weight * t.weight * sum2;
            merit += share;
            TermResidual {
                name: t.term.name(),
                kind: t.kind,
                rows: n,
                rms: if n > 0 { (sum2 / n as f64).sqrt() } else { 0.0 },
                max,
                merit: share,
            }
        })
        .collect();
    Evaluation { merit, residuals }
}

/// Change ticks of the design's components but those the solver writes itself (positions are
/// compared by value; the mirrored blocks, e.g. the force densities, are its outputs): the
/// same ticks mean that nothing its rows depend on was edited.
fn input_ticks(world: &World, e: EntityRef) -> Vec<(ComponentId, Tick)> {
    let mut own: Vec<ComponentId> = [
        world.component_id::<Positions>(),
        world.component_id::<Metrics>(),
        world.component_id::<super::SolverStats>(),
        world.component_id::<super::Unknowns>(),
    ]
    .into_iter()
    .flatten()
    .collect();
    if let Some(mirrors) = world.get_resource::<super::BlockMirrors>() {
        own.extend(mirrors.components(world));
    }
    e.archetype()
        .components()
        .iter()
        .filter(|id| !own.contains(id))
        .filter_map(|&id| Some((id, e.get_change_ticks_by_id(id)?.changed)))
        .collect()
}

/// Supports and handles must name existing vertices: an index past the end would make a
/// term write into another block's columns.
fn check_inputs(e: EntityRef, n: usize) -> Result<(), SolveError> {
    if let Some(s) = e.get::<crate::schema::Supports>()
        && s.0.len() != n
    {
        return Err(SolveError::BadInput(format!(
            "the design's supports list {} vertices but its mesh has {n}",
            s.0.len()
        )));
    }
    if let Some(h) = e.get::<crate::schema::Handles>() {
        for (v, t) in &h.0 {
            if *v >= n {
                return Err(SolveError::BadInput(format!(
                    "a handle is on vertex {v}, which does not exist (the mesh has {n})"
                )));
            }
            if !t.is_finite() {
                return Err(SolveError::BadInput(format!(
                    "the handle on vertex {v} has a non-finite target {t}"
                )));
            }
        }
    }
    Ok(())
}

/// RMS of the constraint (not energy) rows, unweighted; `None` without constraint rows.
fn constraint_rms(rows: &[Rows], terms: &[Term]) -> Option<f64> {
    let (mut sum, mut n) = (0.0, 0usize);
    for (rows, t) in rows.iter().zip(terms) {
        if t.kind == TermKind::Constraint {
            for phi in rows.values() {
                sum += phi * phi;
                n += 1;
            }
        }
    }
    (n > 0).then(|| (sum / n as f64).sqrt())
}

/// Largest |φ| over the constraint (not energy) rows.
fn max_constraint_residual(residuals: &[TermResidual]) -> f64 {
    residuals
        .iter()
        .filter(|r| r.kind == TermKind::Constraint)
        .map(|r| r.max)
        .fold(0.0, f64::max)
}

impl GuidedProjection {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn stats(&self) -> &SolverStats {
        &self.stats
    }

    pub fn layout(&self) -> Option<&Layout> {
        self.layout.as_deref()
    }

    /// The layout, shared (for the design's [`super::Unknowns`]).
    pub fn shared_layout(&self) -> Option<std::sync::Arc<Layout>> {
        self.layout.clone()
    }

    /// The current unknowns (physical units), including auxiliary blocks.
    pub fn unknowns(&self) -> &[f64] {
        &self.x
    }

    /// Times one numeric factorization of the last assembled normal matrix (for benchmarks:
    /// the floor a step is compared with). `None` before the first step.
    pub fn time_factorization(&mut self) -> Option<f64> {
        let sys = &mut self.system;
        let (normal, factor) = (sys.normal.as_ref()?, sys.factor.as_mut()?);
        let t = Instant::now();
        factor.factorize(normal, &sys.matrix).ok()?;
        Some(ms(t))
    }

    /// Forget the layout and factorizations (next step rebuilds them from the components).
    pub fn reset(&mut self) {
        *self = Self::default();
    }

    /// Takes one step on `entity`. Returns the new positions and metrics; the caller writes
    /// them into the world (see [`super::step_design`]).
    pub fn step(
        &mut self,
        world: &World,
        entity: Entity,
        registry: &TermRegistry,
        settings: &SolverSettings,
    ) -> Result<(StepReport, Vec<DVec3>, Metrics, StepRecord), SolveError> {
        let t_step = Instant::now();
        let e = world
            .get_entity(entity)
            .map_err(|_| SolveError::NotADesign(entity))?;
        let (Some(mesh), Some(pos)) = (e.get::<PolyMesh>(), e.get::<Positions>()) else {
            return Err(SolveError::NotADesign(entity));
        };
        if pos.0.len() != mesh.n_vertices() {
            return Err(SolveError::PositionCount {
                positions: pos.0.len(),
                vertices: mesh.n_vertices(),
            });
        }
        if let Some(v) = pos.0.iter().position(|p| !p.is_finite()) {
            return Err(SolveError::NonFinitePosition(v));
        }
        check_inputs(e, mesh.n_vertices())?;
        // An edit restarts the energy schedule: the energies shape the next large steps again.
        let handles = e.get::<crate::schema::Handles>();
        let edited = self.layout.as_ref().is_some_and(|l| {
            let pb = l.positions();
            pos.0.len() != pb.count()
                || pos.0.iter().enumerate().any(|(v, p)| {
                    let c = pb.col(v, 0);
                    p.to_array() != [self.x[c], self.x[c + 1], self.x[c + 2]]
                })
        }) || handles != self.schedule.handles.as_ref();
        if edited {
            self.schedule = EnergySchedule {
                factor: 1.0,
                handles: handles.cloned(),
            };
        }
        let mut terms = Vec::new();
        let mut signature = Vec::new();
        for (i, entry) in registry.entries().iter().enumerate() {
            if let Some(term) = entry.get(e) {
                let weight = term.weight();
                if !weight.is_finite() || weight < 0.0 {
                    return Err(SolveError::BadWeight {
                        term: term.name(),
                        weight,
                    });
                }
                let weight = match entry.kind {
                    TermKind::Constraint if entry.hard => super::term::HARD_WEIGHT * weight,
                    TermKind::Constraint => weight,
                    TermKind::Energy => settings.delta * weight,
                };
                terms.push(Term {
                    term,
                    kind: entry.kind,
                    weight,
                    base_weight: weight,
                    regularizer: entry.kind == TermKind::Energy && entry.regularizer,
                });
                signature.push(i);
            }
        }
        if terms.is_empty() {
            return Err(SolveError::NoTerms);
        }
        let supports_tick = world
            .component_id::<crate::schema::Supports>()
            .and_then(|id| e.get_change_ticks_by_id(id))
            .map(|t| t.changed);
        if self.layout.is_none()
            || signature != self.signature
            || mesh.topology_id() != self.topology
            || supports_tick != self.supports_tick
        {
            self.rebuild(e, mesh, &pos.0, &terms);
            self.signature = signature;
            self.topology = mesh.topology_id();
            self.supports_tick = supports_tick;
        }
        let layout = self.layout.as_ref().unwrap();
        // Positions may have been edited outside the solver (drags, resets): start from them.
        let pb = layout.positions();
        for (v, p) in pos.0.iter().enumerate() {
            self.x[pb.col(v, 0)..pb.col(v, 0) + 3].copy_from_slice(&p.to_array());
        }
        self.damping.set_base(settings.epsilon);
        let design = DesignRef {
            entity: e,
            mesh,
            initial: &self.initial,
            length_scale: self.length_scale,
        };
        for t in &terms {
            t.term
                .check(&design, layout)
                .map_err(|m| SolveError::BadInput(format!("{}: {m}", t.term.name())))?;
        }

        // 0. Held unknowns: set them, and eliminate them from the step.
        self.held.clear();
        for t in &terms {
            let before = self.held.len();
            t.term.held(&design, layout, &mut self.held);
            if let Some(&(column, _)) = self.held[before..]
                .iter()
                .find(|(c, v)| *c >= layout.len() || !v.is_finite())
            {
                return Err(SolveError::BadHeld {
                    term: t.term.name(),
                    column,
                });
            }
        }
        if settings.freeze_positions {
            self.held.extend(pb.range().map(|c| (c, self.x[c])));
        }
        let mut mask = vec![false; layout.len()];
        for &(c, v) in &self.held {
            self.x[c] = v;
            mask[c] = true;
        }
        let mask_changed = mask != self.held_mask;
        if mask_changed {
            self.elimination = Elimination::new(&mask, pb.len);
            self.held_mask = mask;
        }

        // 1. Rows and merit at the current point: those of the last step's end, unless the
        // design was edited since (its components' change ticks or its positions).
        let t = Instant::now();
        let ticks = input_ticks(world, e);
        let vars = Vars { x: &self.x, layout };
        // Every term sees the new point: each may reweight, and then only its rows change.
        let reweighted: Vec<bool> = terms
            .iter()
            .map(|t| t.term.begin_step(&design, &vars))
            .collect();
        if !self.rows_valid || edited || ticks != self.input_ticks || mask_changed {
            compute_rows(&mut self.rows, &terms, &design, &vars);
        } else {
            self.rows
                .par_iter_mut()
                .zip(terms.par_iter())
                .zip(reweighted.par_iter())
                .filter(|(_, again)| **again)
                .for_each(|((rows, t), _)| {
                    rows.clear();
                    t.term.rows(&design, &vars, rows);
                });
        }
        self.input_ticks = ticks;
        self.rows_valid = true;
        let mut rows_ms = ms(t);
        let sigma = self
            .schedule
            .update(constraint_rms(&self.rows, &terms), settings);
        for t in terms.iter_mut().filter(|t| t.regularizer) {
            t.weight = t.base_weight * sigma;
        }
        let start = evaluate(&self.rows, &terms);
        let merit_before = start.merit;

        // 2. Weighting, pattern check, normal equations over the unknowns not held.
        let t = Instant::now();
        let sys = &mut self.system;
        sys.assemble(&self.rows, &terms, &self.elimination, &self.scales)?;
        let n = self.elimination.len();
        let mut symbolic_ms = 0.0;
        if let Some(nnz) = sys.analyse_if_changed(n, settings, layout, &self.elimination)? {
            symbolic_ms = nnz.ms;
            self.stats.normal_nnz = nnz.normal;
            self.stats.factor_nnz = nnz.factor;
            self.stats.factor_flops = nnz.flops;
            self.stats.symbolic_analyses += 1;
        }
        sys.fill(self.damping.epsilon2());
        let assembly_ms = ms(t) - symbolic_ms;

        // 3. Trials: solve, bound, evaluate; accept a sufficient decrease, else raise ε.
        let (mut factor_ms, mut solve_ms) = (0.0, 0.0);
        let mut trials = Vec::new();
        let mut accepted: Option<(Evaluation, f64)> = None;
        let mut step_size = 0.0;
        let max_trials = settings.max_trials.max(1);
        let backtrack = settings
            .backtrack
            .unwrap_or_else(|| terms.iter().any(|t| t.term.backtracks()));
        // The merit ratio of a full step whose half was accepted.
        let mut full_ratio = None;
        while trials.len() < max_trials {
            let solved = sys.solve(&mut self.damping)?;
            factor_ms += solved.factor_ms;
            solve_ms += solved.solve_ms;
            if !sys.y.iter().all(|v| v.is_finite()) {
                return Err(SolveError::NonFiniteStep);
            }
            let positions = self.elimination.free_positions();
            let largest = sys.y[..positions]
                .iter()
                .map(|d| d.abs())
                .fold(0.0, f64::max);
            let outside = settings.trust_radius > 0.0 && largest > settings.trust_radius;
            if settings.step_control
                && outside
                && trials.len() + 1 < max_trials
                && !self.damping.exhausted()
            {
                // The trust region is the constraint ‖d‖∞ ≤ radius: the step that meets it is
                // the one of a larger ε (shortening this one would keep its poor direction).
                trials.push(Trial {
                    epsilon: self.damping.epsilon(),
                    merit: f64::INFINITY,
                    predicted_decrease: 0.0,
                    clipped: true,
                    halved: false,
                    accepted: false,
                });
                let add = self.damping.shorten(largest / settings.trust_radius);
                sys.add_to_diagonal(add);
                continue;
            }
            let clipped =
                settings.step_control && clip(&mut sys.y, positions, settings.trust_radius);
            let mut point = TrialPoint {
                x: &self.x,
                x_trial: &mut self.x_trial,
                rows: &mut self.trial_rows,
                elimination: &self.elimination,
                scales: &self.scales,
            };
            let mut outcome = point.evaluate(sys, &terms, &design, layout, &start, settings);
            rows_ms += outcome.rows_ms;
            trials.push(outcome.record(self.damping.epsilon(), clipped, false));
            if !outcome.ok
                && settings.step_control
                && backtrack
                && outcome.merit.is_finite()
                && !clipped
            {
                // Backtrack before raising ε: half the step, on the same factorization (a
                // Gauss–Newton step that overshoots a strongly nonlinear row usually
                // decreases the merit at half its length, and rows cost a fraction of a
                // factorization). Accepted, it still raises ε for the next step, as the
                // full step's rejection would have.
                full_ratio = Some(outcome.merit / start.merit.max(f64::MIN_POSITIVE));
                sys.y.iter_mut().for_each(|d| *d *= 0.5);
                let half = point.evaluate(sys, &terms, &design, layout, &start, settings);
                rows_ms += half.rows_ms;
                trials.push(half.record(self.damping.epsilon(), clipped, true));
                if half.ok {
                    outcome = half;
                } else {
                    full_ratio = None;
                }
            }
            if outcome.ok {
                step_size = sys.y.iter().map(|d| d.abs()).fold(0.0, f64::max);
                let rho = (start.merit - outcome.merit) / outcome.predicted.max(f64::MIN_POSITIVE);
                accepted = Some((outcome.evaluation, rho));
                break;
            }
            if self.damping.exhausted() {
                break;
            }
            let add = self
                .damping
                .reject(outcome.merit / start.merit.max(f64::MIN_POSITIVE));
            sys.add_to_diagonal(add);
        }
        let rejected = trials.iter().filter(|t| !t.accepted).count();
        let (end, accepted_step) = match accepted {
            Some((evaluation, rho)) => {
                std::mem::swap(&mut self.x, &mut self.x_trial);
                std::mem::swap(&mut self.rows, &mut self.trial_rows);
                match full_ratio {
                    _ if !settings.step_control => {}
                    Some(ratio) => self.damping.overshot(ratio),
                    None => self.damping.accept(rho),
                }
                (evaluation, true)
            }
            None => (start, false),
        };

        // 4. Metrics at the new point.
        let t = Instant::now();
        let vars = Vars { x: &self.x, layout };
        let mut metrics = Metrics::default();
        for t in &terms {
            t.term.metrics(&design, &vars, &mut metrics);
        }
        let metrics_ms = ms(t);
        let positions = vars.positions();

        let max_residual = max_constraint_residual(&end.residuals);
        // Thesis §4.4.2: stop "when a desired accuracy is achieved, or when no more improvement
        // is gained" — constraints competing with energies settle at a non-zero residual.
        let stalled = (self.last_max_residual - max_residual).abs() <= 1e-3 * max_residual;
        self.last_max_residual = max_residual;
        let converged = if accepted_step {
            step_size < settings.step_tolerance && (max_residual < settings.tolerance || stalled)
        } else {
            // Nothing decreases the merit any more, even with the largest ε.
            self.damping.exhausted()
        };
        let s = &mut self.stats;
        s.iterations += 1;
        s.converged = converged;
        s.variables = n;
        s.rows = sys.row_pattern.n_rows();
        s.epsilon = self.damping.epsilon();
        s.epsilon_raises = sys.indefinite_raises;
        s.factorizations = sys.factorizations;
        s.merit = end.merit;
        s.trials += trials.len();
        s.rejected_trials += rejected;
        s.step_size = step_size;
        let n_trials = trials.len();
        let record = StepRecord {
            iteration: s.iterations,
            merit_before,
            merit: end.merit,
            epsilon: s.epsilon,
            trials,
            step_size,
            term_rms: end.residuals.iter().map(|r| r.rms).collect(),
        };
        s.terms = end.residuals;
        s.last = StepTimings {
            rows_ms,
            assembly_ms,
            symbolic_ms,
            factor_ms,
            solve_ms,
            metrics_ms,
            step_ms: ms(t_step),
        };
        s.last_error = None;
        let report = StepReport {
            iteration: s.iterations,
            timings: s.last,
            converged,
            step_size,
            max_residual,
            merit_before,
            merit: s.merit,
            epsilon: s.epsilon,
            trials: n_trials,
            accepted: accepted_step,
        };
        Ok((report, positions, metrics, record))
    }

    fn rebuild(&mut self, e: EntityRef, mesh: &PolyMesh, pos: &[DVec3], terms: &[Term]) {
        let length_scale = {
            let l = mesh.mean_edge_length(pos);
            if l.is_finite() && l > 0.0 { l } else { 1.0 }
        };
        self.initial = pos.to_vec();
        self.length_scale = length_scale;
        let design = DesignRef {
            entity: e,
            mesh,
            initial: &self.initial,
            length_scale,
        };
        let mut builder = LayoutBuilder::new(mesh.n_vertices(), length_scale);
        for t in terms {
            t.term.variables(&design, &mut builder);
        }
        let layout = builder.finish();
        self.x = vec![0.0; layout.len()];
        for (v, p) in pos.iter().enumerate() {
            self.x[3 * v..3 * v + 3].copy_from_slice(&p.to_array());
        }
        for t in terms {
            t.term.initialize(&design, &layout, &mut self.x);
        }
        self.scales = layout.scales();
        self.layout = Some(std::sync::Arc::new(layout));
        self.held_mask.clear();
        self.rows_valid = false;
        self.elimination = Elimination::default();
        self.system = System::default();
        self.stats = SolverStats::default();
        self.damping = Damping::default();
        self.schedule.factor = 1.0;
        self.last_max_residual = 0.0;
    }
}

/// Shortens `y` so that no vertex coordinate (the first `positions` entries) moves more than
/// `radius` mean edge lengths. Returns whether it did.
fn clip(y: &mut [f64], positions: usize, radius: f64) -> bool {
    let largest = y[..positions].iter().map(|d| d.abs()).fold(0.0, f64::max);
    if radius > 0.0 && largest > radius {
        let t = radius / largest;
        y.iter_mut().for_each(|d| *d *= t);
        true
    } else {
        false
    }
}

/// Where a trial step lands: the point, its rows, and what it takes to get there.
struct TrialPoint<'a> {
    x: &'a [f64],
    x_trial: &'a mut Vec<f64>,
    rows: &'a mut Vec<Rows>,
    elimination: &'a Elimination,
    scales: &'a [f64],
}

/// The merit at a trial point against the model's prediction.
struct Outcome {
    evaluation: Evaluation,
    merit: f64,
    predicted: f64,
    ok: bool,
    rows_ms: f64,
}

impl Outcome {
    fn record(&self, epsilon: f64, clipped: bool, halved: bool) -> Trial {
        Trial {
            epsilon,
            merit: self.merit,
            predicted_decrease: self.predicted,
            clipped,
            halved,
            accepted: self.ok,
        }
    }
}

impl TrialPoint<'_> {
    /// Rows and merit at x + `sys.y`; accepted when the decrease is a sufficient fraction of
    /// the predicted one.
    fn evaluate(
        &mut self,
        sys: &System,
        terms: &[Term],
        design: &DesignRef,
        layout: &Layout,
        start: &Evaluation,
        settings: &SolverSettings,
    ) -> Outcome {
        let predicted = start.merit - sys.model_merit();
        self.x_trial.clear();
        self.x_trial.extend_from_slice(self.x);
        self.elimination
            .add_scaled(&sys.y, self.scales, self.x_trial);
        let t = Instant::now();
        let vars = Vars {
            x: self.x_trial,
            layout,
        };
        compute_rows(self.rows, terms, design, &vars);
        let rows_ms = ms(t);
        let evaluation = evaluate(self.rows, terms);
        let merit = if evaluation.merit.is_finite() {
            evaluation.merit
        } else {
            f64::INFINITY
        };
        let decrease = start.merit - merit;
        // A step the model calls useless (at a minimum, up to round-off) is fine if it
        // does not make things worse.
        let ok = if !settings.step_control {
            merit.is_finite()
        } else if predicted > 1e-14 * start.merit.max(f64::MIN_POSITIVE) {
            decrease >= SUFFICIENT_DECREASE * predicted
        } else {
            merit <= start.merit
        };
        Outcome {
            evaluation,
            merit,
            predicted,
            ok,
            rows_ms,
        }
    }
}

/// Sizes of a new symbolic analysis.
struct Analysis {
    normal: usize,
    factor: usize,
    flops: f64,
    ms: f64,
}

impl System {
    /// Weighted, scaled entries `w`, right-hand sides `r` = −ωφ and the pattern of the rows
    /// over the compact (not held) columns. Chunk by chunk in parallel: a first pass counts
    /// each chunk's kept entries (and finds the first non-finite row), a second writes them at
    /// their offsets.
    fn assemble(
        &mut self,
        rows: &[Rows],
        terms: &[Term],
        elimination: &Elimination,
        scales: &[f64],
    ) -> Result<(), SolveError> {
        // (term, chunk, the chunk's first row within its term)
        let mut jobs = Vec::new();
        for (t, rows) in rows.iter().enumerate() {
            let mut first = 0;
            for chunk in &rows.chunks[..rows.used] {
                jobs.push((t, chunk, first));
                first += chunk.phi.len();
            }
        }
        let counts: Vec<(usize, Option<usize>)> = jobs
            .par_iter()
            .map(|&(_, chunk, first)| {
                let (mut kept, mut bad) = (0, None);
                let mut start = 0usize;
                for (k, (&end, &phi)) in chunk.ends.iter().zip(&chunk.phi).enumerate() {
                    let end = end as usize;
                    let mut finite = phi.is_finite();
                    for a in start..end {
                        finite &= chunk.vals[a].is_finite();
                        kept += elimination.compact(chunk.cols[a] as usize).is_some() as usize;
                    }
                    if !finite && bad.is_none() {
                        bad = Some(first + k);
                    }
                    start = end;
                }
                (kept, bad)
            })
            .collect();
        if let Some((j, row)) = counts
            .iter()
            .enumerate()
            .find_map(|(j, &(_, bad))| bad.map(|row| (j, row)))
        {
            return Err(SolveError::NonFiniteRow {
                term: terms[jobs[j].0].term.name(),
                row,
            });
        }
        let entries: usize = counts.iter().map(|c| c.0).sum();
        let n_rows: usize = jobs.iter().map(|j| j.1.phi.len()).sum();
        let p = &mut self.pattern_scratch;
        self.w.resize(entries, 0.0);
        self.r.resize(n_rows, 0.0);
        p.cols.resize(entries, 0);
        p.ends.resize(n_rows, 0);
        let mut parts = Vec::with_capacity(jobs.len());
        let (mut w, mut cols) = (&mut self.w[..], &mut p.cols[..]);
        let (mut r, mut ends) = (&mut self.r[..], &mut p.ends[..]);
        let mut offset = 0;
        for (job, &(kept, _)) in jobs.iter().zip(&counts) {
            let m = job.1.phi.len();
            let (w_head, w_tail) = std::mem::take(&mut w).split_at_mut(kept);
            let (c_head, c_tail) = std::mem::take(&mut cols).split_at_mut(kept);
            let (r_head, r_tail) = std::mem::take(&mut r).split_at_mut(m);
            let (e_head, e_tail) = std::mem::take(&mut ends).split_at_mut(m);
            parts.push((job, offset, w_head, c_head, r_head, e_head));
            (w, cols, r, ends) = (w_tail, c_tail, r_tail, e_tail);
            offset += kept;
        }
        parts
            .into_par_iter()
            .for_each(|(&(t, chunk, _), offset, w, cols, r, ends)| {
                let weight = terms[t].weight;
                let (mut e, mut start) = (0, 0usize);
                for (k, (&end, &phi)) in chunk.ends.iter().zip(&chunk.phi).enumerate() {
                    let end = end as usize;
                    for a in start..end {
                        let c = chunk.cols[a] as usize;
                        if let Some(kc) = elimination.compact(c) {
                            w[e] = weight * chunk.vals[a] * scales[c];
                            cols[e] = kc;
                            e += 1;
                        }
                    }
                    // Row of the increment: ∇φᵀd = −φ(xₖ).
                    r[k] = -weight * phi;
                    ends[k] = (offset + e) as u32;
                    start = end;
                }
            });
        Ok(())
    }

    /// Redoes the normal pattern and the symbolic analysis when the row pattern changed.
    fn analyse_if_changed(
        &mut self,
        n: usize,
        settings: &SolverSettings,
        layout: &Layout,
        elimination: &Elimination,
    ) -> Result<Option<Analysis>, SolveError> {
        if self.normal.as_ref().is_some_and(|p| p.n == n)
            && self.pattern_scratch == self.row_pattern
        {
            return Ok(None);
        }
        let t = Instant::now();
        std::mem::swap(&mut self.row_pattern, &mut self.pattern_scratch);
        let normal = NormalPattern::new(n, &self.row_pattern);
        // Only nested dissection reads which unknowns are single-element auxiliaries.
        let local = (settings.ordering != Ordering::Amd)
            .then(|| element_local(&self.row_pattern, layout, elimination));
        let factor = Factor::analyse_with_locals(
            &normal,
            settings.ordering,
            settings.parallel_factorization,
            local.as_deref(),
        )
        .map_err(SolveError::Internal)?;
        self.matrix = vec![0.0; normal.nnz()];
        let analysis = Analysis {
            normal: normal.nnz(),
            factor: factor.nnz(),
            flops: factor.flops(),
            ms: 0.0,
        };
        self.normal = Some(normal);
        self.factor = Some(factor);
        Ok(Some(Analysis {
            ms: ms(t),
            ..analysis
        }))
    }

    /// Fills HᵀH + ε²I and Hᵀr.
    fn fill(&mut self, epsilon2: f64) {
        let normal = self.normal.as_ref().expect("analysed");
        self.b.resize(normal.n, 0.0);
        normal.fill_matrix(&self.w, epsilon2, &mut self.matrix);
        normal.fill_rhs(&self.w, &self.r, &mut self.b);
    }

    fn add_to_diagonal(&mut self, add: f64) {
        let normal = self.normal.as_ref().expect("analysed");
        for &d in &normal.diag_slot {
            self.matrix[d] += add;
        }
    }

    /// Solves the assembled system into `y` by a fresh factorization, raising ε while it is
    /// not positive definite. (Conjugate gradients preconditioned by the previous step's factor
    /// were tried and dropped: on no benchmark did they converge, though the normal matrix
    /// changes by only 5e-5–3e-3 between steps — the weak rows, fairness and ε², change a lot
    /// relative to themselves — so every attempt cost a solve and a product for nothing.)
    fn solve(&mut self, damping: &mut Damping) -> Result<Solved, SolveError> {
        let normal = self.normal.as_ref().expect("analysed");
        let factor = self.factor.as_mut().expect("analysed");
        self.y.clear();
        self.y.resize(normal.n, 0.0);
        let t = Instant::now();
        let mut raised = 0;
        while factor.factorize(normal, &self.matrix).is_err() {
            if raised == MAX_INDEFINITE_RAISES {
                return Err(SolveError::Singular {
                    epsilon: damping.epsilon(),
                });
            }
            let add = damping.raise_for_indefinite();
            for &d in &normal.diag_slot {
                self.matrix[d] += add;
            }
            raised += 1;
            self.indefinite_raises += 1;
        }
        self.factorizations += 1;
        let factor_ms = ms(t);
        let t = Instant::now();
        self.y.copy_from_slice(&self.b);
        factor.solve_in_place(&mut self.y);
        let direct_ms = ms(t);
        Ok(Solved {
            factor_ms,
            solve_ms: direct_ms,
        })
    }

    /// The merit the linearization predicts after the step `y`: Σₖ (ωφₖ + ∇(ωφₖ)·y)². Summed
    /// in fixed blocks, so that the result, and every accept/reject decision made with it, does
    /// not depend on how the threads were scheduled.
    fn model_merit(&self) -> f64 {
        const BLOCK: usize = 2048;
        let p = &self.row_pattern;
        let blocks: Vec<f64> = (0..p.n_rows().div_ceil(BLOCK))
            .into_par_iter()
            .map(|b| {
                (b * BLOCK..((b + 1) * BLOCK).min(p.n_rows()))
                    .map(|k| {
                        let range = p.row(k);
                        let jy: f64 = p.cols[range.clone()]
                            .iter()
                            .zip(&self.w[range])
                            .map(|(&c, &w)| w * self.y[c as usize])
                            .sum();
                        let g = jy - self.r[k];
                        g * g
                    })
                    .sum::<f64>()
            })
            .collect();
        blocks.iter().sum()
    }
}

/// Per compact unknown: whether it belongs to a block of single-element auxiliaries, one that
/// no row touches at two of its elements (a vertex's shape operator, a face's normal).
/// Nested dissection eliminates these first (see `ordering::local_first`). Positions are
/// never local.
fn element_local(rows: &RowPattern, layout: &Layout, elimination: &Elimination) -> Vec<bool> {
    let blocks = layout.blocks();
    let mut block_of = vec![0u32; layout.len()];
    for (b, block) in blocks.iter().enumerate() {
        block_of[block.range()].fill(b as u32);
    }
    let element = |k: u32| {
        let c = elimination.full(k as usize);
        let b = block_of[c] as usize;
        (b, (c - blocks[b].offset) / blocks[b].dim)
    };
    let mut coupled = vec![false; blocks.len()];
    coupled[0] = true; // positions
    let mut seen: Vec<(usize, usize)> = Vec::new();
    for r in 0..rows.n_rows() {
        seen.clear();
        for &k in &rows.cols[rows.row(r)] {
            let (b, e) = element(k);
            match seen.iter().find(|s| s.0 == b) {
                Some(&(_, first)) => coupled[b] |= first != e,
                None => seen.push((b, e)),
            }
        }
    }
    (0..elimination.len() as u32)
        .map(|k| !coupled[element(k).0])
        .collect()
}

/// How [`System::solve`] solved.
struct Solved {
    factor_ms: f64,
    solve_ms: f64,
}

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}
