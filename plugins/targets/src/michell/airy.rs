//! Step 2 (thesis §5.4.3, Proposition 7): extend the boundary strip's φ into the polygon so that
//! the total absolute isotropic curvature ∫|κ₁ⁱ| + |κ₂ⁱ| — the volume σ·V of the optimal
//! truss-like continuum — is least.
//!
//! φ is piecewise linear on the [`Domain`]; its curvature lives in the kinks kₑ across the
//! edges (the jump of ∇φ across e along the edge normal; across a boundary side, against the
//! strip's gradient). Eq. 5.10 reads Σₑ ℓₑ|kₑ| as the volume of the truss on the triangulation's
//! edges; that truss can only follow the mesh's directions. The continuum measure is taken per
//! vertex instead: Ĥᵢ = Σ_{e∋i} ½ℓₑkₑ nₑnₑᵀ, the integral of the Hessian over the vertex's
//! share (Σᵢ Ĥᵢ = ∫ Hess φ), and the target is Σᵢ ‖Ĥᵢ‖_* (trace norm: |λ₁| + |λ₂|) plus a
//! small share η of Σₑ ℓₑ|kₑ| that keeps kinks from cancelling inside a ring. Both are convex;
//! IRLS (eq. 5.16's reweighting, on the trace norm: ‖H‖_* ≈ tr(H W H), W = (H² + ε²)^{-½}
//! frozen) turns each round into one sparse SPD solve.

use super::case::MichellCase;
use super::domain::Domain;
use super::strip::AiryStrip;
use glam::DVec2;
use nervi_core::curvature::symmetric_eigen2;
use nervi_core::mesh::polygon::distance_to_segment;
use nervi_core::solver::{Factor, Ordering, SymmetricPattern};

/// Smallest IRLS ε, relative to the mean |Ĥ| of the least-squares start.
pub const EPS_FLOOR: f64 = 1e-3;
/// ε shrinks by this factor per round.
pub const EPS_DECAY: f64 = 0.7;

/// Share of the edge-kink measure in the target.
pub const KINK_SHARE: f64 = 0.02;

#[derive(Debug, Clone)]
pub struct AiryOptions {
    pub max_rounds: usize,
    /// Stop when the target changes by less than this (relative) between rounds.
    pub tolerance: f64,
}

impl Default for AiryOptions {
    fn default() -> Self {
        Self {
            max_rounds: 400,
            tolerance: 1e-5,
        }
    }
}

/// The extended potential and what it says about the optimal continuum.
#[derive(Debug, Clone)]
pub struct AirySolution {
    /// φ per domain vertex.
    pub phi: Vec<f64>,
    /// Ĥᵢ per vertex as (xx, xy, yy), integrated over the vertex's share.
    pub hessian: Vec<[f64; 3]>,
    /// Kink per domain edge (boundary edges against the strip), positive in tension.
    pub kink: Vec<f64>,
    /// Σᵢ ‖Ĥᵢ‖_* / σ: the volume of the optimal continuum this potential describes.
    pub continuum_volume: f64,
    /// Σₑ ℓₑ|kₑ| / σ: the volume of the truss on the triangulation's edges (in equilibrium
    /// with the forces by construction, so never below the optimum).
    pub edge_truss_volume: f64,
    /// Σₑ ℓₑkₑ / σ: tension minus compression volume of that truss (Maxwell: Σ F·x / σ).
    pub edge_truss_signed_volume: f64,
    pub rounds: usize,
    /// Target per round (σ × volume units), for the convergence plot.
    pub history: Vec<f64>,
}

/// A kink as an affine form in the unknown φ values: Σ c·φ[v] + constant.
#[derive(Debug, Clone, Default)]
struct Affine {
    terms: Vec<(usize, f64)>,
    constant: f64,
}

impl Affine {
    fn add(&mut self, v: usize, c: f64) {
        match self.terms.iter_mut().find(|(u, _)| *u == v) {
            Some(t) => t.1 += c,
            None => self.terms.push((v, c)),
        }
    }
}

/// Per edge: its kink form, length and unit normal.
struct EdgeForms {
    kink: Vec<Affine>,
    length: Vec<f64>,
    normal: Vec<DVec2>,
}

fn quarter_turn(v: DVec2) -> DVec2 {
    DVec2::new(-v.y, v.x)
}

