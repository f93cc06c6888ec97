//! Principal-direction quad remeshing (DESIGN §4 "Quad remeshing"; research/remesh.md §0, §2):
//!
//! 1. [`prepare`]: triangulate and subdivide the input until its edges are below h/2;
//! 2. [`guide`]: a per-face guide (principal curvature directions with confidence
//!    |κ₁ − κ₂|, or any user field);
//! 3. [`field`]: one sparse SPD solve for a smooth cross field close to the guide, locked to
//!    the boundary;
//! 4. [`position`]: an Instant-Meshes-style position field with the orientation fixed to that
//!    cross field;
//! 5. [`extract`]: quads from the lattice (collapse, graph, face walk, cleanup), reprojected
//!    onto the input; optional pure-quad split; [`sag`]: the interior vertices lifted to
//!    balance the chords' sag;
//! 6. [`metrics`]: [`RemeshMetrics`] against the guide and the input.

pub mod band;
pub mod cleanup;
pub mod closest;
pub mod extract;
pub mod field;
pub mod fill;
pub mod guide;
pub mod metrics;
pub mod patch;
pub mod pipeline;
pub mod plugin;
pub mod position;
pub mod prepare;
pub mod sag;
pub mod surface;

pub use band::BoundaryBand;
pub use field::{CrossField, FaceGuide, FieldSettings, design_cross_field};
pub use guide::Guide;
pub use metrics::RemeshMetrics;
pub use pipeline::{
    FieldPreview, RemeshOutput, RemeshSettings, RemeshStage, field_preview, remesh,
    remesh_with_progress,
};
pub use plugin::{
    BoundaryCorners, GuideResolver, RemeshFailed, RemeshGuide, RemeshGuides, RemeshPlugin,
    RemeshRequest, RemeshTask, RemeshedFrom, RemeshedInto, remesh_now,
};

use nervi_core::mesh::MeshError;

/// Why a remesh failed; every user-data problem ends here, never in a panic.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RemeshError {
    #[error("invalid input mesh: {0}")]
    Mesh(#[from] MeshError),
    #[error("invalid settings: {0}")]
    BadSettings(String),
    #[error("invalid guide field: {0}")]
    BadGuide(String),
    #[error("degenerate field: {0}")]
    DegenerateField(String),
    #[error("linear solver: {0}")]
    Solver(String),
    #[error("extraction failed: {0}")]
    Extraction(String),
    #[error(
        "the remesh is {distance:.3} ({ratio:.2} edge lengths) off the input near \
         ({x:.3}, {y:.3}, {z:.3}): at edge length {edge} the lattice cannot follow the surface \
         there; use a smaller edge length"
    )]
    TooCoarse {
        edge: f64,
        distance: f64,
        ratio: f64,
        x: f64,
        y: f64,
        z: f64,
    },
}

/// The benchmark input: the shallow roof z = −(0.06 x² + 0.025 y²)/2 over 12 m × 8 m,
/// `n × round(2n/3)` quads split into triangles (n = 122: 19,764 triangles).
pub fn bench_roof(n: usize) -> nervi_core::mesh::MeshData {
    use nervi_core::mesh::primitives::{lift, paraboloid_height, quad_grid, triangulate_quads};
    let rows = ((2 * n) as f64 / 3.0).round().max(1.0) as usize;
    let mut d = quad_grid(n.max(1), rows, 12.0, 8.0);
    lift(&mut d, paraboloid_height(-0.06, -0.025));
    triangulate_quads(&d)
}

/// The wave roof: z = 2.5 cos(πx/16) cos(πy/16) + 0.6 sin(πx/4 + 0.5) sin(πy/5) over
/// [−8, 8]² m, `n × n` quads split into triangles: a freeform roof whose principal net has nine
/// umbilics and turns fast between them (the remeshing target's hard case).
pub fn wave_roof(n: usize) -> nervi_core::mesh::MeshData {
    use nervi_core::mesh::primitives::{quad_grid, triangulate_quads};
    let mut d = quad_grid(n.max(1), n.max(1), 16.0, 16.0);
    for p in &mut d.positions {
        p.z = wave_roof_height(p.x, p.y)[0];
    }
    triangulate_quads(&d)
}

/// [z, z_x, z_y, z_xx, z_xy, z_yy] of [`wave_roof`].
pub fn wave_roof_height(x: f64, y: f64) -> [f64; 6] {
    use std::f64::consts::PI;
    let (a, b, c) = (PI / 16.0, PI / 4.0, PI / 5.0);
    let (sx, cx, sy, cy) = ((a * x).sin(), (a * x).cos(), (a * y).sin(), (a * y).cos());
    let (sb, cb, sc, cc) = (
        (b * x + 0.5).sin(),
        (b * x + 0.5).cos(),
        (c * y).sin(),
        (c * y).cos(),
    );
    [
        2.5 * cx * cy + 0.6 * sb * sc,
        -2.5 * a * sx * cy + 0.6 * b * cb * sc,
        -2.5 * a * cx * sy + 0.6 * c * sb * cc,
        -2.5 * a * a * cx * cy - 0.6 * b * b * sb * sc,
        2.5 * a * a * sx * sy + 0.6 * b * c * cb * cc,
        -2.5 * a * a * cx * cy - 0.6 * c * c * sb * sc,
    ]
}

/// Exact principal direction (of the first principal curvature) of a graph z = f(x, y) from
/// [f, f_x, f_y, f_xx, f_xy, f_yy], with its relative anisotropy |κ₁ − κ₂| / max |κ|: the
/// eigenvector of the shape operator I⁻¹ II lifted to the surface.
pub fn graph_principal_direction(f: [f64; 6]) -> (glam::DVec3, f64) {
    let [_, fx, fy, fxx, fxy, fyy] = f;
    let w = (1.0 + fx * fx + fy * fy).sqrt();
    let (e, g, h) = (1.0 + fx * fx, fx * fy, 1.0 + fy * fy);
    let (l, m, n) = (fxx / w, fxy / w, fyy / w);
    let det = e * h - g * g;
    let (s11, s12, s21, s22) = (
        (h * l - g * m) / det,
        (h * m - g * n) / det,
        (-g * l + e * m) / det,
        (-g * m + e * n) / det,
    );
    let half_trace = 0.5 * (s11 + s22);
    let root = (half_trace * half_trace - (s11 * s22 - s12 * s21))
        .max(0.0)
        .sqrt();
    let (k1, k2) = (half_trace + root, half_trace - root);
    let v = if s12.abs() > 1e-14 {
        (s12, k1 - s11)
    } else if s21.abs() > 1e-14 {
        (k1 - s22, s21)
    } else {
        (1.0, 0.0)
    };
    let d = glam::DVec3::new(1.0, 0.0, fx) * v.0 + glam::DVec3::new(0.0, 1.0, fy) * v.1;
    let anisotropy = (k1 - k2).abs() / k1.abs().max(k2.abs()).max(1e-300);
    (d.normalize_or_zero(), anisotropy)
}
