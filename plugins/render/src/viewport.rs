//! The 3D scene: camera, lights, and the design's face and beam meshes rebuilt from the
//! [`Snapshot`] whenever it or the display settings change.

use crate::camera::{FrameRequest, OrbitCamera};
use crate::colormap::{self, STEEL};
use crate::mesh_build::{Beam, Buffers, beam_buffers, face_buffers, to_vec3};
use crate::overlays::EdgeScalar;
use crate::solver_host::Snapshot;
use crate::zebra::ZebraMaterial;
use bevy::asset::RenderAssetUsages;
use bevy::camera::visibility::RenderLayers;
use bevy::camera::{CameraOutputMode, Viewport};
use bevy::mesh::{Indices, PrimitiveTopology};
use bevy::prelude::*;
use bevy::render::render_resource::BlendState;
use bevy_egui::{EguiGlobalSettings, PrimaryEguiContext};
use nervi_core::mesh::bounding_box;
use nervi_geometry::planarity::planarity_error_pct;

/// What the viewport shows; edited in the panel.
#[derive(Resource, Debug, Clone, PartialEq)]
pub struct ViewSettings {
    /// Planarity error shown fully red, % (the thesis's success criterion is 2 %).
    pub planarity_scale_pct: f64,
    pub show_faces: bool,
    pub show_beams: bool,
    pub show_grid: bool,
    pub show_glyphs: bool,
    pub show_loads: bool,
    pub show_crosses: bool,
    /// Face colouring: `None` the planarity error, `Some(k)` the k-th face scalar of the
    /// snapshot (falls back to planarity when the design has none).
    pub face_scalar: Option<usize>,
    /// Faces in one neutral colour instead (so that a member colouring reads on its own).
    pub plain_faces: bool,
    /// Faces as reflection lines (zebra) instead of any colouring: kinks break the stripes.
    pub zebra: bool,
    /// Member colouring: `None` the axial force, `Some(k)` the k-th edge scalar of the
    /// snapshot (falls back to the axial force when the design has none).
    pub edge_scalar: Option<usize>,
}

impl Default for ViewSettings {
    fn default() -> Self {
        Self {
            planarity_scale_pct: 2.0,
            show_faces: true,
            show_beams: true,
            show_grid: true,
            show_glyphs: true,
            show_loads: true,
            show_crosses: true,
            face_scalar: None,
            plain_faces: false,
            zebra: false,
            edge_scalar: None,
        }
    }
}

/// Ranges of the colour maps as drawn, for the legends.
#[derive(Resource, Debug, Default, Clone)]
pub struct LegendInfo {
    pub planarity_max_pct: f64,
    /// Largest |axial force| (kN) when forces are shown.
    pub force_max_kn: Option<f64>,
    /// The edge scalar the beams are coloured by, when one is.
    pub member_scalar: Option<MemberLegend>,
    /// Mean edge length of the shown shape, m (sizes glyphs and beams).
    pub mean_edge_length: f32,
}

/// The legend of a member colouring by an edge scalar (see
/// [`colormap::member_scalar_color`]).
#[derive(Debug, Default, Clone, PartialEq)]
pub struct MemberLegend {
    pub name: String,
    pub unit: String,
    pub full_scale: f64,
    /// Largest value (NaN ignored; `None` when no member has one).
    pub max: Option<f64>,
    /// Members above full scale.
    pub over: usize,
    /// Members without a value (NaN).
    pub missing: usize,
}

impl MemberLegend {
    pub fn of(s: &EdgeScalar) -> Self {
        let max = s
            .values
            .iter()
            .copied()
            .filter(|v| !v.is_nan())
            .fold(None, |m: Option<f64>, v| Some(m.map_or(v, |m| m.max(v))));
        Self {
            name: s.name.clone(),
            unit: s.unit.clone(),
            full_scale: s.full_scale,
            max,
            over: s.values.iter().filter(|&&v| v > s.full_scale).count(),
            missing: s.values.iter().filter(|v| v.is_nan()).count(),
        }
    }
}

