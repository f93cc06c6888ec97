//! Splitting an even polygon into quads along diagonals, maximizing its worst quad.

use super::constants::MAX_SPLIT_DEGREE;
use super::polygon::is_valid;
use super::quality::{Geometry, is_good};
use super::work::Work;

/// A split of a polygon into quads: corners are positions in the polygon, CCW.
pub(super) struct Split {
    pub(super) score: f64,
    quads: Vec<[usize; 4]>,
}

impl Split {
    pub(super) fn is_good(&self) -> bool {
        is_good(self.score)
    }

    /// The quads as vertex lists of `poly`.
    pub(super) fn faces(&self, poly: &[usize]) -> Vec<Vec<usize>> {
        self.quads
            .iter()
            .map(|q| q.iter().map(|&k| poly[k]).collect())
            .collect()
    }
}

/// The split of the even polygon `poly` (CCW vertex ids) into quads that maximizes the worst
/// quad score, with no diagonal for which `has_edge` holds; `None` when there is none.
///
/// Dynamic program over chords: `best[i][j]` (j − i odd) is the best split of the sub-polygon
/// `i..=j` closed by the chord j→i, whose one quad on that chord is `(i, k, l, j)`.
pub(super) fn best_split(
    poly: &[usize],
    geo: &Geometry,
    has_edge: impl Fn(usize, usize) -> bool,
) -> Option<Split> {
    let n = poly.len();
    if n < 4 || n % 2 == 1 || n > MAX_SPLIT_DEGREE {
        return None;
    }
    let at = |i: usize, j: usize| i * n + j;
    let mut best = vec![f64::NEG_INFINITY; n * n];
    let mut choice = vec![(0, 0); n * n];
    for i in 0..n - 1 {
        best[at(i, i + 1)] = f64::INFINITY; // a polygon side: nothing to split
    }
    for span in (3..n).step_by(2) {
        for i in 0..n - span {
            let j = i + span;
            // A chord shorter than the whole polygon is a new diagonal; an existing edge
            // there would be shared by three or four faces.
            if span < n - 1 && has_edge(poly[i], poly[j]) {
                continue;
            }
            let (mut top, mut arg) = (f64::NEG_INFINITY, (0, 0));
            for k in (i + 1..j - 1).step_by(2) {
                for l in (k + 1..j).step_by(2) {
                    let sub = best[at(i, k)].min(best[at(k, l)]).min(best[at(l, j)]);
                    if sub <= top {
                        continue;
                    }
                    let q = geo.quad_score([poly[i], poly[k], poly[l], poly[j]]);
                    if q.min(sub) > top {
                        (top, arg) = (q.min(sub), (k, l));
                    }
                }
            }
            best[at(i, j)] = top;
            choice[at(i, j)] = arg;
        }
    }
    let score = best[at(0, n - 1)];
    if score == f64::NEG_INFINITY || score.is_nan() {
        return None;
    }
    let mut quads = Vec::with_capacity((n - 2) / 2);
    let mut stack = vec![(0, n - 1)];
    while let Some((i, j)) = stack.pop() {
        if j - i > 1 {
            let (k, l) = choice[at(i, j)];
            quads.push([i, k, l, j]);
            stack.extend([(i, k), (k, l), (l, j)]);
        }
    }
    quads.sort_unstable();
    Some(Split { score, quads })
}

impl Work {
    /// Even faces of six or more sides become quads when a good split exists,
    /// or when they are too large to keep.
    pub(super) fn split_even_faces(&mut self, geo: &Geometry, max_degree: usize) {
        let n_vertices = geo.positions.len();
        for s in 0..self.slots.len() {
            let face = &self.slots[s][0];
            if face.len() < 6 || face.len() % 2 == 1 || !is_valid(face, n_vertices) {
                continue;
            }
            let Some(split) = best_split(face, geo, |a, b| self.has_edge(a, b)) else {
                continue;
            };
            if split.is_good() || face.len() > max_degree {
                let pieces = split.faces(face);
                self.replace(&[s], s, pieces);
            }
        }
    }
}
