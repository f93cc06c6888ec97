//! First-person walking and where a walk starts (pure logic; z up, metres, seconds).
//!
//! The walker is a point at the feet with an eye 1.7 m above them. Keys move it in the
//! horizontal plane relative to where it looks; gravity pulls it down to the floor, which it
//! never goes below. The presentation orbit is [`crate::camera::OrbitCamera`] turning.

use crate::camera::OrbitCamera;
use bevy::prelude::*;

/// Eye above the feet.
pub const EYE_HEIGHT_M: f32 = 1.7;
pub const GRAVITY_M_S2: f32 = 9.81;
pub const WALK_SPEED_M_S: f32 = 1.4;
pub const RUN_SPEED_M_S: f32 = 4.5;
/// Take-off speed of a jump (0.46 m high).
pub const JUMP_SPEED_M_S: f32 = 3.0;
/// Longest time step integrated at once: a stalled frame must not tunnel through the floor.
const MAX_STEP_S: f32 = 0.05;
/// Looking straight up or down would make the view's up vector degenerate.
const MAX_PITCH: f32 = 1.45;
const RADIANS_PER_PIXEL: f32 = 0.004;

/// The first-person camera's body.
#[derive(Component, Debug, Clone, Copy, PartialEq)]
pub struct Walker {
    pub feet: Vec3,
    /// Heading around +z, radians (0: looking along +x).
    pub yaw: f32,
    /// Up (positive) or down from the horizon, radians.
    pub pitch: f32,
    pub vertical_speed: f32,
}

/// One frame's movement keys: `forward` and `right` in −1..1.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct MoveInput {
    pub forward: f32,
    pub right: f32,
    pub run: bool,
    pub jump: bool,
}

impl Walker {
    /// Standing at `feet`, looking from the eye towards `target`.
    pub fn looking_at(feet: Vec3, target: Vec3) -> Self {
        let d = target - (feet + EYE_HEIGHT_M * Vec3::Z);
        let horizontal = d.truncate().length();
        let (yaw, pitch) = if d.length() > 1e-6 {
            (
                d.y.atan2(d.x),
                d.z.atan2(horizontal).clamp(-MAX_PITCH, MAX_PITCH),
            )
        } else {
            (0.0, 0.0)
        };
        Self {
            feet,
            yaw: if yaw.is_finite() { yaw } else { 0.0 },
            pitch: if pitch.is_finite() { pitch } else { 0.0 },
            vertical_speed: 0.0,
        }
    }

    pub fn eye(&self) -> Vec3 {
        self.feet + EYE_HEIGHT_M * Vec3::Z
    }

    pub fn look_direction(&self) -> Vec3 {
        let (sy, cy) = self.yaw.sin_cos();
        let (sp, cp) = self.pitch.sin_cos();
        Vec3::new(cp * cy, cp * sy, sp)
    }

    pub fn transform(&self) -> Transform {
        Transform::from_translation(self.eye()).looking_to(self.look_direction(), Vec3::Z)
    }

    /// Mouse look by a motion in pixels (right turns right, down looks down).
    pub fn look(&mut self, delta: Vec2) {
        self.yaw -= delta.x * RADIANS_PER_PIXEL;
        self.pitch = (self.pitch - delta.y * RADIANS_PER_PIXEL).clamp(-MAX_PITCH, MAX_PITCH);
    }

    /// On the floor at `floor_z` (within a millimetre).
    pub fn on_floor(&self, floor_z: f32) -> bool {
        self.feet.z <= floor_z + 1e-3
    }

    /// Advances by `dt` seconds: walks in the horizontal plane, falls under gravity, stops on
    /// the floor.
    pub fn step(&mut self, input: MoveInput, dt: f32, floor_z: f32) {
        let mut left = dt.max(0.0);
        while left > 0.0 {
            let h = left.min(MAX_STEP_S);
            left -= h;
            let (sy, cy) = self.yaw.sin_cos();
            let forward = Vec2::new(cy, sy);
            let right = Vec2::new(sy, -cy);
            let wish = (input.forward * forward + input.right * right).clamp_length_max(1.0);
            let speed = if input.run {
                RUN_SPEED_M_S
            } else {
                WALK_SPEED_M_S
            };
            let moved = self.feet.truncate() + speed * h * wish;
            self.feet.x = moved.x;
            self.feet.y = moved.y;
            if input.jump && self.on_floor(floor_z) {
                self.vertical_speed = JUMP_SPEED_M_S;
            }
            // Semi-implicit Euler: speed first, then position.
            self.vertical_speed -= GRAVITY_M_S2 * h;
            self.feet.z += self.vertical_speed * h;
            if self.feet.z <= floor_z {
                self.feet.z = floor_z;
                self.vertical_speed = 0.0;
            }
        }
    }
}

