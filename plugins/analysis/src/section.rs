//! Member cross-sections and steel. Units: metres, kN (so E in kN/m², stresses in kN/m²).
//!
//! Local axes of a member (see `element.rs`): x along the member, z along the node axis (the
//! surface normal), y = z × x. A section's height h lies along z, its width b along y, so
//! bending about y (Iy, the strong axis for h > b) resists loads normal to the surface.

use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Structural steel (EN 10025 S235 by default).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Material {
    /// Young's modulus, kN/m².
    pub e: f64,
    /// Shear modulus, kN/m².
    pub g: f64,
    /// Density, kg/m³.
    pub density: f64,
    /// Yield strength, kN/m².
    pub fy: f64,
}

impl Default for Material {
    fn default() -> Self {
        Self::STEEL_S235
    }
}

impl Material {
    pub const STEEL_S235: Self = Self {
        e: 210e6,
        g: 81e6,
        density: 7850.0,
        fy: 235e3,
    };

    /// Weight per volume, kN/m³ (g = 9.81 m/s²).
    pub fn unit_weight(&self) -> f64 {
        self.density * 9.81 / 1000.0
    }
}

/// A cross-section shape; dimensions in metres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "shape", rename_all = "snake_case")]
pub enum Section {
    /// Solid rectangle, height h (along local z) × width b (along local y).
    Rectangle { h: f64, b: f64 },
    /// Rectangular hollow section with wall thickness t.
    RectangularHollow { h: f64, b: f64, t: f64 },
    /// Solid circle of diameter d.
    Circle { d: f64 },
    /// Circular hollow section (tube) of outer diameter d and wall thickness t.
    CircularHollow { d: f64, t: f64 },
    /// Given properties (m², m⁴, m³): for sections without a shape formula and for tests.
    Properties(SectionProperties),
}

/// What the analysis needs of a section.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SectionProperties {
    /// Area, m².
    pub a: f64,
    /// Second moment about local y (bending in the x–z plane), m⁴.
    pub iy: f64,
    /// Second moment about local z, m⁴.
    pub iz: f64,
    /// Torsion constant, m⁴.
    pub j: f64,
    /// Elastic section moduli about y and z, m³.
    pub wy: f64,
    pub wz: f64,
}

impl Section {
    /// Parses `rect HxB`, `rhs HxBxT`, `circle D`, `chs DxT`, dimensions in mm
    /// (e.g. `rhs 120x60x5`).
    pub fn parse(s: &str) -> Result<Self, String> {
        let s = s.trim();
        let (kind, dims) = s.split_once(char::is_whitespace).ok_or_else(|| {
            format!("section `{s}`: expected e.g. `rhs 120x60x5`, `rect 100x50`, `chs 88.9x5`, `circle 40` (mm)")
        })?;
        let dims: Vec<f64> = dims
            .trim()
            .split(['x', '×'])
            .map(|d| {
                d.trim()
                    .parse::<f64>()
                    .map_err(|_| format!("section `{s}`: `{d}` is not a dimension in mm"))
            })
            .collect::<Result<_, _>>()?;
        let mm = |i: usize| dims[i] / 1000.0;
        let want = |n: usize| {
            if dims.len() == n {
                Ok(())
            } else {
                Err(format!(
                    "section `{s}`: `{kind}` takes {n} dimension(s), got {}",
                    dims.len()
                ))
            }
        };
        let section = match kind.to_ascii_lowercase().as_str() {
            "rect" | "rectangle" => {
                want(2)?;
                Section::Rectangle { h: mm(0), b: mm(1) }
            }
            "rhs" | "shs" => {
                want(3)?;
                Section::RectangularHollow {
                    h: mm(0),
                    b: mm(1),
                    t: mm(2),
                }
            }
            "circle" | "round" => {
                want(1)?;
                Section::Circle { d: mm(0) }
            }
            "chs" | "tube" => {
                want(2)?;
                Section::CircularHollow { d: mm(0), t: mm(1) }
            }
            other => {
                return Err(format!(
                    "section `{s}`: unknown shape `{other}` (rect, rhs, circle, chs)"
                ));
            }
        };
        section.validate()?;
        Ok(section)
    }

