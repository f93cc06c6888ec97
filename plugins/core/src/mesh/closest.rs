//! Exact closest points on triangles and segments (shared by the search trees of closeness
//! and remeshing).

use super::DVec3;

/// Closest point of triangle `abc` to `p` (Ericson, Real-Time Collision Detection §5.1.5).
pub fn closest_on_triangle(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> DVec3 {
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(ap), ac.dot(ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return a;
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(bp), ac.dot(bp));
    if d3 >= 0.0 && d4 <= d3 {
        return b;
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return a + ab * (d1 / (d1 - d3));
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(cp), ac.dot(cp));
    if d6 >= 0.0 && d5 <= d6 {
        return c;
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return a + ac * (d2 / (d2 - d6));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
    }
    let denom = va + vb + vc;
    if denom.abs() < f64::MIN_POSITIVE {
        // Degenerate (zero-area) triangle: nearest of its vertices.
        return [a, b, c]
            .into_iter()
            .min_by(|x, y| x.distance(p).total_cmp(&y.distance(p)))
            .unwrap_or(a);
    }
    let (v, w) = (vb / denom, vc / denom);
    a + ab * v + ac * w
}

/// Closest point on segment `ab`.
pub fn closest_on_segment(p: DVec3, a: DVec3, b: DVec3) -> DVec3 {
    let d = b - a;
    let len2 = d.length_squared();
    if len2 == 0.0 {
        return a;
    }
    a + d * ((p - a).dot(d) / len2).clamp(0.0, 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn regions_of_a_triangle() {
        let (a, b, c) = (DVec3::ZERO, DVec3::X, DVec3::Y);
        // Face region: the vertical projection.
        let q = closest_on_triangle(DVec3::new(0.2, 0.3, 5.0), a, b, c);
        assert!((q - DVec3::new(0.2, 0.3, 0.0)).length() < 1e-15);
        // Vertex and edge regions.
        assert_eq!(closest_on_triangle(DVec3::new(-1.0, -1.0, 0.0), a, b, c), a);
        let e = closest_on_triangle(DVec3::new(1.0, 1.0, 0.0), a, b, c);
        assert!((e - DVec3::new(0.5, 0.5, 0.0)).length() < 1e-15);
        // A degenerate triangle answers its nearest vertex instead of NaN.
        let d = closest_on_triangle(DVec3::new(3.0, 0.1, 0.0), a, b, b);
        assert!(d.is_finite());
        assert_eq!(closest_on_segment(DVec3::new(2.0, 1.0, 0.0), a, b), b);
        assert_eq!(
            closest_on_segment(DVec3::new(0.5, 1.0, 0.0), a, b),
            DVec3::new(0.5, 0.0, 0.0)
        );
    }
}