/// The extent of the built structure the walk starts from.
#[derive(Debug, Clone, PartialEq)]
pub struct Site {
    /// The gridshell's nodes.
    pub nodes: Vec<Vec3>,
    pub floor_z: f32,
    /// Bounding box of everything built.
    pub min: Vec3,
    pub max: Vec3,
}

impl Site {
    fn center(&self) -> Vec3 {
        0.5 * (self.min + self.max)
    }

    /// Inside: under the node nearest the nodes' centroid (inside the footprint even of an
    /// L, where the bounding box's centre is not), looking at the farthest node (down the
    /// longest view inside) and up at the roof.
    pub fn inside(&self) -> Walker {
        let nodes: Vec<Vec2> = self
            .nodes
            .iter()
            .filter(|p| p.is_finite())
            .map(|p| p.truncate())
            .collect();
        let c = nodes.iter().sum::<Vec2>() / nodes.len().max(1) as f32;
        let by_distance =
            |from: Vec2| move |a: &&Vec2, b: &&Vec2| a.distance(from).total_cmp(&b.distance(from));
        let at = nodes
            .iter()
            .min_by(by_distance(c))
            .copied()
            .unwrap_or(self.center().truncate());
        let far = nodes
            .iter()
            .max_by(by_distance(at))
            .copied()
            .unwrap_or(at + Vec2::X);
        let feet = at.extend(self.floor_z);
        let mut w = Walker::looking_at(feet, far.extend(self.floor_z + EYE_HEIGHT_M));
        w.pitch = 0.35;
        w
    }

    /// Outside: on the floor in the presentation view's direction, a quarter of the plan's
    /// diagonal beyond its corners (close enough to see the members), looking at the centre.
    pub fn outside(&self, aspect: f32) -> Walker {
        let c = self.center();
        let towards = (self.presentation(aspect).eye() - c)
            .truncate()
            .normalize_or(Vec2::X);
        let radius = 0.5 * (self.max - self.min).truncate().length();
        let at = c.truncate() + 1.25 * radius * towards;
        Walker::looking_at(at.extend(self.floor_z), c)
    }

    /// The presentation orbit's start: the whole structure in view, 20° above the horizon.
    pub fn presentation(&self, aspect: f32) -> OrbitCamera {
        let mut o = OrbitCamera::framing(self.min, self.max, aspect);
        o.pitch = 20f32.to_radians();
        o
    }
}

/// Seconds for one turn of the presentation orbit.
pub const ORBIT_PERIOD_S: f32 = 60.0;

/// Turns the presentation orbit by `dt` seconds.
pub fn turn(orbit: &mut OrbitCamera, dt: f32) {
    orbit.yaw += std::f32::consts::TAU * dt / ORBIT_PERIOD_S;
}

#[cfg(test)]
mod tests {
    use super::*;

    fn site() -> Site {
        // A 20 × 10 m shell, 6 m high in the middle, standing on z = -0.3.
        let nodes = vec![
            Vec3::new(-10.0, -5.0, 0.0),
            Vec3::new(10.0, 5.0, 0.0),
            Vec3::new(3.0, 1.0, 6.0),
            Vec3::new(-10.0, 5.0, 0.0),
        ];
        Site {
            nodes,
            floor_z: -0.3,
            min: Vec3::new(-10.0, -5.0, -0.3),
            max: Vec3::new(10.0, 5.0, 6.1),
        }
    }

    #[test]
    fn a_dropped_walker_falls_like_a_stone_and_stays_on_the_floor() {
        let mut w = Walker::looking_at(Vec3::new(0.0, 0.0, 5.0), Vec3::new(1.0, 0.0, 6.7));
        // Free fall from 5 m: t = sqrt(2h/g) = 1.0096 s.
        let dt = 1.0 / 60.0;
        let mut t = 0.0;
        while !w.on_floor(0.0) {
            w.step(MoveInput::default(), dt, 0.0);
            t += dt;
            assert!(w.feet.z >= 0.0);
        }
        assert!(
            (t - (2.0 * 5.0 / GRAVITY_M_S2).sqrt()).abs() < 2.0 * dt,
            "{t}"
        );
        for _ in 0..100 {
            w.step(MoveInput::default(), dt, 0.0);
        }
        assert_eq!(w.feet.z, 0.0);
        assert_eq!(w.vertical_speed, 0.0);
        assert!((w.eye().z - 1.7).abs() < 1e-6);
        // A stalled frame of 2 s cannot tunnel below the floor either.
        w.feet.z = 3.0;
        w.step(MoveInput::default(), 2.0, 0.0);
        assert_eq!(w.feet.z, 0.0);
    }

