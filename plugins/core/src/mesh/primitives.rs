//! Deterministic analytic meshes for tests, examples and benchmarks.
//!
//! All faces are oriented so normals point up (+z) for height fields and flat shapes,
//! and away from the axis (or centre) for cylinders, cones, tori and the sphere patch.

use std::f64::consts::TAU;

use super::{DVec3, MeshData};

/// Quads over an `nu × nv` cell parameter grid, `point(s, t)` with `s, t ∈ [0, 1]`.
/// Vertex `(i, j)` has index `i + j * row` (row = `nu` if closed in u, else `nu + 1`);
/// a closed direction reuses its first vertices instead of duplicating the seam.
/// Faces run `(i,j) (i+1,j) (i+1,j+1) (i,j+1)`, so the normal is `∂s × ∂t`.
fn param_grid(
    nu: usize,
    nv: usize,
    closed: [bool; 2],
    point: impl Fn(f64, f64) -> DVec3,
) -> (Vec<DVec3>, Vec<Vec<usize>>) {
    assert!(
        nu >= 1 && nv >= 1,
        "a grid needs at least one cell each way"
    );
    // Closing with fewer than 3 cells would make edges shared by 4 faces.
    assert!(
        !closed[0] || nu >= 3,
        "a closed direction needs at least 3 cells"
    );
    assert!(
        !closed[1] || nv >= 3,
        "a closed direction needs at least 3 cells"
    );
    let row = if closed[0] { nu } else { nu + 1 };
    let cols = if closed[1] { nv } else { nv + 1 };
    let mut positions = Vec::with_capacity(row * cols);
    for j in 0..cols {
        for i in 0..row {
            positions.push(point(i as f64 / nu as f64, j as f64 / nv as f64));
        }
    }
    let id = |i: usize, j: usize| (i % row) + (j % cols) * row;
    let mut faces = Vec::with_capacity(nu * nv);
    for j in 0..nv {
        for i in 0..nu {
            faces.push(vec![id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    (positions, faces)
}

fn build(positions: Vec<DVec3>, faces: &[Vec<usize>]) -> MeshData {
    MeshData::new(positions, faces).expect("primitive meshes are valid by construction")
}

/// Whether a parameter range covers a full turn (and the surface closes up).
fn full_turn(range: (f64, f64)) -> bool {
    (range.1 - range.0).abs() >= TAU - 1e-9
}

/// `nx × ny` quads centred at the origin in the xy plane, vertex `i + j*(nx+1)`.
pub fn quad_grid(nx: usize, ny: usize, size_x: f64, size_y: f64) -> MeshData {
    let (p, f) = param_grid(nx, ny, [false, false], |s, t| {
        // -size/2 + size * s hits ±size/2 exactly at the ends.
        DVec3::new(-0.5 * size_x + size_x * s, -0.5 * size_y + size_y * t, 0.0)
    });
    build(p, &f)
}

/// Sets `z = height(x, y)` for every vertex.
pub fn lift(data: &mut MeshData, height: impl Fn(f64, f64) -> f64) {
    for p in &mut data.positions {
        p.z = height(p.x, p.y);
    }
}

/// `rise (1 - (2x/span_x)²)(1 - (2y/span_y)²)`: zero on the boundary of the rectangle.
pub fn dome_height(span_x: f64, span_y: f64, rise: f64) -> impl Fn(f64, f64) -> f64 {
    move |x, y| {
        let (u, v) = (2.0 * x / span_x, 2.0 * y / span_y);
        rise * (1.0 - u * u) * (1.0 - v * v)
    }
}

/// `(a x² + b y²) / 2`: principal curvatures `a`, `b` at the origin.
pub fn paraboloid_height(a: f64, b: f64) -> impl Fn(f64, f64) -> f64 {
    move |x, y| 0.5 * (a * x * x + b * y * y)
}

/// Hyperbolic paraboloid `c x y`.
pub fn hypar_height(c: f64) -> impl Fn(f64, f64) -> f64 {
    move |x, y| c * x * y
}

/// Splits quads into two triangles and fans larger polygons from their first vertex.
///
/// Diagonals alternate in a checkerboard: quads are 2-coloured across shared edges,
/// which on a grid is the `(i + j)` parity; if the quads cannot be 2-coloured
/// (irregular meshes, odd closed strips) the face-index parity is used instead.
/// Panics if a new diagonal coincides with an existing edge (pathological input).
pub fn triangulate_quads(data: &MeshData) -> MeshData {
    let colour = checkerboard(data);
    let mut faces = Vec::with_capacity(2 * data.mesh.n_faces());
    for (f, face) in data.mesh.faces().enumerate() {
        match *face {
            [a, b, c, d] if colour[f] == 0 => faces.extend([vec![a, b, c], vec![a, c, d]]),
            [a, b, c, d] => faces.extend([vec![a, b, d], vec![b, c, d]]),
            _ => faces.extend(face[1..].windows(2).map(|w| vec![face[0], w[0], w[1]])),
        }
    }
    build(data.positions.clone(), &faces)
}

/// 0/1 per face: a proper 2-colouring of the quads if one exists, else face parity.
fn checkerboard(data: &MeshData) -> Vec<u8> {
    let m = &data.mesh;
    let is_quad = |f: usize| m.face_degree(f) == 4;
    let mut colour = vec![u8::MAX; m.n_faces()];
    let mut stack = Vec::new();
    for seed in 0..m.n_faces() {
        if !is_quad(seed) || colour[seed] != u8::MAX {
            continue;
        }
        colour[seed] = 0;
        stack.push(seed);
        while let Some(f) = stack.pop() {
            for g in m.face_neighbors(f).flatten().filter(|&g| is_quad(g)) {
                if colour[g] == u8::MAX {
                    colour[g] = 1 - colour[f];
                    stack.push(g);
                } else if colour[g] == colour[f] {
                    return (0..m.n_faces()).map(|f| (f % 2) as u8).collect();
                }
            }
        }
    }
    colour
}

/// Triangulated disk in z = 0: vertex 0 at the centre, then `rings` rings of
/// `segments` vertices (ring `k` at radius `radius·k/rings`, vertex `1 + (k-1)·segments + s`).
pub fn disk(radius: f64, rings: usize, segments: usize) -> MeshData {
    assert!(rings >= 1 && segments >= 3);
    let mut positions = vec![DVec3::ZERO];
    for k in 1..=rings {
        let r = radius * k as f64 / rings as f64;
        for s in 0..segments {
            let a = TAU * s as f64 / segments as f64;
            positions.push(DVec3::new(r * a.cos(), r * a.sin(), 0.0));
        }
    }
    let id = |k: usize, s: usize| 1 + (k - 1) * segments + s % segments;
    let mut faces = Vec::with_capacity(segments * (2 * rings - 1));
    for s in 0..segments {
        faces.push(vec![0, id(1, s), id(1, s + 1)]);
    }
    for k in 1..rings {
        for s in 0..segments {
            // Outward along the ray, then CCW, then back in: CCW seen from +z.
            let (a, b) = (id(k, s), id(k, s + 1));
            let (c, d) = (id(k + 1, s + 1), id(k + 1, s));
            faces.extend([vec![a, d, c], vec![a, c, b]]);
        }
    }
    build(positions, &faces)
}

/// Quad annulus in z = 0 with `rings` radial cells and `segments` around;
/// vertex `s + k·segments` on ring `k` (ring 0 is the inner boundary).
pub fn annulus(r_inner: f64, r_outer: f64, rings: usize, segments: usize) -> MeshData {
    let (p, mut faces) = param_grid(segments, rings, [true, false], |s, t| {
        let (r, a) = (r_inner + (r_outer - r_inner) * t, TAU * s);
        DVec3::new(r * a.cos(), r * a.sin(), 0.0)
    });
    // ∂angle × ∂radius points down; flip to face +z.
    faces.iter_mut().for_each(|f| f.reverse());
    build(p, &faces)
}

/// Quads on `x² + y² = radius²` over an angle span centred on +x, `z ∈ [0, height]`;
/// vertex `i + j·(n_around+1)` (i around, j along). A full turn closes the tube.
pub fn cylinder_patch(
    radius: f64,
    height: f64,
    angle: f64,
    n_around: usize,
    n_along: usize,
) -> MeshData {
    cone_frustum_patch(radius, radius, height, angle, n_around, n_along)
}

/// Quads on a cone frustum, radius `r_bottom` at z = 0 to `r_top` at z = `height`,
/// over an angle span centred on +x. Same layout as [`cylinder_patch`].
pub fn cone_frustum_patch(
    r_bottom: f64,
    r_top: f64,
    height: f64,
    angle: f64,
    n_around: usize,
    n_along: usize,
) -> MeshData {
    let closed = full_turn((0.0, angle));
    let (p, f) = param_grid(n_around, n_along, [closed, false], |s, t| {
        let (u, r) = (angle * (s - 0.5), r_bottom + (r_top - r_bottom) * t);
        DVec3::new(r * u.cos(), r * u.sin(), height * t)
    });
    build(p, &f)
}

/// Quads on the torus `((R + r cos v) cos u, (R + r cos v) sin u, r sin v)`; a range
/// spanning 2π closes that direction (seam vertices shared). Vertex `i + j·row`, i along u.
pub fn torus_patch(
    major: f64,
    minor: f64,
    u_range: (f64, f64),
    v_range: (f64, f64),
    nu: usize,
    nv: usize,
) -> MeshData {
    let closed = [full_turn(u_range), full_turn(v_range)];
    let (p, f) = param_grid(nu, nv, closed, |s, t| {
        let u = u_range.0 + (u_range.1 - u_range.0) * s;
        let v = v_range.0 + (v_range.1 - v_range.0) * t;
        let rho = major + minor * v.cos();
        DVec3::new(rho * u.cos(), rho * u.sin(), minor * v.sin())
    });
    build(p, &f)
}

/// `n × n` quad grid over `[-r/2, r/2]²` in the tangent plane z = r, projected
/// radially onto the sphere of radius r (a cap around the north pole).
pub fn sphere_patch(radius: f64, n: usize) -> MeshData {
    let (p, f) = param_grid(n, n, [false, false], |s, t| {
        let q = DVec3::new(radius * (s - 0.5), radius * (t - 0.5), radius);
        radius * q.normalize()
    });
    build(p, &f)
}

/// Deterministic pseudo-random numbers (splitmix64), so tests and benchmarks are reproducible.
#[derive(Debug, Clone)]
pub struct Noise {
    state: u64,
}

impl Noise {
    pub fn new(seed: u64) -> Self {
        Noise { state: seed }
    }

    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `[0, 1)` (53 random bits).
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next_f64()
    }
}

/// Adds noise uniform in `[-amplitude, amplitude]³` to each vertex except where `keep(v)`.
/// Every vertex draws its numbers, so a vertex's offset does not depend on `keep`.
pub fn add_noise(positions: &mut [DVec3], amplitude: f64, seed: u64, keep: impl Fn(usize) -> bool) {
    let mut noise = Noise::new(seed);
    for (v, p) in positions.iter_mut().enumerate() {
        let d = DVec3::new(
            noise.uniform(-amplitude, amplitude),
            noise.uniform(-amplitude, amplitude),
            noise.uniform(-amplitude, amplitude),
        );
        if !keep(v) {
            *p += d;
        }
    }
}

/// Translational dome rise·(1 − ½(2x/span_x)² − ½(2y/span_y)²): an elliptic paraboloid, the
/// sum of a function of x and one of y, so its grid quads are exactly planar (a PQ mesh).
/// Height `rise` at the centre, `rise/2` at mid-edges, 0 at the corners: the edges are arches.
pub fn translational_dome_height(span_x: f64, span_y: f64, rise: f64) -> impl Fn(f64, f64) -> f64 {
    move |x, y| {
        let (u, v) = (2.0 * x / span_x, 2.0 * y / span_y);
        rise * (1.0 - 0.5 * u * u - 0.5 * v * v)
    }
}

/// The benchmark/test dome: n×n quad faces over a square of side `span` on the translational
/// dome of rise `span/5` (so a planar-quad solution exists next to it: a dome whose whole
/// boundary is flat and fixed admits no planar quads but the flat plane), interior vertices
/// perturbed by noise of amplitude 0.1 × (span/n); boundary vertices exact.
pub fn noisy_quad_dome(n: usize, span: f64, seed: u64) -> MeshData {
    noisy_dome(n, span, 0.1, seed)
}

/// [`noisy_quad_dome`] with noise of amplitude `noise` × (span/n) in every coordinate of the
/// interior vertices (the benchmark family uses 0.05, 0.1 and 0.2).
pub fn noisy_dome(n: usize, span: f64, noise: f64, seed: u64) -> MeshData {
    let mut data = quad_grid(n, n, span, span);
    lift(&mut data, translational_dome_height(span, span, span / 5.0));
    let mesh = &data.mesh;
    add_noise(&mut data.positions, noise * span / n as f64, seed, |v| {
        mesh.is_boundary_vertex(v)
    });
    data
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::PolyMesh;
    use std::f64::consts::PI;

    fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs()
    }

    /// (V, E, F, χ, boundary loop lengths)
    fn census(m: &PolyMesh) -> (usize, usize, usize, i64, Vec<usize>) {
        let loops = m.boundary_loops().iter().map(Vec::len).collect();
        (
            m.n_vertices(),
            m.n_edges(),
            m.n_faces(),
            m.euler_characteristic(),
            loops,
        )
    }

    /// Signed area of a loop projected on xy (positive = CCW seen from +z).
    fn signed_xy_area(p: &[DVec3], lp: &[usize]) -> f64 {
        let n = lp.len();
        (0..n)
            .map(|k| p[lp[k]].truncate().perp_dot(p[lp[(k + 1) % n]].truncate()))
            .sum::<f64>()
            / 2.0
    }

    #[test]
    fn grid_layout_counts_and_area() {
        let d = quad_grid(4, 2, 2.0, 1.0);
        // E = nx(ny+1) + ny(nx+1) = 12 + 10.
        assert_eq!(census(&d.mesh), (15, 22, 8, 1, vec![12]));
        assert!(d.mesh.is_quad_mesh());
        assert_eq!(d.positions[0], DVec3::new(-1.0, -0.5, 0.0));
        assert_eq!(d.positions[1 + 5], DVec3::new(-0.5, 0.0, 0.0));
        assert_eq!(d.positions[14], DVec3::new(1.0, 0.5, 0.0));
        assert_eq!(d.mesh.face(5), &[6, 7, 12, 11]);
        assert_eq!(d.total_area(), 2.0);
        assert_eq!(
            d.bounding_box(),
            (DVec3::new(-1.0, -0.5, 0.0), DVec3::new(1.0, 0.5, 0.0))
        );
        for f in 0..d.mesh.n_faces() {
            assert_eq!(d.mesh.face_normal(&d.positions, f), DVec3::Z);
        }
        assert!(signed_xy_area(&d.positions, &d.mesh.boundary_loops()[0]) > 0.0);
    }

    #[test]
    fn height_fields() {
        let mut d = quad_grid(4, 4, 8.0, 4.0);
        lift(&mut d, dome_height(8.0, 4.0, 1.5));
        for v in 0..d.mesh.n_vertices() {
            if d.mesh.is_boundary_vertex(v) {
                assert_eq!(d.positions[v].z, 0.0);
            }
        }
        assert_eq!(d.positions[12].z, 1.5); // centre (i, j) = (2, 2)
        // (x, y) = (2, 1): 1.5 · (1 - 1/4) · (1 - 1/4).
        assert_eq!(d.positions[3 + 3 * 5].z, 1.5 * 0.75 * 0.75);
        for f in 0..d.mesh.n_faces() {
            assert!(d.mesh.face_normal(&d.positions, f).z > 0.0);
        }
        assert_eq!(paraboloid_height(2.0, -4.0)(3.0, 0.5), 0.5 * (18.0 - 1.0));
        assert_eq!(hypar_height(0.5)(3.0, -2.0), -3.0);
    }

    /// Which diagonal cell (i, j) of an nx-wide grid got: true for (i,j)-(i+1,j+1).
    fn rising_diagonal(m: &PolyMesh, nx: usize, i: usize, j: usize) -> bool {
        let v = |i: usize, j: usize| i + j * (nx + 1);
        let rising = m.find_edge(v(i, j), v(i + 1, j + 1)).is_some();
        let falling = m.find_edge(v(i + 1, j), v(i, j + 1)).is_some();
        assert!(
            rising != falling,
            "cell ({i}, {j}) must have exactly one diagonal"
        );
        rising
    }

    #[test]
    fn triangulated_grid_alternates_diagonals() {
        // Even nx: face-index parity would give stripes here, not a checkerboard.
        let (nx, ny) = (4, 3);
        let quads = quad_grid(nx, ny, 4.0, 3.0);
        let tri = triangulate_quads(&quads);
        let m = &tri.mesh;
        assert!(m.is_triangle_mesh());
        assert_eq!(census(m), (20, 31 + 12, 24, 1, vec![14]));
        assert_eq!(tri.total_area(), 12.0);
        for j in 0..ny {
            for i in 0..nx {
                let d = rising_diagonal(m, nx, i, j);
                assert_eq!(d, (i + j) % 2 == 0, "cell ({i}, {j})");
                if i + 1 < nx {
                    assert_ne!(d, rising_diagonal(m, nx, i + 1, j));
                }
                if j + 1 < ny {
                    assert_ne!(d, rising_diagonal(m, nx, i, j + 1));
                }
            }
        }
        for f in 0..m.n_faces() {
            assert_eq!(m.face_normal(&tri.positions, f), DVec3::Z);
        }
    }

    #[test]
    fn triangulate_mixed_and_non_bipartite() {
        // Pentagon + triangle: 3 + 1 triangles, one new diagonal per extra triangle.
        let p = [[0., 0.], [2., 0.], [3., 1.], [1., 2.], [-1., 1.], [3., -1.]]
            .map(|[x, y]| DVec3::new(x, y, 0.0))
            .to_vec();
        let d = MeshData::new(p, &[vec![0, 1, 2, 3, 4], vec![1, 5, 2]]).unwrap();
        let t = triangulate_quads(&d);
        assert_eq!(census(&t.mesh), (6, 9, 4, 1, vec![6]));
        assert_eq!(t.mesh.face(3), &[1, 5, 2]);
        assert!((t.total_area() - d.total_area()).abs() < 1e-15);
        // A 3 × 4 closed torus: quads cannot be 2-coloured around the odd direction.
        let torus = torus_patch(3.0, 1.0, (0.0, TAU), (0.0, TAU), 3, 4);
        let t = triangulate_quads(&torus);
        assert_eq!(census(&t.mesh), (12, 36, 24, 0, vec![]));
        // Face-parity fallback: quad 0 is cut along its corners a-c, quad 1 along b-d.
        assert_eq!(t.mesh.face(0), &[0, 1, 4]);
        assert_eq!(t.mesh.face(2), &[1, 2, 4]);
    }

    #[test]
    fn disk_counts_area_normals() {
        let (r, rings, seg) = (2.0, 3, 8);
        let d = disk(r, rings, seg);
        // F = seg (centre fan) + 2·seg·(rings-1); E = V + F - 1.
        assert_eq!(census(&d.mesh), (25, 64, 40, 1, vec![8]));
        assert_eq!(d.mesh.valence(0), 8);
        assert_eq!(d.mesh.boundary_loops()[0], (17..25).collect::<Vec<_>>());
        // The rings' vertices lie on common rays: the area is the outer regular polygon.
        let polygon = 0.5 * seg as f64 * r * r * (TAU / seg as f64).sin();
        assert!(rel(d.total_area(), polygon) < 1e-14);
        for f in 0..d.mesh.n_faces() {
            assert!((d.mesh.face_normal(&d.positions, f) - DVec3::Z).length() < 1e-14);
        }
    }

    #[test]
    fn annulus_counts_loops_area() {
        let (ri, ro, rings, seg) = (1.0, 3.0, 2, 12);
        let d = annulus(ri, ro, rings, seg);
        assert_eq!(census(&d.mesh), (36, 60, 24, 0, vec![12, 12]));
        let loops = d.mesh.boundary_loops();
        // Loops follow the faces: the outer one CCW, the hole CW.
        let areas: Vec<f64> = loops
            .iter()
            .map(|l| signed_xy_area(&d.positions, l))
            .collect();
        let poly = |r: f64| 0.5 * seg as f64 * r * r * (TAU / seg as f64).sin();
        let (outer, inner) = if areas[0] > 0.0 {
            (areas[0], areas[1])
        } else {
            (areas[1], areas[0])
        };
        assert!(rel(outer, poly(ro)) < 1e-14 && rel(-inner, poly(ri)) < 1e-14);
        assert!(rel(d.total_area(), poly(ro) - poly(ri)) < 1e-13);
        for f in 0..d.mesh.n_faces() {
            assert!((d.mesh.face_normal(&d.positions, f) - DVec3::Z).length() < 1e-14);
        }
    }

    /// Each face normal points away from the z axis (radially outward).
    fn assert_outward_from_axis(d: &MeshData) {
        for f in 0..d.mesh.n_faces() {
            let c = d.mesh.face_centroid(&d.positions, f);
            let n = d.mesh.face_normal(&d.positions, f);
            assert!(n.truncate().dot(c.truncate()) > 0.0, "face {f}");
        }
    }

    #[test]
    fn cylinder_patch_area_converges() {
        let (r, h, angle) = (2.0, 3.0, PI / 2.0);
        let d = cylinder_patch(r, h, angle, 6, 4);
        assert_eq!(census(&d.mesh), (35, 58, 24, 1, vec![20]));
        // Planar rectangles: chord 2r·sin(Δ/2) times h per column.
        let exact = 6.0 * 2.0 * r * (angle / 12.0).sin() * h;
        assert!(rel(d.total_area(), exact) < 1e-14);
        assert_outward_from_axis(&d);
        // Centred on +x, symmetric in y.
        assert!((d.positions[0].y + d.positions[6].y).abs() < 1e-15);
        assert_eq!(d.positions[3], DVec3::new(r, 0.0, 0.0));
        let smooth = r * angle * h;
        let errs: Vec<f64> = [8, 32, 128]
            .iter()
            .map(|&n| rel(cylinder_patch(r, h, angle, n, 2).total_area(), smooth))
            .collect();
        assert!(
            errs[0] > errs[1] && errs[1] > errs[2] && errs[2] < 1e-5,
            "{errs:?}"
        );
    }

    #[test]
    fn closed_cylinder_is_a_tube() {
        let d = cylinder_patch(1.0, 1.0, TAU, 16, 3);
        assert_eq!(census(&d.mesh), (64, 112, 48, 0, vec![16, 16]));
        assert_outward_from_axis(&d);
    }

    #[test]
    fn cone_frustum_area_and_orientation() {
        let (rb, rt, h, angle) = (3.0, 1.0, 2.0, 2.0);
        let d = cone_frustum_patch(rb, rt, h, angle, 256, 4);
        assert_eq!(d.mesh.euler_characteristic(), 1);
        assert!(d.mesh.is_quad_mesh());
        assert_eq!(d.positions[128], DVec3::new(rb, 0.0, 0.0));
        assert_eq!(d.positions[128 + 4 * 257], DVec3::new(rt, 0.0, h));
        let smooth = angle * 0.5 * (rb + rt) * ((rb - rt).powi(2) + h * h).sqrt();
        assert!(rel(d.total_area(), smooth) < 1e-4);
        assert_outward_from_axis(&d);
    }

    #[test]
    fn closed_torus() {
        let (big, small) = (3.0, 1.0);
        let d = torus_patch(big, small, (0.0, TAU), (0.0, TAU), 48, 24);
        assert_eq!(census(&d.mesh), (1152, 2304, 1152, 0, vec![]));
        assert!(d.mesh.is_closed());
        assert!((0..d.mesh.n_vertices()).all(|v| d.mesh.valence(v) == 4));
        let smooth = 4.0 * PI * PI * big * small;
        assert!(rel(d.total_area(), smooth) < 1e-2);
        // Outward: away from the tube's centre circle.
        for f in 0..d.mesh.n_faces() {
            let c = d.mesh.face_centroid(&d.positions, f);
            let centre = big * c.truncate().normalize().extend(0.0);
            assert!(d.mesh.face_normal(&d.positions, f).dot(c - centre) > 0.0);
        }
    }

    #[test]
    fn open_torus_patch() {
        let d = torus_patch(3.0, 1.0, (0.0, PI), (-1.0, 1.0), 6, 4);
        assert_eq!(census(&d.mesh), (35, 58, 24, 1, vec![20]));
        // Half turn in u but full in v: a half tube with two circular ends.
        let d = torus_patch(3.0, 1.0, (0.0, PI), (-PI, PI), 6, 4);
        assert_eq!(census(&d.mesh), (28, 52, 24, 0, vec![4, 4]));
    }

    #[test]
    fn sphere_patch_on_sphere_outward_area() {
        let r = 2.0;
        let d = sphere_patch(r, 32);
        assert_eq!(
            census(&d.mesh),
            (33 * 33, 2 * 32 * 33, 32 * 32, 1, vec![128])
        );
        assert!(
            d.positions
                .iter()
                .all(|p| (p.length() - r).abs() < 1e-14 && p.z > 0.0)
        );
        // Solid angle of a square of half-side a at distance d: 4 asin(a² / (a² + d²)).
        let cap = r * r * 4.0 * (0.25f64 / 1.25).asin();
        let area = d.total_area();
        assert!(area < cap && rel(area, cap) < 1e-3, "{area} vs {cap}");
        for f in 0..d.mesh.n_faces() {
            let c = d.mesh.face_centroid(&d.positions, f);
            assert!(d.mesh.face_normal(&d.positions, f).dot(c) > 0.0);
        }
    }

    #[test]
    fn noise_is_deterministic() {
        let draw = |seed| {
            let mut n = Noise::new(seed);
            (0..1000).map(|_| n.next_f64()).collect::<Vec<_>>()
        };
        let a = draw(7);
        assert_eq!(a, draw(7));
        assert!(a.iter().zip(draw(8)).all(|(x, y)| *x != y));
        assert!(a.iter().all(|x| (0.0..1.0).contains(x)));
        let mean = a.iter().sum::<f64>() / 1000.0;
        assert!((mean - 0.5).abs() < 0.05, "{mean}");
        // Reference splitmix64 output for seed 0.
        assert_eq!(Noise::new(0).next_u64(), 0xE220_A839_7B1D_CDAF);
        let mut n = Noise::new(1);
        assert!(
            (0..100)
                .map(|_| n.uniform(-2.0, 3.0))
                .all(|x| (-2.0..3.0).contains(&x))
        );
    }

    #[test]
    fn add_noise_respects_keep_and_amplitude() {
        let base = vec![DVec3::ONE; 50];
        let mut p = base.clone();
        add_noise(&mut p, 0.25, 3, |v| v % 5 == 0);
        let mut all = base.clone();
        add_noise(&mut all, 0.25, 3, |_| false);
        for v in 0..50 {
            let d = p[v] - base[v];
            if v % 5 == 0 {
                assert_eq!(d, DVec3::ZERO);
            } else {
                assert!(d.abs().max_element() <= 0.25 + 1e-15 && d != DVec3::ZERO);
                assert_eq!(p[v], all[v]); // offsets do not depend on `keep`
            }
        }
    }

    #[test]
    fn noisy_dome_keeps_boundary_exact() {
        let (n, span) = (10, 20.0);
        let d = noisy_quad_dome(n, span, 42);
        assert_eq!(d.positions, noisy_quad_dome(n, span, 42).positions);
        assert_ne!(d.positions, noisy_quad_dome(n, span, 43).positions);
        let mut clean = quad_grid(n, n, span, span);
        lift(
            &mut clean,
            translational_dome_height(span, span, span / 5.0),
        );
        assert_eq!(clean.positions[60].z, 4.0); // centre vertex (5, 5)
        let amp = 0.1 * span / n as f64;
        for v in 0..d.mesh.n_vertices() {
            let dv = d.positions[v] - clean.positions[v];
            if d.mesh.is_boundary_vertex(v) {
                assert_eq!(dv, DVec3::ZERO);
            } else {
                // (clean + noise) - clean may round one ulp past the amplitude.
                assert!(dv != DVec3::ZERO && dv.abs().max_element() <= amp + 1e-14);
            }
        }
    }

    #[test]
    fn translational_dome_grid_is_a_planar_quad_mesh() {
        let (n, span) = (8, 20.0);
        let mut d = quad_grid(n, n, span, span);
        lift(&mut d, translational_dome_height(span, span, 4.0));
        assert_eq!(d.positions[0].z, 0.0); // corner
        assert_eq!(d.positions[n / 2].z, 2.0); // mid-edge
        for f in 0..d.mesh.n_faces() {
            let q: Vec<DVec3> = d.mesh.face(f).iter().map(|&v| d.positions[v]).collect();
            let vol = (q[1] - q[0]).cross(q[2] - q[0]).dot(q[3] - q[0]);
            assert!(vol.abs() < 1e-12, "face {f}: {vol}");
        }
        // The product dome (flat boundary) is not: its quads are twisted.
        let mut p = quad_grid(n, n, span, span);
        lift(&mut p, dome_height(span, span, 4.0));
        let q: Vec<DVec3> = p.mesh.face(0).iter().map(|&v| p.positions[v]).collect();
        assert!((q[1] - q[0]).cross(q[2] - q[0]).dot(q[3] - q[0]).abs() > 1e-3);
    }
}
