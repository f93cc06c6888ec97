//! The walkthrough's bevy side: parts as meshes with PBR materials, floor, sky, sun, camera,
//! controls, quality and the heads-up display.

use super::controller::{MoveInput, Site, Walker, turn};
use super::sky::sky_cubemap;
use super::{Quality, WalkConfig, WalkModel, WalkStart, WalkStats};
use crate::camera::OrbitCamera;
use crate::screenshot::PipelinesReady;
use crate::zebra::ZebraMaterial;
use bevy::asset::RenderAssetUsages;
use bevy::camera::{ImageRenderTarget, RenderTarget};
use bevy::input::mouse::{AccumulatedMouseMotion, AccumulatedMouseScroll};
use bevy::light::{
    CascadeShadowConfigBuilder, DirectionalLightShadowMap, EnvironmentMapLight, NotShadowCaster,
    Skybox,
};
use bevy::mesh::{Indices, PrimitiveTopology};
use bevy::pbr::ScreenSpaceTransmission;
use bevy::prelude::*;
use bevy::render::render_resource::{Extent3d, TextureFormat};
use bevy::render::renderer::RenderAdapterInfo;
use bevy::window::WindowRef;
use bevy_egui::input::EguiWantsInput;
use bevy_egui::{
    EguiContexts, EguiGlobalSettings, EguiPrimaryContextPass, EguiTextureHandle, egui,
};
use nervi_build::Gridshell;
use nervi_build::parts::PartMesh;
use nervi_core::mesh::DVec3;
use std::sync::{Arc, Mutex};

/// Where the sun is (unit, towards it): south-west and 42° high, like the playground's key
/// light.
const SUN: Vec3 = Vec3::new(-0.45, -0.6, 0.66);
const SUN_LUX: f32 = 4_000.0;
/// Radiance scale of the sky texture (it holds values about 1) for the skybox and the
/// environment light, cd/m².
const SKY_BRIGHTNESS: f32 = 800.0;
/// Vertical field of view walking: wider than the orbit's, as eyes take in a room.
const WALK_FOV_Y: f32 = 65.0 * std::f32::consts::PI / 180.0;

/// First person or the presentation orbit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Mode {
    FirstPerson,
    Orbit,
}

#[derive(Resource)]
struct Walk {
    label: String,
    report: Vec<String>,
    site: Site,
    mode: Mode,
    /// `Low` or `High` once resolved (`Auto` until the adapter is known).
    quality: Quality,
    zebra: bool,
    drawn: Option<(Quality, bool)>,
    parts: Option<Gridshell>,
}

#[derive(Resource)]
struct GlassMaterials {
    transmissive: Handle<StandardMaterial>,
    blended: Handle<StandardMaterial>,
}

/// `Low` quality renders the 3D view at half the window's resolution into this image, which
/// the egui pass then draws over the whole window: on llvmpipe the frame time is mostly
/// per pixel (`nervi view … --walk --screenshot` prints it).
#[derive(Resource)]
struct LowResolution {
    image: Handle<Image>,
    texture: Option<egui::TextureId>,
}

/// Window pixels per rendered pixel (each way) at `Low` quality.
const LOW_RESOLUTION_DIVISOR: u32 = 2;

#[derive(Component)]
struct Glass;
#[derive(Component)]
struct ZebraGlass;
#[derive(Component)]
struct Sun;

/// Frame times (s) after every pipeline was compiled, the quality and the adapter: shared
/// with [`super::run_walkthrough`], which reads them after the app has run.
#[derive(Resource, Default, Clone)]
pub(super) struct FrameLog(Arc<Mutex<Frames>>);

#[derive(Default)]
struct Frames {
    seconds: Vec<f32>,
    quality: Quality,
    adapter: String,
}

