//! The guide field on the working mesh: a direction and a confidence in [0, 1] per face.
//! Every guide's confidence is finally multiplied by its coherence (see [`coherence`]): a
//! direction the neighbourhood does not share is noise at the scale of a panel.

use crate::RemeshError;
use crate::field::{FaceFrames, FaceGuide, Ordered};
use crate::prepare::Working;
use glam::{DVec2, DVec3};
use nervi_core::curvature::{face_curvatures, shape_operators};
use nervi_core::mesh::PolyMesh;
use rayon::prelude::*;
use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// What the cross field should follow.
#[derive(Debug, Clone, PartialEq)]
pub enum Guide {
    /// Principal curvature directions (normal-cycle operator over a ball of `radius`, default
    /// the target edge length but at least two mean input edge lengths); confidence from the relative anisotropy and the directions'
    /// coherence over a ball (see [`coherence`]).
    Curvature { radius: Option<f64> },
    /// One tangent direction per input vertex (any of the four) with a weight ≥ 0, e.g. the
    /// principal stress direction and |σ₁ − σ₂|. Weights are scaled by their 90th percentile.
    VertexField {
        directions: Vec<DVec3>,
        weights: Vec<f64>,
    },
    /// Principal directions of a symmetric tensor field per input vertex (the direction of
    /// the first value) and its two principal values, e.g. the stress estimate: confidence
    /// from the relative anisotropy, as for curvature (an isotropic stress state has no
    /// direction).
    Principal {
        directions: Vec<DVec3>,
        principal: Vec<[f64; 2]>,
    },
    /// One direction and weight per input face.
    FaceField {
        directions: Vec<DVec3>,
        weights: Vec<f64>,
    },
    /// No guide: the smoothest field aligned to the boundary.
    None,
}

/// Smallest default curvature radius, in mean input edge lengths.
const INPUT_EDGES: f64 = 2.0;
/// Curvatures below this fraction of the surface's typical curvature count as flat: the
/// relative anisotropy is measured against at least this much.
const FLAT_FRACTION: f64 = 0.25;
/// Relative anisotropy |κ₁ − κ₂| / max(|κ₁|, |κ₂|) below `UMBILIC_LOW` gives no direction,
/// above `UMBILIC_HIGH` full confidence. Near-umbilic surfaces (a dome of revolution: 0.1–0.25)
/// have principal directions that any noise or panelization turns at will.
const UMBILIC_LOW: f64 = 0.2;
const UMBILIC_HIGH: f64 = 0.5;
/// Coherence (see [`coherence`]) below `COHERENCE_LOW` gives no direction, above
/// `COHERENCE_HIGH` full confidence. Directions driven by noise average to about
/// 1/√(samples) over the ball; a principal net bending at the scale of the surface stays
/// above 0.9.
const COHERENCE_LOW: f64 = 0.5;
const COHERENCE_HIGH: f64 = 0.85;
/// Radius of the coherence ball in units of the curvature radius: the estimate is already
/// smooth at the curvature radius, so a smaller ball would find noise coherent.
const COHERENCE_BALL: f64 = 2.5;

