//! Quality figures of a remesh (research/remesh.md §6), plain numbers the caller can print or
//! serialize.

use crate::closest::TriangleTree;
use crate::field::{angle_defect, cross_angle};
use crate::guide::percentile;
use glam::DVec3;
use nervi_core::mesh::{MeshData, PolyMesh, angle_between};

/// Confidence above which a guide direction counts as well defined for the alignment figures.
pub const CONFIDENT: f64 = 0.5;

#[derive(Debug, Clone, Default, PartialEq, bevy_ecs::component::Component)]
pub struct RemeshMetrics {
    pub vertices: usize,
    pub faces: usize,
    /// Quads / faces.
    pub quad_fraction: f64,
    /// Vertices whose valence differs from a regular quad grid's: 4 inside, 1 + (interior
    /// angle in quarter turns) on the boundary (2 at a 90° corner, 3 on a straight boundary,
    /// 4 at a 270° re-entrant corner).
    pub singular_vertices: usize,
    /// Cones of the designed cross field (interior vertices of the working mesh).
    pub field_cones: usize,
    /// Angle between edges and the nearest guide direction at their midpoints, over the
    /// interior edges (no vertex on the boundary: a boundary edge follows the boundary, and
    /// one to a boundary vertex is cut by it) where the guide is confident, outside the
    /// boundary band and away from the field's cones (degrees).
    pub alignment_mean_deg: f64,
    pub alignment_p95_deg: f64,
    pub alignment_max_deg: f64,
    /// Number of edges the alignment figures are taken over.
    pub alignment_edges: usize,
    /// Mean and 95th percentile of the angle between all edges and the designed cross field
    /// (degrees): how well the lattice follows the field it was made from, band included.
    pub field_alignment_mean_deg: f64,
    pub field_alignment_p95_deg: f64,
    pub edge_length_mean: f64,
    /// Standard deviation / mean of the edge lengths.
    pub edge_length_cv: f64,
    pub min_corner_angle_deg: f64,
    /// Largest corner angle: near 180° a "quad" is a triangle with a vertex on one side.
    pub max_corner_angle_deg: f64,
    /// Two-sided sampled Hausdorff distance to the input over its bounding-box diagonal.
    pub hausdorff_relative: f64,
    /// Faces whose normal points against the input's at their centroid.
    pub flipped_faces: usize,
    /// Interior vertices whose faces fold over each other (see [`is_folded`]): overlaps that
    /// keep every face the right way up.
    pub folded_vertices: usize,
    /// Edges of the largest hole the extraction left (0: none), typically around a cone: it
    /// is patched with interior vertices, or, too small for one, closed by one face.
    pub largest_filled_hole: usize,
    /// The boundary band the field was designed with, in edge lengths (`None`: free).
    pub band: Option<f64>,
    pub seconds: f64,
}

/// The metrics as a plain table, one per line (printed by `nervi remesh` and the tests).
impl std::fmt::Display for RemeshMetrics {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let m = self;
        write!(
            f,
            "vertices {}\nfaces {}\nquad fraction {:.2} %\nsingular vertices {}\nfield cones {}\n\
             alignment mean / p95 / max {:.2} / {:.2} / {:.2} ° ({} edges)\n\
             field alignment mean / p95 {:.2} / {:.2} °\n\
             edge length mean {:.4}, cv {:.3}\nmin / max corner angle {:.1} / {:.1} °\n\
             Hausdorff {:.3} % of the diagonal\nflipped faces {}\nfolded vertices {}\n\
             largest filled hole {} edges\nboundary band {}\n\
             time {:.2} s\n",
            m.vertices,
            m.faces,
            100.0 * m.quad_fraction,
            m.singular_vertices,
            m.field_cones,
            m.alignment_mean_deg,
            m.alignment_p95_deg,
            m.alignment_max_deg,
            m.alignment_edges,
            m.field_alignment_mean_deg,
            m.field_alignment_p95_deg,
            m.edge_length_mean,
            m.edge_length_cv,
            m.min_corner_angle_deg,
            m.max_corner_angle_deg,
            100.0 * m.hausdorff_relative,
            m.flipped_faces,
            m.folded_vertices,
            m.largest_filled_hole,
            m.band
                .map_or("free".to_string(), |b| format!("{b:.2} edge lengths")),
            m.seconds
        )
    }
}

/// Per working-mesh face data the alignment is measured against.
pub struct AlignmentReference<'a> {
    pub tree: &'a TriangleTree,
    pub normals: &'a [DVec3],
    pub guide: &'a [DVec3],
    pub guide_weight: &'a [f64],
    /// Faces within the boundary band (excluded from guide alignment).
    pub in_band: &'a [bool],
    pub field: &'a [DVec3],
    /// Cone positions of the field, and the distance within which edges are left out of the
    /// guide alignment.
    pub cones: &'a [DVec3],
    pub cone_radius: f64,
}

