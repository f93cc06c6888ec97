//! Quad cleanup after extraction: more quads by local, geometry-aware rewrites of the face
//! list, without moving or adding vertices.
//!
//! - An even face of six or more sides is cut into quads by diagonals (a dynamic program
//!   that maximizes the worst quad's smallest corner angle).
//! - Two odd faces across an interior edge are merged into one even face and cut the same
//!   way, best pairs first, when every resulting quad is convex with corners of at least 25°.
//! - A lone odd face stays: it cannot become quads without a new vertex.
//!
//! [`repair_parity`] goes further for those lone odd faces: it merges one with the quads along
//! a short dual path to another odd face, or to a boundary edge that gets one new vertex, and
//! cuts the (even) union into quads the same way.
//!
//! Faces keep their orientation; the only new edges are diagonals inside former faces (and the
//! two halves of a boundary edge split by a new vertex), and a diagonal that is already an edge
//! elsewhere is never used, so a manifold input stays manifold.

use std::collections::{HashMap, VecDeque};
use std::f64::consts::PI;

use glam::DVec3;
use nervi_core::mesh::angle_between;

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
/// How far past flat (180°) the corner at a vertex inserted on a boundary edge may bend in: the
/// caller's boundary point may lie slightly inside a concave boundary.
const INSERTED_REFLEX: f64 = 10.0 * PI / 180.0;
/// A longer repair path must beat every simpler one of its odd face by more than this.
const SHORTER_PATH_MARGIN: f64 = 5.0 * PI / 180.0;
/// Scores closer than this rank as equal, so rounding does not decide between mirror images.
const SCORE_QUANTUM: f64 = 1e-9;
/// Partial dual paths explored from one odd face per round (bounds the search on large
/// `max_path`; the breadth-first order keeps the shorter ones).
const MAX_PARTIAL_PATHS: usize = 4096;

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
    let geo = Geometry::new(positions, normals);
    let mut work = Work::new(faces, positions.len());
    work.split_even_faces(&geo, max_degree);
    work.merge_odd_pairs(&geo);
    work.slots.into_iter().flatten().collect()
}

/// Absorbs triangles on the boundary into a neighbouring quad: where a `removable` boundary
/// vertex b (not a corner) lies only on a triangle and a quad that share an edge at b, the two become one quad without b
/// (b was a vertex of the straight boundary the lattice ran into; the boundary keeps its
/// shape, one vertex fewer). Only when that quad's corners are within 25°–155°; best first.
pub fn absorb_boundary_triangles(
    positions: &[DVec3],
    normals: &[DVec3],
    mut faces: Vec<Vec<usize>>,
    removable: &[bool],
) -> Vec<Vec<usize>> {
    let geo = Geometry::new(positions, normals);
    let valid = |f: &[usize]| {
        f.iter()
            .all(|&v| v < positions.len() && v < removable.len())
    };
    let mut around: HashMap<usize, Vec<usize>> = HashMap::new();
    let mut owner: HashMap<(usize, usize), usize> = HashMap::new();
    for (f, face) in faces.iter().enumerate().filter(|(_, f)| valid(f)) {
        for (a, b) in directed_edges(face) {
            around.entry(a).or_default().push(f);
            owner.insert((a, b), f);
        }
    }
    // (score, triangle, quad, the merged quad)
    let mut candidates: Vec<(f64, usize, usize, [usize; 4])> = Vec::new();
    for (t, tri) in faces.iter().enumerate() {
        if tri.len() != 3 || !valid(tri) {
            continue;
        }
        for k in 0..3 {
            let b = tri[k];
            let Some(fs) = around.get(&b) else { continue };
            if !removable[b] || fs.len() != 2 {
                continue;
            }
            let q = if fs[0] == t { fs[1] } else { fs[0] };
            if faces[q].len() != 4 {
                continue;
            }
            // The shared edge at b, either way round.
            let (prev, next) = (tri[(k + 2) % 3], tri[(k + 1) % 3]);
            let shared = [(b, next), (prev, b)]
                .into_iter()
                .find(|&(u, v)| owner.get(&(v, u)) == Some(&q));
            let Some(edge) = shared else { continue };
            let Some(poly) = merged_polygon(tri, &faces[q], edge) else {
                continue;
            };
            let quad: Vec<usize> = poly.into_iter().filter(|&v| v != b).collect();
            let Ok(quad) = <[usize; 4]>::try_from(quad) else {
                continue;
            };
            let score = geo.quad_score(quad);
            if score >= MIN_ANGLE {
                candidates.push((score, t, q, quad));
            }
        }
    }
    candidates.sort_by(|a, b| b.0.total_cmp(&a.0).then((a.1, a.2).cmp(&(b.1, b.2))));
    let mut used = vec![false; faces.len()];
    let mut gone = vec![false; faces.len()];
    for (_, t, q, quad) in candidates {
        if used[t] || used[q] {
            continue;
        }
        used[t] = true;
        used[q] = true;
        gone[t] = true;
        faces[q] = quad.to_vec();
    }
    faces
        .into_iter()
        .zip(gone)
        .filter(|(_, g)| !g)
        .map(|(f, _)| f)
        .collect()
}

