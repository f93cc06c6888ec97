//! Every tuning constant of the cleanup, in one place.

use std::f64::consts::PI;

// ---- Quad quality (see `quality::is_good`) ----

/// Smallest corner angle a quad made here may have, unless a face has to be split anyway;
/// with the largest corner at most π − this (25°–155°), the remesh's own target.
pub const MIN_ANGLE: f64 = 25.0 * PI / 180.0;
/// A corner turns left (convex) when sin(turn) exceeds this; keeps flat corners out.
pub(super) const CONVEX_EPS: f64 = 1e-9;
/// Puts every non-convex quad below every convex one (angles are at most π < this), so a
/// forced split still prefers convex.
pub(super) const NON_CONVEX_PENALTY: f64 = 4.0;
/// How far past flat (180°) the corner at a vertex inserted on a boundary edge may bend in: the
/// caller's boundary point may lie slightly inside a concave boundary.
pub(super) const INSERTED_REFLEX: f64 = 10.0 * PI / 180.0;
/// Summed vertex normals shorter than this cancel out: the polygon's own normal is used.
pub(super) const MIN_NORMAL_SUM: f64 = 1e-6;

// ---- Search bounds ----

/// Largest polygon the split program takes: it weighs O(n⁴) candidate quads.
pub(super) const MAX_SPLIT_DEGREE: usize = 64;
/// Partial dual paths explored from one odd face per round (bounds the search on large
/// `max_path`; the breadth-first order keeps the shorter ones).
pub(super) const MAX_PARTIAL_PATHS: usize = 4096;

// ---- Ranking of parity repairs ----

/// A longer repair path must beat every simpler one of its odd face by more than this.
pub(super) const SHORTER_PATH_MARGIN: f64 = 5.0 * PI / 180.0;
/// Scores closer than this rank as equal, so rounding does not decide between mirror images.
pub(super) const SCORE_QUANTUM: f64 = 1e-9;

// ---- Sentinel ----

/// Owner of a directed edge that appears in more than one face (invalid input): never merged.
pub(super) const AMBIGUOUS: usize = usize::MAX;
