//! `nervi view … --screenshot`: the playground renders under Xvfb with the software Vulkan
//! driver (llvmpipe), and the picture shows the expected colour coding. `.ci/run` installs
//! xvfb, mesa-vulkan-drivers and imagemagick (`convert` decodes the PNG here).

#![cfg(feature = "viewer")]

mod common;
use common::decode_png;
use std::path::{Path, PathBuf};
use std::process::Command;

const SIZE: (usize, usize) = (1024, 640);
/// The side panel is about 330 px wide: only pixels right of this are the viewport.
const VIEWPORT_LEFT: usize = 380;

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("nervi-view-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

fn asset(rel: &str) -> String {
    common::root().join(rel).display().to_string()
}

/// Runs `nervi view SCENE --screenshot PNG` under `xvfb-run` and returns the RGB pixels.
fn screenshot(scene: &str, png: &Path, extra: &[&str]) -> Vec<[u8; 3]> {
    view(scene, png, extra).0
}

/// [`screenshot`], and what the command printed.
fn view(scene: &str, png: &Path, extra: &[&str]) -> (Vec<[u8; 3]>, String) {
    let size = format!("{}x{}", SIZE.0, SIZE.1);
    let mut args = vec![
        "-a".to_string(),
        "-s".into(),
        format!("-screen 0 {}x{}x24", SIZE.0, SIZE.1),
        env!("CARGO_BIN_EXE_nervi").into(),
        "view".into(),
        scene.into(),
        "--screenshot".into(),
        png.display().to_string(),
        "--size".into(),
        size,
    ];
    args.extend(extra.iter().map(|s| s.to_string()));
    let out = Command::new("xvfb-run")
        .args(&args)
        // llvmpipe: the software Vulkan driver of mesa-vulkan-drivers.
        .env("WGPU_BACKEND", "vulkan")
        .output()
        .expect("xvfb-run is missing: install xvfb (see .ci/run)");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "nervi view failed: {stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    (
        decode(png),
        String::from_utf8_lossy(&out.stdout).into_owned(),
    )
}

/// The screenshot's pixels, checked to be the size asked for.
fn decode(png: &Path) -> Vec<[u8; 3]> {
    let (w, h, px) = decode_png(png);
    assert_eq!((w, h), SIZE, "screenshot size");
    px
}

/// Pixels of the 3D viewport (right of the panel).
fn viewport(pixels: &[[u8; 3]]) -> Vec<[u8; 3]> {
    pixels
        .chunks(SIZE.0)
        .flat_map(|row| row[VIEWPORT_LEFT..].iter().copied())
        .collect()
}

fn share(pixels: &[[u8; 3]], pred: impl Fn([i32; 3]) -> bool) -> f64 {
    let n = pixels
        .iter()
        .filter(|p| pred([p[0] as i32, p[1] as i32, p[2] as i32]))
        .count();
    n as f64 / pixels.len() as f64
}

fn reddish(p: [i32; 3]) -> bool {
    p[0] > 120 && p[0] - p[1] > 50 && p[0] - p[2] > 50
}

fn bluish(p: [i32; 3]) -> bool {
    p[2] > 120 && p[2] - p[0] > 60 && p[2] - p[1] > 30
}

fn assert_not_blank(pixels: &[[u8; 3]]) {
    let background = pixels[pixels.len() - 1];
    let other = share(pixels, |p| {
        (0..3).any(|k| (p[k] - background[k] as i32).abs() > 24)
    });
    assert!(
        other > 0.15,
        "only {:.1} % of the viewport differs from the background",
        100.0 * other
    );
}

#[test]
fn dome_view_shows_planarity_colouring() {
    let png = tmp("dome.png");
    let pixels = screenshot(&asset("assets/scenes/dome.toml"), &png, &["--frames", "12"]);
    let vp = viewport(&pixels);
    assert_not_blank(&vp);
    let red = share(&vp, reddish);
    let blue = share(&vp, bluish);
    assert!(
        red > 0.01,
        "noisy dome faces should show planarity error in red: {:.2} %",
        100.0 * red
    );
    assert!(
        blue < 0.001,
        "no forces without equilibrium, yet {:.2} % blue",
        100.0 * blue
    );
}

