//! Orbit / pan / zoom camera around a focus point, z up (Nervi's convention, kept in the
//! viewport so coordinates shown and typed match the solver's).
//!
//! Left-drag on empty space orbits, right- or middle-drag pans, the wheel zooms, `F` frames
//! the design again. Left-drag on a vertex is picking (see [`crate::interaction`]).

use bevy::input::mouse::{AccumulatedMouseMotion, AccumulatedMouseScroll, MouseScrollUnit};
use bevy::prelude::*;

/// Vertical field of view of the viewport camera.
pub const FOV_Y: f32 = std::f32::consts::FRAC_PI_4;

/// Orbit parameters; the camera's `Transform` is derived from them every frame.
#[derive(Component, Debug, Clone, Copy, PartialEq)]
pub struct OrbitCamera {
    pub focus: Vec3,
    pub distance: f32,
    /// Azimuth around +z, radians (0: looking from +x).
    pub yaw: f32,
    /// Elevation above the xy plane, radians.
    pub pitch: f32,
}

/// Keeps the pitch off the poles, where `looking_at` with up = z degenerates.
const MAX_PITCH: f32 = 1.5;

impl OrbitCamera {
    /// Frames the axis-aligned box `min..max`, seen from the south-east and 30° up (the usual
    /// architectural three-quarter view), at the distance where every box corner is inside
    /// the vertical and horizontal fields of view (with a small margin).
    pub fn framing(min: Vec3, max: Vec3, aspect: f32) -> Self {
        let (min, max) = if min.is_finite() && max.is_finite() && min.cmple(max).all() {
            (min, max)
        } else {
            (Vec3::splat(-1.0), Vec3::splat(1.0))
        };
        let mut o = Self {
            focus: 0.5 * (min + max),
            distance: 1.0,
            yaw: -std::f32::consts::FRAC_PI_3,
            pitch: std::f32::consts::FRAC_PI_6,
        };
        let back = o.eye_direction();
        let right = Vec3::Z.cross(back).normalize();
        let up = back.cross(right);
        let tan_y = (FOV_Y * 0.5).tan();
        let tan_x = tan_y * aspect.max(0.1);
        // A corner at offset c from the focus is at depth d − c·back from the eye; it is in
        // view when |c·right| ≤ tan_x·depth and |c·up| ≤ tan_y·depth.
        let needed = (0..8)
            .map(|i| {
                let corner = Vec3::new(
                    if i & 1 == 0 { min.x } else { max.x },
                    if i & 2 == 0 { min.y } else { max.y },
                    if i & 4 == 0 { min.z } else { max.z },
                );
                let c = corner - o.focus;
                c.dot(back) + (c.dot(right).abs() / tan_x).max(c.dot(up).abs() / tan_y)
            })
            .fold(0.0f32, f32::max);
        let radius = 0.5 * (max - min).length();
        o.distance = (1.1 * needed).max(radius + 1e-3).max(1e-3);
        o
    }

    /// Unit vector from the focus towards the eye.
    pub fn eye_direction(&self) -> Vec3 {
        let (sy, cy) = self.yaw.sin_cos();
        let (sp, cp) = self.pitch.sin_cos();
        Vec3::new(cp * cy, cp * sy, sp)
    }

    pub fn eye(&self) -> Vec3 {
        self.focus + self.distance * self.eye_direction()
    }

    pub fn transform(&self) -> Transform {
        Transform::from_translation(self.eye()).looking_at(self.focus, Vec3::Z)
    }

    /// Orbit by a mouse motion in pixels.
    pub fn orbit(&mut self, delta: Vec2) {
        const RADIANS_PER_PIXEL: f32 = 0.006;
        self.yaw -= delta.x * RADIANS_PER_PIXEL;
        self.pitch = (self.pitch + delta.y * RADIANS_PER_PIXEL).clamp(-MAX_PITCH, MAX_PITCH);
    }

    /// Pan so that the point under the cursor follows it (`viewport_height` in pixels).
    pub fn pan(&mut self, delta: Vec2, viewport_height: f32) {
        let t = self.transform();
        let metres_per_pixel = 2.0 * self.distance * (FOV_Y * 0.5).tan() / viewport_height.max(1.0);
        self.focus += metres_per_pixel * (-delta.x * *t.right() + delta.y * *t.up());
    }

    /// Zoom by this frame's wheel motion (lines, or pixels as 40 to a line).
    pub fn zoom_by_wheel(&mut self, scroll: &AccumulatedMouseScroll) {
        let steps = match scroll.unit {
            MouseScrollUnit::Line => scroll.delta.y,
            MouseScrollUnit::Pixel => scroll.delta.y / 40.0,
        };
        if steps != 0.0 {
            self.zoom(steps);
        }
    }

    /// Zoom by wheel steps (positive: closer); never through the focus.
    pub fn zoom(&mut self, steps: f32) {
        self.distance = (self.distance * 0.88f32.powf(steps)).clamp(1e-3, 1e7);
    }
}

