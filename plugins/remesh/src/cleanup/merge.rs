//! Merging two odd faces across an edge into one even polygon, split into quads.

use super::constants::AMBIGUOUS;
use super::polygon::{directed_edges, merged_polygon};
use super::quality::Geometry;
use super::split::{Split, best_split};
use super::work::Work;

impl Work {
    /// Merges odd pairs in rounds, best first, until no good merge is left.
    pub(super) fn merge_odd_pairs(&mut self, geo: &Geometry) {
        loop {
            let mut candidates = self.merge_candidates(geo);
            if candidates.is_empty() {
                return;
            }
            candidates.sort_by(|a, b| b.score.total_cmp(&a.score).then(a.key.cmp(&b.key)));
            let mut used = vec![false; self.slots.len()];
            for c in candidates {
                let (f, g, u, v) = c.key;
                if used[f] || used[g] {
                    continue;
                }
                // Earlier merges of this round add diagonals, which may forbid this split or
                // worsen it; a worse one waits for the next round's ranking.
                let Some((poly, split)) = self.merge(geo, f, g, (u, v)) else {
                    continue;
                };
                if split.score < c.score {
                    continue;
                }
                let pieces = split.faces(&poly);
                self.replace(&[f, g], f, pieces);
                (used[f], used[g]) = (true, true);
                (self.odd[f], self.odd[g]) = (false, false);
            }
        }
    }

    /// Every good merge of two odd faces, keyed `(first slot, second slot, edge)`.
    fn merge_candidates(&self, geo: &Geometry) -> Vec<Candidate> {
        let mut out = Vec::new();
        for f in (0..self.slots.len()).filter(|&f| self.odd[f]) {
            for (u, v) in directed_edges(&self.slots[f][0]) {
                let Some(&g) = self.owner.get(&(v, u)) else {
                    continue;
                };
                if g == AMBIGUOUS || g <= f || !self.odd[g] {
                    continue;
                }
                if let Some((_, split)) = self.merge(geo, f, g, (u, v)) {
                    out.push(Candidate {
                        score: split.score,
                        key: (f, g, u, v),
                    });
                }
            }
        }
        out
    }

    /// The polygon of odd faces `f` ∋ u→v and `g` ∋ v→u without their shared edge, and its
    /// best split, when that split is good.
    fn merge(
        &self,
        geo: &Geometry,
        f: usize,
        g: usize,
        (u, v): (usize, usize),
    ) -> Option<(Vec<usize>, Split)> {
        // Exactly these two faces on the edge, each once (rules out invalid input too).
        if self.owner.get(&(u, v)) != Some(&f) || self.owner.get(&(v, u)) != Some(&g) {
            return None;
        }
        let poly = merged_polygon(&self.slots[f][0], &self.slots[g][0], (u, v))?;
        let split = best_split(&poly, geo, |a, b| self.has_edge(a, b))?;
        split.is_good().then_some((poly, split))
    }
}

/// A possible merge, ranked by the worst quad of its split.
struct Candidate {
    score: f64,
    key: (usize, usize, usize, usize),
}