/// ∇φ on face f = Σ φ_v ∇λ_v, ∇λ_a = R(c − b)/(2A) for the counter-clockwise triangle (a, b, c).
fn face_gradient_terms(d: &Domain, f: usize) -> [(usize, DVec2); 3] {
    let t = d.data.mesh.face(f);
    let (a, b, c) = (t[0], t[1], t[2]);
    let (pa, pb, pc) = (d.plan(a), d.plan(b), d.plan(c));
    let two_area = (pb - pa).perp_dot(pc - pa);
    [
        (a, quarter_turn(pc - pb) / two_area),
        (b, quarter_turn(pa - pc) / two_area),
        (c, quarter_turn(pb - pa) / two_area),
    ]
}

fn edge_forms(case: &MichellCase, d: &Domain, strip: &AiryStrip) -> Result<EdgeForms, String> {
    let m = &d.data.mesh;
    let ne = m.n_edges();
    let poly = &case.polygon;
    let tol = 1e-9 * case.diameter();
    let (mut kink, mut length, mut normal) = (
        vec![Affine::default(); ne],
        vec![0.0; ne],
        vec![DVec2::ZERO; ne],
    );
    for e in 0..ne {
        let h = m.edge_halfedge(e);
        // The half-edge with a face on its left (counter-clockwise faces).
        let h = if m.he_face(h).is_some() {
            h
        } else {
            m.he_twin(h)
        };
        let (u, v) = (m.he_origin(h), m.he_target(h));
        let k = m.he_face(h).expect("one side has a face");
        let dir = d.plan(v) - d.plan(u);
        length[e] = dir.length();
        // Right-hand normal of u → v: out of face k.
        let n = DVec2::new(dir.y, -dir.x) / length[e];
        normal[e] = n;
        let mut form = Affine::default();
        for (w, g) in face_gradient_terms(d, k) {
            form.add(w, -g.dot(n));
        }
        match m.he_face(m.he_twin(h)) {
            Some(l) => {
                for (w, g) in face_gradient_terms(d, l) {
                    form.add(w, g.dot(n));
                }
            }
            None => {
                let mid = 0.5 * (d.plan(u) + d.plan(v));
                let side = (0..poly.len())
                    .find(|&i| distance_to_segment(mid, poly[i], poly[(i + 1) % poly.len()]) <= tol)
                    .ok_or_else(|| format!("boundary edge {e} lies on no side"))?;
                form.constant += strip.gradient[side].dot(n);
            }
        }
        kink[e] = form;
    }
    Ok(EdgeForms {
        kink,
        length,
        normal,
    })
}

/// Trace norm of a symmetric 2×2 (xx, xy, yy).
pub fn trace_norm(h: [f64; 3]) -> f64 {
    let (l1, l2) = eigenvalues(h);
    l1.abs() + l2.abs()
}

pub fn eigenvalues([a, b, c]: [f64; 3]) -> (f64, f64) {
    let ([l1, l2], _) = symmetric_eigen2(a, b, c);
    (l1, l2)
}

/// Unit eigenvector of the larger eigenvalue.
pub fn first_eigenvector([a, b, c]: [f64; 3]) -> DVec2 {
    symmetric_eigen2(a, b, c).1
}

/// IRLS weight matrix of tr(H W H) in (xx, xy, yy): W = (H² + ε²)^{-½}.
fn irls_metric(h: [f64; 3], eps: f64) -> [[f64; 3]; 3] {
    let (l1, l2) = eigenvalues(h);
    let q = first_eigenvector(h);
    let (w1, w2) = (
        1.0 / (l1 * l1 + eps * eps).sqrt(),
        1.0 / (l2 * l2 + eps * eps).sqrt(),
    );
    // W = w1 q qᵀ + w2 q⊥ q⊥ᵀ.
    let (p, qq, r) = (
        w1 * q.x * q.x + w2 * q.y * q.y,
        (w1 - w2) * q.x * q.y,
        w1 * q.y * q.y + w2 * q.x * q.x,
    );
    // tr(HWH) = p(a² + b²) + 2q(ab + bc) + r(b² + c²).
    [[p, qq, 0.0], [qq, p + r, qq], [0.0, qq, r]]
}

/// One least-squares block of the target: r affine forms (r = 3 for a vertex's Ĥ in (xx, xy,
/// yy), 1 for a kink) over the free columns `cols`, F (r × k, row-major) and the constants c
/// with the fixed (boundary) φ folded in, and the slots of its lower-triangle pairs.
struct LsBlock {
    cols: Vec<usize>,
    f: Vec<f64>,
    c: Vec<f64>,
    slots: Vec<usize>,
}

