//! Helpers shared by the end-to-end tests of the `nervi` command.
#![allow(dead_code)] // each test binary uses its own subset

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The package root, read when the test runs: `cargo test` sets `CARGO_MANIFEST_DIR`, and a
/// test binary built in another checkout that shares the target directory (cargo reuses it)
/// would otherwise look for the assets where that checkout was.
pub fn root() -> PathBuf {
    std::env::var_os("CARGO_MANIFEST_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")))
}

/// Runs `nervi ARGS` in the package root.
pub fn nervi(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_nervi"))
        .args(args)
        .current_dir(root())
        .output()
        .expect("run nervi")
}

/// A path in this test process's own temporary folder.
pub fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("nervi-tests-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

pub fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

pub fn assert_success(out: &Output) {
    assert!(
        out.status.success(),
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// A successful run's stdout as JSON lines (the benches print one object per line).
pub fn json_lines(out: &Output) -> Vec<serde_json::Value> {
    assert_success(out);
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

/// The failure is one line on stderr, no panic, exit status 1.
pub fn assert_one_line_error(out: &Output, needle: &str) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "stderr: {err}");
    assert!(err.starts_with("nervi: error: "), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(err.contains(needle), "expected `{needle}` in: {err}");
    assert!(!err.contains("panicked"), "{err}");
}

/// A bundled OBJ's text: `header` as comment lines, then the mesh.
pub fn obj_text(header: &str, d: &nervi_core::mesh::MeshData) -> String {
    let mut s: String = header.lines().map(|l| format!("# {l}\n")).collect();
    s.push_str(&nervi_core::mesh::format_obj(&d.mesh, &d.positions));
    s
}

/// Each bundled file (path from the package root, text) equals what its generator writes;
/// with `NERVI_WRITE_MESHES=1` the files are rewritten first.
pub fn check_bundled(files: Vec<(&str, String)>) {
    let root = root();
    let write = std::env::var_os("NERVI_WRITE_MESHES").is_some();
    for (path, text) in files {
        let file = root.join(path);
        if write {
            std::fs::write(&file, &text).unwrap();
        }
        let committed = std::fs::read_to_string(&file).unwrap_or_default();
        assert!(
            committed == text,
            "{path} differs from its generator (NERVI_WRITE_MESHES=1)"
        );
    }
}

/// PNG → (width, height, RGB pixels) via ImageMagick's binary PPM.
pub fn decode_png(png: &Path) -> (usize, usize, Vec<[u8; 3]>) {
    let out = Command::new("convert")
        .arg(png)
        .args(["-depth", "8", "ppm:-"])
        .output()
        .expect("convert is missing: install imagemagick (see .ci/run)");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let data = out.stdout;
    // Header: "P6\n<w> <h>\n255\n".
    let mut fields = Vec::new();
    let mut i = 0;
    while fields.len() < 4 {
        while data[i].is_ascii_whitespace() {
            i += 1;
        }
        let start = i;
        while !data[i].is_ascii_whitespace() {
            i += 1;
        }
        fields.push(String::from_utf8_lossy(&data[start..i]).into_owned());
    }
    assert_eq!(fields[0], "P6");
    let (w, h): (usize, usize) = (fields[1].parse().unwrap(), fields[2].parse().unwrap());
    let px = data[i + 1..]
        .chunks_exact(3)
        .map(|c| [c[0], c[1], c[2]])
        .collect();
    (w, h, px)
}
