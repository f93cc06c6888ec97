//! The total-absolute-curvature target (thesis §6.5): minimize 𝒞 = Σᵢ ½(|λ₁| + |λ₂|) over the
//! tangent eigenvalues of the shape-operator unknowns Wᵢ, by iteratively reweighted least
//! squares on the guided-projection solver.
//!
//! The thesis writes the round-k energy with eigenvalue unknowns, Σ λⱼ²/(|λⱼ⁽ᵏ⁻¹⁾| + ε). This
//! term writes the same energy on W itself, without eigenvalue or eigenvector unknowns: with
//! the tangent eigenvectors q₁, q₂ and values λ₁, λ₂ of Wᵢ at the start of the step frozen, and
//! sⱼ = 1/(|λⱼ| + ε), its rows are
//!   √s₁ q₁ᵀWq₁,   √s₂ q₂ᵀWq₂,   √(s₁ + s₂) q₁ᵀWq₂,
//! whose squares sum to Σⱼₖ (qⱼᵀWqₖ)² sₖ = ‖W Q S^½‖²: at the frozen point exactly
//! Σ λⱼ²/(|λⱼ| + ε) ≈ Σ|λⱼ|, and a majorizer of the trace norm around it (IRLS is a
//! majorize–minimize method), while rotating W's frame is penalized like changing its values.
//! The rows are linear in W with constant coefficients during a step, so a Gauss–Newton step
//! on them is exact; the weights are refreshed in `begin_step`.

use bevy_ecs::prelude::*;
use nervi_core::mesh::DVec3;
use nervi_core::prelude::*;
use nervi_core::solver::{TopologyCache, parse_scene_table};
use nervi_geometry::shape_operator::{
    self, SHAPE, SYM3, ShapeOperator, face_normal_jacobians, normal_delta, read_shape,
    shape_vertices, sym_matrix, tangent_eigen, total_absolute_curvature, unit_normal_jacobian,
};
use serde::Deserialize;

use crate::smoothness::{mesh_energy, saddles};

/// The frozen IRLS weights of one vertex: tangent eigenvectors and √s coefficients of its
/// three rows.
#[derive(Debug, Clone, Copy)]
struct VertexWeights {
    q: [DVec3; 2],
    c: [f64; 3],
}

#[derive(Debug)]
struct Irls {
    vertices: Vec<Option<VertexWeights>>,
    /// Per interior edge, the coefficient of its row n_l − n_r (0 elsewhere).
    edges: Vec<f64>,
}

/// Minimizes the total absolute curvature (see the module docs). Settings in `[absolute_curvature]`:
/// `epsilon` (the IRLS regularizer, relative to the mean |λ| of the initial shape, default 0.05)
/// and `tangent_planes` (hold the vertices next to the boundary too, so that the tangent
/// planes along the boundary stay as given; default false).
#[derive(Component, Debug, Clone, PartialEq)]
#[require(ShapeOperator)]
pub struct AbsoluteCurvature {
    pub weight: f64,
    pub epsilon: f64,
    pub tangent_planes: bool,
    /// Share of the mesh energy 𝓔 = Σₑ ℓₑ‖n_l − n_r‖ of this triangulation (also by IRLS) in
    /// the target, default 0. 𝓔 sees every dihedral angle, also those that alternate in sign
    /// along a line and so cancel in the one-ring Wᵢ; 0.5 lowers 𝓔 of the result by 8 % on
    /// `smooth_saddle` for 1 % more 𝒞, at twice the assembly cost.
    pub mesh_energy_share: f64,
    /// Weight, relative to the target, of keeping every free vertex on the normal line through
    /// its initial position (rows qₖ·(v − v⁰)/L along the frozen tangent directions). The
    /// discrete 𝒞 depends on how the vertices are spread over the surface, and sliding them
    /// into slivers lowers it without smoothing anything (a degenerate triangle's normal is
    /// free); motion along the normal, which is what changes the shape, is not penalized.
    pub tangential_weight: f64,
    irls: TopologyCache<Irls>,
    regularizers: TopologyCache<Regularizers>,
}