impl FrameLog {
    fn lock(&self) -> std::sync::MutexGuard<'_, Frames> {
        self.0.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// The run's frame statistics.
    pub(super) fn stats(&self) -> WalkStats {
        let log = self.lock();
        let mut ms: Vec<f64> = log
            .seconds
            .iter()
            .skip(1)
            .map(|&s| 1e3 * s as f64)
            .collect();
        ms.sort_by(f64::total_cmp);
        let at = |q: f64| {
            if ms.is_empty() {
                f64::NAN
            } else {
                ms[((ms.len() - 1) as f64 * q).round() as usize]
            }
        };
        WalkStats {
            quality: log.quality,
            adapter: log.adapter.clone(),
            frames: ms.len(),
            median_frame_ms: at(0.5),
            p90_frame_ms: at(0.9),
        }
    }
}

/// The walkthrough's resources and systems, taking over `model` (its part meshes go to the
/// GPU at start-up and are not kept twice).
pub(super) fn add_to(
    app: &mut App,
    model: WalkModel,
    site: Site,
    config: &WalkConfig,
    aspect: f32,
) {
    let mode = match config.start {
        WalkStart::Inside | WalkStart::Outside => Mode::FirstPerson,
        WalkStart::Orbit => Mode::Orbit,
    };
    let walker = match config.start {
        WalkStart::Outside => site.outside(aspect),
        _ => site.inside(),
    };
    let orbit = site.presentation(aspect);
    app.add_plugins(crate::zebra::ZebraPlugin)
        .insert_resource(Walk {
            label: model.label,
            report: model.report,
            site,
            mode,
            quality: config.quality,
            zebra: config.zebra,
            drawn: None,
            parts: Some(model.gridshell),
        })
        .insert_resource(StartPose(walker, orbit))
        .insert_resource(ClearColor(Color::srgb(0.78, 0.86, 0.95)))
        .add_systems(Startup, (spawn_parts, spawn_site))
        .add_systems(EguiPrimaryContextPass, hud)
        .add_systems(
            Update,
            (
                resolve_quality,
                keys,
                move_camera,
                apply_quality,
                size_low_resolution,
                record_frame,
            )
                .chain(),
        );
}

#[derive(Resource)]
struct StartPose(Walker, OrbitCamera);

/// The site of a gridshell: its nodes, floor and bounding box; an error for an empty or
/// non-finite model.
pub(super) fn site_of(g: &Gridshell, nodes: &[DVec3]) -> Result<Site, String> {
    let mut min = Vec3::splat(f32::INFINITY);
    let mut max = Vec3::splat(f32::NEG_INFINITY);
    for part in [&g.member_mesh, &g.panel_mesh, &g.node_mesh, &g.support_mesh] {
        for p in &part.positions {
            let p = Vec3::from_array(*p);
            min = min.min(p);
            max = max.max(p);
        }
    }
    let floor_z = g.floor_z as f32;
    if !(min.is_finite() && max.is_finite() && floor_z.is_finite()) {
        return Err("the built gridshell has no finite parts to walk through".into());
    }
    min.z = min.z.max(floor_z);
    Ok(Site {
        nodes: nodes
            .iter()
            .map(|&p| crate::mesh_build::to_vec3(p))
            .collect(),
        floor_z,
        min,
        max,
    })
}

fn part_mesh(part: PartMesh) -> Mesh {
    Mesh::new(
        PrimitiveTopology::TriangleList,
        RenderAssetUsages::default(),
    )
    .with_inserted_attribute(Mesh::ATTRIBUTE_POSITION, part.positions)
    .with_inserted_attribute(Mesh::ATTRIBUTE_NORMAL, part.normals)
    .with_inserted_indices(Indices::U32(part.indices))
}

