//! Polygon meshes: half-edge topology ([`PolyMesh`]), positions ([`MeshData`]),
//! OBJ I/O ([`obj`]) and analytic test surfaces ([`primitives`]).
//!
//! Topology and geometry are kept apart: a [`PolyMesh`] never owns positions, so the
//! solver can move vertices without touching (or re-validating) the connectivity.

mod build;
pub mod bvh;
pub mod closest;
mod geometry;
pub mod obj;
pub mod polygon;
pub mod primitives;

pub use geometry::{angle_between, bounding_box, max_and_mean};
pub use glam::DVec3;
pub use obj::{ObjError, format_obj, parse_obj, read_obj, write_obj};

/// Why a face list or a set of positions does not describe a valid mesh.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MeshError {
    #[error("mesh is empty (no vertices or no faces)")]
    Empty,
    #[error("face {face} refers to vertex {index}, but the mesh has {n_vertices} vertices")]
    FaceIndexOutOfRange {
        face: usize,
        index: usize,
        n_vertices: usize,
    },
    #[error("face {face} has {len} vertices; a face needs at least 3")]
    FaceTooSmall { face: usize, len: usize },
    #[error("face {face} is degenerate: vertex {vertex} appears twice")]
    DegenerateFace { face: usize, vertex: usize },
    #[error("edge {a}-{b} is non-manifold: it belongs to more than two faces")]
    NonManifoldEdge { a: usize, b: usize },
    #[error("faces around edge {a}-{b} have inconsistent orientation")]
    InconsistentOrientation { a: usize, b: usize },
    #[error("vertex {vertex} is non-manifold (its faces form more than one fan)")]
    NonManifoldVertex { vertex: usize },
    #[error("vertex {vertex} is not used by any face")]
    IsolatedVertex { vertex: usize },
    #[error("vertex {vertex} has a non-finite coordinate")]
    NonFiniteCoordinate { vertex: usize },
    #[error("{got} positions given for a mesh of {expected} vertices")]
    PositionCount { expected: usize, got: usize },
}

/// Marks a boundary half-edge in the face array.
const NO_FACE: u32 = u32::MAX;

/// Half-edge topology of an oriented 2-manifold polygon mesh, possibly with boundary.
///
/// Index conventions (stable, so other data can be stored in parallel arrays):
/// - vertices `0..n_vertices`, faces in input order;
/// - edges numbered in order of first appearance while walking the faces in order;
/// - half-edges `0..n_corners` are the face half-edges in CSR order (face `f`, corner `k`
///   gives the half-edge `face[k] -> face[k+1]`), followed by one boundary half-edge
///   (no face) per boundary edge, in edge order.
///
/// Faces are assumed counter-clockwise seen from the side their normal points to;
/// "CCW" below is with respect to that orientation.
#[derive(bevy_ecs::component::Component, Debug, Clone, PartialEq)]
pub struct PolyMesh {
    n_vertices: usize,
    /// CSR: face `f` is `face_indices[face_offsets[f]..face_offsets[f + 1]]`.
    face_offsets: Vec<usize>,
    face_indices: Vec<usize>,
    min_degree: usize,
    max_degree: usize,
    // u32 half-edge arrays keep the structure compact for ~100k-face meshes.
    he_origin: Vec<u32>,
    he_next: Vec<u32>,
    he_prev: Vec<u32>,
    he_twin: Vec<u32>,
    he_face: Vec<u32>,
    he_edge: Vec<u32>,
    vertex_he: Vec<u32>,
    edge_he: Vec<u32>,
    boundary_loops: Vec<Vec<usize>>,
    topology_id: TopologyId,
}

/// Identity of a mesh's topology, for caches of derived data (stencils, trees) in constraints.
/// A `PolyMesh` is never mutated after construction, so clones share the id. Equality of meshes
/// ignores it: two meshes built from the same faces are equal.
#[derive(Debug, Clone, Copy)]
pub(crate) struct TopologyId(u64);