/// Collapses a boundary edge of odd faces (triangles, pentagons): its two ends become one
/// vertex (at `boundary_point(u, v)`, or on the end that is a `corner`); a triangle vanishes, a
/// pentagon becomes a quad, the neighbours keep their degree — a lattice line that ended on the
/// boundary now ends in a boundary vertex. Only where the two ends share no neighbour but a
/// triangle's apex, and every quad around keeps its corners within 25°–155°; best first.
/// Moves `positions`.
pub fn collapse_odd_boundary_edges(
    positions: &mut [DVec3],
    normals: &[DVec3],
    mut faces: Vec<Vec<usize>>,
    removable: &[bool],
    corner: &[bool],
    boundary_point: &dyn Fn(usize, usize) -> DVec3,
) -> Vec<Vec<usize>> {
    let n = positions.len();
    let valid = |f: &[usize]| {
        f.iter()
            .all(|&v| v < n && v < removable.len() && v < corner.len())
    };
    let mut directed: HashMap<(usize, usize), usize> = HashMap::new();
    let mut around: Vec<Vec<usize>> = vec![Vec::new(); n];
    let mut neighbours: Vec<Vec<usize>> = vec![Vec::new(); n];
    for (f, face) in faces.iter().enumerate().filter(|(_, f)| valid(f)) {
        for (a, b) in directed_edges(face) {
            directed.insert((a, b), f);
            around[a].push(f);
            neighbours[a].push(b);
            neighbours[b].push(a);
        }
    }
    // (score, triangle, kept vertex, dropped vertex, new position of the kept one)
    let mut candidates: Vec<(f64, usize, usize, usize, DVec3)> = Vec::new();
    for (t, tri) in faces.iter().enumerate() {
        let d = tri.len();
        if !(d == 3 || d == 5) || !valid(tri) {
            continue;
        }
        for k in 0..d {
            let (u, v) = (tri[k], tri[(k + 1) % d]);
            // Both ends on the input boundary (a corner stays where it is), one free to move.
            let on = |x: usize| removable[x] || corner[x];
            if directed.contains_key(&(v, u))
                || !(on(u) && on(v))
                || !(removable[u] || removable[v])
            {
                continue;
            }
            let common = neighbours[u]
                .iter()
                .filter(|x| **x != v && neighbours[v].contains(x))
                .collect::<std::collections::BTreeSet<_>>();
            let apex = (d == 3).then(|| tri[(k + 2) % 3]);
            let link_ok = match apex {
                Some(w) => common.len() == 1 && common.contains(&w),
                None => common.is_empty(),
            };
            if !link_ok {
                continue;
            }
            let (keep, drop, at) = match (removable[u], removable[v]) {
                (true, true) => (u, v, boundary_point(u, v)),
                (false, _) => (u, v, positions[u]),
                (_, false) => (v, u, positions[v]),
            };
            if !at.is_finite() {
                continue;
            }
            let geo = Geometry {
                moved: Some((keep, at)),
                ..Geometry::new(positions, normals)
            };
            let affected: Vec<usize> = around[u]
                .iter()
                .chain(&around[v])
                .copied()
                .filter(|&f| f != t || d > 3)
                .collect::<std::collections::BTreeSet<_>>()
                .into_iter()
                .collect();
            let score = affected
                .iter()
                .map(|&f| {
                    let mut face: Vec<usize> = faces[f]
                        .iter()
                        .map(|&x| if x == drop { keep } else { x })
                        .collect();
                    dedup_cycle(&mut face);
                    match <[usize; 4]>::try_from(face) {
                        Ok(q) => geo.quad_score(q),
                        Err(_) => f64::NEG_INFINITY,
                    }
                })
                .fold(f64::INFINITY, f64::min);
            if score >= MIN_ANGLE {
                candidates.push((score, t, keep, drop, at));
            }
        }
    }
    candidates.sort_by(|a, b| b.0.total_cmp(&a.0).then((a.1, a.2).cmp(&(b.1, b.2))));
    let mut touched = vec![false; faces.len()];
    let mut gone = vec![false; faces.len()];
    for (_, t, keep, drop, at) in candidates {
        let affected: Vec<usize> = around[keep].iter().chain(&around[drop]).copied().collect();
        if affected.iter().any(|&f| touched[f]) {
            continue;
        }
        for &f in &affected {
            touched[f] = true;
            let face = &mut faces[f];
            for x in face.iter_mut() {
                if *x == drop {
                    *x = keep;
                }
            }
            dedup_cycle(face);
        }
        gone[t] = faces[t].len() < 3;
        positions[keep] = at;
    }
    faces
        .into_iter()
        .zip(gone)
        .filter(|(_, g)| !g)
        .map(|(f, _)| f)
        .collect()
}

