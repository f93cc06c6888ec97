//! Plane polygons (closed, as vertex lists): the Michell domains and the remesh's hole patches
//! test and triangulate them.

use glam::DVec2;

/// Largest distance between two vertices.
pub fn diameter(polygon: &[DVec2]) -> f64 {
    let mut d: f64 = 0.0;
    for a in polygon {
        for b in polygon {
            d = d.max(a.distance(*b));
        }
    }
    d
}

/// Signed area, positive counter-clockwise.
pub fn signed_area(polygon: &[DVec2]) -> f64 {
    let n = polygon.len();
    0.5 * (0..n)
        .map(|i| polygon[i].perp_dot(polygon[(i + 1) % n]))
        .sum::<f64>()
}

/// Proper crossing or touching of the segments ab and cd.
pub fn segments_cross(a: DVec2, b: DVec2, c: DVec2, d: DVec2) -> bool {
    let o = |p: DVec2, q: DVec2, r: DVec2| (q - p).perp_dot(r - p);
    let (d1, d2, d3, d4) = (o(c, d, a), o(c, d, b), o(a, b, c), o(a, b, d));
    if d1 == 0.0 && d2 == 0.0 {
        // Collinear: they cross where their projections overlap.
        let t = |p: DVec2| (p - a).dot(b - a);
        let (lo, hi) = (t(c).min(t(d)), t(c).max(t(d)));
        return hi >= 0.0 && lo <= (b - a).length_squared();
    }
    (d1 * d2 <= 0.0) && (d3 * d4 <= 0.0)
}

/// The first pair of sides (i, j), i < j, that are not neighbours and cross or touch.
pub fn crossing_sides(polygon: &[DVec2]) -> Option<(usize, usize)> {
    let n = polygon.len();
    (0..n).find_map(|i| {
        (i + 2..n)
            .filter(|&j| !(i == 0 && j == n - 1))
            .find(|&j| {
                segments_cross(
                    polygon[i],
                    polygon[(i + 1) % n],
                    polygon[j],
                    polygon[(j + 1) % n],
                )
            })
            .map(|j| (i, j))
    })
}

pub fn distance_to_segment(p: DVec2, a: DVec2, b: DVec2) -> f64 {
    let t = ((p - a).dot(b - a) / (b - a).length_squared().max(f64::MIN_POSITIVE)).clamp(0.0, 1.0);
    p.distance(a + t * (b - a))
}

/// Whether `p` lies inside the polygon (crossing number; points on the boundary may go
/// either way).
pub fn contains(polygon: &[DVec2], p: DVec2) -> bool {
    let n = polygon.len();
    let mut inside = false;
    for i in 0..n {
        let (a, b) = (polygon[i], polygon[(i + 1) % n]);
        if (a.y > p.y) != (b.y > p.y) {
            let x = a.x + (p.y - a.y) / (b.y - a.y) * (b.x - a.x);
            if p.x < x {
                inside = !inside;
            }
        }
    }
    inside
}

/// Ok when no two consecutive vertices coincide and no two sides cross.
pub fn check_polygon(polygon: &[DVec2]) -> Result<(), String> {
    let n = polygon.len();
    let d = diameter(polygon);
    for i in 0..n {
        if polygon[i].distance(polygon[(i + 1) % n]) <= 1e-12 * d {
            return Err(format!(
                "polygon vertices {} and {} coincide",
                i + 1,
                (i + 1) % n + 1
            ));
        }
    }
    if let Some((i, j)) = crossing_sides(polygon) {
        return Err(format!(
            "the polygon is not simple: side {} crosses side {}",
            i + 1,
            j + 1
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn square_and_bow_tie() {
        let sq = [
            DVec2::new(0.0, 0.0),
            DVec2::new(2.0, 0.0),
            DVec2::new(2.0, 1.0),
            DVec2::new(0.0, 1.0),
        ];
        assert_eq!(signed_area(&sq), 2.0);
        assert_eq!(diameter(&sq), 5f64.sqrt());
        assert!(contains(&sq, DVec2::new(1.5, 0.5)) && !contains(&sq, DVec2::new(2.5, 0.5)));
        // (3, 2) is closest to the side's end (2, 1).
        assert_eq!(
            distance_to_segment(DVec2::new(3.0, 2.0), sq[1], sq[2]),
            2f64.sqrt()
        );
        assert!(check_polygon(&sq).is_ok());
        let bow = [sq[0], sq[2], sq[1], sq[3]];
        assert_eq!(crossing_sides(&bow), Some((0, 2)));
        assert!(
            check_polygon(&bow)
                .unwrap_err()
                .contains("side 1 crosses side 3")
        );
    }
}
