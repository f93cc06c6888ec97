//! Nodal equilibrium of a gridshell truss under vertical loads (thesis §3.1.2, eq. 3.1):
//! at every unsupported vertex i, Σⱼ wᵢⱼ(vᵢ − vⱼ) + pᵢ = 0 with pᵢ = (0, 0, −loadᵢ).
//!
//! Sign: the bar ij pushes vertex i with wᵢⱼ(vᵢ − vⱼ), so w > 0 is compression, and a dome
//! under gravity (vᵢ above its neighbours) balances with w > 0.
//!
//! Unknowns: `force_densities` w per edge (kN/m), scaled by the design's force level (see
//! `init.rs`), started by a regularized least-squares fit. The load follows the shape: its
//! self-weight part (member lengths) and area part (face areas) are functions of the positions,
//! differentiated exactly in the vertical rows ([`LoadModel::vertex_load_gradient`]).
//!
//! Why not auxiliary length and area unknowns (l² = |vᵢ − vⱼ|², A² = |a|², which keep every
//! equation quadratic, as DESIGN §4 first proposed): they were 60 % of the unknowns of a
//! 100×100 gridshell, and they let the solver trade the load against the equilibrium — with the
//! positions frozen, a step shrank l and A instead of finding the forces and crossed zero, where
//! the |l| that kept the load's sign made the merit jump. Differentiated directly, the load
//! cannot be traded, the rows gain only the diagonal vertices of the faces around a vertex, and
//! the step control absorbs the non-quadratic terms (lengths and areas are smooth away from 0).
//!
//! Compression-only (w ≥ 0) and tension-only (w ≤ 0) add, per edge with a free end, the hinge
//! row K·min(±w, 0)/W₀ = 0: linear where the sign is wrong, zero with zero slope where it is
//! right, so feasible designs converge as without it. (The classic w = ±μ² with an auxiliary μ
//! was tried and dropped: where the bound is active its gradient 2μ vanishes, Gauss–Newton on
//! μ² = −c² jumps chaotically, and a step from μ ≈ 0 overshoots by t/2μ; damping μ through its
//! block scale cured that, but the perturbed test dome then missed 2 % planarity after 25 steps
//! instead of meeting both criteria in 16.) The
//! reported force densities are clipped to the allowed sign (see
//! [`effective_force_densities`]), so the promise holds exactly and what the bound leaves
//! unbalanced shows in the equilibrium residual.
//!
//! Rows are dimensionless: equilibrium divided by P̄, the mean |load| over the free vertices of
//! the initial shape (1 kN without load); sign rows by W₀ = P̄/L. Edges between two supported
//! vertices appear in no equation: their w stays 0.

use crate::init;
use crate::loads::{LoadModel, is_free};
use crate::outputs::{AllowableStress, analyse};
use bevy_ecs::prelude::*;
use nervi_core::mesh::DVec3;
use nervi_core::prelude::*;
use nervi_core::solver::{Block, BlockKey, BlockValues, TopologyCache};
use std::cell::RefCell;

pub const FORCE_DENSITIES: &str = "force_densities";

/// The solver's force densities (kN/m, + compression), one per edge, mirrored from the block
/// after every step; read them with the sign clip of [`effective_force_densities`].
#[derive(Component, Debug, Clone, PartialEq, Default)]
pub struct ForceDensities(pub Vec<f64>);

impl BlockValues for ForceDensities {
    fn from_block(values: &[f64], _dim: usize) -> Self {
        Self(values.to_vec())
    }
}

/// The force-density block and its component.
pub const FORCE_DENSITIES_BLOCK: BlockKey<ForceDensities> = BlockKey::new(FORCE_DENSITIES);

/// Which signs the force densities may take.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum EquilibriumMode {
    #[default]
    Any,
    /// w ≥ 0 (a masonry-like shell, no member in tension).
    Compression,
    /// w ≤ 0 (a cable net).
    Tension,
}

impl EquilibriumMode {
    pub fn parse(s: &str) -> Option<Self> {
        Some(match s {
            "any" => Self::Any,
            "compression" => Self::Compression,
            "tension" => Self::Tension,
            _ => return None,
        })
    }

