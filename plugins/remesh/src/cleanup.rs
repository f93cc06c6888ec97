//! Quad cleanup after extraction: more quads by local, geometry-aware rewrites of the face
//! list, without moving or adding vertices.
//!
//! - An even face of six or more sides is cut into quads by diagonals (a dynamic program
//!   that maximizes the worst quad's smallest corner angle).
//! - Two odd faces across an interior edge are merged into one even face and cut the same
//!   way, best pairs first, when every resulting quad is convex with corners of at least 25°.
//! - A lone odd face stays: it cannot become quads without a new vertex.
//!
//! Faces keep their orientation; the only new edges are diagonals inside former faces, and
//! a diagonal that is already an edge elsewhere is never used, so a manifold input stays
//! manifold.

use std::collections::HashMap;
use std::f64::consts::PI;

use glam::DVec3;

/// Smallest corner angle a quad made here may have, unless a face has to be split anyway.
const MIN_ANGLE: f64 = 25.0 * PI / 180.0;
/// Largest polygon the split program takes: it weighs O(n⁴) candidate quads.
const MAX_SPLIT_DEGREE: usize = 64;
/// A corner turns left (convex) when sin(turn) exceeds this; keeps flat corners out.
const CONVEX_EPS: f64 = 1e-9;
/// Puts every non-convex quad below every convex one, so a forced split still prefers convex.
const NON_CONVEX_PENALTY: f64 = 4.0;
/// Owner of a directed edge that appears in more than one face (invalid input): never merged.
const AMBIGUOUS: usize = usize::MAX;

/// Rewrites a polygon mesh's faces into (almost) only quads without moving or adding vertices.
/// `positions`/`normals` per vertex (normals: unit surface normals, used for orientation/convexity
/// in each face's tangent plane).
/// Faces are CCW around the normals, form a manifold (each directed edge at most once).
///
/// Even faces of degree ≥ 6 are split into quads; pairs of odd faces across an interior edge
/// are merged and split, best first, when all quads are convex with corners ≥ 25°. An even face
/// without a good split stays whole if its degree is at most `max_degree`, else takes its best
/// split. Faces with repeated or out-of-range vertices are passed through untouched; the output
/// keeps the input's face order (a face's pieces take its place; a merged pair takes the place of
/// its first face).
pub fn quadrangulate(
    positions: &[DVec3],
    normals: &[DVec3],
    faces: Vec<Vec<usize>>,
    max_degree: usize,
) -> Vec<Vec<usize>> {
    // Mismatched normals are ignored rather than trusted: each quad then uses its own plane.
    let normals = if normals.len() == positions.len() {
        normals
    } else {
        &[]
    };
    let geo = Geometry { positions, normals };
    let mut work = Work::new(faces, positions.len());
    work.split_even_faces(&geo, max_degree);
    work.merge_odd_pairs(&geo);
    work.slots.into_iter().flatten().collect()
}

/// Positions and (possibly empty) vertex normals.
struct Geometry<'a> {
    positions: &'a [DVec3],
    normals: &'a [DVec3],
}

