//! Position field (Jakob et al. 2015, Instant Meshes §5) with the orientation fixed to the
//! designed cross field: every vertex i carries a lattice origin oᵢ in its tangent plane,
//! the lattice being oᵢ + h(a qᵢ + b tᵢ), a, b ∈ ℤ, tᵢ = nᵢ × qᵢ. Neighbouring lattices are
//! made to agree by averaging the closest lattice points of each pair (the lattice is
//! invariant under quarter turns, so no matching is needed here), then rounding oᵢ to the
//! lattice point nearest to the vertex.
//!
//! Boundary vertices keep a lattice line on the boundary (corners: a lattice point on the
//! corner), which is how the extracted mesh gets its boundary.

use glam::DVec3;
use nervi_core::mesh::PolyMesh;

/// Per-vertex frame and constraint data the field is solved on.
#[derive(Debug, Clone)]
pub struct LatticeFrames {
    pub normal: Vec<DVec3>,
    /// Unit tangent, one of the four cross directions.
    pub q: Vec<DVec3>,
    pub pin: Vec<Pin>,
}

/// How a vertex constrains the lattice.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Pin {
    Free,
    /// A lattice line through the vertex along this tangent (straight boundary).
    Line(DVec3),
    /// A lattice point on the vertex (boundary corner).
    Point,
}

fn tangent(n: DVec3, q: DVec3) -> DVec3 {
    n.cross(q)
}

/// The point on the intersection line of two tangent planes nearest to both vertices.
fn middle_point(p0: DVec3, n0: DVec3, p1: DVec3, n1: DVec3) -> DVec3 {
    let (n0p0, n0p1, n1p0, n1p1, n0n1) =
        (n0.dot(p0), n0.dot(p1), n1.dot(p0), n1.dot(p1), n0.dot(n1));
    let denom = 1.0 / (1.0 - n0n1 * n0n1 + 1e-4);
    let l0 = 2.0 * (n0p1 - n0p0 - n0n1 * (n1p0 - n1p1)) * denom;
    let l1 = 2.0 * (n1p0 - n1p1 - n0n1 * (n0p1 - n0p0)) * denom;
    0.5 * (p0 + p1) - 0.25 * (n0 * l0 + n1 * l1)
}

/// Lattice point of (o, q, t) at or below `x` in both coordinates.
fn floor_point(o: DVec3, q: DVec3, t: DVec3, x: DVec3, h: f64) -> DVec3 {
    let d = x - o;
    o + q * ((q.dot(d) / h).floor() * h) + t * ((t.dot(d) / h).floor() * h)
}

/// Lattice point of (o, q, t) nearest to `x`.
pub fn round_point(o: DVec3, q: DVec3, t: DVec3, x: DVec3, h: f64) -> DVec3 {
    let d = x - o;
    o + q * ((q.dot(d) / h).round() * h) + t * ((t.dot(d) / h).round() * h)
}

/// The closest pair of lattice points of two vertices' lattices near their midpoint.
#[allow(clippy::too_many_arguments)]
fn compat_points(
    p0: DVec3,
    n0: DVec3,
    q0: DVec3,
    o0: DVec3,
    p1: DVec3,
    n1: DVec3,
    q1: DVec3,
    o1: DVec3,
    h: f64,
) -> (DVec3, DVec3) {
    let (t0, t1) = (tangent(n0, q0), tangent(n1, q1));
    let mid = middle_point(p0, n0, p1, n1);
    let base0 = floor_point(o0, q0, t0, mid, h);
    let base1 = floor_point(o1, q1, t1, mid, h);
    let mut best = (f64::INFINITY, base0, base1);
    for i in 0..4 {
        let a = base0 + (q0 * (i & 1) as f64 + t0 * (i >> 1) as f64) * h;
        for j in 0..4 {
            let b = base1 + (q1 * (j & 1) as f64 + t1 * (j >> 1) as f64) * h;
            let d = a.distance_squared(b);
            if d < best.0 {
                best = (d, a, b);
            }
        }
    }
    (best.1, best.2)
}

/// One level of the multi-resolution hierarchy (Instant Meshes §5.1): a graph of nodes, each
/// the union of one or two nodes of the finer level.
struct Level {
    p: Vec<DVec3>,
    n: Vec<DVec3>,
    q: Vec<DVec3>,
    area: Vec<f64>,
    adj: Vec<Vec<usize>>,
    pin: Vec<Pin>,
    /// Point a pinned node's lattice must pass through (a boundary vertex).
    anchor: Vec<DVec3>,
    /// Node of the next coarser level this node belongs to.
    parent: Vec<usize>,
}