/// The IRLS regularizers of the initial shape, set when the layout is built (not every step):
/// ε of the vertex rows in W's scaled units and ε of the edge rows (unit normals).
#[derive(Debug, Clone, Copy)]
struct Regularizers {
    vertex: f64,
    edge: f64,
}

impl Default for AbsoluteCurvature {
    fn default() -> Self {
        Self {
            weight: <Self as Constraint>::DEFAULT_WEIGHT,
            epsilon: 0.05,
            tangent_planes: false,
            mesh_energy_share: 0.0,
            tangential_weight: 10.0,
            irls: TopologyCache::default(),
            regularizers: TopologyCache::default(),
        }
    }
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct Table {
    epsilon: Option<f64>,
    tangent_planes: Option<bool>,
    mesh_energy_share: Option<f64>,
    tangential_weight: Option<f64>,
}

impl AbsoluteCurvature {
    /// `epsilon` times the initial shape's mean tangent |λ| (in the scaled units `w_scale` of
    /// W) and mean ‖n_l − n_r‖ (the latter only when the mesh energy takes part).
    fn regularizers_of(&self, design: &DesignRef, w_scale: f64) -> Regularizers {
        let mesh = design.mesh;
        let mean = total_absolute_curvature(mesh, design.initial) / mesh.n_vertices().max(1) as f64;
        let edge = if self.mesh_energy_share > 0.0 {
            self.epsilon * mesh_energy(mesh, design.initial)
                / design.length_scale.max(f64::MIN_POSITIVE)
                / mesh.n_edges().max(1) as f64
        } else {
            0.0
        };
        Regularizers {
            vertex: (self.epsilon * mean / w_scale).max(1e-12),
            edge: edge.max(1e-12),
        }
    }

