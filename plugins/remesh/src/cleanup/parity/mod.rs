//! Parity repair: a lone odd face merged with the quads along a short dual path to another odd
//! face or to a boundary edge that gets one new vertex, the union split into quads.

mod paths;

use std::collections::HashMap;

use glam::DVec3;

use super::constants::SCORE_QUANTUM;
use super::quadrangulate;
use super::quality::{Extra, Geometry};
use super::split::{Split, best_split};
use super::work::Work;
use paths::{PathCandidate, prefer_simple};

/// What parity repair did: the faces, and the vertices it inserted on boundary edges.
#[derive(Debug, Clone, PartialEq)]
pub struct Repaired {
    pub faces: Vec<Vec<usize>>,
    /// In insertion order; vertex ids run on from the input's vertex count.
    pub inserted: Vec<Inserted>,
}

/// A vertex inserted on a boundary edge.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Inserted {
    pub vertex: usize,
    /// The boundary edge it splits, endpoints in face order (`edge[0]`, vertex, `edge[1]`).
    pub edge: [usize; 2],
}

/// Makes odd faces even by merging each with the faces along a short dual path (through at most
/// `max_path` quads) to another odd face or to a boundary edge allowed by `boundary_ok(a, b)` (the
/// edge's endpoints, as in the face), then splitting the merged polygon into quads. New vertices
/// on boundary edges are appended to `positions`/`normals` at `boundary_point(a, b)` (the caller
/// projects onto its input boundary) with the normal of the edge's endpoints averaged.
///
/// First runs [`quadrangulate`] (with no degree limit: even faces split only where the split is
/// good). Then, in rounds until nothing changes, every dual path from a lone odd face through
/// quads (shared edges with one face each side) to another odd face, or to a boundary edge (one
/// face) of a quad or of the odd face itself, is a candidate when the union of its faces is a
/// simple polygon whose best split (see [`quadrangulate`]) is good: every quad convex with corners
/// ≥ 25°. A vertex inserted on a boundary edge may have a flat corner (or one reflex by at most
/// 10°). Candidates are applied best first, each face in one merge per round.
///
/// A candidate's length is its number of quads, plus one for an inserted vertex. For each odd
/// face, a candidate loses to a shorter one (or to one as long without a new vertex) whose score is
/// within 5°; one that joins two odd faces is dropped only when it loses at both ends.
///
/// `boundary_point` is called only for candidates being weighed, once per edge; `boundary_ok` and
/// `boundary_point` only see input vertices (an edge touching a new vertex is never split again).
/// Normals that do not match the positions in length are ignored and not extended. Faces with
/// repeated or out-of-range vertices are left alone; with an out-of-range vertex anywhere, no
/// vertex is inserted (its id could be taken). Face order is kept (a merge takes the place of
/// its first face).
pub fn repair_parity(
    positions: &mut Vec<DVec3>,
    normals: &mut Vec<DVec3>,
    faces: Vec<Vec<usize>>,
    max_path: usize,
    boundary_ok: &dyn Fn(usize, usize) -> bool,
    boundary_point: &dyn Fn(usize, usize) -> DVec3,
) -> Repaired {
    let n_input = positions.len();
    let in_range = faces.iter().flatten().all(|&v| v < n_input);
    let mut repair = Repair {
        boundary_ok,
        boundary_point,
        points: HashMap::new(),
        n_input: if in_range { n_input } else { 0 },
        max_path,
        with_normals: normals.len() == n_input,
    };
    let mut faces = quadrangulate(positions, normals, faces, usize::MAX);
    let mut inserted = Vec::new();
    loop {
        let mut work = Work::new(faces, positions.len());
        let changed = repair.round(&mut work, positions, normals, &mut inserted);
        faces = work.slots.into_iter().flatten().collect();
        if !changed {
            return Repaired { faces, inserted };
        }
    }
}

