//! Steps 3 and 4 (thesis §5.4.3): the truss along the i-principal directions of the Airy
//! potential, then its post-optimization into exact equilibrium with the given forces.
//!
//! Step 3 remeshes the polygon along the eigenvectors of Ĥ (`nervi_remesh`, the stress's
//! principal directions up to the quarter turn a cross field ignores); the remesh's edges are
//! the members. Step 4 runs the guided-projection solver on [`TrussEquilibrium`] (in-plane
//! nodal equilibrium, bilinear in positions and force densities, hard) and [`TrussVolume`]
//! (Σ|qₑ|ℓₑ² by IRLS, soft), with the loaded polygon corners held and the other boundary
//! nodes gliding along the polygon.

use super::airy::{AirySolution, first_eigenvector};
use super::case::{MichellCase, MichellError};
use super::domain::Domain;
use bevy_ecs::prelude::*;
use glam::{DVec2, DVec3};
use nervi_core::mesh::{MeshData, PolyMesh};
use nervi_core::prelude::*;
use nervi_core::solver::entries::difference;
use std::sync::Mutex;

pub const FORCE_DENSITIES: &str = "truss_force_densities";

/// Largest nodal residual (% of the mean load) of a truss called in equilibrium. The
/// post-optimization ends far below it (10⁻⁹ % on the bundled cases) unless its topology
/// admits no exact equilibrium (one case ended at 10⁻⁵ % with a faster Step 2 schedule).
pub const EQUILIBRIUM_TOLERANCE_PCT: f64 = 1e-3;

/// Steps of Step 4's first phase (volume and equilibrium): on the bundled cases it is still
/// gaining at 100 (the diamond at member length 0.15: +5.0 % after 100, +2.3 % after 300).
pub const VOLUME_STEPS: usize = 300;

/// Rounds of `steps` equilibrium-only steps at most in Step 4's second phase.
pub const EQUILIBRIUM_ROUNDS: usize = 5;

/// Largest distance of a node outside the polygon after Step 4, relative to its diameter.
pub const DOMAIN_TOLERANCE: f64 = 1e-6;

/// Weight of [`TrussVolume`] in Step 4's first phase.
pub const VOLUME_WEIGHT: f64 = 0.5;

/// A planar truss: the members are the mesh's edges.
#[derive(Debug, Clone)]
pub struct Truss {
    pub data: MeshData,
    /// External force per node (in the plane).
    pub loads: Vec<DVec2>,
    /// Nodes held in place (the polygon's corners).
    pub held: Vec<bool>,
    /// Force density per member (force / length, positive in tension).
    pub force_density: Vec<f64>,
    /// What the lattice followed.
    pub along: TrussField,
}

/// The field a truss's lattice was laid along.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TrussField {
    /// The principal stress directions of the Airy potential.
    PrincipalStress,
    /// The polygon's sides: the potential gave no direction anywhere inside.
    Boundary,
}

impl Truss {
    pub fn member_forces(&self) -> Vec<f64> {
        let m = &self.data.mesh;
        (0..m.n_edges())
            .map(|e| self.force_density[e] * m.edge_length(&self.data.positions, e))
            .collect()
    }

    /// Σ|fₑ|ℓₑ/σ.
    pub fn volume(&self, sigma: f64) -> f64 {
        member_volumes(&self.data.mesh, &self.data.positions, &self.force_density)
            .map(f64::abs)
            .sum::<f64>()
            / sigma
    }

    /// Σ fₑℓₑ/σ (tension minus compression; Maxwell: Σ F·x/σ in equilibrium).
    pub fn signed_volume(&self, sigma: f64) -> f64 {
        member_volumes(&self.data.mesh, &self.data.positions, &self.force_density).sum::<f64>()
            / sigma
    }

    /// Out-of-balance force per node: Σⱼ qᵢⱼ(xⱼ − xᵢ) + Fᵢ.
    pub fn residuals(&self) -> Vec<DVec2> {
        residuals(
            &self.data.mesh,
            &self.data.positions,
            &self.force_density,
            &self.loads,
        )
    }

