//! A 2D Michell problem: a simple polygon, point forces in equilibrium on its boundary and the
//! allowable stress σ (equal in tension and compression), as `nervi michell CASE.toml` reads it:
//!
//! ```toml
//! polygon = [[-1.0, 0.0], [0.0, -1.0], [1.0, 0.0], [0.0, 1.0]]
//! sigma = 1.0        # allowable stress (units of force / area); volumes are Σ|f|ℓ/σ
//! edge = 0.1         # target member length of the truss (default: [`default_edge`])
//! [[force]]
//! point = [1.0, 0.0]
//! force = [1.0, 0.0]
//! ```
//!
//! Forces act at polygon vertices (a point on a side becomes a vertex of its own).

use glam::DVec2;
use nervi_core::mesh::polygon::{check_polygon, diameter, signed_area};
use serde::Deserialize;

#[derive(Debug, Clone, PartialEq)]
pub struct MichellCase {
    /// Counter-clockwise, without repeated first vertex.
    pub polygon: Vec<DVec2>,
    /// Force per polygon vertex (zero where none acts).
    pub forces: Vec<DVec2>,
    pub sigma: f64,
    pub edge: f64,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MichellError {
    #[error("invalid case: {0}")]
    Case(String),
    #[error("the forces are not in equilibrium: {0}")]
    NotInEquilibrium(String),
    #[error("step {step}: {message}")]
    Step { step: u8, message: String },
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CaseFile {
    polygon: Vec<[f64; 2]>,
    sigma: f64,
    edge: Option<f64>,
    #[serde(default)]
    force: Vec<ForceEntry>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ForceEntry {
    point: [f64; 2],
    force: [f64; 2],
}

/// Relative tolerance of the equilibrium check (of |Σf| against Σ|f|, of the moment against
/// Σ|f| × the diameter).
pub const EQUILIBRIUM_TOLERANCE: f64 = 1e-9;

impl MichellCase {
    pub fn from_toml(text: &str) -> Result<Self, MichellError> {
        let f: CaseFile = toml::from_str(text).map_err(|e| MichellError::Case(e.to_string()))?;
        let mut polygon: Vec<DVec2> = f.polygon.iter().map(|&[x, y]| DVec2::new(x, y)).collect();
        let forces: Vec<(DVec2, DVec2)> = f
            .force
            .iter()
            .map(|e| (DVec2::from(e.point), DVec2::from(e.force)))
            .collect();
        if let Some(k) = forces
            .iter()
            .position(|(p, f)| !(p.is_finite() && f.is_finite()))
        {
            return Err(MichellError::Case(format!("force {} is not finite", k + 1)));
        }
        // Points on a side become vertices.
        for &(p, _) in &forces {
            if polygon
                .iter()
                .any(|&v| v.distance(p) <= 1e-9 * diameter(&polygon))
            {
                continue;
            }
            let n = polygon.len();
            let side = (0..n).find(|&i| {
                let (a, b) = (polygon[i], polygon[(i + 1) % n]);
                let t = (p - a).dot(b - a) / (b - a).length_squared();
                t > 0.0 && t < 1.0 && (a + t * (b - a)).distance(p) <= 1e-9 * diameter(&polygon)
            });
            match side {
                Some(i) => polygon.insert(i + 1, p),
                None => {
                    return Err(MichellError::Case(format!(
                        "force point ({}, {}) is not on the polygon's boundary",
                        p.x, p.y
                    )));
                }
            }
        }
        let mut at = vec![DVec2::ZERO; polygon.len()];
        for &(p, f) in &forces {
            let v = polygon
                .iter()
                .position(|&v| v.distance(p) <= 1e-9 * diameter(&polygon))
                .expect("inserted above");
            at[v] += f;
        }
        let edge = f.edge.unwrap_or_else(|| default_edge(&polygon));
        Self::new(polygon, at, f.sigma, edge)
    }

    /// Checks the polygon (≥ 3 vertices, finite, simple) and the forces (in equilibrium),
    /// and orients the polygon counter-clockwise.
    pub fn new(
        mut polygon: Vec<DVec2>,
        mut forces: Vec<DVec2>,
        sigma: f64,
        edge: f64,
    ) -> Result<Self, MichellError> {
        let bad = |m: String| Err(MichellError::Case(m));
        if polygon.len() < 3 {
            return bad(format!(
                "the polygon has {} vertices (3 at least)",
                polygon.len()
            ));
        }
        if forces.len() != polygon.len() {
            return bad(format!(
                "{} forces for {} polygon vertices",
                forces.len(),
                polygon.len()
            ));
        }
        if let Some(i) = polygon.iter().position(|p| !p.is_finite()) {
            return bad(format!("polygon vertex {} is not finite", i + 1));
        }
        if !(sigma > 0.0 && sigma.is_finite()) {
            return bad(format!("sigma must be positive, got {sigma}"));
        }
        if let Err(m) = check_polygon(&polygon) {
            return bad(m);
        }
        let d = diameter(&polygon);
        if !(edge > 0.0 && edge.is_finite()) {
            return bad(format!("edge must be positive, got {edge}"));
        }
        if signed_area(&polygon) < 0.0 {
            polygon.reverse();
            forces.reverse();
        }
        if forces.iter().all(|f| *f == DVec2::ZERO) {
            return bad("no forces".into());
        }
        let scale: f64 = forces.iter().map(|f| f.length()).sum();
        let net: DVec2 = forces.iter().sum();
        let moment: f64 = polygon
            .iter()
            .zip(&forces)
            .map(|(p, f)| p.perp_dot(*f))
            .sum();
        if net.length() > EQUILIBRIUM_TOLERANCE * scale {
            return Err(MichellError::NotInEquilibrium(format!(
                "net force ({:.6e}, {:.6e})",
                net.x, net.y
            )));
        }
        if moment.abs() > EQUILIBRIUM_TOLERANCE * scale * d {
            return Err(MichellError::NotInEquilibrium(format!(
                "net moment {moment:.6e}"
            )));
        }
        Ok(Self {
            polygon,
            forces,
            sigma,
            edge,
        })
    }

    /// Σ F·x / σ: what every truss in equilibrium with these forces has as tension minus
    /// compression volume (Maxwell's lemma, thesis §5.3.4).
    pub fn maxwell_signed_volume(&self) -> f64 {
        self.polygon
            .iter()
            .zip(&self.forces)
            .map(|(p, f)| p.dot(*f))
            .sum::<f64>()
            / self.sigma
    }

    /// Maxwell's lower bound |Σ F·x|/σ on any truss's volume.
    pub fn maxwell_bound(&self) -> f64 {
        self.maxwell_signed_volume().abs()
    }

    pub fn diameter(&self) -> f64 {
        diameter(&self.polygon)
    }
}

/// The member length a case gets when it names none: a twelfth of the diameter, but at most
/// a quarter of the mean width 2A/P, so that a slender domain gets members across its
/// width (a 4 m × 1 m cantilever at diameter/12 had three cells across and came out 63 %
/// above its continuum volume; at this default, 1 %).
pub fn default_edge(polygon: &[DVec2]) -> f64 {
    let n = polygon.len();
    let perimeter: f64 = (0..n)
        .map(|i| polygon[i].distance(polygon[(i + 1) % n]))
        .sum();
    let width = 2.0 * signed_area(polygon).abs() / perimeter.max(f64::MIN_POSITIVE);
    (diameter(polygon) / 12.0).min(width / 4.0)
}
