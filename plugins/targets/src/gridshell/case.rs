//! A gridshell case: a plan polygon with boundary heights, per side a support condition of
//! fig. 5.9, loads, handles and the switches of §5.6.4 (`nervi gridshell CASE.toml`).

use super::field::FieldLoads;
use crate::michell::domain::Domain;
use glam::{DVec2, DVec3};
use nervi_core::mesh::MeshData;
use nervi_core::prelude::*;
use serde::Deserialize;

/// Support condition of one polygon side (fig. 5.9).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SideSupport {
    /// Supported, z fixed (red).
    Fixed,
    /// Supported, z free (yellow).
    Supported,
    /// Unsupported, z free (blue).
    Free,
}

impl SideSupport {
    fn rank(self) -> u8 {
        match self {
            Self::Fixed => 2,
            Self::Supported => 1,
            Self::Free => 0,
        }
    }
    fn support(self) -> Support {
        match self {
            Self::Fixed => Support::Fixed,
            Self::Supported => Support::Gliding { z_fixed: false },
            Self::Free => Support::Free,
        }
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HandleSpec {
    /// Plan point; the nearest vertex of the triangulation is the handle.
    pub point: [f64; 2],
    /// Height the handle pulls to, m.
    pub z: f64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GridshellCase {
    #[serde(default)]
    pub name: String,
    /// Plan corners with their boundary heights, m.
    pub polygon: Vec<[f64; 3]>,
    /// Per side (corner i to i + 1): fixed | supported | free.
    pub support: Vec<SideSupport>,
    /// Per side: the rise of a sine arch over the straight boundary, m (default 0).
    #[serde(default)]
    pub rise: Vec<f64>,
    /// Edge length of the optimization's triangulation, m.
    pub edge: f64,
    /// Member length of the quad gridshell, m.
    pub quad_edge: f64,
    /// Panel weight and other surface loads ρh, kN/m².
    pub panel_kn_per_m2: f64,
    /// Member weight per stress: steel 78.5 kN/m³ over its allowable stress, 1/m.
    #[serde(default = "default_mu")]
    pub mu_per_m: f64,
    /// Allowable steel stress for volumes Σ|f|ℓ/σ, MPa.
    #[serde(default = "default_sigma")]
    pub sigma_mpa: f64,
    /// Principal stress directions conjugate on the surface (C7).
    #[serde(default = "yes")]
    pub alignment: bool,
    /// Principal stress directions along the boundary (§5.6.4), with
    /// `boundary_alignment_weight`. Off by default: on the bundled cases it costs volume
    /// (the torsion obstruction of §5.6.4 with fixed boundary heights), see the closing note.
    #[serde(default)]
    pub boundary_alignment: bool,
    #[serde(default = "one")]
    pub boundary_alignment_weight: f64,
    #[serde(default)]
    pub handle: Vec<HandleSpec>,
    /// Guided-projection steps of the optimization.
    #[serde(default = "default_steps")]
    pub steps: usize,
    /// Weight of the target (eq. 5.17).
    #[serde(default = "default_volume_weight")]
    pub volume_weight: f64,
}

fn default_mu() -> f64 {
    78.5 / 235e3
}
fn default_sigma() -> f64 {
    235.0
}
fn one() -> f64 {
    1.0
}
fn yes() -> bool {
    true
}
fn default_steps() -> usize {
    40
}
fn default_volume_weight() -> f64 {
    super::sets::VOLUME_WEIGHT
}

/// The triangulated plan with its supports and boundary heights.
#[derive(Debug, Clone)]
pub struct Plan {
    /// The triangulation, boundary vertices at their case heights, interior at 0.
    pub data: MeshData,
    pub supports: Vec<Support>,
    /// (vertex, height) per handle.
    pub handles: Vec<(usize, f64)>,
}

impl Plan {
    pub fn handle_targets(&self, data: &MeshData) -> Vec<(usize, DVec3)> {
        self.handles
            .iter()
            .map(|&(v, z)| {
                let p = data.positions[v];
                (v, DVec3::new(p.x, p.y, z))
            })
            .collect()
    }
}

impl GridshellCase {
    pub fn from_toml(text: &str) -> Result<Self, String> {
        let c: Self = toml::from_str(text).map_err(|e| e.to_string())?;
        c.validate()?;
        Ok(c)
    }

    fn validate(&self) -> Result<(), String> {
        let n = self.polygon.len();
        if n < 3 {
            return Err(format!("the polygon needs ≥ 3 corners (got {n})"));
        }
        if self.support.len() != n {
            return Err(format!(
                "`support` needs one entry per side: {n} (got {})",
                self.support.len()
            ));
        }
        if !self.rise.is_empty() && self.rise.len() != n {
            return Err(format!(
                "`rise` needs one entry per side: {n} (got {})",
                self.rise.len()
            ));
        }
        if !self.support.contains(&SideSupport::Fixed)
            && !self.support.contains(&SideSupport::Supported)
        {
            return Err("no side is supported".into());
        }
        let finite = self
            .polygon
            .iter()
            .flatten()
            .chain(&self.rise)
            .all(|v| v.is_finite());
        if !finite {
            return Err("the polygon or the rises are not finite".into());
        }
        let plan = self.plan_polygon();
        nervi_core::mesh::polygon::check_polygon(&plan)?;
        for (k, v) in [
            ("edge", self.edge),
            ("quad_edge", self.quad_edge),
            ("panel_kn_per_m2", self.panel_kn_per_m2),
            ("sigma_mpa", self.sigma_mpa),
        ] {
            if !(v > 0.0 && v.is_finite()) {
                return Err(format!("`{k}` must be positive (got {v})"));
            }
        }
        if !(self.mu_per_m >= 0.0 && self.mu_per_m.is_finite()) {
            return Err(format!("`mu_per_m` must be ≥ 0 (got {})", self.mu_per_m));
        }
        for h in &self.handle {
            let p = DVec2::from(h.point);
            if !nervi_core::mesh::polygon::contains(&plan, p) || !h.z.is_finite() {
                return Err(format!(
                    "handle at ({}, {}) is not inside the polygon",
                    p.x, p.y
                ));
            }
        }
        Ok(())
    }

    pub fn plan_polygon(&self) -> Vec<DVec2> {
        self.polygon
            .iter()
            .map(|p| DVec2::new(p[0], p[1]))
            .collect()
    }

    pub fn loads(&self) -> FieldLoads {
        FieldLoads {
            panel_kn_per_m2: self.panel_kn_per_m2,
            mu_per_m: self.mu_per_m,
        }
    }

    /// The allowable stress in kN/m².
    pub fn sigma_kn_per_m2(&self) -> f64 {
        self.sigma_mpa * 1e3
    }

    /// Height of the boundary at parameter t ∈ [0, 1] of side s.
    fn boundary_z(&self, s: usize, t: f64) -> f64 {
        let n = self.polygon.len();
        let (a, b) = (self.polygon[s][2], self.polygon[(s + 1) % n][2]);
        let rise = self.rise.get(s).copied().unwrap_or(0.0);
        a + (b - a) * t + rise * (std::f64::consts::PI * t).sin()
    }

    pub fn plan(&self) -> Result<Plan, String> {
        let poly = self.plan_polygon();
        let n = poly.len();
        let d = Domain::triangulate(&poly, self.edge)?;
        let mut data = d.data.clone();
        let mut supports = vec![Support::Free; data.positions.len()];
        for (v, support) in supports.iter_mut().enumerate() {
            let Some(s) = d.side[v] else { continue };
            let p = d.plan(v);
            let (a, b) = (poly[s], poly[(s + 1) % n]);
            let t = ((p - a).dot(b - a) / (b - a).length_squared()).clamp(0.0, 1.0);
            data.positions[v].z = self.boundary_z(s, t);
            let mut side = self.support[s];
            if let Some(c) = d.corner[v] {
                let prev = self.support[(c + n - 1) % n];
                if prev.rank() > side.rank() {
                    side = prev;
                }
            }
            *support = side.support();
        }
        let handles = self
            .handle
            .iter()
            .map(|h| {
                let q = DVec2::from(h.point);
                let v = (0..data.positions.len())
                    .filter(|&v| !data.mesh.is_boundary_vertex(v))
                    .min_by(|&a, &b| d.plan(a).distance(q).total_cmp(&d.plan(b).distance(q)))
                    .ok_or("the triangulation has no interior vertex")?;
                Ok((v, h.z))
            })
            .collect::<Result<_, String>>()?;
        Ok(Plan {
            data,
            supports,
            handles,
        })
    }
}