/// The gridshell's parts with their materials.
fn spawn_parts(
    mut commands: Commands,
    mut walk: ResMut<Walk>,
    mut meshes: ResMut<Assets<Mesh>>,
    mut materials: ResMut<Assets<StandardMaterial>>,
    mut zebra_materials: ResMut<Assets<ZebraMaterial>>,
) {
    let Gridshell {
        member_mesh,
        node_mesh,
        support_mesh,
        panel_mesh,
        glass_thickness_m,
        ..
    } = walk.parts.take().expect("the model is set up once");
    // Steel: dark grey, metallic; the caps like the members. Concrete: rough, light.
    let steel = materials.add(StandardMaterial {
        base_color: Color::srgb(0.32, 0.33, 0.35),
        metallic: 0.9,
        perceptual_roughness: 0.38,
        cull_mode: None,
        ..default()
    });
    let concrete = materials.add(StandardMaterial {
        base_color: Color::srgb(0.62, 0.61, 0.58),
        perceptual_roughness: 0.9,
        cull_mode: None,
        ..default()
    });
    let transmissive = materials.add(StandardMaterial {
        base_color: Color::srgb(0.93, 0.98, 0.96),
        specular_transmission: 0.92,
        thickness: glass_thickness_m as f32,
        ior: 1.5,
        attenuation_color: Color::srgb(0.80, 0.95, 0.90),
        attenuation_distance: 0.3,
        perceptual_roughness: 0.03,
        reflectance: 0.5,
        double_sided: true,
        cull_mode: None,
        ..default()
    });
    let blended = materials.add(StandardMaterial {
        base_color: Color::srgba(0.80, 0.92, 0.89, 0.22),
        alpha_mode: AlphaMode::Blend,
        perceptual_roughness: 0.03,
        reflectance: 0.5,
        double_sided: true,
        cull_mode: None,
        ..default()
    });
    for (part, material) in [
        (member_mesh, &steel),
        (node_mesh, &steel),
        (support_mesh, &concrete),
    ] {
        if part.n_triangles() > 0 {
            commands.spawn((
                Mesh3d(meshes.add(part_mesh(part))),
                MeshMaterial3d(material.clone()),
            ));
        }
    }
    if panel_mesh.n_triangles() > 0 {
        let panels = meshes.add(part_mesh(panel_mesh));
        // Glass throws almost no shadow; the steel grid's shadow is the one to see.
        commands.spawn((
            Glass,
            Mesh3d(panels.clone()),
            MeshMaterial3d(transmissive.clone()),
            NotShadowCaster,
        ));
        commands.spawn((
            ZebraGlass,
            Mesh3d(panels),
            MeshMaterial3d(zebra_materials.add(ZebraMaterial::new(10.0, false))),
            NotShadowCaster,
            Visibility::Hidden,
        ));
    }
    commands.insert_resource(GlassMaterials {
        transmissive,
        blended,
    });
}

/// The floor, the sun, the sky and the cameras.
fn spawn_site(
    mut commands: Commands,
    walk: Res<Walk>,
    pose: Res<StartPose>,
    mut meshes: ResMut<Assets<Mesh>>,
    mut materials: ResMut<Assets<StandardMaterial>>,
    mut images: ResMut<Assets<Image>>,
    mut egui_settings: ResMut<EguiGlobalSettings>,
) {
    let site = &walk.site;

    // The floor: light paving, several times the footprint.
    let size = site.max - site.min;
    let centre = 0.5 * (site.min + site.max);
    // Far enough that its edge stays below the horizon haze from the presentation orbit.
    let side = 30.0 * size.x.max(size.y) + 400.0;
    commands.spawn((
        Mesh3d(meshes.add(Plane3d::new(Vec3::Z, Vec2::splat(0.5 * side)))),
        MeshMaterial3d(materials.add(StandardMaterial {
            base_color: Color::srgb(0.55, 0.54, 0.50),
            perceptual_roughness: 0.85,
            ..default()
        })),
        Transform::from_xyz(centre.x, centre.y, site.floor_z),
    ));

    commands.spawn((
        Sun,
        DirectionalLight {
            illuminance: SUN_LUX,
            color: Color::srgb(1.0, 0.97, 0.92),
            shadow_maps_enabled: true,
            ..default()
        },
        Transform::from_translation(centre).looking_to(-SUN.normalize(), Vec3::Z),
        cascades(Quality::Low, site),
    ));

    let sky = images.add(sky_cubemap(256, SUN, true));
    let diffuse = images.add(sky_cubemap(8, SUN, false));
    let (walker, orbit) = (pose.0, pose.1);
    let transform = match walk.mode {
        Mode::FirstPerson => walker.transform(),
        Mode::Orbit => orbit.transform(),
    };
    commands.spawn((
        Camera3d::default(),
        Projection::Perspective(PerspectiveProjection {
            fov: crate::camera::FOV_Y,
            near: 0.05,
            ..default()
        }),
        Msaa::Off,
        Skybox {
            image: Some(sky.clone()),
            brightness: SKY_BRIGHTNESS,
            ..default()
        },
        EnvironmentMapLight {
            diffuse_map: diffuse,
            specular_map: sky,
            intensity: SKY_BRIGHTNESS,
            ..default()
        },
        walker,
        orbit,
        transform,
    ));
    // egui on its own camera over the 3D one, so that it can draw the low-resolution image
    // over the window (see [`LowResolution`]).
    crate::viewport::spawn_egui_overlay(&mut commands, &mut egui_settings);
    let image = images.add(Image::new_target_texture(
        1,
        1,
        TextureFormat::Rgba8UnormSrgb,
        None,
    ));
    commands.insert_resource(LowResolution {
        image,
        texture: None,
    });
}

