//! The whole remesh: working mesh → guide → cross field → position field → extraction →
//! reprojection → metrics.

use crate::RemeshError;
use crate::band::BoundaryBand;
use crate::cleanup::MIN_ANGLE;
use crate::cleanup::{
    absorb_boundary_triangles, collapse_odd_boundary_edges, quadrangulate, repair_parity,
};
use crate::closest::TriangleTree;
use crate::extract::{
    Extracted, compact, extract, manifold_faces, remove_flat_vertices, remove_slivers,
    remove_spikes, remove_valence_two, split_large, weld,
};
use crate::field::{
    CrossField, FaceGuide, FieldSettings, boundary_band, design_cross_field, vertex_directions,
};
use crate::fill::{check_no_holes, close_holes, drop_faces_off_the_surface, fill_gaps};
use crate::guide::{Guide, face_guide};
use crate::metrics::{
    AlignmentReference, Deviation, RemeshMetrics, compute, hausdorff, is_folded, triangles,
};
use crate::position::{LatticeFrames, Pin, solve_positions};
use crate::prepare::{Working, working_mesh};
use crate::sag::balance_sag;
use crate::surface::Surface;
use glam::DVec3;
use nervi_core::mesh::{MeshData, PolyMesh, angle_between};
use nervi_core::schema::Support;
use std::time::Instant;

#[derive(Debug, Clone, PartialEq)]
pub struct RemeshSettings {
    /// Target edge length h.
    pub edge: f64,
    /// Only quads (each extracted face split into quads; extraction runs at 2h).
    pub pure_quad: bool,
    /// The boundary-aligned band of the cross field.
    pub boundary_band: BoundaryBand,
    /// Smoothing length of the cross field, in units of h.
    pub smoothing: f64,
    /// Gauss–Seidel sweeps of the position field.
    pub sweeps: usize,
    /// A boundary vertex turning more than this (degrees) is a corner of the lattice.
    pub corner_angle_deg: f64,
    /// Largest face degree kept in quad-dominant mode.
    pub max_degree: usize,
    /// Tangential relaxation steps after extraction (each followed by reprojection).
    pub relax: usize,
    /// Input boundary vertices that are corners of the lattice whatever their angle (e.g.
    /// where a force acts).
    pub corners: Vec<usize>,
}

impl RemeshSettings {
    pub fn new(edge: f64) -> Self {
        Self {
            edge,
            pure_quad: false,
            boundary_band: BoundaryBand::Auto,
            smoothing: 0.5,
            sweeps: 60,
            corner_angle_deg: 30.0,
            max_degree: 6,
            relax: 4,
            corners: Vec::new(),
        }
    }
}

#[derive(Debug, Clone)]
pub struct RemeshOutput {
    pub data: MeshData,
    /// Per output vertex: the support of the input boundary it lies on.
    pub supports: Vec<Support>,
    /// Per output vertex: a boundary corner.
    pub corner: Vec<bool>,
    pub metrics: RemeshMetrics,
}

/// Where a remesh is (for progress displays), in order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum RemeshStage {
    /// Triangulating and subdividing the input, evaluating the guide.
    Preparing,
    /// Solving the cross field.
    CrossField,
    /// The position field (Gauss–Seidel sweeps).
    Positions,
    /// Quads from the lattice, gaps, cleanup, relaxation.
    Extracting,
    /// Metrics against the guide and the input.
    Metrics,
}

impl RemeshStage {
    pub const ALL: [RemeshStage; 5] = [
        RemeshStage::Preparing,
        RemeshStage::CrossField,
        RemeshStage::Positions,
        RemeshStage::Extracting,
        RemeshStage::Metrics,
    ];

    pub fn label(self) -> &'static str {
        match self {
            RemeshStage::Preparing => "preparing",
            RemeshStage::CrossField => "cross field",
            RemeshStage::Positions => "position field",
            RemeshStage::Extracting => "extracting quads",
            RemeshStage::Metrics => "metrics",
        }
    }
}

/// The working mesh, guide and cross field a remesh starts from.
struct FieldStage {
    w: Working,
    fg: FaceGuide,
    field: CrossField,
    h: f64,
    band: Option<f64>,
    /// The band's width in edge lengths (`band` / h).
    band_edges: Option<f64>,
    cones: Vec<DVec3>,
}

