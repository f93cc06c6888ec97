//! Results of the equilibrium, from positions and force densities: member forces fₑ = wₑlₑ
//! (kN, + compression), support reactions, per-vertex residuals, the projected stress tensor
//! estimate (thesis eq. 4.4) and the fully stressed volume Σ|fₑ|lₑ/σ.
//!
//! The solver mirrors the force densities into the design's [`ForceDensities`] after every
//! step. [`outputs`] reads them from there, [`refresh_outputs`] stores the result as an
//! [`EquilibriumOutputs`] component and a [`StressTensors`] component (the CLI calls it after a
//! headless solve), and [`update_equilibrium_outputs`] does so in `PostUpdate` for the designs
//! whose positions or force densities changed.

use crate::constraint::{Equilibrium, EquilibriumMode, ForceDensities};
use crate::loads::{LoadModel, is_free};
use bevy_ecs::prelude::*;
use glam::DVec2;
use nervi_core::mesh::{DVec3, PolyMesh};
use nervi_core::prelude::*;

/// Allowable member stress σ = `sigma_mpa` / `safety_factor` of the fully stressed volume.
#[derive(Component, Debug, Clone, Copy, PartialEq)]
pub struct AllowableStress {
    /// Characteristic strength, MPa (steel S235: 235).
    pub sigma_mpa: f64,
    /// Partial safety factor γ (EN 1993: 1.1 for members is common practice).
    pub safety_factor: f64,
}

impl Default for AllowableStress {
    fn default() -> Self {
        Self {
            sigma_mpa: 235.0,
            safety_factor: 1.1,
        }
    }
}

impl AllowableStress {
    /// σ in kN/m² (1 MPa = 10³ kN/m²), so that kN · m / (kN/m²) = m³.
    pub fn kn_per_m2(&self) -> f64 {
        1e3 * self.sigma_mpa / self.safety_factor
    }
}

/// Projected stress tensor estimate S̄ᵢ = Σⱼ wᵢⱼ(v̄ᵢ − v̄ⱼ)(v̄ᵢ − v̄ⱼ)ᵀ at a vertex (eq. 4.4 with
/// the 1/Āᵢ factor omitted as in §4.4.1; kN·m, + compression; divide by a plan area for kN/m).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StressEstimate {
    /// (S̄xx, S̄yy, S̄xy).
    pub tensor: [f64; 3],
    /// Principal values, largest first.
    pub principal: [f64; 2],
    /// Unit plan directions of the principal values (orthogonal).
    pub directions: [DVec2; 2],
}

impl StressEstimate {
    pub fn from_tensor(xx: f64, yy: f64, xy: f64) -> Self {
        let (principal, d1) = nervi_core::curvature::symmetric_eigen2(xx, xy, yy);
        Self {
            tensor: [xx, yy, xy],
            principal,
            directions: [d1, d1.perp()],
        }
    }
}

/// Everything [`analyse`] derives; per-edge vectors in mesh edge order, per-vertex in vertex
/// order.
#[derive(Component, Debug, Clone, PartialEq, Default)]
pub struct EquilibriumOutputs {
    /// w per edge, kN/m (+ compression).
    pub force_densities: Vec<f64>,
    pub lengths: Vec<f64>,
    /// fₑ = wₑlₑ, kN (+ compression).
    pub axial_forces: Vec<f64>,
    /// Lumped load per vertex, kN downwards.
    pub loads: Vec<f64>,
    /// Σⱼ wᵢⱼ(vᵢ − vⱼ) + pᵢ at free vertices (kN), zero at supported ones.
    pub residuals: Vec<DVec3>,
    /// (vertex, reaction) at every supported vertex: the force the support exerts, kN.
    pub reactions: Vec<(usize, DVec3)>,
    pub stress: Vec<StressEstimate>,
    /// Whether each vertex is unsupported (has an equilibrium equation).
    pub free: Vec<bool>,
    pub free_vertices: usize,
    /// P̄: mean |load| over the free vertices, kN (the unit of the equilibrium error).
    pub mean_vertex_load_kn: f64,
    pub total_load_kn: f64,
    /// Mean and max of |residual| / P̄ over the free vertices, %.
    pub equilibrium_mean_pct: f64,
    pub equilibrium_max_pct: f64,
    /// Σ|fₑ|lₑ/σ, m³.
    pub volume_m3: f64,
    /// Maxwell's bound |Σᵢ Fᵢ·xᵢ|/σ, m³, Fᵢ the external forces (loads and reactions). By
    /// virtual work Σₑ fₑlₑ = −Σᵢ Fᵢ·xᵢ in equilibrium, so no structure carrying these forces
    /// at these points weighs less, and a pure compression (or tension) state weighs exactly
    /// this whatever its layout (Maxwell's lemma, thesis §5.4); a volume below it means the
    /// equilibrium is broken.
    pub maxwell_bound_m3: f64,
    /// Largest compression and largest tension force (both ≥ 0), kN.
    pub max_compression_kn: f64,
    pub max_tension_kn: f64,
}

