//! Line overlays drawn with gizmos every frame: ground grid, support and handle glyphs,
//! point-load arrows, the hovered vertex, and per-vertex direction crosses (principal stress or
//! curvature directions) from whichever [`OverlaySources`] the application registers; the
//! face and member colourings those sources also carry are drawn by [`crate::viewport`].

use crate::mesh_build::to_vec3;
use crate::solver_host::{Edits, Snapshot};
use crate::viewport::{LegendInfo, ViewSettings};
use bevy::prelude::*;
use nervi_core::mesh::{DVec3, bounding_box};
use nervi_core::schema::Support;
use std::sync::Arc;

/// Two directions at a point, scaled to the length to draw relative to the edge length
/// (e.g. by anisotropy), as principal stress or curvature directions are.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cross {
    pub at: DVec3,
    pub dirs: [DVec3; 2],
}

/// A named set of crosses.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CrossField {
    pub name: String,
    pub crosses: Vec<Cross>,
}

/// Reads a cross field from the solver world; `None` when the design has no such data.
pub type CrossFieldSource = Arc<dyn Fn(&World, Entity) -> Option<CrossField> + Send + Sync>;

/// One value per face to colour the faces with instead of the planarity error (e.g. the
/// misalignment of stress and curvature), white at 0, red at `full_scale`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FaceScalar {
    pub name: String,
    pub unit: String,
    pub values: Vec<f64>,
    pub full_scale: f64,
}

/// A named face colouring: reads its values from the solver world (`None` when the design
/// has no such data, e.g. before its first step).
#[derive(Clone)]
pub struct FaceScalarSource {
    pub name: String,
    pub read: FaceScalarReader,
}

/// Reads a face scalar of the design `Entity` from the solver world.
pub type FaceScalarReader = Arc<dyn Fn(&World, Entity) -> Option<FaceScalar> + Send + Sync>;

/// One value per mesh edge (in [`PolyMesh::edges`](nervi_core::mesh::PolyMesh::edges)
/// order) to colour the members ("beams") with instead of the axial force, e.g. a member's
/// utilization. Sequential: light grey at 0, yellow, red at `full_scale`; values above it are
/// drawn in the overload colour and NaN (no value for that member) in grey (see
/// [`crate::colormap::member_scalar_color`]).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct EdgeScalar {
    pub name: String,
    pub unit: String,
    pub values: Vec<f64>,
    pub full_scale: f64,
}

/// A named member colouring: reads its values from the solver world (`None` when the design
/// has no such data, e.g. before an analysis).
#[derive(Clone)]
pub struct EdgeScalarSource {
    pub name: String,
    pub read: EdgeScalarReader,
}

/// Reads an edge scalar of the design `Entity` from the solver world.
pub type EdgeScalarReader = Arc<dyn Fn(&World, Entity) -> Option<EdgeScalar> + Send + Sync>;

/// What the application registers for the overlays to read from the solver world: cross
/// fields (principal stress or curvature directions), face colourings and member colourings.
#[derive(Resource, Default, Clone)]
pub struct OverlaySources {
    pub crosses: Vec<CrossFieldSource>,
    pub faces: Vec<FaceScalarSource>,
    pub edges: Vec<EdgeScalarSource>,
}

/// Vertex under the cursor, if any.
#[derive(Resource, Debug, Default, Clone, Copy)]
pub struct Hover(pub Option<usize>);

/// A "round" grid spacing (1, 2 or 5 × 10ᵏ) giving about ten cells over `span`.
pub fn grid_spacing(span: f64) -> f64 {
    if !(span.is_finite() && span > 0.0) {
        return 1.0;
    }
    let raw = span / 10.0;
    let k = raw.log10().floor();
    let base = 10f64.powf(k);
    let m = raw / base;
    let nice = if m < 1.5 {
        1.0
    } else if m < 3.5 {
        2.0
    } else if m < 7.5 {
        5.0
    } else {
        10.0
    };
    nice * base
}

const FIXED: Color = Color::srgb(0.15, 0.15, 0.18);
const GLIDING: Color = Color::srgb(0.10, 0.55, 0.25);
const HANDLE: Color = Color::srgb(1.0, 0.75, 0.0);
const LOAD: Color = Color::srgb(0.45, 0.20, 0.65);
const HOVER: Color = Color::srgb(0.0, 0.8, 0.9);
// Crosses avoid the force colours (red/blue) they are drawn next to.
/// Colours of the two directions of each cross field, by the field's place in the list (a
/// design with stress and curvature crosses shows them side by side in different colours).
const CROSS_COLORS: [[Color; 2]; 3] = [
    [Color::srgb(0.05, 0.40, 0.35), Color::srgb(0.55, 0.35, 0.05)],
    [Color::srgb(0.10, 0.20, 0.75), Color::srgb(0.45, 0.10, 0.65)],
    [Color::srgb(0.70, 0.10, 0.10), Color::srgb(0.20, 0.20, 0.20)],
];