fn field_stage(
    input: &MeshData,
    guide: &Guide,
    s: &RemeshSettings,
    progress: &dyn Fn(RemeshStage),
) -> Result<FieldStage, RemeshError> {
    check_settings(s)?;
    progress(RemeshStage::Preparing);
    let h = if s.pure_quad { 2.0 * s.edge } else { s.edge };
    let w = working_mesh(input, 0.5 * s.edge)?;
    let (wm, wp) = (&w.data.mesh, &w.data.positions);
    let fg = face_guide(guide, &w, s.edge)?;
    let band_edges = s.boundary_band.width(wm, wp, h);
    let band = band_edges.map(|b| b * h);
    progress(RemeshStage::CrossField);
    let field = design_cross_field(
        wm,
        wp,
        &fg,
        &FieldSettings {
            smoothing: s.smoothing * h,
            boundary_band: band,
        },
    )?;
    let cones: Vec<DVec3> = field
        .vertex_indices(wm, wp)
        .iter()
        .zip(wp)
        .filter(|(q, _)| **q != 0)
        .map(|(_, &x)| x)
        .collect();
    Ok(FieldStage {
        w,
        fg,
        field,
        h,
        band,
        band_edges,
        cones,
    })
}

/// The cross field a remesh would follow, for display before remeshing: one direction per
/// face of the working mesh (at its centroid, with its normal) and the cones.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FieldPreview {
    pub points: Vec<DVec3>,
    pub normals: Vec<DVec3>,
    /// One of the four unit directions per point (the others: ±it, ±normal × it).
    pub directions: Vec<DVec3>,
    /// Singular vertices of the field.
    pub cones: Vec<DVec3>,
}

/// The cross field of [`remesh`] with the same input, guide and settings, without the remesh.
pub fn field_preview(
    input: &MeshData,
    guide: &Guide,
    s: &RemeshSettings,
) -> Result<FieldPreview, RemeshError> {
    let f = field_stage(input, guide, s, &|_| {})?;
    let (m, p) = (&f.w.data.mesh, &f.w.data.positions);
    Ok(FieldPreview {
        points: (0..m.n_faces()).map(|k| m.face_centroid(p, k)).collect(),
        normals: (0..m.n_faces()).map(|k| m.face_normal(p, k)).collect(),
        directions: (0..m.n_faces()).map(|k| f.field.direction(k)).collect(),
        cones: f.cones,
    })
}

/// Remeshes `input` into quads along `guide`. `supports` gives each input vertex's support
/// (may be empty: all free); an output boundary vertex on an input vertex takes its support,
/// one between two input vertices the weaker of theirs.
pub fn remesh(
    input: &MeshData,
    guide: &Guide,
    supports: &[Support],
    s: &RemeshSettings,
) -> Result<RemeshOutput, RemeshError> {
    remesh_with_progress(input, guide, supports, s, &|_| {})
}

