//! Unit tests of the cleanup passes, with shared helpers for planar test meshes.

mod boundary;
mod parity;
mod split_merge;

use std::f64::consts::PI;

use glam::DVec3;
use nervi_core::mesh::primitives::quad_grid;
use nervi_core::mesh::{MeshData, angle_between};

use super::polygon::directed_edges;
use super::{
    Inserted, absorb_boundary_triangles, collapse_odd_boundary_edges, quadrangulate, repair_parity,
};

fn up(n: usize) -> Vec<DVec3> {
    vec![DVec3::Z; n]
}

fn xy(p: &[[f64; 2]]) -> Vec<DVec3> {
    p.iter().map(|&[x, y]| DVec3::new(x, y, 0.0)).collect()
}

/// Regular hexagon of circumradius 1 (side 1), vertex k at angle k·60°.
fn hexagon() -> Vec<DVec3> {
    (0..6)
        .map(|k| {
            let t = k as f64 * PI / 3.0;
            DVec3::new(t.cos(), t.sin(), 0.0)
        })
        .collect()
}

/// Signed area of a planar face in z = 0 (shoelace).
fn area(p: &[DVec3], face: &[usize]) -> f64 {
    directed_edges(face)
        .map(|(a, b)| p[a].truncate().perp_dot(p[b].truncate()))
        .sum::<f64>()
        / 2.0
}

/// Corner angles of `face` in degrees, as the metrics measure them.
fn corner_angles_deg(p: &[DVec3], face: &[usize]) -> impl Iterator<Item = f64> {
    let n = face.len();
    (0..n).map(move |k| {
        let x = p[face[(k + n - 1) % n]] - p[face[k]];
        let y = p[face[(k + 1) % n]] - p[face[k]];
        angle_between(x, y).to_degrees()
    })
}

fn min_angle_deg(p: &[DVec3], face: &[usize]) -> f64 {
    corner_angles_deg(p, face).fold(180.0, f64::min)
}

/// Each directed edge at most once.
fn assert_directed_manifold(faces: &[Vec<usize>]) {
    let mut edges: Vec<(usize, usize)> = faces.iter().flat_map(|f| directed_edges(f)).collect();
    let n = edges.len();
    edges.sort_unstable();
    edges.dedup();
    assert_eq!(edges.len(), n, "a directed edge appears twice");
}

/// `face` up to rotation (orientation kept).
fn canonical(face: &[usize]) -> Vec<usize> {
    let k = (0..face.len()).min_by_key(|&k| face[k]).unwrap_or(0);
    (0..face.len())
        .map(|i| face[(k + i) % face.len()])
        .collect()
}

fn canonical_set(faces: &[Vec<usize>]) -> Vec<Vec<usize>> {
    let mut out: Vec<Vec<usize>> = faces.iter().map(|f| canonical(f)).collect();
    out.sort();
    out
}

fn has_undirected(faces: &[Vec<usize>], a: usize, b: usize) -> bool {
    faces
        .iter()
        .flat_map(|f| directed_edges(f))
        .any(|e| e == (a, b) || e == (b, a))
}

fn max_angle_deg(p: &[DVec3], f: &[usize]) -> f64 {
    corner_angles_deg(p, f).fold(0.0, f64::max)
}

/// Half the sum of Newell vectors: for a fixed boundary it does not depend on the tiling.
fn vector_area(p: &[DVec3], faces: &[Vec<usize>]) -> DVec3 {
    faces
        .iter()
        .flat_map(|f| directed_edges(f))
        .map(|(a, b)| p[a].cross(p[b]))
        .sum::<DVec3>()
        / 2.0
}
