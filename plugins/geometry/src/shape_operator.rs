//! The discrete shape operator as solver unknowns (thesis eq. 4.5), shared by every term that
//! needs curvature as a variable: the stress–curvature alignment (ch. 4) and the total
//! absolute curvature target (ch. 6). One term, [`ShapeOperator`], owns the unknowns and their
//! defining equations, so that with both terms on a design they are declared and written once.
//! The terms that read them require it (bevy's required components), so a scene never names it.
//!
//! Unknowns and equations: Wᵢ, the extended shape operator (6, symmetric) at every interior
//! vertex, Wᵢ = Σₑ sym(cₑ dₑᵀ) over its edges (eq. 4.5 without 1/Aᵢ), cₑ = n̂_l × n̂_r of the
//! exact unit normals of the edge's faces, written directly in the positions of the vertex's
//! ring. The thesis lowers this to degree 2 with face-normal and cₑ unknowns; the guided
//! projection here linearizes any differentiable row, and the auxiliaries cost more than
//! they help: at 2,809 vertices they made 65k unknowns and a 19.8M-entry factor, 1.3 s a
//! step, where W alone is 3·|V| + 6·|V| unknowns. Exact unit normals also carry the
//! orientation, which normal unknowns with nᶠ·(edge) = 0, |nᶠ|² = 1 leave free: a triangle
//! could then fold over unseen, and a curvature target crumples the mesh into such folds.
//!
//! dₑ = v_target − v_origin of the edge's half-edge; both flip with the orientation, so each
//! product is the edge's own. cₑ is parallel to the edge with length sin βₑ (βₑ the dihedral
//! angle), so Wᵢ = Σₑ ± sin βₑ ℓₑ êₑêₑᵀ is the one-ring normal-cycle curvature measure: its two
//! tangent eigenvalues integrate the principal curvatures over about twice the vertex's
//! barycentric area (every edge is counted at both ends), see [`total_absolute_curvature`].

use bevy_ecs::prelude::*;
use glam::DMat3;
use nervi_core::curvature::symmetric_eigen3;
use nervi_core::mesh::{DVec3, PolyMesh};
use nervi_core::prelude::*;
use nervi_core::solver::Block;
use rayon::prelude::*;

/// Block of the per-vertex operators Wᵢ (six components in [`SYM3`] order).
pub const SHAPE: &str = "shape_operator";

/// Index pairs of the six components of a symmetric 3×3 matrix: xx, yy, zz, xy, yz, xz.
pub const SYM3: [(usize, usize); 6] = [(0, 0), (1, 1), (2, 2), (0, 1), (1, 2), (0, 2)];

/// Component (a, b) of sym(u vᵀ).
#[inline]
pub fn sym_outer(u: DVec3, v: DVec3, (a, b): (usize, usize)) -> f64 {
    0.5 * (u[a] * v[b] + u[b] * v[a])
}

/// The edge's oriented vector d = v_target − v_origin of its half-edge and its left and right
/// faces (`None` on the boundary).
pub fn edge_frame(mesh: &PolyMesh, e: usize) -> (usize, usize, Option<(usize, usize)>) {
    let h = mesh.edge_halfedge(e);
    let (a, b) = (mesh.he_origin(h), mesh.he_target(h));
    let faces = match mesh.edge_faces(e) {
        [Some(l), Some(r)] => Some((l, r)),
        _ => None,
    };
    (a, b, faces)
}

/// Per edge, n_left × n_right of the exact unit face normals (zero on the boundary).
pub fn edge_normal_products(mesh: &PolyMesh, p: &[DVec3]) -> Vec<DVec3> {
    (0..mesh.n_edges())
        .map(|e| match edge_frame(mesh, e) {
            (_, _, Some((l, r))) => mesh.face_normal(p, l).cross(mesh.face_normal(p, r)),
            _ => DVec3::ZERO,
        })
        .collect()
}

/// Eq. 4.5 (without 1/Aᵢ) per vertex, Wᵢ = Σₑ sym(cₑdₑᵀ) over its interior edges, as the six
/// components in [`SYM3`] order, from the per-edge products `c`.
pub fn shape_operator_components(mesh: &PolyMesh, p: &[DVec3], c: &[DVec3]) -> Vec<[f64; 6]> {
    let mut w = vec![[0.0; 6]; mesh.n_vertices()];
    for (e, ce) in c.iter().enumerate() {
        let (a, b, Some(_)) = edge_frame(mesh, e) else {
            continue;
        };
        let d = p[b] - p[a];
        for (k, &pair) in SYM3.iter().enumerate() {
            let m = sym_outer(*ce, d, pair);
            w[a][k] += m;
            w[b][k] += m;
        }
    }
    w
}