    /// Ok when every nodal residual is below [`EQUILIBRIUM_TOLERANCE_PCT`] of the mean load:
    /// only then is [`Truss::volume`] a truss's volume for these forces.
    pub fn check_equilibrium(&self) -> Result<(), String> {
        let r = self.max_residual_pct();
        if r <= EQUILIBRIUM_TOLERANCE_PCT {
            Ok(())
        } else {
            Err(format!(
                "the truss is not in equilibrium: largest nodal residual {r:.3e} % of the mean load"
            ))
        }
    }

    /// Largest nodal residual over the mean |F| of the loaded nodes (%).
    pub fn max_residual_pct(&self) -> f64 {
        max_residual_pct(
            &self.data.mesh,
            &self.data.positions,
            &self.force_density,
            &self.loads,
        )
    }
}

/// Signed fₑℓₑ = qₑℓₑ² per member (positive in tension).
fn member_volumes<'a>(
    m: &'a PolyMesh,
    p: &'a [DVec3],
    q: &'a [f64],
) -> impl Iterator<Item = f64> + 'a {
    (0..m.n_edges()).map(move |e| q[e] * m.edge_length(p, e).powi(2))
}

/// Mean |F| over the loaded nodes: the scale of the equilibrium rows and residuals.
fn mean_loaded(loads: &[DVec2]) -> f64 {
    let loaded: Vec<f64> = loads
        .iter()
        .map(|f| f.length())
        .filter(|&f| f > 0.0)
        .collect();
    (loaded.iter().sum::<f64>() / loaded.len().max(1) as f64).max(f64::MIN_POSITIVE)
}

/// Largest nodal residual over [`mean_loaded`] (%).
fn max_residual_pct(m: &PolyMesh, p: &[DVec3], q: &[f64], loads: &[DVec2]) -> f64 {
    let max = residuals(m, p, q, loads)
        .iter()
        .map(|r| r.length())
        .fold(0.0, f64::max);
    100.0 * max / mean_loaded(loads)
}

fn residuals(m: &PolyMesh, p: &[DVec3], q: &[f64], loads: &[DVec2]) -> Vec<DVec2> {
    (0..m.n_vertices())
        .map(|i| {
            let mut r = loads[i];
            for h in m.vertex_outgoing(i) {
                let (j, e) = (m.he_target(h), m.he_edge(h));
                r += q[e] * (p[j] - p[i]).truncate();
            }
            r
        })
        .collect()
}

/// Step 3: the remesh along the Airy potential's principal directions, with the forces moved
/// onto the truss nodes at the polygon's vertices.
pub fn extract(
    case: &MichellCase,
    domain: &Domain,
    airy: &AirySolution,
) -> Result<Truss, MichellError> {
    let err = |m: String| MichellError::Step {
        step: 3,
        message: m,
    };
    let guide = nervi_remesh::Guide::Principal {
        directions: airy
            .hessian
            .iter()
            .map(|&h| first_eigenvector(h).extend(0.0))
            .collect(),
        principal: airy
            .hessian
            .iter()
            .map(|&h| {
                let (a, b) = super::airy::eigenvalues(h);
                [a, b]
            })
            .collect(),
    };
    // A free boundary: the optimum's members meet the polygon at any angle (the sides of
    // the square-shear case carry nothing), so the lattice must not turn to the sides.
    let mut settings = nervi_remesh::RemeshSettings::new(case.edge);
    settings.boundary_band = nervi_remesh::BoundaryBand::Free;
    // The forces act at the polygon's vertices: they must be nodes, straight angle or not.
    settings.corners = domain
        .corner
        .iter()
        .enumerate()
        .filter_map(|(v, c)| c.map(|_| v))
        .collect();
    // Where the stress has no direction anywhere (a pure-compression ring: the optimum is the
    // polygon itself), the lattice follows the boundary instead; the report says so.
    let (r, along) = match nervi_remesh::remesh(&domain.data, &guide, &[], &settings) {
        Ok(r) => (r, TrussField::PrincipalStress),
        Err(nervi_remesh::RemeshError::DegenerateField(_)) => {
            settings.boundary_band = nervi_remesh::BoundaryBand::Width(1.0);
            let r = nervi_remesh::remesh(&domain.data, &guide, &[], &settings)
                .map_err(|e| err(e.to_string()))?;
            (r, TrussField::Boundary)
        }
        Err(e) => return Err(err(e.to_string())),
    };
    let data = r.data;
    let tol = 1e-6 * case.diameter();
    let mut loads = vec![DVec2::ZERO; data.positions.len()];
    let mut held = vec![false; data.positions.len()];
    for (j, &c) in case.polygon.iter().enumerate() {
        let (v, d) = data
            .positions
            .iter()
            .enumerate()
            .map(|(v, p)| (v, DVec2::new(p.x, p.y).distance(c)))
            .fold((0, f64::INFINITY), |a, b| if b.1 < a.1 { b } else { a });
        if d > tol {
            return Err(err(format!(
                "polygon vertex {} ({}, {}) is not a node of the truss (nearest {d:.3e} away)",
                j + 1,
                c.x,
                c.y
            )));
        }
        loads[v] += case.forces[j];
        held[v] = true;
    }
    let ne = data.mesh.n_edges();
    Ok(Truss {
        data,
        loads,
        held,
        force_density: vec![0.0; ne],
        along,
    })
}

