//! Initial force densities: regularized least squares on the initial geometry.
//!
//! With positions and loads fixed, nodal equilibrium is linear in w: B s = t, one 3-row block
//! per free vertex, s = w / W₀ (scaled unknowns), B's column for edge ij the unit-free edge
//! vector (vᵢ − vⱼ)/L at i and its negative at j, t = (0, 0, loadᵢ / P̄). We minimize
//! |B s − t|² + α²|s|² by conjugate gradients on the normal equations (BᵀB + α²I) s = Bᵀt,
//! matrix-free (two passes over the edges per iteration). Starting from s = 0, CG stays in the
//! range of Bᵀ, so underdetermined parts (edges between supports, symmetric redundancy) get the
//! minimum-norm answer; α bounds s where the geometry cannot carry the load (|s| ≤ |t|/2α).
//! The solver's steps remove the O(α²) bias afterwards.

use nervi_core::mesh::{DVec3, PolyMesh};

/// Tikhonov factor α (in scaled units).
const ALPHA: f64 = 1e-3;
const MAX_ITERATIONS: usize = 2000;
const RELATIVE_TOLERANCE: f64 = 1e-12;
/// Bound on |s| = |w| / W₀ after the solve.
const MAX_SCALED: f64 = 1e3;

/// Force densities (physical units) by the least squares of the module docs. `free[v]`: vertex
/// `v` has an equilibrium equation; `loads`: kN per vertex on `p`; `load_scale` P̄ (kN),
/// `length_scale` L (m).
pub(crate) fn least_squares(
    mesh: &PolyMesh,
    p: &[DVec3],
    free: &[bool],
    loads: &[f64],
    load_scale: f64,
    length_scale: f64,
) -> Vec<f64> {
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
    let alpha2 = ALPHA * ALPHA;
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
    let mut q = vec![0.0; n];
    let mut s = vec![0.0; n];
    let mut res = bt;
    let mut dir = res.clone();
    let rr0 = dot(&res, &res);
    let mut rr = rr0;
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
    let w_scale = load_scale / length_scale;
    s.iter()
        .map(|&v| {
            let v = if v.is_finite() { v } else { 0.0 };
            v.clamp(-MAX_SCALED, MAX_SCALED) * w_scale
        })
        .collect()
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
        let w = least_squares(&m.mesh, &m.positions, &free, &loads, load, 1.0);
        for (e, [i, j]) in m.mesh.edges().enumerate() {
            if i == 4 || j == 4 {
                // Tikhonov bias is O(α²) relative.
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
        let w = least_squares(&g.mesh, &g.positions, &free, &[1.0; 9], 1.0, 1.0);
        assert!(w.iter().all(|&v| v == 0.0), "{w:?}");
    }
}
