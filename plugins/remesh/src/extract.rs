//! Mesh extraction from the position field (Instant Meshes §6): input edges whose two lattice
//! points coincide are collapsed, unit lattice steps become edges, and faces are walked in the
//! resulting graph around each vertex's angularly sorted neighbours. Cycles longer than the
//! allowed degree (holes, the outside) are dropped, and faces that would make a vertex
//! non-manifold are removed, so the result always builds as a [`PolyMesh`].

use crate::RemeshError;
use crate::position::{LatticeFrames, Pin, lattice_step};
use glam::DVec3;
use nervi_core::mesh::PolyMesh;
use std::collections::{HashMap, HashSet};

/// Largest offset from an integer lattice step (in units of h) still read as that step;
/// beyond it the edge crosses a position singularity and is ignored.
const STEP_TOLERANCE: f64 = 0.35;

#[derive(Debug, Clone)]
pub struct Extracted {
    pub positions: Vec<DVec3>,
    pub normals: Vec<DVec3>,
    pub faces: Vec<Vec<usize>>,
    /// Working-mesh vertices collapsed into each output vertex.
    pub members: Vec<Vec<usize>>,
    /// Output vertices holding a pinned (boundary) working vertex.
    pub on_boundary: Vec<bool>,
    /// Output vertices holding a boundary corner.
    pub corner: Vec<bool>,
}

impl Extracted {
    /// Flags of a vertex already appended to `positions` and `normals` (e.g. by the cleanup):
    /// no working-mesh members.
    pub fn push_flags(&mut self, on_boundary: bool, corner: bool) {
        self.members.push(Vec::new());
        self.on_boundary.push(on_boundary);
        self.corner.push(corner);
    }

    /// A new output vertex that holds no working-mesh vertex; returns its index.
    pub fn push_vertex(&mut self, x: DVec3, n: DVec3, on_boundary: bool, corner: bool) -> usize {
        self.positions.push(x);
        self.normals.push(n);
        self.push_flags(on_boundary, corner);
        self.positions.len() - 1
    }
}

struct UnionFind(Vec<usize>);

impl UnionFind {
    fn find(&mut self, mut x: usize) -> usize {
        while self.0[x] != x {
            self.0[x] = self.0[self.0[x]];
            x = self.0[x];
        }
        x
    }

    fn union(&mut self, a: usize, b: usize) {
        let (a, b) = (self.find(a), self.find(b));
        if a != b {
            self.0[a.max(b)] = a.min(b);
        }
    }
}

pub fn extract(
    mesh: &PolyMesh,
    fr: &LatticeFrames,
    o: &[DVec3],
    h: f64,
    max_degree: usize,
) -> Result<Extracted, RemeshError> {
    let nv = mesh.n_vertices();
    let mut collapse = Vec::new();
    let mut unit = Vec::new();
    for e in 0..mesh.n_edges() {
        let [i, j] = mesh.edge(e);
        let (step, err) = lattice_step(fr, o, i, j, h);
        if err > STEP_TOLERANCE {
            continue;
        }
        match step[0].abs() + step[1].abs() {
            0 => collapse.push((err, i, j)),
            1 if step[0] == 0 || step[1] == 0 => unit.push((i, j)),
            _ => {}
        }
    }
    collapse.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut uf = UnionFind((0..nv).collect());
    // Running sum of lattice points per cluster root: two clusters merge only if their mean
    // points agree, so chains of small errors cannot fuse neighbouring lattice points.
    let mut sum: Vec<(DVec3, f64)> = o.iter().map(|&x| (x, 1.0)).collect();
    for &(_, i, j) in &collapse {
        let (a, b) = (uf.find(i), uf.find(j));
        if a == b {
            continue;
        }
        let (ma, mb) = (sum[a].0 / sum[a].1, sum[b].0 / sum[b].1);
        if ma.distance(mb) < STEP_TOLERANCE * h {
            uf.union(a, b);
            let r = uf.find(a);
            sum[r] = (sum[a].0 + sum[b].0, sum[a].1 + sum[b].1);
        }
    }
    // Clusters → output vertices.
    let mut id = vec![usize::MAX; nv];
    let mut members: Vec<Vec<usize>> = Vec::new();
    for v in 0..nv {
        let r = uf.find(v);
        if id[r] == usize::MAX {
            id[r] = members.len();
            members.push(Vec::new());
        }
        id[v] = id[r];
        members[id[v]].push(v);
    }
    let n_out = members.len();
    let mut positions = vec![DVec3::ZERO; n_out];
    let mut normals = vec![DVec3::ZERO; n_out];
    let mut on_boundary = vec![false; n_out];
    let mut corner = vec![false; n_out];
    for (c, mem) in members.iter().enumerate() {
        for &v in mem {
            positions[c] += o[v];
            normals[c] += fr.normal[v];
            match fr.pin[v] {
                Pin::Free => {}
                Pin::Line(_) => on_boundary[c] = true,
                Pin::Point => {
                    on_boundary[c] = true;
                    corner[c] = true;
                }
            }
        }
        positions[c] /= mem.len() as f64;
        normals[c] = normals[c].normalize_or_zero();
    }
    let mut adj: Vec<HashSet<usize>> = vec![HashSet::new(); n_out];
    for &(i, j) in &unit {
        let (a, b) = (id[i], id[j]);
        if a != b {
            adj[a].insert(b);
            adj[b].insert(a);
        }
    }
    prune_dangling(&mut adj);
    // Cycles up to twice the degree are small holes (lattice defects next to the boundary or
    // a cone): kept, to be split into quads by the cleanup.
    let faces = walk_faces(&positions, &normals, &adj, 2 * max_degree);
    let faces = manifold_faces(n_out, faces);
    compact(Extracted {
        positions,
        normals,
        faces,
        members,
        on_boundary,
        corner,
    })
}