/// The in-plane loads of a truss design (per vertex), read by [`TrussEquilibrium`].
#[derive(Component, Debug, Clone, PartialEq, Default)]
pub struct PlaneLoads(pub Vec<DVec2>);

/// [`mean_loaded`] of the design's plane loads (1 without any).
fn mean_load(design: &DesignRef) -> f64 {
    design
        .get::<PlaneLoads>()
        .map_or(1.0, |l| mean_loaded(&l.0))
}

/// Nodal equilibrium of a planar truss under in-plane loads (no supports: the loads balance
/// each other), two rows per node: (Σⱼ qᵢⱼ(xⱼ − xᵢ) + Fᵢ)/F̄; every node's height held at 0.
#[derive(Component, Debug, Clone, PartialEq)]
pub struct TrussEquilibrium {
    pub weight: f64,
}

impl Default for TrussEquilibrium {
    fn default() -> Self {
        Self { weight: 1.0 }
    }
}

impl Constraint for TrussEquilibrium {
    const NAME: &'static str = "truss_equilibrium";
    const DESCRIPTION: &'static str =
        "planar truss equilibrium under in-plane loads (Michell trusses, thesis §5.4)";
    const METRICS: &'static [&'static str] = &["truss_residual_max_pct", "truss_volume"];
    const HARD: bool = true;

    fn weight(&self) -> f64 {
        self.weight
    }

    fn set_weight(&mut self, weight: f64) {
        self.weight = weight;
    }

    fn variables(&self, design: &DesignRef, layout: &mut LayoutBuilder) {
        let q = mean_load(design) / design.length_scale;
        layout.add(FORCE_DENSITIES, design.mesh.n_edges(), 1, q);
    }

    fn check(&self, design: &DesignRef, _layout: &Layout) -> Result<(), String> {
        match design.get::<PlaneLoads>() {
            Some(l) if l.0.len() == design.mesh.n_vertices() => Ok(()),
            Some(l) => Err(format!(
                "{} plane loads for {} vertices",
                l.0.len(),
                design.mesh.n_vertices()
            )),
            None => Err(
                "needs in-plane loads (PlaneLoads), which only `nervi michell` gives a design"
                    .into(),
            ),
        }
    }

    fn held(&self, design: &DesignRef, layout: &Layout, out: &mut Vec<(usize, f64)>) {
        let b = layout.positions();
        for v in 0..design.mesh.n_vertices() {
            out.push((b.col(v, 2), 0.0));
        }
    }

    fn rows(&self, design: &DesignRef, x: &Vars, out: &mut Rows) {
        let m = design.mesh;
        let loads = &design.get::<PlaneLoads>().expect("checked").0;
        let inv_f = 1.0 / mean_load(design);
        let qb = x.block(FORCE_DENSITIES);
        let p = x.positions();
        out.par_fill(m.n_vertices(), |i, out| {
            let ci = x.position_cols(i);
            for k in 0..2 {
                let mut entries = Vec::new();
                let mut r = loads[i][k];
                let mut sum_q = 0.0;
                for h in m.vertex_outgoing(i) {
                    let (j, e) = (m.he_target(h), m.he_edge(h));
                    let q = x.x[qb.col(e, 0)];
                    let d = p[j][k] - p[i][k];
                    r += q * d;
                    sum_q += q;
                    entries.push((qb.col(e, 0), d * inv_f));
                    entries.push((x.position_cols(j)[k], q * inv_f));
                }
                entries.push((ci[k], -sum_q * inv_f));
                out.push(&entries, r * inv_f);
            }
        });
    }

    fn metrics(&self, design: &DesignRef, x: &Vars, out: &mut Metrics) {
        let Some(loads) = design.get::<PlaneLoads>() else {
            return;
        };
        let q = &x.x[x.block(FORCE_DENSITIES).range()];
        let p = x.positions();
        let m = design.mesh;
        out.push(
            Self::NAME,
            "truss_residual_max_pct",
            "max nodal residual / mean load",
            max_residual_pct(m, &p, q, &loads.0),
            "%",
        );
        let v: f64 = member_volumes(m, &p, q).map(f64::abs).sum();
        out.push(Self::NAME, "truss_volume", "Σ|f|ℓ (σ = 1)", v, "");
    }
}

