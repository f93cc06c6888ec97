//! Axis-aligned bounding-box tree over triangles, for exact closest-point queries: the
//! reference surface of `Closeness` (built once and cached) and the reprojection and Hausdorff
//! measures of the remesher (a soup that may hold degenerate "segment" triangles).
//!
//! Built top-down by median splits on the longest axis of the triangle centroids (O(n log n)),
//! leaves of at most [`LEAF_SIZE`] triangles; queries descend nearest box first and prune boxes
//! farther than the best triangle found so far.

pub use super::closest::closest_on_triangle;
use super::{DVec3, MeshData, PolyMesh};

/// Most triangles in a leaf.
pub const LEAF_SIZE: usize = 4;

/// Result of [`TriangleBvh::closest_point`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClosestPoint {
    pub point: DVec3,
    /// Index into the triangle list given to [`TriangleBvh::new`] (for
    /// [`TriangleBvh::from_mesh`]: the fan triangles of [`fan_triangles`]).
    pub triangle: usize,
    /// Unit normal of that triangle, oriented like the mesh (counter-clockwise corners).
    pub normal: DVec3,
    pub distance: f64,
}

#[derive(Debug, Clone, Copy)]
struct Tri {
    a: DVec3,
    b: DVec3,
    c: DVec3,
    normal: DVec3,
    id: usize,
}

impl Tri {
    fn centroid(&self) -> DVec3 {
        (self.a + self.b + self.c) / 3.0
    }
}

#[derive(Debug, Clone, Copy)]
struct Node {
    lo: DVec3,
    hi: DVec3,
    /// Leaf: first triangle in `tris`; inner node: index of the first of its two children.
    start: u32,
    /// Triangles of a leaf; 0 for an inner node.
    count: u32,
}

impl Node {
    /// Squared distance from `q` to the box (0 inside).
    fn distance2(&self, q: DVec3) -> f64 {
        (self.lo - q)
            .max(q - self.hi)
            .max(DVec3::ZERO)
            .length_squared()
    }
}

/// See the module docs.
#[derive(Debug, Clone)]
pub struct TriangleBvh {
    nodes: Vec<Node>,
    /// Triangles in leaf order.
    tris: Vec<Tri>,
}

/// Triangles of `mesh`, faces fanned from their first vertex (so they keep its orientation).
pub fn fan_triangles(mesh: &PolyMesh) -> Vec<[usize; 3]> {
    mesh.faces()
        .flat_map(|f| f[1..].windows(2).map(move |w| [f[0], w[0], w[1]]))
        .collect()
}

impl TriangleBvh {
    /// Triangles with an index out of range, a non-finite corner or (almost) zero area are left
    /// out: they have no normal, and their edges belong to neighbouring triangles anyway.
    pub fn new(positions: &[DVec3], triangles: Vec<[usize; 3]>) -> Self {
        let tris: Vec<Tri> = triangles
            .iter()
            .enumerate()
            .filter_map(|(id, t)| {
                let [a, b, c] = [
                    positions.get(t[0])?,
                    positions.get(t[1])?,
                    positions.get(t[2])?,
                ];
                let (ab, ac) = (*b - *a, *c - *a);
                let cross = ab.cross(ac);
                let tiny = f64::EPSILON * (ab.length_squared() + ac.length_squared());
                let ok = a.is_finite() && b.is_finite() && c.is_finite() && cross.length() > tiny;
                ok.then(|| Tri {
                    a: *a,
                    b: *b,
                    c: *c,
                    normal: cross.normalize(),
                    id,
                })
            })
            .collect();
        Self::from_tris(tris)
    }

    /// A tree over a triangle soup, keeping degenerate triangles (a segment `[a, b, b]` is
    /// a valid entry: its closest points are those of the segment); their normal is zero.
    /// Non-finite triangles are left out. `triangle` in answers is the index in `tris`.
    pub fn from_soup(tris: Vec<[DVec3; 3]>) -> Self {
        let tris = tris
            .into_iter()
            .enumerate()
            .filter(|(_, t)| t.iter().all(|p| p.is_finite()))
            .map(|(id, [a, b, c])| Tri {
                a,
                b,
                c,
                normal: (b - a).cross(c - a).normalize_or_zero(),
                id,
            })
            .collect();
        Self::from_tris(tris)
    }

