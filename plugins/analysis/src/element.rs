//! One 12-DOF Euler–Bernoulli beam element (or a 6-DOF bar for pinned joints) in its local
//! frame: stiffness, the rotation to global axes, end forces and strain energy split into
//! axial, torsion and the two bending parts (uncoupled in the local frame, so the parts sum
//! to ½ dᵀkd exactly).
//!
//! Local DOF order per end: u, v, w (along x, y, z) then θx, θy, θz; end a first.

use crate::section::{Material, SectionProperties};
use glam::DVec3;
use nalgebra::{SMatrix, SVector};

pub type Mat12 = SMatrix<f64, 12, 12>;
pub type Vec12 = SVector<f64, 12>;

/// Local axes: `x` from end a to end b, `z` the node-axis direction made orthogonal to x,
/// `y = z × x`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalFrame {
    pub x: DVec3,
    pub y: DVec3,
    pub z: DVec3,
}

impl LocalFrame {
    /// The frame of a member from `a` to `b` whose section's z axis follows `axis` (e.g. the
    /// mean of its end vertex normals). When `axis` is (nearly) along the member, the global
    /// axis least aligned with it is used instead. `None` for a zero-length member.
    pub fn new(a: DVec3, b: DVec3, axis: DVec3) -> Option<Self> {
        let x = (b - a).try_normalize()?;
        let pick = |u: DVec3| (u - u.dot(x) * x).try_normalize();
        let z = pick(axis)
            .filter(|_| axis.normalize_or_zero().dot(x).abs() < 0.999)
            .or_else(|| {
                let mut candidates = [DVec3::Z, DVec3::Y, DVec3::X];
                candidates.sort_by(|p, q| p.dot(x).abs().total_cmp(&q.dot(x).abs()));
                pick(candidates[0])
            })?;
        Some(Self {
            x,
            y: z.cross(x),
            z,
        })
    }

    /// Rows of the 3 × 3 rotation global → local.
    fn rotation(&self) -> [DVec3; 3] {
        [self.x, self.y, self.z]
    }

    /// Global 12-vector (translations, rotations of a, then of b) to local.
    pub fn to_local(&self, g: &Vec12) -> Vec12 {
        let r = self.rotation();
        let mut l = Vec12::zeros();
        for block in 0..4 {
            let v = DVec3::new(g[3 * block], g[3 * block + 1], g[3 * block + 2]);
            for (i, axis) in r.iter().enumerate() {
                l[3 * block + i] = axis.dot(v);
            }
        }
        l
    }

    /// Tᵀ k T: a local 12 × 12 matrix in global axes.
    pub fn to_global(&self, k: &Mat12) -> Mat12 {
        let r = self.rotation();
        let mut t = Mat12::zeros();
        for block in 0..4 {
            for (i, axis) in r.iter().enumerate() {
                for j in 0..3 {
                    t[(3 * block + i, 3 * block + j)] = axis[j];
                }
            }
        }
        t.transpose() * k * t
    }
}

/// What a member is made of, for its stiffness.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stiffness {
    pub ea: f64,
    pub gj: f64,
    pub eiy: f64,
    pub eiz: f64,
}

impl Stiffness {
    pub fn new(p: &SectionProperties, m: &Material) -> Self {
        Self {
            ea: m.e * p.a,
            gj: m.g * p.j,
            eiy: m.e * p.iy,
            eiz: m.e * p.iz,
        }
    }
}