/// [`remesh`], calling `progress` as each [`RemeshStage`] begins.
pub fn remesh_with_progress(
    input: &MeshData,
    guide: &Guide,
    supports: &[Support],
    s: &RemeshSettings,
    progress: &dyn Fn(RemeshStage),
) -> Result<RemeshOutput, RemeshError> {
    let start = Instant::now();
    if !supports.is_empty() && supports.len() != input.positions.len() {
        return Err(RemeshError::BadSettings(format!(
            "{} support flags for {} vertices",
            supports.len(),
            input.positions.len()
        )));
    }
    if let Some(&v) = s
        .corners
        .iter()
        .find(|&&v| v >= input.positions.len() || !input.mesh.is_boundary_vertex(v))
    {
        return Err(RemeshError::BadSettings(format!(
            "corner {v} is not a boundary vertex of the input"
        )));
    }
    let FieldStage {
        w,
        fg,
        field,
        h,
        band,
        band_edges,
        cones,
    } = field_stage(input, guide, s, progress)?;
    let (wm, wp) = (&w.data.mesh, &w.data.positions);
    let normals: Vec<DVec3> = (0..wm.n_vertices())
        .map(|v| wm.vertex_normal(wp, v))
        .collect();
    let mut q = vertex_directions(wm, wp, &field, &normals);
    let pin = boundary_pins(wm, wp, &normals, &mut q, s, band.is_some())?;
    let frames = LatticeFrames {
        normal: normals,
        q,
        pin,
    };
    progress(RemeshStage::Positions);
    let o = solve_positions(wm, wp, &frames, h, s.sweeps);
    progress(RemeshStage::Extracting);
    let max_degree = s.max_degree.max(4);
    let mut ex = extract(wm, &frames, &o, h, max_degree)?;
    let tree = TriangleTree::from_soup(triangles(wm, wp));
    let corner_w: Vec<bool> = frames.pin.iter().map(|&p| p == Pin::Point).collect();
    let surface = Surface::new(&w, &tree, &corner_w);
    for v in 0..ex.positions.len() {
        ex.positions[v] = surface.project(&ex, v);
        // A boundary cluster projected onto a corner (its corner vertex dropped) is the corner.
        if ex.on_boundary[v]
            && !ex.corner[v]
            && let Some(hit) = surface.on_boundary(ex.positions[v])
            && let Some(c) = surface.corner_near(&hit, WELD * h)
        {
            ex.positions[v] = c;
            ex.corner[v] = true;
        }
    }
    ex.faces = remove_spikes(&ex.positions, &ex.corner, std::mem::take(&mut ex.faces));
    weld(&mut ex, WELD * h);
    let mut ex = compact(ex)?;
    let field_at = |x: DVec3| {
        tree.closest(x)
            .map_or(DVec3::X, |c| field.direction(c.triangle))
    };
    let gaps = fill_gaps(&mut ex, &surface, h, &field_at)?;
    settle(&mut ex, &surface, s.relax);
    // One distance pass serves both: the band (for the metrics) and the settling zone.
    let near = boundary_distance(wm, wp, band.map(|b| b + SETTLE_MARGIN * h));
    let in_band: Vec<bool> = near.iter().map(|&d| band.is_some_and(|b| d <= b)).collect();
    let settle_faces: Vec<bool> = near.iter().map(|d| d.is_finite()).collect();
    let settle_at = |x: DVec3| tree.closest(x).is_some_and(|c| settle_faces[c.triangle]);
    let settle_in = band.map(|_| &settle_at as &dyn Fn(DVec3) -> bool);
    let mut ex = clean_up(ex, &surface, h, max_degree, &field_at, s.relax, settle_in)?;
    if drop_faces_off_the_surface(&mut ex, &surface, h) > 0 {
        ex = compact(ex)?;
    }
    let holes = close_holes(&mut ex, &surface, h, &field_at)?;
    if holes.faces > 0 {
        settle(&mut ex, &surface, s.relax);
        ex = clean_up(ex, &surface, h, max_degree, &field_at, s.relax, settle_in)?;
    }
    // (`clean_up` ends with a weld and a compaction.) Nothing of the input may be lost.
    check_no_holes(&ex, &surface, h)?;
    if s.pure_quad {
        ex = split_into_quads(ex, &surface);
    }
    let data = MeshData::new(ex.positions.clone(), &ex.faces)?;
    let data = relax(data, &ex, &surface, s.relax, Some(&field_at), None);
    let mut data = lift_worst_corners(data, &surface, h);
    balance_sag(&mut data, &tree);
    let supports = carry_supports(&data, &ex, &w, &surface, supports);
    progress(RemeshStage::Metrics);
    let field_dirs: Vec<DVec3> = (0..wm.n_faces()).map(|f| field.direction(f)).collect();
    let reference = AlignmentReference {
        tree: &tree,
        normals: &field.frames.normal,
        guide: &fg.direction,
        guide_weight: &fg.weight,
        in_band: &in_band,
        field: &field_dirs,
        cones: &cones,
        cone_radius: CONE_RADIUS * h,
    };
    let deviation = hausdorff(&data, &w.data, &tree);
    check_deviation(deviation, h, s.edge)?;
    let mut metrics = compute(&data, &w.data, &reference, deviation);
    metrics.largest_filled_hole = gaps.largest_hole.max(holes.largest_hole);
    metrics.band = band_edges;
    metrics.seconds = start.elapsed().as_secs_f64();
    Ok(RemeshOutput {
        data,
        supports,
        corner: ex.corner,
        metrics,
    })
}

