//! Member sizing from the axial force: solid steel flat bars h × b (h along the node axis,
//! h = aspect·b), fully stressed, |N| ≤ A·fy, and for compression members Euler's buckling
//! load about the weak axis with a margin, |N|·margin ≤ π²·E·I_min / L² (pinned ends, I_min =
//! h·b³/12). A simple check, not an EN 1993 design: it leaves out imperfections, the
//! interaction with bending, and the shell's global buckling.

use nervi_analysis::{Material, Section};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// What decided a member's width.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Governs {
    Minimum,
    Strength,
    Buckling,
}

/// Sizing rules (see module docs). Units: m, kN.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SizingRules {
    pub material: Material,
    /// Height over width of every section.
    pub aspect: f64,
    /// The smallest width (the minimum section is aspect·min_width × min_width).
    pub min_width_m: f64,
    /// Widths are rounded up to multiples of this (the stock sizes).
    pub width_step_m: f64,
    /// Factor on the compression force in the Euler check.
    pub buckling_margin: f64,
}

impl Default for SizingRules {
    fn default() -> Self {
        Self {
            material: Material::STEEL_S235,
            aspect: 2.0,
            min_width_m: 0.03,
            width_step_m: 0.005,
            buckling_margin: 1.5,
        }
    }
}

/// A sized member.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sized {
    pub height: f64,
    pub width: f64,
    pub governs: Governs,
    /// |N| / (A fy).
    pub utilization: f64,
}

impl Sized {
    pub fn section(&self) -> Section {
        Section::Rectangle {
            h: self.height,
            b: self.width,
        }
    }
}

impl SizingRules {
    pub fn validate(&self) -> Result<(), String> {
        let positive = [
            ("aspect", self.aspect),
            ("min_width_m", self.min_width_m),
            ("width_step_m", self.width_step_m),
            ("buckling_margin", self.buckling_margin),
            ("material.fy", self.material.fy),
            ("material.e", self.material.e),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("sizing: {name} must be > 0, got {v}"));
            }
        }
        Ok(())
    }

    /// The section for axial force `n_kn` (tension positive) over length `length_m`.
    pub fn size(&self, n_kn: f64, length_m: f64) -> Sized {
        let f = n_kn.abs();
        let m = &self.material;
        let strength = (f / (self.aspect * m.fy)).sqrt();
        let buckling = if n_kn < 0.0 {
            (12.0 * self.buckling_margin * f * length_m * length_m / (PI * PI * m.e * self.aspect))
                .powf(0.25)
        } else {
            0.0
        };
        let (mut width, mut governs) = (self.min_width_m, Governs::Minimum);
        if strength > width {
            (width, governs) = (strength, Governs::Strength);
        }
        if buckling > width {
            (width, governs) = (buckling, Governs::Buckling);
        }
        // Round up to stock, with a tolerance so that an exact stock size stays itself.
        let steps = (width / self.width_step_m - 1e-9).ceil().max(1.0);
        let width = (steps * self.width_step_m).max(self.min_width_m);
        let height = self.aspect * width;
        Sized {
            height,
            width,
            governs,
            utilization: f / (height * width * m.fy),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sections_are_fully_stressed_or_buckling_checked_by_hand() {
        let r = SizingRules::default();
        // No force: the minimum 60 × 30 mm.
        let s = r.size(0.0, 2.0);
        assert_eq!(
            (s.height, s.width, s.governs),
            (0.06, 0.03, Governs::Minimum)
        );
        // 1,000 kN tension: A = 1000/235e3 = 4.255e-3 m² = 2b² → b = 46.1 mm → 50 mm stock.
        let s = r.size(1000.0, 2.0);
        assert_eq!(s.governs, Governs::Strength);
        assert!((s.width - 0.05).abs() < 1e-12 && (s.height - 0.1).abs() < 1e-12);
        assert!((s.utilization - 1000.0 / (0.1 * 0.05 * 235e3)).abs() < 1e-12);
        // 100 kN compression over 3 m: b⁴ = 12·1.5·100·9 / (π²·210e6·2) → b = 44.5 mm → 45 mm
        // (N_cr = 157 kN ≥ 1.5·100; 40 mm would give 98 kN); strength alone needs 14.6 mm.
        let s = r.size(-100.0, 3.0);
        assert_eq!(s.governs, Governs::Buckling);
        assert!((s.width - 0.045).abs() < 1e-12, "{}", s.width);
        let n_cr = |h: f64, b: f64| PI * PI * 210e6 * (h * b.powi(3) / 12.0) / 9.0;
        assert!((n_cr(s.height, s.width) - 157.4).abs() < 0.1);
        assert!(n_cr(0.08, 0.04) < 150.0);
        // The same force in tension is the minimum section.
        assert_eq!(r.size(100.0, 3.0).governs, Governs::Minimum);
    }

    #[test]
    fn bad_rules_are_named() {
        let r = SizingRules {
            aspect: 0.0,
            ..Default::default()
        };
        assert!(r.validate().unwrap_err().contains("aspect"));
    }
}
