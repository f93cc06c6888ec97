//! The built gridshell (issue "members, glass, walkthrough"): what a quad mesh becomes on
//! site. Three parts, each an ECS piece on the design entity:
//!
//! - `node_axes` ([`TorsionFreeAxes`]), a solver constraint: unit axes per vertex whose end
//!   axes are coplanar with every edge, mirrored into [`NodeAxes`];
//! - [`BuildSettings`] on a design asks for its [`Gridshell`] (members sized from
//!   [`MemberForces`] when present, glass panels, node caps, plinths, take-off), rebuilt in
//!   `PostUpdate` whenever its inputs change, like the frame analysis;
//! - [`optimize_node_axes`]: the axes of a finished mesh by a headless solve of that term.

pub mod axes;
pub mod gridshell;
pub mod parts;
pub mod sizing;

pub use axes::{
    NODE_AXES, NODE_AXES_BLOCK, NodeAxisSettings, TorsionFreeAxes, torsion_deg, torsion_stats,
};
pub use gridshell::{BuildSettings, Gridshell, Member, build};
pub use parts::PartMesh;
pub use sizing::{Governs, SizingRules};

use bevy_app::{App, Plugin, PostUpdate};
use bevy_ecs::prelude::*;
use nervi_core::mesh::{DVec3, MeshData, PolyMesh};
use nervi_core::prelude::*;
use nervi_core::schema::{NodeAxes, Supports};
use nervi_core::solver::NerviBlockExt;

/// Axial force per edge, tension positive (kN): what the members are sized for.
#[derive(Component, Debug, Clone, PartialEq, Default)]
pub struct MemberForces(pub Vec<f64>);

/// Why the design's gridshell could not be built.
#[derive(Component, Debug, Clone, PartialEq)]
pub struct GridshellFailed(pub String);

pub struct NerviBuildPlugin;

impl Plugin for NerviBuildPlugin {
    fn build(&self, app: &mut App) {
        app.add_constraint::<TorsionFreeAxes>()
            .add_block_mirror(NODE_AXES_BLOCK)
            .add_systems(PostUpdate, build_gridshells);
    }
}

type Inputs<'a> = (
    Entity,
    &'a PolyMesh,
    &'a Positions,
    Option<&'a NodeAxes>,
    Option<&'a MemberForces>,
    Option<&'a Supports>,
    &'a BuildSettings,
);

type InputChanged = Or<(
    Changed<BuildSettings>,
    Changed<Positions>,
    Changed<NodeAxes>,
    Changed<MemberForces>,
    Changed<Supports>,
    Changed<PolyMesh>,
)>;

fn build_gridshells(mut commands: Commands, designs: Query<Inputs, InputChanged>) {
    for (e, mesh, pos, axes, forces, supports, settings) in &designs {
        let normals;
        let axes = match axes.filter(|a| a.0.len() == mesh.n_vertices()) {
            Some(a) => &a.0,
            None => {
                normals = mesh.vertex_normals(&pos.0);
                &normals
            }
        };
        let forces = forces.map(|f| f.0.as_slice());
        match build(mesh, &pos.0, axes, forces, supports, settings) {
            Ok(g) => {
                commands.entity(e).insert(g).remove::<GridshellFailed>();
            }
            Err(m) => {
                commands
                    .entity(e)
                    .insert(GridshellFailed(m))
                    .remove::<Gridshell>();
            }
        }
    }
}

/// Node axes of a finished mesh and their torsion before (vertex normals) and after.
#[derive(Debug, Clone, PartialEq)]
pub struct AxesReport {
    pub axes: Vec<DVec3>,
    pub torsion_before_max_deg: f64,
    pub torsion_before_mean_deg: f64,
    pub torsion_max_deg: f64,
    pub torsion_mean_deg: f64,
    /// Largest angle between an axis and its vertex normal.
    pub max_tilt_deg: f64,
    pub iterations: usize,
}

/// Solves `node_axes` on `data` (positions held) for up to `iterations` steps.
pub fn optimize_node_axes(
    data: &MeshData,
    settings: NodeAxisSettings,
    iterations: usize,
) -> Result<AxesReport, String> {
    let normals = data.mesh.vertex_normals(&data.positions);
    if let Some(v) = normals.iter().position(|n| *n == DVec3::ZERO) {
        return Err(format!(
            "vertex {v} has no normal (no faces or degenerate ones)"
        ));
    }
    let (before_max, before_mean) = torsion_stats(&data.mesh, &data.positions, &normals);
    let mut app = App::new();
    app.add_plugins((NerviCorePlugin, NerviBuildPlugin));
    let world = app.world_mut();
    let e = spawn_design(world, "node axes", data.clone());
    world
        .entity_mut(e)
        .insert(TorsionFreeAxes::new(1.0, settings));
    let stats = nervi_core::solver::solve(world, e, iterations, |_, _| {})
        .map_err(|e| format!("node axes: {e}"))?;
    let axes = world
        .get::<NodeAxes>(e)
        .ok_or("node axes: the solver wrote no axes")?
        .0
        .clone();
    // The term's own metrics at the final axes (positions are held).
    let metrics = world.get::<Metrics>(e).ok_or("node axes: no metrics")?;
    let metric = |key: &str| {
        metrics
            .get(key)
            .ok_or_else(|| format!("node axes: no metric {key}"))
    };
    let (max, mean) = (metric("torsion_max_deg")?, metric("torsion_mean_deg")?);
    let max_tilt_deg = axes
        .iter()
        .zip(&normals)
        .map(|(a, n)| a.angle_between(*n).to_degrees())
        .fold(0.0, f64::max);
    Ok(AxesReport {
        axes,
        torsion_before_max_deg: before_max,
        torsion_before_mean_deg: before_mean,
        torsion_max_deg: max,
        torsion_mean_deg: mean,
        max_tilt_deg,
        iterations: stats.iterations,
    })
}

#[cfg(test)]
mod tests;