/// The camera looks at the design when it is (re)loaded or `F` is pressed.
#[derive(Resource, Debug, Default)]
pub struct FrameRequest(pub bool);

pub(crate) fn apply_orbit(mut cams: Query<(&OrbitCamera, &mut Transform), Changed<OrbitCamera>>) {
    for (orbit, mut t) in &mut cams {
        *t = orbit.transform();
    }
}

/// Mouse state the camera controls need to know from picking: whether a vertex drag owns
/// the left button.
#[derive(Resource, Debug, Default)]
pub struct PointerCapture {
    pub vertex_drag: bool,
    /// The pointer is over (or working in) the egui panel.
    pub over_ui: bool,
}

pub(crate) fn camera_controls(
    buttons: Res<ButtonInput<MouseButton>>,
    motion: Res<AccumulatedMouseMotion>,
    scroll: Res<AccumulatedMouseScroll>,
    capture: Res<PointerCapture>,
    windows: Query<&Window>,
    mut cams: Query<&mut OrbitCamera>,
) {
    let Ok(mut orbit) = cams.single_mut() else {
        return;
    };
    let height = windows.iter().next().map(|w| w.height()).unwrap_or(800.0);
    if !capture.over_ui {
        orbit.zoom_by_wheel(&scroll);
    }
    if motion.delta == Vec2::ZERO || capture.over_ui {
        return;
    }
    if buttons.pressed(MouseButton::Left) && !capture.vertex_drag {
        orbit.orbit(motion.delta);
    } else if buttons.pressed(MouseButton::Right) || buttons.pressed(MouseButton::Middle) {
        orbit.pan(motion.delta, height);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Whether `p` is inside the view frustum of `o` (rectangular, `aspect` = width/height).
    fn in_view(o: &OrbitCamera, p: Vec3, aspect: f32) -> bool {
        let t = o.transform();
        let c = p - t.translation;
        let depth = c.dot(*t.forward());
        let tan_y = (FOV_Y * 0.5).tan();
        depth > 0.0
            && c.dot(*t.right()).abs() <= tan_y * aspect * depth
            && c.dot(*t.up()).abs() <= tan_y * depth
    }

    #[test]
    fn framing_fits_the_box_corners_in_view() {
        let (min, max) = (Vec3::new(-10.0, -10.0, 0.0), Vec3::new(10.0, 10.0, 6.0));
        for aspect in [0.6, 1.0, 1.6, 2.5] {
            let o = OrbitCamera::framing(min, max, aspect);
            for i in 0..8 {
                let c = Vec3::new(
                    if i & 1 == 0 { min.x } else { max.x },
                    if i & 2 == 0 { min.y } else { max.y },
                    if i & 4 == 0 { min.z } else { max.z },
                );
                assert!(
                    in_view(&o, c, aspect),
                    "corner {c} out of view at aspect {aspect}"
                );
            }
            assert_eq!(o.focus, Vec3::new(0.0, 0.0, 3.0));
            assert!(o.eye().z > o.focus.z, "looks down at the design");
            // Tight: the box would not fit at 80 % of the distance.
            let closer = OrbitCamera {
                distance: 0.8 * o.distance,
                ..o
            };
            assert!((0..8).any(|i| {
                let c = Vec3::new(
                    if i & 1 == 0 { min.x } else { max.x },
                    if i & 2 == 0 { min.y } else { max.y },
                    if i & 4 == 0 { min.z } else { max.z },
                );
                !in_view(&closer, c, aspect)
            }));
        }
    }

    #[test]
    fn framing_survives_bad_boxes() {
        let o = OrbitCamera::framing(Vec3::splat(f32::NAN), Vec3::ONE, 1.0);
        assert!(o.eye().is_finite());
        let o = OrbitCamera::framing(Vec3::ONE, Vec3::ONE, 1.0);
        assert!(o.distance > 0.0 && o.eye().is_finite());
    }

    #[test]
    fn orbit_clamps_pitch_and_zoom_stays_positive() {
        let mut o = OrbitCamera::framing(Vec3::ZERO, Vec3::ONE, 1.0);
        o.orbit(Vec2::new(0.0, 1e6));
        assert!(o.pitch <= MAX_PITCH);
        assert!(o.transform().translation.is_finite());
        for _ in 0..1000 {
            o.zoom(10.0);
        }
        assert!(o.distance > 0.0);
    }

    #[test]
    fn pan_moves_focus_in_the_view_plane() {
        let mut o = OrbitCamera::framing(Vec3::ZERO, Vec3::ONE, 1.0);
        let before = o;
        o.pan(Vec2::new(100.0, 0.0), 800.0);
        let moved = o.focus - before.focus;
        let forward = (before.focus - before.eye()).normalize();
        assert!(moved.length() > 0.0);
        assert!(moved.dot(forward).abs() < 1e-4);
        assert_eq!(o.distance, before.distance);
    }
}