    /// Positive, finite dimensions and walls thinner than half the section.
    pub fn validate(&self) -> Result<(), String> {
        let ok = |v: f64| v.is_finite() && v > 0.0;
        let fine = match *self {
            Section::Rectangle { h, b } => ok(h) && ok(b),
            Section::RectangularHollow { h, b, t } => ok(h) && ok(b) && ok(t) && 2.0 * t < h.min(b),
            Section::Circle { d } => ok(d),
            Section::CircularHollow { d, t } => ok(d) && ok(t) && 2.0 * t < d,
            Section::Properties(p) => [p.a, p.iy, p.iz, p.j, p.wy, p.wz].into_iter().all(ok),
        };
        if fine {
            Ok(())
        } else {
            Err(format!(
                "section {}: dimensions must be positive and walls thinner than half the section",
                self.label()
            ))
        }
    }

    /// The same shape with every dimension times `s` (the sizing's one parameter).
    pub fn scaled(&self, s: f64) -> Self {
        match *self {
            Section::Rectangle { h, b } => Section::Rectangle { h: s * h, b: s * b },
            Section::RectangularHollow { h, b, t } => Section::RectangularHollow {
                h: s * h,
                b: s * b,
                t: s * t,
            },
            Section::Circle { d } => Section::Circle { d: s * d },
            Section::CircularHollow { d, t } => Section::CircularHollow { d: s * d, t: s * t },
            Section::Properties(p) => Section::Properties(SectionProperties {
                a: s * s * p.a,
                iy: s.powi(4) * p.iy,
                iz: s.powi(4) * p.iz,
                j: s.powi(4) * p.j,
                wy: s.powi(3) * p.wy,
                wz: s.powi(3) * p.wz,
            }),
        }
    }

    /// Label in the parse syntax (mm).
    pub fn label(&self) -> String {
        let mm = |v: f64| {
            let v = v * 1000.0;
            if (v - v.round()).abs() < 1e-6 {
                format!("{}", v.round())
            } else {
                format!("{v:.1}")
            }
        };
        match *self {
            Section::Rectangle { h, b } => format!("rect {}x{}", mm(h), mm(b)),
            Section::RectangularHollow { h, b, t } => {
                format!("rhs {}x{}x{}", mm(h), mm(b), mm(t))
            }
            Section::Circle { d } => format!("circle {}", mm(d)),
            Section::CircularHollow { d, t } => format!("chs {}x{}", mm(d), mm(t)),
            Section::Properties(p) => format!("A={:.0}mm²", p.a * 1e6),
        }
    }

    pub fn properties(&self) -> SectionProperties {
        match *self {
            Section::Rectangle { h, b } => {
                let (long, short) = (h.max(b), h.min(b));
                SectionProperties {
                    a: b * h,
                    iy: b * h.powi(3) / 12.0,
                    iz: h * b.powi(3) / 12.0,
                    j: rectangle_torsion(long, short),
                    wy: b * h * h / 6.0,
                    wz: h * b * b / 6.0,
                }
            }
            Section::RectangularHollow { h, b, t } => {
                let (hi, bi) = (h - 2.0 * t, b - 2.0 * t);
                let iy = (b * h.powi(3) - bi * hi.powi(3)) / 12.0;
                let iz = (h * b.powi(3) - hi * bi.powi(3)) / 12.0;
                // Bredt's thin-walled closed section on the wall's mid-line.
                let (hm, bm) = (h - t, b - t);
                SectionProperties {
                    a: b * h - bi * hi,
                    iy,
                    iz,
                    j: 4.0 * (hm * bm).powi(2) * t / (2.0 * (hm + bm)),
                    wy: 2.0 * iy / h,
                    wz: 2.0 * iz / b,
                }
            }
            Section::Circle { d } => {
                let i = PI * d.powi(4) / 64.0;
                SectionProperties {
                    a: PI * d * d / 4.0,
                    iy: i,
                    iz: i,
                    j: 2.0 * i,
                    wy: 2.0 * i / d,
                    wz: 2.0 * i / d,
                }
            }
            Section::CircularHollow { d, t } => {
                let di = d - 2.0 * t;
                let i = PI * (d.powi(4) - di.powi(4)) / 64.0;
                SectionProperties {
                    a: PI * (d * d - di * di) / 4.0,
                    iy: i,
                    iz: i,
                    j: 2.0 * i,
                    wy: 2.0 * i / d,
                    wz: 2.0 * i / d,
                }
            }
            Section::Properties(p) => p,
        }
    }
}

