//! Fully stressed sizing iterated with the analysis: every member's section is the base
//! section scaled by the smallest s ≥ 1 with utilization ≤ 1 under its current forces
//! (|N|/(s²A fy) + (|My|/Wy + |Mz|/Wz)/(s³ fy) = 1), then the frame is analysed again with the
//! new stiffnesses and weights, until no member changes by more than the tolerance.
//!
//! In an indeterminate frame force follows stiffness, and pure fully stressed resizing can
//! cycle (measured: fair, unoptimized roofs still moving after 20 rounds). After
//! [`Sizing::free_iterations`] rounds a member's scale may therefore only grow: the sequence
//! is then monotone and stops; members that lost force keep their larger section.

use crate::model::FrameModel;
use crate::solve::{AnalysisError, FrameSolution, FrameSolver, MemberResult};

/// Sizing controls.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sizing {
    pub max_iterations: usize,
    /// Rounds in which a section may also shrink.
    pub free_iterations: usize,
    /// Largest relative change of a member's scale that counts as converged.
    pub tolerance: f64,
}

impl Default for Sizing {
    fn default() -> Self {
        Self {
            max_iterations: 30,
            free_iterations: 5,
            tolerance: 0.01,
        }
    }
}

/// The outcome: the model with sized sections and its analysis.
#[derive(Debug, Clone)]
pub struct SizingReport {
    pub model: FrameModel,
    pub solution: FrameSolution,
    /// Scale of each member's section relative to the base (≥ 1).
    pub scales: Vec<f64>,
    pub iterations: usize,
    pub converged: bool,
    /// Steel volume (m³) and mass (kg) of the sized frame.
    pub steel_volume: f64,
    pub steel_mass: f64,
}

/// Sizes `base` (every member's section is the minimum one).
pub fn size(base: &FrameModel, sizing: &Sizing) -> Result<SizingReport, AnalysisError> {
    let mut solver = FrameSolver::new(base)?;
    let mut scales = vec![1.0; base.members.len()];
    let mut model = base.clone();
    let mut iterations = 0;
    loop {
        let solution = solver.solve(&model)?;
        iterations += 1;
        let fy = model.material.fy;
        let mut change: f64 = 0.0;
        let next: Vec<f64> = base
            .members
            .iter()
            .zip(&solution.members)
            .zip(&scales)
            .map(|((m, r), &old)| {
                let mut s = required_scale(&m.section.properties(), r, fy);
                if iterations > sizing.free_iterations {
                    s = s.max(old);
                }
                change = change.max((s - old).abs() / old);
                s
            })
            .collect();
        let converged = change <= sizing.tolerance;
        if converged || iterations >= sizing.max_iterations {
            let steel_volume = model.steel_volume();
            return Ok(SizingReport {
                steel_mass: steel_volume * model.material.density,
                steel_volume,
                model,
                solution,
                scales,
                iterations,
                converged,
            });
        }
        scales = next;
        for ((m, b), &s) in model.members.iter_mut().zip(&base.members).zip(&scales) {
            m.section = b.section.scaled(s);
        }
    }
}

/// Smallest s ≥ 1 with a/s² + b/s³ ≤ 1 (a = |N|/(A fy), b = bending part at s = 1).
fn required_scale(p: &crate::section::SectionProperties, r: &MemberResult, fy: f64) -> f64 {
    // The forces came from a member of the current scale; express them per base section.
    let a = r.n.abs() / (p.a * fy);
    let b = (r.my / p.wy + r.mz / p.wz) / fy;
    let u = |s: f64| a / (s * s) + b / (s * s * s);
    if u(1.0) <= 1.0 {
        return 1.0;
    }
    let (mut lo, mut hi) = (1.0, 2.0);
    while u(hi) > 1.0 {
        hi *= 2.0;
    }
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if u(mid) > 1.0 { lo = mid } else { hi = mid }
    }
    hi
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::section::Section;

    #[test]
    fn the_required_scale_makes_the_member_exactly_fully_stressed() {
        let p = Section::parse("chs 60x4").unwrap().properties();
        let fy = 235e3;
        let r = MemberResult {
            length: 1.0,
            end_forces: [0.0; 12],
            n: -3.0 * p.a * fy,
            vy: 0.0,
            vz: 0.0,
            t: 0.0,
            my: 0.5 * p.wy * fy,
            mz: 0.0,
            energy: Default::default(),
            axial_work_ratio: 0.0,
            utilization: 3.5,
        };
        let s = required_scale(&p, &r, fy);
        let u = 3.0 / (s * s) + 0.5 / (s * s * s);
        assert!((u - 1.0).abs() < 1e-9, "{s} {u}");
        let light = MemberResult {
            n: 0.1 * p.a * fy,
            my: 0.0,
            ..r
        };
        assert_eq!(required_scale(&p, &light, fy), 1.0);
    }
}
