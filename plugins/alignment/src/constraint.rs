//! The alignment constraint: the variables and equations of §4.4.1, all of degree ≤ 2.
//!
//! Unknowns besides the positions, the equilibrium's force densities w and the shape
//! operators Wᵢ of eq. 4.5 (`nervi_geometry::shape_operator`, a required term shared with the
//! absolute-curvature target):
//! - S̄ᵢ, the projected stress tensor (3): S̄ᵢ = Σₑ wₑ sym(d̄ₑ d̄ₑᵀ) (eq. 4.4, no 1/Āᵢ);
//! - λ₁, λ₂ and a₁, a₂ (2 + 6): Wᵢaₖ = λₖaₖ, |aₖ|² = 1, (a₁ + a₂)·n̂ᵢ = 0 with n̂ᵢ the mean of the
//!   exact oriented unit normals of the faces at i;
//! - bᵢ = adj(S̄ᵢ) ā₂ (2), so that the Airy conjugacy ā₁ᵀ adj(S̄ᵢ) ā₂ = ā₁·bᵢ = 0 is quadratic;
//!   skipped where the initial tangent plane is vertical (|n_z| < 0.01).
//!
//! §4.4.1 lowers S̄ᵢ's definition to degree 2 with per-edge force vectors f̄ₑ = wₑd̄ₑ, and the
//! tangency row with per-face normal unknowns. The guided projection linearizes any
//! differentiable row, so both are written directly in w and the positions instead, as the
//! shape operator already is: those 2 unknowns per edge and 3 per face made the factor's
//! separators thick. At 2,029 vertices they were 24k of 74k unknowns; without them one
//! factorization is 1.4·10⁹ multiply-adds instead of 1.1·10¹⁰ (`nervi bench align`). The
//! §4.4.1 count of degrees of freedom is unchanged: each auxiliary came with the one equation
//! that defined it.
//!
//! dₑ = v_target − v_origin of the edge's half-edge; both flip with the orientation, so each
//! product is the edge's own. Per-vertex equations hold at the free interior vertices (a
//! support's tensor carries its reaction; a boundary vertex has half a ring). Every row is
//! divided by the scale of the block it defines, so that weight 1 is "as important as the
//! others" at any size and load.

use crate::measure::{is_aligned_vertex, measure};
use bevy_ecs::prelude::*;
use nervi_core::mesh::DVec3;
use nervi_core::prelude::*;
use nervi_core::solver::{Block, entries};
use nervi_equilibrium::{Equilibrium, FORCE_DENSITIES};
use nervi_geometry::shape_operator::{
    self, SHAPE, SYM3, ShapeOperator, edge_frame, face_normal_jacobians, read_shape,
    shape_operators_eq45, sym_matrix, tangent_eigen,
};

const EIGENVALUES: &str = "alignment_eigenvalues";
const DIRECTIONS: &str = "alignment_directions";
const STRESS: &str = "alignment_stress";
const AIRY: &str = "alignment_airy";

#[derive(Component, Debug, Clone, PartialEq)]
#[require(ShapeOperator)]
pub struct Alignment {
    pub weight: f64,
    /// Keeps unsupported vertices on the normal line through their start (weight of the two
    /// tangential rows per vertex, relative to the term's): closeness measures the distance to
    /// the tangent plane only, so without it the vertices may slide along the surface.
    pub tangential_weight: f64,
}

impl Default for Alignment {
    fn default() -> Self {
        Self {
            weight: 1.0,
            tangential_weight: 1.0,
        }
    }
}

fn read<const N: usize>(x: &Vars, b: &Block, i: usize) -> [f64; N] {
    let c = b.col(i, 0);
    std::array::from_fn(|k| x.x[c + k])
}

impl Alignment {
    fn vertex_sets(design: &DesignRef) -> (Vec<bool>, Vec<bool>) {
        let mesh = design.mesh;
        let supports = design.supports();
        let aligned: Vec<bool> = (0..mesh.n_vertices())
            .map(|v| is_aligned_vertex(mesh, supports, v))
            .collect();
        let airy = (0..mesh.n_vertices())
            .map(|v| {
                aligned[v]
                    && mesh.vertex_normal(design.initial, v).z.abs() >= crate::measure::MIN_NORMAL_Z
            })
            .collect();
        (aligned, airy)
    }
}