/// Positions and (possibly empty) vertex normals.
struct Geometry<'a> {
    positions: &'a [DVec3],
    normals: &'a [DVec3],
    /// A vertex not yet inserted on a boundary edge, numbered `positions.len()`: its corner
    /// may be flat, or reflex by up to [`INSERTED_REFLEX`].
    extra: Option<Extra>,
    /// One vertex at a trial position (a candidate collapse), the others where they are.
    moved: Option<(usize, DVec3)>,
}

/// Position and normal of a vertex a candidate would insert.
#[derive(Clone, Copy)]
struct Extra {
    position: DVec3,
    normal: DVec3,
}

impl<'a> Geometry<'a> {
    /// Mismatched normals are ignored rather than trusted: each quad then uses its own plane.
    fn new(positions: &'a [DVec3], normals: &'a [DVec3]) -> Self {
        let normals = if normals.len() == positions.len() {
            normals
        } else {
            &[]
        };
        Geometry {
            positions,
            normals,
            extra: None,
            moved: None,
        }
    }

    fn is_extra(&self, v: usize) -> bool {
        self.extra.is_some() && v == self.positions.len()
    }

    /// Position of `v`, NaN (a degenerate quad) if there is none.
    fn position(&self, v: usize) -> DVec3 {
        if let Some((m, x)) = self.moved
            && m == v
        {
            return x;
        }
        match (self.positions.get(v), self.extra) {
            (Some(&p), _) => p,
            (None, Some(e)) if self.is_extra(v) => e.position,
            _ => DVec3::NAN,
        }
    }

    /// Normal of `v` where normals are given, NaN (ignored) if there is none.
    fn normal(&self, v: usize) -> DVec3 {
        match (self.normals.get(v), self.extra) {
            (Some(&n), _) => n,
            (None, Some(e)) if self.is_extra(v) => e.normal,
            _ => DVec3::NAN,
        }
    }