impl TopologyId {
    pub(crate) fn next() -> Self {
        static NEXT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(1);
        Self(NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed))
    }
}

impl PartialEq for TopologyId {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl PolyMesh {
    /// See [`TopologyId`]: equal ids mean identical topology.
    pub fn topology_id(&self) -> u64 {
        self.topology_id.0
    }

    pub fn n_vertices(&self) -> usize {
        self.n_vertices
    }

    pub fn n_faces(&self) -> usize {
        self.face_offsets.len() - 1
    }

    pub fn n_edges(&self) -> usize {
        self.edge_he.len()
    }

    /// Face half-edges plus boundary half-edges (`2 * n_edges`).
    pub fn n_halfedges(&self) -> usize {
        self.he_origin.len()
    }

    /// Vertex indices of face `f` in input (CCW) order.
    pub fn face(&self, f: usize) -> &[usize] {
        &self.face_indices[self.face_offsets[f]..self.face_offsets[f + 1]]
    }

    pub fn faces(&self) -> impl Iterator<Item = &[usize]> + '_ {
        (0..self.n_faces()).map(|f| self.face(f))
    }

    pub fn face_degree(&self, f: usize) -> usize {
        self.face_offsets[f + 1] - self.face_offsets[f]
    }

    pub fn is_triangle_mesh(&self) -> bool {
        self.min_degree == 3 && self.max_degree == 3
    }

    pub fn is_quad_mesh(&self) -> bool {
        self.min_degree == 4 && self.max_degree == 4
    }

    /// True when the mesh has no boundary.
    pub fn is_closed(&self) -> bool {
        self.boundary_loops.is_empty()
    }

    /// Endpoints of edge `e`, in the direction of its half-edge 0 (which always has a face).
    pub fn edge(&self, e: usize) -> [usize; 2] {
        let h = self.edge_halfedge(e);
        [self.he_origin(h), self.he_target(h)]
    }