/// A face of more than `max_degree` sides as a fan of quads from its first vertex (the
/// fallback where no good split exists).
pub fn split_large(face: Vec<usize>, max_degree: usize) -> Vec<Vec<usize>> {
    if face.len() <= max_degree {
        return vec![face];
    }
    let mut out = Vec::new();
    let mut k = 1;
    while k + 2 < face.len() {
        out.push(vec![face[0], face[k], face[k + 1], face[k + 2]]);
        k += 2;
    }
    if k + 1 < face.len() {
        out.push(vec![face[0], face[k], face[k + 1]]);
    }
    out
}

/// Removes vertices with fewer than two neighbours until none is left: they bound no face and
/// would make the face walk pass twice through a vertex.
fn prune_dangling(adj: &mut [HashSet<usize>]) {
    let mut stack: Vec<usize> = (0..adj.len()).filter(|&v| adj[v].len() == 1).collect();
    while let Some(v) = stack.pop() {
        let nbs: Vec<usize> = adj[v].drain().collect();
        for w in nbs {
            adj[w].remove(&v);
            if adj[w].len() == 1 {
                stack.push(w);
            }
        }
    }
}

/// Faces of the graph's embedding: neighbours sorted CCW around each vertex's normal; the face
/// left of a→b continues with the neighbour of b just before a in b's CCW order.
fn walk_faces(
    pos: &[DVec3],
    nrm: &[DVec3],
    adj: &[HashSet<usize>],
    max_degree: usize,
) -> Vec<Vec<usize>> {
    let sorted: Vec<Vec<usize>> = (0..pos.len())
        .map(|v| {
            let n = nrm[v];
            let x = n.any_orthonormal_vector();
            let y = n.cross(x);
            let mut nb: Vec<(f64, usize)> = adj[v]
                .iter()
                .map(|&w| {
                    let d = pos[w] - pos[v];
                    (d.dot(y).atan2(d.dot(x)), w)
                })
                .collect();
            nb.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            nb.into_iter().map(|(_, w)| w).collect()
        })
        .collect();
    let next = |a: usize, b: usize| -> usize {
        let s = &sorted[b];
        let k = s.iter().position(|&x| x == a).unwrap_or(0);
        s[(k + s.len() - 1) % s.len()]
    };
    let mut used: HashSet<(usize, usize)> = HashSet::new();
    let mut faces = Vec::new();
    let mut starts: Vec<(usize, usize)> = (0..pos.len())
        .flat_map(|a| sorted[a].iter().map(move |&b| (a, b)))
        .collect();
    starts.sort_unstable();
    for (a, b) in starts {
        if used.contains(&(a, b)) {
            continue;
        }
        let mut cycle = vec![a];
        let (mut u, mut v) = (a, b);
        let closed = loop {
            used.insert((u, v));
            if v == a {
                break true;
            }
            if cycle.len() > max_degree.max(3) {
                break false;
            }
            cycle.push(v);
            let w = next(u, v);
            (u, v) = (v, w);
            if used.contains(&(u, v)) {
                break false;
            }
        };
        if !closed || cycle.len() < 3 || cycle.len() > max_degree {
            continue;
        }
        let distinct: HashSet<usize> = cycle.iter().copied().collect();
        if distinct.len() != cycle.len() {
            continue;
        }
        // The outside of a small loop walks clockwise: reject faces against the normals.
        let mut area = DVec3::ZERO;
        let mut normal = DVec3::ZERO;
        for k in 0..cycle.len() {
            let (pa, pb) = (pos[cycle[k]], pos[cycle[(k + 1) % cycle.len()]]);
            area += pa.cross(pb);
            normal += nrm[cycle[k]];
        }
        if area.dot(normal) > 0.0 {
            faces.push(cycle);
        }
    }
    faces
}

