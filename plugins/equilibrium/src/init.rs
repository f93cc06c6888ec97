//! Initial force densities: regularized least squares on the initial geometry.
//!
//! With positions and loads fixed, nodal equilibrium is linear in w: B s = t, one 3-row block
//! per free vertex, s = w / W₀ (scaled unknowns), B's column for edge ij the unit-free edge
//! vector (vᵢ − vⱼ)/L at i and its negative at j, t = (0, 0, loadᵢ / P̄). We minimize
//! |B s − t|² + α²|s − s̄ 1ₐ|² by conjugate gradients on the normal equations
//! (BᵀB + α²I) s = Bᵀt + α² s̄ 1ₐ, matrix-free (two passes over the edges per iteration), where
//! 1ₐ is 1 on the edges with a free end and s̄ = Wₜ/W₀ is the uniform force density that
//! balances the total load (`typical_force_density` in `constraint.rs`).
//!
//! Why the prior: on a noisy shape the noise dominates every vertex's edge differences, and a
//! plain fit (α → 0) shrinks towards zero (regression dilution: on a 70×70 dome with noise of a
//! third of a cell it gives a mean of 0.18 kN/m where the smooth dome needs 37). From there the
//! solver is trapped: the forces cannot grow while the noise is there, and the noise is not
//! worth smoothing while the forces are small. With the prior the fit starts at the force level
//! of the whole structure and the solver removes the noise. Edges between two supports appear
//! in no equation and stay 0. The fit's own residual is reported (`FitResidual`).

use crate::constraint::EquilibriumScales;
use crate::loads::{LoadModel, is_free};
use nervi_core::mesh::{DVec3, PolyMesh};
use nervi_core::solver::DesignRef;

/// Strength α of the pull towards the uniform force density (scaled units). Measured on the
/// paraboloid domes with noise of 20–35 % of a cell: α = 0.3 leaves the solver 5–19 steps to
/// the thesis criteria, α ≥ 3 2–4 steps; a larger α changes nothing more.
const ALPHA: f64 = 3.0;
/// Without a credible w̄ (saddles, flat designs): a tiny Tikhonov term that only bounds the
/// fit where the geometry cannot carry the load (|s| ≤ |t|/2α); the solver removes its bias.
const PLAIN_ALPHA: f64 = 1e-3;
const MAX_ITERATIONS: usize = 2000;
const RELATIVE_TOLERANCE: f64 = 1e-12;

/// The initial fit and how well it balances the initial shape.
#[derive(Debug, Clone, PartialEq)]
pub struct InitialFit {
    /// Force densities, kN/m, per edge.
    pub w: Vec<f64>,
    /// Mean |Σⱼ wᵢⱼ(vᵢ − vⱼ) + pᵢ| over the free vertices, in % of P̄.
    pub mean_residual_pct: f64,
    /// The uniform force density w̄ that balances the total load, where credible (kN/m).
    pub uniform: Option<f64>,
    /// Scale of the force-density unknowns, kN/m: |w̄|, else the RMS of the fit (at least W₀).
    pub scale: f64,
    /// The rows' scales on the initial shape.
    pub scales: EquilibriumScales,
}

/// w̄ is credible when the height drops it divides by mostly agree in sign (a dome, a vault,
/// a hanging net); on a saddle they cancel and w̄ means nothing.
const CREDIBLE_DROP: f64 = 0.5;
/// Bound on the scale in units of W₀ (a near-flat design would make w̄ unbounded).
const MAX_SCALE_OVER_W0: f64 = 1e4;

/// The uniform force density w̄ that balances the total load on the free vertices: with w
/// uniform, the bars between two free vertices cancel in the sum of the free vertices'
/// vertical equations, leaving w̄ Σ (z_free − z_supported) over the bars from a free to a
/// supported vertex = Σ loads. A per-vertex fit shrinks on noisy shapes (module docs); this
/// sum averages the noise of a whole row of vertices. `None` where not credible.
fn uniform_force_density(
    mesh: &PolyMesh,
    p: &[DVec3],
    free: &[bool],
    loads: &[f64],
) -> Option<f64> {
    let total: f64 = (0..mesh.n_vertices())
        .filter(|&v| free[v])
        .map(|v| loads[v])
        .sum();
    let (mut drop, mut size) = (0.0, 0.0);
    for [a, b] in mesh.edges() {
        let d = match (free[a], free[b]) {
            (true, false) => p[a].z - p[b].z,
            (false, true) => p[b].z - p[a].z,
            _ => continue,
        };
        drop += d;
        size += d.abs();
    }
    let w = total / drop;
    (w.is_finite() && drop.abs() >= CREDIBLE_DROP * size && size > 0.0).then_some(w)
}

