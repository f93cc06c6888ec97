//! glTF 2.0 binary (GLB) export of a [`Gridshell`]: four top nodes (members, panels, nodes,
//! supports), one child node per member with its axial force, section and length in `extras`,
//! PBR materials (steel, glass with `KHR_materials_transmission` and `KHR_materials_ior`,
//! concrete). Metres, Y up as glTF requires: Nervi's (x, y, z) with z up is written as
//! (x, z, −y). The JSON is built from `gltf-json`'s types; only the GLB container (a 12-byte
//! header and two chunks) is written here.

use gltf_json as json;
use json::validation::{Checked::Valid, USize64};
use nervi_build::parts::{BOX_INDICES, BOX_VERTICES};
use nervi_build::{Gridshell, PartMesh};
use std::collections::BTreeMap;

/// What the file says about itself beyond the geometry.
#[derive(Debug, Clone, Default)]
pub struct ExportInfo {
    pub name: String,
    /// Stored in the root node's `extras` (take-off, torsion, source scene).
    pub extras: serde_json::Value,
}

/// Nervi's z-up point as glTF's y-up one.
fn y_up(p: [f32; 3]) -> [f32; 3] {
    [p[0], p[2], -p[1]]
}

fn extras(v: &serde_json::Value) -> json::Extras {
    Some(serde_json::value::to_raw_value(v).expect("JSON values serialize"))
}

/// The binary chunk and the JSON root being assembled.
struct Writer {
    root: json::Root,
    bin: Vec<u8>,
    buffer: json::Index<json::Buffer>,
}

impl Writer {
    fn new() -> Self {
        let mut root = json::Root {
            asset: json::Asset {
                generator: Some(format!("nervi {}", env!("CARGO_PKG_VERSION"))),
                version: "2.0".into(),
                ..Default::default()
            },
            ..Default::default()
        };
        let buffer = root.push(json::Buffer {
            byte_length: USize64(0),
            name: None,
            uri: None,
            extensions: None,
            extras: None,
        });
        Self {
            root,
            bin: Vec::new(),
            buffer,
        }
    }

    /// Appends `bytes` (4-byte aligned) as a buffer view.
    fn view(
        &mut self,
        bytes: &[u8],
        target: json::buffer::Target,
    ) -> json::Index<json::buffer::View> {
        while !self.bin.len().is_multiple_of(4) {
            self.bin.push(0);
        }
        let offset = self.bin.len();
        self.bin.extend_from_slice(bytes);
        // Vertex views are shared by the member accessors, which needs an explicit stride.
        let stride =
            (target == json::buffer::Target::ArrayBuffer).then_some(json::buffer::Stride(12));
        self.root.push(json::buffer::View {
            buffer: self.buffer,
            byte_length: USize64::from(bytes.len()),
            byte_offset: Some(USize64::from(offset)),
            byte_stride: stride,
            name: None,
            target: Some(Valid(target)),
            extensions: None,
            extras: None,
        })
    }

    fn accessor(
        &mut self,
        view: json::Index<json::buffer::View>,
        byte_offset: usize,
        count: usize,
        component: json::accessor::ComponentType,
        type_: json::accessor::Type,
        bounds: Option<([f32; 3], [f32; 3])>,
    ) -> json::Index<json::Accessor> {
        self.root.push(json::Accessor {
            buffer_view: Some(view),
            byte_offset: Some(USize64::from(byte_offset)),
            count: USize64::from(count),
            component_type: Valid(json::accessor::GenericComponentType(component)),
            extensions: None,
            extras: None,
            type_: Valid(type_),
            min: bounds.map(|b| json::Value::from(b.0.to_vec())),
            max: bounds.map(|b| json::Value::from(b.1.to_vec())),
            name: None,
            normalized: false,
            sparse: None,
        })
    }

    /// Position and normal views of a part (y up).
    fn vertex_views(
        &mut self,
        part: &PartMesh,
    ) -> (
        json::Index<json::buffer::View>,
        json::Index<json::buffer::View>,
    ) {
        let bytes = |v: &[[f32; 3]]| -> Vec<u8> {
            v.iter()
                .flat_map(|p| y_up(*p))
                .flat_map(f32::to_le_bytes)
                .collect()
        };
        let target = json::buffer::Target::ArrayBuffer;
        (
            self.view(&bytes(&part.positions), target),
            self.view(&bytes(&part.normals), target),
        )
    }

