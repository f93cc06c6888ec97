//! Cross-field design (Knöppel et al. 2013, "globally optimal direction fields"): a 4-direction
//! field per face, stored as its 4th power u = e^{4iφ} in a face frame, so the four directions
//! are one complex number and smoothing is linear. One sparse SPD solve:
//!
//! min Σ_e w_e |u_g − r_fg u_f|² + λ Σ_f A_f c_f |u_f − g_f|²,
//!
//! r_fg the 4th power of the discrete transport across the shared edge, g_f the guide's power
//! value, c_f its confidence, λ = 1/ℓ² for a smoothing length ℓ. Faces on the boundary are
//! fixed to the boundary tangent; faces within a band of it are pulled to the nearest
//! boundary edge, fading into the guide across the band ([`BAND_FALLOFF`]).
//! Cones (singularities) appear where the minimizer needs them; no integers are involved.

use crate::RemeshError;
use faer::linalg::solvers::Solve;
use faer::sparse::{SparseColMat, Triplet};
use faer::{Mat, Side};
use glam::{DVec2, DVec3};
use nervi_core::mesh::{PolyMesh, angle_between};
use std::cmp::Reverse;
use std::collections::BinaryHeap;
use std::f64::consts::{PI, TAU};

/// Per-face orthonormal tangent frames: x along the face's first edge, y = n × x.
#[derive(Debug, Clone)]
pub struct FaceFrames {
    pub normal: Vec<DVec3>,
    pub x: Vec<DVec3>,
    pub y: Vec<DVec3>,
}

impl FaceFrames {
    pub fn new(mesh: &PolyMesh, p: &[DVec3]) -> Self {
        let n = mesh.n_faces();
        let (mut normal, mut x, mut y) = (
            Vec::with_capacity(n),
            Vec::with_capacity(n),
            Vec::with_capacity(n),
        );
        for f in 0..n {
            let face = mesh.face(f);
            let nf = mesh.face_normal(p, f);
            let nf = if nf == DVec3::ZERO { DVec3::Z } else { nf };
            let e = p[face[1]] - p[face[0]];
            let xf = (e - nf * e.dot(nf)).try_normalize();
            let xf = xf.unwrap_or_else(|| nf.any_orthonormal_vector());
            normal.push(nf);
            x.push(xf);
            y.push(nf.cross(xf));
        }
        Self { normal, x, y }
    }

    /// Angle of `v` (projected) in face `f`'s frame.
    pub fn angle(&self, f: usize, v: DVec3) -> f64 {
        v.dot(self.y[f]).atan2(v.dot(self.x[f]))
    }

    /// The unit tangent at angle `a` in face `f`.
    pub fn vector(&self, f: usize, a: f64) -> DVec3 {
        self.x[f] * a.cos() + self.y[f] * a.sin()
    }
}

/// A guide per face: any tangent direction (one of the four) and a confidence in [0, 1].
#[derive(Debug, Clone, Default)]
pub struct FaceGuide {
    pub direction: Vec<DVec3>,
    pub weight: Vec<f64>,
}

#[derive(Debug, Clone, Copy)]
pub struct FieldSettings {
    /// Smoothing length ℓ: the field follows the guide on scales above ℓ.
    pub smoothing: f64,
    /// Faces within this distance of the boundary follow the boundary tangent; `None` leaves
    /// the boundary free.
    pub boundary_band: Option<f64>,
}

/// The designed field: unit power values per face (`power[f]` = e^{4iφ_f} as (re, im)).
#[derive(Debug, Clone)]
pub struct CrossField {
    pub frames: FaceFrames,
    pub power: Vec<DVec2>,
    /// |u_f| of the minimizer: small where guide and smoothness disagree (near cones).
    pub strength: Vec<f64>,
}

impl CrossField {
    /// One of the four unit directions in face `f`.
    pub fn direction(&self, f: usize) -> DVec3 {
        let u = self.power[f];
        self.frames.vector(f, u.y.atan2(u.x) / 4.0)
    }

