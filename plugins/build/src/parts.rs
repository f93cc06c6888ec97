//! Triangle meshes of the built parts (flat shaded: every face has its own vertices).

use glam::DVec3;

/// One part's triangles: positions and normals per vertex, indices per triangle.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PartMesh {
    pub positions: Vec<[f32; 3]>,
    pub normals: Vec<[f32; 3]>,
    pub indices: Vec<u32>,
}

impl PartMesh {
    pub fn n_vertices(&self) -> usize {
        self.positions.len()
    }

    pub fn n_triangles(&self) -> usize {
        self.indices.len() / 3
    }

    /// A planar convex polygon with its own normal, fanned from its first corner.
    pub fn polygon(&mut self, corners: &[DVec3], normal: DVec3) {
        let base = self.positions.len() as u32;
        let n = normal.as_vec3().to_array();
        for c in corners {
            self.positions.push(c.as_vec3().to_array());
            self.normals.push(n);
        }
        for k in 1..corners.len().saturating_sub(1) as u32 {
            self.indices.extend([base, base + k, base + k + 1]);
        }
    }

    /// A quad (a, b, c, d counter-clockwise seen from outside), normal from its diagonals.
    pub fn quad(&mut self, q: [DVec3; 4]) {
        let n = (q[2] - q[0]).cross(q[3] - q[1]).normalize_or_zero();
        self.polygon(&q, n);
    }

    /// A solid between two polygons with corresponding corners (`bottom` counter-clockwise
    /// about `up`, `top` its copy on the `up` side): caps and side quads.
    pub fn prism(&mut self, bottom: &[DVec3], top: &[DVec3], up: DVec3) {
        let rev: Vec<DVec3> = bottom.iter().rev().copied().collect();
        self.polygon(&rev, -up);
        self.polygon(top, up);
        let k = bottom.len();
        for i in 0..k {
            let j = (i + 1) % k;
            self.quad([bottom[i], bottom[j], top[j], top[i]]);
        }
    }
}

/// Vertices and indices of one member box (see [`PartMesh::prism`] with four corners).
pub const BOX_VERTICES: usize = 24;
pub const BOX_INDICES: usize = 36;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_unit_cube_prism_has_outward_normals_and_the_box_counts() {
        let b = [DVec3::ZERO, DVec3::X, DVec3::new(1.0, 1.0, 0.0), DVec3::Y];
        let t = b.map(|p| p + DVec3::Z);
        let mut m = PartMesh::default();
        m.prism(&b, &t, DVec3::Z);
        assert_eq!(
            (m.n_vertices(), m.indices.len()),
            (BOX_VERTICES, BOX_INDICES)
        );
        let c = DVec3::splat(0.5);
        for tri in m.indices.chunks(3) {
            let p: Vec<DVec3> = tri
                .iter()
                .map(|&i| glam::Vec3::from(m.positions[i as usize]).as_dvec3())
                .collect();
            let n = (p[1] - p[0]).cross(p[2] - p[0]);
            let stored = glam::Vec3::from(m.normals[tri[0] as usize]).as_dvec3();
            assert!(n.dot(p[0] - c) > 0.0, "winding points outward");
            assert!(n.normalize().dot(stored) > 0.999, "normal matches winding");
        }
    }
}