impl Geometry<'_> {
    /// The tangent-plane normal of a small polygon: the mean vertex normal, or the polygon's
    /// own (Newell) normal where normals are missing or cancel out.
    fn plane_normal(&self, verts: &[usize]) -> Option<DVec3> {
        if !self.normals.is_empty() {
            let sum: DVec3 = verts.iter().map(|&v| self.normals[v]).sum();
            if sum.is_finite() && sum.length() > 1e-6 {
                return Some(sum.normalize());
            }
        }
        let centre = verts.iter().map(|&v| self.positions[v]).sum::<DVec3>() / verts.len() as f64;
        let newell: DVec3 = (0..verts.len())
            .map(|k| {
                let a = self.positions[verts[k]] - centre;
                let b = self.positions[verts[(k + 1) % verts.len()]] - centre;
                a.cross(b)
            })
            .sum();
        let n = newell.normalize_or_zero();
        (n != DVec3::ZERO && n.is_finite()).then_some(n)
    }

    /// Quality of the quad `q` (CCW): its smallest corner angle (radians) when convex in its
    /// tangent plane, that minus [`NON_CONVEX_PENALTY`] when not, −∞ when degenerate.
    fn quad_score(&self, q: [usize; 4]) -> f64 {
        let Some(n) = self.plane_normal(&q) else {
            return f64::NEG_INFINITY;
        };
        let p = q.map(|v| self.positions[v]);
        let mut min_angle = PI;
        let mut convex = true;
        for c in 0..4 {
            let e0 = p[c] - p[(c + 3) % 4];
            let e1 = p[(c + 1) % 4] - p[c];
            let scale = e0.length() * e1.length();
            // `!(x > 0)` also catches NaN from non-finite positions.
            if !(scale > 0.0 && scale.is_finite()) {
                return f64::NEG_INFINITY;
            }
            let cross = e0.cross(e1);
            convex &= cross.dot(n) > CONVEX_EPS * scale;
            // Interior angle between the sides leaving the corner, as the metrics measure it.
            min_angle = min_angle.min(cross.length().atan2(-e0.dot(e1)));
        }
        match (min_angle.is_finite(), convex) {
            (false, _) => f64::NEG_INFINITY,
            (true, true) => min_angle,
            (true, false) => min_angle - NON_CONVEX_PENALTY,
        }
    }
}

/// A split of a polygon into quads: corners are positions in the polygon, CCW.
struct Split {
    score: f64,
    quads: Vec<[usize; 4]>,
}

impl Split {
    fn is_good(&self) -> bool {
        self.score >= MIN_ANGLE
    }

    /// The quads as vertex lists of `poly`.
    fn faces(&self, poly: &[usize]) -> Vec<Vec<usize>> {
        self.quads
            .iter()
            .map(|q| q.iter().map(|&k| poly[k]).collect())
            .collect()
    }
}

/// The split of the even polygon `poly` (CCW vertex ids) into quads that maximizes the worst
/// quad score, with no diagonal for which `has_edge` holds; `None` when there is none.
///
/// Dynamic program over chords: `best[i][j]` (j − i odd) is the best split of the sub-polygon
/// `i..=j` closed by the chord j→i, whose one quad on that chord is `(i, k, l, j)`.
fn best_split(
    poly: &[usize],
    geo: &Geometry,
    has_edge: impl Fn(usize, usize) -> bool,
) -> Option<Split> {
    let n = poly.len();
    if n < 4 || n % 2 == 1 || n > MAX_SPLIT_DEGREE {
        return None;
    }
    let at = |i: usize, j: usize| i * n + j;
    let mut best = vec![f64::NEG_INFINITY; n * n];
    let mut choice = vec![(0, 0); n * n];
    for i in 0..n - 1 {
        best[at(i, i + 1)] = f64::INFINITY; // a polygon side: nothing to split
    }
    for span in (3..n).step_by(2) {
        for i in 0..n - span {
            let j = i + span;
            // A chord shorter than the whole polygon is a new diagonal; an existing edge
            // there would be shared by three or four faces.
            if span < n - 1 && has_edge(poly[i], poly[j]) {
                continue;
            }
            let (mut top, mut arg) = (f64::NEG_INFINITY, (0, 0));
            for k in (i + 1..j - 1).step_by(2) {
                for l in (k + 1..j).step_by(2) {
                    let sub = best[at(i, k)].min(best[at(k, l)]).min(best[at(l, j)]);
                    if sub <= top {
                        continue;
                    }
                    let q = geo.quad_score([poly[i], poly[k], poly[l], poly[j]]);
                    if q.min(sub) > top {
                        (top, arg) = (q.min(sub), (k, l));
                    }
                }
            }
            best[at(i, j)] = top;
            choice[at(i, j)] = arg;
        }
    }
    let score = best[at(0, n - 1)];
    if score == f64::NEG_INFINITY || score.is_nan() {
        return None;
    }
    let mut quads = Vec::with_capacity((n - 2) / 2);
    let mut stack = vec![(0, n - 1)];
    while let Some((i, j)) = stack.pop() {
        if j - i > 1 {
            let (k, l) = choice[at(i, j)];
            quads.push([i, k, l, j]);
            stack.extend([(i, k), (k, l), (l, j)]);
        }
    }
    quads.sort_unstable();
    Some(Split { score, quads })
}