#[test]
fn equilibrium_view_shows_force_colouring() {
    // Form-found hypar: it carries load as arches (compression) one way and cables (tension)
    // the other; planarity whitens the faces so the beams' colours stand out.
    let scene = tmp("hypar_eq.toml");
    std::fs::write(
        &scene,
        format!(
            "[mesh]\nfile = \"{}\"\n[supports]\nboundary = \"fixed\"\n[loads]\n\
             self_weight_kn_per_m = 0.5\narea_kn_per_m2 = 1.5\n[constraints]\n\
             equilibrium = 1.0\nplanarity = 1.0\nfairness = 0.01\ncloseness = 0.01\n",
            asset("assets/meshes/hypar_16x16.obj").replace('\\', "/")
        ),
    )
    .unwrap();
    let png = tmp("hypar_eq.png");
    let pixels = screenshot(
        &scene.display().to_string(),
        &png,
        &["--frames", "20", "--play"],
    );
    let vp = viewport(&pixels);
    assert_not_blank(&vp);
    let blue = share(&vp, bluish);
    let red = share(&vp, reddish);
    assert!(
        blue > 0.002,
        "tension members should be blue: {:.3} %",
        100.0 * blue
    );
    assert!(
        red > 0.002,
        "compression members should be red: {:.3} %",
        100.0 * red
    );
}

/// Dark and bright stripe pixels of the zebra view (grey, below 110 or above 200) and the
/// number of switches between stripes along the viewport's rows: many where the reflection
/// lines break up, few where they run on. Runs under 6 pixels (the members drawn over the
/// faces, anti-aliasing) are not stripes.
fn zebra_stripes(pixels: &[[u8; 3]]) -> (f64, f64, usize) {
    let class = |p: [u8; 3]| {
        let (lo, hi) = (p.iter().min().unwrap(), p.iter().max().unwrap());
        if hi - lo > 12 {
            None
        } else if *hi < 110 {
            Some(false)
        } else if *lo > 200 {
            Some(true)
        } else {
            None
        }
    };
    let vp = viewport(pixels);
    let dark = share(&vp, |p| {
        class([p[0] as u8, p[1] as u8, p[2] as u8]) == Some(false)
    });
    let bright = share(&vp, |p| {
        class([p[0] as u8, p[1] as u8, p[2] as u8]) == Some(true)
    });
    let mut switches = 0;
    for row in vp.chunks(SIZE.0 - VIEWPORT_LEFT) {
        let mut runs: Vec<(Option<bool>, usize)> = Vec::new();
        for &p in row {
            let c = class(p);
            match runs.last_mut() {
                Some((last, n)) if *last == c => *n += 1,
                _ => runs.push((c, 1)),
            }
        }
        let stripes: Vec<bool> = runs
            .iter()
            .filter_map(|&(c, n)| c.filter(|_| n >= 6))
            .collect();
        switches += stripes.windows(2).filter(|w| w[0] != w[1]).count();
    }
    (dark, bright, switches)
}

/// The zebra view of the bumpy saddle: reflection lines in black and white instead of the
/// planarity colours, broken up into many short pieces on the bumps, and running on in far
/// fewer after the total-absolute-curvature target has smoothed the skin.
#[test]
fn zebra_view_shows_the_skin_getting_smoother() {
    let scene = asset("assets/scenes/smooth_saddle.toml");
    let before = screenshot(
        &scene,
        &tmp("zebra_before.png"),
        &["--zebra", "--frames", "12"],
    );
    let after = screenshot(
        &scene,
        &tmp("zebra_after.png"),
        &["--zebra", "--play", "--frames", "60"],
    );
    let (dark, bright, rough) = zebra_stripes(&before);
    let (_, _, smooth) = zebra_stripes(&after);
    eprintln!("zebra: {dark:.3} dark, {bright:.3} bright; stripe breaks {rough} → {smooth}");
    assert!(
        dark > 0.05 && bright > 0.05,
        "stripes: {dark:.3} dark, {bright:.3} bright"
    );
    assert!(
        share(&viewport(&before), reddish) < 0.001,
        "planarity colours under the zebra"
    );
    assert!(
        smooth * 2 < rough,
        "stripe breaks: {rough} on the bumpy skin, {smooth} after smoothing"
    );
}

