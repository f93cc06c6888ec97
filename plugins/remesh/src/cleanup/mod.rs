//! Quad cleanup after extraction: more quads by local, geometry-aware rewrites of the face
//! list, without moving or adding vertices.
//!
//! - An even face of six or more sides is cut into quads by diagonals (a dynamic program
//!   that maximizes the worst quad's smallest corner angle).
//! - Two odd faces across an interior edge are merged into one even face and cut the same
//!   way, best pairs first, when every resulting quad is convex with corners of at least 25°.
//! - A lone odd face stays: it cannot become quads without a new vertex.
//!
//! [`repair_parity`] goes further for those lone odd faces: it merges one with the quads along
//! a short dual path to another odd face, or to a boundary edge that gets one new vertex, and
//! cuts the (even) union into quads the same way.
//!
//! Faces keep their orientation; the only new edges are diagonals inside former faces (and the
//! two halves of a boundary edge split by a new vertex), and a diagonal that is already an edge
//! elsewhere is never used, so a manifold input stays manifold.
//!
//! One submodule per operation: `split` (even faces cut into quads), `merge` (odd pairs),
//! `parity` (lone odd faces along dual paths), `boundary` (odd faces on the input boundary);
//! every new quad is judged by the one predicate in `quality`, with the tuning constants in
//! `constants`.

mod boundary;
mod constants;
mod merge;
mod parity;
mod polygon;
mod quality;
mod split;
mod work;

#[cfg(test)]
mod tests;

use glam::DVec3;

pub use boundary::{absorb_boundary_triangles, collapse_odd_boundary_edges};
pub use constants::MIN_ANGLE;
pub use parity::{Inserted, Repaired, repair_parity};
pub use polygon::dedup_cycle;

use quality::Geometry;
use work::Work;

/// Rewrites a polygon mesh's faces into (almost) only quads without moving or adding vertices.
/// `positions`/`normals` per vertex (normals: unit surface normals, used for orientation/convexity
/// in each face's tangent plane).
/// Faces are CCW around the normals, form a manifold (each directed edge at most once).
///
/// Even faces of degree ≥ 6 are split into quads; pairs of odd faces across an interior edge
/// are merged and split, best first, when all quads are convex with corners ≥ 25°. An even face
/// without a good split stays whole if its degree is at most `max_degree`, else takes its best
/// split. Faces with repeated or out-of-range vertices are passed through untouched; the output
/// keeps the input's face order (a face's pieces take its place; a merged pair takes the place of
/// its first face).
pub fn quadrangulate(
    positions: &[DVec3],
    normals: &[DVec3],
    faces: Vec<Vec<usize>>,
    max_degree: usize,
) -> Vec<Vec<usize>> {
    let geo = Geometry::new(positions, normals);
    let mut work = Work::new(faces, positions.len());
    work.split_even_faces(&geo, max_degree);
    work.merge_odd_pairs(&geo);
    work.slots.into_iter().flatten().collect()
}
