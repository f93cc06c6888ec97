//! Nervi: form-finding of freeform glass-and-steel gridshells (Pellis's thesis pipeline).
//! This crate is the application: the plugin group, scene files, the headless solve and the
//! benchmarks behind the `nervi` binary.

pub mod analyze_cmd;
pub mod bench;
pub mod export_cmd;
pub mod gridshell_cmd;
pub mod michell_cmd;
pub mod pipeline_cmd;
pub mod pipeline_plot;
pub mod remesh_cmd;
pub mod remesh_guides;
pub mod report;
pub mod scene;

use bevy_app::{PluginGroup, PluginGroupBuilder};

/// Every Nervi plugin that runs headless.
pub struct NerviPlugins;

impl PluginGroup for NerviPlugins {
    fn build(self) -> PluginGroupBuilder {
        PluginGroupBuilder::start::<Self>()
            .add(nervi_core::NerviCorePlugin)
            .add(nervi_geometry::NerviGeometryPlugin)
            .add(nervi_equilibrium::NerviEquilibriumPlugin)
            // After equilibrium: the alignment reads the force densities it declares.
            .add(nervi_alignment::NerviAlignmentPlugin)
            .add(nervi_targets::NerviTargetsPlugin)
            // Acts only on designs with a `FrameAnalysis`.
            .add(nervi_analysis::FrameAnalysisPlugin)
            // `node_axes` and the built gridshell of designs with `BuildSettings`.
            .add(nervi_build::NerviBuildPlugin)
            .add(nervi_remesh::RemeshPlugin)
            // The `stress` and `alignment` guides read equilibrium's and alignment's data.
            .add(remesh_guides::NerviRemeshGuides)
    }
}

/// A headless app with every plugin.
pub fn headless_app() -> bevy_app::App {
    let mut app = bevy_app::App::new();
    app.add_plugins(NerviPlugins);
    app
}

pub mod prelude {
    pub use crate::scene::{Scene, SceneError};
    pub use crate::{NerviPlugins, headless_app};
    pub use nervi_core::prelude::*;
}
