//! Gradient entries of the recurring row shapes, so terms write `(column, ∂φ/∂x)` lists once.

use crate::mesh::DVec3;

/// Sums the entries of a repeated column into one (sorted by column): a row's k entries cost
/// k²/2 products in the normal matrix, so a vertex written once per edge of its ring is cheaper
/// written once.
pub fn merge_repeated(entries: &mut Vec<(usize, f64)>) {
    entries.sort_unstable_by_key(|&(c, _)| c);
    entries.dedup_by(|next, kept| {
        let same = next.0 == kept.0;
        if same {
            kept.1 += next.1;
        }
        same
    });
}

/// Entries of ∂(g·u)/∂u for a 3-vector unknown u at `cols`.
#[inline]
pub fn vec3(cols: [usize; 3], g: DVec3) -> [(usize, f64); 3] {
    [(cols[0], g.x), (cols[1], g.y), (cols[2], g.z)]
}

/// The row c·q·(v − v₀) = 0 that holds a vertex's motion along the unit direction `q`
/// (`moved` = v − v₀, `cols` v's columns): the tangential rows of the targets that keep
/// vertices on the normal line through their start. Returns (entries, value).
#[inline]
pub fn along(cols: [usize; 3], q: DVec3, moved: DVec3, c: f64) -> ([(usize, f64); 3], f64) {
    (vec3(cols, c * q), c * q.dot(moved))
}

/// Entries of ∂(g·(a − b))/∂(a, b) for 3-vector unknowns a, b.
#[inline]
pub fn difference(a: [usize; 3], b: [usize; 3], g: DVec3) -> [(usize, f64); 6] {
    [
        (a[0], g.x),
        (a[1], g.y),
        (a[2], g.z),
        (b[0], -g.x),
        (b[1], -g.y),
        (b[2], -g.z),
    ]
}

/// The bilinear equation φ = n·(a − b)·s = 0 with n, a, b 3-vector unknowns given as
/// (columns, value), e.g. a face normal orthogonal to an edge (s = 1/L). Returns (entries, φ).
#[inline]
pub fn dot_difference(
    (nc, n): ([usize; 3], DVec3),
    (ac, a): ([usize; 3], DVec3),
    (bc, b): ([usize; 3], DVec3),
    s: f64,
) -> ([(usize, f64); 9], f64) {
    let d = (a - b) * s;
    let mut e = [(0, 0.0); 9];
    e[..3].copy_from_slice(&vec3(nc, d));
    e[3..].copy_from_slice(&difference(ac, bc, n * s));
    (e, n.dot(d))
}

/// The angle θ ∈ [0, π] between vectors a and b and its gradients ∂θ/∂a, ∂θ/∂b:
/// (â cos θ − b̂)/(|a| sin θ) and (b̂ cos θ − â)/(|b| sin θ). Where the angle is 0 or π (or a
/// vector vanishes) the gradients are zero: the angle is not differentiable there, and zero
/// keeps a row's pattern while the step control deals with the kink.
pub fn angle_gradient(a: DVec3, b: DVec3) -> (f64, DVec3, DVec3) {
    let theta = crate::mesh::angle_between(a, b);
    let (la, lb) = (a.length(), b.length());
    let s = theta.sin();
    if la == 0.0 || lb == 0.0 || s < 1e-12 {
        return (theta, DVec3::ZERO, DVec3::ZERO);
    }
    let (ua, ub, c) = (a / la, b / lb, theta.cos());
    (theta, (ua * c - ub) / (la * s), (ub * c - ua) / (lb * s))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn angle_gradient_matches_central_differences() {
        let (a, b) = (DVec3::new(1.0, 0.2, -0.3), DVec3::new(-0.4, 1.1, 0.5));
        let (theta, ga, gb) = angle_gradient(a, b);
        assert!((theta - crate::mesh::angle_between(a, b)).abs() < 1e-15);
        let h = 1e-6;
        for k in 0..3 {
            let e = [DVec3::X, DVec3::Y, DVec3::Z][k] * h;
            let da = (crate::mesh::angle_between(a + e, b) - crate::mesh::angle_between(a - e, b))
                / (2.0 * h);
            let db = (crate::mesh::angle_between(a, b + e) - crate::mesh::angle_between(a, b - e))
                / (2.0 * h);
            assert!(
                (da - ga[k]).abs() < 1e-8 && (db - gb[k]).abs() < 1e-8,
                "{k}"
            );
        }
        // Right angle between the axes: moving b towards a closes it at rate 1/|b|.
        let (t, _, gb) = angle_gradient(DVec3::X, 2.0 * DVec3::Y);
        assert!((t - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
        assert!((gb - DVec3::new(-0.5, 0.0, 0.0)).length() < 1e-15);
        assert_eq!(angle_gradient(DVec3::X, DVec3::X).1, DVec3::ZERO);
    }

    #[test]
    fn dot_difference_gradient_matches_hand_derivation() {
        let n = DVec3::new(0.0, 0.0, 1.0);
        let (a, b) = (DVec3::new(1.0, 0.0, 0.5), DVec3::new(0.0, 0.0, 0.0));
        let (e, phi) = dot_difference(([0, 1, 2], n), ([3, 4, 5], a), ([6, 7, 8], b), 2.0);
        assert_eq!(phi, 1.0); // n·(a − b)·2
        assert_eq!(&e[..3], &[(0, 2.0), (1, 0.0), (2, 1.0)]); // (a − b)·s
        assert_eq!(e[5], (5, 2.0)); // ∂/∂a_z = n_z s
        assert_eq!(e[8], (8, -2.0)); // ∂/∂b_z = −n_z s
    }

    #[test]
    fn repeated_columns_merge_into_one_entry() {
        let mut e = vec![(4, 1.0), (2, 0.5), (4, -3.0), (7, 2.0), (2, 0.25)];
        merge_repeated(&mut e);
        assert_eq!(e, vec![(2, 0.75), (4, -2.0), (7, 2.0)]);
    }
}
