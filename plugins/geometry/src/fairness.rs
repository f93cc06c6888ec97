//! Fairness energy (thesis §4.4.2, DESIGN §4). On quad meshes: second differences
//! v_a − 2v + v_b along the two mesh polylines through every regular vertex (valence 4 inside,
//! and along the boundary); elsewhere (triangle meshes, irregular vertices): v minus the
//! barycenter of its neighbours. Boundary vertices with two boundary neighbours also get the
//! second difference along the boundary curve. Rows are linear, in units of the edge length.

use bevy_ecs::prelude::*;
use nervi_core::mesh::PolyMesh;
use nervi_core::prelude::*;
use nervi_core::solver::TopologyCache;

#[derive(Component, Debug, Clone, PartialEq)]
pub struct Fairness {
    pub weight: f64,
    /// The stencils depend on the topology only: built once, not every step.
    stencils: TopologyCache<Vec<Stencil>>,
}

impl Fairness {
    pub fn new(weight: f64) -> Self {
        Self {
            weight,
            stencils: TopologyCache::default(),
        }
    }

    fn stencils(&self, mesh: &PolyMesh) -> std::sync::Arc<Vec<Stencil>> {
        self.stencils.get(mesh, || stencils(mesh))
    }
}

impl Default for Fairness {
    fn default() -> Self {
        Self::new(Self::DEFAULT_WEIGHT)
    }
}

/// A fairness stencil: Σ coefficient · position = 0.
#[derive(Debug, Clone, PartialEq)]
pub enum Stencil {
    SecondDifference([usize; 3]),
    Laplacian(usize, Vec<usize>),
}

/// The stencils of every vertex (see module docs).
pub fn stencils(mesh: &PolyMesh) -> Vec<Stencil> {
    let mut out = Vec::new();
    for v in 0..mesh.n_vertices() {
        let nb = mesh.vertex_neighbors(v);
        if mesh.is_boundary_vertex(v) {
            if nb.len() >= 2 {
                out.push(Stencil::SecondDifference([nb[0], v, nb[nb.len() - 1]]));
            }
            continue;
        }
        let all_quads = mesh
            .vertex_faces(v)
            .iter()
            .all(|&f| mesh.face_degree(f) == 4);
        if nb.len() == 4 && all_quads {
            out.push(Stencil::SecondDifference([nb[0], v, nb[2]]));
            out.push(Stencil::SecondDifference([nb[1], v, nb[3]]));
        } else if !nb.is_empty() {
            out.push(Stencil::Laplacian(v, nb));
        }
    }
    out
}

impl Constraint for Fairness {
    const NAME: &'static str = "fairness";
    const DESCRIPTION: &'static str = "fair polylines: second differences along the mesh lines, or vertex minus neighbour mean; fades as constraints are met";
    const DEFAULT_WEIGHT: f64 = 0.1;
    const METRICS: &'static [&'static str] = &["fairness_rms_mm"];
    const REGULARIZER: bool = true;

    fn weight(&self) -> f64 {
        self.weight
    }

    fn set_weight(&mut self, weight: f64) {
        self.weight = weight;
    }

    fn rows(&self, design: &DesignRef, x: &Vars, out: &mut Rows) {
        let stencils = self.stencils(design.mesh);
        let inv_l = 1.0 / design.length_scale;
        out.par_fill(stencils.len(), |s, out| {
            let mut entries = Vec::new();
            for k in 0..3 {
                match &stencils[s] {
                    Stencil::SecondDifference([a, v, b]) => {
                        let e = [
                            (x.position_cols(*a)[k], inv_l),
                            (x.position_cols(*v)[k], -2.0 * inv_l),
                            (x.position_cols(*b)[k], inv_l),
                        ];
                        out.push_linear(x.x, &e, 0.0);
                    }
                    Stencil::Laplacian(v, nb) => {
                        entries.clear();
                        entries.push((x.position_cols(*v)[k], inv_l));
                        let c = -inv_l / nb.len() as f64;
                        entries.extend(nb.iter().map(|&u| (x.position_cols(u)[k], c)));
                        out.push_linear(x.x, &entries, 0.0);
                    }
                }
            }
        });
    }

    fn metrics(&self, design: &DesignRef, x: &Vars, out: &mut Metrics) {
        // RMS length of the stencil vectors, in mm: how far vertices sit from "fair".
        let stencils = self.stencils(design.mesh);
        if stencils.is_empty() {
            return;
        }
        let sum: f64 = stencils
            .iter()
            .map(|s| match s {
                Stencil::SecondDifference([a, v, b]) => {
                    (x.position(*a) - 2.0 * x.position(*v) + x.position(*b)).length_squared()
                }
                Stencil::Laplacian(v, nb) => {
                    let c = nb
                        .iter()
                        .map(|&u| x.position(u))
                        .sum::<nervi_core::mesh::DVec3>()
                        / nb.len() as f64;
                    (x.position(*v) - c).length_squared()
                }
            })
            .sum();
        let rms_mm = 1e3 * (sum / stencils.len() as f64).sqrt();
        out.push(
            Self::NAME,
            "fairness_rms_mm",
            "fairness (RMS stencil)",
            rms_mm,
            "mm",
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testutil::*;
    use nervi_core::mesh::primitives::{disk, quad_grid};
    use nervi_core::solver::fd::{FdOptions, check_constraint};

    #[test]
    fn grid_stencils_are_second_differences() {
        let g = quad_grid(3, 3, 3.0, 3.0);
        let s = stencils(&g.mesh);
        // 4 interior vertices × 2 polylines + 8 non-corner boundary vertices + 4 corners (the
        // corner's two boundary neighbours form a right angle, still a second difference).
        assert_eq!(s.len(), 4 * 2 + 12);
        assert!(s.iter().all(|s| matches!(s, Stencil::SecondDifference(_))));
        // Interior vertex 5 (i=1, j=1): polylines through 4/6 and 1/9.
        let at5: Vec<_> = s
            .iter()
            .filter_map(|s| match s {
                Stencil::SecondDifference([a, 5, b]) => Some((*a.min(b), *a.max(b))),
                _ => None,
            })
            .collect();
        assert_eq!(at5.len(), 2);
        assert!(at5.contains(&(4, 6)) && at5.contains(&(1, 9)), "{at5:?}");
    }

    #[test]
    fn flat_grid_is_fair_except_at_corners() {
        let g = quad_grid(3, 3, 3.0, 3.0);
        let p = &g.positions;
        let mut corner = 0;
        for s in stencils(&g.mesh) {
            let Stencil::SecondDifference([a, v, b]) = s else {
                panic!()
            };
            let r = (p[a] - 2.0 * p[v] + p[b]).length();
            if r > 1e-12 {
                // Corner: its two boundary neighbours are at right angles, |a − 2v + b| = √2 h.
                assert!((r - 2f64.sqrt()).abs() < 1e-12, "{r}");
                corner += 1;
            }
        }
        assert_eq!(corner, 4);
        let d = disk(1.0, 3, 12);
        assert!(
            stencils(&d.mesh)
                .iter()
                .any(|s| matches!(s, Stencil::Laplacian(0, nb) if nb.len() == 12))
        );
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let (mut app, e) = app_with_design(disk(2.0, 3, 10));
        app.world_mut().entity_mut(e).insert(Fairness::new(1.0));
        check_constraint::<Fairness>(app.world(), e, FdOptions::default()).assert_ok(1e-7);
    }
}