    fn index_view(&mut self, indices: &[u32]) -> json::Index<json::buffer::View> {
        let bytes: Vec<u8> = indices.iter().flat_map(|i| i.to_le_bytes()).collect();
        self.view(&bytes, json::buffer::Target::ElementArrayBuffer)
    }

    fn primitive(
        &mut self,
        positions: json::Index<json::Accessor>,
        normals: json::Index<json::Accessor>,
        indices: json::Index<json::Accessor>,
        material: json::Index<json::Material>,
    ) -> json::mesh::Primitive {
        let mut attributes = BTreeMap::new();
        attributes.insert(Valid(json::mesh::Semantic::Positions), positions);
        attributes.insert(Valid(json::mesh::Semantic::Normals), normals);
        json::mesh::Primitive {
            attributes,
            extensions: None,
            extras: None,
            indices: Some(indices),
            material: Some(material),
            mode: Valid(json::mesh::Mode::Triangles),
            targets: None,
        }
    }

    fn mesh_node(
        &mut self,
        name: String,
        primitive: json::mesh::Primitive,
        node_extras: json::Extras,
    ) -> json::Index<json::Node> {
        let mesh = self.root.push(json::Mesh {
            extensions: None,
            extras: None,
            name: Some(name.clone()),
            primitives: vec![primitive],
            weights: None,
        });
        self.root.push(json::Node {
            mesh: Some(mesh),
            name: Some(name),
            extras: node_extras,
            ..Default::default()
        })
    }

    /// A whole part as one node (none when it is empty).
    fn part_node(
        &mut self,
        name: &str,
        part: &PartMesh,
        material: json::Index<json::Material>,
    ) -> Option<json::Index<json::Node>> {
        if part.indices.is_empty() {
            return None;
        }
        let (pv, nv) = self.vertex_views(part);
        let iv = self.index_view(&part.indices);
        use json::accessor::{ComponentType as C, Type as T};
        let n = part.n_vertices();
        let pa = self.accessor(pv, 0, n, C::F32, T::Vec3, Some(bounds(&part.positions)));
        let na = self.accessor(nv, 0, n, C::F32, T::Vec3, None);
        let ia = self.accessor(iv, 0, part.indices.len(), C::U32, T::Scalar, None);
        let prim = self.primitive(pa, na, ia, material);
        Some(self.mesh_node(name.into(), prim, None))
    }

    fn finish(mut self) -> Result<Vec<u8>, String> {
        while !self.bin.len().is_multiple_of(4) {
            self.bin.push(0);
        }
        self.root.buffers[0].byte_length = USize64::from(self.bin.len());
        let mut text = json::serialize::to_vec(&self.root).map_err(|e| e.to_string())?;
        while !text.len().is_multiple_of(4) {
            text.push(b' ');
        }
        let total = 12 + 8 + text.len() + 8 + self.bin.len();
        let total = u32::try_from(total).map_err(|_| "the model exceeds GLB's 4 GiB")?;
        let mut out = Vec::with_capacity(total as usize);
        out.extend_from_slice(b"glTF");
        out.extend_from_slice(&2u32.to_le_bytes());
        out.extend_from_slice(&total.to_le_bytes());
        out.extend_from_slice(&(text.len() as u32).to_le_bytes());
        out.extend_from_slice(b"JSON");
        out.extend_from_slice(&text);
        out.extend_from_slice(&(self.bin.len() as u32).to_le_bytes());
        out.extend_from_slice(b"BIN\0");
        out.extend_from_slice(&self.bin);
        Ok(out)
    }
}

/// Component-wise min and max of points (y up).
fn bounds(points: &[[f32; 3]]) -> ([f32; 3], [f32; 3]) {
    let mut lo = [f32::INFINITY; 3];
    let mut hi = [f32::NEG_INFINITY; 3];
    for p in points {
        let q = y_up(*p);
        for k in 0..3 {
            lo[k] = lo[k].min(q[k]);
            hi[k] = hi[k].max(q[k]);
        }
    }
    (lo, hi)
}