/// Drops faces until every edge has at most two faces (opposite directions) and every
/// vertex's faces form a single fan; keeps each vertex's largest fan.
pub fn manifold_faces(n_vertices: usize, mut faces: Vec<Vec<usize>>) -> Vec<Vec<usize>> {
    loop {
        let mut directed: HashMap<(usize, usize), usize> = HashMap::new();
        let mut bad: HashSet<usize> = HashSet::new();
        for (f, face) in faces.iter().enumerate() {
            for k in 0..face.len() {
                let key = (face[k], face[(k + 1) % face.len()]);
                if let Some(&g) = directed.get(&key) {
                    bad.insert(f.max(g));
                } else {
                    directed.insert(key, f);
                }
            }
        }
        if bad.is_empty() {
            bad = non_manifold_fans(n_vertices, &faces, &directed);
        }
        if bad.is_empty() {
            return faces;
        }
        faces = faces
            .into_iter()
            .enumerate()
            .filter(|(f, _)| !bad.contains(f))
            .map(|(_, face)| face)
            .collect();
    }
}

/// Faces outside the largest fan of each vertex whose faces form several fans.
fn non_manifold_fans(
    n_vertices: usize,
    faces: &[Vec<usize>],
    directed: &HashMap<(usize, usize), usize>,
) -> HashSet<usize> {
    let mut around: Vec<Vec<usize>> = vec![Vec::new(); n_vertices];
    for (f, face) in faces.iter().enumerate() {
        for &v in face {
            around[v].push(f);
        }
    }
    let mut bad = HashSet::new();
    for (v, fs) in around.iter().enumerate() {
        if fs.len() < 2 {
            continue;
        }
        // Fans: faces around v linked through a shared edge at v.
        let mut uf = UnionFind((0..fs.len()).collect());
        for (k, &f) in fs.iter().enumerate() {
            let face = &faces[f];
            let i = face.iter().position(|&x| x == v).unwrap_or(0);
            let next = face[(i + 1) % face.len()];
            if let Some(&g) = directed.get(&(next, v))
                && let Some(kg) = fs.iter().position(|&x| x == g)
            {
                uf.union(k, kg);
            }
        }
        let roots: Vec<usize> = (0..fs.len()).map(|k| uf.find(k)).collect();
        let mut size: HashMap<usize, usize> = HashMap::new();
        for &r in &roots {
            *size.entry(r).or_default() += 1;
        }
        if size.len() > 1 {
            let keep = size
                .iter()
                .max_by_key(|(r, s)| (**s, usize::MAX - **r))
                .map(|(r, _)| *r)
                .unwrap_or(0);
            for (k, &r) in roots.iter().enumerate() {
                if r != keep {
                    bad.insert(fs[k]);
                }
            }
        }
    }
    bad
}

/// Drops vertices no face uses and renumbers the rest in order of first use.
pub fn compact(ex: Extracted) -> Result<Extracted, RemeshError> {
    let Extracted {
        positions,
        normals,
        faces,
        members,
        on_boundary,
        corner,
    } = ex;
    if faces.is_empty() {
        return Err(RemeshError::Extraction(
            "no faces: the target edge length may be too large for this surface".into(),
        ));
    }
    let mut new_id = vec![usize::MAX; positions.len()];
    let mut out = Extracted {
        positions: Vec::new(),
        normals: Vec::new(),
        faces: Vec::new(),
        members: Vec::new(),
        on_boundary: Vec::new(),
        corner: Vec::new(),
    };
    for face in &faces {
        for &v in face {
            if new_id[v] == usize::MAX {
                new_id[v] = out.positions.len();
                out.positions.push(positions[v]);
                out.normals.push(normals[v]);
                out.members.push(members[v].clone());
                out.on_boundary.push(on_boundary[v]);
                out.corner.push(corner[v]);
            }
        }
    }
    out.faces = faces
        .into_iter()
        .map(|f| f.into_iter().map(|v| new_id[v]).collect())
        .collect();
    Ok(out)
}

