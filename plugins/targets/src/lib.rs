//! Form-finding targets on the guided-projection solver (thesis ch. 5–6), each an energy
//! minimized by iteratively reweighted least squares:
//! - [`AbsoluteCurvature`]: total absolute curvature 𝒞 = ∫|κ₁| + |κ₂| (§6.5), visually smooth
//!   skins, on the shape-operator unknowns shared with the alignment plugin
//!   (`nervi_geometry::shape_operator`);
//! - [`smoothness`]: the measures that judge it — the mesh energy 𝓔 (§6.4) and the good-saddle
//!   check (§6.3);
//! - [`michell`]: volume-optimal 2D trusses (§5.4), whose post-optimization runs on the terms
//!   `truss_equilibrium` and `truss_volume`;
//! - [`gridshell`]: material-minimizing height fields (§5.5–5.6), the constraint sets C1–C8
//!   and the target of eq. 5.17.

pub mod absolute_curvature;
pub mod gridshell;
pub mod michell;
pub mod smoothness;

pub use absolute_curvature::AbsoluteCurvature;

use bevy_app::{App, Plugin};
use nervi_core::solver::NerviAppExt;

/// A headless app with the core, geometry and target plugins: what the Michell
/// post-optimization solves in, and the tests' app.
pub fn solver_app() -> App {
    let mut app = App::new();
    app.add_plugins((
        nervi_core::NerviCorePlugin,
        nervi_geometry::NerviGeometryPlugin,
        NerviTargetsPlugin,
    ));
    app
}

/// Registers the targets (and the shape-operator term they require).
pub struct NerviTargetsPlugin;

impl Plugin for NerviTargetsPlugin {
    fn build(&self, app: &mut App) {
        app.add_constraint::<nervi_geometry::ShapeOperator>()
            .add_energy::<AbsoluteCurvature>()
            .add_constraint::<michell::truss::TrussEquilibrium>()
            .add_constraint::<michell::truss::TrussDomain>()
            .add_energy::<michell::truss::TrussVolume>()
            .add_constraint::<gridshell::FitHeight>()
            .add_constraint::<gridshell::FitStress>()
            .add_constraint::<gridshell::StressSymmetry>()
            .add_constraint::<gridshell::MetricSet>()
            .add_constraint::<gridshell::EigenvalueSet>()
            .add_constraint::<gridshell::EigenvectorSet>()
            .add_constraint::<gridshell::StressCurvatureAlignment>()
            .add_constraint::<gridshell::FieldEquilibrium>()
            .add_constraint::<gridshell::FreeEdge>()
            .add_constraint::<gridshell::BoundaryAlignment>()
            .add_energy::<gridshell::FieldVolume>();
    }
}

#[cfg(test)]
mod tests;
