//! The physical model of a quad (or triangle) gridshell: a sized steel member per edge whose
//! symmetry plane contains both end node axes, a glass panel per face inset from the members,
//! a node cap per vertex and a plinth under every support. Units: m, kN, kg; z up.

use crate::parts::PartMesh;
use crate::sizing::{Governs, SizingRules};
use nervi_core::mesh::{DVec3, PolyMesh};
use nervi_core::schema::Supports;
use serde::{Deserialize, Serialize};

/// Build settings (`nervi export --gap/--glass`); on a design, they ask for its [`Gridshell`].
#[derive(bevy_ecs::component::Component, Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BuildSettings {
    pub sizing: SizingRules,
    /// Clear gap between a panel's edge and the side of its member.
    pub gap_m: f64,
    pub glass_thickness_m: f64,
    pub glass_density: f64,
    /// Node cap radius and height over the largest member height at the node.
    pub node_radius_factor: f64,
    pub node_height_factor: f64,
    /// Plinth footprint (square) and how far below the lowest support it reaches.
    pub plinth_width_m: f64,
    pub plinth_depth_m: f64,
}

impl Default for BuildSettings {
    fn default() -> Self {
        Self {
            sizing: SizingRules::default(),
            gap_m: 0.015,
            glass_thickness_m: 0.024,
            glass_density: 2500.0,
            node_radius_factor: 0.75,
            node_height_factor: 1.1,
            plinth_width_m: 0.5,
            plinth_depth_m: 0.4,
        }
    }
}

impl BuildSettings {
    pub fn validate(&self) -> Result<(), String> {
        self.sizing.validate()?;
        for (name, v) in [
            ("gap_m", self.gap_m),
            ("glass_thickness_m", self.glass_thickness_m),
            ("glass_density", self.glass_density),
            ("node_radius_factor", self.node_radius_factor),
            ("node_height_factor", self.node_height_factor),
            ("plinth_width_m", self.plinth_width_m),
            ("plinth_depth_m", self.plinth_depth_m),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("build settings: {name} must be ≥ 0, got {v}"));
            }
        }
        if self.glass_thickness_m == 0.0 {
            return Err("build settings: glass_thickness_m must be > 0".into());
        }
        Ok(())
    }
}

/// One steel member (an edge of the mesh).
#[derive(Debug, Clone, PartialEq)]
pub struct Member {
    pub edge: usize,
    pub nodes: [usize; 2],
    /// Axial force, tension positive (kN).
    pub axial_kn: f64,
    /// Node to node (m).
    pub length_m: f64,
    pub height_m: f64,
    pub width_m: f64,
    pub governs: Governs,
    pub utilization: f64,
}

impl Member {
    pub fn section_label(&self) -> String {
        format!(
            "rect {:.0}x{:.0}",
            self.height_m * 1000.0,
            self.width_m * 1000.0
        )
    }
}

/// The built gridshell and its take-off.
#[derive(bevy_ecs::component::Component, Debug, Clone, PartialEq)]
pub struct Gridshell {
    pub members: Vec<Member>,
    /// One box per member, in member order ([`crate::parts::BOX_VERTICES`] vertices each).
    pub member_mesh: PartMesh,
    pub panel_mesh: PartMesh,
    pub node_mesh: PartMesh,
    pub support_mesh: PartMesh,
    /// Faces that got a panel; faces whose inset polygon vanished are listed in `no_panel`.
    pub panel_faces: Vec<usize>,
    pub no_panel: Vec<usize>,
    pub supports: usize,
    /// The ground the plinths stand in (m): half their depth below the lowest supported
    /// node's underside, so that they show (the walkthrough's floor); the lowest node's
    /// underside when nothing is supported.
    pub floor_z: f64,
    pub steel_mass_kg: f64,
    pub glass_area_m2: f64,
    pub glass_thickness_m: f64,
    pub glass_mass_kg: f64,
}

