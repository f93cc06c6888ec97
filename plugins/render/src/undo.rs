//! Undo/redo of whole editable states (Ctrl+Z / Ctrl+Y). Snapshots rather than inverse
//! operations: an edit's effect on the shape goes through the solver, so only "the state
//! before" can be restored exactly. Each [`UndoEntry`] names the design it belongs to, so
//! that switching designs (to a remeshed design and back) is undone like any edit.

use crate::design_state::EditableState;
use bevy::prelude::Entity;

/// One step of the history: which design of the solver world was viewed, and its editable
/// state. An entry of another design than the current one is a design switch: undoing it
/// views that design again, as it was.
#[derive(Debug, Clone, PartialEq)]
pub struct UndoEntry {
    pub design: Entity,
    pub state: EditableState,
}

/// Bounded history of states. `record(before)` is called before each edit.
#[derive(Debug, Clone)]
pub struct UndoStack<T> {
    undo: Vec<T>,
    redo: Vec<T>,
    limit: usize,
}

impl<T> UndoStack<T> {
    pub fn new(limit: usize) -> Self {
        Self {
            undo: Vec::new(),
            redo: Vec::new(),
            limit: limit.max(1),
        }
    }

    /// Remembers `before` as the state to return to; a new edit clears the redo branch.
    pub fn record(&mut self, before: T) {
        if self.undo.len() == self.limit {
            self.undo.remove(0);
        }
        self.undo.push(before);
        self.redo.clear();
    }

    /// Returns the state to restore, given the current one (kept for redo).
    pub fn undo(&mut self, current: T) -> Option<T> {
        let previous = self.undo.pop()?;
        self.redo.push(current);
        Some(previous)
    }

    pub fn redo(&mut self, current: T) -> Option<T> {
        let next = self.redo.pop()?;
        self.undo.push(current);
        Some(next)
    }

    pub fn can_undo(&self) -> bool {
        !self.undo.is_empty()
    }

    pub fn can_redo(&self) -> bool {
        !self.redo.is_empty()
    }

    pub fn clear(&mut self) {
        self.undo.clear();
        self.redo.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn undo_redo_round_trip() {
        let mut s = UndoStack::new(10);
        let mut state = 0;
        for next in 1..=3 {
            s.record(state);
            state = next;
        }
        state = s.undo(state).unwrap();
        assert_eq!(state, 2);
        state = s.undo(state).unwrap();
        assert_eq!(state, 1);
        state = s.redo(state).unwrap();
        assert_eq!(state, 2);
        state = s.redo(state).unwrap();
        assert_eq!(state, 3);
        assert!(s.redo(state).is_none());
    }

    #[test]
    fn new_edit_clears_redo() {
        let mut s = UndoStack::new(10);
        s.record(0);
        let state = s.undo(1).unwrap();
        assert!(s.can_redo());
        s.record(state);
        assert!(!s.can_redo());
    }

    #[test]
    fn history_is_bounded() {
        let mut s = UndoStack::new(2);
        for i in 0..5 {
            s.record(i);
        }
        assert_eq!(s.undo(5), Some(4));
        assert_eq!(s.undo(4), Some(3));
        assert_eq!(s.undo(3), None);
    }
}