impl Level {
    fn finest(mesh: &PolyMesh, p: &[DVec3], fr: &LatticeFrames) -> Self {
        let nv = mesh.n_vertices();
        let mut area = vec![0.0; nv];
        for f in 0..mesh.n_faces() {
            let a = mesh.face_area(p, f) / mesh.face_degree(f) as f64;
            for &v in mesh.face(f) {
                area[v] += a;
            }
        }
        Self {
            p: p.to_vec(),
            n: fr.normal.clone(),
            q: fr.q.clone(),
            area,
            adj: (0..nv).map(|v| mesh.vertex_neighbors(v)).collect(),
            pin: fr.pin.clone(),
            anchor: p.to_vec(),
            parent: Vec::new(),
        }
    }

    /// Pairs each node with its nearest unpaired neighbour (shortest edges first); the
    /// orientation of a pair is the area-weighted mean of the children's 4th powers.
    fn coarsen(&mut self) -> Level {
        let n = self.p.len();
        let mut edges: Vec<(f64, usize, usize)> = Vec::new();
        for i in 0..n {
            for &j in &self.adj[i] {
                if i < j {
                    edges.push((self.p[i].distance_squared(self.p[j]), i, j));
                }
            }
        }
        edges.sort_by(|a, b| a.0.total_cmp(&b.0).then((a.1, a.2).cmp(&(b.1, b.2))));
        let mut parent = vec![usize::MAX; n];
        let mut groups: Vec<Vec<usize>> = Vec::new();
        for &(_, i, j) in &edges {
            // Two pinned nodes of different kinds do not merge: a corner stays a corner.
            if parent[i] == usize::MAX
                && parent[j] == usize::MAX
                && pins_merge(self.pin[i], self.pin[j])
            {
                parent[i] = groups.len();
                parent[j] = groups.len();
                groups.push(vec![i, j]);
            }
        }
        for (i, par) in parent.iter_mut().enumerate() {
            if *par == usize::MAX {
                *par = groups.len();
                groups.push(vec![i]);
            }
        }
        let mut c = Level {
            p: Vec::with_capacity(groups.len()),
            n: Vec::with_capacity(groups.len()),
            q: Vec::with_capacity(groups.len()),
            area: Vec::with_capacity(groups.len()),
            adj: vec![Vec::new(); groups.len()],
            pin: Vec::with_capacity(groups.len()),
            anchor: Vec::with_capacity(groups.len()),
            parent: Vec::new(),
        };
        for g in &groups {
            let a: f64 = g
                .iter()
                .map(|&i| self.area[i])
                .sum::<f64>()
                .max(f64::MIN_POSITIVE);
            let p = g.iter().map(|&i| self.p[i] * self.area[i]).sum::<DVec3>() / a;
            let nn = g
                .iter()
                .map(|&i| self.n[i] * self.area[i])
                .sum::<DVec3>()
                .normalize_or_zero();
            let x = nn.any_orthonormal_vector();
            let y = nn.cross(x);
            let mut sum = glam::DVec2::ZERO;
            for &i in g {
                let d = self.q[i];
                let ang = 4.0 * d.dot(y).atan2(d.dot(x));
                sum += glam::DVec2::new(ang.cos(), ang.sin()) * self.area[i];
            }
            let ang = sum.y.atan2(sum.x) / 4.0;
            // A pinned child decides the orientation and the pin of the pair.
            let pinned = g.iter().copied().find(|&i| self.pin[i] != Pin::Free);
            let q = match pinned {
                Some(i) => {
                    let d = self.q[i] - nn * self.q[i].dot(nn);
                    d.normalize_or_zero()
                }
                None => x * ang.cos() + y * ang.sin(),
            };
            c.p.push(p);
            c.n.push(nn);
            c.q.push(q);
            c.area.push(a);
            c.pin.push(pinned.map_or(Pin::Free, |i| self.pin[i]));
            c.anchor.push(pinned.map_or(p, |i| self.anchor[i]));
        }
        for i in 0..n {
            for &j in &self.adj[i] {
                let (a, b) = (parent[i], parent[j]);
                if a != b && !c.adj[a].contains(&b) {
                    c.adj[a].push(b);
                }
            }
        }
        self.parent = parent;
        c
    }

    fn update(&self, o: &mut [DVec3], i: usize, h: f64, only: Option<&[bool]>) {
        let (ni, qi, pi) = (self.n[i], self.q[i], self.p[i]);
        let mut sum = o[i];
        let mut wsum = 0.0;
        for &j in &self.adj[i] {
            if only.is_some_and(|d| !d[j]) {
                continue;
            }
            let (a, b) = compat_points(pi, ni, qi, sum, self.p[j], self.n[j], self.q[j], o[j], h);
            sum = (a * wsum + b) / (wsum + 1.0);
            wsum += 1.0;
            sum -= ni * ni.dot(sum - pi);
        }
        let anchor = self.anchor[i];
        sum = match self.pin[i] {
            Pin::Free => sum,
            Pin::Point => anchor,
            Pin::Line(dir) => {
                // Shift across the line only: the lattice line along `dir` passes the anchor.
                let across = ni.cross(dir).normalize_or_zero();
                sum + across * across.dot(anchor - sum)
            }
        };
        if wsum > 0.0 || self.pin[i] != Pin::Free {
            o[i] = round_point(sum, qi, tangent(ni, qi), pi, h);
        }
    }