    #[test]
    fn keys_walk_relative_to_the_heading_at_walking_speed() {
        let mut w = Walker::looking_at(Vec3::ZERO, Vec3::new(0.0, 10.0, 1.7));
        assert!((w.yaw - std::f32::consts::FRAC_PI_2).abs() < 1e-6 && w.pitch.abs() < 1e-6);
        let forward = MoveInput {
            forward: 1.0,
            ..default()
        };
        w.step(forward, 1.0, 0.0);
        assert!(
            (w.feet - Vec3::new(0.0, WALK_SPEED_M_S, 0.0)).length() < 1e-5,
            "{}",
            w.feet
        );
        // Strafing right while facing +y goes +x; diagonals are no faster.
        let diagonal = MoveInput {
            forward: 1.0,
            right: 1.0,
            run: true,
            jump: false,
        };
        let before = w.feet;
        w.step(diagonal, 1.0, 0.0);
        let d = w.feet - before;
        assert!(
            (d.length() - RUN_SPEED_M_S).abs() < 1e-4 && d.x > 0.0 && d.y > 0.0,
            "{d}"
        );
        // Looking up does not make the walker climb.
        w.look(Vec2::new(0.0, -1e4));
        assert!(w.pitch <= MAX_PITCH && w.look_direction().z > 0.9);
        w.step(forward, 1.0, 0.0);
        assert_eq!(w.feet.z, 0.0);
    }

    #[test]
    fn a_jump_lands_back_on_the_floor() {
        let mut w = Walker::looking_at(Vec3::ZERO, Vec3::X);
        let jump = MoveInput {
            jump: true,
            ..default()
        };
        w.step(jump, 1.0 / 120.0, 0.0);
        let mut peak: f32 = 0.0;
        for _ in 0..240 {
            w.step(MoveInput::default(), 1.0 / 120.0, 0.0);
            peak = peak.max(w.feet.z);
        }
        let expected = JUMP_SPEED_M_S.powi(2) / (2.0 * GRAVITY_M_S2);
        assert!((peak - expected).abs() < 0.02, "{peak} vs {expected}");
        assert!(w.on_floor(0.0));
    }

    #[test]
    fn walks_start_inside_under_the_roof_and_outside_facing_it() {
        let s = site();
        let inside = s.inside();
        assert_eq!(inside.feet, Vec3::new(3.0, 1.0, -0.3));
        assert!((inside.eye().z - 1.4).abs() < 1e-6);
        // At the node nearest the centroid (-1.75, 1.5), looking at the farthest (-10, -5).
        let d = inside.look_direction().truncate().normalize();
        assert!(
            (d - Vec2::new(-13.0, -6.0).normalize()).length() < 1e-5,
            "{d}"
        );
        let outside = s.outside(1.6);
        assert_eq!(outside.feet.z, -0.3);
        let out = outside.feet.truncate();
        assert!((out.length() - 1.25 * 125f32.sqrt()).abs() < 1e-3, "{out}");
        assert!(
            out.x.abs() > 10.0 || out.y.abs() > 5.0,
            "outside the box: {out}"
        );
        let to_centre = (-out).normalize();
        let d = outside.look_direction();
        assert!(d.truncate().normalize().dot(to_centre) > 0.9999, "{d}");
        let orbit = s.presentation(1.6);
        let mut turned = orbit;
        turn(&mut turned, ORBIT_PERIOD_S / 4.0);
        assert!((turned.yaw - orbit.yaw - std::f32::consts::FRAC_PI_2).abs() < 1e-5);
        assert_eq!(turned.distance, orbit.distance);
    }

    #[test]
    fn bad_targets_give_a_finite_view() {
        let w = Walker::looking_at(Vec3::ZERO, Vec3::new(0.0, 0.0, EYE_HEIGHT_M));
        assert!(w.transform().translation.is_finite() && w.look_direction().is_finite());
        let w = Walker::looking_at(Vec3::ZERO, Vec3::NAN);
        assert!(w.look_direction().is_finite());
    }
}
