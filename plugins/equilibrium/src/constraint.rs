//! Nodal equilibrium of a gridshell truss under vertical loads (thesis §3.1.2, eq. 3.1):
//! at every unsupported vertex i, Σⱼ wᵢⱼ(vᵢ − vⱼ) + pᵢ = 0 with pᵢ = (0, 0, −loadᵢ).
//!
//! Sign: the bar ij pushes vertex i with wᵢⱼ(vᵢ − vⱼ), so w > 0 is compression, and a dome
//! under gravity (vᵢ above its neighbours) balances with w > 0.
//!
//! Unknowns (blocks): `force_densities` w per edge (kN/m, scale W₀ = P̄/L); for self-weight
//! `edge_lengths` l with l² = |vᵢ − vⱼ|² (scale L); for an area load `face_vector_areas` a with
//! a = ½Σ pₖ × pₖ₊₁ and `face_areas` A with A² = |a|² (scale L²), all started at their true
//! values. The load is then linear in l and A, and every equation has degree ≤ 2.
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
//! l² = |d|² and A² = |a|² also hold for −l and −A, and a large early step can cross zero;
//! the load is written with |l| and |A| so that such a flip changes nothing instead of turning
//! a load upside down into a spurious equilibrium.
//!
//! Rows are dimensionless: equilibrium divided by P̄, the mean |load| over the free vertices of
//! the initial shape (1 kN without load); lengths by L², vector areas by L², areas by L⁴, sign
//! rows by W₀. Edges between two supported vertices appear in no equation: their w stays 0.

use crate::init;
use crate::loads::{LoadModel, is_free};
use crate::outputs::{AllowableStress, analyse};
use bevy_ecs::prelude::*;
use nervi_core::mesh::DVec3;
use nervi_core::prelude::*;
use nervi_core::solver::Block;
use std::cell::RefCell;

pub const FORCE_DENSITIES: &str = "force_densities";
pub const EDGE_LENGTHS: &str = "edge_lengths";
pub const FACE_VECTOR_AREAS: &str = "face_vector_areas";
pub const FACE_AREAS: &str = "face_areas";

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
}

/// Axial-force equilibrium at the unsupported vertices (see module docs).
#[derive(Component, Debug, Clone, PartialEq)]
pub struct Equilibrium {
    pub weight: f64,
    pub mode: EquilibriumMode,
}

impl Default for Equilibrium {
    fn default() -> Self {
        Self {
            weight: 1.0,
            mode: EquilibriumMode::Any,
        }
    }
}

/// Lengths and loads that make the rows dimensionless (see module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EquilibriumScales {
    /// L, m.
    pub length: f64,
    /// P̄, kN.
    pub load: f64,
    /// W₀ = P̄/L, kN/m.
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
    let w = &x[layout.block(FORCE_DENSITIES)?.range()];
    Some(match mode.sign() {
        Some(sign) => w.iter().map(|&w| sign * (sign * w).max(0.0)).collect(),
        None => w.to_vec(),
    })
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

thread_local! {
    /// Row entries of one equation; rows are written by rayon workers, so one per thread.
    static ENTRIES: RefCell<Vec<(usize, f64)>> = const { RefCell::new(Vec::new()) };
}

/// ½Σ pₖ × pₖ₊₁ summed from the first vertex, as `PolyMesh::face_vector_area`.
fn face_vector_area(x: &Vars, face: &[usize]) -> DVec3 {
    let o = x.position(face[0]);
    let mut s = DVec3::ZERO;
    for w in face[1..].windows(2) {
        s += (x.position(w[0]) - o).cross(x.position(w[1]) - o);
    }
    0.5 * s
}

/// d|t|/dt, with +1 at 0 (see the module docs on |l| and |A|).
fn sign(t: f64) -> f64 {
    if t < 0.0 { -1.0 } else { 1.0 }
}

fn set(x: &mut [f64], b: &Block, i: usize, v: f64) {
    x[b.col(i, 0)] = v;
}