/// Merges output vertices closer than `tol` (two clusters projected onto the same boundary
/// point, e.g. both onto a corner): the merged vertex keeps the corner's position and all
/// flags and members; faces drop repeated vertices, and those left with fewer than three. A
/// merge that joins two fans of faces at one vertex (a bow-tie) keeps the larger fan; the
/// hole the others leave is filled later like any gap.
pub fn weld(ex: &mut Extracted, tol: f64) {
    let n = ex.positions.len();
    let cell = |x: DVec3| {
        let c = (x / tol).floor();
        (c.x as i64, c.y as i64, c.z as i64)
    };
    let mut grid: HashMap<(i64, i64, i64), Vec<usize>> = HashMap::new();
    for v in 0..n {
        grid.entry(cell(ex.positions[v])).or_default().push(v);
    }
    let mut faces_of: Vec<Vec<usize>> = vec![Vec::new(); n];
    for (f, face) in ex.faces.iter().enumerate() {
        for &v in face {
            faces_of[v].push(f);
        }
    }
    // Inside, only vertices of one face merge: two of different faces are the same lattice
    // point reached on two sheets around a cone, and merging them would pinch the surface.
    let may_merge = |u: usize, v: usize| {
        ex.on_boundary[u]
            || ex.on_boundary[v]
            || faces_of[u].iter().any(|f| faces_of[v].contains(f))
    };
    let mut uf = UnionFind((0..n).collect());
    for v in 0..n {
        let (x, y, z) = cell(ex.positions[v]);
        for key in (-1..=1)
            .flat_map(|i| (-1..=1).flat_map(move |j| (-1..=1).map(move |k| (x + i, y + j, z + k))))
        {
            for &u in grid.get(&key).map_or(&[][..], Vec::as_slice) {
                if u < v && ex.positions[u].distance(ex.positions[v]) < tol && may_merge(u, v) {
                    uf.union(u, v);
                }
            }
        }
    }
    let root: Vec<usize> = (0..n).map(|v| uf.find(v)).collect();
    if root.iter().enumerate().all(|(v, &r)| v == r) {
        return;
    }
    for (v, &r) in root.iter().enumerate() {
        if r != v {
            if ex.corner[v] && !ex.corner[r] {
                ex.positions[r] = ex.positions[v];
            }
            ex.corner[r] |= ex.corner[v];
            ex.on_boundary[r] |= ex.on_boundary[v];
            let moved = std::mem::take(&mut ex.members[v]);
            ex.members[r].extend(moved);
        }
    }
    for face in &mut ex.faces {
        let mut f: Vec<usize> = face.iter().map(|&v| root[v]).collect();
        crate::cleanup::dedup_cycle(&mut f);
        *face = f;
    }
    ex.faces.retain(|f| {
        let distinct: HashSet<usize> = f.iter().copied().collect();
        f.len() >= 3 && distinct.len() == f.len()
    });
    ex.faces = manifold_faces(n, std::mem::take(&mut ex.faces));
}

/// A corner sharper than this (degrees) is a spike: the face runs out along a line and back.
const SPIKE_DEG: f64 = 10.0;

/// Removes spikes at boundary corners: where a face turns back at a corner (reprojection can
/// put a lattice point onto the side the face runs back along), the nearer of the corner's
/// two neighbours leaves the face if no other face uses it.
pub fn remove_spikes(
    positions: &[DVec3],
    corner: &[bool],
    faces: Vec<Vec<usize>>,
) -> Vec<Vec<usize>> {
    let cos_spike = SPIKE_DEG.to_radians().cos();
    drop_lone_vertices(positions, faces, |[a, b, c], cos, [la, lc]| {
        (corner[b] && cos > cos_spike).then_some(if la < lc { a } else { c })
    })
}

/// A corner flatter than this (degrees) at a vertex no other face uses is no corner.
const FLAT_DEG: f64 = 170.0;

