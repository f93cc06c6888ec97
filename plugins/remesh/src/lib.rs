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
//!    onto the input; optional pure-quad split;
//! 6. [`metrics`]: [`RemeshMetrics`] against the guide and the input.

pub mod cleanup;
pub mod closest;
pub mod extract;
pub mod field;
pub mod fill;
pub mod guide;
pub mod metrics;
pub mod pipeline;
pub mod plugin;
pub mod position;
pub mod prepare;
pub mod surface;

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
