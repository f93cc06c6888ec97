//! Closest points for reprojection and the Hausdorff distance: the core's triangle tree
//! (a soup, so boundary segments can be stored as degenerate triangles `[a, b, b]`).

pub use nervi_core::mesh::bvh::{ClosestPoint as Closest, TriangleBvh as TriangleTree};
pub use nervi_core::mesh::closest::{closest_on_segment, closest_on_triangle};