    /// The tangent-plane normal of a small polygon: the mean vertex normal, or the polygon's
    /// own (Newell) normal where normals are missing or cancel out.
    fn plane_normal(&self, verts: &[usize]) -> Option<DVec3> {
        if !self.normals.is_empty() {
            let sum: DVec3 = verts.iter().map(|&v| self.normal(v)).sum();
            if sum.is_finite() && sum.length() > 1e-6 {
                return Some(sum.normalize());
            }
        }
        let centre = verts.iter().map(|&v| self.position(v)).sum::<DVec3>() / verts.len() as f64;
        let newell: DVec3 = (0..verts.len())
            .map(|k| {
                let a = self.position(verts[k]) - centre;
                let b = self.position(verts[(k + 1) % verts.len()]) - centre;
                a.cross(b)
            })
            .sum();
        let n = newell.normalize_or_zero();
        (n != DVec3::ZERO && n.is_finite()).then_some(n)
    }

    /// Quality of the quad `q` (CCW): min(smallest corner angle, π − largest) (radians) when
    /// convex in its tangent plane, that minus [`NON_CONVEX_PENALTY`] when not, −∞ when degenerate. The corner
    /// at the [`Extra`] vertex counts as convex up to [`INSERTED_REFLEX`] past flat.
    fn quad_score(&self, q: [usize; 4]) -> f64 {
        let Some(n) = self.plane_normal(&q) else {
            return f64::NEG_INFINITY;
        };
        let p = q.map(|v| self.position(v));
        let (mut min_angle, mut max_angle) = (PI, 0.0f64);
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
            let limit = if self.is_extra(q[c]) {
                -INSERTED_REFLEX.sin()
            } else {
                CONVEX_EPS
            };
            convex &= cross.dot(n) > limit * scale;
            // Interior angle between the sides leaving the corner, as the metrics measure it.
            let angle = angle_between(-e0, e1);
            min_angle = min_angle.min(angle);
            max_angle = max_angle.max(angle);
        }
        // A corner near 180° (a triangle with a vertex on one side) is as poor as one near 0°.
        let min_angle = min_angle.min(PI - max_angle);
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
/// more than that edge) or the edge is missing.
fn merged_polygon(a: &[usize], b: &[usize], (u, v): (usize, usize)) -> Option<Vec<usize>> {
    let ia = a.iter().position(|&x| x == v)?;
    let ib = b.iter().position(|&x| x == u)?;
    if a[(ia + a.len() - 1) % a.len()] != u || b[(ib + b.len() - 1) % b.len()] != v {
        return None;
    }
    let poly: Vec<usize> = (0..a.len())
        .map(|k| a[(ia + k) % a.len()])
        .chain((1..b.len() - 1).map(|k| b[(ib + k) % b.len()]))
        .collect();
    let mut sorted = poly.clone();
    sorted.sort_unstable();
    sorted.windows(2).all(|w| w[0] != w[1]).then_some(poly)
}

/// What parity repair did: the faces, and the vertices it inserted on boundary edges.
#[derive(Debug, Clone, PartialEq)]
pub struct Repaired {
    pub faces: Vec<Vec<usize>>,
    /// In insertion order; vertex ids run on from the input's vertex count.
    pub inserted: Vec<Inserted>,
}

/// A vertex inserted on a boundary edge.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Inserted {
    pub vertex: usize,
    /// The boundary edge it splits, endpoints in face order (`edge[0]`, vertex, `edge[1]`).
    pub edge: [usize; 2],
}

