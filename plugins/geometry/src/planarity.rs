//! Planar faces (DESIGN §4): an auxiliary unit normal nf per face with nf·(vₖ₊₁ − vₖ) = 0 on
//! every edge of the face and nf·nf = 1 — quadratic equations, as guided projection wants.
//! Triangles are planar by construction and get no rows.

use bevy_ecs::prelude::*;
use nervi_core::mesh::{DVec3, PolyMesh};
use nervi_core::prelude::*;
use nervi_core::solver::{Block, RowSink, cols3, entries};

/// Name of the shared block of per-face unit normals.
pub const FACE_NORMALS: &str = "face_normals";

/// The solver's unit face normals (of planarity, circular or conical), mirrored from the block
/// after every step.
#[derive(Component, Debug, Clone, PartialEq, Default)]
pub struct FaceNormals(pub Vec<DVec3>);

impl nervi_core::solver::BlockValues for FaceNormals {
    fn from_block(values: &[f64], _dim: usize) -> Self {
        Self(values.chunks_exact(3).map(DVec3::from_slice).collect())
    }
}

/// The face-normal block and its component.
pub const FACE_NORMALS_BLOCK: nervi_core::solver::BlockKey<FaceNormals> =
    nervi_core::solver::BlockKey::new(FACE_NORMALS);

#[derive(Component, Debug, Clone, PartialEq)]
pub struct Planarity {
    pub weight: f64,
}

impl Default for Planarity {
    fn default() -> Self {
        Self { weight: 1.0 }
    }
}

/// Planarity error of a face in %: for a quad the distance between its diagonals over their
/// mean length (thesis criterion, max < 2 %); for larger faces the largest distance of a
/// vertex from the plane through the centroid normal to the face's vector area, over the mean
/// diagonal (vertex to the opposite vertex). Triangles: 0.
pub fn planarity_error_pct(mesh: &PolyMesh, p: &[DVec3], f: usize) -> f64 {
    let face = mesh.face(f);
    match face.len() {
        3 => 0.0,
        4 => {
            let [a, b, c, d] = [p[face[0]], p[face[1]], p[face[2]], p[face[3]]];
            let (d1, d2) = (c - a, d - b);
            let mean = 0.5 * (d1.length() + d2.length());
            let cross = d1.cross(d2);
            let dist = if cross.length() > 1e-12 * mean * mean {
                (b - a).dot(cross).abs() / cross.length()
            } else {
                (b - a).cross(d1).length() / d1.length().max(f64::MIN_POSITIVE)
            };
            100.0 * dist / mean
        }
        k => {
            let n = mesh.face_normal(p, f);
            let c = mesh.face_centroid(p, f);
            let dev = face
                .iter()
                .map(|&v| (p[v] - c).dot(n).abs())
                .fold(0.0, f64::max);
            let diag: f64 = (0..k)
                .map(|i| (p[face[i]] - p[face[(i + k / 2) % k]]).length())
                .sum::<f64>()
                / k as f64;
            100.0 * dev / diag
        }
    }
}

/// Max and mean planarity error (%) over the non-triangular faces.
pub fn planarity_stats(mesh: &PolyMesh, p: &[DVec3]) -> Option<(f64, f64)> {
    nervi_core::mesh::max_and_mean(
        (0..mesh.n_faces())
            .filter(|&f| mesh.face_degree(f) > 3)
            .map(|f| planarity_error_pct(mesh, p, f)),
    )
}

/// Declares the shared face-normal block (also used by other constraints).
pub fn declare_face_normals(mesh: &PolyMesh, layout: &mut LayoutBuilder) {
    layout.add(FACE_NORMALS, mesh.n_faces(), 3, 1.0);
}

/// Sets the face normals to the unit normals of the current faces.
pub fn init_face_normals(design: &DesignRef, layout: &Layout, x: &mut [f64]) {
    let b: &Block = layout.block(FACE_NORMALS).expect("face normals declared");
    for f in 0..design.mesh.n_faces() {
        let n = design.mesh.face_normal(design.initial, f);
        x[b.col(f, 0)..b.col(f, 0) + 3].copy_from_slice(&n.to_array());
    }
}

/// The planarity rows of face `f`: nᶠ·(vₖ₊₁ − vₖ)/L = 0 per edge and nᶠ·nᶠ − 1 = 0. Shared with
/// Circularity and Conical, which imply planar faces.
pub fn push_face_plane_rows(
    x: &Vars,
    nb: &Block,
    f: usize,
    inv_l: f64,
    out: &mut RowSink,
    face: &[usize],
) {
    let normal = (cols3(nb, f), x.vec3(nb, f));
    let point = |v: usize| (x.position_cols(v), x.position(v));
    for k in 0..face.len() {
        let (i, j) = (face[k], face[(k + 1) % face.len()]);
        let (e, phi) = entries::dot_difference(normal, point(j), point(i), inv_l);
        out.push(&e, phi);
    }
    let n = normal.1;
    out.push(&entries::vec3(normal.0, 2.0 * n), n.length_squared() - 1.0);
}