impl Constraint for Alignment {
    const NAME: &'static str = "alignment";
    const DESCRIPTION: &'static str = "principal stress and principal curvature directions agree \
         (thesis ch. 4); with equilibrium, on triangle meshes";
    const SCENE_KEYS: &'static [&'static str] = &["tangential_weight"];
    // A third of the steps at 2k vertices overshoot by a merit ratio of 1.2–2.4; half of
    // such a step is taken without a second factorization (`nervi bench align`: 10 against
    // 15 factorizations in 10 steps, 73–80 against 104–108 ms per step), and the bulb keeps
    // its bulge (without: 16 factorizations in the first two steps, ε up to 0.7, and an
    // aligned shape pulled in to a height field).
    const BACKTRACK: bool = true;
    const METRICS: &'static [&'static str] = &[
        "alignment_mean_deg",
        "alignment_p95_deg",
        "alignment_vertices",
        "max_displacement_pct_of_span",
        "alignment_dof",
    ];

    fn weight(&self) -> f64 {
        self.weight
    }

    fn set_weight(&mut self, weight: f64) {
        self.weight = weight;
    }

    fn from_scene(weight: f64, table: Option<&serde_json::Value>) -> Result<Self, String> {
        #[derive(serde::Deserialize, Default)]
        #[serde(deny_unknown_fields)]
        struct Table {
            tangential_weight: Option<f64>,
        }
        let t: Table = nervi_core::solver::parse_scene_table(Self::NAME, table)?;
        let mut term = Self {
            weight,
            ..Self::default()
        };
        if let Some(v) = t.tangential_weight {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!(
                    "[alignment] tangential_weight = {v}: must be finite and ≥ 0"
                ));
            }
            term.tangential_weight = v;
        }
        Ok(term)
    }

    fn scene_table(&self) -> Option<serde_json::Value> {
        Some(serde_json::json!({ "tangential_weight": self.tangential_weight }))
    }

    fn variables(&self, design: &DesignRef, layout: &mut LayoutBuilder) {
        let mesh = design.mesh;
        let (nv, ne) = (mesh.n_vertices(), mesh.n_edges());
        let l = design.length_scale;
        let w_scale = shape_operator::declare(design, layout);
        // Equilibrium declares the force densities first (it is registered first); alone (the
        // finite-difference test), this term declares them itself.
        let fd_scale = match layout.block(FORCE_DENSITIES) {
            Some(b) => b.scale,
            None => layout.add(FORCE_DENSITIES, ne, 1, 1.0).scale,
        };
        layout.add(EIGENVALUES, nv, 2, w_scale);
        layout.add(DIRECTIONS, nv, 6, 1.0);
        layout.add(STRESS, nv, 3, fd_scale * l * l);
        layout.add(AIRY, nv, 2, fd_scale * l * l);
    }

    fn check(&self, design: &DesignRef, _layout: &Layout) -> Result<(), String> {
        if design.get::<Equilibrium>().is_none() {
            return Err(
                "needs `equilibrium` on the same design (its force densities define \
                        the stress)"
                    .into(),
            );
        }
        // Triangle meshes only: the shape-operator term it requires checks that.
        shape_operator::require_shape_operator(design)
    }

    fn initialize(&self, design: &DesignRef, layout: &Layout, x: &mut [f64]) {
        let mesh = design.mesh;
        let p = design.initial;
        // W itself is the shape-operator term's; its tangent eigenpairs are this term's.
        let block = |name: &str| layout.block(name).expect("declared in variables");
        let (lb, ab) = (block(EIGENVALUES), block(DIRECTIONS));
        for (v, w) in shape_operators_eq45(mesh, p).iter().enumerate() {
            let (pairs, _) = tangent_eigen(w, mesh.vertex_normal(p, v));
            for (k, (value, a)) in pairs.into_iter().enumerate() {
                x[lb.col(v, k)] = value;
                x[ab.col(v, 3 * k)..ab.col(v, 3 * k) + 3].copy_from_slice(&a.to_array());
            }
        }
        // Stress and the Airy product from the force densities as initialized.
        let fb = block(FORCE_DENSITIES);
        let (sb, bb) = (block(STRESS), block(AIRY));
        let w: Vec<f64> = x[fb.range()].to_vec();
        let s = nervi_equilibrium::stress_tensors(mesh, p, &w);
        for (v, sv) in s.iter().enumerate() {
            x[sb.col(v, 0)..sb.col(v, 0) + 3].copy_from_slice(sv);
            let a2 = [x[ab.col(v, 3)], x[ab.col(v, 4)]];
            x[bb.col(v, 0)] = sv[1] * a2[0] - sv[2] * a2[1];
            x[bb.col(v, 1)] = -sv[2] * a2[0] + sv[0] * a2[1];
        }
    }

    fn rows(&self, design: &DesignRef, x: &Vars, out: &mut Rows) {
        let mesh = design.mesh;
        let (aligned, airy) = Self::vertex_sets(design);
        let wb = x.block(SHAPE);
        let lb = x.block(EIGENVALUES);
        let ab = x.block(DIRECTIONS);
        let fb = x.block(FORCE_DENSITIES);
        let sb = x.block(STRESS);
        let bb = x.block(AIRY);

        // Each triangle's oriented unit normal and its derivatives, once (every tangency row
        // of its three vertices reads them).
        let delta = shape_operator::normal_delta(design.length_scale);
        let face_normals = face_normal_jacobians(mesh, x, delta);
        // Per aligned vertex.
        out.par_fill(mesh.n_vertices(), |v, out| {
            if !aligned[v] {
                return;
            }
            let mut entries: Vec<(usize, f64)> = Vec::with_capacity(64);
            let incident: Vec<usize> = mesh.vertex_edges(v);

            let w = read_shape(x, wb, v);

            // S̄ᵢ − Σₑ wₑ sym(d̄ₑ d̄ₑᵀ) = 0.
            let s = read::<3>(x, sb, v);
            let inv = 1.0 / sb.scale;
            for (k, (p0, p1)) in [(0, 0), (1, 1), (0, 1)].into_iter().enumerate() {
                entries.clear();
                entries.push((sb.col(v, k), inv));
                let mut value = s[k];
                for &e in &incident {
                    let (a, b, _) = edge_frame(mesh, e);
                    let we = x.x[fb.col(e, 0)];
                    let d = x.position(b) - x.position(a);
                    value -= we * d[p0] * d[p1];
                    entries.push((fb.col(e, 0), -d[p0] * d[p1] * inv));
                    let (ac, bc) = (x.position_cols(a), x.position_cols(b));
                    // ∂(d[p0]d[p1])/∂d[q] = d[r]; on the diagonal the two terms add up.
                    for (q, r) in [(p0, p1), (p1, p0)] {
                        entries.push((bc[q], -we * d[r] * inv));
                        entries.push((ac[q], we * d[r] * inv));
                    }
                }
                entries::merge_repeated(&mut entries);
                out.push(&entries, value * inv);
            }

            // Wᵢaₖ − λₖaₖ = 0 and |aₖ|² − 1 = 0.
            let inv = 1.0 / wb.scale;
            let dirs = [0, 1].map(|k| {
                let c = ab.col(v, 3 * k);
                (
                    [c, c + 1, c + 2],
                    DVec3::new(x.x[c], x.x[c + 1], x.x[c + 2]),
                )
            });
            let m = sym_matrix(&w);
            for (k, &(ac, a)) in dirs.iter().enumerate() {
                let lambda = x.x[lb.col(v, k)];
                let r = m * a - lambda * a;
                for row in 0..3 {
                    entries.clear();
                    // ∂(Wa)_row/∂W: the components of W in that row, times a.
                    for (j, &(p0, p1)) in SYM3.iter().enumerate() {
                        let g = if p0 == row && p1 == row {
                            a[row]
                        } else if p0 == row {
                            a[p1]
                        } else if p1 == row {
                            a[p0]
                        } else {
                            continue;
                        };
                        entries.push((wb.col(v, j), g * inv));
                    }
                    let m_row = m.row(row);
                    for j in 0..3 {
                        let g = m_row[j] - if j == row { lambda } else { 0.0 };
                        entries.push((ac[j], g * inv));
                    }
                    entries.push((lb.col(v, k), -a[row] * inv));
                    out.push(&entries, r[row] * inv);
                }
                out.push(
                    &[(ac[0], 2.0 * a.x), (ac[1], 2.0 * a.y), (ac[2], 2.0 * a.z)],
                    a.length_squared() - 1.0,
                );
            }

            // (a₁ + a₂)·n̂ᵢ = 0, n̂ᵢ the mean oriented unit normal of the faces at i.
            let faces = mesh.vertex_faces(v);
            let inv_f = 1.0 / faces.len().max(1) as f64;
            let sum_a = dirs[0].1 + dirs[1].1;
            entries.clear();
            let mut n_hat = DVec3::ZERO;
            for &f in &faces {
                let (ids, (n, dn)) = &face_normals[f];
                n_hat += *n * inv_f;
                for (j, &u) in ids.iter().enumerate() {
                    let cols = x.position_cols(u);
                    entries.extend((0..3).map(|m| (cols[m], sum_a.dot(dn[j][m]) * inv_f)));
                }
            }
            for &(ac, _) in &dirs {
                entries.extend((0..3).map(|j| (ac[j], n_hat[j])));
            }
            entries::merge_repeated(&mut entries);
            out.push(&entries, sum_a.dot(n_hat));

            if !airy[v] {
                return;
            }
            // bᵢ − adj(S̄ᵢ)ā₂ = 0 and ā₁·bᵢ = 0.
            let inv = 1.0 / bb.scale;
            let b = read::<2>(x, bb, v);
            let (a1c, a1) = dirs[0];
            let (a2c, a2) = dirs[1];
            let [s11, s22, s12] = s;
            let sc = [sb.col(v, 0), sb.col(v, 1), sb.col(v, 2)];
            out.push(
                &[
                    (bb.col(v, 0), inv),
                    (sc[1], -a2.x * inv),
                    (sc[2], a2.y * inv),
                    (a2c[0], -s22 * inv),
                    (a2c[1], s12 * inv),
                ],
                (b[0] - (s22 * a2.x - s12 * a2.y)) * inv,
            );
            out.push(
                &[
                    (bb.col(v, 1), inv),
                    (sc[2], a2.x * inv),
                    (sc[0], -a2.y * inv),
                    (a2c[0], s12 * inv),
                    (a2c[1], -s11 * inv),
                ],
                (b[1] - (-s12 * a2.x + s11 * a2.y)) * inv,
            );
            out.push(
                &[
                    (a1c[0], b[0] * inv),
                    (a1c[1], b[1] * inv),
                    (bb.col(v, 0), a1.x * inv),
                    (bb.col(v, 1), a1.y * inv),
                ],
                (a1.x * b[0] + a1.y * b[1]) * inv,
            );
        });

        // Unsupported vertices on the normal line through their start: closeness sees only
        // the distance to the tangent plane, and the stress estimate of a chiral triangulation
        // (the disk's diagonals all turn one way) is rotated, so without these rows vertices
        // slide along the surface to "align" (the paraboloid dome moved 4.2 % of its span).
        if self.tangential_weight > 0.0 {
            let supports = design.supports();
            let c = self.tangential_weight.sqrt() / design.length_scale;
            out.par_fill(mesh.n_vertices(), |v, out| {
                if supports.is_some_and(|s| s.is_supported(v)) {
                    return;
                }
                let n = mesh.vertex_normal(design.initial, v);
                let t1 = n.any_orthonormal_vector();
                let t2 = n.cross(t1);
                let cols = x.position_cols(v);
                let moved = x.position(v) - design.initial[v];
                for q in [t1, t2] {
                    let (entries, value) = nervi_core::solver::entries::along(cols, q, moved, c);
                    out.push(&entries, value);
                }
            });
        }
    }

    fn metrics(&self, design: &DesignRef, x: &Vars, out: &mut Metrics) {
        let mesh = design.mesh;
        let p = x.positions();
        let Some(fb) = x.layout.block(FORCE_DENSITIES) else {
            return;
        };
        let w = &x.x[fb.range()];
        let report = measure(mesh, &p, design.supports(), w);
        out.push(
            Self::NAME,
            "alignment_mean_deg",
            "mean misalignment (anisotropy-weighted)",
            report.mean_deg,
            "°",
        );
        out.push(
            Self::NAME,
            "alignment_p95_deg",
            "95th percentile misalignment",
            report.p95_deg,
            "°",
        );
        out.push(
            Self::NAME,
            "alignment_vertices",
            "vertices compared",
            report.counted as f64,
            "",
        );
        let (lo, hi) = nervi_core::mesh::bounding_box(design.initial);
        let span = (hi.x - lo.x).max(hi.y - lo.y).max(f64::MIN_POSITIVE);
        let moved = p
            .iter()
            .zip(design.initial)
            .map(|(a, b)| a.distance(*b))
            .fold(0.0, f64::max);
        out.push(
            Self::NAME,
            "max_displacement_pct_of_span",
            "max displacement (of the plan span)",
            100.0 * moved / span,
            "%",
        );
        out.push(
            Self::NAME,
            "alignment_dof",
            "degrees of freedom (§4.4.1 count)",
            dof_count(design) as f64,
            "",
        );
    }
}

/// §4.4.1's count on this design: the main unknowns (free positions, force densities, S̄, W,
/// λ, a at the aligned vertices) minus the constraints (equilibrium at the free vertices, the
/// S̄ and W definitions, normalization and tangency); the auxiliary unknowns come with one
/// equation each and do not change it. The alignment targets (6 eigen + 1 Airy per vertex)
/// then take from this what they need; the rest is left to closeness and fairness.
pub fn dof_count(design: &DesignRef) -> i64 {
    let mesh = design.mesh;
    let supports = design.supports();
    let n = mesh.n_vertices() as i64;
    let fixed = supports.map_or(0, |s| s.fixed().count()) as i64;
    let supported = supports.map_or(0, |s| s.count(|k| k != Support::Free)) as i64;
    let aligned = (0..mesh.n_vertices())
        .filter(|&v| is_aligned_vertex(mesh, supports, v))
        .count() as i64;
    let unknowns = 3 * (n - fixed) + mesh.n_edges() as i64 + (3 + 6 + 2 + 6) * aligned;
    let equations = 3 * (n - supported) + (3 + 6 + 2 + 1) * aligned;
    unknowns - equations
}