/// Keeps the low-resolution image at the window's size over [`LOW_RESOLUTION_DIVISOR`].
fn size_low_resolution(
    windows: Query<&Window>,
    low: Option<Res<LowResolution>>,
    mut images: ResMut<Assets<Image>>,
) {
    let (Some(low), Some(window)) = (low, windows.iter().next()) else {
        return;
    };
    let want = Extent3d {
        width: (window.physical_width() / LOW_RESOLUTION_DIVISOR).max(1),
        height: (window.physical_height() / LOW_RESOLUTION_DIVISOR).max(1),
        depth_or_array_layers: 1,
    };
    if images
        .get(&low.image)
        .is_some_and(|i| i.texture_descriptor.size != want)
        && let Some(mut image) = images.get_mut(&low.image)
    {
        image.resize(want);
    }
}

/// Shadow cascades covering the site from the eye out to three times its size.
fn cascades(quality: Quality, site: &Site) -> bevy::light::CascadeShadowConfig {
    let reach = 3.0 * (site.max - site.min).length() + 20.0;
    let builder = match quality {
        Quality::High => CascadeShadowConfigBuilder {
            num_cascades: 3,
            minimum_distance: 0.1,
            maximum_distance: reach,
            first_cascade_far_bound: (0.15 * reach).max(5.0),
            overlap_proportion: 0.2,
        },
        // One cascade over the site itself, so that its texels stay a few centimetres.
        _ => CascadeShadowConfigBuilder {
            num_cascades: 1,
            minimum_distance: 0.1,
            maximum_distance: 0.5 * reach,
            first_cascade_far_bound: 0.5 * reach,
            overlap_proportion: 0.2,
        },
    };
    builder.build()
}

/// `Auto` becomes `Low` on a CPU adapter (llvmpipe, SwiftShader, …), else `High`.
fn resolve_quality(
    mut walk: ResMut<Walk>,
    log: Res<FrameLog>,
    adapter: Option<Res<RenderAdapterInfo>>,
) {
    let Some(info) = adapter else {
        return;
    };
    let mut log = log.lock();
    if log.adapter.is_empty() {
        log.adapter = format!("{} ({:?})", info.name, info.device_type);
    }
    if walk.quality == Quality::Auto {
        walk.quality = if is_software(&info.name, &format!("{:?}", info.device_type)) {
            Quality::Low
        } else {
            Quality::High
        };
    }
}

/// A software rasterizer, by wgpu's device type (`Cpu`) or a known driver name.
fn is_software(name: &str, device_type: &str) -> bool {
    let name = name.to_lowercase();
    device_type == "Cpu"
        || [
            "llvmpipe",
            "lavapipe",
            "swiftshader",
            "softpipe",
            "basic render driver",
        ]
        .iter()
        .any(|s| name.contains(s))
}

