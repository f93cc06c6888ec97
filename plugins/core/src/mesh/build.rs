//! Construction and validation of [`PolyMesh`] in O(n log n) (one sort of edge keys).

use super::{MeshError, NO_FACE, PolyMesh, TopologyId};

/// Marks "not set yet" in the u32 index arrays.
const UNSET: u32 = u32::MAX;

/// How the half-edges of one undirected edge pair up.
#[derive(Clone, Copy, PartialEq)]
enum EdgeStatus {
    Ok,
    NonManifold,
    Inconsistent,
}

fn to_u32(x: usize) -> u32 {
    u32::try_from(x)
        .ok()
        .filter(|&x| x != UNSET)
        .expect("mesh too large for u32 half-edge indices")
}

impl PolyMesh {
    /// Builds the half-edge structure of `n_vertices` vertices and polygonal `faces`
    /// (vertex indices, CCW). Checks every [`MeshError`] except the coordinate ones, in
    /// this order: emptiness, each face, isolated vertices, edges (in face order), vertices.
    pub fn new(n_vertices: usize, faces: &[Vec<usize>]) -> Result<Self, MeshError> {
        if n_vertices == 0 || faces.is_empty() {
            return Err(MeshError::Empty);
        }
        let (face_offsets, face_indices) = face_csr(n_vertices, faces)?;
        let n_corners = face_indices.len();
        let mut corners = vec![0u32; n_vertices];
        for &v in &face_indices {
            corners[v] += 1;
        }
        if let Some(v) = corners.iter().position(|&c| c == 0) {
            return Err(MeshError::IsolatedVertex { vertex: v });
        }

        let mut he_origin = Vec::with_capacity(2 * n_corners);
        let mut he_next = Vec::with_capacity(2 * n_corners);
        let mut he_face = Vec::with_capacity(2 * n_corners);
        for (f, w) in face_offsets.windows(2).enumerate() {
            let (lo, hi) = (w[0], w[1]);
            he_origin.extend(face_indices[lo..hi].iter().map(|&v| to_u32(v)));
            he_next.extend((lo + 1..hi).chain([lo]).map(to_u32));
            he_face.extend(std::iter::repeat_n(to_u32(f), hi - lo));
        }
        let corner_target: Vec<usize> = he_next.iter().map(|&n| face_indices[n as usize]).collect();
        let target = |h: usize| corner_target[h];

        // Pair half-edges by sorting undirected keys; ties broken by half-edge index.
        let mut keys: Vec<(u64, u32)> = (0..n_corners)
            .map(|h| {
                let (a, b) = (face_indices[h] as u64, target(h) as u64);
                ((a.min(b) << 32) | a.max(b), h as u32)
            })
            .collect();
        keys.sort_unstable();
        let mut he_twin = vec![UNSET; n_corners];
        let mut status = vec![EdgeStatus::Ok; n_corners];
        for group in keys.chunk_by(|x, y| x.0 == y.0) {
            match *group {
                [_] => {}
                [(_, h1), (_, h2)] => {
                    let (h1, h2) = (h1 as usize, h2 as usize);
                    if he_origin[h1] == he_origin[h2] {
                        status[h1] = EdgeStatus::Inconsistent;
                        status[h2] = EdgeStatus::Inconsistent;
                    } else {
                        he_twin[h1] = h2 as u32;
                        he_twin[h2] = h1 as u32;
                    }
                }
                _ => group
                    .iter()
                    .for_each(|&(_, h)| status[h as usize] = EdgeStatus::NonManifold),
            }
        }

        // Number edges by first appearance; give each boundary edge a face-less half-edge.
        let mut he_edge = vec![UNSET; n_corners];
        let mut edge_he = Vec::new();
        for h in 0..n_corners {
            let (a, b) = (face_indices[h], target(h));
            match status[h] {
                EdgeStatus::NonManifold => return Err(MeshError::NonManifoldEdge { a, b }),
                EdgeStatus::Inconsistent => {
                    return Err(MeshError::InconsistentOrientation { a, b });
                }
                EdgeStatus::Ok => {}
            }
            if he_edge[h] != UNSET {
                continue;
            }
            let e = to_u32(edge_he.len());
            edge_he.push(h as u32);
            he_edge[h] = e;
            if he_twin[h] == UNSET {
                let t = to_u32(he_origin.len());
                he_origin.push(to_u32(b));
                he_next.push(UNSET);
                he_face.push(NO_FACE);
                he_twin.push(h as u32);
                he_edge.push(e);
                he_twin[h] = t;
            } else {
                he_edge[he_twin[h] as usize] = e;
            }
        }

        // Link boundary half-edges: each boundary vertex must have exactly one
        // outgoing boundary half-edge, otherwise two fans meet there.
        let n_he = he_origin.len();
        let mut boundary_out = vec![UNSET; n_vertices];
        for (t, &v) in he_origin.iter().enumerate().skip(n_corners) {
            let v = v as usize;
            if boundary_out[v] != UNSET {
                return Err(MeshError::NonManifoldVertex { vertex: v });
            }
            boundary_out[v] = t as u32;
        }
        let mut he_prev = vec![UNSET; n_he];
        for h in 0..n_corners {
            he_prev[he_next[h] as usize] = h as u32;
        }
        for t in n_corners..n_he {
            // t runs b -> a where a is the origin of its twin.
            let a = he_origin[he_twin[t] as usize] as usize;
            let next = boundary_out[a];
            if next == UNSET {
                return Err(MeshError::NonManifoldVertex { vertex: a });
            }
            he_next[t] = next;
            he_prev[next as usize] = t as u32;
        }

        // Vertex half-edge: for boundary vertices the fan start, see `vertex_halfedge`.
        let mut vertex_he = vec![UNSET; n_vertices];
        for h in (0..n_corners).rev() {
            vertex_he[he_origin[h] as usize] = h as u32;
        }
        for (v, &b) in boundary_out.iter().enumerate() {
            if b != UNSET {
                vertex_he[v] = he_twin[he_prev[b as usize] as usize];
            }
        }

        let mut mesh = PolyMesh {
            n_vertices,
            min_degree: faces.iter().map(Vec::len).min().unwrap_or(0),
            max_degree: faces.iter().map(Vec::len).max().unwrap_or(0),
            face_offsets,
            face_indices,
            he_origin,
            he_next,
            he_prev,
            he_twin,
            he_face,
            he_edge,
            vertex_he,
            edge_he,
            boundary_loops: Vec::new(),
            topology_id: TopologyId::next(),
        };
        // A single fan around v reaches all of v's corners; fewer means several fans.
        for (v, &c) in corners.iter().enumerate() {
            let reached = mesh
                .vertex_outgoing(v)
                .filter(|&h| mesh.he_face(h).is_some())
                .count();
            if reached != c as usize {
                return Err(MeshError::NonManifoldVertex { vertex: v });
            }
        }
        mesh.boundary_loops = collect_boundary_loops(&mesh, n_corners);
        Ok(mesh)
    }
}

