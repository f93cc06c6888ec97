//! The height-field design of thesis §5.6.1: a planar triangulation (xy fixed) carrying the
//! design surface z and the derivative variables of z and of the Airy potential φ, with the
//! least-squares derivative stencils (eq. 5.15) every constraint set shares.

use bevy_ecs::prelude::*;
use glam::DVec2;
use nalgebra::{DMatrix, Matrix2, SymmetricEigen};
use nervi_core::mesh::{DVec3, PolyMesh};
use nervi_core::prelude::*;
use nervi_core::solver::{Block, LayoutBuilder};

/// ∇z, 2 per vertex (dimensionless).
pub const Z_GRADIENT: &str = "hf_z_gradient";
/// ∇²z = (z_xx, z_xy, z_yy).
pub const Z_HESSIAN: &str = "hf_z_hessian";
/// ∇²φ = (φ_xx, φ_xy, φ_yy): the projected stress S̄ = adj ∇²φ (eq. 3.12), kN/m.
pub const STRESS_HESSIAN: &str = "hf_stress_hessian";
/// Gradients of φ_xx, φ_xy, φ_yy: (φ_xxx, φ_xxy, φ_xyx, φ_xyy, φ_yyx, φ_yyy).
pub const STRESS_GRADIENT: &str = "hf_stress_gradient";
/// 𝕀 = (I₁₁, I₁₂, I₂₂), Δ = det 𝕀, δ = √Δ, ω = √δ.
pub const METRIC: &str = "hf_metric";
/// λ₁, λ₂: eigenvalues of 𝕀⁻¹∇²φ.
pub const EIGENVALUES: &str = "hf_eigenvalues";
/// λ = λ₁λ₂.
pub const EIGENVALUE_PRODUCT: &str = "hf_eigenvalue_product";
/// σ₁, σ₂: the principal membrane stresses, kN/m.
pub const STRESSES: &str = "hf_stresses";
/// ā₁, ā₂ (unit eigenvectors) and b̄ᵢ = 𝕀āᵢ.
pub const FRAME: &str = "hf_frame";
/// c̄ᵢ = ∇²z āᵢ (the conjugacy set C7).
pub const CONJUGACY: &str = "hf_conjugacy";

/// How a vertex is held (thesis fig. 5.9).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VertexKind {
    Interior,
    /// Physically supported, z fixed (red in fig. 5.9).
    SupportedFixedZ,
    /// Physically supported, z free (yellow).
    SupportedFreeZ,
    /// An unsupported boundary: no traction across it (eq. 3.11; blue).
    Unsupported,
}

impl VertexKind {
    pub fn supported(self) -> bool {
        matches!(self, Self::SupportedFixedZ | Self::SupportedFreeZ)
    }
}

/// A least-squares derivative stencil at one vertex: the rows of (HᵀH)⁻¹Hᵀ, so that the
/// derivatives are Σ_w pinv[k][w]·(f(w) − f(v)) (eq. 5.15), and H itself for the fit rows.
#[derive(Debug, Clone)]
pub struct Stencil {
    pub neighbours: Vec<usize>,
    /// Per neighbour: its row of H (dx, dy [, ½dx², dxdy, ½dy²]).
    pub h: Vec<Vec<f64>>,
    /// dim × neighbours.
    pub pinv: Vec<Vec<f64>>,
}

/// Loads of the height field: the panel weight ρh per surface area and the member weight
/// μ(|σ₁| + |σ₂|) per surface area of a fully stressed structure (§5.6.1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FieldLoads {
    /// ρh, kN/m² of surface.
    pub panel_kn_per_m2: f64,
    /// μ = steel weight density / allowable stress, 1/m (78.5 kN/m³ / 235 MPa ≈ 3.3·10⁻⁴).
    pub mu_per_m: f64,
}

/// The fixed data of a height-field design, shared by all its constraint sets.
#[derive(Component, Debug, Clone)]
pub struct HeightField {
    pub kind: Vec<VertexKind>,
    /// 1-ring stencils (first derivatives of the φ second derivatives, set C2).
    pub ring1: Vec<Stencil>,
    /// 2-ring stencils (first and second derivatives of z, set C1).
    pub ring2: Vec<Stencil>,
    /// Plan area of influence: a third of the vertex star (§5.6.3), m².
    pub area: Vec<f64>,
    /// Unit plan tangent of the boundary at boundary vertices.
    pub tangent: Vec<Option<DVec2>>,
    pub loads: FieldLoads,
    /// Plan diameter, m: the unit of curvature (1/span) and of stress gradients.
    pub span: f64,
    /// The stress unit P₀ (kN/m): the mean load times the span.
    pub stress_scale: f64,
}