/// The symmetric matrix of six components in [`SYM3`] order.
pub fn sym_matrix(w: &[f64; 6]) -> DMat3 {
    let [xx, yy, zz, xy, yz, xz] = *w;
    DMat3::from_cols(
        DVec3::new(xx, xy, xz),
        DVec3::new(xy, yy, yz),
        DVec3::new(xz, yz, zz),
    )
}

/// Curvature operator of eq. 4.5 at every vertex from the exact face normals.
pub fn shape_operators_eq45(mesh: &PolyMesh, p: &[DVec3]) -> Vec<DMat3> {
    let c = edge_normal_products(mesh, p);
    shape_operator_components(mesh, p, &c)
        .iter()
        .map(sym_matrix)
        .collect()
}

/// The two tangent eigenpairs of W at a vertex of normal `n` (the eigenvectors least aligned
/// with it), eigenvectors projected onto the tangent plane, and the third (normal) pair.
pub fn tangent_eigen(w: &DMat3, n: DVec3) -> ([(f64, DVec3); 2], (f64, DVec3)) {
    let (vals, vecs) = symmetric_eigen3(w);
    let mut order = [0, 1, 2];
    order.sort_by(|&i, &j| vecs[i].dot(n).abs().total_cmp(&vecs[j].dot(n).abs()));
    let tangent = [0, 1].map(|k| {
        let i = order[k];
        (
            vals[i],
            (vecs[i] - n * vecs[i].dot(n)).normalize_or(vecs[i]),
        )
    });
    (tangent, (vals[order[2]], vecs[order[2]]))
}

/// Total absolute curvature 𝒞 = ∫|κ₁| + |κ₂| dA of a triangle mesh, as ½ Σᵢ (|λ₁| + |λ₂|) over
/// the tangent eigenvalues of every vertex's Wᵢ (boundary vertices with their interior edges):
/// Σᵢ Wᵢ counts each edge twice, so ½ Wᵢ integrates the curvature over vertex i's share.
/// On a cone band between two coaxial circles it converges to 2π·height (thesis §6.4.3).
pub fn total_absolute_curvature(mesh: &PolyMesh, p: &[DVec3]) -> f64 {
    vertex_absolute_curvature(mesh, p).iter().sum()
}

/// Each vertex's share ½(|λ₁| + |λ₂|) of [`total_absolute_curvature`].
pub fn vertex_absolute_curvature(mesh: &PolyMesh, p: &[DVec3]) -> Vec<f64> {
    shape_operators_eq45(mesh, p)
        .iter()
        .enumerate()
        .map(|(v, w)| {
            let ([(l1, _), (l2, _)], _) = tangent_eigen(w, mesh.vertex_normal(p, v));
            0.5 * (l1.abs() + l2.abs())
        })
        .collect()
}

/// The check of every term that reads W: its definitions must be on the design too (a
/// required component, but the playground can switch it off).
pub fn require_shape_operator(design: &DesignRef) -> Result<(), String> {
    match design.get::<ShapeOperator>() {
        Some(s) if s.weight > 0.0 => Ok(()),
        _ => Err(
            "needs `shape_operator` (the definitions of its curvature unknowns W) on the \
                  same design, at a weight above 0"
                .into(),
        ),
    }
}

/// The vertices where W is defined by a whole ring of faces.
pub fn shape_vertices(mesh: &PolyMesh) -> Vec<bool> {
    (0..mesh.n_vertices())
        .map(|v| !mesh.is_boundary_vertex(v))
        .collect()
}

fn rms(values: impl Iterator<Item = f64>) -> f64 {
    let (mut s, mut n) = (0.0, 0usize);
    for v in values {
        s += v * v;
        n += 1;
    }
    if n == 0 { 0.0 } else { (s / n as f64).sqrt() }
}

/// Declares Wᵢ (idempotent: every term that reads it calls it) and returns the scale of the
/// block, so that a user can scale what it derives from W alike.
pub fn declare(design: &DesignRef, layout: &mut LayoutBuilder) -> f64 {
    let mesh = design.mesh;
    let c = edge_normal_products(mesh, design.initial);
    let w_ops = shape_operator_components(mesh, design.initial, &c);
    let c_scale = rms(c.iter().map(|c| c.length())).max(1e-3);
    let w_scale = rms(w_ops.iter().flat_map(|w| *w)).max(c_scale * design.length_scale);
    layout.add(SHAPE, mesh.n_vertices(), 6, w_scale).scale
}

/// The six components of Wᵢ in the unknowns.
pub fn read_shape(x: &Vars, wb: &Block, v: usize) -> [f64; 6] {
    let c = wb.col(v, 0);
    std::array::from_fn(|k| x.x[c + k])
}