fn keys(
    keyboard: Res<ButtonInput<KeyCode>>,
    mut walk: ResMut<Walk>,
    mut cams: Query<(&mut Walker, &OrbitCamera)>,
) {
    if keyboard.just_pressed(KeyCode::KeyZ) {
        walk.zebra = !walk.zebra;
    }
    if keyboard.just_pressed(KeyCode::KeyQ) {
        walk.quality = match walk.quality {
            Quality::High => Quality::Low,
            _ => Quality::High,
        };
    }
    if keyboard.just_pressed(KeyCode::KeyO) {
        walk.mode = match walk.mode {
            Mode::Orbit => {
                // Leave the orbit where its eye is: the walker drops to the floor from there.
                if let Ok((mut w, o)) = cams.single_mut() {
                    let feet = o.eye() - super::controller::EYE_HEIGHT_M * Vec3::Z;
                    *w = Walker::looking_at(feet, o.focus);
                }
                Mode::FirstPerson
            }
            Mode::FirstPerson => Mode::Orbit,
        };
    }
}

fn axis(keyboard: &ButtonInput<KeyCode>, plus: [KeyCode; 2], minus: [KeyCode; 2]) -> f32 {
    let down = |k: [KeyCode; 2]| keyboard.any_pressed(k);
    f32::from(u8::from(down(plus))) - f32::from(u8::from(down(minus)))
}

#[allow(clippy::too_many_arguments)]
fn move_camera(
    time: Res<Time>,
    walk: Res<Walk>,
    keyboard: Res<ButtonInput<KeyCode>>,
    buttons: Res<ButtonInput<MouseButton>>,
    motion: Res<AccumulatedMouseMotion>,
    scroll: Res<AccumulatedMouseScroll>,
    egui: Option<Res<EguiWantsInput>>,
    mut cams: Query<(
        &mut Walker,
        &mut OrbitCamera,
        &mut Transform,
        &mut Projection,
    )>,
) {
    let Ok((mut walker, mut orbit, mut transform, mut projection)) = cams.single_mut() else {
        return;
    };
    let fov = match walk.mode {
        Mode::FirstPerson => WALK_FOV_Y,
        Mode::Orbit => crate::camera::FOV_Y,
    };
    if let Projection::Perspective(p) = projection.as_ref()
        && p.fov != fov
        && let Projection::Perspective(p) = projection.as_mut()
    {
        p.fov = fov;
    }
    let dt = time.delta_secs();
    let over_ui = egui.is_some_and(|e| e.is_pointer_over_area() || e.is_using_pointer());
    let dragging = buttons.pressed(MouseButton::Left) && !over_ui && motion.delta != Vec2::ZERO;
    match walk.mode {
        Mode::FirstPerson => {
            if dragging {
                walker.look(motion.delta);
            }
            let input = MoveInput {
                forward: axis(
                    &keyboard,
                    [KeyCode::KeyW, KeyCode::ArrowUp],
                    [KeyCode::KeyS, KeyCode::ArrowDown],
                ),
                right: axis(
                    &keyboard,
                    [KeyCode::KeyD, KeyCode::ArrowRight],
                    [KeyCode::KeyA, KeyCode::ArrowLeft],
                ),
                run: keyboard.any_pressed([KeyCode::ShiftLeft, KeyCode::ShiftRight]),
                jump: keyboard.just_pressed(KeyCode::Space),
            };
            walker.step(input, dt, walk.site.floor_z);
            *transform = walker.transform();
        }
        Mode::Orbit => {
            if dragging {
                orbit.orbit(motion.delta);
            } else {
                turn(&mut orbit, dt);
            }
            if !over_ui {
                orbit.zoom_by_wheel(&scroll);
            }
            *transform = orbit.transform();
        }
    }
}

type GlassQuery<'w, 's> = Query<
    'w,
    's,
    (
        &'static mut MeshMaterial3d<StandardMaterial>,
        &'static mut Visibility,
    ),
    (With<Glass>, Without<ZebraGlass>),
>;