/// Keeps a planar truss's interior nodes inside its design domain (the Michell polygon): a
/// one-sided row (n·(x − c))/L per node, c the closest point of the polygon's boundary and n the unit
/// direction from c to x, active only while x is outside (zero coefficients inside, so the
/// pattern stays). Without it the volume term moves nodes out of a non-convex domain (an
/// L-shaped cantilever came out 16 % below its domain's optimum, outside it).
#[derive(Component, Debug, Clone, PartialEq, Default)]
pub struct TrussDomain {
    pub weight: f64,
    pub polygon: Vec<DVec2>,
}

impl TrussDomain {
    pub fn new(polygon: Vec<DVec2>) -> Self {
        Self {
            weight: 1.0,
            polygon,
        }
    }

    fn segments(&self) -> Vec<[DVec2; 2]> {
        let n = self.polygon.len();
        (0..n)
            .map(|i| [self.polygon[i], self.polygon[(i + 1) % n]])
            .collect()
    }

    /// Distance outside the polygon (0 inside) and the unit direction away from it.
    fn outside(&self, segs: &[[DVec2; 2]], q: DVec2) -> (f64, DVec2) {
        if self.polygon.len() < 3 || nervi_core::mesh::polygon::contains(&self.polygon, q) {
            return (0.0, DVec2::ZERO);
        }
        // The side's own outward normal (the polygon is counter-clockwise, `normal` points
        // inside), not (q − c)/|q − c|: for a node on a side, outside by round-off, that
        // direction is round-off too, and its hard row held the node along the side (pure
        // bending stalled at 6.9·10⁻³ % residual when a 2×2 eigen solver rounded differently).
        match nervi_geometry::gliding::closest_on_segments(segs, q) {
            Some(f) if f.distance > 0.0 => (f.distance, -f.normal),
            _ => (0.0, DVec2::ZERO),
        }
    }
}

impl Constraint for TrussDomain {
    const NAME: &'static str = "truss_domain";
    const DESCRIPTION: &'static str =
        "planar truss nodes kept inside the design domain (Michell polygon), one-sided";
    const METRICS: &'static [&'static str] = &["truss_outside_max"];
    const HARD: bool = true;

    fn weight(&self) -> f64 {
        self.weight
    }

    fn set_weight(&mut self, weight: f64) {
        self.weight = weight;
    }

    fn rows(&self, design: &DesignRef, x: &Vars, out: &mut Rows) {
        if self.polygon.len() < 3 {
            return;
        }
        let segs = self.segments();
        let inv_l = 1.0 / design.length_scale;
        let fixed = |v: usize| {
            design
                .supports()
                .is_some_and(|s| s.0.get(v) == Some(&Support::Fixed))
        };
        for v in 0..design.mesh.n_vertices() {
            // Boundary nodes glide along the polygon already; on it, inside and outside
            // would flip with round-off.
            if fixed(v) || design.mesh.is_boundary_vertex(v) {
                continue;
            }
            let c = x.position_cols(v);
            let (d, n) = self.outside(&segs, x.position(v).truncate());
            out.push(&[(c[0], n.x * inv_l), (c[1], n.y * inv_l)], d * inv_l);
        }
    }

    fn metrics(&self, design: &DesignRef, x: &Vars, out: &mut Metrics) {
        if self.polygon.len() < 3 {
            return;
        }
        let segs = self.segments();
        let max = (0..design.mesh.n_vertices())
            .map(|v| self.outside(&segs, x.position(v).truncate()).0)
            .fold(0.0, f64::max);
        out.push(
            Self::NAME,
            "truss_outside_max",
            "largest distance of a node outside the domain",
            max,
            "",
        );
    }
}