/// Relative size of the regularization of [`unit_normal_jacobian`]: δ = this × L², L the
/// design's length scale (an equilateral triangle of side L has |u| = 0.87 L², so its normal
/// is shortened by 7·10⁻⁵).
pub const NORMAL_REGULARIZATION: f64 = 0.01;

/// The normal n̂ = u/√(|u|² + δ²), u = (p₁ − p₀) × (p₂ − p₀), of a triangle and its derivatives
/// `d[j][m]` = ∂n̂/∂(p_j)_m: with a = p₁ − p₀, b = p₂ − p₀, ∂u = δ₁ × b + a × δ₂ + δ₀ × (a − b)
/// and ∂n̂ = s ∂u − s³ u (u·∂u), s = 1/√(|u|² + δ²). The unit normal up to δ; δ > 0 keeps it
/// and its derivatives bounded as a triangle degenerates (a sliver's exact normal swings by
/// 1/|u| per unit of motion, which stalled the alignment of a free-edge roof whose boundary
/// triangles thinned out), and a degenerate triangle's normal fades to zero instead of
/// pointing anywhere.
pub fn unit_normal_jacobian(p: [DVec3; 3], delta: f64) -> (DVec3, [[DVec3; 3]; 3]) {
    let (a, b) = (p[1] - p[0], p[2] - p[0]);
    let u = a.cross(b);
    let mut d = [[DVec3::ZERO; 3]; 3];
    let norm2 = u.length_squared() + delta * delta;
    if norm2 <= 1e-300 {
        return (DVec3::ZERO, d);
    }
    let s = 1.0 / norm2.sqrt();
    let derive = |du: DVec3| du * s - u * (s * s * s * u.dot(du));
    for (m, e) in DVec3::AXES.into_iter().enumerate() {
        d[0][m] = derive(e.cross(a - b));
        d[1][m] = derive(e.cross(b));
        d[2][m] = derive(a.cross(e));
    }
    (u * s, d)
}

/// Per triangle: its vertices, and its unit normal with the derivatives of
/// [`unit_normal_jacobian`].
pub type FaceNormals = Vec<([usize; 3], (DVec3, [[DVec3; 3]; 3]))>;

/// Every triangle's unit normal and derivatives, once per evaluation (in parallel): each
/// enters the rows of its three vertices, twice each.
pub fn face_normal_jacobians(mesh: &PolyMesh, x: &Vars, delta: f64) -> FaceNormals {
    (0..mesh.n_faces())
        .into_par_iter()
        .map(|f| {
            let face = mesh.face(f);
            let ids = [face[0], face[1], face[2]];
            (ids, unit_normal_jacobian(ids.map(|u| x.position(u)), delta))
        })
        .collect()
}

/// δ of [`unit_normal_jacobian`] for a design of length scale `length_scale`.
pub fn normal_delta(length_scale: f64) -> f64 {
    NORMAL_REGULARIZATION * length_scale * length_scale
}

/// Wᵢ(positions) at interior vertex `v` and its derivatives: per vertex of the ring (v first),
/// ∂W/∂p as `[coordinate][component]`.
pub type ShapeJacobian = Vec<(usize, [[f64; 6]; 3])>;

pub fn shape_operator_jacobian(
    mesh: &PolyMesh,
    x: &Vars,
    v: usize,
    normals: &FaceNormals,
) -> ([f64; 6], ShapeJacobian) {
    let mut w = [0.0; 6];
    let mut jac: ShapeJacobian = vec![(v, [[0.0; 6]; 3])];
    let slot = |jac: &mut ShapeJacobian, u: usize| match jac.iter().position(|e| e.0 == u) {
        Some(i) => i,
        None => {
            jac.push((u, [[0.0; 6]; 3]));
            jac.len() - 1
        }
    };
    for e in mesh.vertex_edges(v) {
        let (a, b, Some((l, r))) = edge_frame(mesh, e) else {
            continue;
        };
        let (fl, (nl, dl)) = normals[l];
        let (fr, (nr, dr)) = normals[r];
        let c = nl.cross(nr);
        let d = x.position(b) - x.position(a);
        for (k, &pair) in SYM3.iter().enumerate() {
            w[k] += sym_outer(c, d, pair);
        }
        // ∂c = ∂n̂_l × n̂_r + n̂_l × ∂n̂_r; ∂d = ±eₘ at the edge's ends.
        for (face, dn, left) in [(fl, dl, true), (fr, dr, false)] {
            for (j, &u) in face.iter().enumerate() {
                let i = slot(&mut jac, u);
                for (m, &dnm) in dn[j].iter().enumerate() {
                    let dc = if left { dnm.cross(nr) } else { nl.cross(dnm) };
                    for (k, &pair) in SYM3.iter().enumerate() {
                        jac[i].1[m][k] += sym_outer(dc, d, pair);
                    }
                }
            }
        }
        for (u, sign) in [(b, 1.0), (a, -1.0)] {
            let i = slot(&mut jac, u);
            for m in 0..3 {
                let dd = DVec3::AXES[m] * sign;
                for (k, &pair) in SYM3.iter().enumerate() {
                    jac[i].1[m][k] += sym_outer(c, dd, pair);
                }
            }
        }
    }
    (w, jac)
}