    /// Cone indices in quarter turns per vertex (+1 = index ¼, valence-3 cone in a quad mesh;
    /// −1 = valence 5). Boundary vertices get 0 (see [`boundary_turning_quarters`]).
    pub fn vertex_indices(&self, mesh: &PolyMesh, p: &[DVec3]) -> Vec<i32> {
        (0..mesh.n_vertices())
            .map(|v| {
                if mesh.is_boundary_vertex(v) {
                    0
                } else {
                    self.raw_index(mesh, p, v).round() as i32
                }
            })
            .collect()
    }

    /// (Σ field rotation relative to transport + 4 × angle defect) / 2π around an interior
    /// vertex: an integer up to round-off.
    pub fn raw_index(&self, mesh: &PolyMesh, p: &[DVec3], v: usize) -> f64 {
        let mut total = 4.0 * angle_defect(mesh, p, v);
        for h in mesh.vertex_outgoing(v) {
            // Dual edge between the faces on both sides of h (interior vertex: both exist).
            let (Some(f), Some(g)) = (mesh.he_face(mesh.he_twin(h)), mesh.he_face(h)) else {
                continue;
            };
            total += self.jump(mesh, p, mesh.he_edge(h), f, g);
        }
        total / TAU
    }

    /// arg(u_g / (r_fg u_f)) in (−π, π]: how much the power field turns across the edge.
    fn jump(&self, mesh: &PolyMesh, p: &[DVec3], e: usize, f: usize, g: usize) -> f64 {
        let r = transport_angle(&self.frames, mesh, p, e, f, g);
        let (uf, ug) = (self.power[f], self.power[g]);
        wrap(ug.y.atan2(ug.x) - uf.y.atan2(uf.x) - r)
    }
}

/// Angle defect 2π − Σ corner angles at an interior vertex (π − Σ on the boundary).
pub fn angle_defect(mesh: &PolyMesh, p: &[DVec3], v: usize) -> f64 {
    let mut sum = 0.0;
    for h in mesh.vertex_outgoing(v) {
        if mesh.he_face(h).is_some() {
            let a = p[mesh.he_target(h)] - p[v];
            let b = p[mesh.he_origin(mesh.he_prev(h))] - p[v];
            sum += angle_between(a, b);
        }
    }
    if mesh.is_boundary_vertex(v) {
        PI - sum
    } else {
        TAU - sum
    }
}

/// The boundary's turning at `v` rounded to quarter turns: with a boundary-aligned field,
/// Σ interior indices (in quarters) = 4χ − Σ these (Poincaré–Hopf).
pub fn boundary_turning_quarters(mesh: &PolyMesh, p: &[DVec3], v: usize) -> i32 {
    (angle_defect(mesh, p, v) / (PI / 2.0)).round() as i32
}

/// 4 × (angle of edge e in g − angle in f): transport of the power field from f to g.
fn transport_angle(
    frames: &FaceFrames,
    mesh: &PolyMesh,
    p: &[DVec3],
    e: usize,
    f: usize,
    g: usize,
) -> f64 {
    let [a, b] = mesh.edge(e);
    let d = p[b] - p[a];
    4.0 * (frames.angle(g, d) - frames.angle(f, d))
}

fn wrap(a: f64) -> f64 {
    let w = a.rem_euclid(TAU);
    if w > PI { w - TAU } else { w }
}

fn polar(a: f64) -> DVec2 {
    DVec2::new(a.cos(), a.sin())
}

/// Across the boundary band the boundary's weight falls as (1 − d/band)^this and the guide's
/// rises to meet it (the two pulls sum: one quadratic with their weighted mean as target).
/// With a uniform pull (the band's old form) the net turned at the band's inner edge, and the
/// 3/5 pairs that turning needs bent the measured edges beside them: on the wave roof at band
/// 3, p95 24° against 9–11° with the fade (falloffs 2–4 within 1.5°; see
/// `tests/remesh_cli.rs`).
pub const BAND_FALLOFF: f64 = 3.0;