#[derive(Resource)]
pub(crate) struct DesignMeshes {
    faces: Handle<Mesh>,
    beams: Handle<Mesh>,
    drawn: Option<(u64, ViewSettings)>,
}

#[derive(Component)]
pub(crate) struct FacesMesh;
#[derive(Component)]
pub(crate) struct BeamsMesh;
/// The same face mesh drawn with [`ZebraMaterial`], shown instead of [`FacesMesh`].
#[derive(Component)]
pub(crate) struct ZebraFaces;

/// Width of the egui side panel in logical pixels (the camera renders right of it).
#[derive(Resource, Debug, Default, Clone, Copy)]
pub struct PanelWidth(pub f32);

pub(crate) fn setup_viewport(
    mut commands: Commands,
    mut meshes: ResMut<Assets<Mesh>>,
    mut materials: ResMut<Assets<StandardMaterial>>,
    mut zebra_materials: ResMut<Assets<ZebraMaterial>>,
    mut egui_settings: ResMut<EguiGlobalSettings>,
) {
    commands.insert_resource(ClearColor(Color::srgb(0.80, 0.84, 0.88)));
    commands.insert_resource(GlobalAmbientLight {
        color: Color::srgb(0.85, 0.90, 1.0),
        brightness: 350.0,
        affects_lightmapped_meshes: true,
    });
    // Key light from the south-west and high, a cooler fill from the opposite side: curved
    // panels then shade from light to dark across the shell instead of looking flat.
    commands.spawn((
        DirectionalLight {
            illuminance: 9000.0,
            color: Color::srgb(1.0, 0.97, 0.92),
            ..default()
        },
        Transform::from_xyz(-3.0, -4.0, 8.0).looking_at(Vec3::ZERO, Vec3::Z),
    ));
    commands.spawn((
        DirectionalLight {
            illuminance: 2500.0,
            color: Color::srgb(0.80, 0.88, 1.0),
            ..default()
        },
        Transform::from_xyz(4.0, 3.0, 2.0).looking_at(Vec3::ZERO, Vec3::Z),
    ));
    commands.spawn((
        Camera3d::default(),
        Msaa::Sample4,
        OrbitCamera::framing(Vec3::splat(-1.0), Vec3::ONE, 1.6),
    ));
    // egui gets its own full-window camera drawn over the 3D one: the 3D camera's viewport
    // excludes the side panel, and egui would otherwise be confined to that viewport too.
    spawn_egui_overlay(&mut commands, &mut egui_settings);
    let faces = meshes.add(to_mesh(Buffers::default()));
    let beams = meshes.add(to_mesh(Buffers::default()));
    commands.spawn((
        FacesMesh,
        Mesh3d(faces.clone()),
        MeshMaterial3d(materials.add(StandardMaterial {
            base_color: Color::WHITE,
            perceptual_roughness: 0.25,
            reflectance: 0.7,
            double_sided: true,
            cull_mode: None,
            ..default()
        })),
    ));
    commands.spawn((
        ZebraFaces,
        Mesh3d(faces.clone()),
        MeshMaterial3d(zebra_materials.add(ZebraMaterial::new(10.0, false))),
        Visibility::Hidden,
    ));
    commands.spawn((
        BeamsMesh,
        Mesh3d(beams.clone()),
        MeshMaterial3d(materials.add(StandardMaterial {
            base_color: Color::WHITE,
            perceptual_roughness: 0.45,
            metallic: 0.2,
            ..default()
        })),
    ));
    commands.insert_resource(DesignMeshes {
        faces,
        beams,
        drawn: None,
    });
}

