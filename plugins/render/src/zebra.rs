//! The reflection-line (zebra) view of the faces: a material whose shader reflects the view ray
//! in each face's own plane and looks it up in parallel light stripes (`zebra.wgsl`). Broken or
//! jagged stripes show kinks between panels that the planarity colouring does not (thesis §6.3:
//! a surface's visual smoothness is that of its normals).

use bevy::asset::embedded_asset;
use bevy::mesh::MeshVertexBufferLayoutRef;
use bevy::pbr::{MaterialPipeline, MaterialPipelineKey};
use bevy::prelude::*;
use bevy::render::render_resource::{
    AsBindGroup, RenderPipelineDescriptor, SpecializedMeshPipelineError,
};
use bevy::shader::ShaderRef;

/// Stripes per full turn of the reflected ray, and face (false) or interpolated (true)
/// normals.
#[derive(Asset, TypePath, AsBindGroup, Clone, Debug)]
pub struct ZebraMaterial {
    #[uniform(0)]
    pub params: Vec4,
}

impl ZebraMaterial {
    pub fn new(stripes_per_turn: f32, smooth_normals: bool) -> Self {
        Self {
            params: Vec4::new(
                stripes_per_turn,
                f32::from(u8::from(smooth_normals)),
                0.0,
                0.0,
            ),
        }
    }
}

impl Material for ZebraMaterial {
    fn fragment_shader() -> ShaderRef {
        "embedded://nervi_render/zebra.wgsl".into()
    }

    fn specialize(
        _pipeline: &MaterialPipeline,
        descriptor: &mut RenderPipelineDescriptor,
        _layout: &MeshVertexBufferLayoutRef,
        _key: MaterialPipelineKey<Self>,
    ) -> Result<(), SpecializedMeshPipelineError> {
        // Both sides of a shell are seen (walking under a roof).
        descriptor.primitive.cull_mode = None;
        Ok(())
    }
}

/// Registers the material and embeds its shader.
pub struct ZebraPlugin;

impl Plugin for ZebraPlugin {
    fn build(&self, app: &mut App) {
        embedded_asset!(app, "zebra.wgsl");
        app.add_plugins(MaterialPlugin::<ZebraMaterial>::default());
    }
}