/// Makes odd faces even by merging each with the faces along a short dual path (through at most
/// `max_path` quads) to another odd face or to a boundary edge allowed by `boundary_ok(a, b)` (the
/// edge's endpoints, as in the face), then splitting the merged polygon into quads. New vertices
/// on boundary edges are appended to `positions`/`normals` at `boundary_point(a, b)` (the caller
/// projects onto its input boundary) with the normal of the edge's endpoints averaged.
///
/// First runs [`quadrangulate`] (with no degree limit: even faces split only where the split is
/// good). Then, in rounds until nothing changes, every dual path from a lone odd face through
/// quads (shared edges with one face each side) to another odd face, or to a boundary edge (one
/// face) of a quad or of the odd face itself, is a candidate when the union of its faces is a
/// simple polygon whose best split (see [`quadrangulate`]) is good: every quad convex with corners
/// ≥ 25°. A vertex inserted on a boundary edge may have a flat corner (or one reflex by at most
/// 10°). Candidates are applied best first, each face in one merge per round.
///
/// A candidate's length is its number of quads, plus one for an inserted vertex. For each odd
/// face, a candidate loses to a shorter one (or to one as long without a new vertex) whose score is
/// within 5°; one that joins two odd faces is dropped only when it loses at both ends.
///
/// `boundary_point` is called only for candidates being weighed, once per edge; `boundary_ok` and
/// `boundary_point` only see input vertices (an edge touching a new vertex is never split again).
/// Normals that do not match the positions in length are ignored and not extended. Faces with
/// repeated or out-of-range vertices are left alone; with an out-of-range vertex anywhere, no
/// vertex is inserted (its id could be taken). Face order is kept (a merge takes the place of
/// its first face).
pub fn repair_parity(
    positions: &mut Vec<DVec3>,
    normals: &mut Vec<DVec3>,
    faces: Vec<Vec<usize>>,
    max_path: usize,
    boundary_ok: &dyn Fn(usize, usize) -> bool,
    boundary_point: &dyn Fn(usize, usize) -> DVec3,
) -> Repaired {
    let n_input = positions.len();
    let in_range = faces.iter().flatten().all(|&v| v < n_input);
    let mut repair = Repair {
        boundary_ok,
        boundary_point,
        points: HashMap::new(),
        n_input: if in_range { n_input } else { 0 },
        max_path,
        with_normals: normals.len() == n_input,
    };
    let mut faces = quadrangulate(positions, normals, faces, usize::MAX);
    let mut inserted = Vec::new();
    loop {
        let mut work = Work::new(faces, positions.len());
        let changed = repair.round(&mut work, positions, normals, &mut inserted);
        faces = work.slots.into_iter().flatten().collect();
        if !changed {
            return Repaired { faces, inserted };
        }
    }
}

/// The settings and per-edge boundary points of one [`repair_parity`] call.
struct Repair<'a> {
    boundary_ok: &'a dyn Fn(usize, usize) -> bool,
    boundary_point: &'a dyn Fn(usize, usize) -> DVec3,
    /// `boundary_point` per directed edge asked so far. Only looked up, never iterated.
    points: HashMap<(usize, usize), DVec3>,
    /// Edges with both ends below this may get a vertex (0: none may).
    n_input: usize,
    max_path: usize,
    with_normals: bool,
}

/// A merge along a dual path, ranked by the worst quad of its split.
struct PathCandidate {
    score: f64,
    /// Slots in path order: the odd face, the quads, then for an odd end the other odd face.
    path: Vec<usize>,
    /// Union of the path's faces, without the new vertex.
    poly: Vec<usize>,
    /// Boundary edge (as in its face) that gets a new vertex; `None` for an odd end.
    boundary: Option<(usize, usize)>,
}

impl PathCandidate {
    /// (length, new vertices): lexicographically smaller is simpler.
    fn rank(&self) -> (usize, usize) {
        match self.boundary {
            Some(_) => (self.path.len(), 1),
            None => (self.path.len() - 2, 0),
        }
    }

    /// The odd faces this merge makes even.
    fn ends(&self) -> Vec<usize> {
        match self.boundary {
            Some(_) => vec![self.path[0]],
            None => vec![self.path[0], self.path[self.path.len() - 1]],
        }
    }
}