impl HeightField {
    pub fn new(
        mesh: &PolyMesh,
        positions: &[DVec3],
        supports: &[Support],
        loads: FieldLoads,
    ) -> Result<Self, String> {
        let n = mesh.n_vertices();
        if !mesh.is_triangle_mesh() {
            return Err("a height-field design needs a triangle mesh".into());
        }
        if supports.len() != n {
            return Err(format!("{} supports for {n} vertices", supports.len()));
        }
        if !(loads.panel_kn_per_m2 > 0.0 && loads.panel_kn_per_m2.is_finite()) {
            return Err(format!(
                "the panel load must be positive (got {} kN/m²)",
                loads.panel_kn_per_m2
            ));
        }
        if !(loads.mu_per_m >= 0.0 && loads.mu_per_m.is_finite()) {
            return Err(format!("μ must be ≥ 0 (got {} 1/m)", loads.mu_per_m));
        }
        let plan = |v: usize| DVec2::new(positions[v].x, positions[v].y);
        let kind: Vec<VertexKind> = (0..n)
            .map(|v| match supports[v] {
                Support::Fixed | Support::Gliding { z_fixed: true } => VertexKind::SupportedFixedZ,
                Support::Gliding { z_fixed: false } => VertexKind::SupportedFreeZ,
                Support::Free if mesh.is_boundary_vertex(v) => VertexKind::Unsupported,
                Support::Free => VertexKind::Interior,
            })
            .collect();
        if !kind.iter().any(|k| k.supported()) {
            return Err("no vertex is supported: a gridshell under gravity needs supports".into());
        }
        let mut area = vec![0.0; n];
        for f in mesh.faces() {
            let (a, b, c) = (plan(f[0]), plan(f[1]), plan(f[2]));
            let ar = 0.5 * (b - a).perp_dot(c - a);
            if ar.abs() < 1e-14 {
                return Err(format!(
                    "face ({}, {}, {}) is degenerate in plan: the design must be a height field",
                    f[0], f[1], f[2]
                ));
            }
            for &v in f {
                area[v] += ar.abs() / 3.0;
            }
        }
        let mut tangent = vec![None; n];
        for l in mesh.boundary_loops() {
            let k = l.len();
            for i in 0..k {
                let t = (plan(l[(i + 1) % k]) - plan(l[(i + k - 1) % k])).normalize_or_zero();
                tangent[l[i]] = Some(t);
            }
        }
        let stencil = |v: usize, second: bool| -> Result<Stencil, String> {
            let dim = if second { 5 } else { 2 };
            let mut ring = vec![v];
            let mut seen = std::collections::HashSet::from([v]);
            let mut frontier = vec![v];
            let rings = if second { 2 } else { 1 };
            let mut depth = 0;
            loop {
                let mut next = Vec::new();
                for &u in &frontier {
                    for w in mesh.vertex_neighbors(u) {
                        if seen.insert(w) {
                            next.push(w);
                            ring.push(w);
                        }
                    }
                }
                depth += 1;
                frontier = next;
                if depth >= rings && ring.len() > 2 * dim {
                    let s = fit(v, &ring[1..], dim, &plan);
                    if let Some(s) = s {
                        return Ok(s);
                    }
                }
                if frontier.is_empty() || depth > 6 {
                    return Err(format!(
                        "vertex {v}: its neighbourhood cannot fit {} derivatives",
                        if second { "second" } else { "first" }
                    ));
                }
            }
        };
        let ring1 = (0..n)
            .map(|v| stencil(v, false))
            .collect::<Result<_, _>>()?;
        let ring2 = (0..n).map(|v| stencil(v, true)).collect::<Result<_, _>>()?;
        let (mut lo, mut hi) = (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY));
        for v in 0..n {
            lo = lo.min(plan(v));
            hi = hi.max(plan(v));
        }
        let span = (hi - lo).length();
        let stress_scale = (loads.panel_kn_per_m2 * span).max(f64::MIN_POSITIVE);
        Ok(Self {
            kind,
            ring1,
            ring2,
            area,
            tangent,
            loads,
            span,
            stress_scale,
        })
    }

    /// The load scale of the equilibrium rows: ρh plus the member weight at P₀.
    pub fn load_scale(&self) -> f64 {
        self.loads.panel_kn_per_m2 + 2.0 * self.loads.mu_per_m * self.stress_scale
    }
}