#[test]
fn view_reports_bad_scene_in_one_line() {
    let out = Command::new(env!("CARGO_BIN_EXE_nervi"))
        .args(["view", "does/not/exist.toml", "--screenshot", "x.png"])
        .output()
        .expect("run nervi");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.starts_with("nervi: error: ") && err.contains("exist.toml"),
        "{err}"
    );
}

/// The walkthrough's screenshot (`--walk START`) and its frame-statistics JSON line.
fn walk(scene: &str, start: &str, extra: &[&str]) -> (Vec<[u8; 3]>, serde_json::Value) {
    let png = tmp(&format!("walk_{scene}_{start}_{}.png", extra.join("")));
    let mut args = vec!["--walk", start, "--frames", "6"];
    args.extend(extra);
    let (pixels, stdout) = view(&asset(&format!("assets/scenes/{scene}.toml")), &png, &args);
    let json = stdout
        .lines()
        .find_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .unwrap_or_else(|| panic!("no JSON line in {stdout}"));
    (pixels, json)
}

/// The rows `rows` (fractions of the height) right of the heads-up display.
fn band(pixels: &[[u8; 3]], rows: std::ops::Range<f64>) -> Vec<[u8; 3]> {
    let (r0, r1) = (
        (rows.start * SIZE.1 as f64) as usize,
        (rows.end * SIZE.1 as f64) as usize,
    );
    pixels
        .chunks(SIZE.0)
        .skip(r0)
        .take(r1 - r0)
        .flat_map(|row| row[VIEWPORT_LEFT..].iter().copied())
        .collect()
}

/// Sky, and the sky through or reflected in glass: clearly blue.
fn sky(p: [i32; 3]) -> bool {
    p[2] > 150 && p[2] - p[0] > 25
}

/// Steel members and node caps: dark and grey.
fn steel(p: [i32; 3]) -> bool {
    p.iter().all(|&c| c < 115) && (p[0] - p[2]).abs() < 30
}

/// The paving and the concrete plinths: mid grey, hardly blue.
fn grey(p: [i32; 3]) -> bool {
    p[0] > 100 && p[0] < 215 && (p[0] - p[1]).abs() < 14 && (p[2] - p[0]) < 14
}

fn shares(pixels: &[[u8; 3]]) -> (f64, f64, f64) {
    (
        share(pixels, sky),
        share(pixels, steel),
        share(pixels, grey),
    )
}

#[test]
fn walkthrough_inside_shows_the_roof_grid_over_the_floor() {
    for scene in ["l_shape", "dome_equilibrium"] {
        let (px, json) = walk(scene, "inside", &[]);
        // Looking up at the roof: glass and sky with the steel grid across it.
        let (sky_top, steel_top, _) = shares(&band(&px, 0.0..0.4));
        // At the feet: the floor.
        let (_, _, floor) = shares(&band(&px, 0.9..1.0));
        println!("{scene} inside: top sky {sky_top:.3} steel {steel_top:.3}, floor {floor:.3}");
        assert!(sky_top > 0.5, "{scene}: roof and sky {sky_top:.3}");
        assert!(
            steel_top > 0.008,
            "{scene}: members overhead {steel_top:.3}"
        );
        assert!(floor > 0.6, "{scene}: floor {floor:.3}");
        // On llvmpipe the automatic quality is the low one, and the frames were timed.
        assert_eq!(json["quality"], "low", "{json}");
        assert!(
            json["adapter"].as_str().unwrap().contains("llvmpipe"),
            "{json}"
        );
        assert!(json["frames"].as_u64().unwrap() >= 1, "{json}");
        assert!(json["median_frame_ms"].as_f64().unwrap() > 0.0, "{json}");
    }
}

