//! `repair_parity`: lone odd faces merged along dual paths.

use super::*;

/// `boundary_point` as edge midpoints of `p`, recording every edge it is asked for.
fn midpoints<'a>(
    p: &'a [DVec3],
    asked: &'a std::cell::RefCell<Vec<(usize, usize)>>,
) -> impl Fn(usize, usize) -> DVec3 + 'a {
    move |a, b| {
        asked.borrow_mut().push((a, b));
        (p[a] + p[b]) / 2.0
    }
}

/// A curved boundary: the midpoint pushed out (to the right of a→b, faces being CCW about
/// +z) by `bulge` × the edge length, so the new vertex is a real corner.
fn bulged<'a>(
    p: &'a [DVec3],
    asked: &'a std::cell::RefCell<Vec<(usize, usize)>>,
    bulge: f64,
) -> impl Fn(usize, usize) -> DVec3 + 'a {
    move |a, b| {
        asked.borrow_mut().push((a, b));
        let d = p[b] - p[a];
        (p[a] + p[b]) / 2.0 + DVec3::new(d.y, -d.x, 0.0) * bulge
    }
}

fn asked_once(asked: &std::cell::RefCell<Vec<(usize, usize)>>) -> bool {
    let mut edges = asked.borrow().clone();
    let n = edges.len();
    edges.sort_unstable();
    edges.dedup();
    edges.len() == n
}

fn all_ok(_: usize, _: usize) -> bool {
    true
}

fn none_ok(_: usize, _: usize) -> bool {
    false
}

/// 4 × 4 unit grid (vertex i + 5j at (i − 2, j − 2)) with an equilateral triangle hung below
/// the bottom side 1–2 of cell 1; vertex 25 is its apex.
fn grid_with_hanging_triangle() -> (Vec<DVec3>, Vec<Vec<usize>>) {
    let d = quad_grid(4, 4, 4.0, 4.0);
    let mut p = d.positions.clone();
    let mut faces: Vec<Vec<usize>> = d.mesh.faces().map(|f| f.to_vec()).collect();
    assert_eq!(
        (p[1], p[2]),
        (DVec3::new(-1.0, -2.0, 0.0), DVec3::ZERO.with_y(-2.0))
    );
    p.push(DVec3::new(-0.5, -2.0 - 0.75f64.sqrt(), 0.0));
    faces.push(vec![2, 1, 25]);
    MeshData::new(p.clone(), &faces).expect("valid test mesh");
    (p, faces)
}
#[test]
fn boundary_triangle_on_a_straight_side_stays_a_triangle() {
    // A vertex on a straight side would be a 180° corner: a triangle drawn as a quad.
    let (mut p, faces) = grid_with_hanging_triangle();
    let base = p.clone();
    let asked = std::cell::RefCell::new(Vec::new());
    let mut n = up(p.len());
    let out = repair_parity(
        &mut p,
        &mut n,
        faces.clone(),
        3,
        &all_ok,
        &midpoints(&base, &asked),
    );
    // Not on the triangle's own sides; whatever repair is made has no flat corner.
    assert!(
        out.inserted
            .iter()
            .all(|i| ![[1, 25], [25, 2]].contains(&i.edge))
    );
    let old = canonical_set(&faces);
    for f in out
        .faces
        .iter()
        .filter(|f| old.binary_search(&canonical(f)).is_err())
    {
        assert!(min_angle_deg(&p, f) >= 25.0 - 1e-9, "{f:?}");
        assert!(max_angle_deg(&p, f) <= 155.0 + 1e-9, "{f:?}");
    }
    MeshData::new(p, &out.faces).expect("manifold, consistently oriented");
}