/// egui on a full-window camera of its own, drawn over the 3D camera (whose viewport or
/// target may be smaller than the window).
pub(crate) fn spawn_egui_overlay(commands: &mut Commands, egui_settings: &mut EguiGlobalSettings) {
    egui_settings.auto_create_primary_context = false;
    commands.spawn((
        PrimaryEguiContext,
        Camera2d,
        Msaa::Off,
        RenderLayers::none(),
        Camera {
            order: 1,
            output_mode: CameraOutputMode::Write {
                blend_state: Some(BlendState::ALPHA_BLENDING),
                clear_color: ClearColorConfig::None,
            },
            clear_color: ClearColorConfig::Custom(Color::NONE),
            ..default()
        },
    ));
}

fn to_mesh(mut b: Buffers) -> Mesh {
    if b.indices.is_empty() {
        // wgpu rejects empty vertex buffers: draw one degenerate triangle instead.
        b = Buffers {
            positions: vec![[0.0; 3]; 3],
            normals: vec![[0.0, 0.0, 1.0]; 3],
            colors: vec![[1.0; 4]; 3],
            indices: vec![0, 1, 2],
        };
    }
    Mesh::new(
        PrimitiveTopology::TriangleList,
        RenderAssetUsages::default(),
    )
    .with_inserted_attribute(Mesh::ATTRIBUTE_POSITION, b.positions)
    .with_inserted_attribute(Mesh::ATTRIBUTE_NORMAL, b.normals)
    .with_inserted_attribute(Mesh::ATTRIBUTE_COLOR, b.colors)
    .with_inserted_indices(Indices::U32(b.indices))
}