/// Solves for the field. Needs a triangle mesh (positions checked by the caller).
pub fn design_cross_field(
    mesh: &PolyMesh,
    p: &[DVec3],
    guide: &FaceGuide,
    settings: &FieldSettings,
) -> Result<CrossField, RemeshError> {
    let nf = mesh.n_faces();
    if guide.direction.len() != nf || guide.weight.len() != nf {
        return Err(RemeshError::BadGuide(format!(
            "{} directions and {} weights for {nf} faces",
            guide.direction.len(),
            guide.weight.len()
        )));
    }
    if !(settings.smoothing > 0.0 && settings.smoothing.is_finite()) {
        return Err(RemeshError::BadSettings(
            "smoothing length must be positive".into(),
        ));
    }
    let frames = FaceFrames::new(mesh, p);
    let area: Vec<f64> = (0..nf).map(|f| mesh.face_area(p, f)).collect();
    // Target power value and weight per face, and the faces fixed to the boundary.
    let mut target: Vec<DVec2> = (0..nf)
        .map(|f| polar(4.0 * frames.angle(f, guide.direction[f])))
        .collect();
    let mut weight: Vec<f64> = guide
        .weight
        .iter()
        .map(|w| {
            if w.is_finite() {
                w.clamp(0.0, 1.0)
            } else {
                0.0
            }
        })
        .collect();
    let mut fixed = vec![false; nf];
    if let Some(band) = settings.boundary_band {
        for (f, e, dist) in boundary_band(mesh, p, band.max(0.0)) {
            let [a, b] = mesh.edge(e);
            let along = polar(4.0 * frames.angle(f, p[b] - p[a]));
            if dist == 0.0 {
                fixed[f] = true;
            }
            // The boundary's pull fades across the band and the guide's grows: the net turns
            // onto the boundary inside the band, not at its inner edge.
            let t = if band > 0.0 {
                (dist / band).min(1.0)
            } else {
                0.0
            };
            let wb = (1.0 - t).powf(BAND_FALLOFF);
            let wg = (1.0 - wb) * weight[f];
            target[f] = (along * wb + target[f] * wg) / (wb + wg).max(f64::MIN_POSITIVE);
            weight[f] = wb + wg;
        }
    }
    if !fixed.iter().any(|&x| x) && weight.iter().all(|&w| w == 0.0) {
        return Err(RemeshError::DegenerateField(
            "the guide has no confident direction and there is no boundary to align to (a \
             boundary band gives the field the boundary to follow)"
                .into(),
        ));
    }
    let lambda = 1.0 / (settings.smoothing * settings.smoothing);
    let mut index = vec![usize::MAX; nf];
    let mut n_free = 0;
    for f in 0..nf {
        if !fixed[f] {
            index[f] = n_free;
            n_free += 1;
        }
    }
    let mut power: Vec<DVec2> = target.clone();
    let mut strength = vec![1.0; nf];
    if n_free > 0 {
        let mut trip: Vec<Triplet<usize, usize, f64>> = Vec::with_capacity(12 * n_free);
        let mut rhs = vec![0.0; 2 * n_free];
        let mut diag = vec![0.0; n_free];
        for f in 0..nf {
            if !fixed[f] {
                let k = index[f];
                let w = lambda * area[f] * weight[f];
                diag[k] += w;
                rhs[2 * k] += w * target[f].x;
                rhs[2 * k + 1] += w * target[f].y;
            }
        }
        for e in 0..mesh.n_edges() {
            let [Some(f), Some(g)] = mesh.edge_faces(e) else {
                continue;
            };
            let dual = mesh.face_centroid(p, f).distance(mesh.face_centroid(p, g));
            let w = mesh.edge_length(p, e) / dual.max(1e-12 * mesh.edge_length(p, e));
            let r = polar(transport_angle(&frames, mesh, p, e, f, g));
            match (fixed[f], fixed[g]) {
                (true, true) => {}
                (false, false) => {
                    let (i, j) = (index[f], index[g]);
                    diag[i] += w;
                    diag[j] += w;
                    // Hermitian entry H_gf = −w r; real 2×2 block [[a, −b], [b, a]].
                    push_block(&mut trip, j, i, -w * r.x, -w * r.y);
                    push_block(&mut trip, i, j, -w * r.x, w * r.y);
                }
                (true, false) => {
                    let j = index[g];
                    diag[j] += w;
                    let ru = cmul(r, target[f]);
                    rhs[2 * j] += w * ru.x;
                    rhs[2 * j + 1] += w * ru.y;
                }
                (false, true) => {
                    // |u_g − r u_f|² = |conj(r) u_g − u_f|²: u_f pulled to conj(r) u_g.
                    let i = index[f];
                    diag[i] += w;
                    let ru = cmul(DVec2::new(r.x, -r.y), target[g]);
                    rhs[2 * i] += w * ru.x;
                    rhs[2 * i + 1] += w * ru.y;
                }
            }
        }
        // A tiny ridge keeps the system definite where nothing anchors a component.
        let mean_diag = diag.iter().sum::<f64>() / n_free as f64;
        for (k, d) in diag.iter().enumerate() {
            let d = d + 1e-10 * mean_diag;
            trip.push(Triplet::new(2 * k, 2 * k, d));
            trip.push(Triplet::new(2 * k + 1, 2 * k + 1, d));
        }
        let a = SparseColMat::<usize, f64>::try_new_from_triplets(2 * n_free, 2 * n_free, &trip)
            .map_err(|e| RemeshError::Solver(format!("{e:?}")))?;
        let llt = a
            .sp_cholesky(Side::Lower)
            .map_err(|e| RemeshError::Solver(format!("cross-field Cholesky failed: {e:?}")))?;
        let mut x = Mat::from_fn(2 * n_free, 1, |i, _| rhs[i]);
        llt.solve_in_place(x.as_mut());
        for f in 0..nf {
            if !fixed[f] {
                let k = index[f];
                let u = DVec2::new(x[(2 * k, 0)], x[(2 * k + 1, 0)]);
                strength[f] = u.length();
                power[f] = u.try_normalize().unwrap_or(DVec2::X);
            }
        }
    }
    Ok(CrossField {
        frames,
        power,
        strength,
    })
}