pub(crate) fn draw_overlays(
    mut gizmos: Gizmos,
    snapshot: Res<Snapshot>,
    edits: Res<Edits>,
    settings: Res<ViewSettings>,
    legend: Res<LegendInfo>,
    hover: Res<Hover>,
) {
    let p = &snapshot.positions;
    if p.is_empty() {
        return;
    }
    let l = legend.mean_edge_length;
    if settings.show_grid {
        let (min, max) = bounding_box(p);
        let span = (max - min).x.max((max - min).y).max(1e-3);
        let step = grid_spacing(2.0 * span);
        let cells = ((2.0 * span / step).ceil() as u32).clamp(2, 200);
        let centre = Vec3::new(
            ((min.x + max.x) * 0.5 / step).round() as f32 * step as f32,
            ((min.y + max.y) * 0.5 / step).round() as f32 * step as f32,
            min.z as f32 - 0.02 * l,
        );
        gizmos.grid(
            Isometry3d::from_translation(centre),
            UVec2::splat(cells),
            Vec2::splat(step as f32),
            Color::srgba(0.35, 0.38, 0.42, 0.6),
        );
    }
    if settings.show_glyphs {
        for (v, s) in edits.state.supports.0.iter().enumerate() {
            let Some(&at) = p.get(v) else { continue };
            let at = to_vec3(at);
            match s {
                Support::Free => {}
                Support::Fixed => support_pyramid(&mut gizmos, at, 0.35 * l, FIXED),
                Support::Gliding { .. } => {
                    gizmos.circle(Isometry3d::from_translation(at), 0.22 * l, GLIDING);
                    gizmos.circle(
                        Isometry3d::from_translation(at - 0.1 * l * Vec3::Z),
                        0.22 * l,
                        GLIDING,
                    );
                }
            }
        }
        for &(v, target) in &edits.state.handles.0 {
            let t = to_vec3(target);
            gizmos.sphere(Isometry3d::from_translation(t), 0.18 * l, HANDLE);
            if let Some(&at) = p.get(v) {
                gizmos.line(to_vec3(at), t, HANDLE);
            }
        }
    }
    if settings.show_loads {
        for &(v, kn) in &edits.state.loads.point_kn {
            let Some(&at) = p.get(v) else { continue };
            let at = to_vec3(at);
            let len = (kn.abs() as f32).clamp(0.5, 3.0) * l * kn.signum() as f32;
            gizmos.arrow(at + len * Vec3::Z, at, LOAD);
        }
    }
    if settings.show_crosses {
        for (k, field) in snapshot.crosses.iter().enumerate() {
            let colors = CROSS_COLORS[k % CROSS_COLORS.len()];
            for c in &field.crosses {
                let at = to_vec3(c.at);
                for (d, &color) in c.dirs.iter().zip(&colors) {
                    let d = 0.4 * l * to_vec3(*d);
                    gizmos.line(at - d, at + d, color);
                }
            }
        }
    }
    if let Some(v) = hover.0
        && let Some(&at) = p.get(v)
    {
        gizmos.sphere(Isometry3d::from_translation(to_vec3(at)), 0.2 * l, HOVER);
    }
}

/// A support drawn as an upside-down pyramid under the vertex (the usual foundation symbol).
fn support_pyramid(gizmos: &mut Gizmos, tip: Vec3, size: f32, color: Color) {
    let base = tip - size * Vec3::Z;
    let h = 0.5 * size;
    let corners = [
        base + Vec3::new(-h, -h, 0.0),
        base + Vec3::new(h, -h, 0.0),
        base + Vec3::new(h, h, 0.0),
        base + Vec3::new(-h, h, 0.0),
    ];
    for i in 0..4 {
        gizmos.line(tip, corners[i], color);
        gizmos.line(corners[i], corners[(i + 1) % 4], color);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_spacing_is_round() {
        assert_eq!(grid_spacing(20.0), 2.0);
        assert_eq!(grid_spacing(100.0), 10.0);
        assert!((grid_spacing(0.4) - 0.05).abs() < 1e-12);
        assert_eq!(grid_spacing(f64::NAN), 1.0);
        assert_eq!(grid_spacing(-1.0), 1.0);
    }
}