/// The mesh being rewritten: one slot per input face, holding the faces that replace it.
struct Work {
    slots: Vec<Vec<Vec<usize>>>,
    /// Slot still holds its single, valid, odd input face.
    odd: Vec<bool>,
    /// Directed edge → slot of its face. Only ever looked up, never iterated.
    owner: HashMap<(usize, usize), usize>,
}

impl Work {
    fn new(faces: Vec<Vec<usize>>, n_vertices: usize) -> Self {
        let mut owner = HashMap::new();
        for (s, face) in faces.iter().enumerate() {
            for e in directed_edges(face) {
                owner.entry(e).and_modify(|o| *o = AMBIGUOUS).or_insert(s);
            }
        }
        let odd = faces
            .iter()
            .map(|f| f.len() % 2 == 1 && is_valid(f, n_vertices))
            .collect();
        let slots = faces.into_iter().map(|f| vec![f]).collect();
        Work { slots, odd, owner }
    }

    fn has_edge(&self, a: usize, b: usize) -> bool {
        self.owner.contains_key(&(a, b)) || self.owner.contains_key(&(b, a))
    }

    /// Rule 1 and 3: even faces of six or more sides become quads when a good split exists,
    /// or when they are too large to keep.
    fn split_even_faces(&mut self, geo: &Geometry, max_degree: usize) {
        let n_vertices = geo.positions.len();
        for s in 0..self.slots.len() {
            let face = &self.slots[s][0];
            if face.len() < 6 || face.len() % 2 == 1 || !is_valid(face, n_vertices) {
                continue;
            }
            let Some(split) = best_split(face, geo, |a, b| self.has_edge(a, b)) else {
                continue;
            };
            if split.is_good() || face.len() > max_degree {
                let pieces = split.faces(face);
                self.replace(&[s], s, pieces);
            }
        }
    }

    /// Rule 2: merges odd pairs in rounds, best first, until no good merge is left.
    fn merge_odd_pairs(&mut self, geo: &Geometry) {
        loop {
            let mut candidates = self.merge_candidates(geo);
            if candidates.is_empty() {
                return;
            }
            candidates.sort_by(|a, b| b.score.total_cmp(&a.score).then(a.key.cmp(&b.key)));
            let mut used = vec![false; self.slots.len()];
            for c in candidates {
                let (f, g, u, v) = c.key;
                if used[f] || used[g] {
                    continue;
                }
                // Earlier merges of this round add diagonals, which may forbid this split or
                // worsen it; a worse one waits for the next round's ranking.
                let Some((poly, split)) = self.merge(geo, f, g, (u, v)) else {
                    continue;
                };
                if split.score < c.score {
                    continue;
                }
                let pieces = split.faces(&poly);
                self.replace(&[f, g], f, pieces);
                (used[f], used[g]) = (true, true);
                (self.odd[f], self.odd[g]) = (false, false);
            }
        }
    }

    /// Every good merge of two odd faces, keyed `(first slot, second slot, edge)`.
    fn merge_candidates(&self, geo: &Geometry) -> Vec<Candidate> {
        let mut out = Vec::new();
        for f in (0..self.slots.len()).filter(|&f| self.odd[f]) {
            for (u, v) in directed_edges(&self.slots[f][0]) {
                let Some(&g) = self.owner.get(&(v, u)) else {
                    continue;
                };
                if g == AMBIGUOUS || g <= f || !self.odd[g] {
                    continue;
                }
                if let Some((_, split)) = self.merge(geo, f, g, (u, v)) {
                    out.push(Candidate {
                        score: split.score,
                        key: (f, g, u, v),
                    });
                }
            }
        }
        out
    }