impl EquilibriumOutputs {
    /// |residual| / P̄ of vertex `v`, %.
    pub fn residual_pct(&self, v: usize) -> f64 {
        100.0 * self.residuals[v].length() / self.mean_vertex_load_kn.max(f64::MIN_POSITIVE)
    }

    /// The `k` free vertices with the largest residual, as (vertex, |residual| kN, %).
    pub fn worst_vertices(&self, k: usize) -> Vec<(usize, f64, f64)> {
        let mut v: Vec<(usize, f64, f64)> = (0..self.residuals.len())
            .filter(|&v| self.free[v])
            .map(|v| (v, self.residuals[v].length(), self.residual_pct(v)))
            .collect();
        v.sort_by(|a, b| b.1.total_cmp(&a.1));
        v.truncate(k);
        v
    }

    /// The metrics of DESIGN §5 reported by the equilibrium constraint.
    pub fn push_metrics(&self, source: &'static str, out: &mut Metrics) {
        let items = [
            (
                "equilibrium_mean_pct",
                "mean equilibrium error",
                self.equilibrium_mean_pct,
                "%",
            ),
            (
                "equilibrium_max_pct",
                "max equilibrium error",
                self.equilibrium_max_pct,
                "%",
            ),
            (
                "mean_vertex_load_kN",
                "mean vertex load",
                self.mean_vertex_load_kn,
                "kN",
            ),
            ("total_load_kN", "total load", self.total_load_kn, "kN"),
            (
                "max_compression_kN",
                "max compression force",
                self.max_compression_kn,
                "kN",
            ),
            (
                "max_tension_kN",
                "max tension force",
                self.max_tension_kn,
                "kN",
            ),
            ("volume_m3", "fully stressed volume", self.volume_m3, "m³"),
            (
                "maxwell_bound_m3",
                "Maxwell bound |Σ F·x|/σ",
                self.maxwell_bound_m3,
                "m³",
            ),
        ];
        for (key, label, value, unit) in items {
            out.push(source, key, label, value, unit);
        }
    }
}

/// S̄ᵢ = Σⱼ wᵢⱼ(v̄ᵢ − v̄ⱼ)(v̄ᵢ − v̄ⱼ)ᵀ at every vertex (eq. 4.4 without 1/Āᵢ) as (xx, yy, xy).
pub fn stress_tensors(mesh: &PolyMesh, p: &[DVec3], w: &[f64]) -> Vec<[f64; 3]> {
    let mut tensor = vec![[0.0f64; 3]; mesh.n_vertices()];
    for ([a, b], &w) in mesh.edges().zip(w) {
        let d = p[a] - p[b];
        let t = [w * d.x * d.x, w * d.y * d.y, w * d.x * d.y];
        for v in [a, b] {
            for k in 0..3 {
                tensor[v][k] += t[k];
            }
        }
    }
    tensor
}

/// Member forces, reactions, residuals, stress estimates and volume of positions `p` with force
/// densities `w` (one per edge) under `loads`.
pub fn analyse(
    mesh: &PolyMesh,
    p: &[DVec3],
    supports: Option<&Supports>,
    loads: Option<&Loads>,
    w: &[f64],
    sigma: AllowableStress,
) -> EquilibriumOutputs {
    let n = mesh.n_vertices();
    let model = LoadModel::new(loads, n);
    let vertex_loads = model.vertex_loads(mesh, p);
    let lengths: Vec<f64> = (0..mesh.n_edges())
        .map(|e| mesh.edge_length(p, e))
        .collect();
    let axial: Vec<f64> = w.iter().zip(&lengths).map(|(w, l)| w * l).collect();
    // Σⱼ wᵢⱼ(vᵢ − vⱼ) + pᵢ at every vertex.
    let mut sum: Vec<DVec3> = vertex_loads
        .iter()
        .map(|&l| DVec3::new(0.0, 0.0, -l))
        .collect();
    for (e, [a, b]) in mesh.edges().enumerate() {
        let d = p[a] - p[b];
        sum[a] += w[e] * d;
        sum[b] -= w[e] * d;
    }
    let tensor = stress_tensors(mesh, p, w);
    let free: Vec<bool> = (0..n).map(|v| is_free(supports, v)).collect();
    let free_vertices = free.iter().filter(|&&f| f).count();
    let mean_load = if free_vertices == 0 {
        0.0
    } else {
        (0..n)
            .filter(|&v| free[v])
            .map(|v| vertex_loads[v].abs())
            .sum::<f64>()
            / free_vertices as f64
    };
    let mut residuals = vec![DVec3::ZERO; n];
    let mut reactions = Vec::new();
    for v in 0..n {
        if free[v] {
            residuals[v] = sum[v];
        } else {
            // The support balances the vertex: R + Σⱼ wᵢⱼ(vᵢ − vⱼ) + pᵢ = 0.
            reactions.push((v, -sum[v]));
        }
    }
    // Σ F·x about the centroid (the forces sum to zero only in equilibrium).
    let centroid = p.iter().sum::<DVec3>() / n.max(1) as f64;
    let load_work: f64 = (0..n)
        .map(|v| -vertex_loads[v] * (p[v].z - centroid.z))
        .sum();
    let reaction_work: f64 = reactions.iter().map(|&(v, r)| r.dot(p[v] - centroid)).sum();
    let unit = mean_load.max(f64::MIN_POSITIVE);
    let pct: Vec<f64> = (0..n)
        .filter(|&v| free[v])
        .map(|v| 100.0 * residuals[v].length() / unit)
        .collect();
    let sigma = sigma.kn_per_m2();
    let (equilibrium_max_pct, equilibrium_mean_pct) =
        nervi_core::mesh::max_and_mean(pct.iter().copied()).unwrap_or((0.0, 0.0));
    EquilibriumOutputs {
        force_densities: w.to_vec(),
        volume_m3: axial
            .iter()
            .zip(&lengths)
            .map(|(f, l)| f.abs() * l)
            .sum::<f64>()
            / sigma,
        maxwell_bound_m3: (load_work + reaction_work).abs() / sigma,
        max_compression_kn: axial.iter().copied().fold(0.0, f64::max),
        max_tension_kn: axial.iter().map(|f| -f).fold(0.0, f64::max),
        lengths,
        axial_forces: axial,
        total_load_kn: vertex_loads.iter().sum(),
        loads: vertex_loads,
        residuals,
        reactions,
        stress: tensor
            .iter()
            .map(|t| StressEstimate::from_tensor(t[0], t[1], t[2]))
            .collect(),
        free,
        free_vertices,
        mean_vertex_load_kn: mean_load,
        equilibrium_mean_pct,
        equilibrium_max_pct,
    }
}