/// The initial force densities of a design and the scale of their unknowns.
///
/// The scale matters as much as the values: with W₀ = P̄/L (often 40× below the real force
/// level) a unit change of a force density costs the solver as much as moving a vertex by an
/// edge length, so it moves the shape instead of the forces, and a noisy dome of 3 m rise ends
/// 1.3 m higher. Scaled by the force level itself, the forces and the shape move alike.
pub(crate) fn fit(design: &DesignRef, model: &LoadModel, sc: EquilibriumScales) -> InitialFit {
    let (mesh, p) = (design.mesh, design.initial);
    let free: Vec<bool> = (0..mesh.n_vertices())
        .map(|v| is_free(design.supports(), v))
        .collect();
    let loads = model.vertex_loads(mesh, p);
    let uniform = uniform_force_density(mesh, p, &free, &loads);
    let (prior, alpha) = match uniform {
        Some(w) => (w / sc.force_density, ALPHA),
        None => (0.0, PLAIN_ALPHA),
    };
    let (w, mean_residual_pct) =
        least_squares(mesh, p, &free, &loads, sc.load, sc.length, prior, alpha);
    let rms = {
        let active: Vec<f64> = mesh
            .edges()
            .zip(&w)
            .filter(|([a, b], _)| free[*a] || free[*b])
            .map(|(_, w)| w * w)
            .collect();
        (active.iter().sum::<f64>() / active.len().max(1) as f64).sqrt()
    };
    let level = uniform.map_or(rms, f64::abs);
    let w0 = sc.force_density;
    InitialFit {
        w,
        mean_residual_pct,
        uniform,
        scale: if level.is_finite() {
            level.clamp(w0, MAX_SCALE_OVER_W0 * w0)
        } else {
            w0
        },
        scales: sc,
    }
}

