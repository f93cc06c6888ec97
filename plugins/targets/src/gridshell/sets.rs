//! The constraint sets C1–C8 of thesis §5.6.1, the boundary conditions of fig. 5.9 and
//! §5.6.4, and the target of eq. 5.17, as solver terms on a [`HeightField`] design. Every row
//! is a polynomial of degree ≤ 2 ([`Poly`]), scaled to be dimensionless by the span (m), the
//! stress unit P₀ (kN/m) and the load unit (kN/m²).

use super::field::{FieldBlocks, HeightField, VertexCols, VertexKind, declare, initialize};
use super::quadratic::Poly;
use bevy_ecs::prelude::*;
use nervi_core::prelude::*;
use nervi_core::solver::{LayoutBuilder, RowSink};
use std::sync::Mutex;

type Emit<'a> = dyn FnMut(Poly, f64) + 'a;

fn field<'w>(design: &DesignRef<'w>) -> Option<&'w HeightField> {
    design.get::<HeightField>()
}

fn declare_for(design: &DesignRef, layout: &mut LayoutBuilder) {
    if let Some(f) = field(design) {
        declare(f, design.mesh.n_vertices(), layout);
    }
}

fn check_field(design: &DesignRef, layout: &Layout) -> Result<(), String> {
    let f = field(design)
        .ok_or("needs a height-field design (HeightField), which only `nervi gridshell` builds")?;
    if f.kind.len() != design.mesh.n_vertices() {
        return Err("the height field was built for another mesh".into());
    }
    FieldBlocks::new(layout)
        .map(|_| ())
        .ok_or_else(|| "the height-field unknowns are missing".into())
}

/// Runs `per_vertex` over the vertices in parallel; each emits its rows as (poly, scale).
fn fill(
    design: &DesignRef,
    x: &Vars,
    out: &mut Rows,
    per_vertex: &(dyn Fn(&HeightField, &VertexCols, usize, &FieldBlocks, &mut Emit) + Sync),
) {
    let Some(f) = field(design) else { return };
    let Some(fb) = FieldBlocks::new(x.layout) else {
        return;
    };
    out.par_fill(design.mesh.n_vertices(), |v, sink: &mut RowSink| {
        let c = fb.at(v);
        let mut emit = |p: Poly, s: f64| {
            let (e, phi) = p.eval(x.x, s);
            sink.push(&e, phi);
        };
        per_vertex(f, &c, v, &fb, &mut emit);
    });
}

/// RMS of a set's rows (dimensionless, as the solver sees them): table 5.1's residual column.
fn rms_of(design: &DesignRef, rows: impl Fn(&mut Rows)) -> Option<f64> {
    field(design)?;
    let mut out = Rows::new();
    rows(&mut out);
    let n = out.len();
    (n > 0).then(|| (out.values().map(|v| v * v).sum::<f64>() / n as f64).sqrt())
}