#[test]
fn boundary_triangle_on_a_curved_side_becomes_a_quad() {
    let (mut p, faces) = grid_with_hanging_triangle();
    let base = p.clone();
    let asked = std::cell::RefCell::new(Vec::new());
    let mut n = up(p.len());
    let out = repair_parity(
        &mut p,
        &mut n,
        faces.clone(),
        3,
        &all_ok,
        &bulged(&base, &asked, 0.25),
    );
    // One vertex, 26, on one of the triangle's two boundary sides.
    assert_eq!(out.inserted.len(), 1);
    let Inserted {
        vertex,
        edge: [a, b],
    } = out.inserted[0];
    assert_eq!(vertex, 26);
    assert!([[1, 25], [25, 2]].contains(&[a, b]), "{a} {b}");
    assert_eq!((p.len(), n.len()), (27, 27));
    let d = base[b] - base[a];
    let expected = (base[a] + base[b]) / 2.0 + DVec3::new(d.y, -d.x, 0.0) * 0.25;
    assert!(p[26].distance(expected) < 1e-15);
    assert_eq!(n[26], DVec3::Z);
    // The grid is untouched; the triangle is now the quad with 26 between a and b, a kite
    // with corners 60°, 63.4°, 116.6° (…), nothing near flat.
    assert_eq!(out.faces.len(), 17);
    assert_eq!(out.faces[..16], faces[..16]);
    let mut quad = vec![2, 1, 25];
    let at = quad.iter().position(|&v| v == a).unwrap() + 1;
    quad.insert(at, 26);
    assert_eq!(canonical(&out.faces[16]), canonical(&quad));
    assert!(min_angle_deg(&p, &out.faces[16]) >= 25.0);
    assert!(max_angle_deg(&p, &out.faces[16]) <= 155.0);
    // Only edges under evaluation were asked for, each once.
    assert!(asked_once(&asked));
    assert!(asked.borrow().contains(&(a, b)));
    MeshData::new(p, &out.faces).expect("manifold, consistently oriented, no isolated vertex");
}

#[test]
fn boundary_triangle_stays_where_no_boundary_edge_is_allowed() {
    let (mut p, faces) = grid_with_hanging_triangle();
    let base = p.clone();
    let asked = std::cell::RefCell::new(Vec::new());
    let mut n = up(p.len());
    let out = repair_parity(
        &mut p,
        &mut n,
        faces.clone(),
        3,
        &none_ok,
        &midpoints(&base, &asked),
    );
    assert_eq!(out.faces, faces);
    assert!(out.inserted.is_empty());
    assert_eq!((p.len(), n.len()), (26, 26));
    assert!(asked.borrow().is_empty(), "boundary_point never asked");
}

/// Triangle, quad, triangle in a row, `h` high: (0,0) (1,0) (2,0) below, (1,h) (2,h) (3,h)
/// above; together a hexagon cut by two parallelograms' worth of quads.
fn tri_quad_tri(h: f64) -> (Vec<DVec3>, Vec<Vec<usize>>) {
    let p = xy(&[
        [0.0, 0.0],
        [1.0, 0.0],
        [2.0, 0.0],
        [1.0, h],
        [2.0, h],
        [3.0, h],
    ]);
    let faces = vec![vec![0, 1, 3], vec![1, 2, 4, 3], vec![2, 5, 4]];
    MeshData::new(p.clone(), &faces).expect("valid test mesh");
    (p, faces)
}

#[test]
fn triangles_one_quad_apart_become_two_quads() {
    for ok in [all_ok as fn(usize, usize) -> bool, none_ok] {
        let (mut p, faces) = tri_quad_tri(1.0);
        let base = p.clone();
        let asked = std::cell::RefCell::new(Vec::new());
        let mut n = up(p.len());
        let before = vector_area(&p, &faces);
        let out = repair_parity(&mut p, &mut n, faces, 3, &ok, &midpoints(&base, &asked));
        // The triangles' own boundary sides would give 45° quads too, but with a new vertex
        // each: the merge through the quad is as good and simpler.
        assert!(out.inserted.is_empty());
        assert_eq!(p.len(), 6);
        assert_eq!(
            canonical_set(&out.faces),
            vec![vec![0, 1, 4, 3], vec![1, 2, 5, 4]]
        );
        let after = vector_area(&p, &out.faces);
        assert!((after - before).length() < 1e-12 * before.length());
        assert!((after.z - 2.0).abs() < 1e-12);
        for f in &out.faces {
            assert!((min_angle_deg(&p, f) - 45.0).abs() < 1e-9);
        }
        assert!(asked_once(&asked));
        MeshData::new(p, &out.faces).expect("manifold, consistently oriented");
    }
}

