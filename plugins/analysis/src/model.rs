//! The frame model: nodes, members with sections and local axes, supports per DOF, nodal
//! loads. Built from a design (mesh edges as members, vertex normals as node axes) or read
//! from the documented JSON format (`nervi analyze --model`, see README "Frame model").

use crate::section::{Material, Section};
use glam::DVec3;
use serde::{Deserialize, Serialize};

/// How members meet at nodes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Joints {
    /// Moment-resisting (12-DOF beams).
    #[default]
    Rigid,
    /// Hinged: members carry axial force only (a truss; rotations are not unknowns).
    Pinned,
}

/// One member between two nodes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Member {
    pub nodes: [usize; 2],
    pub section: Section,
    /// Direction the section's local z axis follows (made orthogonal to the member).
    pub local_z: [f64; 3],
}

/// Restrained DOFs of a node: ux, uy, uz, rx, ry, rz.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct NodeSupport {
    pub node: usize,
    pub restrained: [bool; 6],
}

/// A nodal load: force (kN) and moment (kN·m), global axes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NodalLoad {
    pub node: usize,
    pub force: [f64; 3],
    #[serde(default)]
    pub moment: [f64; 3],
}

/// A linear 3D frame. Units: m, kN, kN·m; z up (gravity −z).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrameModel {
    pub joints: Joints,
    pub material: Material,
    pub nodes: Vec<[f64; 3]>,
    pub members: Vec<Member>,
    pub supports: Vec<NodeSupport>,
    /// Applied loads (not including the members' own weight, see `self_weight`).
    pub loads: Vec<NodalLoad>,
    /// Add each member's own weight (ρ g A ℓ, half to each end).
    pub self_weight: bool,
}

impl FrameModel {
    pub fn node(&self, i: usize) -> DVec3 {
        DVec3::from_array(self.nodes[i])
    }

    pub fn length(&self, m: usize) -> f64 {
        let [a, b] = self.members[m].nodes;
        self.node(a).distance(self.node(b))
    }

    /// DOFs per node: 6 with rigid joints, 3 (translations) with pinned ones.
    pub fn dofs_per_node(&self) -> usize {
        match self.joints {
            Joints::Rigid => 6,
            Joints::Pinned => 3,
        }
    }

    /// Applied loads plus the members' own weight, per node as [fx, fy, fz, mx, my, mz].
    pub fn nodal_loads(&self) -> Vec<[f64; 6]> {
        let mut f = vec![[0.0; 6]; self.nodes.len()];
        for l in &self.loads {
            for i in 0..3 {
                f[l.node][i] += l.force[i];
                f[l.node][3 + i] += l.moment[i];
            }
        }
        if self.self_weight {
            let gamma = self.material.unit_weight();
            for (m, member) in self.members.iter().enumerate() {
                let w = gamma * member.section.properties().a * self.length(m);
                for &n in &member.nodes {
                    f[n][2] -= 0.5 * w;
                }
            }
        }
        f
    }

    /// Σ A ℓ, m³.
    pub fn steel_volume(&self) -> f64 {
        (0..self.members.len())
            .map(|m| self.members[m].section.properties().a * self.length(m))
            .sum()
    }

    /// Writes the model as pretty JSON (the `--model` format).
    pub fn to_json(&self) -> serde_json::Value {
        let members: Vec<_> = self
            .members
            .iter()
            .enumerate()
            .map(|(m, member)| {
                let p = member.section.properties();
                serde_json::json!({
                    "nodes": member.nodes,
                    "section": member.section,
                    "label": member.section.label(),
                    "length": self.length(m),
                    "A": p.a, "Iy": p.iy, "Iz": p.iz, "J": p.j, "Wy": p.wy, "Wz": p.wz,
                    "E": self.material.e, "G": self.material.g,
                    "local_z": member.local_z,
                })
            })
            .collect();
        serde_json::json!({
            "format": FORMAT,
            "units": {"length": "m", "force": "kN", "moment": "kN·m", "modulus": "kN/m²", "density": "kg/m³"},
            "joints": self.joints,
            "material": self.material,
            "self_weight": self.self_weight,
            "nodes": self.nodes,
            "members": members,
            "supports": self.supports,
            "loads": self.loads,
            "total_nodal_loads": self.nodal_loads(),
        })
    }

    /// Reads the `--model` format back (the section of each member, not the derived
    /// properties, is authoritative).
    pub fn from_json(v: &serde_json::Value) -> Result<Self, String> {
        if v.get("format").and_then(|f| f.as_str()) != Some(FORMAT) {
            return Err(format!("not a frame model: `format` must be \"{FORMAT}\""));
        }
        #[derive(Deserialize)]
        struct M {
            nodes: [usize; 2],
            section: Section,
            local_z: [f64; 3],
        }
        #[derive(Deserialize)]
        struct F {
            joints: Joints,
            material: Material,
            self_weight: bool,
            nodes: Vec<[f64; 3]>,
            members: Vec<M>,
            supports: Vec<NodeSupport>,
            loads: Vec<NodalLoad>,
        }
        let f: F = serde_json::from_value(v.clone()).map_err(|e| format!("frame model: {e}"))?;
        Ok(Self {
            joints: f.joints,
            material: f.material,
            nodes: f.nodes,
            members: f
                .members
                .into_iter()
                .map(|m| Member {
                    nodes: m.nodes,
                    section: m.section,
                    local_z: m.local_z,
                })
                .collect(),
            supports: f.supports,
            loads: f.loads,
            self_weight: f.self_weight,
        })
    }
}

/// The `format` tag of the model JSON.
pub const FORMAT: &str = "nervi-frame-1";
