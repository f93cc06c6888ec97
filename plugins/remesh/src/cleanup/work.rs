//! The face list under rewrite, shared by the split, merge and parity passes.

use std::collections::HashMap;

use super::constants::AMBIGUOUS;
use super::polygon::{directed_edges, is_valid};

/// The mesh being rewritten: one slot per input face, holding the faces that replace it.
pub(super) struct Work {
    pub(super) slots: Vec<Vec<Vec<usize>>>,
    /// Slot still holds its single, valid, odd input face.
    pub(super) odd: Vec<bool>,
    /// Directed edge → slot of its face. Only ever looked up, never iterated.
    pub(super) owner: HashMap<(usize, usize), usize>,
}

impl Work {
    pub(super) fn new(faces: Vec<Vec<usize>>, n_vertices: usize) -> Self {
        let mut owner = HashMap::new();
        for (s, face) in faces.iter().enumerate() {
            for e in directed_edges(face) {
                owner.entry(e).and_modify(|o| *o = AMBIGUOUS).or_insert(s);
            }
        }
        let odd = faces
            .iter()
            .map(|f| f.len() % 2 == 1 && is_valid(f, n_vertices))
            .collect();
        let slots = faces.into_iter().map(|f| vec![f]).collect();
        Work { slots, odd, owner }
    }

    pub(super) fn has_edge(&self, a: usize, b: usize) -> bool {
        self.owner.contains_key(&(a, b)) || self.owner.contains_key(&(b, a))
    }

    /// Replaces the faces of `old` slots by `pieces`, stored in slot `into`.
    pub(super) fn replace(&mut self, old: &[usize], into: usize, pieces: Vec<Vec<usize>>) {
        for &s in old {
            for face in std::mem::take(&mut self.slots[s]) {
                for e in directed_edges(&face) {
                    if self.owner.get(&e) == Some(&s) {
                        self.owner.remove(&e);
                    }
                }
            }
        }
        for face in &pieces {
            for e in directed_edges(face) {
                self.owner.insert(e, into);
            }
        }
        self.slots[into] = pieces;
    }
}