    /// +1 for compression-only, −1 for tension-only, `None` for any sign.
    pub fn sign(self) -> Option<f64> {
        match self {
            Self::Any => None,
            Self::Compression => Some(1.0),
            Self::Tension => Some(-1.0),
        }
    }

    /// Force densities with the sign this mode forbids clipped to 0 (what is reported).
    pub fn clip(self, w: &[f64]) -> Vec<f64> {
        match self.sign() {
            Some(sign) => w.iter().map(|&w| sign * (sign * w).max(0.0)).collect(),
            None => w.to_vec(),
        }
    }
}

/// Axial-force equilibrium at the unsupported vertices (see module docs).
#[derive(Component, Debug, Clone, PartialEq)]
pub struct Equilibrium {
    pub weight: f64,
    pub mode: EquilibriumMode,
    /// The initial force-density fit of the last layout (its scale, values and residual).
    pub initial_fit: TopologyCache<init::InitialFit>,
}

impl Default for Equilibrium {
    fn default() -> Self {
        Self {
            weight: 1.0,
            mode: EquilibriumMode::Any,
            initial_fit: TopologyCache::default(),
        }
    }
}

impl Equilibrium {
    pub fn new(weight: f64, mode: EquilibriumMode) -> Self {
        Self {
            weight,
            mode,
            ..Default::default()
        }
    }

    /// The initial fit of the current layout (made by `variables`; made here if that did not
    /// run, e.g. in a finite-difference check).
    fn fit(&self, design: &DesignRef) -> std::sync::Arc<init::InitialFit> {
        if let Some(fit) = self.initial_fit.peek(design.mesh) {
            return fit;
        }
        let model = LoadModel::new(design.loads(), design.mesh.n_vertices());
        let fit = init::fit(design, &model, EquilibriumScales::of(design, &model));
        self.initial_fit.replace(design.mesh, fit);
        self.initial_fit.peek(design.mesh).expect("just stored")
    }
}

/// Lengths and loads that make the rows dimensionless (see module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EquilibriumScales {
    /// L, m.
    pub length: f64,
    /// P̄, kN.
    pub load: f64,
    /// W₀ = P̄/L, kN/m: the force density whose bar force balances a mean load over an edge.
    pub force_density: f64,
}

impl EquilibriumScales {
    pub fn of(design: &DesignRef, model: &LoadModel) -> Self {
        let s = design.supports();
        let load = model.mean_load(design.mesh, design.initial, |v| is_free(s, v));
        let load = if load.is_finite() && load > 0.0 {
            load
        } else {
            1.0
        };
        Self {
            length: design.length_scale,
            load,
            force_density: load / design.length_scale,
        }
    }
}

/// The force densities of unknowns `x` (the `force_densities` block), clipped to the sign
/// the mode allows (see the module docs). `None` without the block.
pub fn effective_force_densities(
    mode: EquilibriumMode,
    layout: &Layout,
    x: &[f64],
) -> Option<Vec<f64>> {
    Some(mode.clip(&x[layout.block(FORCE_DENSITIES)?.range()]))
}

/// Whether edge `e` has a free end (and so takes part in some equilibrium equation).
fn active(design: &DesignRef, e: usize) -> bool {
    let [a, b] = design.mesh.edge(e);
    let s = design.supports();
    is_free(s, a) || is_free(s, b)
}

/// Factor on the sign bound's hinge rows (see the module docs), like a support's hard weight:
/// where the bound is active, w holds to ~1/10 of what the other rows pull (K = 1 or 3 converge
/// alike on the bundled dome; 10 makes the early steps of a noisy start much rougher).
const BOUND_FACTOR: f64 = 3.0;

/// Row entries of one equation, and per vertex u of a row (∂load/∂vᵤ, the bar coefficient of
/// vᵤ); rows are written by rayon workers, so one per thread.
type Scratch = (
    Vec<(usize, f64)>,
    Vec<(usize, DVec3)>,
    Vec<(usize, (DVec3, f64))>,
);

/// The (gradient, coefficient) slot of vertex `u`, added if absent.
fn coefficient(slots: &mut Vec<(usize, (DVec3, f64))>, u: usize) -> &mut (DVec3, f64) {
    let k = match slots.iter().position(|(v, _)| *v == u) {
        Some(k) => k,
        None => {
            slots.push((u, (DVec3::ZERO, 0.0)));
            slots.len() - 1
        }
    };
    &mut slots[k].1
}

