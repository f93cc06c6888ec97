//! `quadrangulate`: even faces split, odd pairs merged.

use super::*;

#[test]
fn regular_hexagon_becomes_two_quads_with_its_area() {
    let p = hexagon();
    let out = quadrangulate(&p, &up(6), vec![(0..6).collect()], 12);
    assert_eq!(out.len(), 2);
    assert!(out.iter().all(|f| f.len() == 4));
    let mut used: Vec<usize> = out.iter().flatten().copied().collect();
    used.sort_unstable();
    used.dedup();
    assert_eq!(used, (0..6).collect::<Vec<_>>());
    let expected = 1.5 * 3f64.sqrt();
    let total: f64 = out.iter().map(|f| area(&p, f)).sum();
    assert!(((total - expected) / expected).abs() < 1e-12, "{total}");
    assert!(out.iter().all(|f| area(&p, f) > 0.0), "orientation kept");
    for f in &out {
        assert!((min_angle_deg(&p, f) - 60.0).abs() < 1e-9);
    }
    assert_directed_manifold(&out);
}

#[test]
fn two_triangles_of_a_unit_square_become_one_quad() {
    let p = xy(&[[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]);
    let out = quadrangulate(&p, &up(4), vec![vec![0, 1, 2], vec![0, 2, 3]], 12);
    assert_eq!(out.len(), 1);
    assert_eq!(canonical(&out[0]), vec![0, 1, 2, 3]);
    assert!((area(&p, &out[0]) - 1.0).abs() < 1e-15);
}

#[test]
fn pentagon_and_triangle_of_a_hexagon_become_two_quads() {
    let p = hexagon();
    let faces = vec![vec![0, 1, 2, 3, 4], vec![4, 5, 0]];
    let out = quadrangulate(&p, &up(6), faces, 12);
    assert_eq!(out.len(), 2);
    assert!(out.iter().all(|f| f.len() == 4));
    let total: f64 = out.iter().map(|f| area(&p, f)).sum();
    assert!((total - 1.5 * 3f64.sqrt()).abs() < 1e-12);
    // The deleted edge 4–0 is not a diagonal of the new quads.
    assert!(!has_undirected(&out, 0, 4));
    assert!(out.iter().all(|f| min_angle_deg(&p, f) >= 60.0 - 1e-9));
    assert_directed_manifold(&out);
}

#[test]
fn dart_shaped_pair_is_not_merged() {
    // Arrowhead: tip 0, wings 1 and 3, reflex notch 2; cut along the inner diagonal 0–2.
    let p = xy(&[[2.0, 0.0], [0.0, 1.0], [0.5, 0.0], [0.0, -1.0]]);
    let faces = vec![vec![0, 1, 2], vec![2, 3, 0]];
    assert!(faces.iter().all(|f| area(&p, f) > 0.0));
    assert_eq!(quadrangulate(&p, &up(4), faces.clone(), 12), faces);
}

#[test]
fn thin_rhombus_pair_is_not_merged() {
    // Convex, but its acute corners are 20° < 25°.
    let (c, s) = (20f64.to_radians().cos(), 20f64.to_radians().sin());
    let p = xy(&[[0.0, 0.0], [1.0, 0.0], [1.0 + c, s], [c, s]]);
    let faces = vec![vec![0, 1, 2], vec![0, 2, 3]];
    assert!((min_angle_deg(&p, &[0, 1, 2, 3]) - 20.0).abs() < 1e-9);
    assert_eq!(quadrangulate(&p, &up(4), faces.clone(), 12), faces);
}

/// Cells `(i, j)` of a 6 × 6 unit grid cut into two triangles, alternating diagonals;
/// neighbouring cut cells give cross-cell triangle pairs the merge must not prefer.
fn cut_grid(cells: &[(usize, usize)]) -> (Vec<DVec3>, Vec<Vec<usize>>, Vec<Vec<usize>>) {
    let d = quad_grid(6, 6, 6.0, 6.0);
    let quads: Vec<Vec<usize>> = d.mesh.faces().map(|f| f.to_vec()).collect();
    let mut faces = Vec::new();
    for (c, q) in quads.iter().enumerate() {
        let (i, j) = (c % 6, c / 6);
        if !cells.contains(&(i, j)) {
            faces.push(q.clone());
        } else if (i + j) % 2 == 0 {
            faces.extend([vec![q[0], q[1], q[2]], vec![q[0], q[2], q[3]]]);
        } else {
            faces.extend([vec![q[0], q[1], q[3]], vec![q[1], q[2], q[3]]]);
        }
    }
    (d.positions, quads, faces)
}

const CUT: [(usize, usize); 7] = [(0, 0), (1, 0), (2, 2), (3, 2), (2, 3), (5, 5), (4, 1)];

#[test]
fn cut_grid_becomes_the_grid_again() {
    let (p, quads, faces) = cut_grid(&CUT);
    assert_eq!(faces.len(), 36 + CUT.len());
    let out = quadrangulate(&p, &up(p.len()), faces, 12);
    assert_eq!(out.len(), 36);
    assert!(out.iter().all(|f| f.len() == 4));
    assert_eq!(canonical_set(&out), canonical_set(&quads));
    MeshData::new(p, &out).expect("manifold, consistently oriented");
}

#[test]
fn cut_curved_grid_becomes_the_grid_again() {
    // Same on a saddle, with its true normals: merging must not rely on z = 0.
    let (mut p, quads, faces) = cut_grid(&CUT);
    let height = |q: DVec3| 0.08 * (q.x * q.x - q.y * q.y);
    for q in &mut p {
        q.z = height(*q);
    }
    let normals: Vec<DVec3> = p
        .iter()
        .map(|q| DVec3::new(-0.16 * q.x, 0.16 * q.y, 1.0).normalize())
        .collect();
    let out = quadrangulate(&p, &normals, faces, 12);
    assert_eq!(canonical_set(&out), canonical_set(&quads));
    MeshData::new(p, &out).expect("manifold, consistently oriented");
}

#[test]
fn lone_odd_faces_stay_unchanged() {
    // Two quads in a strip, a triangle at each end, a pentagon on top: no two odd faces
    // share an edge.
    let p = xy(&[
        [0.0, 0.0],
        [1.0, 0.0],
        [2.0, 0.0],
        [0.0, 1.0],
        [1.0, 1.0],
        [2.0, 1.0],
        [-0.8, 0.5],
        [2.8, 0.5],
        [2.2, 1.7],
        [1.5, 2.3],
        [0.8, 1.7],
    ]);
    let faces = vec![
        vec![0, 1, 4, 3],
        vec![1, 2, 5, 4],
        vec![0, 3, 6],
        vec![2, 7, 5],
        vec![4, 5, 8, 9, 10],
    ];
    MeshData::new(p.clone(), &faces).expect("valid test mesh");
    assert_eq!(quadrangulate(&p, &up(p.len()), faces.clone(), 12), faces);
}

#[test]
fn odd_pair_next_to_lone_odd_face_merges_alone() {
    // Square as two triangles, and a triangle hanging off its right side.
    let p = xy(&[[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [1.8, 0.5]]);
    let faces = vec![vec![0, 1, 3], vec![1, 2, 3], vec![1, 4, 2]];
    let out = quadrangulate(&p, &up(5), faces, 12);
    // Triangle 1-2-3 pairs with 0-1-3 (a square, 90°), not with 1-4-2 (a quad of 45°).
    assert_eq!(canonical_set(&out), vec![vec![0, 1, 2, 3], vec![1, 4, 2]]);
}

#[test]
fn flat_hexagon_is_kept_unless_too_large() {
    // Every split of this flattened hexagon has a corner near 10°.
    let p: Vec<DVec3> = (0..6)
        .map(|k| {
            let t = k as f64 * PI / 3.0;
            DVec3::new(t.cos(), 0.1 * t.sin(), 0.0)
        })
        .collect();
    let hex: Vec<usize> = (0..6).collect();
    let kept = quadrangulate(&p, &up(6), vec![hex.clone()], 6);
    assert_eq!(kept, vec![hex.clone()]);
    let forced = quadrangulate(&p, &up(6), vec![hex], 5);
    assert_eq!(forced.len(), 2);
    assert!(forced.iter().all(|f| f.len() == 4 && area(&p, f) > 0.0));
    assert_directed_manifold(&forced);
}

#[test]
fn existing_edges_are_never_diagonals() {
    // A triangle outside the hexagon already joins two of its opposite corners.
    let mut p = hexagon();
    p.push(DVec3::new(0.0, 0.0, 2.0));
    for (a, b) in [(0, 3), (1, 4), (2, 5)] {
        let faces = vec![(0..6).collect(), vec![b, a, 6]];
        let out = quadrangulate(&p, &up(7), faces, 12);
        assert_eq!(out.len(), 3);
        assert_directed_manifold(&out);
        assert_eq!(out.iter().filter(|f| f.len() == 4).count(), 2);
    }
    // All three diagonals taken: the hexagon cannot be split at all.
    let faces = vec![
        (0..6).collect(),
        vec![3, 0, 6],
        vec![4, 1, 6],
        vec![5, 2, 6],
    ];
    assert_eq!(quadrangulate(&p, &up(7), faces.clone(), 4), faces);
}

#[test]
fn odd_input_passes_through() {
    assert!(quadrangulate(&[], &[], Vec::new(), 12).is_empty());
    // Coincident, non-finite and out-of-range vertices, short and repeated faces.
    let zero = vec![DVec3::ZERO; 4];
    let pair = vec![vec![0, 1, 2], vec![0, 2, 3]];
    assert_eq!(quadrangulate(&zero, &up(4), pair.clone(), 12), pair);
    let nan = vec![DVec3::NAN; 4];
    assert_eq!(quadrangulate(&nan, &up(4), pair.clone(), 12), pair);
    let p = xy(&[[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]);
    let bad = vec![
        vec![0, 1, 9],
        vec![0, 9, 1],
        vec![0, 1],
        vec![2, 2, 3],
        vec![],
    ];
    assert_eq!(quadrangulate(&p, &up(4), bad.clone(), 12), bad);
    // Missing normals: each quad's own plane is used instead.
    let out = quadrangulate(&p, &[], vec![vec![0, 1, 2], vec![0, 2, 3]], 12);
    assert_eq!(canonical_set(&out), vec![vec![0, 1, 2, 3]]);
}

#[test]
fn pentagon_pair_of_an_octagon_becomes_three_quads() {
    let p: Vec<DVec3> = (0..8)
        .map(|k| {
            let t = k as f64 * PI / 4.0;
            DVec3::new(t.cos(), t.sin(), 0.0)
        })
        .collect();
    let faces = vec![vec![0, 1, 2, 3, 4], vec![4, 5, 6, 7, 0]];
    let out = quadrangulate(&p, &up(8), faces, 12);
    assert_eq!(out.len(), 3);
    assert!(out.iter().all(|f| f.len() == 4 && area(&p, f) > 0.0));
    let total: f64 = out.iter().map(|f| area(&p, f)).sum();
    assert!((total - 2.0 * 2f64.sqrt()).abs() < 1e-12, "{total}");
    // A regular octagon's best quad split has 45° as its worst corner.
    let worst = out
        .iter()
        .map(|f| min_angle_deg(&p, f))
        .fold(180.0, f64::min);
    assert!((worst - 45.0).abs() < 1e-9, "{worst}");
    assert_directed_manifold(&out);
}

#[test]
fn noisy_dome_in_triangles_and_hexagons_is_quads_again() {
    use nervi_core::mesh::primitives::{Noise, noisy_quad_dome};
    let d = noisy_quad_dome(12, 10.0, 7);
    let normals: Vec<DVec3> = (0..d.positions.len())
        .map(|v| d.mesh.vertex_normal(&d.positions, v))
        .collect();
    // Random cells cut into triangles (random diagonal) or merged with their right
    // neighbour into a hexagon; the rest stay quads.
    let mut noise = Noise::new(3);
    let mut faces = Vec::new();
    let mut taken = [false; 144];
    for c in 0..144 {
        if taken[c] {
            continue;
        }
        let q = d.mesh.face(c);
        let r = noise.next_f64();
        if r < 0.5 {
            faces.extend([vec![q[0], q[1], q[2]], vec![q[0], q[2], q[3]]]);
        } else if r < 0.7 {
            faces.extend([vec![q[0], q[1], q[3]], vec![q[1], q[2], q[3]]]);
        } else if r < 0.85 && c % 12 < 11 && !taken[c + 1] {
            let n = d.mesh.face(c + 1);
            faces.push(vec![q[0], n[0], n[1], n[2], n[3], q[3]]);
            taken[c + 1] = true;
        } else {
            faces.push(q.to_vec());
        }
    }
    let before = vector_area(&d.positions, &faces);
    let out = quadrangulate(&d.positions, &normals, faces.clone(), 12);
    let after = vector_area(&d.positions, &out);
    assert!((after - before).length() < 1e-12 * before.length());
    MeshData::new(d.positions.clone(), &out).expect("manifold, consistently oriented");
    assert!(out.iter().all(|f| f.len() == 4), "every face paired up");
    assert_eq!(out.len(), 144);
    // Every new face is a good quad.
    let old = canonical_set(&faces);
    for f in out
        .iter()
        .filter(|f| old.binary_search(&canonical(f)).is_err())
    {
        assert!(min_angle_deg(&d.positions, f) >= 25.0);
    }
}

#[test]
fn result_is_deterministic() {
    let (p, _, faces) = cut_grid(&CUT);
    let a = quadrangulate(&p, &up(p.len()), faces.clone(), 12);
    let b = quadrangulate(&p, &up(p.len()), faces, 12);
    assert_eq!(a, b);
}