impl Constraint for Planarity {
    const NAME: &'static str = "planarity";
    const DESCRIPTION: &'static str =
        "planar faces: a unit normal per face orthogonal to its edges";
    const METRICS: &'static [&'static str] = &["planarity_max_pct", "planarity_mean_pct"];

    fn weight(&self) -> f64 {
        self.weight
    }

    fn set_weight(&mut self, weight: f64) {
        self.weight = weight;
    }

    fn variables(&self, design: &DesignRef, layout: &mut LayoutBuilder) {
        declare_face_normals(design.mesh, layout);
    }

    fn initialize(&self, design: &DesignRef, layout: &Layout, x: &mut [f64]) {
        init_face_normals(design, layout, x);
    }

    fn rows(&self, design: &DesignRef, x: &Vars, out: &mut Rows) {
        let mesh = design.mesh;
        let nb = x.block(FACE_NORMALS);
        let inv_l = 1.0 / design.length_scale;
        out.par_fill(mesh.n_faces(), |f, out| {
            let face = mesh.face(f);
            if face.len() >= 4 {
                push_face_plane_rows(x, nb, f, inv_l, out, face);
            }
        });
    }

    fn metrics(&self, design: &DesignRef, x: &Vars, out: &mut Metrics) {
        if let Some((max, mean)) = planarity_stats(design.mesh, &x.positions()) {
            out.push(
                Self::NAME,
                "planarity_max_pct",
                "max planarity error",
                max,
                "%",
            );
            out.push(
                Self::NAME,
                "planarity_mean_pct",
                "mean planarity error",
                mean,
                "%",
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::FixedVertices;
    use crate::testutil::*;
    use nervi_core::mesh::primitives::{noisy_quad_dome, quad_grid};
    use nervi_core::solver::fd::{FdOptions, check_constraint};

    #[test]
    fn diagonal_distance_of_a_lifted_corner_matches_hand_value() {
        // Unit square with one corner lifted by h: diagonals (0,0,0)-(1,1,0) and (1,0,0)-(0,1,h)
        // are at distance h/2·… computed by hand: |(b−a)·(d1×d2)|/|d1×d2|.
        let mut g = quad_grid(1, 1, 1.0, 1.0);
        g.positions[3].z = 0.1; // vertex (i=1, j=1)
        let d1 = DVec3::new(1.0, 1.0, 0.1);
        let d2 = DVec3::new(-1.0, 1.0, 0.0);
        let c = d1.cross(d2);
        let dist = DVec3::new(1.0, 0.0, 0.0).dot(c).abs() / c.length();
        let mean = 0.5 * (d1.length() + d2.length());
        let e = planarity_error_pct(&g.mesh, &g.positions, 0);
        assert!((e - 100.0 * dist / mean).abs() < 1e-12, "{e}");
        assert!((e - 3.5223).abs() < 1e-3, "{e}");
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let data = noisy_quad_dome(4, 10.0, 3);
        let (mut app, e) = app_with_design(data);
        app.world_mut()
            .entity_mut(e)
            .insert(Planarity { weight: 1.0 });
        let r = check_constraint::<Planarity>(app.world(), e, FdOptions::default());
        assert!(r.max_residual > 1e-3);
        r.assert_ok(1e-6);
    }

    /// Planarity alone (boundary fixed) is solved to round-off in a few Gauss–Newton-like
    /// steps. Staying close to the input needs `Closeness`: see closeness.rs for that test.
    #[test]
    fn noisy_dome_planarity_converges_fast() {
        let data = noisy_quad_dome(24, 20.0, 11);
        let supports = Supports::boundary(&data.mesh, Support::Fixed);
        let (initial_max, _) = planarity_stats(&data.mesh, &data.positions).unwrap();
        assert!(
            initial_max > 2.0,
            "input should be far from planar: {initial_max}"
        );
        let (mut app, e) = app_with_design(data);
        app.world_mut().entity_mut(e).insert((
            supports,
            Planarity { weight: 1.0 },
            FixedVertices::default(),
        ));
        let stats = run(&mut app, e, 8);
        let m = app.world().get::<Metrics>(e).unwrap();
        let max = m.get("planarity_max_pct").unwrap();
        assert!(
            max < 1e-6,
            "max planarity {max}% after {} steps",
            stats.iterations
        );
        assert!(m.get("fixed_max_mm").unwrap() < 1e-3);
    }
}
