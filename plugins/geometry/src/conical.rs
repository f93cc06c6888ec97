//! Conical vertices (thesis §2.1.3, DESIGN §4): the faces around every regular vertex are
//! tangent to a common cone of revolution, so the mesh has a face offset (Liu et al.).
//!
//! The thesis states the condition as an angle sum: with face angles ω₁…ω₄ in cyclic order,
//! ω₁ + ω₃ = ω₂ + ω₄. On planar quads that is equivalent to the existence of a unit cone axis
//! aᵥ with nₖ·aᵥ equal for the four face normals. The angle sum is of high degree in the
//! positions, so the solver uses the axis form, which is quadratic: per vertex an auxiliary
//! axis aᵥ and cosine γᵥ with
//!
//! - nₖ·aᵥ − γᵥ = 0 for the four incident faces, aᵥ·aᵥ − 1 = 0,
//! - nᶠ·(vₖ₊₁ − vₖ)/L = 0 and nᶠ·nᶠ = 1 on every face (as [`crate::Planarity`] writes them,
//!   so that Conical works alone; with Planarity present they only weight planarity more).
//!
//! The metric is the angle sum, from positions only. Caveat: a flat vertex star satisfies the
//! axis form (aᵥ = n, γᵥ = 1, a degenerate cone) whatever its angles, so the equivalence, and
//! the solver's pull towards the angle criterion, weaken where the surface is nearly flat.
//! Only interior vertices of valence 4 whose faces are all quads get cone rows.

use crate::circular::push_face_plane_rows;
use crate::planarity::{FACE_NORMALS, declare_face_normals, init_face_normals};
use bevy_ecs::prelude::*;
use glam::DMat3;
use nervi_core::mesh::{DVec3, PolyMesh};
use nervi_core::prelude::*;
use nervi_core::solver::cols3;

/// Block of cone axes, 3 per vertex (unused where a vertex is not regular).
pub const VERTEX_CONE_AXES: &str = "vertex_cone_axes";
/// Block of cone cosines nₖ·aᵥ, 1 per vertex.
pub const VERTEX_CONE_COS: &str = "vertex_cone_cos";

#[derive(Component, Debug, Clone, PartialEq)]
pub struct Conical {
    pub weight: f64,
}

impl Default for Conical {
    fn default() -> Self {
        Self { weight: 1.0 }
    }
}

/// Faces around `v` in CCW order, without allocating.
fn faces_around(mesh: &PolyMesh, v: usize) -> impl Iterator<Item = usize> + '_ {
    mesh.vertex_outgoing(v).filter_map(|h| mesh.he_face(h))
}

/// Whether `v` gets cone rows: interior, valence 4, four quads.
pub fn is_regular_vertex(mesh: &PolyMesh, v: usize) -> bool {
    !mesh.is_boundary_vertex(v)
        && mesh.valence(v) == 4
        && faces_around(mesh, v).all(|f| mesh.face_degree(f) == 4)
}

/// Angle-sum defect |ω₁ + ω₃ − ω₂ − ω₄| of a regular vertex, in degrees (`None` elsewhere).
/// ωₖ is the angle at `v` between consecutive (CCW) neighbours, i.e. the face angle of the
/// face between them.
pub fn angle_defect_deg(mesh: &PolyMesh, p: &[DVec3], v: usize) -> Option<f64> {
    if !is_regular_vertex(mesh, v) {
        return None;
    }
    let nb = mesh.vertex_neighbors(v);
    let w = |k: usize| {
        let (a, b) = (p[nb[k]] - p[v], p[nb[(k + 1) % 4]] - p[v]);
        // atan2 keeps precision near 0 and π, where acos of the dot product does not.
        a.cross(b).length().atan2(a.dot(b))
    };
    Some((w(0) + w(2) - w(1) - w(3)).abs().to_degrees())
}

/// Max and mean angle-sum defect (degrees) over the regular vertices.
pub fn conical_stats(mesh: &PolyMesh, p: &[DVec3]) -> Option<(f64, f64)> {
    let errs: Vec<f64> = (0..mesh.n_vertices())
        .filter_map(|v| angle_defect_deg(mesh, p, v))
        .collect();
    if errs.is_empty() {
        return None;
    }
    let max = errs.iter().copied().fold(0.0, f64::max);
    Some((max, errs.iter().sum::<f64>() / errs.len() as f64))
}

