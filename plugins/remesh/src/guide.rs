//! The guide field on the working mesh: a direction and a confidence in [0, 1] per face.

use crate::RemeshError;
use crate::field::FaceGuide;
use crate::field::{FaceFrames, Ordered};
use crate::prepare::Working;
use glam::{DVec2, DVec3};
use nervi_core::curvature::{face_curvatures, shape_operators};
use nervi_core::mesh::PolyMesh;
use rayon::prelude::*;
use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// What the cross field should follow.
#[derive(Debug, Clone)]
pub enum Guide {
    /// Principal curvature directions (normal-cycle operator over a ball of `radius`, default
    /// the target edge length); confidence from the relative anisotropy and the directions'
    /// coherence over a ball (see [`coherence`]).
    Curvature { radius: Option<f64> },
    /// One tangent direction per input vertex (any of the four) with a weight ≥ 0, e.g. the
    /// principal stress direction and |σ₁ − σ₂|. Weights are scaled by their 90th percentile.
    VertexField {
        directions: Vec<DVec3>,
        weights: Vec<f64>,
    },
    /// One direction and weight per input face.
    FaceField {
        directions: Vec<DVec3>,
        weights: Vec<f64>,
    },
    /// No guide: the smoothest field aligned to the boundary.
    None,
}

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
    match guide {
        Guide::None => Ok(FaceGuide {
            direction: vec![DVec3::X; nf],
            weight: vec![0.0; nf],
        }),
        Guide::Curvature { radius } => {
            let r = radius.unwrap_or(edge);
            let ops =
                shape_operators(m, p, r).map_err(|e| RemeshError::BadSettings(e.to_string()))?;
            let curv = face_curvatures(m, p, &ops);
            let mut scale: Vec<f64> = curv.iter().map(|c| c.k1.abs().max(c.k2.abs())).collect();
            let floor = 1.0 / w.data.diagonal().max(f64::MIN_POSITIVE);
            let k_flat = FLAT_FRACTION * percentile(&mut scale, 0.9).max(floor);
            let direction: Vec<DVec3> = curv.iter().map(|c| c.d1).collect();
            let anisotropic: Vec<f64> = curv
                .iter()
                .map(|c| {
                    let rel = c.anisotropy() / c.k1.abs().max(c.k2.abs()).max(k_flat);
                    smoothstep(UMBILIC_LOW, UMBILIC_HIGH, rel)
                })
                .collect();
            let coh = coherence(m, p, &direction, &anisotropic, COHERENCE_BALL * r);
            Ok(FaceGuide {
                direction,
                weight: anisotropic
                    .iter()
                    .zip(&coh)
                    .map(|(a, c)| a * smoothstep(COHERENCE_LOW, COHERENCE_HIGH, *c))
                    .collect(),
            })
        }
        Guide::FaceField {
            directions,
            weights,
        } => {
            check_lengths(directions, weights, w.input_faces.len(), "face")?;
            let scale = weight_scale(weights);
            Ok(FaceGuide {
                direction: w.parent_face.iter().map(|&f| directions[f]).collect(),
                weight: w
                    .parent_face
                    .iter()
                    .map(|&f| (weights[f] * scale).min(1.0))
                    .collect(),
            })
        }
        Guide::VertexField {
            directions,
            weights,
        } => {
            check_lengths(directions, weights, w.n_input, "vertex")?;
            let scale = weight_scale(weights);
            // Average the input face's corner directions as 4th powers in each working face
            // (a working face lies inside its input face).
            let frames = FaceFrames::new(m, p);
            let mut direction = Vec::with_capacity(nf);
            let mut weight = Vec::with_capacity(nf);
            for f in 0..nf {
                let corners = w.input_faces[w.parent_face[f]].iter();
                let mut sum = DVec2::ZERO;
                let mut n = 0.0;
                for &v in corners {
                    let a = 4.0 * frames.angle(f, directions[v]);
                    let wv = (weights[v] * scale).clamp(0.0, 1.0);
                    sum += DVec2::new(a.cos(), a.sin()) * wv;
                    n += 1.0;
                }
                direction.push(frames.vector(f, sum.y.atan2(sum.x) / 4.0));
                // Disagreeing corner directions cancel: low confidence there.
                weight.push((sum.length() / n).min(1.0));
            }
            Ok(FaceGuide { direction, weight })
        }
    }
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
    fn smoothstep_ramps_between_its_bounds() {
        assert_eq!(smoothstep(0.2, 0.5, 0.1), 0.0);
        assert!((smoothstep(0.2, 0.5, 0.35) - 0.5).abs() < 1e-12);
        assert_eq!(smoothstep(0.2, 0.5, 0.9), 1.0);
    }
}
