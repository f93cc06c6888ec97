//! Geometric queries on a [`PolyMesh`] with positions indexed by vertex, and [`MeshData`].
//!
//! Positions are passed separately so solvers can evaluate them on trial configurations;
//! they must satisfy [`PolyMesh::check_positions`] (queries index them directly).

use super::{DVec3, MeshData, MeshError, PolyMesh};

impl PolyMesh {
    /// One position per vertex, all finite.
    pub fn check_positions(&self, p: &[DVec3]) -> Result<(), MeshError> {
        if p.len() != self.n_vertices() {
            return Err(MeshError::PositionCount {
                expected: self.n_vertices(),
                got: p.len(),
            });
        }
        match p.iter().position(|x| !x.is_finite()) {
            Some(v) => Err(MeshError::NonFiniteCoordinate { vertex: v }),
            None => Ok(()),
        }
    }

    /// Newell vector area `1/2 Σ p_k × p_{k+1}`: the exact area times normal for planar
    /// polygons, and the best-fit one otherwise.
    pub fn face_vector_area(&self, p: &[DVec3], f: usize) -> DVec3 {
        let face = self.face(f);
        // Measured from the first vertex: same sum, no cancellation far from the origin.
        let o = p[face[0]];
        let mut sum = DVec3::ZERO;
        for w in face[1..].windows(2) {
            sum += (p[w[0]] - o).cross(p[w[1]] - o);
        }
        0.5 * sum
    }

    /// Unit normal (zero for a face of zero area).
    pub fn face_normal(&self, p: &[DVec3], f: usize) -> DVec3 {
        self.face_vector_area(p, f).normalize_or_zero()
    }

    pub fn face_area(&self, p: &[DVec3], f: usize) -> f64 {
        self.face_vector_area(p, f).length()
    }

    /// Sum of the face areas.
    pub fn total_area(&self, p: &[DVec3]) -> f64 {
        (0..self.n_faces()).map(|f| self.face_area(p, f)).sum()
    }

    /// Vertex average (not the area centroid).
    pub fn face_centroid(&self, p: &[DVec3], f: usize) -> DVec3 {
        let face = self.face(f);
        face.iter().map(|&v| p[v]).sum::<DVec3>() / face.len() as f64
    }

    pub fn edge_length(&self, p: &[DVec3], e: usize) -> f64 {
        let [a, b] = self.edge(e);
        p[a].distance(p[b])
    }

    pub fn mean_edge_length(&self, p: &[DVec3]) -> f64 {
        let total: f64 = (0..self.n_edges()).map(|e| self.edge_length(p, e)).sum();
        total / self.n_edges() as f64
    }

    /// Angle between the two face normals in `[0, π]`: 0 for a flat pair, 0 on the boundary.
    pub fn dihedral_angle(&self, p: &[DVec3], e: usize) -> f64 {
        let [Some(f0), Some(f1)] = self.edge_faces(e) else {
            return 0.0;
        };
        angle_between(self.face_normal(p, f0), self.face_normal(p, f1))
    }

    /// Area-weighted vertex normal: the normalized sum of incident face vector areas.
    pub fn vertex_normal(&self, p: &[DVec3], v: usize) -> DVec3 {
        self.vertex_outgoing(v)
            .filter_map(|h| self.he_face(h))
            .map(|f| self.face_vector_area(p, f))
            .sum::<DVec3>()
            .normalize_or_zero()
    }

    /// [`Self::vertex_normal`] of every vertex.
    pub fn vertex_normals(&self, p: &[DVec3]) -> Vec<DVec3> {
        (0..self.n_vertices())
            .map(|v| self.vertex_normal(p, v))
            .collect()
    }
}

impl MeshData {
    /// Builds and validates the topology, then checks the positions.
    pub fn new(positions: Vec<DVec3>, faces: &[Vec<usize>]) -> Result<Self, MeshError> {
        let mesh = PolyMesh::new(positions.len(), faces)?;
        mesh.check_positions(&positions)?;
        Ok(MeshData { mesh, positions })
    }

    pub fn bounding_box(&self) -> (DVec3, DVec3) {
        bounding_box(&self.positions)
    }

    /// Length of the bounding-box diagonal: the natural length scale for tolerances.
    pub fn diagonal(&self) -> f64 {
        let (lo, hi) = self.bounding_box();
        lo.distance(hi)
    }

    pub fn total_area(&self) -> f64 {
        self.mesh.total_area(&self.positions)
    }
}

/// Angle between two vectors in `[0, π]`. atan2 stays accurate near 0 and π, where acos of the
/// dot product does not.
pub fn angle_between(a: DVec3, b: DVec3) -> f64 {
    a.cross(b).length().atan2(a.dot(b))
}

/// (max, mean) of per-element errors; `None` when there are none. The one statistic every
/// "max and mean" metric reports.
pub fn max_and_mean(errors: impl IntoIterator<Item = f64>) -> Option<(f64, f64)> {
    let (mut max, mut sum, mut n) = (0.0f64, 0.0, 0usize);
    for e in errors {
        max = max.max(e);
        sum += e;
        n += 1;
    }
    (n > 0).then(|| (max, sum / n as f64))
}