    pub fn edges(&self) -> impl Iterator<Item = [usize; 2]> + '_ {
        (0..self.n_edges()).map(|e| self.edge(e))
    }

    /// `[face of half-edge 0, face of its twin]`; the first is always `Some`.
    pub fn edge_faces(&self, e: usize) -> [Option<usize>; 2] {
        let h = self.edge_halfedge(e);
        [self.he_face(h), self.he_face(self.he_twin(h))]
    }

    /// The edge joining `a` and `b` (either order), in O(valence of `a`).
    pub fn find_edge(&self, a: usize, b: usize) -> Option<usize> {
        if a >= self.n_vertices {
            return None;
        }
        self.vertex_outgoing(a)
            .find(|&h| self.he_target(h) == b)
            .map(|h| self.he_edge(h))
    }

    /// Half-edges of face `f`; the k-th runs from `face[k]` to `face[k+1]`.
    pub fn face_halfedges(&self, f: usize) -> std::ops::Range<usize> {
        self.face_offsets[f]..self.face_offsets[f + 1]
    }

    /// Edges of face `f`; the k-th joins `face[k]` and `face[k+1]`.
    pub fn face_edges(&self, f: usize) -> impl Iterator<Item = usize> + '_ {
        self.face_halfedges(f).map(|h| self.he_edge(h))
    }

    /// The face across each of [`face_edges`](Self::face_edges), `None` on the boundary.
    pub fn face_neighbors(&self, f: usize) -> impl Iterator<Item = Option<usize>> + '_ {
        self.face_halfedges(f)
            .map(|h| self.he_face(self.he_twin(h)))
    }

    pub fn is_boundary_edge(&self, e: usize) -> bool {
        self.edge_faces(e)[1].is_none()
    }

    pub fn is_boundary_vertex(&self, v: usize) -> bool {
        // vertex_halfedge of a boundary vertex lies on a boundary edge (see there).
        self.he_face(self.he_twin(self.vertex_halfedge(v)))
            .is_none()
    }

    pub fn he_origin(&self, h: usize) -> usize {
        self.he_origin[h] as usize
    }

    pub fn he_target(&self, h: usize) -> usize {
        self.he_origin(self.he_twin(h))
    }

    pub fn he_next(&self, h: usize) -> usize {
        self.he_next[h] as usize
    }

    pub fn he_prev(&self, h: usize) -> usize {
        self.he_prev[h] as usize
    }

    pub fn he_twin(&self, h: usize) -> usize {
        self.he_twin[h] as usize
    }

    /// The face left of `h`, `None` for a boundary half-edge.
    pub fn he_face(&self, h: usize) -> Option<usize> {
        let f = self.he_face[h];
        (f != NO_FACE).then_some(f as usize)
    }

    pub fn he_edge(&self, h: usize) -> usize {
        self.he_edge[h] as usize
    }

    /// An outgoing half-edge of `v`; it always has a face.
    ///
    /// For a boundary vertex it is the one on the boundary edge that starts the fan
    /// (its twin is a boundary half-edge), so rotating CCW with `twin(prev(h))` from it
    /// visits every face and ends at the outgoing boundary half-edge.
    pub fn vertex_halfedge(&self, v: usize) -> usize {
        self.vertex_he[v] as usize
    }

    /// Face `f`'s first half-edge, `face[0] -> face[1]`.
    pub fn face_halfedge(&self, f: usize) -> usize {
        self.face_offsets[f]
    }

    /// Half-edge 0 of edge `e`: its first appearance in face order, so it has a face.
    pub fn edge_halfedge(&self, e: usize) -> usize {
        self.edge_he[e] as usize
    }

    /// Outgoing half-edges of `v` in CCW order, starting at [`vertex_halfedge`](Self::vertex_halfedge).
    /// Allocation-free; for a boundary vertex the last one is the boundary half-edge.
    pub fn vertex_outgoing(&self, v: usize) -> VertexOutgoing<'_> {
        let start = self.vertex_he[v];
        VertexOutgoing {
            mesh: self,
            start,
            cur: start,
            done: false,
        }
    }

    /// One-ring vertices in CCW order; for a boundary vertex from one boundary
    /// neighbour to the other.
    pub fn vertex_neighbors(&self, v: usize) -> Vec<usize> {
        self.vertex_outgoing(v).map(|h| self.he_target(h)).collect()
    }

    /// Incident faces in CCW order (the face of the k-th outgoing half-edge).
    pub fn vertex_faces(&self, v: usize) -> Vec<usize> {
        self.vertex_outgoing(v)
            .filter_map(|h| self.he_face(h))
            .collect()
    }

    /// Incident edges, in the same order as [`vertex_neighbors`](Self::vertex_neighbors).
    pub fn vertex_edges(&self, v: usize) -> Vec<usize> {
        self.vertex_outgoing(v).map(|h| self.he_edge(h)).collect()
    }

    /// Number of incident edges.
    pub fn valence(&self, v: usize) -> usize {
        self.vertex_outgoing(v).count()
    }

    /// Boundary loops as vertex cycles; `loop[i] -> loop[i+1]` is a face edge, so a
    /// CCW disk's outer boundary runs CCW and holes run CW. Loops appear in order of
    /// their first boundary edge.
    pub fn boundary_loops(&self) -> &[Vec<usize>] {
        &self.boundary_loops
    }

    /// All boundary vertices, loop by loop.
    pub fn boundary_vertices(&self) -> Vec<usize> {
        self.boundary_loops.concat()
    }

    /// Euler characteristic V - E + F.
    pub fn euler_characteristic(&self) -> i64 {
        self.n_vertices as i64 - self.n_edges() as i64 + self.n_faces() as i64
    }
}

/// Iterator over a vertex's outgoing half-edges, see [`PolyMesh::vertex_outgoing`].
#[derive(Debug, Clone)]
pub struct VertexOutgoing<'a> {
    mesh: &'a PolyMesh,
    start: u32,
    cur: u32,
    done: bool,
}