/// The shape-operator unknowns and their definitions (see the module docs). Weight 1 by
/// default; the terms that use W require it.
#[derive(Component, Debug, Clone, PartialEq)]
pub struct ShapeOperator {
    pub weight: f64,
}

impl Default for ShapeOperator {
    fn default() -> Self {
        Self { weight: 1.0 }
    }
}

impl Constraint for ShapeOperator {
    const NAME: &'static str = "shape_operator";
    const DESCRIPTION: &'static str = "the vertex shape operators W as unknowns (eq. 4.5), for \
         alignment and absolute curvature; triangle meshes";

    fn weight(&self) -> f64 {
        self.weight
    }

    fn set_weight(&mut self, weight: f64) {
        self.weight = weight;
    }

    fn variables(&self, design: &DesignRef, layout: &mut LayoutBuilder) {
        declare(design, layout);
    }

    fn check(&self, design: &DesignRef, _layout: &Layout) -> Result<(), String> {
        match (0..design.mesh.n_faces()).find(|&f| design.mesh.face_degree(f) != 3) {
            Some(f) => Err(format!(
                "works on triangle meshes (the normal-cycle operator of eq. 4.5); face {f} has \
                 {} vertices",
                design.mesh.face_degree(f)
            )),
            None => Ok(()),
        }
    }

    fn initialize(&self, design: &DesignRef, layout: &Layout, x: &mut [f64]) {
        let mesh = design.mesh;
        let c = edge_normal_products(mesh, design.initial);
        let wb = layout.block(SHAPE).expect("declared in variables");
        for (v, w) in shape_operator_components(mesh, design.initial, &c)
            .iter()
            .enumerate()
        {
            x[wb.col(v, 0)..wb.col(v, 0) + 6].copy_from_slice(w);
        }
    }

    /// Wᵢ − Σₑ sym(cₑ dₑᵀ)(positions) = 0 at the interior vertices.
    fn rows(&self, design: &DesignRef, x: &Vars, out: &mut Rows) {
        let mesh = design.mesh;
        let interior = shape_vertices(mesh);
        let wb = x.block(SHAPE);
        let inv = 1.0 / wb.scale;
        let normals = face_normal_jacobians(mesh, x, normal_delta(design.length_scale));
        out.par_fill(mesh.n_vertices(), |v, out| {
            if !interior[v] {
                return;
            }
            let (value, jac) = shape_operator_jacobian(mesh, x, v, &normals);
            let w = read_shape(x, wb, v);
            let mut entries: Vec<(usize, f64)> = Vec::with_capacity(1 + 3 * jac.len());
            for k in 0..6 {
                entries.clear();
                entries.push((wb.col(v, k), inv));
                for (u, d) in &jac {
                    let cols = x.position_cols(*u);
                    entries.extend((0..3).map(|m| (cols[m], -d[m][k] * inv)));
                }
                out.push(&entries, (w[k] - value[k]) * inv);
            }
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nervi_core::mesh::primitives::{cone_frustum_patch, triangulate_quads};

    #[test]
    fn cone_band_total_absolute_curvature_is_two_pi_height() {
        // 𝒞 of a cone between coaxial circles: ∫|κ₁| dA = 2π·h, κ₂ = 0 (thesis §6.4.3); the
        // discrete sum of sin βℓ around a ring of n edges falls short by about (2π/n)²/6.
        for (r0, r1, h) in [(2.0, 1.0, 1.5), (1.0, 1.0, 2.0), (3.0, 1.0, 0.5)] {
            let data = triangulate_quads(&cone_frustum_patch(
                r0,
                r1,
                h,
                std::f64::consts::TAU,
                96,
                12,
            ));
            let c = total_absolute_curvature(&data.mesh, &data.positions);
            let exact = std::f64::consts::TAU * h;
            assert!(
                (c - exact).abs() < 0.005 * exact,
                "r {r0}→{r1}, h {h}: 𝒞 {c} against {exact}"
            );
        }
    }
}
