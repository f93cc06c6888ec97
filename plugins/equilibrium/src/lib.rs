//! Nervi equilibrium (thesis §3.1, DESIGN §4): a gridshell truss in axial-force equilibrium
//! under vertical loads. Force densities are unknowns of the guided projection next to the
//! positions, so the same constraint does form-finding (positions move) and force-finding
//! (`SolverSettings::freeze_positions`: only the forces are solved on a given geometry).
//!
//! - [`loads`]: lumping of self-weight, area and point loads to the vertices;
//! - [`constraint`]: the [`Equilibrium`] component and its rows (sign convention, scales);
//! - [`outputs`]: member forces, reactions, stress tensor estimate (eq. 4.4), volume;
//! - [`validate`]: input checks with one-sentence errors.

pub mod constraint;
pub mod init;
pub mod loads;
pub mod outputs;
pub mod validate;

pub use constraint::{
    Equilibrium, EquilibriumMode, EquilibriumScales, FORCE_DENSITIES, FORCE_DENSITIES_BLOCK,
    ForceDensities, effective_force_densities,
};
pub use loads::LoadModel;
pub use outputs::{
    AllowableStress, EquilibriumOutputs, StressEstimate, StressTensors, analyse, force_densities,
    outputs, refresh_outputs, stress_tensors, update_equilibrium_outputs,
};
pub use validate::{EquilibriumError, check_inputs};

use bevy_app::{App, Plugin, PostUpdate};
use nervi_core::solver::{NerviAppExt, NerviBlockExt};

/// Registers [`Equilibrium`] and the `PostUpdate` system that refreshes its outputs.
pub struct NerviEquilibriumPlugin;

impl Plugin for NerviEquilibriumPlugin {
    fn build(&self, app: &mut App) {
        app.add_constraint::<Equilibrium>()
            .add_block_mirror(FORCE_DENSITIES_BLOCK)
            .add_systems(PostUpdate, update_equilibrium_outputs);
    }
}

#[cfg(test)]
mod tests;
#[cfg(test)]
pub(crate) mod testutil;