/// A remesh this many lattice spacings h away from its input is refused. A chord sags h/2
/// only where h is four radii of curvature, and a lost piece of surface is at least about h
/// wide; good remeshes of every bundled mesh at edges 0.5–2.5 measured ≤ 0.16 h, while a
/// 1.5 m wide band at edge 1.0 lost half its ring (1.5 h) and the 20 m bulb at edge 2.5
/// sagged 0.8 h.
pub const MAX_DEVIATION: f64 = 0.4;

/// Refuses a remesh farther than [`MAX_DEVIATION`] h from its input (`edge`: the user's).
fn check_deviation(d: Deviation, h: f64, edge: f64) -> Result<(), RemeshError> {
    if d.distance <= MAX_DEVIATION * h {
        return Ok(());
    }
    Err(RemeshError::TooCoarse {
        edge,
        distance: d.distance,
        ratio: d.distance / edge,
        x: d.at.x,
        y: d.at.y,
        z: d.at.z,
    })
}

fn check_settings(s: &RemeshSettings) -> Result<(), RemeshError> {
    let bad = |what: &str| Err(RemeshError::BadSettings(what.into()));
    if !(s.edge > 0.0 && s.edge.is_finite()) {
        return bad("edge length must be positive and finite");
    }
    if !(s.smoothing > 0.0 && s.smoothing.is_finite()) {
        return bad("smoothing must be positive");
    }
    if let BoundaryBand::Width(b) = s.boundary_band
        && !(b >= 0.0 && b.is_finite())
    {
        return bad("boundary band must be non-negative");
    }
    Ok(())
}

/// Boundary vertices: a lattice line along the boundary, or a lattice point at a corner; the
/// orientation there is set to the boundary tangent itself. A free boundary (`aligned` false)
/// pins only the corners' lattice points.
fn boundary_pins(
    m: &PolyMesh,
    p: &[DVec3],
    normals: &[DVec3],
    q: &mut [DVec3],
    s: &RemeshSettings,
    aligned: bool,
) -> Result<Vec<Pin>, RemeshError> {
    let mut pin = vec![Pin::Free; m.n_vertices()];
    // The working mesh starts with the input's vertices.
    let mut corner = vec![false; m.n_vertices()];
    for &v in &s.corners {
        corner[v] = true;
    }
    for lp in m.boundary_loops() {
        let k = lp.len();
        for i in 0..k {
            let (a, v, b) = (lp[(i + k - 1) % k], lp[i], lp[(i + 1) % k]);
            let (din, dout) = (
                (p[v] - p[a]).normalize_or_zero(),
                (p[b] - p[v]).normalize_or_zero(),
            );
            let n = normals[v];
            let turn = din.cross(dout).dot(n).atan2(din.dot(dout)).abs();
            if turn.to_degrees() > s.corner_angle_deg || corner[v] {
                // A lattice point on every corner; a free boundary keeps the field's
                // direction there (the corner is kept, the sides are crossed at any angle).
                pin[v] = Pin::Point;
                if aligned {
                    q[v] = (dout - n * dout.dot(n)).normalize_or_zero();
                }
            } else if !aligned {
                continue;
            } else {
                let t = din + dout;
                let t = (t - n * t.dot(n)).normalize_or_zero();
                pin[v] = Pin::Line(t);
                q[v] = t;
            }
            if q[v] == DVec3::ZERO {
                return Err(RemeshError::DegenerateField(format!(
                    "boundary vertex {v} has no tangent (zero-length or folded boundary edges)"
                )));
            }
        }
    }
    Ok(pin)
}

/// Shapes settle before the cleanup judges them: filled gaps and closed holes start as rough
/// polygons.
fn settle(ex: &mut Extracted, surface: &Surface, steps: usize) {
    if let Ok(d) = MeshData::new(ex.positions.clone(), &ex.faces) {
        ex.positions = relax(d, ex, surface, steps, None, None).positions;
    }
}