fn cmul(a: DVec2, b: DVec2) -> DVec2 {
    DVec2::new(a.x * b.x - a.y * b.y, a.x * b.y + a.y * b.x)
}

/// Off-diagonal complex entry (row block i, column block j) = a + ib as a real 2×2 block.
fn push_block(trip: &mut Vec<Triplet<usize, usize, f64>>, i: usize, j: usize, a: f64, b: f64) {
    trip.push(Triplet::new(2 * i, 2 * j, a));
    trip.push(Triplet::new(2 * i, 2 * j + 1, -b));
    trip.push(Triplet::new(2 * i + 1, 2 * j, b));
    trip.push(Triplet::new(2 * i + 1, 2 * j + 1, a));
}

/// Faces within `band` of the boundary (face-graph distance between centroids), each with its
/// nearest boundary edge and distance (0 for faces on the boundary).
pub fn boundary_band(mesh: &PolyMesh, p: &[DVec3], band: f64) -> Vec<(usize, usize, f64)> {
    let nf = mesh.n_faces();
    let mut dist = vec![f64::INFINITY; nf];
    let mut label = vec![usize::MAX; nf];
    let mut heap = BinaryHeap::new();
    for e in 0..mesh.n_edges() {
        if let [Some(f), None] = mesh.edge_faces(e)
            && dist[f] > 0.0
        {
            dist[f] = 0.0;
            label[f] = e;
            heap.push(Reverse((Ordered(0.0), f)));
        }
    }
    let centroid: Vec<DVec3> = (0..nf).map(|f| mesh.face_centroid(p, f)).collect();
    while let Some(Reverse((Ordered(d), f))) = heap.pop() {
        if d > dist[f] {
            continue;
        }
        for g in mesh.face_neighbors(f).flatten() {
            let nd = d + centroid[f].distance(centroid[g]);
            if nd < dist[g] && nd <= band {
                dist[g] = nd;
                label[g] = label[f];
                heap.push(Reverse((Ordered(nd), g)));
            }
        }
    }
    (0..nf)
        .filter(|&f| dist[f].is_finite())
        .map(|f| (f, label[f], dist[f]))
        .collect()
}

