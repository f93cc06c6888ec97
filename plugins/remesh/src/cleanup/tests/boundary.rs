//! Boundary triangles absorbed, odd boundary edges collapsed.

use super::*;

#[test]
fn boundary_triangle_is_absorbed_into_its_quad() {
    // Triangle 0 1 4 beside the unit square 1 2 3 4; 1 lies on the straight bottom side.
    let p = xy(&[[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [2.0, 1.0], [1.0, 1.0]]);
    let faces = vec![vec![0, 1, 4], vec![1, 2, 3, 4]];
    let removable = [false, true, true, false, false];
    let out = absorb_boundary_triangles(&p, &up(5), faces.clone(), &removable);
    // One quad (0,0) (2,0) (2,1) (1,1): corners 45°, 90°, 90°, 135°.
    assert_eq!(out.len(), 1);
    assert_eq!(canonical(&out[0]), canonical(&[2, 3, 4, 0]));
    assert!((min_angle_deg(&p, &out[0]) - 45.0).abs() < 1e-9);
    assert!((max_angle_deg(&p, &out[0]) - 135.0).abs() < 1e-9);
    // Vertex 1 a corner of the design: it stays, and so does the triangle.
    let out = absorb_boundary_triangles(&p, &up(5), faces.clone(), &[false; 5]);
    assert_eq!(out, faces);
    // A merge whose quad would be too sharp is refused: the triangle's apex far out.
    let mut q = p.clone();
    q[0] = DVec3::new(-6.0, 0.0, 0.0);
    assert_eq!(
        absorb_boundary_triangles(&q, &up(5), faces.clone(), &removable),
        faces
    );
}

#[test]
fn odd_faces_collapse_their_boundary_edge() {
    // The bottom y = 0 is boundary; the triangle 1 2 5 sits on it between two quads that
    // share its sides 1–5 and 2–5: a lattice line ending on the boundary.
    let p = xy(&[
        [0.0, 0.0],
        [1.0, 0.0],
        [1.6, 0.0],
        [2.6, 0.0],
        [0.0, 1.0],
        [1.3, 1.0],
        [2.6, 1.0],
    ]);
    let faces = vec![vec![0, 1, 5, 4], vec![1, 2, 5], vec![2, 3, 6, 5]];
    let removable = [false, true, true, false, false, false, false];
    let corner = [true, false, false, true, false, false, false];
    let mut q = p.clone();
    let out = collapse_odd_boundary_edges(
        &mut q,
        &up(7),
        faces.clone(),
        &removable,
        &corner,
        &|a, b| (p[a] + p[b]) / 2.0,
    );
    // 1 and 2 become one vertex at (1.3, 0): two quads, the triangle gone.
    assert_eq!(out.len(), 2, "{out:?}");
    assert!(out.iter().all(|f| f.len() == 4));
    let kept = out[0][1];
    assert!(out[1].contains(&kept) && !out.iter().flatten().any(|&v| v == 3 - kept));
    assert!(q[kept].distance(DVec3::new(1.3, 0.0, 0.0)) < 1e-12);
    assert!(
        out.iter()
            .all(|f| min_angle_deg(&q, f) >= 25.0 && max_angle_deg(&q, f) <= 155.0)
    );
    MeshData::new(q.clone(), &out)
        .map_err(|e| e.to_string())
        .ok();
    // With both ends corners nothing may move.
    let mut q = p.clone();
    let fixed = collapse_odd_boundary_edges(
        &mut q,
        &up(7),
        faces.clone(),
        &[false; 7],
        &[true; 7],
        &|a, b| (p[a] + p[b]) / 2.0,
    );
    assert_eq!(fixed, faces);
    assert_eq!(q, p);
}