impl Iterator for VertexOutgoing<'_> {
    type Item = usize;

    fn next(&mut self) -> Option<usize> {
        if self.done {
            return None;
        }
        let h = self.cur;
        // twin(prev(h)) turns CCW around the origin for CCW faces.
        self.cur = self.mesh.he_twin[self.mesh.he_prev[h as usize] as usize];
        self.done = self.cur == self.start;
        Some(h as usize)
    }
}

/// A mesh together with its vertex positions (what OBJ files and primitives produce).
#[derive(Debug, Clone)]
pub struct MeshData {
    pub mesh: PolyMesh,
    pub positions: Vec<DVec3>,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 2×2 quad grid, vertices v = i + 3j:
    /// ```text
    /// 6 7 8
    /// 3 4 5
    /// 0 1 2
    /// ```
    fn grid2() -> PolyMesh {
        let faces = vec![
            vec![0, 1, 4, 3],
            vec![1, 2, 5, 4],
            vec![3, 4, 7, 6],
            vec![4, 5, 8, 7],
        ];
        PolyMesh::new(9, &faces).unwrap()
    }

    #[test]
    fn grid_counts_and_indices() {
        let m = grid2();
        assert_eq!(
            (m.n_vertices(), m.n_edges(), m.n_faces(), m.n_halfedges()),
            (9, 12, 4, 24)
        );
        assert_eq!(m.euler_characteristic(), 1);
        assert!(m.is_quad_mesh() && !m.is_triangle_mesh() && !m.is_closed());
        // Edges in order of first appearance: face 0 gives 0-1, 1-4, 4-3, 3-0.
        assert_eq!(m.edge(0), [0, 1]);
        assert_eq!(m.edge(1), [1, 4]);
        assert_eq!(m.edge(2), [4, 3]);
        assert_eq!(m.edge(3), [3, 0]);
        // Face 1 then adds 1-2, 2-5, 5-4 (1-4 already exists as edge 1).
        assert_eq!(m.edge(4), [1, 2]);
        assert_eq!(m.face_edges(1).collect::<Vec<_>>(), vec![4, 5, 6, 1]);
        assert_eq!(
            m.face_neighbors(0).collect::<Vec<_>>(),
            vec![None, Some(1), Some(2), None]
        );
        assert_eq!(m.edge_faces(1), [Some(0), Some(1)]);
        assert_eq!(m.edge_faces(0), [Some(0), None]);
        assert_eq!(m.find_edge(4, 1), Some(1));
        assert_eq!(m.find_edge(0, 4), None);
        assert_eq!(m.find_edge(99, 0), None);
        assert!(m.is_boundary_edge(0) && !m.is_boundary_edge(1));
        assert!(!m.is_boundary_vertex(4));
        assert!((0..9).filter(|&v| v != 4).all(|v| m.is_boundary_vertex(v)));
    }

    #[test]
    fn halfedge_invariants() {
        let m = grid2();
        for h in 0..m.n_halfedges() {
            assert_eq!(m.he_twin(m.he_twin(h)), h);
            assert_ne!(m.he_twin(h), h);
            assert_eq!(m.he_prev(m.he_next(h)), h);
            assert_eq!(m.he_target(h), m.he_origin(m.he_next(h)));
            assert_eq!(m.he_edge(h), m.he_edge(m.he_twin(h)));
            assert_eq!(m.he_face(h), m.he_face(m.he_next(h)));
        }
        for e in 0..m.n_edges() {
            assert_eq!(m.he_edge(m.edge_halfedge(e)), e);
        }
        for f in 0..m.n_faces() {
            let h = m.face_halfedge(f);
            assert_eq!(m.he_face(h), Some(f));
            assert_eq!(m.he_origin(h), m.face(f)[0]);
        }
        for v in 0..m.n_vertices() {
            assert_eq!(m.he_origin(m.vertex_halfedge(v)), v);
        }
    }