/// f64 with a total order, for the heap.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ordered(pub f64);
impl Eq for Ordered {}
impl PartialOrd for Ordered {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Ordered {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.0.total_cmp(&other.0)
    }
}

/// Per-vertex cross directions from the face field: the area- and strength-weighted mean of
/// the faces' *power values* (never of the vectors) in the vertex tangent plane.
pub fn vertex_directions(
    mesh: &PolyMesh,
    p: &[DVec3],
    field: &CrossField,
    normals: &[DVec3],
) -> Vec<DVec3> {
    (0..mesh.n_vertices())
        .map(|v| {
            let n = normals[v];
            let x = n.any_orthonormal_vector();
            let y = n.cross(x);
            let mut sum = DVec2::ZERO;
            for f in mesh.vertex_faces(v) {
                let d = field.direction(f);
                let a = 4.0 * d.dot(y).atan2(d.dot(x));
                sum += polar(a) * (mesh.face_area(p, f) * field.strength[f].max(1e-6));
            }
            let a = sum.y.atan2(sum.x) / 4.0;
            x * a.cos() + y * a.sin()
        })
        .collect()
}

/// Smallest angle (radians, in [0, π/4]) between two cross fields' directions `a` and `b`
/// (4-fold symmetric: 90° apart counts as aligned).
pub fn cross_angle(a: DVec3, b: DVec3, normal: DVec3) -> f64 {
    let (a, b) = (a - normal * a.dot(normal), b - normal * b.dot(normal));
    let ang = a.cross(b).dot(normal).atan2(a.dot(b));
    let q = ang.rem_euclid(PI / 2.0);
    q.min(PI / 2.0 - q)
}

#[cfg(test)]
mod tests {
    use super::*;
    use nervi_core::curvature::{face_curvatures, shape_operators};
    use nervi_core::mesh::MeshData;
    use nervi_core::mesh::primitives::{
        cylinder_patch, disk, lift, paraboloid_height, quad_grid, torus_patch, triangulate_quads,
    };

    fn curvature_guide(d: &MeshData, r: f64) -> FaceGuide {
        let ops = shape_operators(&d.mesh, &d.positions, r).unwrap();
        let c = face_curvatures(&d.mesh, &d.positions, &ops);
        let kmax = c.iter().map(|c| c.anisotropy()).fold(0.0, f64::max);
        FaceGuide {
            direction: c.iter().map(|c| c.d1).collect(),
            weight: c
                .iter()
                .map(|c| (c.anisotropy() / (0.25 * kmax)).min(1.0))
                .collect(),
        }
    }

    fn no_guide(d: &MeshData) -> FaceGuide {
        FaceGuide {
            direction: vec![DVec3::X; d.mesh.n_faces()],
            weight: vec![0.0; d.mesh.n_faces()],
        }
    }

    /// Poincaré–Hopf with a boundary-aligned field: Σ interior indices + Σ boundary turning
    /// (both in quarter turns) = 4χ. Also checks every raw index is an integer.
    fn assert_poincare_hopf(d: &MeshData, field: &CrossField) -> Vec<i32> {
        let (m, p) = (&d.mesh, &d.positions);
        let idx = field.vertex_indices(m, p);
        for v in (0..m.n_vertices()).filter(|&v| !m.is_boundary_vertex(v)) {
            let raw = field.raw_index(m, p, v);
            assert!((raw - raw.round()).abs() < 1e-6, "vertex {v}: {raw}");
        }
        let interior: i32 = idx.iter().sum();
        let turning: i32 = m
            .boundary_vertices()
            .iter()
            .map(|&v| boundary_turning_quarters(m, p, v))
            .sum();
        assert_eq!(interior + turning, 4 * m.euler_characteristic() as i32);
        idx
    }