/// The truss's volume Σ|qₑ|ℓₑ² as a soft IRLS target: rows qₑℓₑ²/√(|qₑ⁰|ℓₑ⁰² + ε) / F̄L, the
/// weights frozen at the start of each step (eq. 5.16's reweighting), the row itself bilinear
/// in the force density and the positions.
#[derive(Component, Debug)]
pub struct TrussVolume {
    pub weight: f64,
    weights: Mutex<Vec<f64>>,
}

impl Default for TrussVolume {
    fn default() -> Self {
        Self::new(VOLUME_WEIGHT)
    }
}

impl TrussVolume {
    pub fn new(weight: f64) -> Self {
        Self {
            weight,
            weights: Mutex::new(Vec::new()),
        }
    }
}

impl Clone for TrussVolume {
    fn clone(&self) -> Self {
        Self::new(self.weight)
    }
}

impl PartialEq for TrussVolume {
    fn eq(&self, other: &Self) -> bool {
        self.weight == other.weight
    }
}

impl Constraint for TrussVolume {
    const NAME: &'static str = "truss_volume";
    const DEFAULT_WEIGHT: f64 = VOLUME_WEIGHT;
    const DESCRIPTION: &'static str = "volume Σ|f|ℓ of a planar truss, by IRLS (thesis eq. 5.16)";

    fn weight(&self) -> f64 {
        self.weight
    }

    fn set_weight(&mut self, weight: f64) {
        self.weight = weight;
    }

    fn variables(&self, design: &DesignRef, layout: &mut LayoutBuilder) {
        // Alone (the finite-difference test) it declares the force densities itself.
        if layout.block(FORCE_DENSITIES).is_none() {
            let q = mean_load(design) / design.length_scale;
            layout.add(FORCE_DENSITIES, design.mesh.n_edges(), 1, q);
        }
    }

    fn check(&self, _design: &DesignRef, layout: &Layout) -> Result<(), String> {
        match layout.block(FORCE_DENSITIES) {
            Some(_) => Ok(()),
            None => Err(format!(
                "needs `{}` on the same design",
                TrussEquilibrium::NAME
            )),
        }
    }

    fn begin_step(&self, design: &DesignRef, x: &Vars) -> bool {
        let m = design.mesh;
        let q = &x.x[x.block(FORCE_DENSITIES).range()];
        let p = x.positions();
        let scale = mean_load(design) * design.length_scale;
        let f: Vec<f64> = (0..m.n_edges())
            .map(|e| q[e].abs() * m.edge_length(&p, e).powi(2) / scale)
            .collect();
        let mean = f.iter().sum::<f64>() / f.len().max(1) as f64;
        let eps = 1e-3 * mean.max(1e-6);
        *self.weights.lock().unwrap_or_else(|e| e.into_inner()) =
            f.iter().map(|f| 1.0 / (f + eps).sqrt()).collect();
        true
    }

    fn rows(&self, design: &DesignRef, x: &Vars, out: &mut Rows) {
        let m = design.mesh;
        let weights = self.weights.lock().unwrap_or_else(|e| e.into_inner());
        // Before the first `begin_step`: unit weights (the rows' shape is the same).
        let weight = |e: usize| {
            if weights.len() == m.n_edges() {
                weights[e]
            } else {
                1.0
            }
        };
        let qb = x.block(FORCE_DENSITIES);
        let p = x.positions();
        let inv = 1.0 / (mean_load(design) * design.length_scale);
        for e in 0..m.n_edges() {
            let [a, b] = m.edge(e);
            let d = p[b] - p[a];
            let q = x.x[qb.col(e, 0)];
            let c = weight(e) * inv;
            // c·qₑ|x_b − x_a|²: the volume also moves the nodes (shorter, straighter paths).
            let (ca, cb) = (x.position_cols(a), x.position_cols(b));
            let mut entries = vec![(qb.col(e, 0), c * d.length_squared())];
            entries.extend(difference(cb, ca, 2.0 * c * q * d));
            out.push(&entries, c * q * d.length_squared());
        }
    }
}

