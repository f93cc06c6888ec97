//! Vertex buffers of the viewport: shaded faces coloured per face and edges as prisms
//! ("beams") coloured per edge. Plain arrays, so the geometry is testable without a GPU.

use crate::colormap::Rgb;
use bevy::math::Vec3;
use nervi_core::mesh::{DVec3, PolyMesh};

pub fn to_vec3(p: DVec3) -> Vec3 {
    Vec3::new(p.x as f32, p.y as f32, p.z as f32)
}

pub fn to_dvec3(p: Vec3) -> DVec3 {
    DVec3::new(p.x as f64, p.y as f64, p.z as f64)
}

/// Triangle-list buffers with per-vertex normals and colours.
#[derive(Debug, Default, Clone, PartialEq)]
pub struct Buffers {
    pub positions: Vec<[f32; 3]>,
    pub normals: Vec<[f32; 3]>,
    pub colors: Vec<[f32; 4]>,
    pub indices: Vec<u32>,
}

fn linear(c: Rgb) -> [f32; 4] {
    // Vertex colours are linear in bevy's shaders; the maps are defined in sRGB.
    let f = |x: f32| {
        if x <= 0.04045 {
            x / 12.92
        } else {
            ((x + 0.055) / 1.055).powf(2.4)
        }
    };
    [f(c[0]), f(c[1]), f(c[2]), 1.0]
}

/// Faces as triangle fans, one colour per face, smooth vertex normals (curved glass reads
/// as curved). Vertices are duplicated per face so colours stay flat per panel. Faces with a
/// vertex out of range or a non-finite position are skipped rather than drawn wrong.
pub fn face_buffers(mesh: &PolyMesh, p: &[DVec3], face_color: impl Fn(usize) -> Rgb) -> Buffers {
    let mut b = Buffers::default();
    if p.len() != mesh.n_vertices() {
        return b;
    }
    let normals: Vec<Vec3> = (0..mesh.n_vertices())
        .map(|v| to_vec3(mesh.vertex_normal(p, v)).normalize_or(Vec3::Z))
        .collect();
    for f in 0..mesh.n_faces() {
        let face = mesh.face(f);
        if face.len() < 3 || face.iter().any(|&v| !p[v].is_finite()) {
            continue;
        }
        let color = linear(face_color(f));
        let base = b.positions.len() as u32;
        for &v in face {
            b.positions.push(to_vec3(p[v]).to_array());
            b.normals.push(normals[v].to_array());
            b.colors.push(color);
        }
        for k in 1..face.len() as u32 - 1 {
            b.indices.extend([base, base + k, base + k + 1]);
        }
    }
    b
}

/// One beam: a prism of `radius` from `a` to `b`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Beam {
    pub a: Vec3,
    pub b: Vec3,
    pub radius: f32,
    pub color: Rgb,
}

/// Sides of a beam's prism: enough to look round at the sizes beams appear on screen.
pub const BEAM_SIDES: u32 = 6;

/// Every beam as an open prism in one buffer (one draw call for thousands of members).
pub fn beam_buffers(beams: &[Beam]) -> Buffers {
    let n = BEAM_SIDES;
    let mut b = Buffers::default();
    for beam in beams {
        let axis = beam.b - beam.a;
        let Some(d) = axis.try_normalize() else {
            continue;
        };
        if !beam.a.is_finite() || !beam.b.is_finite() || !beam.radius.is_finite() {
            continue;
        }
        let helper = if d.z.abs() < 0.9 { Vec3::Z } else { Vec3::X };
        let u = d.cross(helper).normalize();
        let v = d.cross(u);
        let color = linear(beam.color);
        let base = b.positions.len() as u32;
        for k in 0..n {
            let angle = std::f32::consts::TAU * k as f32 / n as f32;
            let radial = angle.cos() * u + angle.sin() * v;
            for end in [beam.a, beam.b] {
                b.positions.push((end + beam.radius * radial).to_array());
                b.normals.push(radial.to_array());
                b.colors.push(color);
            }
        }
        for k in 0..n {
            let (i0, i1) = (base + 2 * k, base + 2 * ((k + 1) % n));
            // Outward-facing (counter-clockwise seen from outside).
            b.indices.extend([i0, i1, i0 + 1, i0 + 1, i1, i1 + 1]);
        }
    }
    b
}

#[cfg(test)]
mod tests {
    use super::*;
    use nervi_core::mesh::primitives::quad_grid;

    #[test]
    fn faces_are_fans_with_flat_colours() {
        let g = quad_grid(2, 2, 2.0, 2.0);
        let b = face_buffers(&g.mesh, &g.positions, |f| {
            if f == 0 { [1.0, 0.0, 0.0] } else { [1.0; 3] }
        });
        assert_eq!(b.positions.len(), 16);
        assert_eq!(b.indices.len(), 4 * 2 * 3);
        assert_eq!(b.colors[0], [1.0, 0.0, 0.0, 1.0]);
        assert_eq!(b.colors[4], [1.0, 1.0, 1.0, 1.0]);
        assert!(b.normals.iter().all(|n| (n[2].abs() - 1.0).abs() < 1e-5));
    }

    #[test]
    fn bad_positions_give_no_garbage() {
        let g = quad_grid(2, 2, 2.0, 2.0);
        assert!(
            face_buffers(&g.mesh, &g.positions[..3], |_| [1.0; 3])
                .indices
                .is_empty()
        );
        let mut p = g.positions.clone();
        p[4] = DVec3::NAN; // the centre vertex: all four faces
        assert!(face_buffers(&g.mesh, &p, |_| [1.0; 3]).indices.is_empty());
    }

    #[test]
    fn beam_prism_has_radius_and_outward_normals() {
        let beam = Beam {
            a: Vec3::ZERO,
            b: Vec3::new(0.0, 0.0, 2.0),
            radius: 0.1,
            color: [1.0; 3],
        };
        let b = beam_buffers(&[
            beam,
            Beam {
                b: Vec3::ZERO,
                ..beam
            },
        ]);
        assert_eq!(
            b.positions.len() as u32,
            2 * BEAM_SIDES,
            "degenerate beam skipped"
        );
        assert_eq!(b.indices.len() as u32, 6 * BEAM_SIDES);
        for (p, n) in b.positions.iter().zip(&b.normals) {
            let radial = Vec3::new(p[0], p[1], 0.0);
            assert!((radial.length() - 0.1).abs() < 1e-6);
            assert!(radial.normalize().dot(Vec3::from_array(*n)) > 0.999);
        }
        // Triangle winding agrees with the outward normal.
        for t in b.indices.chunks(3) {
            let [a, c, d] = [t[0], t[1], t[2]].map(|i| Vec3::from_array(b.positions[i as usize]));
            let face_n = (c - a).cross(d - a);
            let centre = (a + c + d) / 3.0;
            assert!(face_n.dot(Vec3::new(centre.x, centre.y, 0.0)) > 0.0);
        }
    }

    #[test]
    fn srgb_to_linear_endpoints() {
        assert_eq!(linear([0.0, 1.0, 0.0]), [0.0, 1.0, 0.0, 1.0]);
    }
}
