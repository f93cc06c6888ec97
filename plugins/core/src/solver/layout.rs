//! Variable layout: the solver's unknown vector `x` is a concatenation of named blocks.
//!
//! Each block has a *scale*: the solver works in y = x / scale so that every unknown is O(1)
//! (positions in units of the mean edge length, unit normals as they are). That makes the
//! regularizer ε²|y − yₖ|² treat all blocks alike, whatever the design's units.

use std::collections::HashMap;

/// Name of the block holding vertex positions (x, y, z per vertex); always the first block.
pub const POSITIONS: &str = "positions";

/// A contiguous range of unknowns owned by one component or constraint.
#[derive(Debug, Clone, PartialEq)]
pub struct Block {
    pub name: String,
    pub offset: usize,
    pub len: usize,
    /// Values per element (3 for points and vectors, 1 for scalars).
    pub dim: usize,
    /// Characteristic magnitude of the unknowns, see module docs.
    pub scale: f64,
}

impl Block {
    /// Column of component `k` of element `i`.
    #[inline]
    pub fn col(&self, i: usize, k: usize) -> usize {
        debug_assert!(k < self.dim && i * self.dim + k < self.len);
        self.offset + i * self.dim + k
    }

    /// Number of elements (len / dim).
    pub fn count(&self) -> usize {
        self.len / self.dim
    }

    pub fn range(&self) -> std::ops::Range<usize> {
        self.offset..self.offset + self.len
    }
}

/// The finished layout of a design's unknowns.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    blocks: Vec<Block>,
    by_name: HashMap<String, usize>,
    len: usize,
}

impl Layout {
    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    pub fn blocks(&self) -> &[Block] {
        &self.blocks
    }

    /// The block called `name`; looked up once per `rows` call, not per row.
    pub fn block(&self, name: &str) -> Option<&Block> {
        self.by_name.get(name).map(|&i| &self.blocks[i])
    }

    pub fn positions(&self) -> &Block {
        &self.blocks[0]
    }

    /// Per-unknown scale (see module docs).
    pub fn scales(&self) -> Vec<f64> {
        let mut s = vec![1.0; self.len];
        for b in &self.blocks {
            s[b.range()].fill(b.scale);
        }
        s
    }
}

/// Collects blocks while constraints declare their auxiliary variables.
#[derive(Debug)]
pub struct LayoutBuilder {
    layout: Layout,
}

impl LayoutBuilder {
    /// Starts a layout with the positions block of `n_vertices` vertices.
    pub fn new(n_vertices: usize, length_scale: f64) -> Self {
        let mut b = Self {
            layout: Layout {
                blocks: Vec::new(),
                by_name: HashMap::new(),
                len: 0,
            },
        };
        b.add(POSITIONS, n_vertices, 3, length_scale);
        b
    }

    /// Adds a block of `count` elements of `dim` values. A block of the same name and shape that
    /// already exists is shared (two constraints may use the same face normals); a clash in
    /// shape is a programming error of the plugins involved.
    pub fn add(&mut self, name: &str, count: usize, dim: usize, scale: f64) -> &Block {
        assert!(dim > 0, "block {name}: dim must be positive");
        assert!(
            scale.is_finite() && scale > 0.0,
            "block {name}: scale must be positive"
        );
        if let Some(&i) = self.layout.by_name.get(name) {
            let b = &self.layout.blocks[i];
            assert!(
                b.len == count * dim && b.dim == dim,
                "block {name} declared twice with different shapes"
            );
            return &self.layout.blocks[i];
        }
        let block = Block {
            name: name.to_string(),
            offset: self.layout.len,
            len: count * dim,
            dim,
            scale,
        };
        self.layout.len += block.len;
        self.layout
            .by_name
            .insert(name.to_string(), self.layout.blocks.len());
        self.layout.blocks.push(block);
        self.layout.blocks.last().unwrap()
    }

    pub fn block(&self, name: &str) -> Option<&Block> {
        self.layout.block(name)
    }

    pub fn finish(self) -> Layout {
        self.layout
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blocks_are_contiguous_and_shared_by_name() {
        let mut b = LayoutBuilder::new(4, 2.0);
        b.add("face_normals", 3, 3, 1.0);
        b.add("lengths", 5, 1, 2.0);
        let again = b.add("face_normals", 3, 3, 1.0).offset;
        let l = b.finish();
        assert_eq!(l.len(), 12 + 9 + 5);
        assert_eq!(l.positions().col(2, 1), 7);
        assert_eq!(again, 12);
        assert_eq!(l.block("lengths").unwrap().col(4, 0), 25);
        let s = l.scales();
        assert_eq!((s[0], s[12], s[21]), (2.0, 1.0, 2.0));
    }

    #[test]
    #[should_panic(expected = "different shapes")]
    fn shape_clash_is_caught() {
        let mut b = LayoutBuilder::new(1, 1.0);
        b.add("n", 3, 3, 1.0);
        b.add("n", 4, 3, 1.0);
    }
}