#[allow(clippy::too_many_arguments)]
fn apply_quality(
    mut walk: ResMut<Walk>,
    glass_materials: Option<Res<GlassMaterials>>,
    mut shadow_map: ResMut<DirectionalLightShadowMap>,
    low: Option<Res<LowResolution>>,
    mut cams: Query<(&mut Msaa, &mut ScreenSpaceTransmission, &mut RenderTarget), With<Camera3d>>,
    mut suns: Query<&mut bevy::light::CascadeShadowConfig, With<Sun>>,
    mut glass: GlassQuery,
    mut zebra: Query<&mut Visibility, (With<ZebraGlass>, Without<Glass>)>,
) {
    let q = walk.quality;
    if q == Quality::Auto || walk.drawn == Some((q, walk.zebra)) {
        return;
    }
    let (Some(glass_materials), Some(low)) = (glass_materials, low) else {
        return;
    };
    let high = q == Quality::High;
    shadow_map.size = if high { 4096 } else { 2048 };
    for (mut msaa, mut transmission, mut target) in &mut cams {
        *msaa = if high { Msaa::Sample4 } else { Msaa::Off };
        transmission.steps = usize::from(high);
        *target = if high {
            RenderTarget::Window(WindowRef::Primary)
        } else {
            RenderTarget::Image(ImageRenderTarget {
                handle: low.image.clone(),
                scale_factor: 1.0,
            })
        };
    }
    for mut c in &mut suns {
        *c = cascades(q, &walk.site);
    }
    let show = |on: bool| {
        if on {
            Visibility::Inherited
        } else {
            Visibility::Hidden
        }
    };
    for (mut m, mut v) in &mut glass {
        m.0 = if high {
            glass_materials.transmissive.clone()
        } else {
            glass_materials.blended.clone()
        };
        *v = show(!walk.zebra);
    }
    for mut v in &mut zebra {
        *v = show(walk.zebra);
    }
    walk.drawn = Some((q, walk.zebra));
}

fn record_frame(
    time: Res<Time<Real>>,
    walk: Res<Walk>,
    ready: Option<Res<PipelinesReady>>,
    log: Res<FrameLog>,
) {
    let mut log = log.lock();
    if ready.is_none_or(|r| r.is_ready()) {
        log.seconds.push(time.delta_secs());
    }
    log.quality = walk.quality;
}

fn hud(
    mut contexts: EguiContexts,
    walk: Res<Walk>,
    log: Res<FrameLog>,
    low: Option<ResMut<LowResolution>>,
) {
    if let Some(mut low) = low
        && walk.quality == Quality::Low
    {
        let id = low.image.id();
        let texture = *low
            .texture
            .get_or_insert_with(|| contexts.add_image(EguiTextureHandle::Weak(id)));
        if let Ok(ctx) = contexts.ctx_mut() {
            let uv = egui::Rect::from_min_max(egui::pos2(0.0, 0.0), egui::pos2(1.0, 1.0));
            ctx.layer_painter(egui::LayerId::background()).image(
                texture,
                ctx.viewport_rect(),
                uv,
                egui::Color32::WHITE,
            );
        }
    }
    let Ok(ctx) = contexts.ctx_mut() else {
        return;
    };
    egui::Window::new(format!("Walkthrough — {}", walk.label))
        .default_pos([12.0, 12.0])
        .resizable(false)
        .show(ctx, |ui| {
            let mode = match walk.mode {
                Mode::FirstPerson => {
                    "first person: WASD / arrows walk, Shift runs, Space jumps, drag looks"
                }
                Mode::Orbit => "presentation orbit: drag turns, wheel zooms",
            };
            ui.label(mode);
            ui.label("O orbit ↔ walk · Z zebra view of the glass · Q quality");
            let log = log.lock();
            let recent = &log.seconds[log.seconds.len().saturating_sub(60)..];
            let fps = if recent.is_empty() {
                0.0
            } else {
                recent.len() as f32 / recent.iter().sum::<f32>().max(1e-6)
            };
            ui.label(format!(
                "quality {:?} · {fps:.0} fps · {}",
                walk.quality, log.adapter
            ));
            ui.separator();
            for line in &walk.report {
                ui.label(line);
            }
        });
}

#[cfg(test)]
mod tests {
    use super::*;
    use bevy::ecs::system::RunSystemOnce;

    #[test]
    fn software_rasterizers_are_recognised() {
        assert!(is_software("llvmpipe (LLVM 15.0.6, 256 bits)", "Cpu"));
        assert!(is_software("SwiftShader Device (Subzero)", "Other"));
        assert!(!is_software("NVIDIA H100 80GB HBM3", "DiscreteGpu"));
        assert!(!is_software(
            "AMD Radeon Graphics (RADV RENOIR)",
            "IntegratedGpu"
        ));
    }