/// Validates faces one by one and packs them into CSR arrays.
fn face_csr(
    n_vertices: usize,
    faces: &[Vec<usize>],
) -> Result<(Vec<usize>, Vec<usize>), MeshError> {
    let mut offsets = Vec::with_capacity(faces.len() + 1);
    let mut indices = Vec::with_capacity(faces.iter().map(Vec::len).sum());
    // last_face[v] = last face that used v: finds repeats in O(degree) per face.
    let mut last_face = vec![usize::MAX; n_vertices];
    offsets.push(0);
    for (f, face) in faces.iter().enumerate() {
        if face.len() < 3 {
            return Err(MeshError::FaceTooSmall {
                face: f,
                len: face.len(),
            });
        }
        for &v in face {
            if v >= n_vertices {
                return Err(MeshError::FaceIndexOutOfRange {
                    face: f,
                    index: v,
                    n_vertices,
                });
            }
            if last_face[v] == f {
                return Err(MeshError::DegenerateFace { face: f, vertex: v });
            }
            last_face[v] = f;
        }
        indices.extend_from_slice(face);
        offsets.push(indices.len());
    }
    Ok((offsets, indices))
}

/// Walks each boundary cycle backwards so that consecutive vertices follow face edges.
fn collect_boundary_loops(mesh: &PolyMesh, n_corners: usize) -> Vec<Vec<usize>> {
    let mut seen = vec![false; mesh.n_halfedges() - n_corners];
    let mut loops = Vec::new();
    for start in n_corners..mesh.n_halfedges() {
        if seen[start - n_corners] {
            continue;
        }
        let mut cycle = Vec::new();
        let mut t = start;
        loop {
            seen[t - n_corners] = true;
            cycle.push(mesh.he_target(t));
            t = mesh.he_prev(t);
            if t == start {
                break;
            }
        }
        loops.push(cycle);
    }
    loops
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err(n: usize, faces: &[&[usize]]) -> MeshError {
        let faces: Vec<Vec<usize>> = faces.iter().map(|f| f.to_vec()).collect();
        PolyMesh::new(n, &faces).unwrap_err()
    }

    #[test]
    fn empty() {
        assert_eq!(PolyMesh::new(0, &[]).unwrap_err(), MeshError::Empty);
        assert_eq!(PolyMesh::new(3, &[]).unwrap_err(), MeshError::Empty);
    }

    #[test]
    fn index_out_of_range() {
        assert_eq!(
            err(3, &[&[0, 1, 2], &[2, 1, 3]]),
            MeshError::FaceIndexOutOfRange {
                face: 1,
                index: 3,
                n_vertices: 3
            }
        );
    }

    #[test]
    fn face_too_small() {
        assert_eq!(
            err(3, &[&[0, 1, 2], &[0, 1]]),
            MeshError::FaceTooSmall { face: 1, len: 2 }
        );
    }

    #[test]
    fn repeated_vertex() {
        assert_eq!(
            err(4, &[&[0, 1, 2, 3], &[1, 0, 3, 0]]),
            MeshError::DegenerateFace { face: 1, vertex: 0 }
        );
    }

    #[test]
    fn edge_in_three_faces() {
        // Three triangles hinged on edge 0-1, like pages of a book.
        assert_eq!(
            err(5, &[&[0, 1, 2], &[1, 0, 3], &[0, 1, 4]]),
            MeshError::NonManifoldEdge { a: 0, b: 1 }
        );
    }

    #[test]
    fn inconsistent_orientation() {
        // Second triangle also runs 1 -> 2 on the shared edge.
        assert_eq!(
            err(4, &[&[0, 1, 2], &[1, 2, 3]]),
            MeshError::InconsistentOrientation { a: 1, b: 2 }
        );
    }

    #[test]
    fn bowtie_vertex() {
        // Two triangles touching only at vertex 0.
        assert_eq!(
            err(5, &[&[0, 1, 2], &[0, 3, 4]]),
            MeshError::NonManifoldVertex { vertex: 0 }
        );
    }

    #[test]
    fn closed_fans_touching_at_a_vertex() {
        // Two closed tetrahedra sharing vertex 0: no boundary at 0, yet two fans.
        let tet = |b: usize| -> Vec<Vec<usize>> {
            let (x, y, z) = (b, b + 1, b + 2);
            vec![vec![0, y, x], vec![0, x, z], vec![x, y, z], vec![y, 0, z]]
        };
        let mut faces = tet(1);
        assert!(PolyMesh::new(4, &faces).is_ok());
        faces.extend(tet(4));
        assert_eq!(
            PolyMesh::new(7, &faces).unwrap_err(),
            MeshError::NonManifoldVertex { vertex: 0 }
        );
    }

    #[test]
    fn isolated_vertex() {
        assert_eq!(
            err(4, &[&[0, 1, 3]]),
            MeshError::IsolatedVertex { vertex: 2 }
        );
    }

    #[test]
    fn annulus_has_two_loops() {
        // Square ring of 8 quads around a square hole: outer 0..8, inner 8..12.
        let outer = [0, 1, 2, 3, 4, 5, 6, 7]; // CCW, corners at even indices
        let inner = [8, 9, 10, 11]; // CCW
        let mut faces = Vec::new();
        for k in 0..4 {
            let (o0, o1, o2) = (outer[2 * k], outer[2 * k + 1], outer[(2 * k + 2) % 8]);
            let (i0, i1) = (inner[k], inner[(k + 1) % 4]);
            faces.push(vec![o0, o1, i1, i0]);
            faces.push(vec![o1, o2, i1]);
        }
        let m = PolyMesh::new(12, &faces).unwrap();
        assert_eq!(m.euler_characteristic(), 0);
        assert_eq!(m.boundary_loops().len(), 2);
        assert_eq!(m.boundary_loops()[0], vec![0, 1, 2, 3, 4, 5, 6, 7]);
        // The hole runs CW (8 -> 11 -> 10 -> 9), following the face edges.
        assert_eq!(m.boundary_loops()[1], vec![9, 8, 11, 10]);
        for v in 0..12 {
            assert!(m.is_boundary_vertex(v));
            assert_eq!(m.vertex_faces(v).len() + 1, m.valence(v));
        }
    }
}
