//! Closest points on a triangle soup: a small median-split AABB tree, used to reproject the
//! remeshed vertices and to measure the Hausdorff distance. (`nervi_geometry` has a BVH too,
//! but remesh depends on core only; see the report about moving one into core.)

use glam::DVec3;
pub use nervi_core::mesh::closest::{closest_on_segment, closest_on_triangle};

struct Node {
    lo: DVec3,
    hi: DVec3,
    /// Leaf: `tris[start..start + count]`; inner: children `left`, `left + 1`.
    start: usize,
    count: usize,
    left: usize,
}

pub struct TriangleTree {
    tris: Vec<[DVec3; 3]>,
    /// Index of each triangle in the caller's list (the tree reorders `tris`).
    ids: Vec<usize>,
    nodes: Vec<Node>,
}

/// A closest point and the caller's index of its triangle.
#[derive(Debug, Clone, Copy)]
pub struct Closest {
    pub point: DVec3,
    pub triangle: usize,
    pub distance: f64,
}

const LEAF: usize = 4;

impl TriangleTree {
    pub fn new(tris: Vec<[DVec3; 3]>) -> Self {
        let n = tris.len();
        let mut tree = Self {
            tris,
            ids: (0..n).collect(),
            nodes: Vec::with_capacity(2 * n / LEAF + 1),
        };
        if n > 0 {
            tree.nodes.push(tree.leaf(0, n));
            tree.split(0);
        }
        tree
    }

    fn leaf(&self, start: usize, count: usize) -> Node {
        let (mut lo, mut hi) = (DVec3::INFINITY, DVec3::NEG_INFINITY);
        for t in &self.tris[start..start + count] {
            for p in t {
                lo = lo.min(*p);
                hi = hi.max(*p);
            }
        }
        Node {
            lo,
            hi,
            start,
            count,
            left: 0,
        }
    }

    fn split(&mut self, node: usize) {
        let (start, count) = (self.nodes[node].start, self.nodes[node].count);
        if count <= LEAF {
            return;
        }
        let ext = self.nodes[node].hi - self.nodes[node].lo;
        let axis = if ext.x >= ext.y && ext.x >= ext.z {
            0
        } else if ext.y >= ext.z {
            1
        } else {
            2
        };
        let key = |t: &[DVec3; 3]| (t[0][axis] + t[1][axis] + t[2][axis]) / 3.0;
        // Sort triangles and ids together by centroid along the axis, split at the median.
        let mut order: Vec<usize> = (start..start + count).collect();
        order.sort_by(|&a, &b| key(&self.tris[a]).total_cmp(&key(&self.tris[b])));
        let tris: Vec<_> = order.iter().map(|&i| self.tris[i]).collect();
        let ids: Vec<_> = order.iter().map(|&i| self.ids[i]).collect();
        self.tris[start..start + count].copy_from_slice(&tris);
        self.ids[start..start + count].copy_from_slice(&ids);
        let half = count / 2;
        let left = self.nodes.len();
        let (l, r) = (
            self.leaf(start, half),
            self.leaf(start + half, count - half),
        );
        self.nodes.push(l);
        self.nodes.push(r);
        self.nodes[node].left = left;
        self.nodes[node].count = 0;
        self.split(left);
        self.split(left + 1);
    }

    /// The closest point on any triangle; `None` for an empty tree.
    pub fn closest(&self, q: DVec3) -> Option<Closest> {
        if self.nodes.is_empty() {
            return None;
        }
        let mut best = Closest {
            point: q,
            triangle: usize::MAX,
            distance: f64::INFINITY,
        };
        let mut stack = vec![0usize];
        while let Some(n) = stack.pop() {
            let node = &self.nodes[n];
            if box_distance(q, node.lo, node.hi) >= best.distance {
                continue;
            }
            if node.count > 0 {
                for k in node.start..node.start + node.count {
                    let [a, b, c] = self.tris[k];
                    let p = closest_on_triangle(q, a, b, c);
                    let d = p.distance(q);
                    if d < best.distance {
                        best = Closest {
                            point: p,
                            triangle: self.ids[k],
                            distance: d,
                        };
                    }
                }
            } else {
                // Nearer child last, so it is popped first.
                let (l, r) = (node.left, node.left + 1);
                let dl = box_distance(q, self.nodes[l].lo, self.nodes[l].hi);
                let dr = box_distance(q, self.nodes[r].lo, self.nodes[r].hi);
                if dl < dr {
                    stack.extend([r, l]);
                } else {
                    stack.extend([l, r]);
                }
            }
        }
        Some(best)
    }
}

fn box_distance(q: DVec3, lo: DVec3, hi: DVec3) -> f64 {
    (lo - q).max(q - hi).max(DVec3::ZERO).length()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tree_matches_brute_force() {
        let mut tris = Vec::new();
        for i in 0..20 {
            for j in 0..20 {
                let p = |x: f64, y: f64| DVec3::new(x, y, (x * 0.7).sin() * (y * 0.3).cos());
                let (x, y) = (i as f64 * 0.5, j as f64 * 0.5);
                tris.push([p(x, y), p(x + 0.5, y), p(x, y + 0.5)]);
                tris.push([p(x + 0.5, y), p(x + 0.5, y + 0.5), p(x, y + 0.5)]);
            }
        }
        let tree = TriangleTree::new(tris.clone());
        for k in 0..50 {
            let q = DVec3::new(k as f64 * 0.21 - 1.0, (k * 7 % 50) as f64 * 0.2, 1.5);
            let c = tree.closest(q).unwrap();
            let brute = tris
                .iter()
                .map(|t| closest_on_triangle(q, t[0], t[1], t[2]).distance(q))
                .fold(f64::INFINITY, f64::min);
            assert!((c.distance - brute).abs() < 1e-12);
            let t = tris[c.triangle];
            assert!(closest_on_triangle(q, t[0], t[1], t[2]).distance(c.point) < 1e-12);
        }
        assert!(TriangleTree::new(Vec::new()).closest(DVec3::ZERO).is_none());
    }

    #[test]
    fn triangle_regions() {
        let (a, b, c) = (DVec3::ZERO, DVec3::X, DVec3::Y);
        let inside = closest_on_triangle(DVec3::new(0.2, 0.2, 3.0), a, b, c);
        assert!(inside.distance(DVec3::new(0.2, 0.2, 0.0)) < 1e-15);
        assert_eq!(closest_on_triangle(DVec3::new(-1.0, -1.0, 0.0), a, b, c), a);
        assert_eq!(
            closest_on_triangle(DVec3::new(0.5, -1.0, 0.0), a, b, c),
            DVec3::new(0.5, 0.0, 0.0)
        );
        let h = closest_on_triangle(DVec3::new(1.0, 1.0, 0.0), a, b, c);
        assert!((h - DVec3::new(0.5, 0.5, 0.0)).length() < 1e-15);
        assert_eq!(closest_on_segment(DVec3::new(2.0, 1.0, 0.0), a, b), b);
    }
}