fn fit(v: usize, nbrs: &[usize], dim: usize, plan: &dyn Fn(usize) -> DVec2) -> Option<Stencil> {
    let o = plan(v);
    let h: Vec<Vec<f64>> = nbrs
        .iter()
        .map(|&w| {
            let d = plan(w) - o;
            if dim == 2 {
                vec![d.x, d.y]
            } else {
                vec![d.x, d.y, 0.5 * d.x * d.x, d.x * d.y, 0.5 * d.y * d.y]
            }
        })
        .collect();
    // Columns scaled to O(1) so the conditioning test means something.
    let r = nbrs.iter().map(|&w| plan(w).distance(o)).sum::<f64>() / nbrs.len() as f64;
    let col_scale: Vec<f64> = (0..dim).map(|k| if k < 2 { r } else { r * r }).collect();
    let hm = DMatrix::from_fn(nbrs.len(), dim, |i, k| h[i][k] / col_scale[k]);
    let hth = hm.transpose() * &hm;
    let eig = SymmetricEigen::new(hth.clone());
    let (mn, mx) = eig
        .eigenvalues
        .iter()
        .fold((f64::INFINITY, 0f64), |(a, b), &e| (a.min(e), b.max(e)));
    if mn <= 1e-6 * mx {
        return None;
    }
    let inv = hth.try_inverse()?;
    let p = inv * hm.transpose();
    let pinv = (0..dim)
        .map(|k| (0..nbrs.len()).map(|i| p[(k, i)] / col_scale[k]).collect())
        .collect();
    Some(Stencil {
        neighbours: nbrs.to_vec(),
        h,
        pinv,
    })
}

/// Declares every block of the height-field unknowns (each set calls it: any subset of the
/// sets has the whole layout, and declaring twice is a no-op).
pub fn declare(field: &HeightField, n: usize, layout: &mut LayoutBuilder) {
    let (s, p) = (field.span, field.stress_scale);
    layout.add(Z_GRADIENT, n, 2, 1.0);
    layout.add(Z_HESSIAN, n, 3, 1.0 / s);
    layout.add(STRESS_HESSIAN, n, 3, p);
    layout.add(STRESS_GRADIENT, n, 6, p / s);
    layout.add(METRIC, n, 6, 1.0);
    layout.add(EIGENVALUES, n, 2, p);
    layout.add(EIGENVALUE_PRODUCT, n, 1, p * p);
    layout.add(STRESSES, n, 2, p);
    layout.add(FRAME, n, 8, 1.0);
    layout.add(CONJUGACY, n, 4, 1.0 / s);
}

/// Columns of one vertex's height-field unknowns.
#[derive(Debug, Clone, Copy)]
pub struct VertexCols {
    pub z: usize,
    pub zg: usize,
    pub zh: usize,
    pub p: usize,
    pub dp: usize,
    pub m: usize,
    pub lam: usize,
    pub lamp: usize,
    pub sig: usize,
    pub fr: usize,
    pub cj: usize,
}

impl VertexCols {
    pub const I11: usize = 0;
    pub const I12: usize = 1;
    pub const I22: usize = 2;
    pub const DELTA: usize = 3;
    pub const SQRT_DELTA: usize = 4;
    pub const OMEGA: usize = 5;

    pub fn a(&self, i: usize) -> usize {
        self.fr + 2 * i
    }
    pub fn b(&self, i: usize) -> usize {
        self.fr + 4 + 2 * i
    }
    pub fn c(&self, i: usize) -> usize {
        self.cj + 2 * i
    }
}

pub struct FieldBlocks<'a> {
    blocks: [&'a Block; 10],
    positions: &'a Block,
}

impl<'a> FieldBlocks<'a> {
    pub fn new(layout: &'a Layout) -> Option<Self> {
        let b = |n: &str| layout.block(n);
        Some(Self {
            blocks: [
                b(Z_GRADIENT)?,
                b(Z_HESSIAN)?,
                b(STRESS_HESSIAN)?,
                b(STRESS_GRADIENT)?,
                b(METRIC)?,
                b(EIGENVALUES)?,
                b(EIGENVALUE_PRODUCT)?,
                b(STRESSES)?,
                b(FRAME)?,
                b(CONJUGACY)?,
            ],
            positions: layout.positions(),
        })
    }

    pub fn at(&self, v: usize) -> VertexCols {
        let c = |i: usize| self.blocks[i].col(v, 0);
        VertexCols {
            z: self.positions.col(v, 2),
            zg: c(0),
            zh: c(1),
            p: c(2),
            dp: c(3),
            m: c(4),
            lam: c(5),
            lamp: c(6),
            sig: c(7),
            fr: c(8),
            cj: c(9),
        }
    }
}