    #[test]
    fn interior_one_ring_is_ccw() {
        let m = grid2();
        let ring = m.vertex_neighbors(4);
        assert_eq!(ring.len(), 4);
        assert_eq!(m.valence(4), 4);
        // CCW around 4: 5 (+x) -> 7 (+y) -> 3 (-x) -> 1 (-y), up to a rotation.
        let start = ring.iter().position(|&v| v == 5).unwrap();
        let rotated: Vec<_> = (0..4).map(|k| ring[(start + k) % 4]).collect();
        assert_eq!(rotated, vec![5, 7, 3, 1]);
        // Consecutive neighbours share a face, and faces follow the same order.
        let faces = m.vertex_faces(4);
        assert_eq!(faces.len(), 4);
        for k in 0..4 {
            let (a, b) = (ring[k], ring[(k + 1) % 4]);
            let f = m.face(faces[k]);
            assert!(f.contains(&a) && f.contains(&b) && f.contains(&4));
        }
        let edges = m.vertex_edges(4);
        for (e, n) in edges.iter().zip(&ring) {
            assert_eq!(m.find_edge(4, *n), Some(*e));
        }
    }

    #[test]
    fn boundary_one_ring_starts_and_ends_on_boundary() {
        let m = grid2();
        // Vertex 1 (bottom middle): CCW from 2 through 4 to 0.
        assert_eq!(m.vertex_neighbors(1), vec![2, 4, 0]);
        assert_eq!(m.vertex_faces(1), vec![1, 0]);
        // Corner 0: from 1 to 3 through the single face.
        assert_eq!(m.vertex_neighbors(0), vec![1, 3]);
        assert_eq!(m.vertex_faces(0), vec![0]);
        assert_eq!(m.valence(0), 2);
        for v in [0, 1, 2, 3, 5, 6, 7, 8] {
            let ring = m.vertex_neighbors(v);
            let first = m.find_edge(v, ring[0]).unwrap();
            let last = m.find_edge(v, *ring.last().unwrap()).unwrap();
            assert!(m.is_boundary_edge(first) && m.is_boundary_edge(last), "{v}");
        }
    }

    #[test]
    fn boundary_loop_follows_face_orientation() {
        let m = grid2();
        assert_eq!(m.boundary_loops().len(), 1);
        // CCW around the square, starting at edge 0's first vertex.
        assert_eq!(m.boundary_loops()[0], vec![0, 1, 2, 5, 8, 7, 6, 3]);
        let mut b = m.boundary_vertices();
        b.sort_unstable();
        assert_eq!(b, vec![0, 1, 2, 3, 5, 6, 7, 8]);
    }

    #[test]
    fn closed_tetrahedron() {
        let faces = vec![vec![0, 2, 1], vec![0, 1, 3], vec![1, 2, 3], vec![2, 0, 3]];
        let m = PolyMesh::new(4, &faces).unwrap();
        assert_eq!((m.n_edges(), m.n_halfedges()), (6, 12));
        assert_eq!(m.euler_characteristic(), 2);
        assert!(m.is_closed() && m.is_triangle_mesh());
        assert!(m.boundary_loops().is_empty());
        for v in 0..4 {
            assert_eq!(m.valence(v), 3);
            assert_eq!(m.vertex_faces(v).len(), 3);
            assert!(!m.is_boundary_vertex(v));
        }
    }

    #[test]
    fn mixed_polygon_mesh() {
        // A pentagon next to a triangle along edge 1-2.
        let faces = vec![vec![0, 1, 2, 3, 4], vec![1, 5, 2]];
        let m = PolyMesh::new(6, &faces).unwrap();
        assert!(!m.is_triangle_mesh() && !m.is_quad_mesh());
        assert_eq!((m.face_degree(0), m.face_degree(1)), (5, 3));
        assert_eq!(m.n_edges(), 7);
        assert_eq!(m.euler_characteristic(), 1);
        assert_eq!(m.boundary_loops()[0], vec![0, 1, 5, 2, 3, 4]);
        assert_eq!(m.faces().map(<[usize]>::len).sum::<usize>(), 8);
    }
}