/// Saint-Venant torsion constant of a solid a × b rectangle (a ≥ b), Roark's series form
/// J = a b³ (1/3 − 0.21 (b/a)(1 − (b/a)⁴/12)).
fn rectangle_torsion(a: f64, b: f64) -> f64 {
    let r = b / a;
    a * b.powi(3) * (1.0 / 3.0 - 0.21 * r * (1.0 - r.powi(4) / 12.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, rel: f64) -> bool {
        (a - b).abs() <= rel * b.abs()
    }

    #[test]
    fn hollow_and_solid_properties_match_the_textbook_formulas() {
        // RHS 120×60×5: A = 120·60 − 110·50 = 1700 mm², Iy = (60·120³ − 50·110³)/12.
        let p = Section::parse("rhs 120x60x5").unwrap().properties();
        assert!(close(p.a, 1700e-6, 1e-12));
        assert!(close(
            p.iy,
            (60.0 * 120f64.powi(3) - 50.0 * 110f64.powi(3)) / 12.0 * 1e-12,
            1e-12
        ));
        assert!(close(p.wy, p.iy / 0.06, 1e-12));
        // Bredt: J = 4 (115·55)² · 5 / (2 · 170) mm⁴.
        assert!(close(
            p.j,
            4.0 * (115.0f64 * 55.0).powi(2) * 5.0 / 340.0 * 1e-12,
            1e-12
        ));
        // Tube 88.9×5: A = π(88.9² − 78.9²)/4.
        let c = Section::parse("chs 88.9x5").unwrap().properties();
        assert!(close(
            c.a,
            PI * (88.9f64.powi(2) - 78.9f64.powi(2)) / 4.0 * 1e-6,
            1e-12
        ));
        assert!(close(c.j, 2.0 * c.iy, 1e-12));
        // Square: J = 0.1406 a⁴ (Roark).
        let s = Section::parse("rect 100x100").unwrap().properties();
        assert!(close(s.j, 0.1406 * 0.1f64.powi(4), 2e-3));
    }

    #[test]
    fn scaling_scales_area_by_s2_and_moduli_by_s3() {
        let base = Section::parse("rhs 120x60x5").unwrap();
        let (p, q) = (base.properties(), base.scaled(2.0).properties());
        assert!(close(q.a, 4.0 * p.a, 1e-12));
        assert!(close(q.wy, 8.0 * p.wy, 1e-12));
        assert!(close(q.iz, 16.0 * p.iz, 1e-12));
        assert_eq!(base.scaled(2.0).label(), "rhs 240x120x10");
    }

    #[test]
    fn bad_sections_are_named() {
        for (s, want) in [
            ("rhs 120x60", "takes 3"),
            ("rhs 120x60x40", "thinner"),
            ("tee 100x10", "unknown shape"),
            ("chs 88.9xa", "not a dimension"),
            ("rhs", "expected"),
            ("rect -10x5", "positive"),
        ] {
            let err = Section::parse(s).unwrap_err();
            assert!(err.contains(want), "{s}: {err}");
        }
    }
}
