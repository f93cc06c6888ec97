//! A procedural daylight sky as a cube map: the skybox, and the environment that glass and
//! steel reflect. No image files: the sky is a function of the direction (z up), the sun a
//! bright disc where the scene's sun light comes from. The specular map's mip levels are box
//! filtered, so rough steel reflects a blurred sky.

use bevy::asset::RenderAssetUsages;
use bevy::image::Image;
use bevy::prelude::Vec3;
use bevy::render::render_resource::{
    Extent3d, TextureDimension, TextureFormat, TextureViewDescriptor, TextureViewDimension,
};

/// Linear radiance of the sky seen in direction `d` (unit, z up) with the sun towards `sun`.
pub fn sky_radiance(d: Vec3, sun: Vec3) -> [f32; 3] {
    let zenith = Vec3::new(0.22, 0.42, 0.85);
    let horizon = Vec3::new(0.78, 0.86, 0.95);
    let ground = Vec3::new(0.30, 0.29, 0.26);
    let c = if d.z >= 0.0 {
        // Pale at the horizon, deep blue at the zenith.
        horizon.lerp(zenith, d.z.powf(0.5))
    } else {
        // A short haze band below the horizon, then the ground.
        horizon.lerp(ground, (-d.z * 8.0).min(1.0))
    };
    let cos_sun = d.dot(sun).max(0.0);
    let glow = 0.6 * cos_sun.powi(32) + if cos_sun > 0.9995 { 30.0 } else { 0.0 };
    let c = c + glow * Vec3::new(1.0, 0.95, 0.85);
    [c.x, c.y, c.z]
}

/// The world direction (z up) of texel `(x, y)` of cube face `face` (+X, −X, +Y, −Y, +Z, −Z)
/// of size `n`. Bevy samples cube maps with z negated (they are left-handed), so the face's
/// direction has its z flipped here.
pub fn texel_direction(face: usize, x: usize, y: usize, n: usize) -> Vec3 {
    let s = 2.0 * (x as f32 + 0.5) / n as f32 - 1.0;
    let t = 2.0 * (y as f32 + 0.5) / n as f32 - 1.0;
    let cube = match face {
        0 => Vec3::new(1.0, -t, -s),
        1 => Vec3::new(-1.0, -t, s),
        2 => Vec3::new(s, 1.0, t),
        3 => Vec3::new(s, -1.0, -t),
        4 => Vec3::new(s, -t, 1.0),
        _ => Vec3::new(-s, -t, -1.0),
    };
    Vec3::new(cube.x, cube.y, -cube.z).normalize()
}

/// The sky as a cube map of `n`² texels per face (a power of two) with its full mip chain,
/// RGBA 16-bit float, faces in wgpu's layer order with each face's mips together.
pub fn sky_cubemap(n: usize, sun: Vec3, mips: bool) -> Image {
    assert!(
        n.is_power_of_two(),
        "cube map size {n} is not a power of two"
    );
    let sun = sun.normalize();
    let levels = if mips {
        n.trailing_zeros() as usize + 1
    } else {
        1
    };
    let mut bytes = Vec::new();
    for face in 0..6 {
        let mut level: Vec<[f32; 4]> = (0..n * n)
            .map(|i| {
                let [r, g, b] = sky_radiance(texel_direction(face, i % n, i / n, n), sun);
                [r, g, b, 1.0]
            })
            .collect();
        let mut size = n;
        for l in 0..levels {
            if l > 0 {
                level = downsample(&level, size);
                size /= 2;
            }
            for texel in &level {
                for c in texel {
                    bytes.extend(half::f16::from_f32(*c).to_le_bytes());
                }
            }
        }
    }
    let mut image = Image::new_uninit(
        Extent3d {
            width: n as u32,
            height: n as u32,
            depth_or_array_layers: 6,
        },
        TextureDimension::D2,
        TextureFormat::Rgba16Float,
        RenderAssetUsages::RENDER_WORLD,
    );
    image.data = Some(bytes);
    image.texture_descriptor.mip_level_count = levels as u32;
    image.texture_view_descriptor = Some(TextureViewDescriptor {
        dimension: Some(TextureViewDimension::Cube),
        ..Default::default()
    });
    image
}

/// Halves a `size`² level by averaging 2 × 2 texels.
fn downsample(level: &[[f32; 4]], size: usize) -> Vec<[f32; 4]> {
    let half = size / 2;
    (0..half * half)
        .map(|i| {
            let (x, y) = (2 * (i % half), 2 * (i / half));
            let mut sum = [0.0f32; 4];
            for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                let t = level[(y + dy) * size + x + dx];
                for c in 0..4 {
                    sum[c] += 0.25 * t[c];
                }
            }
            sum
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn faces_point_where_bevy_samples_them() {
        // The face centres: +X, −X, +Y, −Y, then ±Z flipped (bevy negates z when sampling).
        let centre = |f| texel_direction(f, 4, 4, 8) * 1.0;
        let expect = [Vec3::X, -Vec3::X, Vec3::Y, -Vec3::Y, -Vec3::Z, Vec3::Z];
        for (f, e) in expect.iter().enumerate() {
            assert!(centre(f).dot(*e) > 0.98, "face {f}: {}", centre(f));
        }
        // Each face's texels are unit directions spanning its 90° cone.
        for (f, e) in expect.iter().enumerate() {
            for (x, y) in [(0, 0), (7, 0), (0, 7), (7, 7)] {
                let d = texel_direction(f, x, y, 8);
                assert!((d.length() - 1.0).abs() < 1e-6);
                assert!(d.dot(*e) > 0.5 && d.dot(*e) < 0.7);
            }
        }
    }

    #[test]
    fn the_sky_is_blue_above_the_ground_grey_below_and_the_sun_bright() {
        let sun = Vec3::new(-0.5, -0.6, 0.62).normalize();
        let [r, g, b] = sky_radiance(Vec3::Z, sun);
        assert!(b > g && g > r, "zenith {r} {g} {b}");
        let [r, g, b] = sky_radiance(-Vec3::Z, sun);
        assert!(r > b && (r - g).abs() < 0.05, "ground {r} {g} {b}");
        assert!(sky_radiance(sun, sun)[0] > 20.0);
    }

    #[test]
    fn the_cube_map_has_every_mip_of_every_face() {
        let img = sky_cubemap(16, Vec3::Z, true);
        // 6 faces × (256 + 64 + 16 + 4 + 1) texels × 8 bytes.
        assert_eq!(img.data.as_ref().unwrap().len(), 6 * 341 * 8);
        assert_eq!(img.texture_descriptor.mip_level_count, 5);
        let flat = sky_cubemap(16, Vec3::Z, false);
        assert_eq!(flat.data.as_ref().unwrap().len(), 6 * 256 * 8);
        // The last mip of the top face (index 5: world +z) is the mean of its sky.
        let bytes = img.data.as_ref().unwrap();
        let last = 5 * 341 * 8 + 340 * 8;
        let blue = half::f16::from_le_bytes([bytes[last + 4], bytes[last + 5]]).to_f32();
        let red = half::f16::from_le_bytes([bytes[last], bytes[last + 1]]).to_f32();
        assert!(blue > red, "{red} {blue}");
    }
}