/// The visibility of the faces, the zebra faces and the beams (`Has` tells which).
type DrawnLayers<'w, 's> = Query<
    'w,
    's,
    (&'static mut Visibility, Has<FacesMesh>, Has<ZebraFaces>),
    Or<(With<FacesMesh>, With<BeamsMesh>, With<ZebraFaces>)>,
>;

pub(crate) fn update_design_meshes(
    snapshot: Res<Snapshot>,
    settings: Res<ViewSettings>,
    mut state: ResMut<DesignMeshes>,
    mut legend: ResMut<LegendInfo>,
    mut meshes: ResMut<Assets<Mesh>>,
    mut layers: DrawnLayers,
) {
    let key = (snapshot.revision, settings.clone());
    if state.drawn.as_ref() == Some(&key) {
        return;
    }
    let (mesh, p) = (&*snapshot.mesh, &snapshot.positions);
    let errors: Vec<f64> = (0..mesh.n_faces())
        .map(|f| {
            if p.len() == mesh.n_vertices() {
                planarity_error_pct(mesh, p, f)
            } else {
                0.0
            }
        })
        .collect();
    let scale = settings.planarity_scale_pct;
    let faces = match settings
        .face_scalar
        .and_then(|k| snapshot.face_scalars.get(k))
        .and_then(Option::as_ref)
    {
        _ if settings.plain_faces => face_buffers(mesh, p, |_| colormap::PLAIN_FACE),
        Some(s) => face_buffers(mesh, p, |f| {
            colormap::planarity_color(s.values[f], s.full_scale)
        }),
        None => face_buffers(mesh, p, |f| colormap::planarity_color(errors[f], scale)),
    };
    let mean_edge = mean_edge_length(&snapshot);
    let member_scalar = settings
        .edge_scalar
        .and_then(|k| snapshot.edge_scalars.get(k))
        .and_then(Option::as_ref);
    let forces = snapshot.axial_forces();
    let fmax = forces.as_deref().map(colormap::max_abs);
    let (thin, thick) = (0.015 * mean_edge, 0.07 * mean_edge);
    // A member colouring needs every member visible above the faces (a force's thin floor
    // is mostly inside them): its radii span a narrower, thicker range.
    let (scalar_thin, scalar_thick) = (0.028 * mean_edge, 0.055 * mean_edge);
    let member = |e: usize| -> (f32, colormap::Rgb) {
        match (member_scalar, &forces, fmax) {
            (Some(s), _, _) => (
                colormap::member_scalar_radius(
                    s.values[e],
                    s.full_scale,
                    scalar_thin,
                    scalar_thick,
                ),
                colormap::member_scalar_color(s.values[e], s.full_scale),
            ),
            (None, Some(f), Some(m)) => (
                colormap::force_radius(f[e], m, thin, thick),
                colormap::force_color(f[e], m),
            ),
            _ => (0.025 * mean_edge, STEEL),
        }
    };
    let beams: Vec<Beam> = mesh
        .edges()
        .enumerate()
        .filter_map(|(e, [a, b])| {
            let (pa, pb) = (*p.get(a)?, *p.get(b)?);
            let (radius, color) = member(e);
            Some(Beam {
                a: to_vec3(pa),
                b: to_vec3(pb),
                radius,
                color,
            })
        })
        .collect();
    if let Some(mut m) = meshes.get_mut(&state.faces) {
        *m = to_mesh(faces);
    }
    if let Some(mut m) = meshes.get_mut(&state.beams) {
        *m = to_mesh(beam_buffers(&beams));
    }
    let show = |on: bool| {
        if on {
            Visibility::Inherited
        } else {
            Visibility::Hidden
        }
    };
    for (mut v, faces, zebra) in &mut layers {
        *v = show(match (faces, zebra) {
            (true, _) => settings.show_faces && !settings.zebra,
            (_, true) => settings.show_faces && settings.zebra,
            _ => settings.show_beams,
        });
    }
    *legend = LegendInfo {
        planarity_max_pct: colormap::max_abs(&errors),
        force_max_kn: fmax,
        member_scalar: member_scalar.map(MemberLegend::of),
        mean_edge_length: mean_edge,
    };
    state.drawn = Some(key);
}

fn mean_edge_length(s: &Snapshot) -> f32 {
    if s.positions.len() != s.mesh.n_vertices() {
        return 1.0;
    }
    let l = s.mesh.mean_edge_length(&s.positions) as f32;
    if l.is_finite() && l > 0.0 { l } else { 1.0 }
}

/// The camera renders right of the side panel, and frames the design on request.
pub(crate) fn fit_camera(
    panel: Res<PanelWidth>,
    snapshot: Res<Snapshot>,
    mut request: ResMut<FrameRequest>,
    windows: Query<&Window>,
    mut cams: Query<(&mut Camera, &mut OrbitCamera), With<Camera3d>>,
) {
    let (Some(window), Ok((mut camera, mut orbit))) = (windows.iter().next(), cams.single_mut())
    else {
        return;
    };
    let scale = window.scale_factor();
    let (w, h) = (window.physical_width(), window.physical_height());
    let left = ((panel.0 * scale) as u32).min(w.saturating_sub(1));
    let viewport = Viewport {
        physical_position: UVec2::new(left, 0),
        physical_size: UVec2::new((w - left).max(1), h.max(1)),
        ..default()
    };
    if camera
        .viewport
        .as_ref()
        .map(|v| (v.physical_position, v.physical_size))
        != Some((viewport.physical_position, viewport.physical_size))
    {
        camera.viewport = Some(viewport);
    }
    if request.0 && w > 0 && h > 0 && !snapshot.positions.is_empty() {
        let (min, max) = bounding_box(&snapshot.positions);
        let aspect = (w - left).max(1) as f32 / h.max(1) as f32;
        *orbit = OrbitCamera::framing(to_vec3(min), to_vec3(max), aspect);
        request.0 = false;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn member_legend_counts_overloaded_and_missing_members() {
        let s = EdgeScalar {
            name: "utilization".into(),
            unit: String::new(),
            values: vec![0.2, f64::NAN, 1.3, 1.0, f64::NAN, 0.0],
            full_scale: 1.0,
        };
        let m = MemberLegend::of(&s);
        assert_eq!((m.max, m.over, m.missing), (Some(1.3), 1, 2));
        let none = MemberLegend::of(&EdgeScalar {
            values: vec![f64::NAN],
            ..s
        });
        assert_eq!((none.max, none.over, none.missing), (None, 0, 1));
    }
}
