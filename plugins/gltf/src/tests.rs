use super::*;
use glam::DVec3;
use nervi_build::{BuildSettings, build};
use nervi_core::mesh::primitives;
use nervi_core::schema::{Support, Supports};

fn chunks(glb: &[u8]) -> (json::Root, &[u8]) {
    assert_eq!(&glb[..4], b"glTF");
    let u32_at = |o: usize| u32::from_le_bytes(glb[o..o + 4].try_into().unwrap()) as usize;
    assert_eq!(u32_at(4), 2, "GLB version 2");
    assert_eq!(u32_at(8), glb.len(), "length field");
    let json_len = u32_at(12);
    assert_eq!(&glb[16..20], b"JSON");
    assert_eq!(json_len % 4, 0);
    let root: json::Root = serde_json::from_slice(&glb[20..20 + json_len]).unwrap();
    let bin_at = 20 + json_len;
    assert_eq!(&glb[bin_at + 4..bin_at + 8], b"BIN\0");
    let bin = &glb[bin_at + 8..bin_at + 8 + u32_at(bin_at)];
    (root, bin)
}

fn f32_at(bin: &[u8], o: usize) -> f32 {
    f32::from_le_bytes(bin[o..o + 4].try_into().unwrap())
}

#[test]
fn a_small_gridshell_exports_every_part_with_member_data_in_y_up_metres() {
    let mut d = primitives::quad_grid(2, 2, 4.0, 4.0);
    primitives::lift(&mut d, |x, y| 3.0 - 0.1 * (x * x + y * y));
    let axes: Vec<DVec3> = d.mesh.vertex_normals(&d.positions);
    let mut sup = Supports::free(9);
    for v in [0, 2, 6, 8] {
        sup.0[v] = Support::Fixed;
    }
    let forces: Vec<f64> = (0..d.mesh.n_edges()).map(|e| -10.0 * e as f64).collect();
    let g = build(
        &d.mesh,
        &d.positions,
        &axes,
        Some(&forces),
        Some(&sup),
        &BuildSettings::default(),
    )
    .unwrap();
    let info = ExportInfo {
        name: "test".into(),
        extras: serde_json::json!({"steel_mass_t": g.steel_mass_kg / 1000.0}),
    };
    let bytes = glb(&g, &info).unwrap();
    let (root, bin) = chunks(&bytes);
    assert_eq!(root.asset.version, "2.0");
    assert_eq!(root.buffers[0].byte_length.0 as usize, bin.len());
    for ext in ["KHR_materials_transmission", "KHR_materials_ior"] {
        assert!(root.extensions_used.iter().any(|e| e == ext));
    }
    let glass = root
        .materials
        .iter()
        .find(|m| m.name.as_deref() == Some("glass"))
        .unwrap();
    let ext = glass.extensions.as_ref().unwrap();
    assert_eq!(ext.ior.as_ref().unwrap().ior.0, 1.5);
    assert!(ext.transmission.as_ref().unwrap().transmission_factor.0 > 0.5);

    let named = |n: &str| {
        root.nodes
            .iter()
            .find(|x| x.name.as_deref() == Some(n))
            .unwrap()
    };
    let top = named("test");
    assert_eq!(
        top.children.as_ref().unwrap().len(),
        4,
        "members, panels, nodes, supports"
    );
    let members = named("members").children.as_ref().unwrap();
    assert_eq!(members.len(), d.mesh.n_edges());
    // Member 5's extras: its force and section as built.
    let m5 = &root.nodes[members[5].value()];
    let x: serde_json::Value = serde_json::from_str(m5.extras.as_ref().unwrap().get()).unwrap();
    assert_eq!(x["axial_force_kN"], -50.0);
    assert_eq!(x["section"], g.members[5].section_label());
    assert!((x["length_m"].as_f64().unwrap() - g.members[5].length_m).abs() < 1e-12);

    // Its first position, read back through accessor and view, is the z-up corner as
    // (x, z, −y), and inside the accessor's bounds.
    let mesh = &root.meshes[m5.mesh.unwrap().value()];
    let prim = &mesh.primitives[0];
    let pa = &root.accessors[prim.attributes[&Valid(json::mesh::Semantic::Positions)].value()];
    let view = &root.buffer_views[pa.buffer_view.unwrap().value()];
    let o = view.byte_offset.unwrap().0 as usize + pa.byte_offset.unwrap().0 as usize;
    let read = [f32_at(bin, o), f32_at(bin, o + 4), f32_at(bin, o + 8)];
    let z_up = g.member_mesh.positions[5 * BOX_VERTICES];
    assert_eq!(read, [z_up[0], z_up[2], -z_up[1]]);
    let (lo, hi) = (pa.min.as_ref().unwrap(), pa.max.as_ref().unwrap());
    for k in 0..3 {
        let (l, h) = (
            lo[k].as_f64().unwrap() as f32,
            hi[k].as_f64().unwrap() as f32,
        );
        assert!(l <= read[k] && read[k] <= h);
    }
    // Every normal is unit length (the validator rejects others).
    let na = &root.accessors[prim.attributes[&Valid(json::mesh::Semantic::Normals)].value()];
    let nv = &root.buffer_views[na.buffer_view.unwrap().value()];
    let start = nv.byte_offset.unwrap().0 as usize;
    for k in 0..nv.byte_length.0 as usize / 12 {
        let o = start + 12 * k;
        let n = glam::Vec3::new(f32_at(bin, o), f32_at(bin, o + 4), f32_at(bin, o + 8));
        assert!((n.length() - 1.0).abs() < 1e-4, "normal {k}: {n}");
    }
}