/// Degenerate faces removed, then quads made, until that changes nothing (a repair can leave
/// what a removal handles, and the other way round).
fn clean_up(
    mut ex: Extracted,
    surface: &Surface,
    h: f64,
    max_degree: usize,
    field_at: FieldAt,
    settle_steps: usize,
    settle_in: Option<&dyn Fn(DVec3) -> bool>,
) -> Result<Extracted, RemeshError> {
    for round in 0..CLEANUP_ROUNDS {
        let before = ex.faces.clone();
        // A sliver's apex moved into a neighbour can leave a valence-2 vertex: that order.
        let faces = remove_slivers(&ex.positions, std::mem::take(&mut ex.faces));
        let faces = remove_valence_two(faces);
        let faces = remove_flat_vertices(&ex.positions, faces);
        let path = if round == 0 {
            PARITY_PATH
        } else {
            SETTLED_PARITY_PATH
        };
        let faces = make_quads(&mut ex, faces, surface, max_degree, path);
        ex.faces = manifold_faces(ex.positions.len(), faces);
        weld(&mut ex, WELD * h);
        ex = compact(ex)?;
        if ex.faces == before {
            break;
        }
        // Shapes in and beside the boundary band, where the lattice turns onto the boundary
        // and shears ([`SETTLE_MARGIN`]), settle along the field before the next round judges
        // them: a merge refused for a skewed quad passes once the quad has relaxed (on the
        // wave roof 0.5–0.8 % more quads; the field keeps the edges aligned, plain smoothing
        // cost 1–2° of p95). Elsewhere the lattice already follows the field, and settling
        // there too made a Michell truss miss its equilibrium.
        if let Some(at) = settle_in
            && let Ok(d) = MeshData::new(ex.positions.clone(), &ex.faces)
        {
            ex.positions = relax(d, &ex, surface, settle_steps, Some(field_at), Some(at)).positions;
        }
    }
    Ok(ex)
}

/// Shapes settle between cleanup rounds within the band and this many edge lengths beyond
/// it, where the band's turn leaves its 3/5 pairs. On the wave roof (seven triangulations)
/// margins 2, 3 and 4 met the targets on all seven, p95 at most 12.0°, 12.0° and 11.8°;
/// everywhere, 11.4°, but then a Michell truss missed equilibrium.
const SETTLE_MARGIN: f64 = 4.0;

/// Most rounds of [`clean_up`].
const CLEANUP_ROUNDS: usize = 4;

/// Odd faces made even: absorbed into a quad or collapsed onto the boundary where they touch
/// it, paired through short quad paths, or with a boundary edge that gets a new vertex on the
/// input boundary; even faces split into quads; faces over `max_degree` fanned.
fn make_quads(
    ex: &mut Extracted,
    faces: Vec<Vec<usize>>,
    surface: &Surface,
    max_degree: usize,
    parity_path: usize,
) -> Vec<Vec<usize>> {
    let removable: Vec<bool> = (0..ex.positions.len())
        .map(|v| ex.on_boundary[v] && !ex.corner[v])
        .collect();
    let faces = absorb_boundary_triangles(&ex.positions, &ex.normals, faces, &removable);
    // Where a new boundary vertex between a and b goes (positions as they were before the
    // call that asks: both calls below move or add vertices).
    let midpoint_on_input =
        |p: &[DVec3], a: usize, b: usize| surface.onto_boundary(0.5 * (p[a] + p[b]));
    let before = ex.positions.clone();
    let faces = collapse_odd_boundary_edges(
        &mut ex.positions,
        &ex.normals,
        faces,
        &removable,
        &ex.corner,
        &|a, b| midpoint_on_input(&before, a, b),
    );
    let on_boundary = ex.on_boundary.clone();
    let before = ex.positions.clone();
    let repaired = repair_parity(
        &mut ex.positions,
        &mut ex.normals,
        faces,
        parity_path,
        &|a, b| on_boundary[a] && on_boundary[b],
        &|a, b| midpoint_on_input(&before, a, b),
    );
    for _ in &repaired.inserted {
        ex.push_flags(true, false);
    }
    // Even faces the repair left whole (no good split) but over the degree limit.
    quadrangulate(&ex.positions, &ex.normals, repaired.faces, max_degree)
        .into_iter()
        .flat_map(|f| split_large(f, max_degree))
        .collect()
}

