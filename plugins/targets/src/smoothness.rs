//! Measures of visual smoothness (thesis §6.3–6.4), from the geometry alone.
//!
//! - The mesh energy 𝓔 = Σₑ ℓₑ·2|sin(αₑ/2)| = Σₑ ℓₑ‖n_l − n_r‖ over interior edges (§6.4): at the
//!   limit of refinement principal meshes minimize it on saddle-shaped surfaces (Prop. 9), and
//!   on them it tends to the total absolute curvature 𝒞 (eq. 6.6).
//! - The good-saddle check (§6.3.2): a valence-6 vertex star is a saddle when its edges cross
//!   the tangent plane four times; it is good when the runs of edges above and below are
//!   1, 2, 1, 2 around it and the two faces that do not cut the tangent plane are no
//!   inflection faces. Good saddles have normal pyramids free of self-intersections (Prop. 8).

use nervi_core::mesh::{DVec3, PolyMesh};

/// 𝓔(M) = Σₑ ℓₑ‖n_l − n_r‖ over the interior edges, any polygon mesh (face normals by
/// Newell's method).
pub fn mesh_energy(mesh: &PolyMesh, p: &[DVec3]) -> f64 {
    (0..mesh.n_edges())
        .filter_map(|e| match mesh.edge_faces(e) {
            [Some(l), Some(r)] => {
                let [a, b] = mesh.edge(e);
                let dn = mesh.face_normal(p, l) - mesh.face_normal(p, r);
                Some(p[a].distance(p[b]) * dn.length())
            }
            _ => None,
        })
        .sum()
}

/// What the star of an interior vertex is (§6.3).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StarShape {
    /// The edges cross the tangent plane at most twice (convex or flat star).
    NotSaddle,
    /// A valence-6 saddle with runs 1, 2, 1, 2 and no inflection face off the plane.
    GoodSaddle,
    /// Any other saddle (another run pattern, an inflection face, or valence ≠ 6, where the
    /// thesis defines no good form).
    BadSaddle,
}

/// Classifies the star of interior vertex `v`, tangent plane normal to the area-weighted
/// vertex normal. `None` for boundary vertices.
pub fn star_shape(mesh: &PolyMesh, p: &[DVec3], v: usize) -> Option<StarShape> {
    if mesh.is_boundary_vertex(v) {
        return None;
    }
    let ring = mesh.vertex_neighbors(v);
    let k = ring.len();
    let n = mesh.vertex_normal(p, v);
    let above: Vec<bool> = ring.iter().map(|&w| n.dot(p[w] - p[v]) > 0.0).collect();
    let changes = (0..k).filter(|&i| above[i] != above[(i + 1) % k]).count();
    if changes < 4 {
        return Some(StarShape::NotSaddle);
    }
    if k != 6 || changes != 4 {
        return Some(StarShape::BadSaddle);
    }
    // Rotate so that the ring starts a run; the run lengths must alternate 1, 2, 1, 2.
    let start = (0..k)
        .find(|&i| above[i] != above[(i + k - 1) % k])
        .unwrap();
    let mut runs = Vec::new();
    let mut len = 0;
    for j in 0..k {
        let i = (start + j) % k;
        len += 1;
        if above[i] != above[(i + 1) % k] {
            runs.push((len, (i + k + 1 - len) % k));
            len = 0;
        }
    }
    let lengths: Vec<usize> = runs.iter().map(|r| r.0).collect();
    if lengths != [1, 2, 1, 2] && lengths != [2, 1, 2, 1] {
        return Some(StarShape::BadSaddle);
    }
    // The face (v, w_i, w_{i+1}) inside each run of two does not cut the tangent plane; it is
    // an inflection face when its neighbours' far vertices lie on both sides of its plane.
    for &(_, first) in runs.iter().filter(|r| r.0 == 2) {
        let w = |j: usize| p[ring[(first + j + k) % k]];
        let nf = (w(0) - p[v]).cross(w(1) - p[v]);
        let before = nf.dot(w(k - 1) - p[v]);
        let after = nf.dot(w(2) - p[v]);
        if before * after < 0.0 {
            return Some(StarShape::BadSaddle);
        }
    }
    Some(StarShape::GoodSaddle)
}

/// Counts of the interior stars by shape.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SaddleReport {
    pub saddles: usize,
    pub good: usize,
}

impl SaddleReport {
    /// Good saddles among all saddles, % (100 when there are none).
    pub fn good_pct(&self) -> f64 {
        if self.saddles == 0 {
            100.0
        } else {
            100.0 * self.good as f64 / self.saddles as f64
        }
    }
}

pub fn saddles(mesh: &PolyMesh, p: &[DVec3]) -> SaddleReport {
    let mut r = SaddleReport::default();
    for v in 0..mesh.n_vertices() {
        match star_shape(mesh, p, v) {
            Some(StarShape::GoodSaddle) => {
                r.saddles += 1;
                r.good += 1;
            }
            Some(StarShape::BadSaddle) => r.saddles += 1,
            _ => {}
        }
    }
    r
}