    /// The polygon of odd faces `f` ∋ u→v and `g` ∋ v→u without their shared edge, and its
    /// best split, when that split is good.
    fn merge(
        &self,
        geo: &Geometry,
        f: usize,
        g: usize,
        (u, v): (usize, usize),
    ) -> Option<(Vec<usize>, Split)> {
        // Exactly these two faces on the edge, each once (rules out invalid input too).
        if self.owner.get(&(u, v)) != Some(&f) || self.owner.get(&(v, u)) != Some(&g) {
            return None;
        }
        let poly = merged_polygon(&self.slots[f][0], &self.slots[g][0], (u, v))?;
        let split = best_split(&poly, geo, |a, b| self.has_edge(a, b))?;
        split.is_good().then_some((poly, split))
    }

    /// Replaces the faces of `old` slots by `pieces`, stored in slot `into`.
    fn replace(&mut self, old: &[usize], into: usize, pieces: Vec<Vec<usize>>) {
        for &s in old {
            for face in std::mem::take(&mut self.slots[s]) {
                for e in directed_edges(&face) {
                    if self.owner.get(&e) == Some(&s) {
                        self.owner.remove(&e);
                    }
                }
            }
        }
        for face in &pieces {
            for e in directed_edges(face) {
                self.owner.insert(e, into);
            }
        }
        self.slots[into] = pieces;
    }
}

/// A possible merge, ranked by the worst quad of its split.
struct Candidate {
    score: f64,
    key: (usize, usize, usize, usize),
}

/// `a` ∋ u→v and `b` ∋ v→u glued along that edge and without it: `a` from v round to u, then
/// `b` from u round to just before v. `None` if a vertex would appear twice (the faces share
/// more than that edge).
fn merged_polygon(a: &[usize], b: &[usize], (u, v): (usize, usize)) -> Option<Vec<usize>> {
    let ia = a.iter().position(|&x| x == v)?;
    let ib = b.iter().position(|&x| x == u)?;
    let poly: Vec<usize> = (0..a.len())
        .map(|k| a[(ia + k) % a.len()])
        .chain((1..b.len() - 1).map(|k| b[(ib + k) % b.len()]))
        .collect();
    let mut sorted = poly.clone();
    sorted.sort_unstable();
    sorted.windows(2).all(|w| w[0] != w[1]).then_some(poly)
}

/// Directed edges `face[k] → face[k+1]`.
fn directed_edges(face: &[usize]) -> impl Iterator<Item = (usize, usize)> + '_ {
    (0..face.len()).map(move |k| (face[k], face[(k + 1) % face.len()]))
}

/// At least three distinct, in-range vertices: a face this module may rewrite.
fn is_valid(face: &[usize], n_vertices: usize) -> bool {
    let mut sorted = face.to_vec();
    sorted.sort_unstable();
    face.len() >= 3
        && sorted.last().is_some_and(|&v| v < n_vertices)
        && sorted.windows(2).all(|w| w[0] != w[1])
}

#[cfg(test)]
mod tests {
    use super::*;
    use nervi_core::mesh::MeshData;
    use nervi_core::mesh::primitives::quad_grid;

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

    fn min_angle_deg(p: &[DVec3], face: &[usize]) -> f64 {
        (0..face.len())
            .map(|k| {
                let n = face.len();
                let x = p[face[(k + n - 1) % n]] - p[face[k]];
                let y = p[face[(k + 1) % n]] - p[face[k]];
                x.cross(y).length().atan2(x.dot(y)).to_degrees()
            })
            .fold(180.0, f64::min)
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

    /// Half the sum of Newell vectors: for a fixed boundary it does not depend on the tiling.
    fn vector_area(p: &[DVec3], faces: &[Vec<usize>]) -> DVec3 {
        faces
            .iter()
            .flat_map(|f| directed_edges(f))
            .map(|(a, b)| p[a].cross(p[b]))
            .sum::<DVec3>()
            / 2.0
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
}