/// Edges this close (× h) to a cone of the field are left out of the guide alignment: the
/// directions turn around a cone, so no lattice follows them there.
const CONE_RADIUS: f64 = 1.5;

/// Output vertices closer than this (× h) are one vertex.
const WELD: f64 = 0.05;

/// Longest chain of quads an odd face is merged through to reach its partner.
const PARITY_PATH: usize = 6;
/// The same after the shapes settled (rounds after the first): settled quads pass the corner
/// test more easily, and a long path then rebuilds a stretch the lattice had right. With 6
/// the L-shaped gridshell's fair quad mesh (117 faces) stayed 12.8 % off planar; 3 kept it
/// and the wave roof's gain (97.7 % quads on seven triangulations, against 97.0 % without
/// settling).
const SETTLED_PARITY_PATH: usize = 3;

/// Every face split at its centroid and edge midpoints: n-gon → n quads.
fn split_into_quads(ex: Extracted, surface: &Surface) -> Extracted {
    let mut out = ex.clone();
    out.faces.clear();
    let mut mid: std::collections::HashMap<(usize, usize), usize> = Default::default();
    // An edge on the boundary has only one face: its midpoint goes onto the boundary.
    let mut count: std::collections::HashMap<(usize, usize), usize> = Default::default();
    for f in &ex.faces {
        for k in 0..f.len() {
            let (a, b) = (f[k], f[(k + 1) % f.len()]);
            *count.entry((a.min(b), a.max(b))).or_default() += 1;
        }
    }
    for f in &ex.faces {
        let k = f.len();
        let c = f.iter().map(|&v| ex.positions[v]).sum::<DVec3>() / k as f64;
        let n = f
            .iter()
            .map(|&v| ex.normals[v])
            .sum::<DVec3>()
            .normalize_or_zero();
        let centre = out.push_vertex(surface.on_surface(c), n, false, false);
        let mids: Vec<usize> = (0..k)
            .map(|i| {
                let (a, b) = (f[i], f[(i + 1) % k]);
                let key = (a.min(b), a.max(b));
                *mid.entry(key).or_insert_with(|| {
                    let x = 0.5 * (ex.positions[a] + ex.positions[b]);
                    let on_b = count[&key] == 1 && ex.on_boundary[a] && ex.on_boundary[b];
                    let y = if on_b {
                        surface.onto_boundary(x)
                    } else {
                        surface.on_surface(x)
                    };
                    let nn = (ex.normals[a] + ex.normals[b]).normalize_or_zero();
                    out.push_vertex(y, nn, on_b, false)
                })
            })
            .collect();
        for i in 0..k {
            out.faces
                .push(vec![f[i], mids[i], centre, mids[(i + k - 1) % k]]);
        }
    }
    out
}

/// The cross field at a point: one of its unit directions there.
type FieldAt<'a> = &'a dyn Fn(DVec3) -> DVec3;