impl LsBlock {
    fn new(forms: &[&Affine], index: &[usize], phi: &[f64]) -> Self {
        let mut cols: Vec<usize> = forms
            .iter()
            .flat_map(|f| f.terms.iter().map(|t| t.0))
            .filter(|&v| index[v] != usize::MAX)
            .map(|v| index[v])
            .collect();
        cols.sort_unstable();
        cols.dedup();
        let k = cols.len();
        let mut f = vec![0.0; forms.len() * k];
        let mut c = vec![0.0; forms.len()];
        for (r, form) in forms.iter().enumerate() {
            c[r] = form.constant;
            for &(v, cv) in &form.terms {
                if index[v] == usize::MAX {
                    c[r] += cv * phi[v];
                } else {
                    let a = cols.binary_search(&index[v]).expect("collected above");
                    f[r * k + a] += cv;
                }
            }
        }
        Self {
            cols,
            f,
            c,
            slots: Vec::new(),
        }
    }

    fn value(&self, x: &[f64], r: usize) -> f64 {
        let k = self.cols.len();
        self.c[r]
            + (0..k)
                .map(|a| self.f[r * k + a] * x[self.cols[a]])
                .sum::<f64>()
    }

    fn pairs(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        (0..self.cols.len()).flat_map(move |a| (0..=a).map(move |b| (self.cols[a], self.cols[b])))
    }

    /// Adds Fᵀ M F to the matrix values and −Fᵀ M c to the right-hand side.
    fn accumulate(&self, m: &[f64], values: &mut [f64], rhs: &mut [f64]) {
        let (k, r) = (self.cols.len(), self.c.len());
        // G = M F (r × k), then K = Fᵀ G.
        let mut g = vec![0.0; r * k];
        for i in 0..r {
            for j in 0..r {
                let mij = m[i * r + j];
                if mij != 0.0 {
                    for a in 0..k {
                        g[i * k + a] += mij * self.f[j * k + a];
                    }
                }
            }
        }
        let mc: Vec<f64> = (0..r)
            .map(|i| (0..r).map(|j| m[i * r + j] * self.c[j]).sum())
            .collect();
        let mut slot = 0;
        for a in 0..k {
            rhs[self.cols[a]] -= (0..r).map(|i| self.f[i * k + a] * mc[i]).sum::<f64>();
            for b in 0..=a {
                values[self.slots[slot]] += (0..r)
                    .map(|i| self.f[i * k + a] * g[i * k + b])
                    .sum::<f64>();
                slot += 1;
            }
        }
    }
}

