//! One design's guided-projection state and its step (thesis §4.4.2, eq. 4.6).

use super::factor::{CgLimits, CgScratch, Factor, pcg};
use super::layout::{Layout, LayoutBuilder};
use super::normal::{NormalPattern, RowPattern};
use super::rows::Rows;
use super::settings::{SolverSettings, SolverStats, StepTimings, TermResidual};
use super::term::{DesignRef, DynTerm, TermKind, TermRegistry, Vars};
use crate::mesh::{DVec3, PolyMesh};
use crate::schema::{Metrics, Positions};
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
    #[error("the design has no constraint or energy to solve")]
    NoTerms,
    #[error("constraint `{term}` produced a non-finite row (at row {row}); check its inputs")]
    NonFiniteRow { term: &'static str, row: usize },
    #[error("constraint `{term}` has a non-finite or negative weight {weight}")]
    BadWeight { term: &'static str, weight: f64 },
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
    pub refactored: bool,
    pub cg_iterations: usize,
    pub step_size: f64,
    /// Largest |φ| over constraint rows at the start of the step.
    pub max_residual: f64,
}

/// ε is raised by this factor, at most this many times, when a factorization fails.
const EPSILON_RAISE: f64 = 10.0;
const MAX_EPSILON_RAISES: usize = 8;

/// Cached state of one design's solver: layout, patterns, symbolic and numeric factor, buffers.
#[derive(Default)]
pub struct GuidedProjection {
    signature: Vec<usize>,
    mesh_counts: (usize, usize),
    layout: Option<Layout>,
    scales: Vec<f64>,
    x: Vec<f64>,
    initial: Vec<DVec3>,
    length_scale: f64,
    rows: Vec<Rows>,
    pattern_scratch: RowPattern,
    row_pattern: RowPattern,
    normal: Option<NormalPattern>,
    factor: Option<Factor>,
    w: Vec<f64>,
    r: Vec<f64>,
    matrix: Vec<f64>,
    b: Vec<f64>,
    y: Vec<f64>,
    cg: CgScratch,
    stats: SolverStats,
    /// ε in use, and the setting it started from (see `step`).
    epsilon: f64,
    base_epsilon: f64,
    /// The factor holds a numeric factorization of this pattern (usable as preconditioner).
    numeric_valid: bool,
    reuse: ReusePolicy,
    last_max_residual: f64,
}

/// When to try conjugate gradients on the previous factor instead of refactoring.
///
/// A CG iteration costs about one pair of triangular solves, so CG may spend at most half a
/// factorization's worth of them; after a failure (early steps, large changes) it is not tried
/// again for 1, 2, 4, … steps, so failed attempts cost little over a solve.
#[derive(Debug, Default, Clone)]
struct ReusePolicy {
    factor_ms: f64,
    solve_ms: f64,
    backoff: usize,
    skip: usize,
}

impl ReusePolicy {
    fn iteration_budget(&self, max: usize) -> usize {
        if self.solve_ms <= 0.0 {
            return max;
        }
        ((0.5 * self.factor_ms / self.solve_ms) as usize).clamp(2, max)
    }

    fn record(&mut self, success: bool) {
        if success {
            self.backoff = 0;
        } else {
            self.backoff = (2 * self.backoff).clamp(1, 8);
            self.skip = self.backoff;
        }
    }
}

struct Term<'w> {
    term: &'w dyn DynTerm,
    kind: TermKind,
}

impl GuidedProjection {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn stats(&self) -> &SolverStats {
        &self.stats
    }

    pub fn layout(&self) -> Option<&Layout> {
        self.layout.as_ref()
    }

    /// The current unknowns (physical units), including auxiliary blocks.
    pub fn unknowns(&self) -> &[f64] {
        &self.x
    }