/// The metrics of `out` against `input`, given their Hausdorff [`Deviation`] (computed first,
/// by the caller's check).
pub fn compute(
    out: &MeshData,
    input: &MeshData,
    reference: &AlignmentReference,
    deviation: Deviation,
) -> RemeshMetrics {
    let (m, p) = (&out.mesh, &out.positions);
    let quads = (0..m.n_faces()).filter(|&f| m.face_degree(f) == 4).count();
    let singular = (0..m.n_vertices())
        .filter(|&v| m.valence(v) != regular_valence(m, p, v))
        .count();
    let lengths: Vec<f64> = (0..m.n_edges()).map(|e| m.edge_length(p, e)).collect();
    let mean = lengths.iter().sum::<f64>() / lengths.len().max(1) as f64;
    let var = lengths.iter().map(|l| (l - mean).powi(2)).sum::<f64>() / lengths.len().max(1) as f64;
    let (mut guide_angles, mut field_angles) = (Vec::new(), Vec::new());
    for e in 0..m.n_edges() {
        let [a, b] = m.edge(e);
        let mid = 0.5 * (p[a] + p[b]);
        let Some(c) = reference.tree.closest(mid) else {
            continue;
        };
        let f = c.triangle;
        let n = reference.normals[f];
        let d = p[b] - p[a];
        field_angles.push(cross_angle(d, reference.field[f], n).to_degrees());
        let near_cone = reference
            .cones
            .iter()
            .any(|c| c.distance(mid) < reference.cone_radius);
        let interior = !m.is_boundary_vertex(a) && !m.is_boundary_vertex(b);
        if interior && reference.guide_weight[f] >= CONFIDENT && !reference.in_band[f] && !near_cone
        {
            guide_angles.push(cross_angle(d, reference.guide[f], n).to_degrees());
        }
    }
    let n_al = guide_angles.len();
    let al_mean = guide_angles.iter().fold(0.0, |s, a| s + a) / n_al.max(1) as f64;
    let al_max = guide_angles.iter().copied().fold(0.0, f64::max);
    let al_p95 = percentile(&mut guide_angles, 0.95);
    let (mut min_angle, mut max_angle) = (f64::INFINITY, 0.0f64);
    for f in 0..m.n_faces() {
        let face = m.face(f);
        let k = face.len();
        for i in 0..k {
            let (u, v, w) = (p[face[(i + k - 1) % k]], p[face[i]], p[face[(i + 1) % k]]);
            let (x, y) = (u - v, w - v);
            let angle = angle_between(x, y).to_degrees();
            min_angle = min_angle.min(angle);
            max_angle = max_angle.max(angle);
        }
    }
    let flipped = (0..m.n_faces())
        .filter(|&f| {
            let c = m.face_centroid(p, f);
            reference
                .tree
                .closest(c)
                .is_some_and(|cl| m.face_normal(p, f).dot(reference.normals[cl.triangle]) < 0.0)
        })
        .count();
    RemeshMetrics {
        vertices: m.n_vertices(),
        faces: m.n_faces(),
        quad_fraction: quads as f64 / m.n_faces().max(1) as f64,
        singular_vertices: singular,
        field_cones: reference.cones.len(),
        alignment_mean_deg: al_mean,
        alignment_p95_deg: al_p95,
        alignment_max_deg: al_max,
        alignment_edges: n_al,
        field_alignment_mean_deg: field_angles.iter().sum::<f64>()
            / field_angles.len().max(1) as f64,
        field_alignment_p95_deg: percentile(&mut field_angles, 0.95),
        edge_length_mean: mean,
        edge_length_cv: var.sqrt() / mean.max(f64::MIN_POSITIVE),
        min_corner_angle_deg: min_angle,
        max_corner_angle_deg: max_angle,
        hausdorff_relative: deviation.distance / input.diagonal(),
        flipped_faces: flipped,
        folded_vertices: (0..m.n_vertices()).filter(|&v| is_folded(m, p, v)).count(),
        largest_filled_hole: 0,
        band: None,
        seconds: 0.0,
    }
}

/// Alignment of a remesh's edges with a known cross field: the angle (degrees, cross
/// symmetric) between each edge and `direction_at` its midpoint, over the edges where it
/// returns a direction (`None`: undefined there, e.g. near an umbilic or in a boundary band).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FieldAlignment {
    pub mean_deg: f64,
    pub p95_deg: f64,
    pub max_deg: f64,
    pub edges: usize,
}

pub fn alignment_against(
    out: &MeshData,
    direction_at: impl Fn(DVec3) -> Option<(DVec3, DVec3)>,
) -> FieldAlignment {
    let (m, p) = (&out.mesh, &out.positions);
    let mut angles: Vec<f64> = m
        .edges()
        .filter_map(|[a, b]| {
            let (d, n) = direction_at(0.5 * (p[a] + p[b]))?;
            Some(cross_angle(p[b] - p[a], d, n).to_degrees())
        })
        .collect();
    let edges = angles.len();
    FieldAlignment {
        mean_deg: angles.iter().sum::<f64>() / edges.max(1) as f64,
        max_deg: angles.iter().copied().fold(0.0, f64::max),
        p95_deg: percentile(&mut angles, 0.95),
        edges,
    }
}