#[test]
fn pentagon_merges_through_a_quad_to_the_boundary() {
    // A trapezoid 0 1 2 3 (its top corners sticking out, so no corner is flat), a pentagon
    // on its top; only the bottom side y = 0 is boundary the caller allows a vertex on, and
    // that boundary bulges (the new vertex lands 0.25 below the side's midpoint).
    let mut p = xy(&[
        [0.0, 0.0],
        [1.0, 0.0],
        [1.4, 1.0],
        [-0.4, 1.0],
        [1.0, 2.0],
        [0.5, 2.5],
        [0.0, 2.0],
    ]);
    let faces = vec![vec![0, 1, 2, 3], vec![3, 2, 4, 5, 6]];
    let base = p.clone();
    let before: f64 = faces.iter().map(|f| area(&p, f)).sum();
    let bottom = |a: usize, b: usize| base[a].y == 0.0 && base[b].y == 0.0;
    let asked = std::cell::RefCell::new(Vec::new());
    let mut n = up(p.len());
    let out = repair_parity(
        &mut p,
        &mut n,
        faces,
        1,
        &bottom,
        &bulged(&base, &asked, 0.25),
    );
    assert_eq!(
        out.inserted,
        vec![Inserted {
            vertex: 7,
            edge: [0, 1]
        }]
    );
    assert_eq!(p[7], DVec3::new(0.5, -0.25, 0.0));
    assert_eq!(out.faces.len(), 3);
    assert!(out.faces.iter().all(|f| f.len() == 4 && area(&p, f) > 0.0));
    // The old area plus the bulge's triangle (0, 0), (0.5, −0.25), (1, 0).
    let total: f64 = out.faces.iter().map(|f| area(&p, f)).sum();
    assert!((total - before - 0.125).abs() < 1e-12, "{total}");
    assert!(out.faces.iter().all(|f| min_angle_deg(&p, f) >= 25.0));
    assert!(out.faces.iter().all(|f| max_angle_deg(&p, f) <= 155.0));
    // The removed edge 2–3 is no diagonal.
    assert!(!has_undirected(&out.faces, 2, 3));
    assert_eq!(*asked.borrow(), vec![(0, 1)]);
    MeshData::new(p, &out.faces).expect("manifold, consistently oriented");
}

#[test]
fn repair_with_bad_quads_is_rejected() {
    // 0.3 high: every triangle corner at the ends is 16.7°, so is any quad keeping it.
    let (mut p, faces) = tri_quad_tri(0.3);
    let base = p.clone();
    let asked = std::cell::RefCell::new(Vec::new());
    let mut n = up(p.len());
    let out = repair_parity(
        &mut p,
        &mut n,
        faces.clone(),
        3,
        &all_ok,
        &midpoints(&base, &asked),
    );
    assert_eq!(out.faces, faces);
    assert!(out.inserted.is_empty());
    assert_eq!((p.len(), n.len()), (6, 6));
    assert!(
        !asked.borrow().is_empty(),
        "boundary candidates were weighed"
    );
    assert!(asked_once(&asked));
}

/// The noisy dome with strips `tri quad quad tri` (three cells) in interior rows,
/// `tri quad tri` (two cells) on the bottom row, and a triangle (apex: the last vertex) hung
/// off the top side: lone odd faces, none adjacent.
fn dome_with_lone_odd_faces() -> (Vec<DVec3>, Vec<DVec3>, Vec<Vec<usize>>, Vec<bool>) {
    use nervi_core::mesh::primitives::noisy_quad_dome;
    let d = noisy_quad_dome(12, 10.0, 7);
    let normals: Vec<DVec3> = (0..d.positions.len())
        .map(|v| d.mesh.vertex_normal(&d.positions, v))
        .collect();
    let mut on_boundary: Vec<bool> = (0..d.positions.len())
        .map(|v| d.mesh.is_boundary_vertex(v))
        .collect();
    let cell = |i: usize, j: usize| d.mesh.face(i + 12 * j).to_vec();
    let mut faces = Vec::new();
    for j in 0..12 {
        let mut i = 0;
        while i < 12 {
            let three = [2, 5, 8].contains(&j) && [1, 6].contains(&i);
            let two = j == 0 && [2, 7].contains(&i);
            if three {
                let (q, m) = (cell(i, j), cell(i + 2, j));
                let (b1, b2, t1, t2) = (q[1], m[0], q[2], m[3]);
                faces.extend([
                    vec![q[0], b1, q[3]],
                    vec![b1, b2, t1, q[3]],
                    vec![b2, m[1], t2, t1],
                    vec![m[1], m[2], t2],
                ]);
                i += 3;
            } else if two {
                let (q, m) = (cell(i, j), cell(i + 1, j));
                faces.extend([
                    vec![q[0], q[1], q[3]],
                    vec![q[1], m[1], q[2], q[3]],
                    vec![m[1], m[2], q[2]],
                ]);
                i += 2;
            } else {
                faces.push(cell(i, j));
                i += 1;
            }
        }
    }
    let (mut positions, mut normals) = (d.positions.clone(), normals);
    let top = cell(5, 11);
    let (t1, t0) = (positions[top[2]], positions[top[3]]);
    faces.push(vec![top[3], top[2], positions.len()]);
    positions.push((t0 + t1) / 2.0 + 0.7 * (t1 - t0).length() * DVec3::Y);
    normals.push(normals[top[2]]);
    on_boundary.push(true);
    MeshData::new(positions.clone(), &faces).expect("valid test mesh");
    (positions, normals, faces, on_boundary)
}