/// Tangential relaxation: interior vertices move (halfway, in their tangent plane) to the mean
/// of where their neighbours put them — each neighbour itself (Laplacian) or, with a `field`,
/// the neighbour plus the edge projected onto the nearest field direction (so edges turn to
/// the field); boundary vertices move along the boundary, corners stay; then back onto the
/// surface.
fn relax(
    mut data: MeshData,
    ex: &Extracted,
    surface: &Surface,
    steps: usize,
    field: Option<FieldAt>,
    only: Option<&dyn Fn(DVec3) -> bool>,
) -> MeshData {
    let m = &data.mesh;
    // In place, vertex by vertex: each move is checked against its neighbours' current
    // positions, so the quality guard holds (simultaneous moves could jointly pinch a face).
    let p = &mut data.positions;
    for _ in 0..steps {
        for v in 0..m.n_vertices() {
            if ex.corner[v] || only.is_some_and(|at| !at(p[v])) {
                continue;
            }
            let nbs = m.vertex_neighbors(v);
            let boundary = m.is_boundary_vertex(v);
            let fan: Vec<usize> = std::iter::once(v).chain(nbs.iter().copied()).collect();
            let folds = |p: &[DVec3]| fan.iter().filter(|&&u| is_folded(m, p, u)).count();
            // Before the cleanup (no field) folds are the cleanup's to remove, not to smooth.
            let folded = if field.is_some() { folds(p) } else { 0 };
            let used: Vec<usize> = if boundary {
                nbs.iter()
                    .copied()
                    .filter(|&w| m.find_edge(v, w).is_some_and(|e| m.is_boundary_edge(e)))
                    .collect()
            } else {
                nbs
            };
            let n = m.vertex_normal(p, v);
            // A folded fan is unfolded first: the plain mean of the ring, all the way.
            let target = |w: usize| match field {
                Some(at) if !boundary && folded == 0 => {
                    let e = p[v] - p[w];
                    let d = at(0.5 * (p[v] + p[w]));
                    let d = (d - n * d.dot(n)).normalize_or_zero();
                    let t = n.cross(d);
                    let along = if e.dot(d).abs() >= e.dot(t).abs() {
                        d
                    } else {
                        t
                    };
                    p[w] + along * e.dot(along)
                }
                _ => p[w],
            };
            let mean = used.iter().map(|&w| target(w)).sum::<DVec3>() / used.len().max(1) as f64;
            let d = mean - p[v];
            let step = if folded > 0 { 1.0 } else { 0.5 };
            let x = p[v] + step * (d - n * d.dot(n));
            let x = if boundary && ex.on_boundary[v] {
                surface.onto_boundary(x)
            } else {
                surface.on_surface(x)
            };
            // Smoothing must not fold or pinch what it smooths (irregular vertices pull hard):
            // a move is kept if it unfolds, or folds nothing and leaves the faces around as
            // good or good enough.
            let before = around_quality(m, p, v, p[v], n);
            let old = p[v];
            p[v] = x;
            let folded_after = if field.is_some() { folds(p) } else { 0 };
            let after = around_quality(m, p, v, x, n);
            let keep = (folded_after < folded && after > 0.0)
                || (folded_after <= folded && after >= before.min(GOOD_CORNER));
            if !keep {
                p[v] = old;
            }
        }
    }
    data
}

/// Rounds of [`lift_worst_corners`], and its candidate steps (× h).
const LIFT_ROUNDS: usize = 8;
const LIFT_STEPS: [f64; 3] = [0.15, 0.05, 0.015];

/// The interior vertices of faces with a corner below [`MIN_ANGLE`] (or above π − it) each
/// move to the best of a few nearby points on the surface when that raises the worst corner
/// around them (boundary vertices stay: moving them along the boundary cut its bends, 0.54 %
/// Hausdorff on the wave roof): a lone triangle at a lattice dislocation, which no merge can
/// fix, gets its corners back within the cleanup's 25°–155° where a move allows (the torus
/// patch's 23.5° triangle, left by the band's fade: above 27°).
fn lift_worst_corners(mut data: MeshData, surface: &Surface, h: f64) -> MeshData {
    let m = &data.mesh;
    let p = &mut data.positions;
    let poor = |p: &[DVec3], f: usize| {
        let face = m.face(f);
        let k = face.len();
        (0..k).any(|i| {
            let (a, b, c) = (p[face[(i + k - 1) % k]], p[face[i]], p[face[(i + 1) % k]]);
            let angle = angle_between(a - b, c - b);
            angle < MIN_ANGLE || std::f64::consts::PI - angle < MIN_ANGLE
        })
    };
    for _ in 0..LIFT_ROUNDS {
        let mut vertices: Vec<usize> = (0..m.n_faces())
            .filter(|&f| poor(p, f))
            .flat_map(|f| m.face(f).iter().copied())
            .filter(|&v| !m.is_boundary_vertex(v))
            .collect();
        vertices.sort_unstable();
        vertices.dedup();
        let mut moved = false;
        for v in vertices {
            let n = m.vertex_normal(p, v);
            let t1 = n.any_orthonormal_vector();
            let t2 = n.cross(t1);
            let (mut best, mut best_x) = (around_quality(m, p, v, p[v], n), p[v]);
            for step in LIFT_STEPS {
                for k in 0..8 {
                    let a = k as f64 * std::f64::consts::FRAC_PI_4;
                    let x = surface.on_surface(best_x + step * h * (t1 * a.cos() + t2 * a.sin()));
                    let q = around_quality(m, p, v, x, n);
                    if q > best + 1e-9 {
                        (best, best_x) = (q, x);
                    }
                }
            }
            if best_x != p[v] {
                p[v] = best_x;
                moved = true;
            }
        }
        if !moved {
            break;
        }
    }
    data
}

