//! Vertical loads lumped to the vertices (DESIGN §2, thesis §3.1.1), in kN, positive downwards.
//!
//! Self-weight: half of each member's weight to each end vertex. Area load: each face's area
//! split equally among its vertices (Aᶠ/deg f). Point loads as given. The load follows the
//! shape: the solver's equilibrium rows differentiate it with respect to the positions
//! ([`LoadModel::vertex_load_gradient`]); metrics, outputs and scales evaluate it as it is.

use nervi_core::mesh::{DVec3, PolyMesh};
use nervi_core::prelude::*;

/// A design's [`Loads`] resolved for per-vertex access.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LoadModel {
    /// kN per metre of member.
    pub self_weight: f64,
    /// kN per m² of face.
    pub area: f64,
    /// Point load per vertex (kN); empty when there are none.
    point: Vec<f64>,
}

impl LoadModel {
    /// Point loads on vertices that do not exist are ignored here; [`crate::check_inputs`]
    /// reports them.
    pub fn new(loads: Option<&Loads>, n_vertices: usize) -> Self {
        let Some(l) = loads else {
            return Self::default();
        };
        let mut point = Vec::new();
        if !l.point_kn.is_empty() {
            point = vec![0.0; n_vertices];
            for &(v, kn) in &l.point_kn {
                if let Some(p) = point.get_mut(v) {
                    *p += kn;
                }
            }
        }
        Self {
            self_weight: l.self_weight_kn_per_m,
            area: l.area_kn_per_m2,
            point,
        }
    }

    /// Whether self-weight is on.
    pub fn has_self_weight(&self) -> bool {
        self.self_weight != 0.0
    }

    /// Whether an area load is on.
    pub fn has_area_load(&self) -> bool {
        self.area != 0.0
    }

    pub fn point(&self, v: usize) -> f64 {
        self.point.get(v).copied().unwrap_or(0.0)
    }

    /// The load at vertex `v` (kN, downwards) on positions `p`.
    pub fn vertex_load(&self, mesh: &PolyMesh, p: &[DVec3], v: usize) -> f64 {
        self.lump(mesh, p, v, None)
    }

    /// The load at vertex `v` and its gradient: `grad` receives (vertex u, ∂load/∂pᵤ) with
    /// every u once (the members' unit vectors for self-weight, â × ½(pₖ₋₁ − pₖ₊₁) of every
    /// face corner k for the area load, â the face's unit normal). A member of zero length or a
    /// face of zero area has a zero gradient (its direction is undefined) but keeps its
    /// vertices, so that the row pattern depends on the topology only.
    pub fn vertex_load_gradient(
        &self,
        mesh: &PolyMesh,
        p: &[DVec3],
        v: usize,
        grad: &mut Vec<(usize, DVec3)>,
    ) -> f64 {
        grad.clear();
        self.lump(mesh, p, v, Some(grad))
    }

    fn lump(
        &self,
        mesh: &PolyMesh,
        p: &[DVec3],
        v: usize,
        mut grad: Option<&mut Vec<(usize, DVec3)>>,
    ) -> f64 {
        let want = grad.is_some();
        let mut add = |u: usize, g: DVec3| {
            if let Some(grad) = grad.as_deref_mut() {
                match grad.iter_mut().find(|(w, _)| *w == u) {
                    Some((_, acc)) => *acc += g,
                    None => grad.push((u, g)),
                }
            }
        };
        let mut load = self.point(v);
        for h in mesh.vertex_outgoing(v) {
            let j = mesh.he_target(h);
            if self.has_self_weight() {
                let d = p[v] - p[j];
                let l = d.length();
                load += 0.5 * self.self_weight * l;
                if want {
                    let g = if l > 0.0 {
                        0.5 * self.self_weight / l * d
                    } else {
                        DVec3::ZERO
                    };
                    add(v, g);
                    add(j, -g);
                }
            }
            if self.has_area_load()
                && let Some(f) = mesh.he_face(h)
            {
                let face = mesh.face(f);
                let n = face.len();
                let c = self.area / n as f64;
                let a = mesh.face_vector_area(p, f);
                let area = a.length();
                load += c * area;
                if want {
                    let unit = if area > 0.0 { a / area } else { DVec3::ZERO };
                    for k in 0..n {
                        let u = 0.5 * (p[face[(k + n - 1) % n]] - p[face[(k + 1) % n]]);
                        add(face[k], c * unit.cross(u));
                    }
                }
            }
        }
        load
    }

    /// The load at every vertex (kN, downwards) on positions `p`.
    pub fn vertex_loads(&self, mesh: &PolyMesh, p: &[DVec3]) -> Vec<f64> {
        (0..mesh.n_vertices())
            .map(|v| self.vertex_load(mesh, p, v))
            .collect()
    }

    /// Mean |load| over the vertices where `free` holds; 0 when there are none.
    pub fn mean_load(&self, mesh: &PolyMesh, p: &[DVec3], free: impl Fn(usize) -> bool) -> f64 {
        let (mut sum, mut n) = (0.0, 0usize);
        for v in (0..mesh.n_vertices()).filter(|&v| free(v)) {
            sum += self.vertex_load(mesh, p, v).abs();
            n += 1;
        }
        if n == 0 { 0.0 } else { sum / n as f64 }
    }
}

/// Whether vertex `v` is unsupported (gets an equilibrium equation). A missing or short
/// `Supports` means free.
pub fn is_free(supports: Option<&Supports>, v: usize) -> bool {
    supports.is_none_or(|s| s.0.get(v).is_none_or(|s| *s == Support::Free))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nervi_core::mesh::primitives::quad_grid;

    #[test]
    fn lumping_of_a_unit_grid_by_hand() {
        // 2×2 grid of 1 m cells: the centre vertex has 4 members and 4 faces, a corner 2 and 1.
        let g = quad_grid(2, 2, 2.0, 2.0);
        let loads = Loads {
            self_weight_kn_per_m: 0.5,
            area_kn_per_m2: 1.5,
            point_kn: vec![(4, 3.0), (4, 1.0), (99, 7.0)],
        };
        let m = LoadModel::new(Some(&loads), 9);
        let l = m.vertex_loads(&g.mesh, &g.positions);
        // centre: 4 × ½ × 0.5 + 4 × 1.5 / 4 + 4 = 6.5; corner: 2 × 0.25 + 1.5 / 4 = 0.875.
        assert!((l[4] - 6.5).abs() < 1e-12, "{l:?}");
        assert!((l[0] - 0.875).abs() < 1e-12, "{l:?}");
        // mid-edge: 3 × 0.25 + 2 × 0.375 = 1.5. Total = 12 × 0.5 + 4 × 1.5 + 4 = 16.
        assert!((l[1] - 1.5).abs() < 1e-12, "{l:?}");
        assert!((l.iter().sum::<f64>() - 16.0).abs() < 1e-12);
        let s = Supports::free(9);
        assert!(
            (m.mean_load(&g.mesh, &g.positions, |v| is_free(Some(&s), v)) - 16.0 / 9.0).abs()
                < 1e-12
        );
        assert_eq!(m.mean_load(&g.mesh, &g.positions, |_| false), 0.0);
        assert_eq!(
            LoadModel::new(None, 9).vertex_load(&g.mesh, &g.positions, 4),
            0.0
        );
    }
}
