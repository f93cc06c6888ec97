//! Misalignment of principal stress and principal curvature directions, measured from the
//! positions and the force densities only.
//!
//! - Curvature: the one-ring normal-cycle operator with β ≈ sin β (eq. 4.5),
//!   W = Σₑ sym((n_left × n_right) dₑᵀ) over the edges at the vertex, its tangent eigenvectors.
//! - Stress: S̄ = Σₑ wₑ d̄ₑd̄ₑᵀ (eq. 4.4); the principal stress directions of the surface are the
//!   plan vectors ā that are conjugate for ∇²φ = adj(S̄) and orthogonal for the first
//!   fundamental form I of the tangent plane (eqs. 4.1, 4.2): the eigenvectors of I⁻¹ adj(S̄),
//!   lifted onto the tangent plane.
//! - The angle between the two orthogonal frames, in [0°, 45°], at the free interior vertices
//!   whose tangent plane is not vertical (|n_z| ≥ 0.01) and where both anisotropies
//!   |λ₁ − λ₂| / (|λ₁| + |λ₂|) are at least [`MIN_ANISOTROPY`].

use glam::DVec2;
use nervi_core::curvature::principal_from_operator;
use nervi_core::mesh::{DVec3, PolyMesh};
use nervi_core::schema::Supports;
use nervi_equilibrium::stress_tensors;
use rayon::prelude::*;

/// Below this anisotropy a vertex's directions are not defined well enough to compare.
pub const MIN_ANISOTROPY: f64 = 0.1;
/// Tangent planes steeper than this (|n_z| below it) have no projected stress (§4.4.1).
pub const MIN_NORMAL_Z: f64 = 0.01;

/// One vertex's comparison.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VertexAlignment {
    pub vertex: usize,
    /// Angle between the frames, degrees in [0, 45].
    pub angle_deg: f64,
    pub stress_anisotropy: f64,
    pub curvature_anisotropy: f64,
    /// Unit tangent principal stress and curvature directions (the first of each frame).
    pub stress_direction: DVec3,
    pub curvature_direction: DVec3,
}

#[derive(Debug, Clone, PartialEq, Default)]
pub struct AlignmentReport {
    /// Every free interior vertex with a usable tangent plane, anisotropic or not.
    pub vertices: Vec<VertexAlignment>,
    /// Anisotropy-weighted mean angle (weight: product of the two anisotropies) over the
    /// vertices where both are ≥ [`MIN_ANISOTROPY`], degrees.
    pub mean_deg: f64,
    /// 95th percentile of the angle over the same vertices, degrees.
    pub p95_deg: f64,
    /// How many vertices count.
    pub counted: usize,
}

/// The vertices the alignment acts on: interior and unsupported.
pub fn is_aligned_vertex(mesh: &PolyMesh, supports: Option<&Supports>, v: usize) -> bool {
    !mesh.is_boundary_vertex(v) && !supports.is_some_and(|s| s.is_supported(v))
}

/// The one-ring operator of eq. 4.5 and its helpers live with the shape-operator unknowns.
pub use nervi_geometry::shape_operator::{
    SYM3, edge_frame, edge_normal_products, shape_operator_components, shape_operators_eq45,
    sym_matrix, sym_outer,
};