/// Removes vertices that only one face uses and where that face runs straight on (a lattice
/// point on a straight boundary between two others): the face loses a side that is no side.
pub fn remove_flat_vertices(positions: &[DVec3], faces: Vec<Vec<usize>>) -> Vec<Vec<usize>> {
    let cos_flat = FLAT_DEG.to_radians().cos();
    drop_lone_vertices(positions, faces, |[_, b, _], cos, _| {
        (cos < cos_flat).then_some(b)
    })
}

/// Walks the corners (a, b, c) of every face of more than three sides; where `pick` (given
/// the cosine at b and the lengths |ab|, |cb|) names a vertex that no other face uses, that
/// vertex leaves the face.
fn drop_lone_vertices(
    positions: &[DVec3],
    mut faces: Vec<Vec<usize>>,
    pick: impl Fn([usize; 3], f64, [f64; 2]) -> Option<usize>,
) -> Vec<Vec<usize>> {
    let mut uses: HashMap<usize, usize> = HashMap::new();
    for &v in faces.iter().flatten() {
        *uses.entry(v).or_default() += 1;
    }
    for face in &mut faces {
        let mut i = 0;
        while face.len() > 3 && i < face.len() {
            let k = face.len();
            let (a, b, c) = (face[(i + k - 1) % k], face[i], face[(i + 1) % k]);
            let (u, w) = (positions[a] - positions[b], positions[c] - positions[b]);
            let cos = u.dot(w) / (u.length() * w.length()).max(f64::MIN_POSITIVE);
            match pick([a, b, c], cos, [u.length(), w.length()]) {
                Some(x) if uses.get(&x) == Some(&1) => {
                    face.retain(|&v| v != x);
                    uses.insert(x, 0);
                    i = 0;
                }
                _ => i += 1,
            }
        }
    }
    faces
}

/// A triangle whose largest angle exceeds this (degrees) is a sliver: its apex lies on the
/// opposite edge, where the lattice put three points on one line.
const SLIVER_ANGLE_DEG: f64 = 150.0;

/// Removes interior vertices of valence 2 (two faces folded over each other, where the
/// lattice put a point inside a cell): the vertex leaves both faces, and faces left with
/// fewer than three vertices go.
pub fn remove_valence_two(faces: Vec<Vec<usize>>) -> Vec<Vec<usize>> {
    let mut around: HashMap<usize, Vec<usize>> = HashMap::new();
    for (f, face) in faces.iter().enumerate() {
        for &v in face {
            around.entry(v).or_default().push(f);
        }
    }
    // v between x and y in one face and between y and x in the other: interior, valence 2.
    let neighbours = |face: &[usize], v: usize| {
        let k = face.len();
        let i = face.iter().position(|&u| u == v).unwrap_or(0);
        (face[(i + k - 1) % k], face[(i + 1) % k])
    };
    let mut drop: HashSet<usize> = HashSet::new();
    for (&v, fs) in &around {
        if let [f, g] = fs[..]
            && neighbours(&faces[f], v) == {
                let (x, y) = neighbours(&faces[g], v);
                (y, x)
            }
        {
            drop.insert(v);
        }
    }
    faces
        .into_iter()
        .map(|f| {
            f.into_iter()
                .filter(|v| !drop.contains(v))
                .collect::<Vec<_>>()
        })
        .filter(|f| f.len() >= 3)
        .collect()
}

