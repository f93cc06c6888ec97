//! The guide field on the working mesh: a direction and a confidence in [0, 1] per face.

use crate::RemeshError;
use crate::field::FaceGuide;
use crate::prepare::Working;
use glam::{DVec2, DVec3};
use nervi_core::curvature::{face_curvatures, shape_operators};

/// What the cross field should follow.
#[derive(Debug, Clone)]
pub enum Guide {
    /// Principal curvature directions (normal-cycle operator over a ball of `radius`, default
    /// the target edge length), confidence |κ₁ − κ₂| relative to the surface's curvature.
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

/// Anisotropy below this fraction of the typical curvature counts as umbilic (no direction).
const UMBILIC_FRACTION: f64 = 0.25;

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
            let k_ref = percentile(&mut scale, 0.9).max(floor);
            Ok(FaceGuide {
                direction: curv.iter().map(|c| c.d1).collect(),
                weight: curv
                    .iter()
                    .map(|c| (c.anisotropy() / (UMBILIC_FRACTION * k_ref)).min(1.0))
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
            let frames = crate::field::FaceFrames::new(m, p);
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
