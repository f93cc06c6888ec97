//! Colour maps of the viewport and their legends. Plain RGB in [0, 1] (sRGB), so the maps are
//! testable without a renderer and shared by the meshes and the egui legend.

/// sRGB colour, components in [0, 1].
pub type Rgb = [f32; 3];

pub const WHITE: Rgb = [0.96, 0.96, 0.96];
/// Planarity beyond the scale's end and compression share this red.
pub const RED: Rgb = [0.85, 0.10, 0.08];
pub const BLUE: Rgb = [0.10, 0.30, 0.90];
/// Beams when no forces are known: dark steel.
pub const STEEL: Rgb = [0.22, 0.24, 0.27];

/// Faces drawn without a colouring (under a member colouring): a neutral light grey.
pub const PLAIN_FACE: Rgb = [0.93, 0.93, 0.92];

/// Member colouring by an edge scalar: light blue-grey at 0 (still seen on plain faces), through [`YELLOW`] at half scale, to
/// [`RED`] at full scale; above full scale [`OVERLOAD`]; no value [`MISSING`].
pub const MEMBER_LOW: Rgb = [0.72, 0.75, 0.80];
pub const YELLOW: Rgb = [0.98, 0.80, 0.10];
/// Members above full scale (e.g. overloaded): dark magenta, apart from the red–yellow ramp.
pub const OVERLOAD: Rgb = [0.60, 0.0, 0.62];
/// Members without a value (NaN): dark grey, darker than the ramp's light start.
pub const MISSING: Rgb = [0.34, 0.34, 0.36];

fn lerp(a: Rgb, b: Rgb, t: f32) -> Rgb {
    let t = t.clamp(0.0, 1.0);
    [
        a[0] + (b[0] - a[0]) * t,
        a[1] + (b[1] - a[1]) * t,
        a[2] + (b[2] - a[2]) * t,
    ]
}

/// Face colour for a planarity error (%): white at 0, red at `max_pct` and above.
/// A non-finite error (degenerate face) shows as fully red: it certainly is not a flat panel.
pub fn planarity_color(error_pct: f64, max_pct: f64) -> Rgb {
    if !error_pct.is_finite() || max_pct <= 0.0 {
        return RED;
    }
    lerp(WHITE, RED, (error_pct / max_pct) as f32)
}

/// Beam colour for an axial force (kN, + compression as in `nervi_equilibrium`): red for
/// compression, blue for tension, white near zero, saturated at `max_abs`.
pub fn force_color(force: f64, max_abs: f64) -> Rgb {
    if !force.is_finite() || max_abs <= 0.0 {
        return WHITE;
    }
    let t = (force.abs() / max_abs) as f32;
    if force >= 0.0 {
        lerp(WHITE, RED, t)
    } else {
        lerp(WHITE, BLUE, t)
    }
}

/// Member colour for an edge scalar (utilization, work ratio…) on the sequential map from 0
/// to `full_scale` (values below 0 as 0): [`MEMBER_LOW`] → [`YELLOW`] → [`RED`], saturated
/// to [`OVERLOAD`] above full scale so that such members stand out; [`MISSING`] for NaN or
/// when the scale itself is not a positive number.
pub fn member_scalar_color(value: f64, full_scale: f64) -> Rgb {
    if value.is_nan() || !(full_scale.is_finite() && full_scale > 0.0) {
        return MISSING;
    }
    let t = value / full_scale;
    if t > 1.0 {
        OVERLOAD
    } else if t <= 0.5 {
        lerp(MEMBER_LOW, YELLOW, (2.0 * t) as f32)
    } else {
        lerp(YELLOW, RED, (2.0 * t - 1.0) as f32)
    }
}

/// Beam radius for an edge scalar: `min` at 0 (and for NaN), `max` at full scale and above.
pub fn member_scalar_radius(value: f64, full_scale: f64, min: f32, max: f32) -> f32 {
    if value.is_nan() || !(full_scale.is_finite() && full_scale > 0.0) {
        return min;
    }
    let t = (value / full_scale).clamp(0.0, 1.0) as f32;
    min + (max - min) * t
}

/// Beam radius for an axial force: `min` at zero force, `max` at `max_abs` (width ∝ |force|
/// above a floor, so zero-force members stay visible).
pub fn force_radius(force: f64, max_abs: f64, min: f32, max: f32) -> f32 {
    if !force.is_finite() || max_abs <= 0.0 {
        return min;
    }
    let t = ((force.abs() / max_abs) as f32).clamp(0.0, 1.0);
    min + (max - min) * t
}

/// Largest finite |value|, 0 for none.
pub fn max_abs(values: &[f64]) -> f64 {
    values
        .iter()
        .filter(|v| v.is_finite())
        .fold(0.0, |m, v| m.max(v.abs()))
}