pub fn face_guide(guide: &Guide, w: &Working, edge: f64) -> Result<FaceGuide, RemeshError> {
    let (m, p) = (&w.data.mesh, &w.data.positions);
    let nf = m.n_faces();
    // The raw guide, and the scale over which its directions must agree.
    let (raw, scale) = match guide {
        Guide::None => {
            return Ok(FaceGuide {
                direction: vec![DVec3::X; nf],
                weight: vec![0.0; nf],
            });
        }
        Guide::Curvature { radius } => {
            // Two input edges at least: over fewer, the estimate follows the input's own
            // sampling noise.
            let r = radius.unwrap_or(edge.max(INPUT_EDGES * w.input_edge));
            let ops =
                shape_operators(m, p, r).map_err(|e| RemeshError::BadSettings(e.to_string()))?;
            let curv = face_curvatures(m, p, &ops);
            let values: Vec<[f64; 2]> = curv.iter().map(|c| [c.k1, c.k2]).collect();
            let raw = FaceGuide {
                direction: curv.iter().map(|c| c.d1).collect(),
                weight: anisotropy_weights(&values, 1.0 / w.data.diagonal()),
            };
            (raw, r)
        }
        Guide::Principal {
            directions,
            principal,
        } => {
            check_lengths(directions, &vec![1.0; principal.len()], w.n_input, "vertex")?;
            if let Some(i) = principal
                .iter()
                .position(|v| !v.iter().all(|x| x.is_finite()))
            {
                return Err(RemeshError::BadGuide(format!(
                    "principal values of vertex {i} are not finite"
                )));
            }
            let weights = anisotropy_weights(principal, 0.0);
            (vertex_field(w, directions, &weights, 1.0), edge)
        }
        Guide::FaceField {
            directions,
            weights,
        } => {
            check_lengths(directions, weights, w.input_faces.len(), "face")?;
            let scale = weight_scale(weights);
            let raw = FaceGuide {
                direction: w.parent_face.iter().map(|&f| directions[f]).collect(),
                weight: w
                    .parent_face
                    .iter()
                    .map(|&f| (weights[f] * scale).min(1.0))
                    .collect(),
            };
            (raw, edge)
        }
        Guide::VertexField {
            directions,
            weights,
        } => {
            check_lengths(directions, weights, w.n_input, "vertex")?;
            (
                vertex_field(w, directions, weights, weight_scale(weights)),
                edge,
            )
        }
    };
    let coh = coherence(m, p, &raw.direction, &raw.weight, COHERENCE_BALL * scale);
    Ok(FaceGuide {
        weight: raw
            .weight
            .iter()
            .zip(&coh)
            .map(|(a, c)| a * smoothstep(COHERENCE_LOW, COHERENCE_HIGH, *c))
            .collect(),
        direction: raw.direction,
    })
}

/// Confidence from principal values [a, b]: the relative anisotropy |a − b| / max(|a|, |b|)
/// ramped between `UMBILIC_LOW` and `UMBILIC_HIGH`, values below `FLAT_FRACTION` of the 90th
/// percentile (and below `floor`) counting as flat.
fn anisotropy_weights(values: &[[f64; 2]], floor: f64) -> Vec<f64> {
    let mut scale: Vec<f64> = values.iter().map(|[a, b]| a.abs().max(b.abs())).collect();
    let flat = FLAT_FRACTION * percentile(&mut scale, 0.9).max(floor);
    values
        .iter()
        .map(|[a, b]| {
            let rel = (a - b).abs() / a.abs().max(b.abs()).max(flat).max(f64::MIN_POSITIVE);
            smoothstep(UMBILIC_LOW, UMBILIC_HIGH, rel)
        })
        .collect()
}

/// Per-vertex directions and weights (× `scale`, clamped to 1) on the working faces: the input
/// face's corner directions averaged as 4th powers (a working face lies inside its input face),
/// disagreeing corners cancelling to a low weight.
fn vertex_field(w: &Working, directions: &[DVec3], weights: &[f64], scale: f64) -> FaceGuide {
    let (m, p) = (&w.data.mesh, &w.data.positions);
    let frames = FaceFrames::new(m, p);
    let (direction, weight) = (0..m.n_faces())
        .map(|f| {
            let corners = &w.input_faces[w.parent_face[f]];
            let mut sum = DVec2::ZERO;
            for &v in corners {
                let a = 4.0 * frames.angle(f, directions[v]);
                let wv = (weights[v] * scale).clamp(0.0, 1.0);
                sum += DVec2::new(a.cos(), a.sin()) * wv;
            }
            (
                frames.vector(f, sum.y.atan2(sum.x) / 4.0),
                (sum.length() / corners.len() as f64).min(1.0),
            )
        })
        .unzip();
    FaceGuide { direction, weight }
}