macro_rules! field_set {
    ($(#[$doc:meta])* $ty:ident, $name:literal, $desc:literal, $rows:ident) => {
        $(#[$doc])*
        #[derive(Component, Debug, Clone, PartialEq)]
        pub struct $ty {
            pub weight: f64,
        }

        impl Default for $ty {
            fn default() -> Self {
                Self { weight: 1.0 }
            }
        }

        impl Constraint for $ty {
            const NAME: &'static str = $name;
            const DESCRIPTION: &'static str = $desc;
            const METRICS: &'static [&'static str] = &[concat!($name, "_rms")];

            fn weight(&self) -> f64 {
                self.weight
            }

            fn set_weight(&mut self, weight: f64) {
                self.weight = weight;
            }

            fn variables(&self, design: &DesignRef, layout: &mut LayoutBuilder) {
                declare_for(design, layout)
            }

            fn check(&self, design: &DesignRef, layout: &Layout) -> Result<(), String> {
                check_field(design, layout)
            }

            fn rows(&self, design: &DesignRef, x: &Vars, out: &mut Rows) {
                fill(design, x, out, &$rows)
            }

            fn metrics(&self, design: &DesignRef, x: &Vars, out: &mut Metrics) {
                if let Some(r) = rms_of(design, |o| fill(design, x, o, &$rows)) {
                    out.push(Self::NAME, concat!($name, "_rms"), concat!($name, " RMS residual"), r, "");
                }
            }
        }
    };
}

/// Rows x − (HᵀH)⁻¹Hᵀr (the normal equations of eq. 5.15 solved for x) and Hx − r (the
/// fit itself), for the derivatives `x` of the values `f` over a stencil; `x_unit` and
/// `f_unit` make them dimensionless.
fn fit_rows(
    s: &super::field::Stencil,
    derivative: &dyn Fn(usize) -> usize,
    value: &dyn Fn(usize) -> usize,
    v: usize,
    x_unit: &dyn Fn(usize) -> f64,
    f_unit: f64,
    emit: &mut Emit,
) {
    for (k, pinv) in s.pinv.iter().enumerate() {
        let mut p = Poly::new().l(1.0, derivative(k));
        let mut sum = 0.0;
        for (&w, &a) in s.neighbours.iter().zip(pinv) {
            p = p.l(-a, value(w));
            sum += a;
        }
        emit(p.l(sum, value(v)), 1.0 / x_unit(k));
    }
    for (&w, h) in s.neighbours.iter().zip(&s.h) {
        let mut p = Poly::new().l(-1.0, value(w)).l(1.0, value(v));
        for (k, &hk) in h.iter().enumerate() {
            p = p.l(hk, derivative(k));
        }
        emit(p, FIT_ROWS_WEIGHT / f_unit);
    }
}

/// Weight of the fit rows Hx = r relative to the normal equations (thesis eq. 5.15): at 1 the
/// over-determined fits held every other set at 10⁻³–10⁻² RMS on the square case; at 0 the
/// third derivatives go unpenalized and the target gains less (1,133 against 999 kN·m at
/// 40 steps).
pub const FIT_ROWS_WEIGHT: f64 = 0.1;

fn c1_rows(f: &HeightField, c: &VertexCols, v: usize, fb: &FieldBlocks, emit: &mut Emit) {
    let d = |k: usize| if k < 2 { c.zg + k } else { c.zh + k - 2 };
    let z = |w: usize| fb.at(w).z;
    let unit = |k: usize| if k < 2 { 1.0 } else { 1.0 / f.span };
    fit_rows(&f.ring2[v], &d, &z, v, &unit, f.span / 100.0, emit);
}

fn c2_rows(f: &HeightField, c: &VertexCols, v: usize, fb: &FieldBlocks, emit: &mut Emit) {
    let p0 = f.stress_scale;
    for j in 0..3 {
        let d = |k: usize| c.dp + 2 * j + k;
        let psi = |w: usize| fb.at(w).p + j;
        fit_rows(&f.ring1[v], &d, &psi, v, &|_| p0 / f.span, p0, emit);
    }
}

fn c3_rows(f: &HeightField, c: &VertexCols, _v: usize, _fb: &FieldBlocks, emit: &mut Emit) {
    let s = f.span / f.stress_scale;
    // φ_xxy = φ_xyx, φ_xyy = φ_yyx.
    emit(Poly::new().l(1.0, c.dp + 1).l(-1.0, c.dp + 2), s);
    emit(Poly::new().l(1.0, c.dp + 3).l(-1.0, c.dp + 4), s);
}

fn c4_rows(_f: &HeightField, c: &VertexCols, _v: usize, _fb: &FieldBlocks, emit: &mut Emit) {
    let (zx, zy, m) = (c.zg, c.zg + 1, c.m);
    let (i11, i12, i22) = (
        m + VertexCols::I11,
        m + VertexCols::I12,
        m + VertexCols::I22,
    );
    let (dl, sd, om) = (
        m + VertexCols::DELTA,
        m + VertexCols::SQRT_DELTA,
        m + VertexCols::OMEGA,
    );
    // eq. 2.8, 2.9 (Δ = 1 + z_x² + z_y² = I₁₁ + I₂₂ − 1), δ² = Δ, ω² = δ.
    emit(Poly::new().l(1.0, i11).k(-1.0).q(-1.0, zx, zx), 1.0);
    emit(Poly::new().l(1.0, i12).q(-1.0, zx, zy), 1.0);
    emit(Poly::new().l(1.0, i22).k(-1.0).q(-1.0, zy, zy), 1.0);
    emit(Poly::new().l(1.0, dl).l(-1.0, i11).l(-1.0, i22).k(1.0), 1.0);
    emit(Poly::new().q(1.0, sd, sd).l(-1.0, dl), 1.0);
    emit(Poly::new().q(1.0, om, om).l(-1.0, sd), 1.0);
}

fn c5_rows(f: &HeightField, c: &VertexCols, _v: usize, _fb: &FieldBlocks, emit: &mut Emit) {
    let p0 = f.stress_scale;
    let m = c.m;
    let (i11, i12, i22, dl, sd) = (m, m + 1, m + 2, m + 3, m + 4);
    let (pxx, pxy, pyy) = (c.p, c.p + 1, c.p + 2);
    let (l1, l2) = (c.lam, c.lam + 1);
    // Δ(λ₁ + λ₂) = tr(adj 𝕀 ∇²φ) and Δλ = det ∇²φ: tr and det of 𝕀⁻¹∇²φ, times Δ.
    emit(
        Poly::new()
            .q(1.0, dl, l1)
            .q(1.0, dl, l2)
            .q(-1.0, i22, pxx)
            .q(2.0, i12, pxy)
            .q(-1.0, i11, pyy),
        1.0 / p0,
    );
    emit(
        Poly::new()
            .q(1.0, dl, c.lamp)
            .q(-1.0, pxx, pyy)
            .q(1.0, pxy, pxy),
        1.0 / (p0 * p0),
    );
    emit(Poly::new().l(1.0, c.lamp).q(-1.0, l1, l2), 1.0 / (p0 * p0));
    // σᵢ = δλᵢ: the principal stresses are the eigenvalues of √Δ 𝕀⁻¹∇²φ (eq. 3.14). (The
    // thesis's C5 prints δσᵢ = λᵢ, which contradicts eq. 3.14 and eq. 5.17.)
    for i in 0..2 {
        emit(
            Poly::new().l(1.0, c.sig + i).q(-1.0, sd, c.lam + i),
            1.0 / p0,
        );
    }
}

fn c6_rows(f: &HeightField, c: &VertexCols, _v: usize, _fb: &FieldBlocks, emit: &mut Emit) {
    let p0 = f.stress_scale;
    let (pxx, pxy, pyy) = (c.p, c.p + 1, c.p + 2);
    let (i11, i12, i22) = (c.m, c.m + 1, c.m + 2);
    for i in 0..2 {
        let (a, b, l) = (c.a(i), c.b(i), c.lam + i);
        // ∇²φ āᵢ = λᵢ b̄ᵢ, b̄ᵢ = 𝕀āᵢ, |āᵢ| = 1.
        emit(
            Poly::new().q(1.0, pxx, a).q(1.0, pxy, a + 1).q(-1.0, l, b),
            1.0 / p0,
        );
        emit(
            Poly::new()
                .q(1.0, pxy, a)
                .q(1.0, pyy, a + 1)
                .q(-1.0, l, b + 1),
            1.0 / p0,
        );
        emit(
            Poly::new().l(1.0, b).q(-1.0, i11, a).q(-1.0, i12, a + 1),
            1.0,
        );
        emit(
            Poly::new()
                .l(1.0, b + 1)
                .q(-1.0, i12, a)
                .q(-1.0, i22, a + 1),
            1.0,
        );
        emit(Poly::new().q(1.0, a, a).q(1.0, a + 1, a + 1).k(-1.0), 1.0);
    }
    // ā₁ᵀb̄₂ = ā₂ᵀb̄₁ = 0: 𝕀-orthogonal.
    for (i, j) in [(0, 1), (1, 0)] {
        let (a, b) = (c.a(i), c.b(j));
        emit(Poly::new().q(1.0, a, b).q(1.0, a + 1, b + 1), 1.0);
    }
}

fn c7_rows(f: &HeightField, c: &VertexCols, _v: usize, _fb: &FieldBlocks, emit: &mut Emit) {
    let s = f.span;
    let (zxx, zxy, zyy) = (c.zh, c.zh + 1, c.zh + 2);
    for i in 0..2 {
        let (a, cc) = (c.a(i), c.c(i));
        emit(
            Poly::new().l(1.0, cc).q(-1.0, zxx, a).q(-1.0, zxy, a + 1),
            s,
        );
        emit(
            Poly::new()
                .l(1.0, cc + 1)
                .q(-1.0, zxy, a)
                .q(-1.0, zyy, a + 1),
            s,
        );
    }
    // eq. 2.11: ā₁ᵀ∇²z ā₂ = ā₁ᵀc̄₂ = 0.
    let (a, cc) = (c.a(0), c.c(1));
    emit(Poly::new().q(1.0, a, cc).q(1.0, a + 1, cc + 1), s);
}

fn free_edge_rows(f: &HeightField, c: &VertexCols, v: usize, _fb: &FieldBlocks, emit: &mut Emit) {
    if f.kind[v] != VertexKind::Unsupported {
        return;
    }
    let Some(t) = f.tangent[v] else { return };
    // eq. 3.11 S𝕀b̄ = 0 with 𝕀b̄ ⟂ t̄ reduces to ∇²φ t̄ = 0 (adj ∇²φ = R∇²φRᵀ).
    let (pxx, pxy, pyy) = (c.p, c.p + 1, c.p + 2);
    let s = 1.0 / f.stress_scale;
    emit(Poly::new().l(t.x, pxx).l(t.y, pxy), s);
    emit(Poly::new().l(t.x, pxy).l(t.y, pyy), s);
}

fn boundary_alignment_rows(
    f: &HeightField,
    c: &VertexCols,
    v: usize,
    _fb: &FieldBlocks,
    emit: &mut Emit,
) {
    let Some(t) = f.tangent[v] else { return };
    // §5.6.4: (t̄ᵀ𝕀ā₁)(t̄ᵀ𝕀ā₂) = (t̄·b̄₁)(t̄·b̄₂) = 0.
    let (b1, b2) = (c.b(0), c.b(1));
    let t = [t.x, t.y];
    let mut p = Poly::new();
    for (i, ti) in t.iter().enumerate() {
        for (j, tj) in t.iter().enumerate() {
            p = p.q(ti * tj, b1 + i, b2 + j);
        }
    }
    emit(p, 1.0);
}

field_set!(
    /// C1: first and second derivatives of z over 2-rings (eq. 5.15).
    FitHeight,
    "hf_fit_height",
    "height field C1: ∇z, ∇²z fitted over 2-rings (thesis eq. 5.15)",
    c1_rows
);
field_set!(
    /// C2: gradients of φ_xx, φ_xy, φ_yy over 1-rings (eq. 5.15).
    FitStress,
    "hf_fit_stress",
    "height field C2: gradients of ∇²φ fitted over 1-rings (thesis eq. 5.15)",
    c2_rows
);
field_set!(
    /// C3: symmetric third derivatives of φ (∇²φ is a Hessian: S̄ is divergence-free).
    StressSymmetry,
    "hf_stress_symmetry",
    "height field C3: φ_xxy = φ_xyx, φ_xyy = φ_yyx",
    c3_rows
);
field_set!(
    /// C4: 𝕀, Δ, δ = √Δ, ω = √δ.
    MetricSet,
    "hf_metric",
    "height field C4: first fundamental form 𝕀, Δ = det 𝕀, δ² = Δ, ω² = δ",
    c4_rows
);
field_set!(
    /// C5: eigenvalues of 𝕀⁻¹∇²φ, their product and the principal stresses.
    EigenvalueSet,
    "hf_eigenvalues",
    "height field C5: λ₁, λ₂ of 𝕀⁻¹∇²φ, λ = λ₁λ₂, σᵢ = δλᵢ",
    c5_rows
);
field_set!(
    /// C6: unit, 𝕀-orthogonal eigenvectors of 𝕀⁻¹∇²φ.
    EigenvectorSet,
    "hf_eigenvectors",
    "height field C6: ∇²φ āᵢ = λᵢ𝕀āᵢ, |āᵢ| = 1, ā₁ᵀ𝕀ā₂ = 0",
    c6_rows
);
field_set!(
    /// C7 (optional): stress directions conjugate on the surface (eq. 2.11), hence principal.
    StressCurvatureAlignment,
    "hf_alignment",
    "height field C7: principal stress directions conjugate on the surface (eq. 2.11)",
    c7_rows
);
field_set!(
    /// Unsupported boundary (fig. 5.9, blue): no traction across it (eq. 3.11).
    FreeEdge,
    "hf_free_edge",
    "height field: unsupported boundary carries no traction (eq. 3.11)",
    free_edge_rows
);
field_set!(
    /// §5.6.4: the boundary is a principal stress line.
    BoundaryAlignment,
    "hf_boundary_alignment",
    "height field: principal stress directions along the boundary (§5.6.4)",
    boundary_alignment_rows
);

/// IRLS factors per vertex and principal stress, frozen at the start of each step. State,
/// not settings: a clone starts afresh and every two compare equal, so that the terms holding
/// it compare and clone by their weight.
#[derive(Debug, Default)]
struct Reweighting(Mutex<Vec<[f64; 2]>>);

impl Clone for Reweighting {
    fn clone(&self) -> Self {
        Self::default()
    }
}

impl PartialEq for Reweighting {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl Reweighting {
    fn set(&self, w: Vec<[f64; 2]>) {
        *self.0.lock().unwrap_or_else(|e| e.into_inner()) = w;
    }
    fn get(&self) -> Vec<[f64; 2]> {
        self.0.lock().unwrap_or_else(|e| e.into_inner()).clone()
    }
}

/// ε of eq. 5.16, relative to P₀².
pub const IRLS_EPSILON: f64 = 1e-4;

fn stresses(design: &DesignRef, x: &Vars) -> Option<Vec<[f64; 2]>> {
    let fb = FieldBlocks::new(x.layout)?;
    Some(
        (0..design.mesh.n_vertices())
            .map(|v| {
                let c = fb.at(v);
                [x.x[c.sig], x.x[c.sig + 1]]
            })
            .collect(),
    )
}

/// C8: vertical equilibrium (eq. 3.13) at every vertex that is not supported,
/// z_xx φ_yy − 2z_xy φ_xy + z_yy φ_xx = ρ̄, with ρ̄ = δ(μ(|σ₁| + |σ₂|) + ρh) (the fully
/// stressed members' weight and the panels, per plan area). |σᵢ| is sᵢσᵢ with sᵢ =
/// σᵢ⁰/√(σᵢ⁰² + ε) frozen per step (eq. 5.16's reweighting, linear in σ so the row stays
/// quadratic). It also holds the plan of every vertex and the height of the z-fixed
/// supports, and starts the unknowns.
#[derive(Component, Debug, Default, Clone, PartialEq)]
pub struct FieldEquilibrium {
    pub weight: f64,
    signs: Reweighting,
}

impl FieldEquilibrium {
    pub fn new(weight: f64) -> Self {
        Self {
            weight,
            signs: Reweighting::default(),
        }
    }

    fn rows_with(&self, design: &DesignRef, x: &Vars, out: &mut Rows) {
        let signs = self.signs.get();
        fill(design, x, out, &|f, c, v, _fb, emit| {
            if f.kind[v].supported() {
                return;
            }
            let s = signs.get(v).copied().unwrap_or([-1.0, -1.0]);
            let (zxx, zxy, zyy) = (c.zh, c.zh + 1, c.zh + 2);
            let (pxx, pxy, pyy) = (c.p, c.p + 1, c.p + 2);
            let sd = c.m + VertexCols::SQRT_DELTA;
            let mu = f.loads.mu_per_m;
            emit(
                Poly::new()
                    .q(1.0, zxx, pyy)
                    .q(-2.0, zxy, pxy)
                    .q(1.0, zyy, pxx)
                    .l(-f.loads.panel_kn_per_m2, sd)
                    .q(-mu * s[0], sd, c.sig)
                    .q(-mu * s[1], sd, c.sig + 1),
                1.0 / f.load_scale(),
            );
        });
    }
}

impl Constraint for FieldEquilibrium {
    const NAME: &'static str = "hf_equilibrium";
    const DESCRIPTION: &'static str =
        "height field C8: vertical equilibrium under panel and member weight (eq. 3.13, 5.16)";
    const METRICS: &'static [&'static str] = &["hf_equilibrium_rms", "hf_load_kn"];

    fn weight(&self) -> f64 {
        self.weight
    }

    fn set_weight(&mut self, weight: f64) {
        self.weight = weight;
    }

    fn variables(&self, design: &DesignRef, layout: &mut LayoutBuilder) {
        declare_for(design, layout)
    }

    fn check(&self, design: &DesignRef, layout: &Layout) -> Result<(), String> {
        check_field(design, layout)
    }

    fn initialize(&self, design: &DesignRef, layout: &Layout, x: &mut [f64]) {
        if let Some(f) = field(design) {
            initialize(f, layout, x);
        }
    }

    fn held(&self, design: &DesignRef, layout: &Layout, out: &mut Vec<(usize, f64)>) {
        let Some(f) = field(design) else { return };
        let b = layout.positions();
        for v in 0..design.mesh.n_vertices() {
            let p = design.initial[v];
            out.push((b.col(v, 0), p.x));
            out.push((b.col(v, 1), p.y));
            if f.kind[v] == VertexKind::SupportedFixedZ {
                out.push((b.col(v, 2), p.z));
            }
        }
    }

    fn begin_step(&self, design: &DesignRef, x: &Vars) -> bool {
        let (Some(f), Some(s)) = (field(design), stresses(design, x)) else {
            return false;
        };
        let eps = IRLS_EPSILON * f.stress_scale * f.stress_scale;
        self.signs.set(
            s.iter()
                .map(|s| s.map(|si| si / (si * si + eps).sqrt()))
                .collect(),
        );
        true
    }

    fn rows(&self, design: &DesignRef, x: &Vars, out: &mut Rows) {
        self.rows_with(design, x, out)
    }

    fn metrics(&self, design: &DesignRef, x: &Vars, out: &mut Metrics) {
        let Some(f) = field(design) else { return };
        if let Some(r) = rms_of(design, |o| self.rows_with(design, x, o)) {
            out.push(
                Self::NAME,
                "hf_equilibrium_rms",
                "hf_equilibrium RMS residual",
                r,
                "",
            );
        }
        if let Some(fb) = FieldBlocks::new(x.layout) {
            let load: f64 = (0..f.kind.len())
                .map(|v| {
                    let c = fb.at(v);
                    let d = x.x[c.m + VertexCols::SQRT_DELTA];
                    let s = x.x[c.sig].abs() + x.x[c.sig + 1].abs();
                    f.area[v] * d * (f.loads.panel_kn_per_m2 + f.loads.mu_per_m * s)
                })
                .sum();
            out.push(
                Self::NAME,
                "hf_load_kn",
                "total load (panels + members)",
                load,
                "kN",
            );
        }
    }
}

/// The target of eq. 5.17: Σᵥ Aᵥ(w₁σ₁² + w₂σ₂²) with wᵢ = 1/√(σᵢ⁰² + ε) frozen per step
/// (eq. 5.16), i.e. ∫|σ₁| + |σ₂| over the surface: the volume of a fully stressed
/// structure times its allowable stress.
#[derive(Component, Debug, Default, Clone, PartialEq)]
pub struct FieldVolume {
    pub weight: f64,
    weights: Reweighting,
}

/// Weight of [`FieldVolume`] when none is given (the energy rows are O(1) per vertex). On the
/// bundled square (40 steps): at 10⁻² the solve settles on the constraints and the target
/// stops gaining (∫|σ| 1,615 kN·m with a handle, the same at 100 steps); at 0.1–0.2 the sets
/// stay 10⁻² off and the quad gridshell comes out heavier although ∫|σ| reads lower.
pub const VOLUME_WEIGHT: f64 = 5e-2;

impl FieldVolume {
    pub fn new(weight: f64) -> Self {
        Self {
            weight,
            weights: Reweighting::default(),
        }
    }

    fn rows_with(&self, design: &DesignRef, x: &Vars, out: &mut Rows) {
        let w = self.weights.get();
        fill(design, x, out, &|f, c, v, _fb, emit| {
            let mean_area = f.area.iter().sum::<f64>() / f.area.len() as f64;
            let wv = w.get(v).copied().unwrap_or([1.0, 1.0]);
            for (i, wi) in wv.iter().enumerate() {
                emit(
                    Poly::new().l(1.0, c.sig + i),
                    (f.area[v] / mean_area * wi).sqrt() / f.stress_scale,
                );
            }
        });
    }
}

impl Constraint for FieldVolume {
    const NAME: &'static str = "hf_volume";
    const DESCRIPTION: &'static str =
        "height field target: ∫|σ₁| + |σ₂| dA by IRLS (thesis eq. 5.14, 5.17)";
    const DEFAULT_WEIGHT: f64 = VOLUME_WEIGHT;
    const METRICS: &'static [&'static str] = &["hf_stress_integral_knm"];

    fn weight(&self) -> f64 {
        self.weight
    }

    fn set_weight(&mut self, weight: f64) {
        self.weight = weight;
    }

    fn variables(&self, design: &DesignRef, layout: &mut LayoutBuilder) {
        declare_for(design, layout)
    }

    fn check(&self, design: &DesignRef, layout: &Layout) -> Result<(), String> {
        check_field(design, layout)
    }

    fn begin_step(&self, design: &DesignRef, x: &Vars) -> bool {
        let (Some(f), Some(s)) = (field(design), stresses(design, x)) else {
            return false;
        };
        let p0 = f.stress_scale;
        self.weights.set(
            s.iter()
                .map(|s| s.map(|si| 1.0 / ((si / p0).powi(2) + IRLS_EPSILON).sqrt()))
                .collect(),
        );
        true
    }

    fn rows(&self, design: &DesignRef, x: &Vars, out: &mut Rows) {
        self.rows_with(design, x, out)
    }

    fn metrics(&self, design: &DesignRef, x: &Vars, out: &mut Metrics) {
        let (Some(f), Some(fb)) = (field(design), FieldBlocks::new(x.layout)) else {
            return;
        };
        out.push(
            Self::NAME,
            "hf_stress_integral_knm",
            "∫|σ₁| + |σ₂| dA (× 1/σ: steel volume)",
            stress_integral(f, &fb, x.x),
            "kN·m",
        );
    }
}

/// ∫|σ₁| + |σ₂| dA = Σᵥ Aᵥ δᵥ (|σ₁| + |σ₂|) (plan area times δ is surface area).
pub fn stress_integral(f: &HeightField, fb: &FieldBlocks, x: &[f64]) -> f64 {
    (0..f.kind.len())
        .map(|v| {
            let c = fb.at(v);
            f.area[v] * x[c.m + VertexCols::SQRT_DELTA] * (x[c.sig].abs() + x[c.sig + 1].abs())
        })
        .sum()
}