impl Gridshell {
    /// The take-off as (key, label, value, unit), for metrics tables and reports.
    pub fn takeoff(&self) -> Vec<(&'static str, &'static str, f64, &'static str)> {
        let count = |g: Governs| self.members.iter().filter(|m| m.governs == g).count() as f64;
        vec![
            (
                "steel_mass_t",
                "steel mass (members and nodes)",
                self.steel_mass_kg / 1000.0,
                "t",
            ),
            ("glass_area_m2", "glass area", self.glass_area_m2, "m²"),
            (
                "glass_mass_t",
                "glass mass",
                self.glass_mass_kg / 1000.0,
                "t",
            ),
            ("members", "members", self.members.len() as f64, ""),
            (
                "members_strength",
                "members sized by strength",
                count(Governs::Strength),
                "",
            ),
            (
                "members_buckling",
                "members sized by buckling",
                count(Governs::Buckling),
                "",
            ),
            (
                "members_minimum",
                "members at the minimum section",
                count(Governs::Minimum),
                "",
            ),
            ("panels", "glass panels", self.panel_faces.len() as f64, ""),
            (
                "faces_without_panel",
                "faces too small for a panel",
                self.no_panel.len() as f64,
                "",
            ),
            ("supports", "support plinths", self.supports as f64, ""),
        ]
    }
}

