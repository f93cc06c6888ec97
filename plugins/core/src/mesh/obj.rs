//! Wavefront OBJ reading and writing (positions and polygonal faces only).

use std::fmt::Write as _;
use std::path::Path;

use super::{DVec3, MeshData, MeshError, PolyMesh};

#[derive(Debug, thiserror::Error)]
pub enum ObjError {
    #[error("{file}: cannot read: {source}")]
    Io {
        file: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{file}: cannot write: {source}")]
    Write {
        file: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{file}:{line}: {message}")]
    Parse {
        file: String,
        line: usize,
        message: String,
    },
    #[error("{file}: {source}")]
    Mesh {
        file: String,
        #[source]
        source: MeshError,
    },
}

/// A positive index is checked once the vertex count is known (forward references are
/// legal OBJ); relative ones resolve immediately against the vertices seen so far.
struct PendingFace {
    line: usize,
    indices: Vec<usize>,
}

/// Parses OBJ text; `file` names the source in error messages.
///
/// Reads `v` and `f` lines (`i`, `i/t`, `i/t/n`, `i//n`, negative indices, any polygon
/// size); everything else (`vt`, `vn`, `g`, `o`, `s`, `usemtl`, unknown keywords) is ignored.
pub fn parse_obj(text: &str, file: &str) -> Result<MeshData, ObjError> {
    let parse_err = |line: usize, message: String| ObjError::Parse {
        file: file.to_owned(),
        line,
        message,
    };
    let mut positions = Vec::new();
    let mut faces: Vec<PendingFace> = Vec::new();
    let mut n_lines = 0;
    for (i, raw) in text.lines().enumerate() {
        let line = i + 1;
        n_lines = line;
        let content = raw.split('#').next().unwrap_or("");
        let mut tokens = content.split_whitespace();
        match tokens.next() {
            Some("v") => {
                let p = parse_vertex(tokens).map_err(|m| parse_err(line, m))?;
                positions.push(p);
            }
            Some("f") => {
                let indices = tokens
                    .map(|t| parse_index(t, positions.len()))
                    .collect::<Result<Vec<_>, _>>()
                    .map_err(|m| parse_err(line, m))?;
                if indices.len() < 3 {
                    let message = format!(
                        "face has {} vertices; a face needs at least 3",
                        indices.len()
                    );
                    return Err(parse_err(line, message));
                }
                faces.push(PendingFace { line, indices });
            }
            _ => {}
        }
    }
    if faces.is_empty() {
        return Err(parse_err(n_lines.max(1), "file has no faces".to_owned()));
    }
    let n = positions.len();
    for face in &faces {
        if let Some(&i) = face.indices.iter().find(|&&i| i >= n) {
            let message = format!(
                "vertex index {} is out of range: the file defines {n} vertices",
                i + 1
            );
            return Err(parse_err(face.line, message));
        }
    }
    let faces: Vec<Vec<usize>> = faces.into_iter().map(|f| f.indices).collect();
    MeshData::new(positions, &faces).map_err(|source| ObjError::Mesh {
        file: file.to_owned(),
        source,
    })
}

/// `x y z`, then anything (`w`, vertex colours) ignored.
fn parse_vertex<'a>(mut tokens: impl Iterator<Item = &'a str>) -> Result<DVec3, String> {
    let mut xyz = [0.0; 3];
    for (k, c) in xyz.iter_mut().enumerate() {
        let t = tokens
            .next()
            .ok_or_else(|| format!("vertex needs 3 coordinates, got {k}"))?;
        *c = t
            .parse::<f64>()
            .map_err(|_| format!("non-numeric coordinate '{t}'"))?;
        if !c.is_finite() {
            return Err(format!("non-finite coordinate '{t}'"));
        }
    }
    Ok(DVec3::from(xyz))
}

/// The vertex part of `i`, `i/t`, `i/t/n` or `i//n`, as a 0-based index.
fn parse_index(token: &str, n_so_far: usize) -> Result<usize, String> {
    let head = token.split('/').next().unwrap_or("");
    let i: i64 = head
        .parse()
        .map_err(|_| format!("invalid vertex index '{token}'"))?;
    match i {
        0 => Err("vertex index 0 (OBJ indices start at 1)".to_owned()),
        i if i > 0 => Ok(i as usize - 1),
        i => {
            let back = i.unsigned_abs() as usize;
            n_so_far.checked_sub(back).ok_or_else(|| {
                format!(
                    "relative vertex index {i} is out of range: {n_so_far} vertices defined so far"
                )
            })
        }
    }
}

pub fn read_obj(path: &Path) -> Result<MeshData, ObjError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| ObjError::Io {
        file: file.clone(),
        source,
    })?;
    parse_obj(&text, &file)
}