    /// Times one numeric factorization of the last assembled normal matrix (for benchmarks:
    /// the floor a step is compared with). `None` before the first step.
    pub fn time_factorization(&mut self) -> Option<f64> {
        let (normal, factor) = (self.normal.as_ref()?, self.factor.as_mut()?);
        let t = Instant::now();
        factor.factorize(normal, &self.matrix).ok()?;
        self.numeric_valid = true;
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
    ) -> Result<(StepReport, Vec<DVec3>, Metrics), SolveError> {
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
                terms.push(Term {
                    term,
                    kind: entry.kind,
                });
                signature.push(i);
            }
        }
        if terms.is_empty() {
            return Err(SolveError::NoTerms);
        }
        let counts = (mesh.n_vertices(), mesh.n_faces());
        if self.layout.is_none() || signature != self.signature || counts != self.mesh_counts {
            self.rebuild(e, mesh, &pos.0, &terms);
            self.signature = signature;
            self.mesh_counts = counts;
        }
        let layout = self.layout.as_ref().unwrap();
        // Positions may have been edited outside the solver (drags, resets): start from them.
        let pb = layout.positions();
        for (v, p) in pos.0.iter().enumerate() {
            self.x[pb.col(v, 0)..pb.col(v, 0) + 3].copy_from_slice(&p.to_array());
        }
        // ε follows the settings; a raise after a failed factorization decays back step by step.
        if self.base_epsilon != settings.epsilon {
            self.base_epsilon = settings.epsilon;
            self.epsilon = settings.epsilon;
        }
        let design = DesignRef {
            entity: e,
            mesh,
            initial: &self.initial,
            length_scale: self.length_scale,
        };

        // 1. Rows of every term, in parallel.
        let t = Instant::now();
        let vars = Vars { x: &self.x, layout };
        self.rows.resize_with(terms.len(), Rows::new);
        self.rows
            .par_iter_mut()
            .zip(terms.par_iter())
            .for_each(|(rows, t)| {
                rows.clear();
                t.term.rows(&design, &vars, rows);
            });
        let rows_ms = ms(t);

        // 2. Weighting, pattern check, normal equations.
        let t = Instant::now();
        self.pattern_scratch.clear();
        let mut residuals = Vec::with_capacity(terms.len());
        self.w.clear();
        self.r.clear();
        let frozen_end = if settings.freeze_positions {
            layout.positions().len
        } else {
            0
        };
        for (rows, t) in self.rows.iter().zip(&terms) {
            let weight = match t.kind {
                TermKind::Constraint => t.term.weight(),
                TermKind::Energy => settings.delta * t.term.weight(),
            };
            let (mut sum2, mut max, mut n) = (0.0f64, 0.0f64, 0usize);
            for chunk in &rows.chunks[..rows.used] {
                let mut start = 0usize;
                for (k, (&end, &phi)) in chunk.ends.iter().zip(&chunk.phi).enumerate() {
                    let end = end as usize;
                    for a in start..end {
                        let c = chunk.cols[a] as usize;
                        // A frozen unknown gets no entries: only ε² on its diagonal, so d = 0.
                        let live = c >= frozen_end;
                        self.w.push(if live {
                            weight * chunk.vals[a] * self.scales[c]
                        } else {
                            0.0
                        });
                        self.pattern_scratch.cols.push(c as u32);
                    }
                    // Row of the increment: ∇φᵀd = −φ(xₖ).
                    let rhs = -weight * phi;
                    if !rhs.is_finite()
                        || !self.w[self.w.len() - (end - start)..]
                            .iter()
                            .all(|v| v.is_finite())
                    {
                        return Err(SolveError::NonFiniteRow {
                            term: t.term.name(),
                            row: n + k,
                        });
                    }
                    self.r.push(rhs);
                    self.pattern_scratch
                        .ends
                        .push(self.pattern_scratch.cols.len() as u32);
                    sum2 += phi * phi;
                    max = max.max(phi.abs());
                    start = end;
                }
                n += chunk.phi.len();
            }
            residuals.push(TermResidual {
                name: t.term.name(),
                kind: t.kind,
                rows: n,
                rms: if n > 0 { (sum2 / n as f64).sqrt() } else { 0.0 },
                max,
            });
        }
        let mut symbolic_ms = 0.0;
        if self.normal.is_none() || self.pattern_scratch != self.row_pattern {
            let ts = Instant::now();
            std::mem::swap(&mut self.row_pattern, &mut self.pattern_scratch);
            let normal = NormalPattern::new(layout.len(), &self.row_pattern);
            let factor =
                Factor::analyse(&normal, settings.ordering).map_err(SolveError::Internal)?;
            self.matrix = vec![0.0; normal.nnz()];
            self.stats.normal_nnz = normal.nnz();
            self.stats.factor_nnz = factor.nnz();
            self.stats.symbolic_analyses += 1;
            self.normal = Some(normal);
            self.factor = Some(factor);
            self.numeric_valid = false;
            symbolic_ms = ms(ts);
        }
        let normal = self.normal.as_ref().unwrap();
        let n = layout.len();
        self.b.resize(n, 0.0);
        let eps2 = self.epsilon * self.epsilon;
        normal.fill_matrix(&self.w, eps2, &mut self.matrix);
        normal.fill_rhs(&self.w, &self.r, &mut self.b);
        let assembly_ms = ms(t) - symbolic_ms;

        // 3. Solve: CG on the previous factor while that is cheap, else refactor.
        let factor = self.factor.as_mut().unwrap();
        let (mut factor_ms, mut solve_ms) = (0.0, 0.0);
        let mut cg_iterations = 0;
        let mut solved = false;
        self.y.clear();
        self.y.resize(n, 0.0);
        if settings.reuse_factorization && self.numeric_valid && self.reuse.skip == 0 {
            let t = Instant::now();
            let limits = CgLimits {
                tol: settings.cg_tolerance,
                max_iter: self.reuse.iteration_budget(settings.cg_max_iterations),
            };
            let system = (normal, self.matrix.as_slice());
            let result = pcg(system, factor, &self.b, &mut self.y, limits, &mut self.cg);
            self.reuse.record(result.is_some());
            if let Some(it) = result {
                cg_iterations = it;
                solved = true;
            } else {
                self.y.fill(0.0);
            }
            solve_ms += ms(t);
        } else {
            self.reuse.skip = self.reuse.skip.saturating_sub(1);
        }
        let refactored = !solved;
        if !solved {
            let t = Instant::now();
            let mut raised = 0;
            while factor.factorize(normal, &self.matrix).is_err() {
                if raised == MAX_EPSILON_RAISES {
                    self.numeric_valid = false;
                    return Err(SolveError::Singular {
                        epsilon: self.epsilon,
                    });
                }
                let old = self.epsilon * self.epsilon;
                self.epsilon *= EPSILON_RAISE;
                let add = self.epsilon * self.epsilon - old;
                for &d in &normal.diag_slot {
                    self.matrix[d] += add;
                }
                raised += 1;
                self.stats.epsilon_raises += 1;
            }
            if raised == 0 {
                self.epsilon = (self.epsilon / EPSILON_RAISE).max(self.base_epsilon);
            }
            self.numeric_valid = true;
            self.stats.factorizations += 1;
            factor_ms = ms(t);
            let t = Instant::now();
            self.y.copy_from_slice(&self.b);
            factor.solve_in_place(&mut self.y);
            let direct_ms = ms(t);
            solve_ms += direct_ms;
            self.reuse.factor_ms = factor_ms;
            self.reuse.solve_ms = direct_ms;
        }
        if !self.y.iter().all(|v| v.is_finite()) {
            return Err(SolveError::NonFiniteStep);
        }
        let step_size = self.y.iter().map(|d| d.abs()).fold(0.0, f64::max);
        for ((x, d), s) in self.x.iter_mut().zip(&self.y).zip(&self.scales) {
            *x += d * s;
        }

        // 4. Metrics at the new point.
        let t = Instant::now();
        let vars = Vars { x: &self.x, layout };
        let mut metrics = Metrics::default();
        for t in &terms {
            t.term.metrics(&design, &vars, &mut metrics);
        }
        let metrics_ms = ms(t);
        let positions = vars.positions();

        let max_residual = residuals
            .iter()
            .filter(|r| r.kind == TermKind::Constraint)
            .map(|r| r.max)
            .fold(0.0, f64::max);
        // Thesis §4.4.2: stop "when a desired accuracy is achieved, or when no more improvement
        // is gained" — constraints competing with energies settle at a non-zero residual.
        let stalled = (self.last_max_residual - max_residual).abs() <= 1e-3 * max_residual;
        self.last_max_residual = max_residual;
        let converged =
            step_size < settings.step_tolerance && (max_residual < settings.tolerance || stalled);
        let s = &mut self.stats;
        s.iterations += 1;
        s.converged = converged;
        s.variables = n;
        s.rows = self.row_pattern.n_rows();
        s.epsilon = self.epsilon;
        s.refactored = refactored;
        s.cg_iterations = cg_iterations;
        s.step_size = step_size;
        if s.history.len() != residuals.len() {
            s.history = vec![Vec::new(); residuals.len()];
        }
        for (h, r) in s.history.iter_mut().zip(&residuals) {
            h.push(r.rms);
        }
        s.terms = residuals;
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
            refactored,
            cg_iterations,
            step_size,
            max_residual,
        };
        Ok((report, positions, metrics))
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
        self.layout = Some(layout);
        self.normal = None;
        self.factor = None;
        self.row_pattern.clear();
        self.stats = SolverStats::default();
        self.base_epsilon = f64::NAN; // forces ε to be taken from the settings
    }
}

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}