#[test]
fn walkthrough_outside_stands_on_the_floor_facing_the_structure() {
    for scene in ["l_shape", "dome_equilibrium"] {
        let (px, _) = walk(scene, "outside", &[]);
        let (sky_top, _, _) = shares(&band(&px, 0.0..0.25));
        let (_, steel_mid, grey_mid) = shares(&band(&px, 0.45..0.7));
        let (_, _, floor) = shares(&band(&px, 0.85..1.0));
        println!(
            "{scene} outside: sky {sky_top:.3}, middle steel {steel_mid:.3} grey {grey_mid:.3}, floor {floor:.3}"
        );
        assert!(sky_top > 0.9, "{scene}: sky above {sky_top:.3}");
        assert!(floor > 0.9, "{scene}: floor below {floor:.3}");
        // At eye height: plinths and members in front of the horizon.
        assert!(
            steel_mid > 0.005 && grey_mid > 0.2,
            "{scene}: {steel_mid:.3} {grey_mid:.3}"
        );
    }
}

#[test]
fn walkthrough_zebra_and_high_quality_views() {
    // The zebra glass in the presentation orbit: black and white stripes, panel by panel.
    let (px, json) = walk("dome_equilibrium", "orbit", &["--zebra"]);
    let vp = band(&px, 0.3..0.9);
    let black = share(&vp, |p| p.iter().all(|&c| c < 70));
    let white = share(&vp, |p| p.iter().all(|&c| c > 225));
    println!("zebra: black {black:.3} white {white:.3}");
    assert!(black > 0.03 && white > 0.03, "{black:.3} {white:.3}");
    assert_eq!(json["walk"], "orbit");
    // High quality (transmission, MSAA, 4096² shadows) renders on llvmpipe too, if slowly.
    let (px, json) = walk("l_shape", "outside", &["--quality", "high"]);
    assert_eq!(json["quality"], "high", "{json}");
    let (sky_top, _, _) = shares(&band(&px, 0.0..0.25));
    let (_, _, floor) = shares(&band(&px, 0.85..1.0));
    assert!(sky_top > 0.9 && floor > 0.9, "{sky_top:.3} {floor:.3}");
}

#[test]
fn walkthrough_refuses_playground_flags_and_bad_scenes() {
    let run = |args: &[&str]| {
        let out = Command::new(env!("CARGO_BIN_EXE_nervi"))
            .args(args)
            .output()
            .expect("run nervi");
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    let l_shape = asset("assets/scenes/l_shape.toml");
    let (code, err) = run(&["view", &l_shape, "--walk", "--remesh", "1.0"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("--walk") && err.contains("--remesh"), "{err}");
    let (code, err) = run(&["view", &l_shape, "--walk", "sideways"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("sideways") && err.contains("outside"), "{err}");
    let (code, err) = run(&["view", &l_shape, "--quality", "high"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("--walk"), "{err}");
    let (code, err) = run(&["view", "does/not/exist.toml", "--walk"]);
    assert_eq!(code, Some(1), "{err}");
    assert!(
        err.starts_with("nervi: error: ") && err.contains("exist.toml"),
        "{err}"
    );
}

/// A screenshot that cannot be written is an error, not a silent success (the error used to
/// be read from the app's world after `App::run`, which leaves an empty app behind).
#[test]
fn an_unwritable_screenshot_is_an_error() {
    let size = format!("{}x{}", SIZE.0, SIZE.1);
    let out = Command::new("xvfb-run")
        .args(["-a", "-s", &format!("-screen 0 {}x{}x24", SIZE.0, SIZE.1)])
        .arg(env!("CARGO_BIN_EXE_nervi"))
        .args([
            "view",
            &asset("assets/scenes/dome.toml"),
            "--frames",
            "3",
            "--size",
            &size,
        ])
        .args(["--screenshot", "/nonexistent-dir/shot.png"])
        .env("WGPU_BACKEND", "vulkan")
        .output()
        .expect("xvfb-run is missing: install xvfb (see .ci/run)");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("/nonexistent-dir/shot.png: cannot write the screenshot"),
        "{err}"
    );
}