/// Principal stress directions on the tangent plane normal to `n` from S̄ = (xx, yy, xy):
/// (unit first direction, anisotropy), or `None` where the plane is vertical or S̄ vanishes.
pub fn principal_stress(s: [f64; 3], n: DVec3) -> Option<(DVec3, f64)> {
    if n.z.abs() < MIN_NORMAL_Z {
        return None;
    }
    let (hx, hy) = (-n.x / n.z, -n.y / n.z);
    // A = ∇²φ = adj(S̄), G = I; the eigenvectors of G⁻¹A.
    let a = [[s[1], -s[2]], [-s[2], s[0]]];
    let g = [[1.0 + hx * hx, hx * hy], [hx * hy, 1.0 + hy * hy]];
    let det_g = g[0][0] * g[1][1] - g[0][1] * g[1][0];
    let gi = [
        [g[1][1] / det_g, -g[0][1] / det_g],
        [-g[1][0] / det_g, g[0][0] / det_g],
    ];
    let m = [
        [
            gi[0][0] * a[0][0] + gi[0][1] * a[1][0],
            gi[0][0] * a[0][1] + gi[0][1] * a[1][1],
        ],
        [
            gi[1][0] * a[0][0] + gi[1][1] * a[1][0],
            gi[1][0] * a[0][1] + gi[1][1] * a[1][1],
        ],
    ];
    let half_tr = 0.5 * (m[0][0] + m[1][1]);
    let det = m[0][0] * m[1][1] - m[0][1] * m[1][0];
    // Real eigenvalues (G-symmetric matrix); clamp round-off.
    let root = (half_tr * half_tr - det).max(0.0).sqrt();
    let (mu1, mu2) = (half_tr + root, half_tr - root);
    let scale = mu1.abs() + mu2.abs();
    if !(scale > 0.0 && scale.is_finite()) {
        return None;
    }
    let v1 = DVec2::new(m[0][1], mu1 - m[0][0]);
    let v2 = DVec2::new(mu1 - m[1][1], m[1][0]);
    let v = if v1.length_squared() >= v2.length_squared() {
        v1
    } else {
        v2
    };
    // Isotropic: any direction is principal.
    let v = if v.length_squared() > 1e-30 * scale * scale {
        v
    } else {
        DVec2::X
    };
    let lifted = DVec3::new(v.x, v.y, hx * v.x + hy * v.y).normalize();
    Some((lifted, (mu1 - mu2).abs() / scale))
}

/// Compares the frames at every aligned vertex (see the module docs).
pub fn measure(
    mesh: &PolyMesh,
    p: &[DVec3],
    supports: Option<&Supports>,
    w: &[f64],
) -> AlignmentReport {
    let ops = shape_operators_eq45(mesh, p);
    let stress = stress_tensors(mesh, p, w);
    // Per vertex in parallel (a step's metrics read every vertex's eigenvectors); the sums
    // below stay sequential, so the figures do not depend on the threads.
    let vertices: Vec<VertexAlignment> = (0..mesh.n_vertices())
        .into_par_iter()
        .filter(|&v| is_aligned_vertex(mesh, supports, v))
        .filter_map(|v| {
            let n = mesh.vertex_normal(p, v);
            let (s1, stress_anisotropy) = principal_stress(stress[v], n)?;
            let c = principal_from_operator(&ops[v], n);
            let k_scale = c.k1.abs() + c.k2.abs();
            let curvature_anisotropy = if k_scale > 0.0 {
                (c.k1 - c.k2).abs() / k_scale
            } else {
                0.0
            };
            // Both frames are orthonormal in the tangent plane: one angle, folded to [0°, 45°].
            let s1 = (s1 - n * s1.dot(n)).normalize_or_zero();
            let cos = s1.dot(c.d1).abs().max(s1.dot(c.d2).abs()).min(1.0);
            Some(VertexAlignment {
                vertex: v,
                angle_deg: cos.acos().to_degrees(),
                stress_anisotropy,
                curvature_anisotropy,
                stress_direction: s1,
                curvature_direction: c.d1,
            })
        })
        .collect();
    let counted: Vec<&VertexAlignment> = vertices
        .iter()
        .filter(|a| {
            a.stress_anisotropy >= MIN_ANISOTROPY && a.curvature_anisotropy >= MIN_ANISOTROPY
        })
        .collect();
    let (mut sum, mut weight) = (0.0, 0.0);
    for a in &counted {
        let wgt = a.stress_anisotropy * a.curvature_anisotropy;
        sum += wgt * a.angle_deg;
        weight += wgt;
    }
    let mut angles: Vec<f64> = counted.iter().map(|a| a.angle_deg).collect();
    angles.sort_by(f64::total_cmp);
    let p95 = if angles.is_empty() {
        0.0
    } else {
        angles[((angles.len() as f64 * 0.95).ceil() as usize).clamp(1, angles.len()) - 1]
    };
    AlignmentReport {
        mean_deg: if weight > 0.0 { sum / weight } else { 0.0 },
        p95_deg: p95,
        counted: counted.len(),
        vertices,
    }
}