    #[test]
    fn cylinder_field_follows_principal_directions() {
        let d = triangulate_quads(&cylinder_patch(2.0, 4.0, 2.0, 24, 24));
        let s = FieldSettings {
            smoothing: 0.2,
            boundary_band: Some(0.3),
        };
        let field =
            design_cross_field(&d.mesh, &d.positions, &curvature_guide(&d, 0.5), &s).unwrap();
        let idx = assert_poincare_hopf(&d, &field);
        assert!(idx.iter().all(|&i| i == 0));
        for f in 0..d.mesh.n_faces() {
            let err = cross_angle(field.direction(f), DVec3::Z, field.frames.normal[f]);
            assert!(err.to_degrees() < 0.5, "face {f}: {}", err.to_degrees());
        }
    }

    #[test]
    fn disk_boundary_field_has_four_quarter_cones() {
        // Aligned to an ellipse with no guide: index +1 as four +¼ cones, nothing else. (On
        // an exact circle the power field's minimizer is z⁴: one order-4 zero at the centre.)
        let mut d = disk(1.0, 12, 48);
        d.positions.iter_mut().for_each(|p| p.x *= 1.6);
        let s = FieldSettings {
            smoothing: 0.2,
            boundary_band: Some(0.0),
        };
        let field = design_cross_field(&d.mesh, &d.positions, &no_guide(&d), &s).unwrap();
        let idx = assert_poincare_hopf(&d, &field);
        let cones: Vec<i32> = idx.into_iter().filter(|&i| i != 0).collect();
        assert_eq!(cones, vec![1, 1, 1, 1]);
    }

    #[test]
    fn closed_torus_principal_field_has_no_cones() {
        let tau = std::f64::consts::TAU;
        let d = triangulate_quads(&torus_patch(3.0, 1.0, (0.0, tau), (0.0, tau), 48, 16));
        assert!(d.mesh.is_closed() && d.mesh.euler_characteristic() == 0);
        let s = FieldSettings {
            smoothing: 0.3,
            boundary_band: None,
        };
        let field =
            design_cross_field(&d.mesh, &d.positions, &curvature_guide(&d, 0.6), &s).unwrap();
        let idx = assert_poincare_hopf(&d, &field);
        assert!(
            idx.iter().all(|&i| i == 0),
            "{:?}",
            idx.iter().filter(|&&i| i != 0).count()
        );
    }

    #[test]
    fn guide_against_the_boundary_keeps_poincare_hopf() {
        // Principal directions along x, y; boundary turned 30°: the field blends, and
        // whatever cones appear, the indices add up.
        let mut d = quad_grid(20, 20, 4.0, 4.0);
        let a = 30f64.to_radians();
        for p in &mut d.positions {
            *p = DVec3::new(
                a.cos() * p.x - a.sin() * p.y,
                a.sin() * p.x + a.cos() * p.y,
                0.0,
            );
        }
        lift(&mut d, paraboloid_height(0.4, 0.1));
        let d = triangulate_quads(&d);
        let s = FieldSettings {
            smoothing: 0.2,
            boundary_band: Some(0.4),
        };
        let field =
            design_cross_field(&d.mesh, &d.positions, &curvature_guide(&d, 0.5), &s).unwrap();
        assert_poincare_hopf(&d, &field);
        // The centre follows the guide, not the boundary.
        let centre = (0..d.mesh.n_faces())
            .min_by(|&f, &g| {
                let c = |f| d.mesh.face_centroid(&d.positions, f).truncate().length();
                c(f).total_cmp(&c(g))
            })
            .unwrap();
        let err = cross_angle(
            field.direction(centre),
            DVec3::X,
            field.frames.normal[centre],
        );
        assert!(err.to_degrees() < 5.0, "{}", err.to_degrees());
    }

    #[test]
    fn nothing_to_follow_is_an_error() {
        let d = triangulate_quads(&quad_grid(4, 4, 1.0, 1.0));
        let s = FieldSettings {
            smoothing: 0.2,
            boundary_band: None,
        };
        assert!(matches!(
            design_cross_field(&d.mesh, &d.positions, &no_guide(&d), &s),
            Err(RemeshError::DegenerateField(_))
        ));
        let short = FaceGuide::default();
        assert!(matches!(
            design_cross_field(&d.mesh, &d.positions, &short, &s),
            Err(RemeshError::BadGuide(_))
        ));
    }
}