/// Removes sliver triangles by moving their apex into the face across the long edge (that
/// face gains a vertex, the sliver disappears; the cleanup then repairs the parity).
pub fn remove_slivers(positions: &[DVec3], mut faces: Vec<Vec<usize>>) -> Vec<Vec<usize>> {
    let cos_limit = SLIVER_ANGLE_DEG.to_radians().cos();
    loop {
        let mut owner: HashMap<(usize, usize), usize> = HashMap::new();
        for (f, face) in faces.iter().enumerate() {
            for k in 0..face.len() {
                owner.insert((face[k], face[(k + 1) % face.len()]), f);
            }
        }
        let mut touched = vec![false; faces.len()];
        let mut removed = vec![false; faces.len()];
        let mut changed = false;
        for f in 0..faces.len() {
            if faces[f].len() != 3 || touched[f] {
                continue;
            }
            for k in 0..3 {
                let (a, b, c) = (faces[f][k], faces[f][(k + 1) % 3], faces[f][(k + 2) % 3]);
                let (u, v) = (positions[a] - positions[c], positions[b] - positions[c]);
                let cos = u.dot(v) / (u.length() * v.length()).max(f64::MIN_POSITIVE);
                let Some(&g) = owner.get(&(b, a)) else {
                    continue;
                };
                if cos > cos_limit || touched[g] || faces[g].contains(&c) {
                    continue;
                }
                // g runs … b, a …: c goes between them.
                let i = faces[g].iter().position(|&x| x == b).unwrap_or(0);
                faces[g].insert(i + 1, c);
                touched[f] = true;
                touched[g] = true;
                removed[f] = true;
                changed = true;
                break;
            }
        }
        if !changed {
            return faces;
        }
        faces = faces
            .into_iter()
            .zip(removed)
            .filter(|(_, r)| !r)
            .map(|(f, _)| f)
            .collect();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn valence_two_vertex_leaves_its_two_faces() {
        // Vertex 4 inside the square 0 1 2 3, in only two faces folded around it.
        let faces = vec![vec![0, 1, 2, 4], vec![2, 3, 0, 4], vec![1, 5, 2]];
        let out = remove_valence_two(faces);
        assert_eq!(out, vec![vec![0, 1, 2], vec![2, 3, 0], vec![1, 5, 2]]);
        // A boundary vertex of valence 2 (a corner) stays.
        let corner = vec![vec![0, 1, 2, 3], vec![1, 4, 5, 2]];
        assert_eq!(remove_valence_two(corner.clone()), corner);
    }

    #[test]
    fn spike_at_a_corner_loses_its_dangling_vertex() {
        // 0 (0,0) → 1 (1,0) → 2 (2,0) corner → 3 (0.5,0) back along the same line → 4.
        let p = [
            DVec3::new(0.0, 1.0, 0.0),
            DVec3::new(1.0, 0.0, 0.0),
            DVec3::new(2.0, 0.0, 0.0),
            DVec3::new(0.5, 0.0, 0.0),
            DVec3::new(0.0, 0.5, 0.0),
        ];
        let corner = [false, false, true, false, false, false];
        let faces = vec![vec![0, 4, 3, 2, 1], vec![0, 1, 5]];
        // Corner 2: neighbours 3 (1.5 away) and 1 (1 away); 1 is shared, so nothing moves…
        assert_eq!(remove_spikes(&p, &corner, faces.clone()), faces);
        // …but a dangling nearer neighbour goes…
        let faces = vec![vec![0, 4, 3, 2, 1]];
        assert_eq!(
            remove_spikes(&p, &corner, faces.clone()),
            vec![vec![0, 4, 3, 2]]
        );
        // …and only at a boundary corner.
        assert_eq!(remove_spikes(&p, &[false; 6], faces.clone()), faces);
    }

    #[test]
    fn flat_vertex_of_one_face_leaves_it() {
        // 1 lies on the straight side 0–2 and only this quad uses it: a triangle really.
        let p = [
            DVec3::new(0.0, 0.0, 0.0),
            DVec3::new(0.5, 0.0, 0.0),
            DVec3::new(1.0, 0.0, 0.0),
            DVec3::new(0.5, 1.0, 0.0),
            DVec3::new(0.5, -1.0, 0.0),
        ];
        assert_eq!(
            remove_flat_vertices(&p, vec![vec![0, 1, 2, 3]]),
            vec![vec![0, 2, 3]]
        );
        // Shared with the face below: an ordinary boundary-free vertex of valence 3 stays.
        let shared = vec![vec![0, 1, 2, 3], vec![0, 4, 1]];
        assert_eq!(remove_flat_vertices(&p, shared.clone()), shared);
    }

    #[test]
    fn sliver_apex_moves_into_the_face_across() {
        let p = [
            DVec3::new(0.0, 0.0, 0.0),
            DVec3::new(1.0, 0.0, 0.0),
            DVec3::new(0.5, 0.02, 0.0), // on edge 0–1: apex angle ≈ 175°
            DVec3::new(1.0, -1.0, 0.0),
            DVec3::new(0.0, -1.0, 0.0),
        ];
        let faces = vec![vec![0, 1, 2], vec![1, 0, 4, 3]];
        let out = remove_slivers(&p, faces);
        assert_eq!(out, vec![vec![1, 2, 0, 4, 3]]);
        // A well-shaped triangle stays.
        let mut q = p;
        q[2].y = 0.8;
        let faces = vec![vec![0, 1, 2], vec![1, 0, 4, 3]];
        assert_eq!(remove_slivers(&q, faces.clone()), faces);
    }
}