/// Whether the faces around interior vertex `v` overlap: in the tangent plane their corners at
/// `v` must all turn counter-clockwise and add up to one turn (give or take 90°, room for the
/// surface's own angle defect).
pub fn is_folded(m: &PolyMesh, p: &[DVec3], v: usize) -> bool {
    if m.is_boundary_vertex(v) {
        return false;
    }
    let n = m.vertex_normal(p, v);
    let mut total = 0.0;
    for h in m.vertex_outgoing(v) {
        if m.he_face(h).is_none() {
            continue;
        }
        let (a, b) = (
            p[m.he_target(h)] - p[v],
            p[m.he_origin(m.he_prev(h))] - p[v],
        );
        let signed = a.cross(b).dot(n).atan2(a.dot(b));
        if signed <= 0.0 {
            return true;
        }
        total += signed;
    }
    (total - std::f64::consts::TAU).abs() > std::f64::consts::FRAC_PI_2
}

/// Valence of `v` in a regular quad grid with the same boundary angle.
fn regular_valence(m: &PolyMesh, p: &[DVec3], v: usize) -> usize {
    if !m.is_boundary_vertex(v) {
        return 4;
    }
    // Boundary angle defect = π − Σ corner angles.
    let angle = std::f64::consts::PI - angle_defect(m, p, v);
    1 + (angle / std::f64::consts::FRAC_PI_2).round().max(1.0) as usize
}

/// Fan triangles of every face, as point triples.
pub fn triangles(mesh: &PolyMesh, p: &[DVec3]) -> Vec<[DVec3; 3]> {
    mesh.faces()
        .flat_map(|f| f[1..].windows(2).map(move |w| [p[f[0]], p[w[0]], p[w[1]]]))
        .collect()
}

/// The farthest a mesh is from another: the distance and the sample point where it is found.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Deviation {
    pub distance: f64,
    pub at: DVec3,
}

/// Two-sided Hausdorff distance, sampled at vertices, edge midpoints and face centroids.
pub fn hausdorff(out: &MeshData, input: &MeshData, input_tree: &TriangleTree) -> Deviation {
    let samples = |d: &MeshData| -> Vec<DVec3> {
        let (m, p) = (&d.mesh, &d.positions);
        let mut s = p.clone();
        s.extend(m.edges().map(|[a, b]| 0.5 * (p[a] + p[b])));
        s.extend((0..m.n_faces()).map(|f| m.face_centroid(p, f)));
        s
    };
    let out_tree = TriangleTree::from_soup(triangles(&out.mesh, &out.positions));
    let none = Deviation {
        distance: 0.0,
        at: DVec3::ZERO,
    };
    let one = |pts: Vec<DVec3>, tree: &TriangleTree| {
        pts.iter()
            .filter_map(|&q| tree.closest(q).map(|c| (c.distance, q)))
            .fold(none, |d, (distance, at)| {
                if distance > d.distance {
                    Deviation { distance, at }
                } else {
                    d
                }
            })
    };
    let (a, b) = (
        one(samples(out), input_tree),
        one(samples(input), &out_tree),
    );
    if b.distance > a.distance { b } else { a }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nervi_core::mesh::primitives::quad_grid;

    #[test]
    fn hausdorff_finds_the_lifted_vertex() {
        let input = quad_grid(4, 4, 4.0, 4.0);
        let tree = TriangleTree::from_soup(triangles(&input.mesh, &input.positions));
        let mut out = input.clone();
        // The interior vertex (1, 1), lifted by 0.3, is the farthest sample from the plane.
        let v = out
            .positions
            .iter()
            .position(|p| (*p - DVec3::new(1.0, 1.0, 0.0)).length() < 1e-12)
            .unwrap();
        out.positions[v].z = 0.3;
        let d = hausdorff(&out, &input, &tree);
        assert!((d.distance - 0.3).abs() < 1e-12, "{d:?}");
        assert!((d.at - DVec3::new(1.0, 1.0, 0.3)).length() < 1e-12, "{d:?}");
        assert_eq!(hausdorff(&input, &input, &tree).distance, 0.0);
    }

    #[test]
    fn a_vertex_pushed_past_its_ring_folds_its_faces() {
        // 2 × 2 unit quads: the centre vertex 4 is the only interior one.
        let mut d = quad_grid(2, 2, 2.0, 2.0);
        assert!(!is_folded(&d.mesh, &d.positions, 4));
        // Moved within its ring: still a proper fan.
        d.positions[4].x += 0.5;
        assert!(!is_folded(&d.mesh, &d.positions, 4));
        // Moved past the ring's right side: two faces turn back over the others. (The normal
        // is the area-weighted one, so the faces' own orientation test may still pass.)
        d.positions[4].x += 1.0;
        assert!(is_folded(&d.mesh, &d.positions, 4));
    }
}