impl Constraint for Equilibrium {
    const NAME: &'static str = "equilibrium";

    fn weight(&self) -> f64 {
        self.weight
    }

    fn variables(&self, design: &DesignRef, layout: &mut LayoutBuilder) {
        let mesh = design.mesh;
        let model = LoadModel::new(design.loads(), mesh.n_vertices());
        let sc = EquilibriumScales::of(design, &model);
        let l2 = sc.length * sc.length;
        layout.add(FORCE_DENSITIES, mesh.n_edges(), 1, sc.force_density);
        if model.has_self_weight() {
            layout.add(EDGE_LENGTHS, mesh.n_edges(), 1, sc.length);
        }
        if model.has_area_load() {
            layout.add(FACE_VECTOR_AREAS, mesh.n_faces(), 3, l2);
            layout.add(FACE_AREAS, mesh.n_faces(), 1, l2);
        }
    }

    fn initialize(&self, design: &DesignRef, layout: &Layout, x: &mut [f64]) {
        let (mesh, p) = (design.mesh, design.initial);
        let model = LoadModel::new(design.loads(), mesh.n_vertices());
        let sc = EquilibriumScales::of(design, &model);
        if let Some(b) = layout.block(EDGE_LENGTHS) {
            for e in 0..mesh.n_edges() {
                set(x, b, e, mesh.edge_length(p, e));
            }
        }
        if let (Some(va), Some(ab)) = (layout.block(FACE_VECTOR_AREAS), layout.block(FACE_AREAS)) {
            for f in 0..mesh.n_faces() {
                let a = mesh.face_vector_area(p, f);
                x[va.col(f, 0)..va.col(f, 0) + 3].copy_from_slice(&a.to_array());
                set(x, ab, f, a.length());
            }
        }
        let free: Vec<bool> = (0..mesh.n_vertices())
            .map(|v| is_free(design.supports(), v))
            .collect();
        let loads = model.vertex_loads(mesh, p);
        let w = init::least_squares(mesh, p, &free, &loads, sc.load, sc.length);
        let wb = layout
            .block(FORCE_DENSITIES)
            .expect("declared in variables");
        for (e, w) in w.iter().enumerate() {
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
        let sc = EquilibriumScales::of(design, &model);
        let supports = design.supports();
        let wb = x.block(FORCE_DENSITIES);
        let lengths = x.layout.block(EDGE_LENGTHS);
        let (vector_areas, areas) = (
            x.layout.block(FACE_VECTOR_AREAS),
            x.layout.block(FACE_AREAS),
        );
        let inv_p = 1.0 / sc.load;
        let half_sw = 0.5 * model.self_weight;

        // Nodal equilibrium, 3 rows per free vertex.
        out.par_fill(mesh.n_vertices(), |i, out| {
            if !is_free(supports, i) {
                return;
            }
            let (vi, ci) = (x.position(i), x.position_cols(i));
            let mut r = DVec3::ZERO;
            let mut load = model.point(i);
            for h in mesh.vertex_outgoing(i) {
                let (j, e) = (mesh.he_target(h), mesh.he_edge(h));
                r += x.x[wb.col(e, 0)] * (vi - x.position(j));
                // Without the auxiliary block (loads switched on after the layout was built)
                // the geometric value serves as data.
                if model.has_self_weight() {
                    load += half_sw
                        * match lengths {
                            Some(b) => x.x[b.col(e, 0)].abs(),
                            None => vi.distance(x.position(j)),
                        };
                }
                if model.has_area_load()
                    && let Some(f) = mesh.he_face(h)
                {
                    let area = match areas {
                        Some(ab) => x.x[ab.col(f, 0)].abs(),
                        None => face_vector_area(x, mesh.face(f)).length(),
                    };
                    load += model.area * area / mesh.face_degree(f) as f64;
                }
            }
            r.z -= load;
            ENTRIES.with_borrow_mut(|entries| {
                for k in 0..3 {
                    entries.clear();
                    for h in mesh.vertex_outgoing(i) {
                        let (j, e) = (mesh.he_target(h), mesh.he_edge(h));
                        let w = x.x[wb.col(e, 0)];
                        let d = vi[k] - x.position(j)[k];
                        entries.push((wb.col(e, 0), d * inv_p));
                        entries.push((ci[k], w * inv_p));
                        entries.push((x.position_cols(j)[k], -w * inv_p));
                        if k == 2 {
                            if let Some(b) = lengths {
                                let l = x.x[b.col(e, 0)];
                                entries.push((b.col(e, 0), -half_sw * sign(l) * inv_p));
                            }
                            if let (Some(ab), Some(f)) = (areas, mesh.he_face(h)) {
                                let c = -model.area * sign(x.x[ab.col(f, 0)])
                                    / mesh.face_degree(f) as f64
                                    * inv_p;
                                entries.push((ab.col(f, 0), c));
                            }
                        }
                    }
                    out.push(entries, r[k] * inv_p);
                }
            });
        });

        // Member lengths: (l² − |vᵢ − vⱼ|²)/L² = 0.
        if let Some(lb) = lengths {
            let inv_l2 = 1.0 / (sc.length * sc.length);
            out.par_fill(mesh.n_edges(), |e, out| {
                let [a, b] = mesh.edge(e);
                let d = x.position(a) - x.position(b);
                let l = x.x[lb.col(e, 0)];
                let g = 2.0 * d * inv_l2;
                let (ca, cb) = (x.position_cols(a), x.position_cols(b));
                out.push(
                    &[
                        (lb.col(e, 0), 2.0 * l * inv_l2),
                        (ca[0], -g.x),
                        (ca[1], -g.y),
                        (ca[2], -g.z),
                        (cb[0], g.x),
                        (cb[1], g.y),
                        (cb[2], g.z),
                    ],
                    (l * l - d.length_squared()) * inv_l2,
                );
            });
        }

        // Face areas: (a − ½Σ pₖ × pₖ₊₁)/L² = 0 (3 rows) and (A² − |a|²)/L⁴ = 0.
        if let (Some(vb), Some(ab)) = (vector_areas, areas) {
            let inv_l2 = 1.0 / (sc.length * sc.length);
            out.par_fill(mesh.n_faces(), |f, out| {
                let face = mesh.face(f);
                let n = face.len();
                let s = face_vector_area(x, face);
                let a = x.vec3(vb, f);
                let vc = nervi_core::solver::cols3(vb, f);
                ENTRIES.with_borrow_mut(|entries| {
                    for c in 0..3 {
                        entries.clear();
                        entries.push((vc[c], inv_l2));
                        for k in 0..n {
                            // ∂(½Σ pₖ × pₖ₊₁)/∂pₖ = [uₖ]×, uₖ = ½(pₖ₋₁ − pₖ₊₁).
                            let u = 0.5
                                * (x.position(face[(k + n - 1) % n])
                                    - x.position(face[(k + 1) % n]));
                            let row = match c {
                                0 => [0.0, -u.z, u.y],
                                1 => [u.z, 0.0, -u.x],
                                _ => [-u.y, u.x, 0.0],
                            };
                            let pc = x.position_cols(face[k]);
                            for m in 0..3 {
                                entries.push((pc[m], -row[m] * inv_l2));
                            }
                        }
                        out.push(entries, (a[c] - s[c]) * inv_l2);
                    }
                });
                let area = x.x[ab.col(f, 0)];
                let inv_l4 = inv_l2 * inv_l2;
                let g = -2.0 * a * inv_l4;
                out.push(
                    &[
                        (ab.col(f, 0), 2.0 * area * inv_l4),
                        (vc[0], g.x),
                        (vc[1], g.y),
                        (vc[2], g.z),
                    ],
                    (area * area - a.length_squared()) * inv_l4,
                );
            });
        }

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
    }
}