    fn from_tris(mut tris: Vec<Tri>) -> Self {
        let mut nodes = Vec::with_capacity(2 * tris.len().div_ceil(LEAF_SIZE));
        if !tris.is_empty() {
            nodes.push(Node {
                lo: DVec3::ZERO,
                hi: DVec3::ZERO,
                start: 0,
                count: 0,
            });
            build(&mut nodes, &mut tris, 0, 0);
        }
        Self { nodes, tris }
    }

    pub fn from_mesh(data: &MeshData) -> Self {
        Self::from_polymesh(&data.mesh, &data.positions)
    }

    pub fn from_polymesh(mesh: &PolyMesh, positions: &[DVec3]) -> Self {
        Self::new(positions, fan_triangles(mesh))
    }

    /// Number of triangles in the tree (the valid ones, see [`new`](Self::new)).
    pub fn len(&self) -> usize {
        self.tris.len()
    }

    pub fn is_empty(&self) -> bool {
        self.tris.is_empty()
    }

    /// [`closest_point`](Self::closest_point), or `None` for an empty tree.
    pub fn closest(&self, q: DVec3) -> Option<ClosestPoint> {
        (!self.is_empty()).then(|| self.closest_point(q))
    }

    /// The point of the surface nearest to `q`. An empty tree gives `distance = ∞`,
    /// `point = q`, a zero normal and `triangle = usize::MAX`.
    pub fn closest_point(&self, q: DVec3) -> ClosestPoint {
        let mut best = ClosestPoint {
            point: q,
            triangle: usize::MAX,
            normal: DVec3::ZERO,
            distance: f64::INFINITY,
        };
        let Some(root) = self.nodes.first() else {
            return best;
        };
        let mut best_d2 = f64::INFINITY;
        // Median splits keep the depth at log2(n / LEAF_SIZE) + 1, far below 64.
        let mut stack = [(0u32, 0.0f64); 64];
        stack[0] = (0, root.distance2(q));
        let mut len = 1;
        while len > 0 {
            len -= 1;
            let (i, d2) = stack[len];
            if d2 >= best_d2 {
                continue;
            }
            let node = self.nodes[i as usize];
            if node.count > 0 {
                let start = node.start as usize;
                for t in &self.tris[start..start + node.count as usize] {
                    let p = closest_on_triangle(q, t.a, t.b, t.c);
                    let d2 = (p - q).length_squared();
                    if d2 < best_d2 {
                        best_d2 = d2;
                        best = ClosestPoint {
                            point: p,
                            triangle: t.id,
                            normal: t.normal,
                            distance: 0.0,
                        };
                    }
                }
            } else {
                let (l, r) = (node.start, node.start + 1);
                let (dl, dr) = (
                    self.nodes[l as usize].distance2(q),
                    self.nodes[r as usize].distance2(q),
                );
                // Push the farther child first so the nearer one is searched first.
                let (near, far) = if dl <= dr {
                    ((l, dl), (r, dr))
                } else {
                    ((r, dr), (l, dl))
                };
                stack[len] = far;
                stack[len + 1] = near;
                len += 2;
            }
        }
        best.distance = best_d2.sqrt();
        best
    }
}