/// Component-wise `(min, max)`; `(+∞, -∞)` for no points.
pub fn bounding_box(p: &[DVec3]) -> (DVec3, DVec3) {
    p.iter()
        .fold((DVec3::INFINITY, DVec3::NEG_INFINITY), |(lo, hi), &x| {
            (lo.min(x), hi.max(x))
        })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};

    fn data(p: &[[f64; 3]], faces: &[&[usize]]) -> MeshData {
        let p = p.iter().map(|&x| DVec3::from(x)).collect();
        let faces: Vec<Vec<usize>> = faces.iter().map(|f| f.to_vec()).collect();
        MeshData::new(p, &faces).unwrap()
    }

    /// Triangles 0-1-2 (in z = 0) and 1-0-3 sharing edge 0-1 along x; vertex 3 at `y, z`.
    fn hinge(y: f64, z: f64) -> MeshData {
        data(
            &[[0., 0., 0.], [1., 0., 0.], [0.5, 1., 0.], [0.5, y, z]],
            &[&[0, 1, 2], &[1, 0, 3]],
        )
    }

    #[test]
    fn position_checks() {
        let d = hinge(-1.0, 0.0);
        assert_eq!(
            d.mesh.check_positions(&d.positions[..3]),
            Err(MeshError::PositionCount {
                expected: 4,
                got: 3
            })
        );
        let mut p = d.positions.clone();
        p[2].y = f64::NAN;
        assert_eq!(
            d.mesh.check_positions(&p),
            Err(MeshError::NonFiniteCoordinate { vertex: 2 })
        );
        p[2].y = 1.0;
        p[3].z = f64::INFINITY;
        let faces = vec![vec![0, 1, 2], vec![1, 0, 3]];
        assert_eq!(
            MeshData::new(p, &faces).unwrap_err(),
            MeshError::NonFiniteCoordinate { vertex: 3 }
        );
    }

    #[test]
    fn dihedral_angle_of_folded_hinge() {
        // Flat: both normals +z.
        let flat = hinge(-1.0, 0.0);
        let e = flat.mesh.find_edge(0, 1).unwrap();
        assert!(flat.mesh.dihedral_angle(&flat.positions, e).abs() < 1e-15);
        // Wing folded up by 90°: the normal of 1-0-3 turns from +z to +y.
        let fold = hinge(0.0, 1.0);
        let angle = fold.mesh.dihedral_angle(&fold.positions, e);
        assert!((angle - FRAC_PI_2).abs() < 1e-14, "{angle}");
        // Folded 45° below the plane: wing at (y, z) = (-1, -1) gives π/4.
        let fold = hinge(-1.0, -1.0);
        let angle = fold.mesh.dihedral_angle(&fold.positions, e);
        assert!((angle - FRAC_PI_4).abs() < 1e-14, "{angle}");
        // Nearly closed onto the first wing: close to π.
        let fold = hinge(1.0, 1e-9);
        let angle = fold.mesh.dihedral_angle(&fold.positions, e);
        assert!((angle - PI).abs() < 1e-8, "{angle}");
        // Boundary edge.
        let b = fold.mesh.find_edge(1, 2).unwrap();
        assert_eq!(fold.mesh.dihedral_angle(&fold.positions, b), 0.0);
    }

    #[test]
    fn areas_normals_centroids() {
        // A unit square and a right triangle far from the origin (cancellation test).
        let o = 1e8;
        let d = data(
            &[
                [o, o, 1.],
                [o + 1., o, 1.],
                [o + 1., o + 1., 1.],
                [o, o + 1., 1.],
                [o + 2., o, 1.],
            ],
            &[&[0, 1, 2, 3], &[1, 4, 2]],
        );
        let (m, p) = (&d.mesh, &d.positions);
        assert_eq!(m.face_vector_area(p, 0), DVec3::new(0., 0., 1.));
        assert_eq!(m.face_area(p, 1), 0.5);
        assert_eq!(m.total_area(p), 1.5);
        assert_eq!(m.face_normal(p, 1), DVec3::Z);
        assert_eq!(m.face_centroid(p, 0), DVec3::new(o + 0.5, o + 0.5, 1.));
        assert_eq!(m.vertex_normal(p, 1), DVec3::Z);
        // Edges: four unit square sides, 1-4 = 1 and 4-2 = √2.
        assert_eq!(m.n_edges(), 6);
        let mean = m.mean_edge_length(p);
        assert!((mean - (5.0 + 2f64.sqrt()) / 6.0).abs() < 1e-15, "{mean}");
        assert_eq!(
            d.bounding_box(),
            (DVec3::new(o, o, 1.), DVec3::new(o + 2., o + 1., 1.))
        );
        assert!((d.diagonal() - 5f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn vertex_normal_is_area_weighted() {
        // Around vertex 0: a big triangle facing +z and a small one facing +x.
        let d = data(
            &[[0., 0., 0.], [2., 0., 0.], [0., 2., 0.], [0., 0., -1.]],
            &[&[0, 1, 2], &[0, 2, 3]],
        );
        // Vector areas: ½ (2,0,0)×(0,2,0) = (0,0,2) and ½ (0,2,0)×(0,0,-1) = (-1,0,0).
        let expected = DVec3::new(-1.0, 0.0, 2.0).normalize();
        let n = d.mesh.vertex_normal(&d.positions, 0);
        assert!((n - expected).length() < 1e-15, "{n}");
    }

    #[test]
    fn nonplanar_quad_uses_newell() {
        // Saddle quad: the vector area is the projected (xy) area, 1.
        let d = data(
            &[[0., 0., 0.], [1., 0., 1.], [1., 1., 0.], [0., 1., 1.]],
            &[&[0, 1, 2, 3]],
        );
        assert_eq!(
            d.mesh.face_vector_area(&d.positions, 0),
            DVec3::new(0., 0., 1.)
        );
    }

    #[test]
    fn empty_bounding_box() {
        let (lo, hi) = bounding_box(&[]);
        assert!(lo.x > hi.x);
    }
}