/// Corner quality (radians, see [`around_quality`]) that smoothing may lower corners to.
const GOOD_CORNER: f64 = std::f64::consts::FRAC_PI_4;

/// min(smallest corner angle, π − largest) over the faces around `v` with `v` at `x`; −1 if
/// one of them turns against the normal `n`.
fn around_quality(m: &PolyMesh, p: &[DVec3], v: usize, x: DVec3, n: DVec3) -> f64 {
    let at = |u: usize| if u == v { x } else { p[u] };
    let mut worst = f64::INFINITY;
    for f in m.vertex_faces(v) {
        let face = m.face(f);
        let k = face.len();
        let mut area = DVec3::ZERO;
        for i in 0..k {
            let (a, b, c) = (
                at(face[(i + k - 1) % k]),
                at(face[i]),
                at(face[(i + 1) % k]),
            );
            let (u, w) = (a - b, c - b);
            let angle = angle_between(u, w);
            // A corner near 180° is as poor as one near 0° (as in the cleanup's quad score).
            worst = worst.min(angle).min(std::f64::consts::PI - angle);
            area += b.cross(c);
        }
        if area.dot(n) <= 0.0 {
            return -1.0;
        }
    }
    worst
}

/// The support an output vertex takes over: the strongest of the boundary input vertices it
/// holds, else that of the working boundary edge it lies on (both ends' common support; split
/// vertices inherit the same way).
fn carry_supports(
    data: &MeshData,
    ex: &Extracted,
    w: &Working,
    surface: &Surface,
    supports: &[Support],
) -> Vec<Support> {
    let n = data.positions.len();
    if supports.is_empty() {
        return vec![Support::Free; n];
    }
    let kinds = w.extend_vertex_data(supports, |a, b| common_support(*a, *b));
    let m = &w.data.mesh;
    (0..n)
        .map(|v| {
            let held = ex.members[v]
                .iter()
                .filter(|&&u| m.is_boundary_vertex(u))
                .map(|&u| kinds[u])
                .max_by_key(|&k| strength(k));
            match held {
                Some(k) if k != Support::Free => k,
                _ if !data.mesh.is_boundary_vertex(v) => Support::Free,
                _ => surface
                    .on_boundary(data.positions[v])
                    .map_or(Support::Free, |b| {
                        // On an end of the edge (a corner made by the gap filling): its support.
                        let tol = 1e-9 * w.data.diagonal();
                        let on_end = b
                            .edge
                            .into_iter()
                            .find(|&u| w.data.positions[u].distance(b.point) < tol);
                        on_end.map_or_else(
                            || common_support(kinds[b.edge[0]], kinds[b.edge[1]]),
                            |u| kinds[u],
                        )
                    }),
            }
        })
        .collect()
}

/// Free < gliding (height free) < gliding with fixed height < fixed.
fn strength(s: Support) -> u8 {
    match s {
        Support::Free => 0,
        Support::Gliding { z_fixed: false } => 1,
        Support::Gliding { z_fixed: true } => 2,
        Support::Fixed => 3,
    }
}

/// The support of a point between two supported points: the weaker of the two.
fn common_support(a: Support, b: Support) -> Support {
    if strength(a) <= strength(b) { a } else { b }
}

/// Per face, its distance from the boundary if within `reach` (see [`boundary_band`]), else ∞;
/// all ∞ without a reach (a free boundary).
fn boundary_distance(m: &PolyMesh, p: &[DVec3], reach: Option<f64>) -> Vec<f64> {
    let mut dist = vec![f64::INFINITY; m.n_faces()];
    if let Some(r) = reach {
        for (f, _, d) in boundary_band(m, p, r) {
            dist[f] = d;
        }
    }
    dist
}