thread_local! {
    static SCRATCH: RefCell<Scratch> = const { RefCell::new((Vec::new(), Vec::new(), Vec::new())) };
}

fn set(x: &mut [f64], b: &Block, i: usize, v: f64) {
    x[b.col(i, 0)] = v;
}

/// `[equilibrium]` in a scene file: the sign mode and the allowable stress.
#[derive(Debug, Clone, Default, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
struct EquilibriumTable {
    /// "any" (default), "compression" or "tension".
    mode: Option<String>,
    /// Member strength for the fully stressed volume, MPa (default 235, steel S235).
    sigma_mpa: Option<f64>,
    /// Safety factor dividing `sigma_mpa` (default 1.1).
    safety_factor: Option<f64>,
}

impl EquilibriumTable {
    fn parse(table: Option<&serde_json::Value>) -> Result<Self, String> {
        nervi_core::solver::parse_scene_table("equilibrium", table)
    }

    fn mode(&self) -> Result<EquilibriumMode, String> {
        match &self.mode {
            None => Ok(EquilibriumMode::Any),
            Some(m) => EquilibriumMode::parse(m).ok_or_else(|| {
                format!("[equilibrium] mode = \"{m}\": expected any, compression or tension")
            }),
        }
    }

    fn stress(&self) -> Result<AllowableStress, String> {
        let mut stress = AllowableStress::default();
        for (key, value, into) in [
            ("sigma_mpa", self.sigma_mpa, &mut stress.sigma_mpa),
            (
                "safety_factor",
                self.safety_factor,
                &mut stress.safety_factor,
            ),
        ] {
            if let Some(v) = value {
                if !(v.is_finite() && v > 0.0) {
                    return Err(format!(
                        "[equilibrium] {key} = {v} must be a positive number"
                    ));
                }
                *into = v;
            }
        }
        Ok(stress)
    }
}