/// Force densities (physical units) by the least squares of the module docs. `free[v]`: vertex
/// `v` has an equilibrium equation; `loads`: kN per vertex on `p`; `load_scale` P̄ (kN),
/// `length_scale` L (m); `prior` s̄ (units of W₀ = P̄/L) and its weight `alpha`. Returns the
/// force densities (kN/m) and the fit's mean residual per free vertex (% of P̄).
#[allow(clippy::too_many_arguments)]
pub(crate) fn least_squares(
    mesh: &PolyMesh,
    p: &[DVec3],
    free: &[bool],
    loads: &[f64],
    load_scale: f64,
    length_scale: f64,
    prior: f64,
    alpha: f64,
) -> (Vec<f64>, f64) {
    let n = mesh.n_edges();
    let d: Vec<DVec3> = mesh
        .edges()
        .map(|[a, b]| (p[a] - p[b]) / length_scale)
        .collect();
    // out = BᵀB s, through r = B s per vertex.
    let mut r = vec![DVec3::ZERO; mesh.n_vertices()];
    let mut normal = |s: &[f64], out: &mut [f64]| {
        r.fill(DVec3::ZERO);
        for (e, [a, b]) in mesh.edges().enumerate() {
            r[a] += s[e] * d[e];
            r[b] -= s[e] * d[e];
        }
        for (e, [a, b]) in mesh.edges().enumerate() {
            let mut g = 0.0;
            if free[a] {
                g += d[e].dot(r[a]);
            }
            if free[b] {
                g -= d[e].dot(r[b]);
            }
            out[e] = g;
        }
    };
    // Bᵀt: only z components of t are non-zero.
    let bt: Vec<f64> = mesh
        .edges()
        .enumerate()
        .map(|(e, [a, b])| {
            let ta = if free[a] { loads[a] / load_scale } else { 0.0 };
            let tb = if free[b] { loads[b] / load_scale } else { 0.0 };
            d[e].z * (ta - tb)
        })
        .collect();
    let alpha2 = alpha * alpha;
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
    let prior = if prior.is_finite() { prior } else { 0.0 };
    let mut s: Vec<f64> = mesh
        .edges()
        .map(|[a, b]| if free[a] || free[b] { prior } else { 0.0 })
        .collect();
    let mut q = vec![0.0; n];
    // rhs = Bᵀt + α² s̄; residual = rhs − (BᵀB + α²) s0 = Bᵀt − BᵀB s0.
    normal(&s, &mut q);
    let mut res: Vec<f64> = bt.iter().zip(&q).map(|(b, q)| b - q).collect();
    let mut dir = res.clone();
    let rr0 = dot(&bt, &bt);
    let mut rr = dot(&res, &res);
    for _ in 0..MAX_ITERATIONS {
        // Also stops on a zero right-hand side (no load) or a NaN.
        if rr.is_nan() || rr <= RELATIVE_TOLERANCE * RELATIVE_TOLERANCE * rr0 {
            break;
        }
        normal(&dir, &mut q);
        for k in 0..n {
            q[k] += alpha2 * dir[k];
        }
        let step = rr / dot(&dir, &q);
        for k in 0..n {
            s[k] += step * dir[k];
            res[k] -= step * q[k];
        }
        let next = dot(&res, &res);
        let beta = next / rr;
        rr = next;
        for k in 0..n {
            dir[k] = res[k] + beta * dir[k];
        }
    }
    let bound = 1e3f64.max(10.0 * prior);
    for v in &mut s {
        *v = if v.is_finite() {
            v.clamp(-bound, bound)
        } else {
            0.0
        };
    }
    // The fit's residual per free vertex, |B s − t|, through the same pass as `normal`.
    let mut r = vec![DVec3::ZERO; mesh.n_vertices()];
    for (e, [a, b]) in mesh.edges().enumerate() {
        r[a] += s[e] * d[e];
        r[b] -= s[e] * d[e];
    }
    let (mut sum, mut count) = (0.0, 0usize);
    for v in (0..mesh.n_vertices()).filter(|&v| free[v]) {
        sum += (r[v] - DVec3::Z * loads[v] / load_scale).length();
        count += 1;
    }
    let w_scale = load_scale / length_scale;
    (
        s.iter().map(|&v| v * w_scale).collect(),
        if count > 0 {
            100.0 * sum / count as f64
        } else {
            0.0
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A free vertex above the origin on four bars to fixed corners: statically
    /// indeterminate once (4 bars, 3 equations); symmetry gives w = P/(4h), the minimum norm.
    #[test]
    fn pyramid_apex_gets_the_symmetric_minimum_norm_answer() {
        let (a, h, load) = (3.0, 2.0, 10.0);
        let m = crate::testutil::pyramid(a, h);
        let free = [false, false, false, false, true];
        let loads = [1.0, 1.0, 1.0, 1.0, load];
        // Prior: the uniform balance of the total load, 10 / (4h), in units of W₀ = 10.
        let w = least_squares(
            &m.mesh,
            &m.positions,
            &free,
            &loads,
            load,
            1.0,
            0.125,
            ALPHA,
        )
        .0;
        for (e, [i, j]) in m.mesh.edges().enumerate() {
            if i == 4 || j == 4 {
                // The prior balances the apex exactly, so the fit keeps it.
                assert!((w[e] - load / (4.0 * h)).abs() < 1e-5, "{w:?}");
            } else {
                assert_eq!(w[e], 0.0, "bars between supports carry nothing");
            }
        }
    }

    #[test]
    fn flat_geometry_gets_zero_not_nan() {
        let g = nervi_core::mesh::primitives::quad_grid(2, 2, 2.0, 2.0);
        let mut free = [false; 9];
        free[4] = true;
        let w = least_squares(
            &g.mesh,
            &g.positions,
            &free,
            &[1.0; 9],
            1.0,
            1.0,
            0.0,
            PLAIN_ALPHA,
        )
        .0;
        assert!(w.iter().all(|&v| v == 0.0), "{w:?}");
    }
}