/// Builds the gridshell of `mesh` at positions `p` with unit node axes `axes` (torsion free
/// for members whose end sections agree) and per-edge axial forces (kN, tension positive).
pub fn build(
    mesh: &PolyMesh,
    p: &[DVec3],
    axes: &[DVec3],
    forces: Option<&[f64]>,
    supports: Option<&Supports>,
    s: &BuildSettings,
) -> Result<Gridshell, String> {
    s.validate()?;
    let (nv, ne) = (mesh.n_vertices(), mesh.n_edges());
    if p.len() != nv || axes.len() != nv {
        return Err(format!(
            "{} positions and {} node axes for {nv} vertices",
            p.len(),
            axes.len()
        ));
    }
    if let Some(f) = forces {
        if f.len() != ne {
            return Err(format!("{} member forces for {ne} edges", f.len()));
        }
        if let Some(e) = f.iter().position(|v| !v.is_finite()) {
            return Err(format!("member force of edge {e} is not finite"));
        }
    }
    if let Some(v) = (0..nv).find(|&v| !p[v].is_finite() || !axes[v].is_finite()) {
        return Err(format!("vertex {v}: position or node axis is not finite"));
    }
    // "Outside" is where the axes point on average; turn the field up (the glass on top).
    let up = if axes.iter().map(|a| a.z).sum::<f64>() < 0.0 {
        -1.0
    } else {
        1.0
    };
    let axes: Vec<DVec3> = axes.iter().map(|a| up * a.normalize_or_zero()).collect();
    if let Some(v) = axes.iter().position(|a| *a == DVec3::ZERO) {
        return Err(format!("vertex {v} has a zero node axis"));
    }

    let members: Vec<Member> = mesh
        .edges()
        .enumerate()
        .map(|(e, [i, j])| {
            let length_m = (p[j] - p[i]).length();
            let axial_kn = forces.map_or(0.0, |f| f[e]);
            let sized = s.sizing.size(axial_kn, length_m);
            Member {
                edge: e,
                nodes: [i, j],
                axial_kn,
                length_m,
                height_m: sized.height,
                width_m: sized.width,
                governs: sized.governs,
                utilization: sized.utilization,
            }
        })
        .collect();
    if let Some(m) = members.iter().find(|m| m.length_m < 1e-9) {
        return Err(format!("edge {} has zero length", m.edge));
    }

    // Node caps: around the axis, sized by the largest member meeting there.
    let mut node_h = vec![0.0f64; nv];
    for m in &members {
        for v in m.nodes {
            node_h[v] = node_h[v].max(m.height_m);
        }
    }
    let radius: Vec<f64> = node_h.iter().map(|h| s.node_radius_factor * h).collect();
    let mut node_mesh = PartMesh::default();
    let mut cap_volume = 0.0;
    for v in 0..nv {
        if node_h[v] == 0.0 {
            continue;
        }
        let h = s.node_height_factor * node_h[v];
        cylinder(&mut node_mesh, p[v], axes[v], radius[v], h, 16);
        cap_volume += std::f64::consts::PI * radius[v] * radius[v] * h;
    }

    let mut member_mesh = PartMesh::default();
    let mut member_volume = 0.0;
    for m in &members {
        let [i, j] = m.nodes;
        let e = (p[j] - p[i]) / m.length_m;
        // The symmetry plane contains the edge and the mean axis; its normal is the width.
        let side = e
            .cross(axes[i] + axes[j])
            .try_normalize()
            .unwrap_or_else(|| e.any_orthonormal_vector());
        let in_plane = |a: DVec3| {
            let u = a - a.dot(side) * side;
            u.try_normalize().unwrap_or(a)
        };
        // Ends inside the caps, half a radius from the node.
        let ends = [
            (p[i] + 0.5 * radius[i] * e, in_plane(axes[i])),
            (p[j] - 0.5 * radius[j] * e, in_plane(axes[j])),
        ];
        let (hb, hh) = (0.5 * m.width_m, 0.5 * m.height_m);
        let corners = |(c, u): (DVec3, DVec3)| {
            [
                c - hb * side - hh * u,
                c + hb * side - hh * u,
                c + hb * side + hh * u,
                c - hb * side + hh * u,
            ]
        };
        member_mesh.prism(&corners(ends[0]), &corners(ends[1]), e);
        member_volume += m.height_m * m.width_m * m.length_m;
    }

    // Panels: on top of the members, inset by half the member width plus the gap.
    let mut panel_mesh = PartMesh::default();
    let (mut panel_faces, mut no_panel) = (Vec::new(), Vec::new());
    let mut glass_area = 0.0;
    for f in 0..mesh.n_faces() {
        let face = mesh.face(f);
        let k = face.len();
        let edges: Vec<usize> = (0..k)
            .map(|a| {
                mesh.find_edge(face[a], face[(a + 1) % k])
                    .expect("face edges exist")
            })
            .collect();
        let h = edges
            .iter()
            .map(|&e| members[e].height_m)
            .fold(0.0, f64::max);
        let mut top: Vec<DVec3> = face.iter().map(|&v| p[v] + 0.5 * h * axes[v]).collect();
        let mut inset: Vec<f64> = edges
            .iter()
            .map(|&e| 0.5 * members[e].width_m + s.gap_m)
            .collect();
        let mut normal = newell(&top);
        let mean_axis: DVec3 = face.iter().map(|&v| axes[v]).sum();
        if normal.dot(mean_axis) < 0.0 {
            // Keep the polygon counter-clockwise about the outside.
            normal = -normal;
            top.reverse();
            inset.rotate_right(1);
            inset.reverse();
        }
        match inset_polygon(&top, &inset, normal) {
            Some((poly, area)) => {
                let lifted: Vec<DVec3> = poly
                    .iter()
                    .map(|c| *c + s.glass_thickness_m * normal)
                    .collect();
                panel_mesh.prism(&poly, &lifted, normal);
                glass_area += area;
                panel_faces.push(f);
            }
            None => no_panel.push(f),
        }
    }

    // Plinths: under every support, down to below the lowest one.
    let mut support_mesh = PartMesh::default();
    let supported: Vec<usize> = supports.map_or(Vec::new(), |sp| {
        (0..nv.min(sp.0.len()))
            .filter(|&v| sp.is_supported(v))
            .collect()
    });
    let lowest_support = supported
        .iter()
        .map(|&v| p[v].z - node_h[v])
        .reduce(f64::min);
    if let Some(ground) = lowest_support {
        let bottom_z = ground - s.plinth_depth_m;
        let w = 0.5 * s.plinth_width_m;
        for &v in &supported {
            let top_z = p[v].z - 0.5 * s.node_height_factor * node_h[v];
            let square = |z: f64| {
                [(-w, -w), (w, -w), (w, w), (-w, w)]
                    .map(|(dx, dy)| DVec3::new(p[v].x + dx, p[v].y + dy, z))
            };
            support_mesh.prism(
                &square(bottom_z),
                &square(top_z.max(bottom_z + 0.05)),
                DVec3::Z,
            );
        }
    }

    let density = s.sizing.material.density;
    Ok(Gridshell {
        members,
        member_mesh,
        panel_mesh,
        node_mesh,
        support_mesh,
        panel_faces,
        no_panel,
        supports: supported.len(),
        floor_z: match lowest_support {
            Some(z) => z - 0.5 * s.plinth_depth_m,
            None => (0..nv)
                .map(|v| p[v].z - node_h[v])
                .fold(f64::INFINITY, f64::min),
        },
        steel_mass_kg: density * (member_volume + cap_volume),
        glass_area_m2: glass_area,
        glass_thickness_m: s.glass_thickness_m,
        glass_mass_kg: s.glass_density * s.glass_thickness_m * glass_area,
    })
}

