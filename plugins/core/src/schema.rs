//! Components of a design entity (DESIGN §2). All quantities in SI units, z up; loads in kN.

use crate::mesh::DVec3;
use bevy_ecs::prelude::*;

/// Vertex positions; the first block of the solver's unknowns, written back after every step.
#[derive(Component, Debug, Clone, PartialEq)]
pub struct Positions(pub Vec<DVec3>);

/// How a vertex is held.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Support {
    #[default]
    Free,
    /// Held in place (a foundation).
    Fixed,
    /// Slides along the boundary polyline of the initial mesh (in plan); `z_fixed` keeps its
    /// height.
    Gliding { z_fixed: bool },
}

/// Support condition per vertex.
#[derive(Component, Debug, Clone, PartialEq)]
pub struct Supports(pub Vec<Support>);

impl Supports {
    pub fn free(n_vertices: usize) -> Self {
        Self(vec![Support::Free; n_vertices])
    }

    /// Every boundary vertex of `mesh` held as `kind`, the rest free.
    pub fn boundary(mesh: &crate::mesh::PolyMesh, kind: Support) -> Self {
        let mut s = Self::free(mesh.n_vertices());
        for v in mesh.boundary_vertices() {
            s.0[v] = kind;
        }
        s
    }

    pub fn is_supported(&self, v: usize) -> bool {
        self.0[v] != Support::Free
    }

    pub fn fixed(&self) -> impl Iterator<Item = usize> + '_ {
        self.0
            .iter()
            .enumerate()
            .filter(|(_, s)| **s == Support::Fixed)
            .map(|(v, _)| v)
    }

    pub fn count(&self, kind: impl Fn(Support) -> bool) -> usize {
        self.0.iter().filter(|s| kind(**s)).count()
    }
}

/// Vertical loads (−z). Self-weight follows the member lengths, area load the face areas.
#[derive(Component, Debug, Clone, PartialEq, Default)]
pub struct Loads {
    /// Self-weight of the members, kN per metre, lumped half to each end vertex.
    pub self_weight_kn_per_m: f64,
    /// Area load (glass, maintenance, snow), kN per m², lumped from face areas.
    pub area_kn_per_m2: f64,
    /// Extra point loads (vertex, kN downwards).
    pub point_kn: Vec<(usize, f64)>,
}

/// The surface to stay close to (usually the initial mesh).
#[derive(Component, Debug, Clone)]
pub struct Reference(pub crate::mesh::MeshData);

/// A node-axis direction per vertex (unit vectors), e.g. of a torsion-free offset: the
/// direction members' sections are oriented by. Without it, the vertex normals are used.
#[derive(Component, Debug, Clone, PartialEq, Default)]
pub struct NodeAxes(pub Vec<DVec3>);

impl crate::solver::BlockValues for NodeAxes {
    fn from_block(values: &[f64], _dim: usize) -> Self {
        Self(
            values
                .chunks_exact(3)
                .map(|a| DVec3::from_slice(a).normalize_or_zero())
                .collect(),
        )
    }
}

/// Target positions of dragged or pinned vertices.
#[derive(Component, Debug, Clone, PartialEq, Default)]
pub struct Handles(pub Vec<(usize, DVec3)>);

/// One metric of DESIGN §5 in its own physical unit.
#[derive(Debug, Clone, PartialEq)]
pub struct Metric {
    /// Machine key, e.g. `planarity_max_pct` (used in JSON output).
    pub key: String,
    /// Human label, e.g. "max planarity error".
    pub label: String,
    pub value: f64,
    /// Unit as printed: "%", "mm", "kN", "m³", …
    pub unit: String,
    /// The constraint that reports it.
    pub source: &'static str,
}

/// Metrics of the current design state, refreshed after every step.
#[derive(Component, Debug, Clone, PartialEq, Default)]
pub struct Metrics(pub Vec<Metric>);

impl Metrics {
    pub fn get(&self, key: &str) -> Option<f64> {
        self.0.iter().find(|m| m.key == key).map(|m| m.value)
    }

    pub fn push(&mut self, source: &'static str, key: &str, label: &str, value: f64, unit: &str) {
        self.0.push(Metric {
            key: key.to_string(),
            label: label.to_string(),
            value,
            unit: unit.to_string(),
            source,
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::primitives::quad_grid;

    #[test]
    fn boundary_supports_hold_exactly_the_boundary() {
        let g = quad_grid(3, 2, 3.0, 2.0); // 4 × 3 vertices, only vertices 5 and 6 inside
        let s = Supports::boundary(&g.mesh, Support::Fixed);
        assert_eq!(s.count(|k| k == Support::Fixed), 10);
        assert!(!s.is_supported(5) && !s.is_supported(6) && s.is_supported(4));
    }
}