/// Least-squares cone axis and cosine of a regular vertex: the unit a minimising
/// Σ (nₖ·a − γ)² is the smallest eigenvector of the normals' covariance C. Found by inverse
/// iteration from the area-weighted vertex normal, which also picks the sign and is kept where
/// C vanishes (flat star). Exact on conical vertices, so they start with zero residual.
fn initial_axis(mesh: &PolyMesh, p: &[DVec3], v: usize) -> (DVec3, f64) {
    let normals: Vec<DVec3> = faces_around(mesh, v).map(|f| mesh.face_normal(p, f)).collect();
    let mean = normals.iter().sum::<DVec3>() / normals.len().max(1) as f64;
    let c = normals.iter().fold(DMat3::ZERO, |c, n| {
        let d = *n - mean;
        c + DMat3::from_cols(d * d.x, d * d.y, d * d.z)
    });
    let mut a = mesh.vertex_normal(p, v);
    let trace = c.x_axis.x + c.y_axis.y + c.z_axis.z;
    if trace > 1e-14 && a != DVec3::ZERO {
        let inv = (c + DMat3::from_diagonal(DVec3::splat(1e-9 * trace))).inverse();
        for _ in 0..3 {
            match (inv * a).try_normalize() {
                Some(b) => a = b,
                None => break,
            }
        }
        a *= a.dot(mesh.vertex_normal(p, v)).signum();
    }
    let gamma = normals.iter().map(|n| n.dot(a)).sum::<f64>() / normals.len().max(1) as f64;
    (a, gamma)
}

impl Constraint for Conical {
    const NAME: &'static str = "conical";

    fn weight(&self) -> f64 {
        self.weight
    }

    fn variables(&self, design: &DesignRef, layout: &mut LayoutBuilder) {
        let nv = design.mesh.n_vertices();
        declare_face_normals(design.mesh, layout);
        layout.add(VERTEX_CONE_AXES, nv, 3, 1.0);
        layout.add(VERTEX_CONE_COS, nv, 1, 1.0);
    }

    fn initialize(&self, design: &DesignRef, layout: &Layout, x: &mut [f64]) {
        init_face_normals(design, layout, x);
        let (ab, gb) = (
            layout.block(VERTEX_CONE_AXES).expect("declared"),
            layout.block(VERTEX_CONE_COS).expect("declared"),
        );
        for v in 0..design.mesh.n_vertices() {
            let (a, g) = initial_axis(design.mesh, design.initial, v);
            x[ab.col(v, 0)..ab.col(v, 0) + 3].copy_from_slice(&a.to_array());
            x[gb.col(v, 0)] = g;
        }
    }

    fn rows(&self, design: &DesignRef, x: &Vars, out: &mut Rows) {
        let mesh = design.mesh;
        let (nb, ab, gb) = (
            x.block(FACE_NORMALS),
            x.block(VERTEX_CONE_AXES),
            x.block(VERTEX_CONE_COS),
        );
        let inv_l = 1.0 / design.length_scale;
        out.par_fill(mesh.n_faces(), |f, out| {
            let face = mesh.face(f);
            if face.len() >= 4 {
                push_face_plane_rows(x, nb, f, inv_l, out, face);
            }
        });
        out.par_fill(mesh.n_vertices(), |v, out| {
            if !is_regular_vertex(mesh, v) {
                return;
            }
            let (a, ac) = (x.vec3(ab, v), cols3(ab, v));
            let gc = gb.col(v, 0);
            for f in faces_around(mesh, v) {
                let (n, nc) = (x.vec3(nb, f), cols3(nb, f));
                out.push(
                    &[
                        (nc[0], a.x),
                        (nc[1], a.y),
                        (nc[2], a.z),
                        (ac[0], n.x),
                        (ac[1], n.y),
                        (ac[2], n.z),
                        (gc, -1.0),
                    ],
                    n.dot(a) - x.x[gc],
                );
            }
            out.push(
                &[(ac[0], 2.0 * a.x), (ac[1], 2.0 * a.y), (ac[2], 2.0 * a.z)],
                a.length_squared() - 1.0,
            );
        });
    }

    fn metrics(&self, design: &DesignRef, x: &Vars, out: &mut Metrics) {
        if let Some((max, mean)) = conical_stats(design.mesh, &x.positions()) {
            out.push(Self::NAME, "conical_max_deg", "max conical angle defect", max, "°");
            out.push(Self::NAME, "conical_mean_deg", "mean conical angle defect", mean, "°");
        }
    }
}