/// `n + 1` evenly spaced legend stops from `lo` to `hi` with their colours.
pub fn legend_stops(lo: f64, hi: f64, n: usize, map: impl Fn(f64) -> Rgb) -> Vec<(f64, Rgb)> {
    let n = n.max(1);
    (0..=n)
        .map(|i| {
            let v = lo + (hi - lo) * i as f64 / n as f64;
            (v, map(v))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: Rgb, b: Rgb) -> bool {
        a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-6)
    }

    #[test]
    fn planarity_runs_from_white_to_red_and_saturates() {
        assert!(close(planarity_color(0.0, 2.0), WHITE));
        assert!(close(planarity_color(2.0, 2.0), RED));
        assert!(close(planarity_color(50.0, 2.0), RED));
        let mid = planarity_color(1.0, 2.0);
        assert!(mid[0] > mid[1] && mid[1] < WHITE[1] && mid[1] > RED[1]);
        assert!(close(planarity_color(f64::NAN, 2.0), RED));
    }

    #[test]
    fn compression_is_red_tension_blue_zero_white() {
        assert!(close(force_color(10.0, 10.0), RED));
        assert!(close(force_color(-10.0, 10.0), BLUE));
        assert!(close(force_color(0.0, 10.0), WHITE));
        assert!(close(force_color(5.0, 0.0), WHITE));
        let half = force_color(-5.0, 10.0);
        assert!(half[2] > half[0], "half tension is bluish: {half:?}");
    }

    #[test]
    fn member_scalar_runs_grey_yellow_red_then_overload() {
        assert!(close(member_scalar_color(0.0, 1.0), MEMBER_LOW));
        assert!(close(member_scalar_color(-0.3, 1.0), MEMBER_LOW));
        assert!(close(member_scalar_color(0.5, 1.0), YELLOW));
        assert!(close(member_scalar_color(1.0, 1.0), RED));
        assert!(close(member_scalar_color(2.0, 2.0), RED));
        assert!(close(member_scalar_color(1.01, 1.0), OVERLOAD));
        assert!(close(member_scalar_color(f64::INFINITY, 1.0), OVERLOAD));
        assert!(close(member_scalar_color(f64::NAN, 1.0), MISSING));
        assert!(close(member_scalar_color(0.5, 0.0), MISSING));
        // The ramp is monotone: blue falls and green falls past yellow.
        let (a, b) = (
            member_scalar_color(0.25, 1.0),
            member_scalar_color(0.75, 1.0),
        );
        assert!(a[2] < MEMBER_LOW[2] && a[2] > YELLOW[2], "{a:?}");
        assert!(b[1] < YELLOW[1] && b[1] > RED[1], "{b:?}");
        // Every colour of the map is told apart from the others.
        let all = [MEMBER_LOW, YELLOW, RED, OVERLOAD, MISSING];
        for (i, x) in all.iter().enumerate() {
            for y in &all[i + 1..] {
                let d: f32 = x.iter().zip(y).map(|(p, q)| (p - q).abs()).sum();
                assert!(d > 0.3, "{x:?} vs {y:?}");
            }
        }
    }

    #[test]
    fn member_radius_saturates_and_survives_bad_values() {
        assert_eq!(member_scalar_radius(0.0, 1.0, 0.01, 0.05), 0.01);
        assert_eq!(member_scalar_radius(f64::NAN, 1.0, 0.01, 0.05), 0.01);
        assert!((member_scalar_radius(f64::INFINITY, 1.0, 0.01, 0.05) - 0.05).abs() < 1e-6);
        assert_eq!(member_scalar_radius(0.5, f64::NAN, 0.01, 0.05), 0.01);
        assert!((member_scalar_radius(0.5, 1.0, 0.01, 0.05) - 0.03).abs() < 1e-6);
    }

    #[test]
    fn radius_grows_with_force_magnitude() {
        assert_eq!(force_radius(0.0, 10.0, 0.01, 0.05), 0.01);
        assert!((force_radius(-10.0, 10.0, 0.01, 0.05) - 0.05).abs() < 1e-6);
        assert!(force_radius(5.0, 10.0, 0.01, 0.05) > 0.01);
        assert_eq!(force_radius(f64::INFINITY, 10.0, 0.01, 0.05), 0.01);
    }

    #[test]
    fn max_abs_ignores_non_finite() {
        assert_eq!(max_abs(&[1.0, -3.0, f64::NAN, 2.0]), 3.0);
        assert_eq!(max_abs(&[]), 0.0);
    }

    #[test]
    fn legend_has_ends_and_count() {
        let stops = legend_stops(0.0, 2.0, 4, |v| planarity_color(v, 2.0));
        assert_eq!(stops.len(), 5);
        assert_eq!(stops[0].0, 0.0);
        assert_eq!(stops[4].0, 2.0);
        assert!(close(stops[4].1, RED));
    }
}