/// The force densities of `entity` after its last step, clipped to the sign its mode allows
/// (see [`crate::effective_force_densities`]); `None` before its first step.
pub fn force_densities(world: &World, entity: Entity) -> Option<Vec<f64>> {
    let w = &world.get::<ForceDensities>(entity)?.0;
    let mode = world
        .get::<Equilibrium>(entity)
        .map_or(EquilibriumMode::Any, |e| e.mode);
    Some(mode.clip(w))
}

/// The projected stress tensor estimate per vertex (thesis eq. 4.4), refreshed with the
/// outputs: what the alignment plugin and the viewer's crosses read.
#[derive(Component, Debug, Clone, PartialEq, Default)]
pub struct StressTensors(pub Vec<StressEstimate>);

/// [`analyse`] of `entity`'s current positions and solver force densities.
pub fn outputs(world: &World, entity: Entity) -> Option<EquilibriumOutputs> {
    let w = force_densities(world, entity)?;
    let e = world.get_entity(entity).ok()?;
    let (mesh, p) = (e.get::<PolyMesh>()?, e.get::<Positions>()?);
    if w.len() != mesh.n_edges() || p.0.len() != mesh.n_vertices() {
        return None; // topology changed since the last step
    }
    let sigma = e.get::<AllowableStress>().copied().unwrap_or_default();
    Some(analyse(mesh, &p.0, e.get(), e.get(), &w, sigma))
}

/// Computes [`outputs`] and stores them in `entity`; false when there is nothing to compute.
pub fn refresh_outputs(world: &mut World, entity: Entity) -> bool {
    match outputs(world, entity) {
        Some(o) => {
            let stress = StressTensors(o.stress.clone());
            world.entity_mut(entity).insert((o, stress));
            true
        }
        None => false,
    }
}

/// Designs whose equilibrium outputs are out of date.
type StaleOutputs = (
    With<Equilibrium>,
    Or<(Changed<Positions>, Changed<ForceDensities>)>,
);

/// `PostUpdate` system: refreshes [`EquilibriumOutputs`] and [`StressTensors`] of every design
/// with [`Equilibrium`] whose positions or force densities changed since it last ran.
pub fn update_equilibrium_outputs(
    world: &mut World,
    changed: &mut QueryState<Entity, StaleOutputs>,
) {
    let designs: Vec<Entity> = changed.iter(world).collect();
    for e in designs {
        refresh_outputs(world, e);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn principal_values_and_directions_of_a_rotated_tensor() {
        // diag(5, 2) rotated by 30°: principal 5 along (cos 30°, sin 30°).
        let (c, s) = (30f64.to_radians().cos(), 30f64.to_radians().sin());
        let (l1, l2) = (5.0, 2.0);
        let xx = l1 * c * c + l2 * s * s;
        let yy = l1 * s * s + l2 * c * c;
        let xy = (l1 - l2) * c * s;
        let t = StressEstimate::from_tensor(xx, yy, xy);
        assert!((t.principal[0] - 5.0).abs() < 1e-12 && (t.principal[1] - 2.0).abs() < 1e-12);
        assert!(
            (t.directions[0] - DVec2::new(c, s)).length() < 1e-12,
            "{t:?}"
        );
        assert!(t.directions[0].dot(t.directions[1]).abs() < 1e-15);
    }

    #[test]
    fn allowable_stress_of_s235() {
        let s = AllowableStress::default();
        assert!((s.kn_per_m2() - 235e3 / 1.1).abs() < 1e-9);
    }
}
