//! Finite-difference check of a constraint's rows, for plugin authors' tests.
//!
//! Compares every row's gradient with central differences of its value over *all* unknowns, so
//! a missing entry is caught as well as a wrong one, and checks that the row pattern does not
//! change under small perturbations.

use super::layout::LayoutBuilder;
use super::rows::Rows;
use super::term::{Constraint, DesignRef, Vars};
use crate::mesh::PolyMesh;
use crate::mesh::primitives::Noise;
use crate::schema::Positions;
use bevy_ecs::prelude::*;

/// Options of [`check_constraint`].
#[derive(Debug, Clone, Copy)]
pub struct FdOptions {
    /// Difference step in scaled units (fraction of each block's scale).
    pub h: f64,
    /// Random perturbation of all unknowns before the check, in scaled units, so that the
    /// check is not made at a point where the residuals vanish.
    pub perturbation: f64,
    pub seed: u64,
}

impl Default for FdOptions {
    fn default() -> Self {
        Self {
            h: 1e-6,
            perturbation: 0.05,
            seed: 7,
        }
    }
}

/// Result of a finite-difference check.
#[derive(Debug, Clone, PartialEq)]
pub struct FdReport {
    pub rows: usize,
    pub unknowns: usize,
    /// Largest |analytic − numeric| / max(1, |analytic|, |numeric|) (derivatives in scaled units).
    pub max_error: f64,
    /// (row, column, analytic, numeric) of the worst entry.
    pub worst: Option<(usize, usize, f64, f64)>,
    pub pattern_stable: bool,
    /// Largest |φ| at the perturbed point (so tests can see the check was not trivial).
    pub max_residual: f64,
}

impl FdReport {
    /// Panics with the details unless the Jacobian matches to `tol` and the pattern is stable.
    pub fn assert_ok(&self, tol: f64) {
        assert!(self.rows > 0, "the constraint wrote no rows");
        assert!(
            self.pattern_stable,
            "row pattern changed under perturbation"
        );
        assert!(
            self.max_error < tol,
            "Jacobian mismatch {:.3e} (tol {tol:e}) at (row, col, analytic, numeric) = {:?}",
            self.max_error,
            self.worst
        );
    }
}

fn dense_row(entries: &[(usize, f64)], n: usize) -> Vec<f64> {
    let mut g = vec![0.0; n];
    for &(c, v) in entries {
        g[c] += v;
    }
    g
}

/// Checks the constraint `T` of `entity` (which needs `PolyMesh` and `Positions`).
pub fn check_constraint<T: Constraint>(world: &World, entity: Entity, opts: FdOptions) -> FdReport {
    let e = world.entity(entity);
    let term = e.get::<T>().expect("entity lacks the constraint component");
    let mesh = e.get::<PolyMesh>().expect("entity lacks PolyMesh");
    let pos = &e.get::<Positions>().expect("entity lacks Positions").0;
    let length_scale = mesh.mean_edge_length(pos);
    let design = DesignRef {
        entity: e,
        mesh,
        initial: pos,
        length_scale,
    };
    let mut builder = LayoutBuilder::new(mesh.n_vertices(), length_scale);
    term.variables(&design, &mut builder);
    let layout = builder.finish();
    let scales = layout.scales();
    let mut x = vec![0.0; layout.len()];
    for (v, p) in pos.iter().enumerate() {
        x[3 * v..3 * v + 3].copy_from_slice(&p.to_array());
    }
    term.initialize(&design, &layout, &mut x);
    let mut noise = Noise::new(opts.seed);
    for (xi, s) in x.iter_mut().zip(&scales) {
        *xi += noise.uniform(-opts.perturbation, opts.perturbation) * s;
    }
    let eval = |x: &[f64]| {
        let mut rows = Rows::new();
        term.rows(&design, &Vars { x, layout: &layout }, &mut rows);
        rows.iter().collect::<Vec<_>>()
    };
    let base = eval(&x);
    let n = x.len();
    let pattern = |rows: &[(Vec<(usize, f64)>, f64)]| {
        rows.iter()
            .map(|(e, _)| e.iter().map(|&(c, _)| c).collect::<Vec<_>>())
            .collect::<Vec<_>>()
    };
    let base_pattern = pattern(&base);
    let analytic: Vec<Vec<f64>> = base.iter().map(|(e, _)| dense_row(e, n)).collect();
    let mut report = FdReport {
        rows: base.len(),
        unknowns: n,
        max_error: 0.0,
        worst: None,
        pattern_stable: true,
        max_residual: base.iter().map(|(_, p)| p.abs()).fold(0.0, f64::max),
    };
    for c in 0..n {
        let h = opts.h * scales[c];
        let mut xp = x.clone();
        xp[c] += h;
        let plus = eval(&xp);
        xp[c] -= 2.0 * h;
        let minus = eval(&xp);
        if plus.len() != base.len()
            || minus.len() != base.len()
            || pattern(&plus) != base_pattern
            || pattern(&minus) != base_pattern
        {
            report.pattern_stable = false;
            continue;
        }
        for r in 0..base.len() {
            // Derivatives per scaled unknown: ∂φ/∂y = s ∂φ/∂x.
            let numeric = (plus[r].1 - minus[r].1) / (2.0 * h) * scales[c];
            let a = analytic[r][c] * scales[c];
            let err = (a - numeric).abs() / 1f64.max(a.abs()).max(numeric.abs());
            if err > report.max_error {
                report.max_error = err;
                report.worst = Some((r, c, a, numeric));
            }
        }
    }
    report
}
