//! Balancing the chords' sag: a polyhedral mesh whose vertices all lie on a curved surface
//! lies entirely on its concave side (a face's centre sags L²·H/4 below it). Lifting every
//! interior vertex along the surface normal by half its faces' mean sag puts the vertices
//! and the face centres on either side, at half the distance: the best fit of the surface by
//! faces of that size, not an interpolation. On a sphere of radius R with square faces of
//! side L the deviation drops from L²/4R to L²/8R.

use crate::closest::TriangleTree;
use glam::DVec3;
use nervi_core::mesh::MeshData;

/// Moves the interior vertices of `data` (boundary vertices stay on the boundary) along the
/// normal of `surface` by half the mean signed sag of their faces' centroids.
pub fn balance_sag(data: &mut MeshData, surface: &TriangleTree) {
    let (m, p) = (&data.mesh, &data.positions);
    // A centroid's signed offset from the surface, along the normal of its nearest triangle
    // (all triangles of the surface are oriented alike).
    let sag: Vec<f64> = (0..m.n_faces())
        .map(|f| {
            let c = m.face_centroid(p, f);
            surface
                .closest(c)
                .map_or(0.0, |hit| (c - hit.point).dot(hit.normal))
        })
        .collect();
    let moves: Vec<DVec3> = (0..m.n_vertices())
        .map(|v| {
            let faces = m.vertex_faces(v);
            if m.is_boundary_vertex(v) || faces.is_empty() {
                return DVec3::ZERO;
            }
            let mean = faces.iter().map(|&f| sag[f]).sum::<f64>() / faces.len() as f64;
            surface
                .closest(p[v])
                .map_or(DVec3::ZERO, |hit| -0.5 * mean * hit.normal)
        })
        .collect();
    for (x, d) in data.positions.iter_mut().zip(moves) {
        *x += d;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metrics::{hausdorff, triangles};
    use nervi_core::mesh::primitives::{quad_grid, triangulate_quads};

    /// A quad grid on a sphere of radius R (vertices on it, by central projection of a flat
    /// grid): every centroid sags inside; after the balance the deviation is about halved.
    #[test]
    fn balancing_halves_the_deviation_from_a_sphere() {
        let r = 10.0;
        let on_sphere = |q: DVec3| {
            let d = DVec3::new(q.x, q.y, r);
            d.normalize() * r
        };
        // The reference: a fine triangulation of the same cap.
        let mut fine = triangulate_quads(&quad_grid(120, 120, 8.0, 8.0));
        fine.positions.iter_mut().for_each(|p| *p = on_sphere(*p));
        let tree = TriangleTree::from_soup(triangles(&fine.mesh, &fine.positions));
        let mut coarse = quad_grid(8, 8, 8.0, 8.0);
        coarse.positions.iter_mut().for_each(|p| *p = on_sphere(*p));
        let before = hausdorff(&coarse, &fine, &tree).distance;
        // Side 1 on R = 10: the centre of a face sags about L²/4R = 0.025.
        assert!((before - 0.025).abs() < 0.003, "{before}");
        let m = coarse.mesh.clone();
        let offset = |q: DVec3| q.length() - r;
        let inner = |v: usize| !m.is_boundary_vertex(v);
        let interior: Vec<usize> = (0..m.n_faces())
            .filter(|&f| m.face(f).iter().all(|&v| inner(v)))
            .collect();
        // The largest offset from the sphere over the interior vertices and face centres.
        let deviation = |p: &[DVec3]| {
            let faces = interior
                .iter()
                .map(|&f| offset(m.face_centroid(p, f)).abs());
            let vertices = (0..p.len())
                .filter(|&v| inner(v))
                .map(|v| offset(p[v]).abs());
            faces.chain(vertices).fold(0.0, f64::max)
        };
        let inside_before = deviation(&coarse.positions);
        balance_sag(&mut coarse, &tree);
        // Interior vertices now lie outside the sphere and face centres inside, each about
        // half as far as the centres were.
        let inside_after = deviation(&coarse.positions);
        let ratio = inside_after / inside_before;
        assert!(
            (0.45..0.56).contains(&ratio),
            "{inside_before} → {inside_after}"
        );
        assert!(
            offset(coarse.positions[40]) > 0.4 * inside_before,
            "the centre vertex is lifted"
        );
        // The boundary stays on the sphere, so a face there keeps 3/4 of its sag, one at a
        // corner (one interior vertex) 7/8.
        let after = hausdorff(&coarse, &fine, &tree).distance;
        assert!(after < 0.9 * before, "{before} → {after}");
    }
}