/// Local stiffness of a rigid-jointed beam of length `l` (Przemieniecki's matrix).
pub fn beam_stiffness(s: &Stiffness, l: f64) -> Mat12 {
    let mut k = Mat12::zeros();
    let mut put = |i: usize, j: usize, v: f64| {
        k[(i, j)] += v;
        if i != j {
            k[(j, i)] += v;
        }
    };
    let (a, t) = (s.ea / l, s.gj / l);
    for (i, j, c) in [
        (0, 0, a),
        (6, 6, a),
        (0, 6, -a),
        (3, 3, t),
        (9, 9, t),
        (3, 9, -t),
    ] {
        put(i, j, c);
    }
    // Bending in the x–y plane (v, θz) with EIz, and in the x–z plane (w, θy) with EIy: the
    // same cubic-Hermite matrix, the sign of the rotation coupling flipped for θy.
    for (v1, r1, v2, r2, ei, sign) in [(1, 5, 7, 11, s.eiz, 1.0), (2, 4, 8, 10, s.eiy, -1.0)] {
        let (c12, c6, c4, c2) = (
            12.0 * ei / l.powi(3),
            sign * 6.0 * ei / (l * l),
            4.0 * ei / l,
            2.0 * ei / l,
        );
        put(v1, v1, c12);
        put(v2, v2, c12);
        put(v1, v2, -c12);
        put(v1, r1, c6);
        put(v1, r2, c6);
        put(v2, r1, -c6);
        put(v2, r2, -c6);
        put(r1, r1, c4);
        put(r2, r2, c4);
        put(r1, r2, c2);
    }
    k
}

/// Local stiffness of a pin-jointed bar (axial only), in the 12-DOF layout.
pub fn bar_stiffness(s: &Stiffness, l: f64) -> Mat12 {
    let mut k = Mat12::zeros();
    let a = s.ea / l;
    k[(0, 0)] = a;
    k[(6, 6)] = a;
    k[(0, 6)] = -a;
    k[(6, 0)] = -a;
    k
}

/// Strain energy of a member split by action, kN·m.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EnergyParts {
    pub axial: f64,
    pub torsion: f64,
    /// Bending about local y (w, θy) and about local z (v, θz).
    pub bending_y: f64,
    pub bending_z: f64,
}

impl EnergyParts {
    pub fn total(&self) -> f64 {
        self.axial + self.torsion + self.bending_y + self.bending_z
    }
}

/// ½ dᵀkd of each uncoupled group of the local stiffness `k` for local displacements `d`.
pub fn energy_parts(k: &Mat12, d: &Vec12) -> EnergyParts {
    let part = |dofs: &[usize]| {
        let mut e = 0.0;
        for &i in dofs {
            for &j in dofs {
                e += d[i] * k[(i, j)] * d[j];
            }
        }
        0.5 * e
    };
    EnergyParts {
        axial: part(&[0, 6]),
        torsion: part(&[3, 9]),
        bending_y: part(&[2, 4, 8, 10]),
        bending_z: part(&[1, 5, 7, 11]),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rigid_body_motions_cost_no_energy_and_the_matrix_is_symmetric() {
        let s = Stiffness {
            ea: 3.0,
            gj: 0.7,
            eiy: 2.0,
            eiz: 1.1,
        };
        let l = 1.7;
        let frame = LocalFrame::new(DVec3::ZERO, DVec3::new(1.0, 0.8, 1.1), DVec3::Z).unwrap();
        let kg = frame.to_global(&beam_stiffness(&s, l));
        assert!((kg - kg.transpose()).abs().max() < 1e-12);
        let (a, b) = (DVec3::ZERO, frame.x * l);
        // Translation t and rotation ω about a: u(p) = t + ω × (p − a), θ = ω.
        let t = DVec3::new(0.3, -0.2, 0.5);
        let w = DVec3::new(0.1, 0.4, -0.3);
        let mut g = Vec12::zeros();
        for (end, p) in [(0, a), (1, b)] {
            let u = t + w.cross(p - a);
            for i in 0..3 {
                g[6 * end + i] = u[i];
                g[6 * end + 3 + i] = w[i];
            }
        }
        let f = kg * g;
        assert!(f.abs().max() < 1e-12, "{f}");
    }

    #[test]
    fn frame_falls_back_when_the_axis_is_along_the_member() {
        let f = LocalFrame::new(DVec3::ZERO, DVec3::Z, DVec3::Z).unwrap();
        assert!(f.z.dot(f.x).abs() < 1e-12 && (f.z.length() - 1.0).abs() < 1e-12);
        assert!(LocalFrame::new(DVec3::ONE, DVec3::ONE, DVec3::Z).is_none());
    }
}