/// Eigen decomposition of the pencil (P, 𝕀): P a = λ 𝕀 a with |a| = 1, λ₁ ≥ λ₂.
pub fn pencil_eigen(p: Matrix2<f64>, metric: Matrix2<f64>) -> ([f64; 2], [DVec2; 2]) {
    // 𝕀^{-1/2} P 𝕀^{-1/2} is symmetric with the same eigenvalues; a = 𝕀^{-1/2} u.
    let e = SymmetricEigen::new(metric);
    let inv_sqrt = e.eigenvectors
        * Matrix2::from_diagonal(&e.eigenvalues.map(|l| 1.0 / l.sqrt()))
        * e.eigenvectors.transpose();
    let s = SymmetricEigen::new(inv_sqrt * p * inv_sqrt);
    let mut idx = [0, 1];
    if s.eigenvalues[1] > s.eigenvalues[0] {
        idx = [1, 0];
    }
    let vec = |k: usize| {
        let a = inv_sqrt * s.eigenvectors.column(k);
        DVec2::new(a[0], a[1]).normalize()
    };
    (
        [s.eigenvalues[idx[0]], s.eigenvalues[idx[1]]],
        [vec(idx[0]), vec(idx[1])],
    )
}

/// Sets every derivative variable consistent with the heights in `x` and with the stress
/// ∇²φ = −p₀·Id, p₀ balancing the mean load (the solver's start: all sets hold except the
/// equilibrium and the fits of φ, which the first steps fix).
pub fn initialize(field: &HeightField, layout: &Layout, x: &mut [f64]) {
    let Some(fb) = FieldBlocks::new(layout) else {
        return;
    };
    let n = field.kind.len();
    let cols: Vec<VertexCols> = (0..n).map(|v| fb.at(v)).collect();
    for v in 0..n {
        let c = cols[v];
        let s = &field.ring2[v];
        for k in 0..5 {
            let val: f64 = s
                .neighbours
                .iter()
                .zip(&s.pinv[k])
                .map(|(&w, &a)| a * (x[cols[w].z] - x[c.z]))
                .sum();
            let col = if k < 2 { c.zg + k } else { c.zh + k - 2 };
            x[col] = val;
        }
        let (zx, zy) = (x[c.zg], x[c.zg + 1]);
        let delta = 1.0 + zx * zx + zy * zy;
        x[c.m] = 1.0 + zx * zx;
        x[c.m + 1] = zx * zy;
        x[c.m + 2] = 1.0 + zy * zy;
        x[c.m + 3] = delta;
        x[c.m + 4] = delta.sqrt();
        x[c.m + 5] = delta.sqrt().sqrt();
    }
    // p₀ from Σ A·(−p₀)·tr∇²z·(−1) = Σ A·ρ̄ with the panel load (and μ|σ| ≈ 2μp₀√Δ).
    let (mut lhs, mut rhs_panel, mut rhs_mu) = (0.0, 0.0, 0.0);
    for (c, &a) in cols.iter().zip(&field.area) {
        let d = x[c.m + 4];
        lhs += -a * (x[c.zh] + x[c.zh + 2]);
        rhs_panel += a * d * field.loads.panel_kn_per_m2;
        rhs_mu += a * d * d * 2.0 * field.loads.mu_per_m;
    }
    let p0 = if lhs - rhs_mu > 1e-9 * lhs.abs().max(1e-300) {
        rhs_panel / (lhs - rhs_mu)
    } else {
        field.stress_scale
    };
    for c in &cols {
        x[c.p] = -p0;
        x[c.p + 1] = 0.0;
        x[c.p + 2] = -p0;
        x[c.dp..c.dp + 6].fill(0.0);
        write_eigen(c, x);
    }
}

/// λᵢ, λ, σᵢ, āᵢ, b̄ᵢ, c̄ᵢ of one vertex from its ∇²φ, 𝕀 and ∇²z.
fn write_eigen(c: &VertexCols, x: &mut [f64]) {
    let p = Matrix2::new(x[c.p], x[c.p + 1], x[c.p + 1], x[c.p + 2]);
    let metric = Matrix2::new(x[c.m], x[c.m + 1], x[c.m + 1], x[c.m + 2]);
    let hz = Matrix2::new(x[c.zh], x[c.zh + 1], x[c.zh + 1], x[c.zh + 2]);
    let (lam, a) = pencil_eigen(p, metric);
    let d = x[c.m + 4];
    for i in 0..2 {
        x[c.lam + i] = lam[i];
        x[c.sig + i] = d * lam[i];
        let av = nalgebra::Vector2::new(a[i].x, a[i].y);
        let b = metric * av;
        let cc = hz * av;
        x[c.a(i)] = av[0];
        x[c.a(i) + 1] = av[1];
        x[c.b(i)] = b[0];
        x[c.b(i) + 1] = b[1];
        x[c.c(i)] = cc[0];
        x[c.c(i) + 1] = cc[1];
    }
    x[c.lamp] = lam[0] * lam[1];
}