/// Unit normal of a polygon by Newell's method (exact for planar ones, a best fit otherwise).
fn newell(c: &[DVec3]) -> DVec3 {
    let k = c.len();
    (0..k)
        .map(|a| c[a].cross(c[(a + 1) % k]))
        .sum::<DVec3>()
        .normalize_or_zero()
}

/// The polygon `c` (counter-clockwise about `normal`) projected to its mean plane with edge
/// a → a+1 moved inward by `d[a]`; `None` when it collapses or turns over. Returns it and its
/// area.
fn inset_polygon(c: &[DVec3], d: &[f64], normal: DVec3) -> Option<(Vec<DVec3>, f64)> {
    let k = c.len();
    let centre = c.iter().sum::<DVec3>() / k as f64;
    let flat: Vec<DVec3> = c
        .iter()
        .map(|p| *p - (*p - centre).dot(normal) * normal)
        .collect();
    let dir: Vec<DVec3> = (0..k)
        .map(|a| (flat[(a + 1) % k] - flat[a]).normalize_or_zero())
        .collect();
    let inward: Vec<DVec3> = dir.iter().map(|t| normal.cross(*t)).collect();
    let out: Vec<DVec3> = (0..k)
        .map(|a| {
            let b = (a + k - 1) % k;
            // P − cₐ = x·inward_b + y·inward_a with (P − cₐ)·inward_b = d_b, ·inward_a = d_a.
            let g = inward[b].dot(inward[a]);
            let det = 1.0 - g * g;
            if det < 1e-8 {
                flat[a] + d[a] * inward[a]
            } else {
                let x = (d[b] - g * d[a]) / det;
                let y = (d[a] - g * d[b]) / det;
                flat[a] + x * inward[b] + y * inward[a]
            }
        })
        .collect();
    let area = 0.5
        * (0..k)
            .map(|a| out[a].cross(out[(a + 1) % k]))
            .sum::<DVec3>()
            .dot(normal);
    let kept = (0..k).all(|a| (out[(a + 1) % k] - out[a]).dot(dir[a]) > 0.0);
    (area > 0.0 && kept).then_some((out, area))
}

/// A closed cylinder of `segments` sides around `axis` through `centre`.
fn cylinder(m: &mut PartMesh, centre: DVec3, axis: DVec3, r: f64, h: f64, segments: usize) {
    let a = axis.normalize();
    let u = a.any_orthonormal_vector();
    let w = a.cross(u);
    let ring = |z: f64| -> Vec<DVec3> {
        (0..segments)
            .map(|k| {
                let t = std::f64::consts::TAU * k as f64 / segments as f64;
                centre + z * a + r * (t.cos() * u + t.sin() * w)
            })
            .collect()
    };
    m.prism(&ring(-0.5 * h), &ring(0.5 * h), a);
}

#[cfg(test)]
mod tests {
    use super::*;
    use nervi_core::mesh::primitives;

