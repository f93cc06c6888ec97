//! Input checks for an equilibrium design, so that a scene that cannot mean anything is refused
//! with one clear sentence instead of solved into nonsense.

use crate::loads::{LoadModel, is_free};
use nervi_core::mesh::{DVec3, PolyMesh};
use nervi_core::prelude::*;

/// Why a design's supports or loads make its equilibrium meaningless.
#[derive(Debug, Clone, PartialEq)]
pub enum EquilibriumError {
    NoSupports,
    AllSupported,
    SupportCount { supports: usize, vertices: usize },
    BadLoad { what: &'static str, value: f64 },
    PointLoadVertex { vertex: usize, vertices: usize },
    NoLoad,
}

impl std::fmt::Display for EquilibriumError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::NoSupports => write!(
                f,
                "equilibrium needs supports: every vertex is free, so nothing can carry the load \
                 to the ground (set [supports])"
            ),
            Self::AllSupported => write!(
                f,
                "equilibrium has nothing to balance: every vertex is supported"
            ),
            Self::SupportCount { supports, vertices } => write!(
                f,
                "{supports} supports given for a mesh of {vertices} vertices"
            ),
            Self::BadLoad { what, value } => write!(
                f,
                "load {what} = {value} must be a finite number ≥ 0 (loads act downwards)"
            ),
            Self::PointLoadVertex { vertex, vertices } => write!(
                f,
                "point load on vertex {vertex}, but the mesh has {vertices} vertices"
            ),
            Self::NoLoad => write!(
                f,
                "equilibrium needs a load: the free vertices carry none (set [loads])"
            ),
        }
    }
}

impl std::error::Error for EquilibriumError {}

/// Checks supports and loads of a design for its equilibrium (see [`EquilibriumError`]).
pub fn check_inputs(
    mesh: &PolyMesh,
    positions: &[DVec3],
    supports: Option<&Supports>,
    loads: Option<&Loads>,
) -> Result<(), EquilibriumError> {
    let n = mesh.n_vertices();
    let Some(s) = supports else {
        return Err(EquilibriumError::NoSupports);
    };
    if s.0.len() != n {
        return Err(EquilibriumError::SupportCount {
            supports: s.0.len(),
            vertices: n,
        });
    }
    if s.count(|s| s != Support::Free) == 0 {
        return Err(EquilibriumError::NoSupports);
    }
    if s.count(|s| s == Support::Free) == 0 {
        return Err(EquilibriumError::AllSupported);
    }
    let loads = loads.cloned().unwrap_or_default();
    for (what, value) in [
        ("self_weight_kn_per_m", loads.self_weight_kn_per_m),
        ("area_kn_per_m2", loads.area_kn_per_m2),
    ] {
        if !(value.is_finite() && value >= 0.0) {
            return Err(EquilibriumError::BadLoad { what, value });
        }
    }
    for &(vertex, kn) in &loads.point_kn {
        if vertex >= n {
            return Err(EquilibriumError::PointLoadVertex {
                vertex,
                vertices: n,
            });
        }
        if !kn.is_finite() {
            return Err(EquilibriumError::BadLoad {
                what: "point_kn",
                value: kn,
            });
        }
    }
    let model = LoadModel::new(Some(&loads), n);
    let mean = model.mean_load(mesh, positions, |v| is_free(Some(s), v));
    if mean.is_nan() || mean <= 0.0 {
        return Err(EquilibriumError::NoLoad);
    }
    Ok(())
}
