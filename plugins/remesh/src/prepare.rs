//! The working mesh: the input triangulated and split 1→4 until every edge is below the
//! requested length (Instant Meshes needs input edges ≤ h/2 for a well-sampled lattice).
//! Input vertices keep their indices; new vertices record the edge they split.

use crate::RemeshError;
use nervi_core::mesh::{DVec3, MeshData, PolyMesh};

/// Hard cap on the working mesh, so a tiny target edge cannot exhaust memory.
pub const MAX_WORKING_FACES: usize = 4_000_000;

#[derive(Debug, Clone)]
pub struct Working {
    pub data: MeshData,
    /// Input face each working face lies in.
    pub parent_face: Vec<usize>,
    /// For working vertex `v ≥ n_input`: the two vertices of the edge it split.
    pub split_of: Vec<[usize; 2]>,
    pub n_input: usize,
    /// Mean edge length of the input: the scale of its sampling (and of its noise).
    pub input_edge: f64,
    /// The input faces (vertex lists), for data given per input face or corner.
    pub input_faces: Vec<Vec<usize>>,
}

impl Working {
    /// Values per input vertex extended to every working vertex by `mix(a, b)` of the split
    /// edge's endpoints (new vertices only depend on older ones).
    pub fn extend_vertex_data<T: Clone>(&self, input: &[T], mix: impl Fn(&T, &T) -> T) -> Vec<T> {
        let mut out = input.to_vec();
        for [a, b] in &self.split_of {
            let m = mix(&out[*a], &out[*b]);
            out.push(m);
        }
        out
    }
}

pub fn working_mesh(input: &MeshData, max_edge: f64) -> Result<Working, RemeshError> {
    if !(max_edge > 0.0 && max_edge.is_finite()) {
        return Err(RemeshError::BadSettings(format!(
            "edge length must be positive, got {max_edge}"
        )));
    }
    input.mesh.check_positions(&input.positions)?;
    let (faces, parent) = triangulate(input);
    let mut data = MeshData::new(input.positions.clone(), &faces)?;
    let mut parent_face = parent;
    let mut split_of = Vec::new();
    loop {
        // The mean, not the longest edge: one long edge must not multiply the whole mesh by 4.
        if data.mesh.mean_edge_length(&data.positions) <= max_edge {
            break;
        }
        if 4 * data.mesh.n_faces() > MAX_WORKING_FACES {
            return Err(RemeshError::BadSettings(format!(
                "edge length {max_edge} is too small for this mesh (over {MAX_WORKING_FACES} \
                 working triangles)"
            )));
        }
        let (next, parents, splits) = split_once(&data, &parent_face)?;
        data = next;
        parent_face = parents;
        split_of.extend(splits);
    }
    Ok(Working {
        data,
        parent_face,
        split_of,
        n_input: input.positions.len(),
        input_edge: input.mesh.mean_edge_length(&input.positions),
        input_faces: input.mesh.faces().map(<[usize]>::to_vec).collect(),
    })
}

/// Triangles per input face: quads along the shorter diagonal, larger polygons as fans.
fn triangulate(input: &MeshData) -> (Vec<Vec<usize>>, Vec<usize>) {
    let p = &input.positions;
    let mut faces = Vec::new();
    let mut parent = Vec::new();
    for (f, face) in input.mesh.faces().enumerate() {
        match *face {
            [a, b, c, d] => {
                if p[a].distance(p[c]) <= p[b].distance(p[d]) {
                    faces.extend([vec![a, b, c], vec![a, c, d]]);
                } else {
                    faces.extend([vec![a, b, d], vec![b, c, d]]);
                }
                parent.extend([f, f]);
            }
            _ => {
                for w in face[1..].windows(2) {
                    faces.push(vec![face[0], w[0], w[1]]);
                    parent.push(f);
                }
            }
        }
    }
    (faces, parent)
}

type Split = (MeshData, Vec<usize>, Vec<[usize; 2]>);

/// Midpoint subdivision of every triangle into four.
fn split_once(data: &MeshData, parent: &[usize]) -> Result<Split, RemeshError> {
    let m = &data.mesh;
    let nv = m.n_vertices();
    let mut positions: Vec<DVec3> = data.positions.clone();
    let mut splits = Vec::with_capacity(m.n_edges());
    for e in 0..m.n_edges() {
        let [a, b] = m.edge(e);
        positions.push(0.5 * (data.positions[a] + data.positions[b]));
        splits.push([a, b]);
    }
    let mid = |m: &PolyMesh, a: usize, b: usize| nv + m.find_edge(a, b).unwrap_or(0);
    let mut faces = Vec::with_capacity(4 * m.n_faces());
    let mut parents = Vec::with_capacity(4 * m.n_faces());
    for (f, face) in m.faces().enumerate() {
        let [a, b, c] = [face[0], face[1], face[2]];
        let (ab, bc, ca) = (mid(m, a, b), mid(m, b, c), mid(m, c, a));
        faces.extend([
            vec![a, ab, ca],
            vec![ab, b, bc],
            vec![ca, bc, c],
            vec![ab, bc, ca],
        ]);
        parents.extend([parent[f]; 4]);
    }
    Ok((MeshData::new(positions, &faces)?, parents, splits))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nervi_core::mesh::primitives::quad_grid;

    #[test]
    fn subdivides_until_edges_are_short() {
        let input = quad_grid(2, 2, 2.0, 2.0);
        let w = working_mesh(&input, 0.3).unwrap();
        // Mean edge (12 sides of 1, 4 diagonals of √2) 1.10 → 0.55 → 0.28: two splits.
        assert_eq!(w.data.mesh.n_faces(), 8 * 16);
        assert!(w.data.mesh.is_triangle_mesh());
        assert_eq!(w.data.positions[..9], input.positions[..]);
        assert!((w.data.total_area() - 4.0).abs() < 1e-12);
        assert_eq!(w.parent_face.len(), w.data.mesh.n_faces());
        assert_eq!(w.split_of.len() + 9, w.data.mesh.n_vertices());
        let ext = w.extend_vertex_data(&input.positions, |a, b| 0.5 * (*a + *b));
        assert!(
            ext.iter()
                .zip(&w.data.positions)
                .all(|(a, b)| a.distance(*b) < 1e-15)
        );
        assert!(matches!(
            working_mesh(&input, 0.0),
            Err(RemeshError::BadSettings(_))
        ));
    }
}