impl Repair<'_> {
    /// One round: all candidates, then the best that fit together. Whether anything changed.
    fn round(
        &mut self,
        work: &mut Work,
        positions: &mut Vec<DVec3>,
        normals: &mut Vec<DVec3>,
        inserted: &mut Vec<Inserted>,
    ) -> bool {
        let mut candidates = Vec::new();
        for s in (0..work.slots.len()).filter(|&s| work.odd[s]) {
            self.search(work, positions, normals, s, &mut candidates);
        }
        let mut candidates = prefer_simple(candidates, work.slots.len());
        let level = |c: &PathCandidate| (c.score / SCORE_QUANTUM).floor();
        candidates.sort_by(|a, b| {
            level(b)
                .total_cmp(&level(a))
                .then(a.rank().cmp(&b.rank()))
                .then(a.path.cmp(&b.path))
                .then(a.boundary.cmp(&b.boundary))
        });
        let mut used = vec![false; work.slots.len()];
        let mut changed = false;
        for c in candidates {
            if c.path.iter().any(|&s| used[s]) {
                continue;
            }
            // Earlier merges of this round add diagonals, which may forbid or worsen this split.
            let Some((poly, split)) = self.evaluate(work, positions, normals, &c.poly, c.boundary)
            else {
                continue;
            };
            if split.score < c.score {
                continue;
            }
            if let Some((a, b)) = c.boundary {
                let extra = self.extra(normals, (a, b));
                inserted.push(Inserted {
                    vertex: positions.len(),
                    edge: [a, b],
                });
                positions.push(extra.position);
                if self.with_normals {
                    normals.push(extra.normal);
                }
            }
            let into = c.path.iter().copied().min().unwrap_or_default();
            work.replace(&c.path, into, split.faces(&poly));
            for &s in &c.path {
                used[s] = true;
            }
            changed = true;
        }
        changed
    }

    /// Breadth-first over simple dual paths from the odd face in `start`: every good candidate.
    fn search(
        &mut self,
        work: &Work,
        positions: &[DVec3],
        normals: &[DVec3],
        start: usize,
        out: &mut Vec<PathCandidate>,
    ) {
        let n_vertices = positions.len();
        let Some(first) = work.slots[start].first() else {
            return;
        };
        let mut queue = VecDeque::from([(vec![start], first.clone())]);
        let mut partial = 1;
        while let Some((path, poly)) = queue.pop_front() {
            let h = path[path.len() - 1];
            let face = &work.slots[h][0];
            for (a, b) in directed_edges(face) {
                if !self.is_open(work, h, (a, b)) {
                    continue;
                }
                if let Some((_, split)) =
                    self.evaluate(work, positions, normals, &poly, Some((a, b)))
                {
                    out.push(PathCandidate {
                        score: split.score,
                        path: path.clone(),
                        poly: poly.clone(),
                        boundary: Some((a, b)),
                    });
                }
            }
            let quads = path.len() - 1;
            for (u, v) in directed_edges(face) {
                let Some(&g) = work.owner.get(&(v, u)) else {
                    continue;
                };
                if g == AMBIGUOUS || work.owner.get(&(u, v)) != Some(&h) || path.contains(&g) {
                    continue;
                }
                let Some(next) = work.slots[g].first() else {
                    continue;
                };
                // Each odd–odd path is found from its lower end only.
                let end = work.odd[g] && g > start;
                let step = !work.odd[g]
                    && quads < self.max_path
                    && partial < MAX_PARTIAL_PATHS
                    && work.slots[g].len() == 1
                    && next.len() == 4
                    && is_valid(next, n_vertices);
                if !end && !step {
                    continue;
                }
                let Some(merged) = merged_polygon(&poly, next, (u, v)) else {
                    continue;
                };
                let mut longer = path.clone();
                longer.push(g);
                if step {
                    partial += 1;
                    queue.push_back((longer, merged));
                } else if let Some((_, split)) =
                    self.evaluate(work, positions, normals, &merged, None)
                {
                    out.push(PathCandidate {
                        score: split.score,
                        path: longer,
                        poly: merged,
                        boundary: None,
                    });
                }
            }
        }
    }

    /// `a → b` is the edge of the face in slot `s` alone, of input vertices, allowed a vertex.
    fn is_open(&self, work: &Work, s: usize, (a, b): (usize, usize)) -> bool {
        a < self.n_input
            && b < self.n_input
            && work.owner.get(&(a, b)) == Some(&s)
            && !work.owner.contains_key(&(b, a))
            && (self.boundary_ok)(a, b)
    }

    /// The vertex that would go on boundary edge `a → b` (asks `boundary_point` once per edge).
    fn extra(&mut self, normals: &[DVec3], (a, b): (usize, usize)) -> Extra {
        let point = self.boundary_point;
        let position = *self.points.entry((a, b)).or_insert_with(|| point(a, b));
        let normal = if self.with_normals {
            let (na, nb) = (normals[a], normals[b]);
            (na + nb).try_normalize().unwrap_or(na)
        } else {
            DVec3::NAN
        };
        Extra { position, normal }
    }

    /// `poly`, with a new vertex (id `positions.len()`) on its side `a → b` for a boundary end,
    /// and its best split, when that split is good.
    fn evaluate(
        &mut self,
        work: &Work,
        positions: &[DVec3],
        normals: &[DVec3],
        poly: &[usize],
        boundary: Option<(usize, usize)>,
    ) -> Option<(Vec<usize>, Split)> {
        let mut poly = poly.to_vec();
        let mut extra = None;
        if let Some((a, b)) = boundary {
            let n = poly.len();
            let i = (0..n).find(|&i| poly[i] == a && poly[(i + 1) % n] == b)?;
            poly.insert(i + 1, positions.len());
            extra = Some(self.extra(normals, (a, b)));
        }
        let geo = Geometry {
            positions,
            normals: if self.with_normals { normals } else { &[] },
            extra,
            moved: None,
        };
        let split = best_split(&poly, &geo, |a, b| work.has_edge(a, b))?;
        split.is_good().then_some((poly, split))
    }
}