    /// The IRLS weights at the unknowns `x`.
    fn weights_at(&self, design: &DesignRef, x: &Vars) -> Irls {
        let mesh = design.mesh;
        let wb = x.block(SHAPE);
        let regularizers = self
            .regularizers
            .get(mesh, || self.regularizers_of(design, wb.scale));
        let (eps, eps_e) = (regularizers.vertex, regularizers.edge);
        let interior = shape_vertices(mesh);
        let p = x.positions();
        let vertices = (0..mesh.n_vertices())
            .map(|v| {
                interior[v].then(|| {
                    let w = sym_matrix(&read_shape(x, wb, v)) / wb.scale;
                    let ([(l1, q1), (l2, q2)], _) = tangent_eigen(&w, mesh.vertex_normal(&p, v));
                    let (s1, s2) = (1.0 / (l1.abs() + eps), 1.0 / (l2.abs() + eps));
                    VertexWeights {
                        q: [q1, q2],
                        c: [s1.sqrt(), s2.sqrt(), (s1 + s2).sqrt()],
                    }
                })
            })
            .collect();
        // 𝓔 = Σ ℓ‖Δn‖ ≈ 𝒞 and the W energy ≈ Σ|λ|/scale = 2𝒞/scale: rows of √(2ℓ/(scale(‖Δn‖ + ε)))
        // give both the same size, the share weighs them.
        let delta = normal_delta(design.length_scale);
        let edges = (0..mesh.n_edges())
            .map(
                |e| match (self.mesh_energy_share > 0.0, mesh.edge_faces(e)) {
                    (true, [Some(l), Some(r)]) => {
                        let [a, b] = mesh.edge(e);
                        let len = p[a].distance(p[b]);
                        let dn = (face_normal(x, mesh.face(l), delta)
                            - face_normal(x, mesh.face(r), delta))
                        .length();
                        (2.0 * self.mesh_energy_share * len / (wb.scale * (dn + eps_e))).sqrt()
                    }
                    _ => 0.0,
                },
            )
            .collect();
        Irls { vertices, edges }
    }
}

/// The oriented unit normal of triangle `f` at the unknowns.
fn face_normal(x: &Vars, f: &[usize], delta: f64) -> DVec3 {
    unit_normal_jacobian([f[0], f[1], f[2]].map(|v| x.position(v)), delta).0
}

impl Constraint for AbsoluteCurvature {
    const NAME: &'static str = "absolute_curvature";
    const DESCRIPTION: &'static str = "total absolute curvature ∫|κ₁| + |κ₂| (thesis ch. 6), by \
         reweighted least squares on the shape operators; triangle meshes";
    const DEFAULT_WEIGHT: f64 = 0.03;
    const SCENE_KEYS: &'static [&'static str] = &[
        "epsilon",
        "tangent_planes",
        "mesh_energy_share",
        "tangential_weight",
    ];
    const METRICS: &'static [&'static str] = &[
        "total_absolute_curvature",
        "total_absolute_curvature_initial",
        "mesh_energy",
        "saddle_vertices",
        "good_saddles_pct",
    ];

    fn weight(&self) -> f64 {
        self.weight
    }

    fn set_weight(&mut self, weight: f64) {
        self.weight = weight;
    }

    fn from_scene(weight: f64, table: Option<&serde_json::Value>) -> Result<Self, String> {
        let t: Table = parse_scene_table(Self::NAME, table)?;
        let mut term = Self {
            weight,
            ..Self::default()
        };
        if let Some(eps) = t.epsilon {
            if !(eps.is_finite() && eps > 0.0) {
                return Err(format!(
                    "[absolute_curvature] epsilon = {eps}: must be finite and > 0"
                ));
            }
            term.epsilon = eps;
        }
        term.tangent_planes = t.tangent_planes.unwrap_or(false);
        for (key, value, into) in [
            (
                "mesh_energy_share",
                t.mesh_energy_share,
                &mut term.mesh_energy_share,
            ),
            (
                "tangential_weight",
                t.tangential_weight,
                &mut term.tangential_weight,
            ),
        ] {
            if let Some(v) = value {
                if !(v.is_finite() && v >= 0.0) {
                    return Err(format!(
                        "[absolute_curvature] {key} = {v}: must be finite and ≥ 0"
                    ));
                }
                *into = v;
            }
        }
        Ok(term)
    }

    fn scene_table(&self) -> Option<serde_json::Value> {
        Some(serde_json::json!({
            "epsilon": self.epsilon,
            "tangent_planes": self.tangent_planes,
            "mesh_energy_share": self.mesh_energy_share,
            "tangential_weight": self.tangential_weight,
        }))
    }

    fn variables(&self, design: &DesignRef, layout: &mut LayoutBuilder) {
        let w_scale = shape_operator::declare(design, layout);
        // Every layout build has a new initial shape (the cache is keyed by topology only).
        self.regularizers
            .replace(design.mesh, self.regularizers_of(design, w_scale));
    }

    fn check(&self, design: &DesignRef, _layout: &Layout) -> Result<(), String> {
        shape_operator::require_shape_operator(design)?;
        let mesh = design.mesh;
        if mesh.is_closed() {
            return Ok(());
        }
        let held = design.supports().map_or(0, |s| s.fixed().count());
        if held == 0 {
            return Err(
                "the boundary is free: with nothing held the target flattens and \
                        shrinks the surface; fix the boundary curves (supports)"
                    .into(),
            );
        }
        Ok(())
    }

    fn held(&self, design: &DesignRef, layout: &Layout, out: &mut Vec<(usize, f64)>) {
        if !self.tangent_planes || self.weight == 0.0 {
            return;
        }
        // The interior ring next to the boundary: with the boundary held, it fixes the
        // boundary's tangent planes (§6.5, fig. 6.12).
        let mesh = design.mesh;
        let b = layout.positions();
        let mut next = vec![false; mesh.n_vertices()];
        for v in mesh.boundary_vertices() {
            for w in mesh.vertex_neighbors(v) {
                next[w] = !mesh.is_boundary_vertex(w);
            }
        }
        for (v, _) in next.iter().enumerate().filter(|(_, n)| **n) {
            for k in 0..3 {
                out.push((b.col(v, k), design.initial[v][k]));
            }
        }
    }

    fn begin_step(&self, design: &DesignRef, x: &Vars) -> bool {
        if self.weight == 0.0 {
            return false;
        }
        self.irls.replace(design.mesh, self.weights_at(design, x));
        true
    }

    fn rows(&self, design: &DesignRef, x: &Vars, out: &mut Rows) {
        let mesh = design.mesh;
        let wb = x.block(SHAPE);
        // Rows outside a step (finite-difference checks) freeze the weights of the first point
        // they see, so that the rows stay linear in W there too.
        let irls = self.irls.get(mesh, || self.weights_at(design, x));
        let inv = 1.0 / wb.scale;
        out.par_fill(mesh.n_vertices(), |v, out| {
            let Some(Some(vw)) = irls.vertices.get(v) else {
                return;
            };
            let w = sym_matrix(&read_shape(x, wb, v));
            let [q1, q2] = vw.q;
            for (r, (qa, qb)) in [(q1, q1), (q2, q2), (q1, q2)].into_iter().enumerate() {
                let c = vw.c[r] * inv;
                let mut entries = [(0usize, 0.0); 6];
                for (k, &(i, j)) in SYM3.iter().enumerate() {
                    // ∂(aᵀWb)/∂W_ij: a_i b_j + a_j b_i off the diagonal, a_i b_i on it.
                    let g = if i == j {
                        qa[i] * qb[i]
                    } else {
                        qa[i] * qb[j] + qa[j] * qb[i]
                    };
                    entries[k] = (wb.col(v, k), c * g);
                }
                out.push(&entries, c * qa.dot(w * qb));
            }
        });
        if self.tangential_weight > 0.0 {
            let free = design.supports();
            let c = self.tangential_weight.sqrt() / design.length_scale;
            out.par_fill(mesh.n_vertices(), |v, out| {
                let Some(Some(vw)) = irls.vertices.get(v) else {
                    return;
                };
                if free.is_some_and(|s| s.is_supported(v)) {
                    return;
                }
                let cols = x.position_cols(v);
                let moved = x.position(v) - design.initial[v];
                for q in vw.q {
                    let (entries, value) = nervi_core::solver::entries::along(cols, q, moved, c);
                    out.push(&entries, value);
                }
            });
        }
        if self.mesh_energy_share == 0.0 {
            return;
        }
        let normals = face_normal_jacobians(mesh, x, normal_delta(design.length_scale));
        out.par_fill(mesh.n_edges(), |e, out| {
            let (Some(&c), [Some(l), Some(r)]) = (irls.edges.get(e), mesh.edge_faces(e)) else {
                return;
            };
            // c·(n̂_l − n̂_r) in the positions of the two triangles.
            let (fl, (nl, dl)) = normals[l];
            let (fr, (nr, dr)) = normals[r];
            let mut entries = [(0usize, 0.0); 18];
            for k in 0..3 {
                for (side, (face, d, sign)) in [(fl, &dl, c), (fr, &dr, -c)].into_iter().enumerate()
                {
                    for j in 0..3 {
                        let cols = x.position_cols(face[j]);
                        for m in 0..3 {
                            entries[9 * side + 3 * j + m] = (cols[m], sign * d[j][m][k]);
                        }
                    }
                }
                out.push(&entries, c * (nl[k] - nr[k]));
            }
        });
    }

    /// Labels in plain letters: the playground's font has no script 𝒞 or 𝓔.
    fn metrics(&self, design: &DesignRef, x: &Vars, out: &mut Metrics) {
        let mesh = design.mesh;
        let p = x.positions();
        out.push(
            Self::NAME,
            "total_absolute_curvature",
            "total absolute curvature C = ∫|κ₁| + |κ₂|",
            total_absolute_curvature(mesh, &p),
            "m",
        );
        out.push(
            Self::NAME,
            "total_absolute_curvature_initial",
            "C of the initial shape",
            total_absolute_curvature(mesh, design.initial),
            "m",
        );
        out.push(
            Self::NAME,
            "mesh_energy",
            "mesh energy E = Σ ℓ·2|sin(α/2)|",
            mesh_energy(mesh, &p),
            "m",
        );
        let s = saddles(mesh, &p);
        out.push(
            Self::NAME,
            "saddle_vertices",
            "saddle vertex stars",
            s.saddles as f64,
            "",
        );
        out.push(
            Self::NAME,
            "good_saddles_pct",
            "good saddles (§6.3.2) among them",
            s.good_pct(),
            "%",
        );
    }
}