    /// Symmetric Gauss–Seidel sweeps in breadth-first order (deterministic).
    fn smooth(&self, o: &mut [DVec3], h: f64, sweeps: usize) {
        let order = bfs(&self.adj);
        for s in 0..sweeps {
            if s % 2 == 0 {
                order.iter().for_each(|&v| self.update(o, v, h, None));
            } else {
                order.iter().rev().for_each(|&v| self.update(o, v, h, None));
            }
        }
    }
}

fn pins_merge(a: Pin, b: Pin) -> bool {
    matches!(
        (a, b),
        (Pin::Free, _) | (_, Pin::Free) | (Pin::Line(_), Pin::Line(_))
    )
}

/// Coarsest level size at which the hierarchy stops.
const COARSEST: usize = 100;

/// Solves the position field on a hierarchy: flood fill and smoothing on the coarsest level,
/// then prolongation (project the parent's origin into the child's tangent plane) and
/// `sweeps` symmetric Gauss–Seidel sweeps per level. Returns the lattice origins oᵢ.
pub fn solve_positions(
    mesh: &PolyMesh,
    p: &[DVec3],
    frames: &LatticeFrames,
    h: f64,
    sweeps: usize,
) -> Vec<DVec3> {
    let mut levels = vec![Level::finest(mesh, p, frames)];
    while levels.len() < 30 {
        let last = levels.len() - 1;
        let n = levels[last].p.len();
        if n <= COARSEST {
            break;
        }
        let c = levels[last].coarsen();
        // Stop if pairing no longer shrinks the graph (pins block it).
        if c.p.len() as f64 > 0.9 * n as f64 {
            levels[last].parent.clear();
            break;
        }
        levels.push(c);
    }
    let top = levels.len() - 1;
    let coarse = &levels[top];
    let mut o = coarse.p.clone();
    let mut done = vec![false; o.len()];
    for v in bfs(&coarse.adj) {
        coarse.update(&mut o, v, h, Some(&done));
        done[v] = true;
    }
    coarse.smooth(&mut o, h, sweeps);
    for l in (0..top).rev() {
        let fine = &levels[l];
        let mut of: Vec<DVec3> = (0..fine.p.len())
            .map(|i| {
                let op = o[fine.parent[i]];
                let (ni, pi) = (fine.n[i], fine.p[i]);
                let x = op - ni * ni.dot(op - pi);
                round_point(x, fine.q[i], tangent(ni, fine.q[i]), pi, h)
            })
            .collect();
        fine.smooth(&mut of, h, sweeps);
        o = of;
    }
    o
}

/// Nodes in breadth-first order from node 0 (then any other component).
fn bfs(adj: &[Vec<usize>]) -> Vec<usize> {
    let n = adj.len();
    let mut seen = vec![false; n];
    let mut order = Vec::with_capacity(n);
    for seed in 0..n {
        if seen[seed] {
            continue;
        }
        seen[seed] = true;
        let mut k = order.len();
        order.push(seed);
        while k < order.len() {
            let v = order[k];
            k += 1;
            for &w in &adj[v] {
                if !seen[w] {
                    seen[w] = true;
                    order.push(w);
                }
            }
        }
    }
    order
}

/// Integer lattice step from i's lattice point to j's, in i's frame after matching j's frame
/// to i's, with the distance of the real offset from that integer step (in units of h).
pub fn lattice_step(
    fr: &LatticeFrames,
    o: &[DVec3],
    i: usize,
    j: usize,
    h: f64,
) -> ([i32; 2], f64) {
    let (ni, qi) = (fr.normal[i], fr.q[i]);
    let (nj, qj) = (fr.normal[j], fr.q[j]);
    // Best of the four rotations of q_j against q_i.
    let tj = tangent(nj, qj);
    let cands = [qj, tj, -qj, -tj];
    let qm = cands
        .into_iter()
        .max_by(|a, b| a.dot(qi).total_cmp(&b.dot(qi)))
        .unwrap_or(qj);
    let n = (ni + nj).normalize_or_zero();
    let q = {
        let s = qi + qm;
        (s - n * s.dot(n)).normalize_or_zero()
    };
    let t = n.cross(q);
    let d = o[j] - o[i];
    let (a, b) = (d.dot(q) / h, d.dot(t) / h);
    let (ra, rb) = (a.round(), b.round());
    (
        [ra as i32, rb as i32],
        ((a - ra).powi(2) + (b - rb).powi(2)).sqrt(),
    )
}