    #[test]
    fn a_flat_grid_builds_members_panels_and_plinths_with_a_hand_checked_takeoff() {
        // 3 × 3 quads of 2 m in the plane z = 0; axes straight up; corners supported.
        let g = primitives::quad_grid(3, 3, 6.0, 6.0);
        let mut p = g.positions.clone();
        for q in &mut p {
            q.z = 0.0;
        }
        let axes = vec![DVec3::Z; p.len()];
        let mut sup = Supports::free(p.len());
        for v in [0, 3, 12, 15] {
            sup.0[v] = nervi_core::schema::Support::Fixed;
        }
        let s = BuildSettings::default();
        let gs = build(&g.mesh, &p, &axes, None, Some(&sup), &s).unwrap();
        assert_eq!(gs.members.len(), 24);
        assert!(gs.members.iter().all(|m| m.governs == Governs::Minimum));
        // Steel: 24 bars of 60 × 30 mm × 2 m plus 16 caps (r = 45 mm, h = 66 mm).
        let bars = 24.0 * 0.06 * 0.03 * 2.0;
        let caps = 16.0 * std::f64::consts::PI * 0.045f64.powi(2) * 0.066;
        assert!((gs.steel_mass_kg - 7850.0 * (bars + caps)).abs() < 1e-6);
        // Glass: 9 panels of (2 − 2·(0.015 + 0.015))² m².
        let side: f64 = 2.0 - 2.0 * 0.03;
        assert_eq!(gs.panel_faces.len(), 9);
        assert!(
            (gs.glass_area_m2 - 9.0 * side * side).abs() < 1e-9,
            "{}",
            gs.glass_area_m2
        );
        // Panels lie on top of the members: z from 0.03 to 0.054.
        let zs: Vec<f32> = gs.panel_mesh.positions.iter().map(|q| q[2]).collect();
        let (lo, hi) = zs
            .iter()
            .fold((f32::MAX, f32::MIN), |(a, b), &z| (a.min(z), b.max(z)));
        assert!(
            (lo - 0.03).abs() < 1e-6 && (hi - 0.054).abs() < 1e-6,
            "{lo} {hi}"
        );
        assert_eq!(gs.supports, 4);
        assert_eq!(gs.glass_thickness_m, 0.024);
        // The floor: half the 0.4 m plinth depth below the supported nodes' 60 mm underside.
        assert!((gs.floor_z - (-0.06 - 0.2)).abs() < 1e-12, "{}", gs.floor_z);
        let plinth_z = gs.support_mesh.positions.iter().map(|q| q[2]);
        let (lo, hi) = plinth_z.fold((f32::MAX, f32::MIN), |(a, b), z| (a.min(z), b.max(z)));
        assert!(
            lo < gs.floor_z as f32 && hi > gs.floor_z as f32,
            "{lo} {hi}"
        );
        assert_eq!(gs.member_mesh.n_vertices(), 24 * crate::parts::BOX_VERTICES);
    }

    #[test]
    fn forces_size_members_and_bad_input_is_named() {
        let g = primitives::quad_grid(1, 1, 2.0, 2.0);
        let axes = vec![DVec3::Z; 4];
        let s = BuildSettings::default();
        let f = vec![-100.0, 1000.0, 0.0, 0.0];
        let gs = build(&g.mesh, &g.positions, &axes, Some(&f), None, &s).unwrap();
        assert!(gs.members.iter().any(|m| m.governs == Governs::Strength));
        // Nothing supported: the floor is the lowest node's underside (the deepest member).
        let deepest = gs.members.iter().map(|m| m.height_m).fold(0.0, f64::max);
        assert!(
            (gs.floor_z + deepest).abs() < 1e-12,
            "{} {deepest}",
            gs.floor_z
        );
        let err = build(&g.mesh, &g.positions, &axes, Some(&f[..3]), None, &s).unwrap_err();
        assert!(err.contains("3 member forces for 4 edges"), "{err}");
        let mut bad = axes.clone();
        bad[2] = DVec3::NAN;
        let err = build(&g.mesh, &g.positions, &bad, None, None, &s).unwrap_err();
        assert!(err.contains("vertex 2"), "{err}");
        // A gap wider than the panel leaves the face without glass, and says so.
        let wide = BuildSettings { gap_m: 1.5, ..s };
        let gs = build(&g.mesh, &g.positions, &axes, None, None, &wide).unwrap();
        assert_eq!((gs.panel_faces.len(), gs.no_panel.len()), (0, 1));
    }
}