/// The settings and per-edge boundary points of one [`repair_parity`] call.
struct Repair<'a> {
    boundary_ok: &'a dyn Fn(usize, usize) -> bool,
    boundary_point: &'a dyn Fn(usize, usize) -> DVec3,
    /// `boundary_point` per directed edge asked so far. Only looked up, never iterated.
    points: HashMap<(usize, usize), DVec3>,
    /// Edges with both ends below this may get a vertex (0: none may).
    n_input: usize,
    max_path: usize,
    with_normals: bool,
}

impl Repair<'_> {
    /// One round: all candidates, then the best that fit together. Whether anything changed.
    fn round(
        &mut self,
        work: &mut Work,
        positions: &mut Vec<DVec3>,
        normals: &mut Vec<DVec3>,
        inserted: &mut Vec<Inserted>,
    ) -> bool {
        let mut candidates = Vec::new();
        for s in (0..work.slots.len()).filter(|&s| work.odd[s]) {
            self.search(work, positions, normals, s, &mut candidates);
        }
        let mut candidates = prefer_simple(candidates, work.slots.len());
        let level = |c: &PathCandidate| (c.score / SCORE_QUANTUM).floor();
        candidates.sort_by(|a, b| {
            level(b)
                .total_cmp(&level(a))
                .then(a.rank().cmp(&b.rank()))
                .then(a.path.cmp(&b.path))
                .then(a.boundary.cmp(&b.boundary))
        });
        let mut used = vec![false; work.slots.len()];
        let mut changed = false;
        for c in candidates {
            if c.path.iter().any(|&s| used[s]) {
                continue;
            }
            // Earlier merges of this round add diagonals, which may forbid or worsen this split.
            let Some((poly, split)) = self.evaluate(work, positions, normals, &c.poly, c.boundary)
            else {
                continue;
            };
            if split.score < c.score {
                continue;
            }
            if let Some((a, b)) = c.boundary {
                let extra = self.extra(normals, (a, b));
                inserted.push(Inserted {
                    vertex: positions.len(),
                    edge: [a, b],
                });
                positions.push(extra.position);
                if self.with_normals {
                    normals.push(extra.normal);
                }
            }
            let into = c.path.iter().copied().min().unwrap_or_default();
            work.replace(&c.path, into, split.faces(&poly));
            for &s in &c.path {
                used[s] = true;
            }
            changed = true;
        }
        changed
    }

    /// The vertex that would go on boundary edge `a → b` (asks `boundary_point` once per edge).
    fn extra(&mut self, normals: &[DVec3], (a, b): (usize, usize)) -> Extra {
        let point = self.boundary_point;
        let position = *self.points.entry((a, b)).or_insert_with(|| point(a, b));
        let normal = if self.with_normals {
            let (na, nb) = (normals[a], normals[b]);
            (na + nb).try_normalize().unwrap_or(na)
        } else {
            DVec3::NAN
        };
        Extra { position, normal }
    }

    /// `poly`, with a new vertex (id `positions.len()`) on its side `a → b` for a boundary end,
    /// and its best split, when that split is good.
    fn evaluate(
        &mut self,
        work: &Work,
        positions: &[DVec3],
        normals: &[DVec3],
        poly: &[usize],
        boundary: Option<(usize, usize)>,
    ) -> Option<(Vec<usize>, Split)> {
        let mut poly = poly.to_vec();
        let mut extra = None;
        if let Some((a, b)) = boundary {
            let n = poly.len();
            let i = (0..n).find(|&i| poly[i] == a && poly[(i + 1) % n] == b)?;
            poly.insert(i + 1, positions.len());
            extra = Some(self.extra(normals, (a, b)));
        }
        let geo = Geometry {
            positions,
            normals: if self.with_normals { normals } else { &[] },
            extra,
            moved: None,
        };
        let split = best_split(&poly, &geo, |a, b| work.has_edge(a, b))?;
        split.is_good().then_some((poly, split))
    }
}
