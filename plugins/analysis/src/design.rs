//! A design entity's frame model: one member per mesh edge (member index = edge index),
//! node axes from [`NodeAxes`] or the vertex normals, supports from the scene's supports
//! (fixed and gliding vertices are held: the gliding is a design freedom, the built support
//! holds), loads from the scene's loads.

use crate::model::{FrameModel, Joints, Member, NodalLoad, NodeSupport};
use crate::section::{Material, Section};
use nervi_core::mesh::{DVec3, PolyMesh};
use nervi_core::schema::{Loads, NodeAxes, Support, Supports};
use nervi_equilibrium::loads::LoadModel;
use serde::{Deserialize, Serialize};

/// What a held vertex restrains.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SupportCondition {
    /// Translations held, rotations free.
    #[default]
    Pinned,
    /// Translations and rotations held.
    Clamped,
}

/// Whose self-weight loads the frame. The scene's `self_weight_kn_per_m` is the form-finding's
/// estimate of the members' weight; counting it and the sections' weight would count the steel
/// twice, so exactly one of them is applied.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SelfWeight {
    /// ρ g A of each member's section (the scene's line load is not applied).
    #[default]
    Sections,
    /// The scene's kN/m line load (the sections are weightless).
    Scene,
}

/// Settings of a design's frame model.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameSettings {
    /// Every member's section (the minimum section when sizing).
    pub section: Section,
    pub joints: Joints,
    pub supports: SupportCondition,
    pub self_weight: SelfWeight,
    pub material: Material,
    /// Members on the mesh boundary (edge beams) get this section instead.
    pub boundary_section: Option<Section>,
    /// Sections of given members (by their end vertices), applied last.
    pub member_sections: Vec<([usize; 2], Section)>,
}

impl Default for FrameSettings {
    fn default() -> Self {
        Self {
            section: DEFAULT_SECTION,
            joints: Joints::Rigid,
            supports: SupportCondition::Pinned,
            self_weight: SelfWeight::Sections,
            material: Material::STEEL_S235,
            boundary_section: None,
            member_sections: Vec::new(),
        }
    }
}

/// RHS 120 × 60 × 5 (deep along the surface normal): a common gridshell member.
pub const DEFAULT_SECTION: Section = Section::RectangularHollow {
    h: 0.12,
    b: 0.06,
    t: 0.005,
};

/// The frame of a mesh at positions `p`.
pub fn frame_model(
    mesh: &PolyMesh,
    p: &[DVec3],
    supports: Option<&Supports>,
    loads: Option<&Loads>,
    axes: Option<&NodeAxes>,
    settings: &FrameSettings,
) -> Result<FrameModel, String> {
    if p.len() != mesh.n_vertices() {
        return Err(format!(
            "{} positions for {} vertices",
            p.len(),
            mesh.n_vertices()
        ));
    }
    let axes: Vec<DVec3> = match axes {
        Some(a) if a.0.len() == mesh.n_vertices() => a.0.clone(),
        Some(a) => {
            return Err(format!(
                "{} node axes for {} vertices",
                a.0.len(),
                mesh.n_vertices()
            ));
        }
        None => mesh.vertex_normals(p),
    };
    let mut members: Vec<Member> = mesh
        .edges()
        .enumerate()
        .map(|(e, [a, b])| Member {
            nodes: [a, b],
            section: match settings.boundary_section {
                Some(s) if mesh.is_boundary_edge(e) => s,
                _ => settings.section,
            },
            local_z: (axes[a] + axes[b]).to_array(),
        })
        .collect();
    for &([a, b], section) in &settings.member_sections {
        let e = (a < mesh.n_vertices() && b < mesh.n_vertices())
            .then(|| mesh.find_edge(a, b))
            .flatten()
            .ok_or_else(|| format!("member {a}–{b}: the mesh has no such edge"))?;
        members[e].section = section;
    }
    let clamped = settings.supports == SupportCondition::Clamped;
    let supports = supports
        .map(|s| {
            s.0.iter()
                .enumerate()
                .filter(|(_, s)| **s != Support::Free)
                .map(|(node, _)| NodeSupport {
                    node,
                    restrained: [true, true, true, clamped, clamped, clamped],
                })
                .collect()
        })
        .unwrap_or_default();
    let mut scene_loads = loads.cloned().unwrap_or_default();
    if let Some(&(v, _)) = scene_loads
        .point_kn
        .iter()
        .find(|(v, _)| *v >= mesh.n_vertices())
    {
        return Err(format!(
            "point load on vertex {v}, but the mesh has {} vertices",
            mesh.n_vertices()
        ));
    }
    if settings.self_weight == SelfWeight::Sections {
        scene_loads.self_weight_kn_per_m = 0.0;
    }
    let model = LoadModel::new(Some(&scene_loads), mesh.n_vertices());
    let loads = (0..mesh.n_vertices())
        .filter_map(|v| {
            let down = model.vertex_load(mesh, p, v);
            (down != 0.0).then_some(NodalLoad {
                node: v,
                force: [0.0, 0.0, -down],
                moment: [0.0; 3],
            })
        })
        .collect();
    Ok(FrameModel {
        joints: settings.joints,
        material: settings.material,
        nodes: p.iter().map(|p| p.to_array()).collect(),
        members,
        supports,
        loads,
        self_weight: settings.self_weight == SelfWeight::Sections,
    })
}