pub fn solve(
    case: &MichellCase,
    d: &Domain,
    strip: &AiryStrip,
    opts: &AiryOptions,
) -> Result<AirySolution, String> {
    let m = &d.data.mesh;
    let nv = m.n_vertices();
    let forms = edge_forms(case, d, strip)?;
    // Boundary values from the strip; the unknowns are the interior vertices.
    let mut phi = vec![0.0; nv];
    let mut index = vec![usize::MAX; nv];
    let mut free = Vec::new();
    for v in 0..nv {
        match d.side[v] {
            Some(s) => phi[v] = strip.value(s, d.plan(v)),
            None => {
                index[v] = free.len();
                free.push(v);
            }
        }
    }
    let n_free = free.len();
    // Per vertex, its Ĥ's three components as affine forms.
    let hess_forms: Vec<[Affine; 3]> = (0..nv)
        .map(|i| {
            let mut h: [Affine; 3] = Default::default();
            for hh in m.vertex_outgoing(i) {
                let e = m.he_edge(hh);
                let (n, l) = (forms.normal[e], forms.length[e]);
                let nn = [n.x * n.x, n.x * n.y, n.y * n.y];
                for (k, c) in nn.iter().enumerate() {
                    let s = 0.5 * l * c;
                    for &(v, cv) in &forms.kink[e].terms {
                        h[k].add(v, s * cv);
                    }
                    h[k].constant += s * forms.kink[e].constant;
                }
            }
            h
        })
        .collect();
    let mut vertex_blocks: Vec<LsBlock> = hess_forms
        .iter()
        .map(|h| LsBlock::new(&[&h[0], &h[1], &h[2]], &index, &phi))
        .collect();
    let mut kink_blocks: Vec<LsBlock> = forms
        .kink
        .iter()
        .map(|k| LsBlock::new(&[k], &index, &phi))
        .collect();
    // One pattern for all rounds.
    let entries: Vec<(usize, usize)> = vertex_blocks
        .iter()
        .chain(&kink_blocks)
        .flat_map(|b| b.pairs())
        .collect();
    let (pattern, slots) = SymmetricPattern::from_entries(n_free, &entries);
    let mut at = 0;
    for b in vertex_blocks.iter_mut().chain(kink_blocks.iter_mut()) {
        let n = b.pairs().count();
        b.slots = slots[at..at + n].to_vec();
        at += n;
    }
    let mut factor = if n_free > 0 {
        Some(Factor::analyse(&pattern, Ordering::Auto, true)?)
    } else {
        None
    };
    let mut x: Vec<f64> = free.iter().map(|&v| phi[v]).collect();
    let hessians = |x: &[f64]| -> Vec<[f64; 3]> {
        vertex_blocks
            .iter()
            .map(|b| [b.value(x, 0), b.value(x, 1), b.value(x, 2)])
            .collect()
    };
    let kinks = |x: &[f64]| -> Vec<f64> { kink_blocks.iter().map(|b| b.value(x, 0)).collect() };
    let target = |h: &[[f64; 3]], k: &[f64]| -> f64 {
        h.iter().map(|&x| trace_norm(x)).sum::<f64>()
            + KINK_SHARE
                * k.iter()
                    .zip(&forms.length)
                    .map(|(k, l)| l * k.abs())
                    .sum::<f64>()
    };
    let scale = case.forces.iter().map(|f| f.length()).sum::<f64>() * case.diameter();
    let mut history = Vec::new();
    let mut eps_h = f64::INFINITY; // first round: W = I (least squares on the Hessians)
    let mut floor = 0.0;
    let mut rounds = 0;
    let mut values = vec![0.0; pattern.nnz()];
    let mut rhs = vec![0.0; n_free];
    for round in 0..opts.max_rounds {
        rounds = round + 1;
        let h = hessians(&x);
        let k = kinks(&x);
        values.iter_mut().for_each(|v| *v = 0.0);
        rhs.iter_mut().for_each(|v| *v = 0.0);
        for (b, &hi) in vertex_blocks.iter().zip(&h) {
            let w = if eps_h.is_finite() {
                irls_metric(hi, eps_h)
            } else {
                [[1.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 1.0]]
            };
            b.accumulate(&w.concat(), &mut values, &mut rhs);
        }
        let eps_k = eps_h / case.edge;
        for (e, b) in kink_blocks.iter().enumerate() {
            let w = if eps_k.is_finite() {
                KINK_SHARE * forms.length[e] / (k[e] * k[e] + eps_k * eps_k).sqrt()
            } else {
                KINK_SHARE * forms.length[e] / case.edge
            };
            b.accumulate(&[w], &mut values, &mut rhs);
        }
        if let Some(f) = factor.as_mut() {
            let diag_mean = (0..n_free)
                .map(|j| values[pattern.diag_slot(j)])
                .sum::<f64>()
                / n_free as f64;
            for j in 0..n_free {
                values[pattern.diag_slot(j)] += 1e-12 * diag_mean;
            }
            f.factorize(&pattern, &values)
                .map_err(|_| "the Airy system is not positive definite".to_string())?;
            x.copy_from_slice(&rhs);
            f.solve_in_place(&mut x);
        }
        let h = hessians(&x);
        let k = kinks(&x);
        let t = target(&h, &k);
        if !t.is_finite() {
            return Err("the Airy potential diverged".into());
        }
        // ε starts at the mean |Ĥ| of the least-squares potential and shrinks to FLOOR of it:
        // smaller, and the vertices without stress (most of an optimum) weigh 1/ε and the
        // system loses its digits.
        if !eps_h.is_finite() {
            let mean = h.iter().map(|&x| trace_norm(x)).sum::<f64>() / nv as f64;
            floor = EPS_FLOOR * mean.max(1e-300 * scale);
            eps_h = mean.max(floor);
        } else {
            eps_h = (EPS_DECAY * eps_h).max(floor);
        }
        let done = history
            .last()
            .is_some_and(|&last: &f64| (last - t).abs() <= opts.tolerance * t.max(1e-300))
            && eps_h <= 1.01 * floor;
        history.push(t);
        if done {
            break;
        }
    }
    for (j, &v) in free.iter().enumerate() {
        phi[v] = x[j];
    }
    let h = hessians(&x);
    let k = kinks(&x);
    let sigma = case.sigma;
    Ok(AirySolution {
        continuum_volume: h.iter().map(|&x| trace_norm(x)).sum::<f64>() / sigma,
        edge_truss_volume: k
            .iter()
            .zip(&forms.length)
            .map(|(k, l)| l * k.abs())
            .sum::<f64>()
            / sigma,
        edge_truss_signed_volume: k.iter().zip(&forms.length).map(|(k, l)| l * k).sum::<f64>()
            / sigma,
        phi,
        hessian: h,
        kink: k,
        rounds,
        history,
    })
}