    /// `apply_quality` alone on a world with the walkthrough's camera, sun and glass.
    #[test]
    fn quality_and_zebra_switch_msaa_shadows_glass_and_resolution() {
        let mut world = World::new();
        let mut materials = Assets::<StandardMaterial>::default();
        let transmissive = materials.add(StandardMaterial::default());
        let blended = materials.add(StandardMaterial::default());
        let low_image = Handle::<Image>::default();
        world.insert_resource(Walk {
            label: "test".into(),
            report: vec![],
            site: Site {
                nodes: vec![Vec3::ZERO],
                floor_z: 0.0,
                min: Vec3::splat(-10.0),
                max: Vec3::splat(10.0),
            },
            mode: Mode::FirstPerson,
            quality: Quality::Auto,
            zebra: false,
            drawn: None,
            parts: None,
        });
        world.insert_resource(GlassMaterials {
            transmissive: transmissive.clone(),
            blended: blended.clone(),
        });
        world.insert_resource(LowResolution {
            image: low_image.clone(),
            texture: None,
        });
        world.init_resource::<DirectionalLightShadowMap>();
        let camera = world
            .spawn((
                Camera3d::default(),
                Msaa::Sample4,
                ScreenSpaceTransmission::default(),
                RenderTarget::Window(WindowRef::Primary),
            ))
            .id();
        let sun = world
            .spawn((Sun, bevy::light::CascadeShadowConfig::default()))
            .id();
        let glass = world
            .spawn((
                Glass,
                MeshMaterial3d(transmissive.clone()),
                Visibility::Inherited,
            ))
            .id();
        let zebra = world.spawn((ZebraGlass, Visibility::Hidden)).id();
        let run = |world: &mut World| world.run_system_once(apply_quality).unwrap();

        // Auto is left alone until the adapter is known.
        run(&mut world);
        assert_eq!(*world.get::<Msaa>(camera).unwrap(), Msaa::Sample4);

        world.resource_mut::<Walk>().quality = Quality::Low;
        run(&mut world);
        assert_eq!(*world.get::<Msaa>(camera).unwrap(), Msaa::Off);
        assert_eq!(
            world.get::<ScreenSpaceTransmission>(camera).unwrap().steps,
            0
        );
        assert!(matches!(
            world.get::<RenderTarget>(camera).unwrap(),
            RenderTarget::Image(t) if t.handle == low_image
        ));
        assert_eq!(world.resource::<DirectionalLightShadowMap>().size, 2048);
        let cascades = world.get::<bevy::light::CascadeShadowConfig>(sun).unwrap();
        assert_eq!(cascades.bounds.len(), 1);
        assert_eq!(
            world
                .get::<MeshMaterial3d<StandardMaterial>>(glass)
                .unwrap()
                .0,
            blended
        );

        world.resource_mut::<Walk>().quality = Quality::High;
        world.resource_mut::<Walk>().zebra = true;
        run(&mut world);
        assert_eq!(*world.get::<Msaa>(camera).unwrap(), Msaa::Sample4);
        assert_eq!(
            world.get::<ScreenSpaceTransmission>(camera).unwrap().steps,
            1
        );
        assert!(matches!(
            world.get::<RenderTarget>(camera).unwrap(),
            RenderTarget::Window(WindowRef::Primary)
        ));
        assert_eq!(world.resource::<DirectionalLightShadowMap>().size, 4096);
        let cascades = world.get::<bevy::light::CascadeShadowConfig>(sun).unwrap();
        assert_eq!(cascades.bounds.len(), 3);
        assert_eq!(
            world
                .get::<MeshMaterial3d<StandardMaterial>>(glass)
                .unwrap()
                .0,
            transmissive
        );
        assert_eq!(*world.get::<Visibility>(glass).unwrap(), Visibility::Hidden);
        assert_eq!(
            *world.get::<Visibility>(zebra).unwrap(),
            Visibility::Inherited
        );
    }
}
