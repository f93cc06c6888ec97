//! The boundary band: the strip along the boundary where the cross field turns from the guide
//! onto the boundary tangent (see `field.rs`), and its default width.

use crate::field::boundary_band;
use glam::DVec3;
use nervi_core::mesh::PolyMesh;

/// How wide the boundary band is.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum BoundaryBand {
    /// [`AUTO_SHARE`] of the surface's inradius, within [`AUTO_MIN`]–[`AUTO_MAX`] edge lengths.
    #[default]
    Auto,
    /// This many edge lengths (0: only the faces on the boundary).
    Width(f64),
    /// No band: the lattice crosses the boundary at the field's angle.
    Free,
}

/// The automatic band takes this share of the way from the boundary to the point farthest
/// from it. A turn over one edge length bends the edges beside the 3/5 pairs it needs (on the
/// 16 m wave roof at edge 0.6, p95 13.7° over seven triangulations; at two, 10.2°), while on a
/// coarse mesh a wide band leaves little to follow the guide: the 12 m gridshell square at
/// 1.2 m (band 2) lost its pure compression and the L-shaped one (8 m legs, 1.3 m) its
/// planarity. At 0.16 the wave roof gets 2 and those gridshells 1.
pub const AUTO_SHARE: f64 = 0.16;
/// Narrowest and widest automatic band, in edge lengths.
pub const AUTO_MIN: f64 = 1.0;
pub const AUTO_MAX: f64 = 2.0;

impl BoundaryBand {
    /// The width in edge lengths `h` on this (working) mesh; `None` for a free boundary.
    pub fn width(self, mesh: &PolyMesh, p: &[DVec3], h: f64) -> Option<f64> {
        match self {
            Self::Free => None,
            Self::Width(b) => Some(b),
            Self::Auto => {
                let inradius = boundary_band(mesh, p, f64::INFINITY)
                    .iter()
                    .map(|&(_, _, d)| d)
                    .fold(0.0, f64::max);
                Some((AUTO_SHARE * inradius / h).clamp(AUTO_MIN, AUTO_MAX))
            }
        }
    }

    /// Parses `auto`, `free` or a width in edge lengths (≥ 0).
    pub fn parse(s: &str) -> Result<Self, String> {
        match s {
            "auto" => Ok(Self::Auto),
            "free" => Ok(Self::Free),
            _ => match s.parse::<f64>() {
                Ok(b) if b >= 0.0 && b.is_finite() => Ok(Self::Width(b)),
                _ => Err(format!(
                    "`{s}`: a band width (edge lengths, ≥ 0), `auto` or `free`"
                )),
            },
        }
    }
}

/// As [`BoundaryBand::parse`] reads it.
impl std::fmt::Display for BoundaryBand {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Auto => f.write_str("auto"),
            Self::Width(b) => write!(f, "{b}"),
            Self::Free => f.write_str("free"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nervi_core::mesh::primitives::{quad_grid, triangulate_quads};

    #[test]
    fn parses_what_it_prints() {
        for b in [
            BoundaryBand::Auto,
            BoundaryBand::Free,
            BoundaryBand::Width(0.0),
            BoundaryBand::Width(1.5),
        ] {
            assert_eq!(BoundaryBand::parse(&b.to_string()), Ok(b));
        }
        for bad in ["-1", "wide", "NaN", "inf"] {
            assert!(BoundaryBand::parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn auto_width_is_a_share_of_the_inradius_within_its_bounds() {
        // A 16 m square: the centre is ~8 m from the boundary (face centroids, graph paths).
        let d = triangulate_quads(&quad_grid(32, 32, 16.0, 16.0));
        let (m, p) = (&d.mesh, &d.positions);
        let w = |h: f64| BoundaryBand::Auto.width(m, p, h).unwrap();
        // 0.16 × ~8 / 0.6 ≈ 2.1: the widest.
        assert_eq!(w(0.6), AUTO_MAX);
        // 0.16 × ~8 / 2 ≈ 0.64: the narrowest.
        assert_eq!(w(2.0), AUTO_MIN);
        // In between: 0.16 × inradius / h, the inradius within a cell of 8 m.
        let b = w(0.8);
        assert!(b > 1.35 && b < 1.75, "{b}");
        assert_eq!(BoundaryBand::Width(0.5).width(m, p, 0.6), Some(0.5));
        assert_eq!(BoundaryBand::Free.width(m, p, 0.6), None);
    }
}
