//! The one corner-quality predicate every rewrite is judged by: [`Geometry::quad_score`] of each
//! new quad, accepted by [`is_good`].

use std::f64::consts::PI;

use glam::DVec3;
use nervi_core::mesh::angle_between;

use super::constants::{
    CONVEX_EPS, INSERTED_REFLEX, MIN_ANGLE, MIN_NORMAL_SUM, NON_CONVEX_PENALTY,
};

/// Whether a quad score (or the worst of a rewrite's quads) is acceptable: convex, with corners
/// within 25°–155° ([`MIN_ANGLE`]).
pub(super) fn is_good(score: f64) -> bool {
    score >= MIN_ANGLE
}

/// Positions and (possibly empty) vertex normals.
pub(super) struct Geometry<'a> {
    pub(super) positions: &'a [DVec3],
    pub(super) normals: &'a [DVec3],
    /// A vertex not yet inserted on a boundary edge, numbered `positions.len()`: its corner
    /// may be flat, or reflex by up to [`INSERTED_REFLEX`].
    pub(super) extra: Option<Extra>,
    /// One vertex at a trial position (a candidate collapse), the others where they are.
    pub(super) moved: Option<(usize, DVec3)>,
}

/// Position and normal of a vertex a candidate would insert.
#[derive(Clone, Copy)]
pub(super) struct Extra {
    pub(super) position: DVec3,
    pub(super) normal: DVec3,
}

impl<'a> Geometry<'a> {
    /// Mismatched normals are ignored rather than trusted: each quad then uses its own plane.
    pub(super) fn new(positions: &'a [DVec3], normals: &'a [DVec3]) -> Self {
        let normals = if normals.len() == positions.len() {
            normals
        } else {
            &[]
        };
        Geometry {
            positions,
            normals,
            extra: None,
            moved: None,
        }
    }

    fn is_extra(&self, v: usize) -> bool {
        self.extra.is_some() && v == self.positions.len()
    }

    /// Position of `v`, NaN (a degenerate quad) if there is none.
    fn position(&self, v: usize) -> DVec3 {
        if let Some((m, x)) = self.moved
            && m == v
        {
            return x;
        }
        match (self.positions.get(v), self.extra) {
            (Some(&p), _) => p,
            (None, Some(e)) if self.is_extra(v) => e.position,
            _ => DVec3::NAN,
        }
    }

    /// Normal of `v` where normals are given, NaN (ignored) if there is none.
    fn normal(&self, v: usize) -> DVec3 {
        match (self.normals.get(v), self.extra) {
            (Some(&n), _) => n,
            (None, Some(e)) if self.is_extra(v) => e.normal,
            _ => DVec3::NAN,
        }
    }

    /// The tangent-plane normal of a small polygon: the mean vertex normal, or the polygon's
    /// own (Newell) normal where normals are missing or cancel out.
    fn plane_normal(&self, verts: &[usize]) -> Option<DVec3> {
        if !self.normals.is_empty() {
            let sum: DVec3 = verts.iter().map(|&v| self.normal(v)).sum();
            if sum.is_finite() && sum.length() > MIN_NORMAL_SUM {
                return Some(sum.normalize());
            }
        }
        let centre = verts.iter().map(|&v| self.position(v)).sum::<DVec3>() / verts.len() as f64;
        let newell: DVec3 = (0..verts.len())
            .map(|k| {
                let a = self.position(verts[k]) - centre;
                let b = self.position(verts[(k + 1) % verts.len()]) - centre;
                a.cross(b)
            })
            .sum();
        let n = newell.normalize_or_zero();
        (n != DVec3::ZERO && n.is_finite()).then_some(n)
    }

    /// Quality of the quad `q` (CCW): min(smallest corner angle, π − largest) (radians) when
    /// convex in its tangent plane, that minus [`NON_CONVEX_PENALTY`] when not, −∞ when
    /// degenerate. The corner at the [`Extra`] vertex counts as convex up to [`INSERTED_REFLEX`]
    /// past flat.
    pub(super) fn quad_score(&self, q: [usize; 4]) -> f64 {
        let Some(n) = self.plane_normal(&q) else {
            return f64::NEG_INFINITY;
        };
        let p = q.map(|v| self.position(v));
        let (mut min_angle, mut max_angle) = (PI, 0.0f64);
        let mut convex = true;
        for c in 0..4 {
            let e0 = p[c] - p[(c + 3) % 4];
            let e1 = p[(c + 1) % 4] - p[c];
            let scale = e0.length() * e1.length();
            // `!(x > 0)` also catches NaN from non-finite positions.
            if !(scale > 0.0 && scale.is_finite()) {
                return f64::NEG_INFINITY;
            }
            let cross = e0.cross(e1);
            let limit = if self.is_extra(q[c]) {
                -INSERTED_REFLEX.sin()
            } else {
                CONVEX_EPS
            };
            convex &= cross.dot(n) > limit * scale;
            // Interior angle between the sides leaving the corner, as the metrics measure it.
            let angle = angle_between(-e0, e1);
            min_angle = min_angle.min(angle);
            max_angle = max_angle.max(angle);
        }
        // A corner near 180° (a triangle with a vertex on one side) is as poor as one near 0°.
        let min_angle = min_angle.min(PI - max_angle);
        match (min_angle.is_finite(), convex) {
            (false, _) => f64::NEG_INFINITY,
            (true, true) => min_angle,
            (true, false) => min_angle - NON_CONVEX_PENALTY,
        }
    }
}