/// Fills `nodes[node]` with the subtree over `tris` (which start at `offset` in the whole list).
fn build(nodes: &mut Vec<Node>, tris: &mut [Tri], offset: usize, node: usize) {
    let (mut lo, mut hi) = (DVec3::INFINITY, DVec3::NEG_INFINITY);
    let (mut clo, mut chi) = (DVec3::INFINITY, DVec3::NEG_INFINITY);
    for t in tris.iter() {
        lo = lo.min(t.a).min(t.b).min(t.c);
        hi = hi.max(t.a).max(t.b).max(t.c);
        clo = clo.min(t.centroid());
        chi = chi.max(t.centroid());
    }
    if tris.len() <= LEAF_SIZE {
        nodes[node] = Node {
            lo,
            hi,
            start: offset as u32,
            count: tris.len() as u32,
        };
        return;
    }
    // Split along the centroids' longest extent: the box's longest axis can be one along
    // which all centroids coincide.
    let ext = chi - clo;
    let axis = if ext.x >= ext.y && ext.x >= ext.z {
        0
    } else if ext.y >= ext.z {
        1
    } else {
        2
    };
    let mid = tris.len() / 2;
    tris.select_nth_unstable_by(mid, |a, b| {
        a.centroid()[axis].total_cmp(&b.centroid()[axis])
    });
    let children = nodes.len();
    nodes[node] = Node {
        lo,
        hi,
        start: children as u32,
        count: 0,
    };
    nodes.extend([nodes[node]; 2]);
    let (left, right) = tris.split_at_mut(mid);
    build(nodes, left, offset, children);
    build(nodes, right, offset + mid, children + 1);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::primitives::{Noise, noisy_quad_dome, quad_grid};

    fn brute_force(p: &[DVec3], tris: &[[usize; 3]], q: DVec3) -> f64 {
        tris.iter()
            .map(|t| (closest_on_triangle(q, p[t[0]], p[t[1]], p[t[2]]) - q).length())
            .fold(f64::INFINITY, f64::min)
    }

    #[test]
    fn matches_brute_force_on_noisy_dome() {
        let d = noisy_quad_dome(16, 20.0, 5);
        let tris = fan_triangles(&d.mesh);
        let bvh = TriangleBvh::from_mesh(&d);
        assert_eq!(bvh.len(), 2 * 256);
        let mut noise = Noise::new(1);
        let mut far = 0;
        for _ in 0..500 {
            let q = DVec3::new(
                noise.uniform(-13.0, 13.0),
                noise.uniform(-13.0, 13.0),
                noise.uniform(-3.0, 7.0),
            );
            let cp = bvh.closest_point(q);
            let exact = brute_force(&d.positions, &tris, q);
            assert!(
                (cp.distance - exact).abs() < 1e-12,
                "{q}: {} vs {exact}",
                cp.distance
            );
            assert!(((cp.point - q).length() - exact).abs() < 1e-12);
            // The reported triangle holds the point and carries its normal.
            let t = tris[cp.triangle];
            let p = closest_on_triangle(q, d.positions[t[0]], d.positions[t[1]], d.positions[t[2]]);
            assert!((p - cp.point).length() < 1e-12);
            let n = d.mesh.face_normal(&d.positions, cp.triangle / 2);
            assert!(cp.normal.dot(n) > 0.9 && (cp.normal.length() - 1.0).abs() < 1e-12);
            far += usize::from(exact > 1.0);
        }
        assert!(far > 100, "queries should not all hug the surface: {far}");
    }

    #[test]
    fn triangle_distance_is_exact_against_sampling() {
        // No sample of the triangle is nearer than the exact point, and a fine sampling gets
        // within its resolution of it (checks every Voronoi region).
        let mut noise = Noise::new(3);
        let mut r = || {
            DVec3::new(
                noise.uniform(-1.0, 1.0),
                noise.uniform(-1.0, 1.0),
                noise.uniform(-1.0, 1.0),
            )
        };
        for _ in 0..200 {
            let (a, b, c, q) = (r(), r(), r(), 2.0 * r());
            let d = (closest_on_triangle(q, a, b, c) - q).length();
            let n = 200;
            let mut sampled = f64::INFINITY;
            for i in 0..=n {
                for j in 0..=n - i {
                    let (u, v) = (i as f64 / n as f64, j as f64 / n as f64);
                    sampled = sampled.min((a + (b - a) * u + (c - a) * v - q).length());
                }
            }
            let h = (b - a).length().max((c - a).length()) / n as f64;
            assert!(sampled >= d - 1e-12 && sampled - d <= h, "{d} vs {sampled}");
        }
    }

    #[test]
    fn points_on_the_surface_are_at_distance_zero() {
        let d = noisy_quad_dome(8, 10.0, 2);
        let bvh = TriangleBvh::from_mesh(&d);
        for p in &d.positions {
            assert_eq!(bvh.closest_point(*p).distance, 0.0);
        }
        let mut noise = Noise::new(9);
        for t in fan_triangles(&d.mesh) {
            let (u, v) = (noise.uniform(0.0, 0.5), noise.uniform(0.0, 0.5));
            let [a, b, c] = t.map(|i| d.positions[i]);
            let q = a + (b - a) * u + (c - a) * v;
            assert!(bvh.closest_point(q).distance < 1e-12);
        }
    }

    #[test]
    fn query_above_flat_grid_projects_vertically() {
        let g = quad_grid(5, 5, 10.0, 10.0);
        let bvh = TriangleBvh::from_mesh(&g);
        for z in [3.0, -0.5] {
            let cp = bvh.closest_point(DVec3::new(1.234, -2.1, z));
            assert!((cp.point - DVec3::new(1.234, -2.1, 0.0)).length() < 1e-12);
            assert!((cp.distance - z.abs()).abs() < 1e-12);
            assert_eq!(cp.normal, DVec3::Z); // up, like the grid, from either side
        }
        // Beyond the edge x = 5: the nearest point is on the boundary edge.
        let cp = bvh.closest_point(DVec3::new(8.0, 1.0, 4.0));
        assert!((cp.point - DVec3::new(5.0, 1.0, 0.0)).length() < 1e-12);
        assert!((cp.distance - 5.0).abs() < 1e-12);
    }

    #[test]
    fn invalid_triangles_are_skipped_and_empty_tree_answers() {
        let p = [DVec3::ZERO, DVec3::X, DVec3::Y, 2.0 * DVec3::X];
        // Out of range, collinear (0, 1, 3), then one good triangle.
        let bvh = TriangleBvh::new(&p, vec![[0, 1, 7], [0, 1, 3], [0, 1, 2]]);
        assert_eq!(bvh.len(), 1);
        let cp = bvh.closest_point(DVec3::new(0.2, 0.2, 1.0));
        assert_eq!((cp.triangle, cp.normal), (2, DVec3::Z));
        let empty = TriangleBvh::new(&p, vec![]);
        assert!(empty.is_empty());
        assert_eq!(empty.closest_point(DVec3::ONE).distance, f64::INFINITY);
    }

    #[test]
    fn soup_keeps_segments_and_matches_brute_force() {
        use crate::mesh::closest::closest_on_segment;
        // A polyline stored as degenerate triangles [a, b, b].
        let pts: Vec<DVec3> = (0..40)
            .map(|i| {
                let t = i as f64 * 0.2;
                DVec3::new(t.cos() * (1.0 + t), t.sin() * (1.0 + t), 0.1 * t)
            })
            .collect();
        let segs: Vec<[DVec3; 3]> = pts.windows(2).map(|w| [w[0], w[1], w[1]]).collect();
        let tree = TriangleBvh::from_soup(segs.clone());
        assert_eq!(tree.len(), segs.len());
        let mut noise = Noise::new(9);
        for _ in 0..200 {
            let q = DVec3::new(
                noise.uniform(-8.0, 8.0),
                noise.uniform(-8.0, 8.0),
                noise.uniform(-1.0, 2.0),
            );
            let brute = segs
                .iter()
                .map(|s| closest_on_segment(q, s[0], s[1]).distance(q))
                .fold(f64::INFINITY, f64::min);
            let c = tree.closest(q).unwrap();
            assert!(
                (c.distance - brute).abs() < 1e-12,
                "{} vs {brute}",
                c.distance
            );
            assert_eq!(c.normal, DVec3::ZERO);
        }
        assert!(
            TriangleBvh::from_soup(Vec::new())
                .closest(DVec3::ZERO)
                .is_none()
        );
    }
}
