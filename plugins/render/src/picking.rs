//! Ray–vertex picking and the drag plane, as plain vector math (testable without a window).

use bevy::math::Vec3;

/// Angular pick tolerance (tangent of the half-angle) for `pixels` on a viewport of
/// `viewport_height` pixels with vertical field of view `fov_y`.
pub fn pixel_tolerance(pixels: f32, viewport_height: f32, fov_y: f32) -> f32 {
    pixels * 2.0 * (0.5 * fov_y).tan() / viewport_height.max(1.0)
}

/// The vertex nearest to the eye among those within `tan_tolerance` of the ray (a cone
/// around it, so the tolerance is the same on screen near and far). Front-most wins, which
/// approximates occlusion on the open shells Nervi works on. `dir` need not be normalized.
pub fn pick_vertex(
    origin: Vec3,
    dir: Vec3,
    points: impl IntoIterator<Item = Vec3>,
    tan_tolerance: f32,
) -> Option<usize> {
    let dir = dir.try_normalize()?;
    let mut best: Option<(usize, f32)> = None;
    for (i, p) in points.into_iter().enumerate() {
        let to = p - origin;
        let t = to.dot(dir);
        if !t.is_finite() || t <= 0.0 {
            continue;
        }
        let off_axis = (to - t * dir).length();
        if off_axis <= tan_tolerance * t && best.is_none_or(|(_, bt)| t < bt) {
            best = Some((i, t));
        }
    }
    best.map(|(i, _)| i)
}

/// Where the ray meets the plane through `point` with normal `normal`; `None` when parallel
/// or behind the eye. A dragged vertex moves in the plane through it facing the camera.
pub fn ray_plane(origin: Vec3, dir: Vec3, point: Vec3, normal: Vec3) -> Option<Vec3> {
    let denom = dir.dot(normal);
    if denom.abs() < 1e-6 * dir.length() * normal.length() {
        return None;
    }
    let t = (point - origin).dot(normal) / denom;
    (t > 0.0 && t.is_finite()).then(|| origin + t * dir)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn picks_the_vertex_on_the_ray() {
        let pts = [
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(2.0, 0.0, 0.0),
        ];
        let origin = Vec3::new(1.0, -10.0, 0.05);
        assert_eq!(pick_vertex(origin, Vec3::Y, pts, 0.01), Some(1));
        // Too far off the ray for a tight cone.
        assert_eq!(
            pick_vertex(Vec3::new(1.5, -10.0, 0.0), Vec3::Y, pts, 0.01),
            None
        );
    }

    #[test]
    fn front_most_candidate_wins_and_behind_is_ignored() {
        let pts = [
            Vec3::new(0.0, 5.0, 0.0),
            Vec3::new(0.0, 2.0, 0.0),
            Vec3::new(0.0, -3.0, 0.0),
        ];
        assert_eq!(pick_vertex(Vec3::ZERO, Vec3::Y, pts, 0.05), Some(1));
        assert_eq!(pick_vertex(Vec3::ZERO, Vec3::ZERO, pts, 0.05), None);
    }

    #[test]
    fn tolerance_scales_with_distance() {
        let near = [Vec3::new(0.3, 10.0, 0.0)];
        let far = [Vec3::new(0.3, 100.0, 0.0)];
        assert_eq!(pick_vertex(Vec3::ZERO, Vec3::Y, near, 0.01), None);
        assert_eq!(pick_vertex(Vec3::ZERO, Vec3::Y, far, 0.01), Some(0));
    }

    #[test]
    fn drag_plane_intersection() {
        let hit = ray_plane(
            Vec3::new(0.0, 0.0, 10.0),
            -Vec3::Z,
            Vec3::new(5.0, 5.0, 2.0),
            Vec3::Z,
        );
        assert_eq!(hit, Some(Vec3::new(0.0, 0.0, 2.0)));
        assert_eq!(ray_plane(Vec3::ZERO, Vec3::X, Vec3::Z, Vec3::Z), None);
        assert_eq!(ray_plane(Vec3::ZERO, Vec3::Z, -Vec3::Z, Vec3::Z), None);
    }

    #[test]
    fn pixel_tolerance_matches_fov() {
        let t = pixel_tolerance(400.0, 800.0, std::f32::consts::FRAC_PI_2);
        assert!((t - 1.0).abs() < 1e-6);
    }
}
