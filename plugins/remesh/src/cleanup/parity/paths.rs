//! The dual paths a lone odd face may be repaired along, and which of them are worth trying.

use std::collections::VecDeque;

use glam::DVec3;

use super::Repair;
use crate::cleanup::constants::{AMBIGUOUS, MAX_PARTIAL_PATHS, SHORTER_PATH_MARGIN};
use crate::cleanup::polygon::{directed_edges, is_valid, merged_polygon};
use crate::cleanup::work::Work;

/// A merge along a dual path, ranked by the worst quad of its split.
pub(super) struct PathCandidate {
    pub(super) score: f64,
    /// Slots in path order: the odd face, the quads, then for an odd end the other odd face.
    pub(super) path: Vec<usize>,
    /// Union of the path's faces, without the new vertex.
    pub(super) poly: Vec<usize>,
    /// Boundary edge (as in its face) that gets a new vertex; `None` for an odd end.
    pub(super) boundary: Option<(usize, usize)>,
}

impl PathCandidate {
    /// (length, new vertices): lexicographically smaller is simpler.
    pub(super) fn rank(&self) -> (usize, usize) {
        match self.boundary {
            Some(_) => (self.path.len(), 1),
            None => (self.path.len() - 2, 0),
        }
    }

    /// The odd faces this merge makes even.
    fn ends(&self) -> Vec<usize> {
        match self.boundary {
            Some(_) => vec![self.path[0]],
            None => vec![self.path[0], self.path[self.path.len() - 1]],
        }
    }
}

impl Repair<'_> {
    /// Breadth-first over simple dual paths from the odd face in `start`: every good candidate.
    pub(super) fn search(
        &mut self,
        work: &Work,
        positions: &[DVec3],
        normals: &[DVec3],
        start: usize,
        out: &mut Vec<PathCandidate>,
    ) {
        let n_vertices = positions.len();
        let Some(first) = work.slots[start].first() else {
            return;
        };
        let mut queue = VecDeque::from([(vec![start], first.clone())]);
        let mut partial = 1;
        while let Some((path, poly)) = queue.pop_front() {
            let h = path[path.len() - 1];
            let face = &work.slots[h][0];
            for (a, b) in directed_edges(face) {
                if !self.is_open(work, h, (a, b)) {
                    continue;
                }
                if let Some((_, split)) =
                    self.evaluate(work, positions, normals, &poly, Some((a, b)))
                {
                    out.push(PathCandidate {
                        score: split.score,
                        path: path.clone(),
                        poly: poly.clone(),
                        boundary: Some((a, b)),
                    });
                }
            }
            let quads = path.len() - 1;
            for (u, v) in directed_edges(face) {
                let Some(&g) = work.owner.get(&(v, u)) else {
                    continue;
                };
                if g == AMBIGUOUS || work.owner.get(&(u, v)) != Some(&h) || path.contains(&g) {
                    continue;
                }
                let Some(next) = work.slots[g].first() else {
                    continue;
                };
                // Each odd–odd path is found from its lower end only.
                let end = work.odd[g] && g > start;
                let step = !work.odd[g]
                    && quads < self.max_path
                    && partial < MAX_PARTIAL_PATHS
                    && work.slots[g].len() == 1
                    && next.len() == 4
                    && is_valid(next, n_vertices);
                if !end && !step {
                    continue;
                }
                let Some(merged) = merged_polygon(&poly, next, (u, v)) else {
                    continue;
                };
                let mut longer = path.clone();
                longer.push(g);
                if step {
                    partial += 1;
                    queue.push_back((longer, merged));
                } else if let Some((_, split)) =
                    self.evaluate(work, positions, normals, &merged, None)
                {
                    out.push(PathCandidate {
                        score: split.score,
                        path: longer,
                        poly: merged,
                        boundary: None,
                    });
                }
            }
        }
    }

    /// `a → b` is the edge of the face in slot `s` alone, of input vertices, allowed a vertex.
    fn is_open(&self, work: &Work, s: usize, (a, b): (usize, usize)) -> bool {
        a < self.n_input
            && b < self.n_input
            && work.owner.get(&(a, b)) == Some(&s)
            && !work.owner.contains_key(&(b, a))
            && (self.boundary_ok)(a, b)
    }
}

/// Drops each candidate that, at every odd face it repairs, has a simpler rival (smaller
/// [`PathCandidate::rank`]) scoring at least its score minus [`SHORTER_PATH_MARGIN`].
pub(super) fn prefer_simple(candidates: Vec<PathCandidate>, n_slots: usize) -> Vec<PathCandidate> {
    let mut by_end: Vec<Vec<usize>> = vec![Vec::new(); n_slots];
    for (i, c) in candidates.iter().enumerate() {
        for e in c.ends() {
            by_end[e].push(i);
        }
    }
    let mut beaten = vec![0; candidates.len()];
    for list in &mut by_end {
        list.sort_by_key(|&i| candidates[i].rank());
        let mut best_simpler = f64::NEG_INFINITY;
        for group in list.chunk_by(|&i, &j| candidates[i].rank() == candidates[j].rank()) {
            for &i in group {
                if best_simpler >= candidates[i].score - SHORTER_PATH_MARGIN {
                    beaten[i] += 1;
                }
            }
            for &i in group {
                best_simpler = best_simpler.max(candidates[i].score);
            }
        }
    }
    candidates
        .into_iter()
        .zip(beaten)
        .filter(|(c, beaten)| *beaten < c.ends().len())
        .map(|(c, _)| c)
        .collect()
}