#[test]
fn dome_with_lone_odd_faces_becomes_quads() {
    let (mut p, mut n, faces, on_boundary) = dome_with_lone_odd_faces();
    let odd_before = faces.iter().filter(|f| f.len() % 2 == 1).count();
    assert_eq!(odd_before, 17);
    let base = p.clone();
    let asked = std::cell::RefCell::new(Vec::new());
    let ok = |a: usize, b: usize| on_boundary[a] && on_boundary[b];
    let before = vector_area(&p, &faces);
    let out = repair_parity(
        &mut p,
        &mut n,
        faces.clone(),
        3,
        &ok,
        &bulged(&base, &asked, 0.25),
    );
    assert!(
        out.faces.iter().all(|f| f.len() == 4),
        "every odd face repaired"
    );
    assert_eq!(out.faces.len(), 145);
    // Only the hung triangle takes a new vertex, on one of its sides to its apex; the strips
    // on the bottom row merge through their quad instead.
    let apex = base.len() - 1;
    assert_eq!(out.inserted.len(), 1);
    assert!(out.inserted[0].edge.contains(&apex));
    assert_eq!(p.len(), base.len() + out.inserted.len());
    assert_eq!(n.len(), p.len());
    // The bulge adds the area of one triangle outside the old boundary.
    let i = out.inserted[0];
    let bulge = (p[i.vertex] - base[i.edge[0]])
        .cross(base[i.edge[1]] - base[i.edge[0]])
        .z
        / 2.0;
    let after = vector_area(&p, &out.faces);
    assert!((after.z - before.z - bulge).abs() < 1e-12 * before.length());
    let old = canonical_set(&faces);
    for f in out
        .faces
        .iter()
        .filter(|f| old.binary_search(&canonical(f)).is_err())
    {
        assert!(min_angle_deg(&p, f) >= 25.0 - 1e-9);
    }
    assert!(asked_once(&asked));
    MeshData::new(p, &out.faces).expect("manifold, consistently oriented");
}

#[test]
fn repair_is_deterministic() {
    let run = || {
        let (mut p, mut n, faces, on_boundary) = dome_with_lone_odd_faces();
        let base = p.clone();
        let asked = std::cell::RefCell::new(Vec::new());
        let ok = |a: usize, b: usize| on_boundary[a] && on_boundary[b];
        let out = repair_parity(&mut p, &mut n, faces, 3, &ok, &midpoints(&base, &asked));
        (out, p, n, asked.into_inner())
    };
    assert_eq!(run(), run());
}

#[test]
fn repair_leaves_odd_input_alone() {
    let (mut p, mut n) = (Vec::new(), Vec::new());
    let out = repair_parity(&mut p, &mut n, Vec::new(), 3, &all_ok, &|_, _| DVec3::ZERO);
    assert!(out.faces.is_empty() && out.inserted.is_empty());
    // A non-finite boundary point makes a degenerate quad: rejected.
    let (mut p, faces) = grid_with_hanging_triangle();
    let base = p.clone();
    let mut n = up(p.len());
    let out = repair_parity(&mut p, &mut n, faces.clone(), 0, &all_ok, &|_, _| {
        DVec3::NAN
    });
    assert_eq!((&out.faces, p.len(), n.len()), (&faces, 26, 26));
    // An out-of-range vertex anywhere: that face stays, and no vertex is inserted.
    let mut bad = faces.clone();
    bad.push(vec![0, 30, 4]);
    let asked = std::cell::RefCell::new(Vec::new());
    let mut p = base.clone();
    let out = repair_parity(
        &mut p,
        &mut n,
        bad.clone(),
        3,
        &all_ok,
        &midpoints(&base, &asked),
    );
    assert_eq!((out.faces, p.len()), (bad, 26));
    assert!(asked.borrow().is_empty());
    // Missing normals: positions grow, normals are left as they are.
    let mut p = base.clone();
    let mut n = Vec::new();
    let out = repair_parity(
        &mut p,
        &mut n,
        faces,
        0,
        &all_ok,
        &bulged(&base, &asked, 0.25),
    );
    assert_eq!((out.inserted.len(), p.len(), n.len()), (1, 27, 0));
    MeshData::new(p, &out.faces).expect("manifold, consistently oriented");
}
