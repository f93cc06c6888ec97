//! A lattice spacing that varies with the cross field, so that lattice lines converge where
//! the field's lines do instead of ending in dislocations.
//!
//! A frame (u, v = n × u) is the differential of a parametrization with isotropic scale e^φ
//! when e^φ u♭ and e^φ v♭ are closed; with ω the field's rotation form (∇_X u = ω(X) v) that
//! is dφ = ⋆ω: across a dual edge the field turns by δ, along the primal edge φ changes by
//! δ · |e| / |dual e|. Solved in least squares (the part of ω that is not co-closed, e.g.
//! Gaussian curvature, cannot be absorbed), the spacing is e^{−φ}: on the radial field of a
//! plane it is proportional to r, the log-polar grid.

use crate::RemeshError;
use crate::field::CrossField;
use faer::linalg::solvers::Solve;
use faer::sparse::{SparseColMat, Triplet};
use faer::{Mat, Side};
use glam::DVec3;
use nervi_core::mesh::PolyMesh;
use std::f64::consts::FRAC_PI_2;

/// Per-vertex spacing factors of the working mesh: area-weighted so that the lattice keeps
/// its number of cells (∫ s⁻² dA = A), clamped to [1/`limit`, `limit`] (the scale diverges
/// logarithmically at cones).
pub fn spacing_scale(
    mesh: &PolyMesh,
    p: &[DVec3],
    field: &CrossField,
    limit: f64,
) -> Result<Vec<f64>, RemeshError> {
    let nv = mesh.n_vertices();
    let fr = &field.frames;
    let theta = |f: usize| {
        let u = field.power[f];
        u.y.atan2(u.x) / 4.0
    };
    let mut trip = Vec::new();
    let mut rhs = vec![0.0; nv];
    let mut diag = vec![0.0; nv];
    for e in 0..mesh.n_edges() {
        let [Some(f), Some(g)] = mesh.edge_faces(e) else {
            continue;
        };
        let [a, b] = mesh.edge(e);
        // f must lie left of a → b (its face order runs a, b).
        let (f, g) = if runs(mesh.face(f), a, b) {
            (f, g)
        } else {
            (g, f)
        };
        let d = p[b] - p[a];
        let transport = fr.angle(g, d) - fr.angle(f, d);
        let delta = quarter_wrap(theta(g) - theta(f) - transport);
        let dual = mesh.face_centroid(p, f).distance(mesh.face_centroid(p, g));
        let len = d.length();
        if !(dual > 1e-12 * len && len > 0.0) {
            continue;
        }
        let w = dual / len;
        let target = delta * len / dual;
        diag[a] += w;
        diag[b] += w;
        trip.push(Triplet::new(a, b, -w));
        trip.push(Triplet::new(b, a, -w));
        rhs[b] += w * target;
        rhs[a] -= w * target;
    }
    // φ is defined up to a constant: a tiny ridge fixes it (the normalization below sets it).
    let mean = diag.iter().sum::<f64>() / nv.max(1) as f64;
    for (v, d) in diag.iter().enumerate() {
        trip.push(Triplet::new(v, v, d + 1e-9 * mean.max(1e-300)));
    }
    let a = SparseColMat::<usize, f64>::try_new_from_triplets(nv, nv, &trip)
        .map_err(|e| RemeshError::Solver(format!("{e:?}")))?;
    let llt = a
        .sp_cholesky(Side::Lower)
        .map_err(|e| RemeshError::Solver(format!("spacing Cholesky failed: {e:?}")))?;
    let mut x = Mat::from_fn(nv, 1, |i, _| rhs[i]);
    llt.solve_in_place(x.as_mut());
    let mut area = vec![0.0; nv];
    for f in 0..mesh.n_faces() {
        let share = mesh.face_area(p, f) / mesh.face_degree(f) as f64;
        for &v in mesh.face(f) {
            area[v] += share;
        }
    }
    let raw: Vec<f64> = (0..nv).map(|v| (-x[(v, 0)]).exp()).collect();
    let total: f64 = area.iter().sum();
    let cells: f64 = raw.iter().zip(&area).map(|(s, a)| a / (s * s)).sum();
    let c = (cells / total.max(f64::MIN_POSITIVE)).sqrt();
    let scale: Vec<f64> = raw
        .iter()
        .map(|s| (c * s).clamp(1.0 / limit, limit))
        .collect();
    if scale.iter().any(|s| !s.is_finite()) {
        return Err(RemeshError::DegenerateField(
            "the spacing field is not finite".into(),
        ));
    }
    Ok(scale)
}

/// Whether `face` contains the directed edge a → b.
fn runs(face: &[usize], a: usize, b: usize) -> bool {
    let n = face.len();
    (0..n).any(|k| face[k] == a && face[(k + 1) % n] == b)
}

/// The angle in (−π/4, π/4] equal to `a` modulo a quarter turn.
fn quarter_wrap(a: f64) -> f64 {
    let w = (a + std::f64::consts::FRAC_PI_4).rem_euclid(FRAC_PI_2);
    w - std::f64::consts::FRAC_PI_4
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::field::FaceFrames;
    use glam::DVec2;
    use nervi_core::mesh::primitives::{annulus, triangulate_quads};

    #[test]
    fn the_radial_field_of_an_annulus_gets_spacing_proportional_to_r() {
        // Annulus 1 ≤ r ≤ 4, polar grid, triangulated.
        let d = triangulate_quads(&annulus(1.0, 4.0, 24, 96));
        let (m, p) = (&d.mesh, &d.positions);
        let frames = FaceFrames::new(m, p);
        let power = (0..m.n_faces())
            .map(|f| {
                let c = m.face_centroid(p, f);
                let a = 4.0 * frames.angle(f, DVec3::new(c.x, c.y, 0.0));
                DVec2::new(a.cos(), a.sin())
            })
            .collect();
        let field = CrossField {
            frames,
            strength: vec![1.0; m.n_faces()],
            power,
        };
        let s = spacing_scale(m, p, &field, 10.0).unwrap();
        // s ∝ r: s(v) / r(v) is the same everywhere.
        let ratio: Vec<f64> = (0..p.len()).map(|v| s[v] / p[v].length()).collect();
        let (lo, hi) = ratio
            .iter()
            .fold((f64::INFINITY, 0.0f64), |(l, h), &r| (l.min(r), h.max(r)));
        assert!(hi / lo < 1.03, "{lo} … {hi}");
    }
}