/// `v x y z` lines with shortest round-tripping f64 text, then 1-based `f` lines.
pub fn format_obj(mesh: &PolyMesh, positions: &[DVec3]) -> String {
    let mut s = String::with_capacity(40 * positions.len() + 20 * mesh.n_faces());
    let _ = writeln!(
        s,
        "# Nervi mesh: {} vertices, {} faces",
        positions.len(),
        mesh.n_faces()
    );
    for p in positions {
        let _ = writeln!(s, "v {} {} {}", p.x, p.y, p.z);
    }
    for face in mesh.faces() {
        s.push('f');
        for &v in face {
            let _ = write!(s, " {}", v + 1);
        }
        s.push('\n');
    }
    s
}

pub fn write_obj(path: &Path, mesh: &PolyMesh, positions: &[DVec3]) -> Result<(), ObjError> {
    std::fs::write(path, format_obj(mesh, positions)).map_err(|source| ObjError::Write {
        file: path.display().to_string(),
        source,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse_error(text: &str) -> (usize, String) {
        match parse_obj(text, "t.obj") {
            Err(ObjError::Parse {
                file,
                line,
                message,
            }) => {
                assert_eq!(file, "t.obj");
                (line, message)
            }
            other => panic!("expected a parse error, got {other:?}"),
        }
    }

    const SQUARE: &str = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n";

    #[test]
    fn parses_all_face_token_forms() {
        let text = "# header\n\
            mtllib m.mtl\no thing\ng group\ns 1\nusemtl steel\n\
            v 0 0 0   # trailing comment\n\
            v 1 0 0 1.0\n\
            v 1 1 0 0.5 0.5 0.5\n\
            \n\
            v 0 1 0\n\
            v 2 0.5 0\n\
            vt 0 0\nvn 0 0 1\nvp 0.5\nl 1 2\ncstype bezier\n\
            f 1/1/1 2/1/1 3//1 4/1\n\
            f -4 5 -3\n";
        let d = parse_obj(text, "t.obj").unwrap();
        assert_eq!(d.positions.len(), 5);
        assert_eq!(d.positions[4], DVec3::new(2.0, 0.5, 0.0));
        assert_eq!(d.mesh.n_faces(), 2);
        assert_eq!(d.mesh.face(0), &[0, 1, 2, 3]);
        // -4 and -3 with 5 vertices defined: vertices 2 and 3 (1-based).
        assert_eq!(d.mesh.face(1), &[1, 4, 2]);
        assert_eq!(d.total_area(), 1.5);
    }

    #[test]
    fn crlf_and_forward_references() {
        let text = "f 1 2 3\r\nv 0 0 0\r\nv 1 0 0\r\nv 0 1 0\r\n";
        let d = parse_obj(text, "t.obj").unwrap();
        assert_eq!(d.mesh.face(0), &[0, 1, 2]);
        assert_eq!(d.positions[2], DVec3::Y);
    }

    #[test]
    fn non_numeric_coordinate() {
        let (line, msg) = parse_error("v 0 0 0\nv 1 x 0\n");
        assert_eq!(line, 2);
        assert!(msg.contains("non-numeric coordinate 'x'"), "{msg}");
    }

    #[test]
    fn too_few_coordinates() {
        let (line, msg) = parse_error("# c\nv 1 2\n");
        assert_eq!(line, 2);
        assert!(msg.contains("3 coordinates, got 2"), "{msg}");
    }

    #[test]
    fn non_finite_coordinate() {
        for bad in ["nan", "inf", "-infinity"] {
            let (line, msg) = parse_error(&format!("v 0 0 0\nv 0 {bad} 0\n"));
            assert_eq!(line, 2);
            assert!(msg.contains("non-finite coordinate"), "{msg}");
        }
    }

    #[test]
    fn index_zero() {
        let (line, msg) = parse_error(&format!("{SQUARE}f 0 1 2\n"));
        assert_eq!(line, 5);
        assert!(msg.contains("index 0"), "{msg}");
    }

    #[test]
    fn index_not_a_number() {
        let (line, msg) = parse_error(&format!("{SQUARE}f 1 two 3\n"));
        assert_eq!(line, 5);
        assert!(msg.contains("'two'"), "{msg}");
    }

    #[test]
    fn index_out_of_range() {
        let (line, msg) = parse_error(&format!("{SQUARE}f 1 2 7\nv 5 5 5\n"));
        assert_eq!(line, 5);
        assert!(
            msg.contains("index 7") && msg.contains("defines 5 vertices"),
            "{msg}"
        );
        let (line, msg) = parse_error(&format!("{SQUARE}f 1 2 -5\n"));
        assert_eq!(line, 5);
        assert!(
            msg.contains("-5") && msg.contains("4 vertices defined so far"),
            "{msg}"
        );
    }

    #[test]
    fn face_too_small() {
        let (line, msg) = parse_error(&format!("{SQUARE}f 1 2 3\nf 1 2\n"));
        assert_eq!(line, 6);
        assert!(msg.contains("face has 2 vertices"), "{msg}");
    }

    #[test]
    fn no_faces() {
        let (line, msg) = parse_error(SQUARE);
        assert_eq!(line, 4);
        assert!(msg.contains("no faces"), "{msg}");
        assert_eq!(parse_error("").0, 1);
    }

    #[test]
    fn topology_errors_come_back_as_mesh_errors() {
        let text = format!("{SQUARE}f 1 2 3\nf 2 3 4\n");
        match parse_obj(&text, "t.obj") {
            Err(ObjError::Mesh { file, source }) => {
                assert_eq!(file, "t.obj");
                assert_eq!(source, MeshError::InconsistentOrientation { a: 1, b: 2 });
            }
            other => panic!("{other:?}"),
        }
        let e = parse_obj(&format!("{SQUARE}v 9 9 9\nf 1 2 3 4\n"), "t.obj").unwrap_err();
        assert_eq!(e.to_string(), "t.obj: vertex 4 is not used by any face");
    }

    #[test]
    fn error_display_names_file_and_line() {
        let e = parse_obj("v 1 2\n", "dome.obj").unwrap_err();
        assert_eq!(
            e.to_string(),
            "dome.obj:1: vertex needs 3 coordinates, got 2"
        );
    }

    #[test]
    fn round_trip_is_bit_exact() {
        let awkward = [
            0.1,
            -0.0,
            1.0 / 3.0,
            std::f64::consts::PI * 1e-300,
            1.7976931348623157e308,
            5e-324,
            -123456.789e17,
        ];
        let positions: Vec<DVec3> = (0..5)
            .map(|k| {
                let a = |j: usize| awkward[(3 * k + j) % awkward.len()];
                DVec3::new(a(0), a(1), a(2))
            })
            .collect();
        let faces = vec![vec![0, 1, 2, 3], vec![1, 4, 2]];
        let d = MeshData::new(positions, &faces).unwrap();
        let text = format_obj(&d.mesh, &d.positions);
        let back = parse_obj(&text, "rt.obj").unwrap();
        assert_eq!(back.mesh, d.mesh);
        for (a, b) in d.positions.iter().zip(&back.positions) {
            for k in 0..3 {
                assert_eq!(a[k].to_bits(), b[k].to_bits());
            }
        }
    }

    #[test]
    fn file_round_trip_and_io_error() {
        let dir = std::env::temp_dir().join(format!("nervi-obj-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("square.obj");
        let d = parse_obj(&format!("{SQUARE}f 1 2 3 4\n"), "s").unwrap();
        write_obj(&path, &d.mesh, &d.positions).unwrap();
        let back = read_obj(&path).unwrap();
        assert_eq!(back.positions, d.positions);
        assert_eq!(back.mesh, d.mesh);
        std::fs::remove_dir_all(&dir).unwrap();
        let missing = dir.join("missing.obj");
        match read_obj(&missing) {
            Err(ObjError::Io { file, source }) => {
                assert_eq!(file, missing.display().to_string());
                assert_eq!(source.kind(), std::io::ErrorKind::NotFound);
            }
            other => panic!("{other:?}"),
        }
        let unwritable = dir.join("no-such-dir").join("out.obj");
        let err = write_obj(&unwritable, &d.mesh, &d.positions).unwrap_err();
        assert!(matches!(err, ObjError::Write { .. }), "{err:?}");
        assert!(err.to_string().contains("cannot write"), "{err}");
    }
}