/// Drops each candidate that, at every odd face it repairs, has a simpler rival (smaller
/// [`PathCandidate::rank`]) scoring at least its score minus [`SHORTER_PATH_MARGIN`].
fn prefer_simple(candidates: Vec<PathCandidate>, n_slots: usize) -> Vec<PathCandidate> {
    let mut by_end: Vec<Vec<usize>> = vec![Vec::new(); n_slots];
    for (i, c) in candidates.iter().enumerate() {
        for e in c.ends() {
            by_end[e].push(i);
        }
    }
    let mut beaten = vec![0; candidates.len()];
    for list in &mut by_end {
        list.sort_by_key(|&i| candidates[i].rank());
        let mut best_simpler = f64::NEG_INFINITY;
        for group in list.chunk_by(|&i, &j| candidates[i].rank() == candidates[j].rank()) {
            for &i in group {
                if best_simpler >= candidates[i].score - SHORTER_PATH_MARGIN {
                    beaten[i] += 1;
                }
            }
            for &i in group {
                best_simpler = best_simpler.max(candidates[i].score);
            }
        }
    }
    candidates
        .into_iter()
        .zip(beaten)
        .filter(|(c, beaten)| *beaten < c.ends().len())
        .map(|(c, _)| c)
        .collect()
}

/// Directed edges `face[k] → face[k+1]`.
fn directed_edges(face: &[usize]) -> impl Iterator<Item = (usize, usize)> + '_ {
    (0..face.len()).map(move |k| (face[k], face[(k + 1) % face.len()]))
}

/// Drops repeated consecutive vertices of a face, the last-to-first pair included.
pub fn dedup_cycle(face: &mut Vec<usize>) {
    face.dedup();
    while face.len() > 1 && face.first() == face.last() {
        face.pop();
    }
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

    // ---- repair_parity ----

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

    fn max_angle_deg(p: &[DVec3], f: &[usize]) -> f64 {
        corner_angles_deg(p, f).fold(0.0, f64::max)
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
}