/// Step 4: [`VOLUME_STEPS`] of volume and equilibrium, then equilibrium alone in rounds of
/// `steps` until the residual is below [`EQUILIBRIUM_TOLERANCE_PCT`]; returns the truss with
/// the solver's positions and force densities, or an error if equilibrium is not reached.
pub fn post_optimize(
    truss: &Truss,
    polygon: &[DVec2],
    steps: usize,
) -> Result<Truss, MichellError> {
    let err = |m: String| MichellError::Step {
        step: 4,
        message: m,
    };
    let mut app = crate::solver_app();
    let world = app.world_mut();
    let e = spawn_design(world, "truss", truss.data.clone());
    let m = &truss.data.mesh;
    let supports = Supports(
        (0..m.n_vertices())
            .map(|v| {
                if truss.held[v] {
                    Support::Fixed
                } else if m.is_boundary_vertex(v) {
                    Support::Gliding { z_fixed: true }
                } else {
                    Support::Free
                }
            })
            .collect(),
    );
    world.entity_mut(e).insert((
        supports,
        PlaneLoads(truss.loads.clone()),
        TrussEquilibrium::default(),
        TrussVolume::default(),
        TrussDomain::new(polygon.to_vec()),
        nervi_geometry::FixedVertices::default(),
        nervi_geometry::Gliding::default(),
    ));
    // The volume trades against equilibrium while it finds the load paths; then it steps
    // aside and the equilibrium is made exact (a truss off equilibrium can weigh less than
    // the optimum, which means nothing).
    nervi_core::solver::solve(world, e, VOLUME_STEPS, |_, _| {}).map_err(|e| err(e.to_string()))?;
    world
        .entity_mut(e)
        .get_mut::<TrussVolume>()
        .expect("inserted")
        .weight = 0.0;
    let residual = |world: &World| {
        world
            .get::<Metrics>(e)
            .and_then(|m| m.get("truss_residual_max_pct"))
            .unwrap_or(f64::INFINITY)
    };
    for _ in 0..EQUILIBRIUM_ROUNDS {
        nervi_core::solver::solve(world, e, steps, |_, _| {}).map_err(|e| err(e.to_string()))?;
        if residual(world) <= EQUILIBRIUM_TOLERANCE_PCT {
            break;
        }
    }
    let positions = world.get::<Positions>(e).expect("spawned").0.clone();
    let q = world
        .get::<Unknowns>(e)
        .and_then(|u| u.block(FORCE_DENSITIES).map(<[f64]>::to_vec))
        .ok_or_else(|| err("the solver kept no force densities".into()))?;
    let data = MeshData {
        mesh: truss.data.mesh.clone(),
        positions,
    };
    let t = Truss {
        data,
        loads: truss.loads.clone(),
        held: truss.held.clone(),
        force_density: q,
        along: truss.along,
    };
    let domain = TrussDomain::new(polygon.to_vec());
    let segs = domain.segments();
    let outside = (0..t.data.positions.len())
        .map(|v| domain.outside(&segs, t.data.positions[v].truncate()).0)
        .fold(0.0, f64::max);
    if outside > DOMAIN_TOLERANCE * nervi_core::mesh::polygon::diameter(polygon) {
        return Err(err(format!(
            "a node ended {outside:.3e} outside the polygon"
        )));
    }
    t.check_equilibrium().map_err(err)?;
    Ok(t)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nervi_core::mesh::primitives::quad_grid;
    use nervi_core::solver::fd::{FdOptions, check_constraint};

    /// A 4 × 4 planar grid of 2 m with pulls at two corners, pushes at the other two, and
    /// random force densities (the check perturbs every unknown).
    fn app_with_truss(domain: Vec<DVec2>) -> (bevy_app::App, Entity) {
        let d = quad_grid(4, 4, 2.0, 2.0);
        let n = d.positions.len();
        let mut loads = vec![DVec2::ZERO; n];
        loads[0] = DVec2::new(-1.0, -1.0);
        loads[n - 1] = DVec2::new(1.0, 1.0);
        loads[4] = DVec2::new(1.0, -1.0);
        loads[n - 5] = DVec2::new(-1.0, 1.0);
        let mut app = crate::solver_app();
        let e = spawn_design(app.world_mut(), "truss", d);
        app.world_mut().entity_mut(e).insert((
            PlaneLoads(loads),
            TrussEquilibrium::default(),
            TrussVolume::default(),
            TrussDomain::new(domain),
        ));
        (app, e)
    }

    #[test]
    fn truss_jacobians_match_finite_differences() {
        // The domain is a smaller square: the grid's interior nodes at (±0.5, ±0.5) and
        // (±0.5, 0) lie 0.1 m outside it, so the one-sided rows are active there.
        let domain = vec![
            DVec2::new(-0.4, -0.4),
            DVec2::new(0.4, -0.4),
            DVec2::new(0.4, 0.4),
            DVec2::new(-0.4, 0.4),
        ];
        let (app, e) = app_with_truss(domain);
        let opts = FdOptions {
            perturbation: 0.3,
            ..FdOptions::default()
        };
        let eq = check_constraint::<TrussEquilibrium>(app.world(), e, opts);
        eq.assert_ok(1e-6);
        assert!(eq.max_residual > 0.1, "{eq:?}");
        let vol = check_constraint::<TrussVolume>(app.world(), e, opts);
        vol.assert_ok(1e-6);
        assert!(vol.max_residual > 0.0, "{vol:?}");
        let dom = check_constraint::<TrussDomain>(app.world(), e, opts);
        dom.assert_ok(1e-6);
        // 0.1 m outside over the 0.5 m mean edge.
        assert!(dom.max_residual > 0.1, "{dom:?}");
    }

    #[test]
    fn a_node_outside_by_round_off_is_pushed_along_the_side_normal() {
        let d = TrussDomain::new(vec![
            DVec2::new(-0.4, -0.4),
            DVec2::new(0.4, -0.4),
            DVec2::new(0.4, 0.4),
            DVec2::new(-0.4, 0.4),
        ]);
        let segs = d.segments();
        let (dist, n) = d.outside(&segs, DVec2::new(0.4 + 1e-15, 0.1));
        assert!(dist > 0.0 && dist < 1e-14, "{dist}");
        assert!((n - DVec2::X).length() < 1e-12, "{n}");
        // A slanted side: (q − c)/|q − c| came out up to 27° off the normal at 10⁻¹⁵ outside.
        let t = TrussDomain::new(vec![
            DVec2::ZERO,
            DVec2::new(3.0, 1.0),
            DVec2::new(0.0, 2.0),
        ]);
        let slanted = t.segments();
        let normal = DVec2::new(1.0, -3.0).normalize();
        for k in 1..200 {
            let q = DVec2::new(3.0, 1.0) * (k as f64 / 200.0) + 1e-15 * normal;
            let (dist, n) = t.outside(&slanted, q);
            if dist > 0.0 {
                assert!((n - normal).length() < 1e-12, "at {k}: {n}");
            }
        }
        // Past a corner: along the diagonal from it.
        let (dist, n) = d.outside(&segs, DVec2::new(0.5, 0.5));
        assert!((dist - 0.1 * 2f64.sqrt()).abs() < 1e-12);
        assert!((n - DVec2::ONE.normalize()).length() < 1e-12, "{n}");
    }

    #[test]
    fn truss_equilibrium_is_refused_without_plane_loads() {
        let mut app = crate::solver_app();
        let e = spawn_design(app.world_mut(), "truss", quad_grid(2, 2, 1.0, 1.0));
        app.world_mut()
            .entity_mut(e)
            .insert(TrussEquilibrium::default());
        let err = nervi_core::solver::solve(app.world_mut(), e, 1, |_, _| {}).unwrap_err();
        assert!(err.to_string().contains("in-plane loads"), "{err}");
    }
}
