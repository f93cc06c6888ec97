//! Frame analysis of a gridshell (thesis §4.5, §5.7): a linear 3D frame finite-element model
//! with one Euler–Bernoulli beam per mesh edge, rigid or pinned joints, the axial work ratio
//! w_a = U_axial / U, S235 utilization and fully stressed sizing.
//!
//! ECS: put [`FrameAnalysis`] (the settings) on a design entity; [`FrameAnalysisPlugin`]'s
//! system analyses it in `PostUpdate` whenever its positions, supports, loads, axes or settings
//! change, and stores [`FrameResults`] (or [`FrameAnalysisFailed`] with the reason). While the
//! solver runs on a design its analysis waits ([`FrameAnalysisStale`]) and follows when it
//! stops: one analysis of 5,000 vertices takes about 0.5 s, too long for every frame.

pub mod design;
pub mod element;
pub mod model;
pub mod section;
pub mod sizing;
pub mod solve;

#[cfg(test)]
mod tests;

use bevy_app::{App, Plugin, PostUpdate};
use bevy_ecs::prelude::*;
use nervi_core::mesh::PolyMesh;
use nervi_core::schema::{Loads, NodeAxes, Positions, Supports};
use nervi_core::solver::Design;

pub use design::{DEFAULT_SECTION, FrameSettings, SelfWeight, SupportCondition, frame_model};
pub use model::{FORMAT, FrameModel, Joints, Member, NodalLoad, NodeSupport};
pub use section::{Material, Section, SectionProperties};
pub use sizing::{Sizing, SizingReport};
pub use solve::{AnalysisError, FrameSolution, FrameSolver, MemberResult, analyze};

/// Settings of a design's frame analysis; its presence asks for the analysis.
#[derive(Component, Debug, Clone, PartialEq, Default)]
pub struct FrameAnalysis {
    pub frame: FrameSettings,
    /// Fully stressed sizing (with the settings' section as the minimum), or none.
    pub sizing: Option<Sizing>,
}

/// The analysed frame of a design.
#[derive(Component, Debug, Clone)]
pub struct FrameResults {
    /// The model analysed (sized sections when sizing ran).
    pub model: FrameModel,
    pub solution: FrameSolution,
    pub sizing: Option<SizingReport>,
}

/// The design changed while its solver ran: analysed when it stops.
#[derive(Component, Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct FrameAnalysisStale;

/// Why the design's frame could not be analysed (a mechanism, missing supports, …).
#[derive(Component, Debug, Clone, PartialEq)]
pub struct FrameAnalysisFailed(pub String);

impl FrameResults {
    /// The headline figures: (key, label, value, unit).
    pub fn metrics(&self) -> Vec<(&'static str, &'static str, f64, &'static str)> {
        let s = &self.solution;
        let volume = self.model.steel_volume();
        let mut out = vec![
            (
                "axial_work_ratio",
                "axial work ratio w_a",
                s.axial_work_ratio,
                "",
            ),
            (
                "strain_energy_knm",
                "strain energy",
                s.strain_energy,
                "kN·m",
            ),
            (
                "energy_balance_rel",
                "|U − ½F·d| / U",
                (s.strain_energy - s.external_work).abs() / s.strain_energy.max(f64::MIN_POSITIVE),
                "",
            ),
            (
                "max_displacement_mm",
                "max displacement",
                1e3 * s.max_displacement,
                "mm",
            ),
            (
                "max_utilization",
                "max utilization (S235)",
                s.max_utilization,
                "",
            ),
            (
                "total_load_kn",
                "total vertical load",
                -s.loads.iter().map(|l| l[2]).sum::<f64>(),
                "kN",
            ),
            (
                "vertical_reaction_kn",
                "vertical reactions",
                s.vertical_reaction(),
                "kN",
            ),
            ("steel_volume_m3", "steel volume", volume, "m³"),
            (
                "steel_mass_t",
                "steel mass",
                volume * self.model.material.density / 1e3,
                "t",
            ),
            ("members", "members", self.model.members.len() as f64, ""),
        ];
        if let Some(z) = &self.sizing {
            out.push((
                "sizing_iterations",
                "sizing iterations",
                z.iterations as f64,
                "",
            ));
            out.push((
                "sizing_converged",
                "sizing converged",
                f64::from(u8::from(z.converged)),
                "",
            ));
        }
        out
    }
}

/// Runs the analysis of every design with [`FrameAnalysis`] whose inputs changed.
pub struct FrameAnalysisPlugin;

impl Plugin for FrameAnalysisPlugin {
    fn build(&self, app: &mut App) {
        app.add_systems(PostUpdate, analyse_designs);
    }
}

type Inputs<'a> = (
    Entity,
    &'a PolyMesh,
    &'a Positions,
    Option<&'a Supports>,
    Option<&'a Loads>,
    Option<&'a NodeAxes>,
    &'a FrameAnalysis,
    Option<&'a Design>,
);

type InputChanged = Or<(
    Changed<FrameAnalysis>,
    Changed<Positions>,
    Changed<Supports>,
    Changed<Loads>,
    Changed<NodeAxes>,
    Changed<PolyMesh>,
    With<FrameAnalysisStale>,
)>;

fn analyse_designs(mut commands: Commands, designs: Query<Inputs, InputChanged>) {
    for (e, mesh, pos, supports, loads, axes, settings, design) in &designs {
        if design.is_some_and(|d| d.running) {
            commands.entity(e).insert(FrameAnalysisStale);
            continue;
        }
        commands.entity(e).remove::<FrameAnalysisStale>();
        match run(mesh, &pos.0, supports, loads, axes, settings) {
            Ok(r) => {
                commands.entity(e).insert(r).remove::<FrameAnalysisFailed>();
            }
            Err(m) => {
                commands
                    .entity(e)
                    .insert(FrameAnalysisFailed(m))
                    .remove::<FrameResults>();
            }
        }
    }
}

/// The analysis of one design (what the system runs), for callers outside a schedule.
pub fn run(
    mesh: &PolyMesh,
    p: &[nervi_core::mesh::DVec3],
    supports: Option<&Supports>,
    loads: Option<&Loads>,
    axes: Option<&NodeAxes>,
    settings: &FrameAnalysis,
) -> Result<FrameResults, String> {
    let model = frame_model(mesh, p, supports, loads, axes, &settings.frame)?;
    match &settings.sizing {
        None => {
            let solution = analyze(&model).map_err(|e| e.to_string())?;
            Ok(FrameResults {
                model,
                solution,
                sizing: None,
            })
        }
        Some(s) => {
            let report = sizing::size(&model, s).map_err(|e| e.to_string())?;
            Ok(FrameResults {
                model: report.model.clone(),
                solution: report.solution.clone(),
                sizing: Some(report),
            })
        }
    }
}