impl Constraint for Equilibrium {
    const NAME: &'static str = "equilibrium";
    const DESCRIPTION: &'static str = "nodal equilibrium of the truss under vertical loads; \
         force densities as unknowns (w > 0 compression)";
    const SCENE_KEYS: &'static [&'static str] = &["mode", "sigma_mpa", "safety_factor"];
    const METRICS: &'static [&'static str] = &[
        "equilibrium_mean_pct",
        "equilibrium_max_pct",
        "equilibrium_initial_fit_pct",
        "mean_vertex_load_kN",
        "total_load_kN",
        "max_compression_kN",
        "max_tension_kN",
        "volume_m3",
        "maxwell_bound_m3",
    ];

    fn weight(&self) -> f64 {
        self.weight
    }

    fn set_weight(&mut self, weight: f64) {
        self.weight = weight;
    }

    fn from_scene(weight: f64, table: Option<&serde_json::Value>) -> Result<Self, String> {
        let t = EquilibriumTable::parse(table)?;
        t.stress()?;
        Ok(Self::new(weight, t.mode()?))
    }

    fn spawn_extras(
        table: Option<&serde_json::Value>,
        entity: &mut EntityWorldMut,
    ) -> Result<(), String> {
        entity.insert(EquilibriumTable::parse(table)?.stress()?);
        Ok(())
    }

    fn scene_table(&self) -> Option<serde_json::Value> {
        let mode = match self.mode {
            EquilibriumMode::Any => "any",
            EquilibriumMode::Compression => "compression",
            EquilibriumMode::Tension => "tension",
        };
        Some(serde_json::json!({ "mode": mode }))
    }

    fn variables(&self, design: &DesignRef, layout: &mut LayoutBuilder) {
        let mesh = design.mesh;
        let model = LoadModel::new(design.loads(), mesh.n_vertices());
        let fit = init::fit(design, &model, EquilibriumScales::of(design, &model));
        layout.add(FORCE_DENSITIES, mesh.n_edges(), 1, fit.scale);
        self.initial_fit.replace(mesh, fit);
    }

    fn initialize(&self, design: &DesignRef, layout: &Layout, x: &mut [f64]) {
        let fit = self.fit(design);
        let wb = layout
            .block(FORCE_DENSITIES)
            .expect("declared in variables");
        for (e, w) in fit.w.iter().enumerate() {
            // Start inside the allowed sign (the hinge then starts inactive).
            let w = match self.mode.sign() {
                Some(sign) if active(design, e) => sign * (sign * w).max(0.0),
                _ => *w,
            };
            set(x, wb, e, w);
        }
    }

    fn rows(&self, design: &DesignRef, x: &Vars, out: &mut Rows) {
        let mesh = design.mesh;
        let model = LoadModel::new(design.loads(), mesh.n_vertices());
        let sc = self.fit(design).scales;
        let supports = design.supports();
        let wb = x.block(FORCE_DENSITIES);
        let inv_p = 1.0 / sc.load;
        let p = x.positions();

        // Nodal equilibrium, 3 rows per free vertex: (Σⱼ wᵢⱼ(vᵢ − vⱼ) − load(v) ẑ)/P̄.
        out.par_fill(mesh.n_vertices(), |i, out| {
            if !is_free(supports, i) {
                return;
            }
            SCRATCH.with_borrow_mut(|(entries, gradient, grad)| {
                let load = model.vertex_load_gradient(mesh, &p, i, gradient);
                grad.clear();
                grad.extend(gradient.iter().map(|&(u, g)| (u, (g, 0.0))));
                // ∂/∂vᵢ and ∂/∂vⱼ of Σⱼ wᵢⱼ(vᵢ − vⱼ) join the load gradient's entries, so that
                // every vertex appears once per row (fewer products in the normal matrix).
                let mut r = -load * DVec3::Z;
                let mut sum_w = 0.0;
                for h in mesh.vertex_outgoing(i) {
                    let (j, e) = (mesh.he_target(h), mesh.he_edge(h));
                    let w = x.x[wb.col(e, 0)];
                    r += w * (p[i] - p[j]);
                    sum_w += w;
                    coefficient(grad, j).1 -= w;
                }
                coefficient(grad, i).1 += sum_w;
                for k in 0..3 {
                    entries.clear();
                    for h in mesh.vertex_outgoing(i) {
                        let (j, e) = (mesh.he_target(h), mesh.he_edge(h));
                        entries.push((wb.col(e, 0), (p[i][k] - p[j][k]) * inv_p));
                    }
                    for &(u, (g, w)) in grad.iter() {
                        let c = x.position_cols(u);
                        if k == 2 {
                            // −∂load/∂vᵤ (all three coordinates) and the bar terms in z.
                            entries.extend([
                                (c[0], -g.x * inv_p),
                                (c[1], -g.y * inv_p),
                                (c[2], (w - g.z) * inv_p),
                            ]);
                        } else {
                            entries.push((c[k], w * inv_p));
                        }
                    }
                    out.push(entries, r[k] * inv_p);
                }
            });
        });

        // Sign bound, on every edge with a free end: K·min(±w, 0)/W₀ = 0.
        if let Some(sign) = self.mode.sign() {
            let k = BOUND_FACTOR / sc.force_density;
            out.par_fill(mesh.n_edges(), |e, out| {
                if !active(design, e) {
                    return;
                }
                let (wc, w) = (wb.col(e, 0), x.x[wb.col(e, 0)]);
                let slope = if sign * w < 0.0 { k * sign } else { 0.0 };
                out.push(&[(wc, slope)], k * (sign * w).min(0.0));
            });
        }
    }

    fn metrics(&self, design: &DesignRef, x: &Vars, out: &mut Metrics) {
        let Some(w) = effective_force_densities(self.mode, x.layout, x.x) else {
            return;
        };
        let sigma = design.get::<AllowableStress>().copied().unwrap_or_default();
        let a = analyse(
            design.mesh,
            &x.positions(),
            design.supports(),
            design.loads(),
            &w,
            sigma,
        );
        a.push_metrics(Self::NAME, out);
        if let Some(fit) = self.initial_fit.peek(design.mesh) {
            out.push(
                Self::NAME,
                "equilibrium_initial_fit_pct",
                "initial force fit: mean error",
                fit.mean_residual_pct,
                "%",
            );
        }
    }
}