fn material(name: &str, color: [f32; 4], metallic: f32, roughness: f32) -> json::Material {
    json::Material {
        name: Some(name.into()),
        pbr_metallic_roughness: json::material::PbrMetallicRoughness {
            base_color_factor: json::material::PbrBaseColorFactor(color),
            metallic_factor: json::material::StrengthFactor(metallic),
            roughness_factor: json::material::StrengthFactor(roughness),
            ..Default::default()
        },
        ..Default::default()
    }
}

/// Clear glass with a slight green tint: transmitted, IOR 1.5, thin-walled.
fn glass() -> json::Material {
    let mut m = material("glass", [0.86, 0.95, 0.93, 1.0], 0.0, 0.05);
    m.double_sided = true;
    m.extensions = Some(json::extensions::material::Material {
        transmission: Some(json::extensions::material::Transmission {
            transmission_factor: json::extensions::material::TransmissionFactor(0.92),
            transmission_texture: None,
            extras: None,
        }),
        ior: Some(json::extensions::material::Ior {
            ior: json::extensions::material::IndexOfRefraction(1.5),
            extras: None,
        }),
    });
    m
}

/// The GLB file of `g` (see module docs).
pub fn glb(g: &Gridshell, info: &ExportInfo) -> Result<Vec<u8>, String> {
    let mut w = Writer::new();
    w.root.extensions_used = vec![
        "KHR_materials_transmission".into(),
        "KHR_materials_ior".into(),
    ];
    // Anthracite steel and a mid-grey concrete: lighter ones read as white under an
    // environment map and hid the members against the glass (first three.js screenshot).
    let steel = w
        .root
        .push(material("steel", [0.2, 0.21, 0.22, 1.0], 0.9, 0.4));
    let glass = w.root.push(glass());
    let concrete = w
        .root
        .push(material("concrete", [0.42, 0.41, 0.39, 1.0], 0.0, 0.9));

    let mut top = Vec::new();
    // Members: one child node each, every box's 24 vertices a slice of two shared views and
    // the same 36 local indices.
    if !g.members.is_empty() {
        use json::accessor::{ComponentType as C, Type as T};
        let part = &g.member_mesh;
        if part.n_vertices() != g.members.len() * BOX_VERTICES {
            return Err(format!(
                "{} member vertices for {} members",
                part.n_vertices(),
                g.members.len()
            ));
        }
        let (pv, nv) = w.vertex_views(part);
        let local: Vec<u32> = part.indices[..BOX_INDICES].to_vec();
        let iv = w.index_view(&local);
        let ia = w.accessor(iv, 0, BOX_INDICES, C::U32, T::Scalar, None);
        let mut children = Vec::with_capacity(g.members.len());
        for (k, m) in g.members.iter().enumerate() {
            let range = k * BOX_VERTICES..(k + 1) * BOX_VERTICES;
            let offset = k * BOX_VERTICES * 12;
            let b = bounds(&part.positions[range]);
            let pa = w.accessor(pv, offset, BOX_VERTICES, C::F32, T::Vec3, Some(b));
            let na = w.accessor(nv, offset, BOX_VERTICES, C::F32, T::Vec3, None);
            let prim = w.primitive(pa, na, ia, steel);
            let data = serde_json::json!({
                "edge": m.edge,
                "vertices": m.nodes,
                "axial_force_kN": m.axial_kn,
                "section": m.section_label(),
                "length_m": m.length_m,
                "sized_by": m.governs,
                "utilization": m.utilization,
            });
            children.push(w.mesh_node(format!("member {}", m.edge), prim, extras(&data)));
        }
        top.push(w.root.push(json::Node {
            name: Some("members".into()),
            children: Some(children),
            ..Default::default()
        }));
    }
    top.extend(w.part_node("panels", &g.panel_mesh, glass));
    top.extend(w.part_node("nodes", &g.node_mesh, steel));
    top.extend(w.part_node("supports", &g.support_mesh, concrete));
    let root_node = w.root.push(json::Node {
        name: Some(info.name.clone()),
        children: Some(top),
        extras: extras(&info.extras),
        ..Default::default()
    });
    let scene = w.root.push(json::Scene {
        extensions: None,
        extras: None,
        name: Some(info.name.clone()),
        nodes: vec![root_node],
    });
    w.root.scene = Some(scene);
    w.finish()
}

#[cfg(test)]
mod tests;
