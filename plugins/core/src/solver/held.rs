//! Unknowns held at given values (fixed supports, frozen positions) are eliminated from the
//! step instead of being pulled there by heavily weighted rows: they are set to their values,
//! their row entries are dropped, and the normal matrix is built over the other unknowns only.
//! That keeps the matrix free of the 10⁴-weighted diagonal entries that made it badly
//! conditioned, makes it smaller, and holds the supports exactly.

/// Marker of a held unknown in [`Elimination::compact`].
const HELD: u32 = u32::MAX;

/// Which unknowns the step solves for.
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct Elimination {
    /// Full column → compact column (`HELD` for held unknowns).
    compact: Vec<u32>,
    /// Compact column → full column.
    full: Vec<u32>,
    /// How many of the compact columns are positions (they come first, as in the layout).
    positions: usize,
}

impl Elimination {
    /// `held[c]`: unknown `c` is held. `n_positions`: length of the positions block.
    pub fn new(held: &[bool], n_positions: usize) -> Self {
        let mut compact = vec![HELD; held.len()];
        let mut full = Vec::with_capacity(held.len());
        let mut positions = 0;
        for (c, &h) in held.iter().enumerate() {
            if !h {
                compact[c] = full.len() as u32;
                full.push(c as u32);
                if c < n_positions {
                    positions += 1;
                }
            }
        }
        Self {
            compact,
            full,
            positions,
        }
    }

    /// The compact column of full column `c`, or `None` if it is held.
    #[inline]
    pub fn compact(&self, c: usize) -> Option<u32> {
        match self.compact[c] {
            HELD => None,
            k => Some(k),
        }
    }

    /// The full column of compact column `k`.
    #[inline]
    pub fn full(&self, k: usize) -> usize {
        self.full[k] as usize
    }

    /// Number of unknowns solved for.
    pub fn len(&self) -> usize {
        self.full.len()
    }

    /// Compact columns `0..free_positions()` are position unknowns.
    pub fn free_positions(&self) -> usize {
        self.positions
    }

    /// x[full(k)] += scale[full(k)] · y[k] for every compact k.
    pub fn add_scaled(&self, y: &[f64], scales: &[f64], x: &mut [f64]) {
        for (&c, &d) in self.full.iter().zip(y) {
            x[c as usize] += d * scales[c as usize];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn held_unknowns_are_skipped_and_order_is_kept() {
        let held = [false, true, true, false, false, true, false];
        let e = Elimination::new(&held, 3);
        assert_eq!(e.len(), 4);
        assert_eq!(e.free_positions(), 1);
        assert_eq!(e.compact(0), Some(0));
        assert_eq!(e.compact(1), None);
        assert_eq!(e.compact(4), Some(2));
        let mut x = vec![1.0; 7];
        e.add_scaled(&[1.0, 2.0, 3.0, 4.0], &[10.0; 7], &mut x);
        assert_eq!(x, vec![11.0, 1.0, 1.0, 21.0, 31.0, 1.0, 41.0]);
    }
}