/// 0 below `lo`, 1 above `hi`, a C¹ ramp between.
fn smoothstep(lo: f64, hi: f64, x: f64) -> f64 {
    let t = ((x - lo) / (hi - lo)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// Per face: |Σ A_g w_g e^{4iθ_g}| / Σ A_g w_g over the faces g within `radius` (face-graph
/// distance between centroids), the angles θ_g measured in face f's tangent plane. 1 where the
/// cross directions agree, about 1/√(samples) where they are random.
pub fn coherence(
    m: &PolyMesh,
    p: &[DVec3],
    direction: &[DVec3],
    weight: &[f64],
    radius: f64,
) -> Vec<f64> {
    let nf = m.n_faces();
    let frames = FaceFrames::new(m, p);
    let centroid: Vec<DVec3> = (0..nf).map(|f| m.face_centroid(p, f)).collect();
    let area: Vec<f64> = (0..nf).map(|f| m.face_area(p, f)).collect();
    let neighbors: Vec<Vec<usize>> = (0..nf)
        .map(|f| m.face_neighbors(f).flatten().collect())
        .collect();
    (0..nf)
        .into_par_iter()
        .map_init(
            || (vec![f64::INFINITY; nf], Vec::new(), BinaryHeap::new()),
            |(dist, touched, heap), f| {
                let mut sum = DVec2::ZERO;
                let mut total = 0.0;
                dist[f] = 0.0;
                touched.push(f);
                heap.push(Reverse((Ordered(0.0), f)));
                while let Some(Reverse((Ordered(d), g))) = heap.pop() {
                    if d > dist[g] {
                        continue;
                    }
                    let wg = area[g] * weight[g];
                    let a = 4.0 * frames.angle(f, direction[g]);
                    sum += DVec2::new(a.cos(), a.sin()) * wg;
                    total += wg;
                    for &k in &neighbors[g] {
                        let nd = d + centroid[g].distance(centroid[k]);
                        if nd <= radius && nd < dist[k] {
                            if dist[k].is_infinite() {
                                touched.push(k);
                            }
                            dist[k] = nd;
                            heap.push(Reverse((Ordered(nd), k)));
                        }
                    }
                }
                for g in touched.drain(..) {
                    dist[g] = f64::INFINITY;
                }
                if total > 0.0 {
                    sum.length() / total
                } else {
                    0.0
                }
            },
        )
        .collect()
}

fn check_lengths(
    dirs: &[DVec3],
    weights: &[f64],
    expected: usize,
    what: &str,
) -> Result<(), RemeshError> {
    if dirs.len() != expected || weights.len() != expected {
        return Err(RemeshError::BadGuide(format!(
            "{} directions and {} weights for {expected} {what}s",
            dirs.len(),
            weights.len()
        )));
    }
    if let Some(i) = dirs.iter().position(|d| !d.is_finite()) {
        return Err(RemeshError::BadGuide(format!(
            "direction {i} is not finite"
        )));
    }
    if let Some(i) = weights.iter().position(|w| !(w.is_finite() && *w >= 0.0)) {
        return Err(RemeshError::BadGuide(format!(
            "weight {i} is negative or not finite"
        )));
    }
    Ok(())
}

/// 1 / (90th percentile of the weights), 0 if they are all zero.
fn weight_scale(weights: &[f64]) -> f64 {
    let mut w = weights.to_vec();
    let p = percentile(&mut w, 0.9);
    if p > 0.0 { 1.0 / p } else { 0.0 }
}

/// The q-quantile (nearest rank) of `v`, 0 for an empty slice; reorders `v`.
pub fn percentile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    let k = ((v.len() - 1) as f64 * q).round() as usize;
    let (_, x, _) = v.select_nth_unstable_by(k, f64::total_cmp);
    *x
}

#[cfg(test)]
mod tests {
    use super::*;
    use nervi_core::mesh::primitives::{Noise, quad_grid, triangulate_quads};

    #[test]
    fn coherence_separates_a_net_from_noise() {
        let d = triangulate_quads(&quad_grid(40, 40, 10.0, 10.0));
        let (m, p) = (&d.mesh, &d.positions);
        let nf = m.n_faces();
        let ones = vec![1.0; nf];
        // One direction, or its quarter turns: fully coherent.
        let net: Vec<DVec3> = (0..nf)
            .map(|f| if f % 2 == 0 { DVec3::X } else { DVec3::Y })
            .collect();
        let c = coherence(m, p, &net, &ones, 1.5);
        assert!(c.iter().all(|&c| (c - 1.0).abs() < 1e-12));
        // Independent random directions: |mean of N unit phasors| ≈ √(π/(4N)), N ≈ 70 faces
        // (centroid spacing ≈ 0.2 m, ball radius 1 m).
        let mut noise = Noise::new(7);
        let random: Vec<DVec3> = (0..nf)
            .map(|_| {
                let a = noise.uniform(0.0, std::f64::consts::TAU);
                DVec3::new(a.cos(), a.sin(), 0.0)
            })
            .collect();
        let mut c = coherence(m, p, &random, &ones, 1.0);
        let median = percentile(&mut c, 0.5);
        assert!(median < 0.2, "median coherence of noise {median}");
        // Zero weights everywhere: no coherence at all, not a division by zero.
        let c = coherence(m, p, &net, &vec![0.0; nf], 1.0);
        assert!(c.iter().all(|&c| c == 0.0));
    }

    /// Share of faces with full confidence on z = (a x² + b y²)/2 over 8 m × 8 m.
    fn confident_share(a: f64, b: f64) -> f64 {
        use nervi_core::mesh::primitives::{lift, paraboloid_height};
        let mut d = quad_grid(32, 32, 8.0, 8.0);
        lift(&mut d, paraboloid_height(a, b));
        let w = crate::prepare::working_mesh(&triangulate_quads(&d), 0.5).unwrap();
        let g = face_guide(&Guide::Curvature { radius: None }, &w, 1.0).unwrap();
        g.weight.iter().filter(|&&x| x > 0.99).count() as f64 / g.weight.len() as f64
    }

    #[test]
    fn near_umbilic_surfaces_give_no_direction() {
        // Relative anisotropy 0.58 (a roof) against 0.1 (nearly a dome of revolution).
        let roof = confident_share(0.06, 0.025);
        let dome = confident_share(0.06, 0.054);
        assert!(roof > 0.9, "roof {roof}");
        assert_eq!(dome, 0.0);
    }

    #[test]
    fn principal_guide_trusts_only_anisotropic_tensors() {
        let d = triangulate_quads(&quad_grid(8, 8, 8.0, 8.0));
        let w = crate::prepare::working_mesh(&d, 1.0).unwrap();
        let n = d.positions.len();
        let guide = |principal: Vec<[f64; 2]>| Guide::Principal {
            directions: vec![DVec3::X; n],
            principal,
        };
        // Uniaxial (|σ₁ − σ₂| = max): full confidence; hydrostatic (σ₁ = σ₂): none.
        let uniaxial = face_guide(&guide(vec![[-10.0, 0.0]; n]), &w, 1.0).unwrap();
        assert!(uniaxial.weight.iter().all(|&x| (x - 1.0).abs() < 1e-12));
        let hydrostatic = face_guide(&guide(vec![[-10.0, -9.0]; n]), &w, 1.0).unwrap();
        assert!(hydrostatic.weight.iter().all(|&x| x == 0.0));
        let mut bad = vec![[-10.0, 0.0]; n];
        bad[3] = [f64::NAN, 0.0];
        assert!(matches!(
            face_guide(&guide(bad), &w, 1.0),
            Err(RemeshError::BadGuide(m)) if m.contains("vertex 3")
        ));
    }

    #[test]
    fn smoothstep_ramps_between_its_bounds() {
        assert_eq!(smoothstep(0.2, 0.5, 0.1), 0.0);
        assert!((smoothstep(0.2, 0.5, 0.35) - 0.5).abs() < 1e-12);
        assert_eq!(smoothstep(0.2, 0.5, 0.9), 1.0);
    }
}
