//! Linear static analysis of a [`FrameModel`]: the free DOFs' stiffness matrix assembled in
//! the core's lower-CSC pattern, a faer Cholesky (the core's [`Factor`]), one refinement
//! step, then member end forces, energies and utilization.
//!
//! A singular structure never yields numbers: a stiffness that is not positive definite, or
//! whose lowest Jacobi-scaled eigenvalue (inverse iteration) is at round-off level, is a
//! mechanism, reported with the vertices and DOFs that move in it.

use crate::element::{
    EnergyParts, LocalFrame, Mat12, Stiffness, Vec12, bar_stiffness, beam_stiffness, energy_parts,
};
use crate::model::{FrameModel, Joints};
use glam::DVec3;
use nervi_core::solver::{Factor, Ordering, SymmetricPattern};
use rayon::prelude::*;
use std::time::Instant;

/// Why a model cannot be analysed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AnalysisError {
    #[error("the model has no members")]
    NoMembers,
    #[error("member {member} refers to node {node}, but there are {nodes} nodes")]
    BadNode {
        member: usize,
        node: usize,
        nodes: usize,
    },
    #[error("member {member} (nodes {a}–{b}) has zero length")]
    ZeroLength { member: usize, a: usize, b: usize },
    #[error("node {0} has a non-finite coordinate")]
    NonFiniteNode(usize),
    #[error("member {member}: {message}")]
    BadSection { member: usize, message: String },
    #[error("a load or support refers to node {0}, which does not exist")]
    BadLoadNode(usize),
    #[error("the load on node {0} is not finite")]
    NonFiniteLoad(usize),
    #[error("a moment is applied at node {0}, but pinned joints cannot take moments")]
    MomentOnPin(usize),
    #[error("the material needs positive, finite E, G, density and fy")]
    BadMaterial,
    #[error("no supports: the structure is a mechanism (it moves as a rigid body)")]
    NoSupports,
    #[error(
        "no vertical supports: the structure is a mechanism (nothing holds it up; support some vertices in z)"
    )]
    NoVerticalSupport,
    #[error("node(s) {0:?} have no members (unconnected vertices)")]
    Unconnected(Vec<usize>),
    #[error(
        "the structure is a mechanism: it can move without straining any member (lowest scaled stiffness {lowest:.1e}); the motion involves {motion} — add supports or members there{joints_hint}"
    )]
    Mechanism {
        lowest: f64,
        motion: String,
        joints_hint: &'static str,
    },
    #[error("internal: {0}")]
    Internal(String),
}

/// Results of one member (local axes, see `element.rs`).
#[derive(Debug, Clone, PartialEq)]
pub struct MemberResult {
    pub length: f64,
    /// Forces on the member's ends in local axes: a (u v w θx θy θz), then b; kN, kN·m.
    pub end_forces: [f64; 12],
    /// Axial force, tension positive, kN.
    pub n: f64,
    /// Shears along local y and z, kN.
    pub vy: f64,
    pub vz: f64,
    /// Torque, kN·m.
    pub t: f64,
    /// Largest |bending moment| about local y and z (at an end: no member loads), kN·m.
    pub my: f64,
    pub mz: f64,
    pub energy: EnergyParts,
    /// U_axial / U of this member (1 for an unstrained one).
    pub axial_work_ratio: f64,
    /// |N|/(A fy) + |My|/(Wy fy) + |Mz|/(Wz fy).
    pub utilization: f64,
}

/// Timings of one analysis, ms.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AnalysisTimings {
    pub assembly_ms: f64,
    pub symbolic_ms: f64,
    pub factor_ms: f64,
    pub solve_ms: f64,
    pub total_ms: f64,
}

/// Results of a linear static analysis.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameSolution {
    /// Per node: ux, uy, uz (m), rx, ry, rz (rad; zero with pinned joints).
    pub displacements: Vec<[f64; 6]>,
    pub members: Vec<MemberResult>,
    /// Loads applied per node, own weight included (what `external_work` uses).
    pub loads: Vec<[f64; 6]>,
    /// Support reactions per node (zero at free DOFs up to round-off).
    pub reactions: Vec<[f64; 6]>,
    /// Σ members' strain energy, kN·m.
    pub strain_energy: f64,
    /// ½ Σ F·d over the applied loads, kN·m.
    pub external_work: f64,
    /// Σ U_axial / Σ U.
    pub axial_work_ratio: f64,
    pub max_displacement: f64,
    pub max_utilization: f64,
    pub free_dofs: usize,
    pub factor_nnz: usize,
    pub timings: AnalysisTimings,
}

impl FrameSolution {
    /// Sum of the reactions' z components (kN): minus the total vertical load.
    pub fn vertical_reaction(&self) -> f64 {
        self.reactions.iter().map(|r| r[2]).sum()
    }
}

/// Lowest Jacobi-scaled stiffness eigenvalue below which the structure is a mechanism: the
/// real ones are ≥ 1e-10 even for slender 100-member cantilevers, round-off modes ~1e-16.
const MECHANISM_EIGENVALUE: f64 = 1e-12;

/// Rounds of inverse iteration for the lowest mode.
const INVERSE_ITERATIONS: usize = 2;

/// The stiffness matrix of one model's free DOFs, its pattern and factor (reusable while the
/// connectivity and supports stay: the sizing loop changes only sections).
pub struct FrameSolver {
    /// Free-DOF index of (node, dof), `usize::MAX` when restrained.
    dof: Vec<usize>,
    dpn: usize,
    n_free: usize,
    pattern: SymmetricPattern,
    /// Per member, the slots of its global 12 × 12 entries (lower triangle), `usize::MAX` where
    /// a DOF is restrained or not an unknown.
    slots: Vec<Vec<usize>>,
    factor: Factor,
    symbolic_ms: f64,
}

impl FrameSolver {
    /// Checks the model and builds the pattern and the symbolic factorization.
    pub fn new(model: &FrameModel) -> Result<Self, AnalysisError> {
        let t = Instant::now();
        validate(model)?;
        let dpn = model.dofs_per_node();
        let n_nodes = model.nodes.len();
        let mut restrained = vec![false; n_nodes * dpn];
        for s in &model.supports {
            for k in 0..dpn {
                restrained[s.node * dpn + k] |= s.restrained[k];
            }
        }
        let mut dof = vec![usize::MAX; n_nodes * dpn];
        let mut n_free = 0;
        for (d, r) in dof.iter_mut().zip(&restrained) {
            if !r {
                *d = n_free;
                n_free += 1;
            }
        }
        if n_free == 0 {
            return Err(AnalysisError::Internal(
                "every DOF is restrained: nothing to solve".into(),
            ));
        }
        let member_dofs = |m: usize| -> Vec<usize> {
            let [a, b] = model.members[m].nodes;
            element_dofs(dpn)
                .map(|(end, k)| dof[[a, b][end] * dpn + k])
                .collect()
        };
        let mut entries = Vec::new();
        let mut owners = Vec::new();
        for m in 0..model.members.len() {
            let d = member_dofs(m);
            for i in 0..d.len() {
                for j in 0..=i {
                    if d[i] != usize::MAX && d[j] != usize::MAX {
                        entries.push((d[i], d[j]));
                        owners.push((m, i, j));
                    }
                }
            }
        }
        let (pattern, entry_slots) = SymmetricPattern::from_entries(n_free, &entries);
        let width = 2 * dpn;
        let mut slots = vec![vec![usize::MAX; width * width]; model.members.len()];
        for (&(m, i, j), &s) in owners.iter().zip(&entry_slots) {
            slots[m][i * width + j] = s;
        }
        let factor =
            Factor::analyse(&pattern, Ordering::Amd, true).map_err(AnalysisError::Internal)?;
        Ok(Self {
            dof,
            dpn,
            n_free,
            pattern,
            slots,
            factor,
            symbolic_ms: ms(t),
        })
    }

    /// Solves the model (same connectivity and supports as at [`FrameSolver::new`]).
    pub fn solve(&mut self, model: &FrameModel) -> Result<FrameSolution, AnalysisError> {
        let t_total = Instant::now();
        let t = Instant::now();
        validate(model)?;
        let dpn = self.dpn;
        let width = 2 * dpn;
        let locals: Vec<(LocalFrame, Mat12, Mat12)> = (0..model.members.len())
            .into_par_iter()
            .map(|m| member_matrices(model, m))
            .collect::<Result<_, _>>()?;
        let mut values = vec![0.0; self.pattern.nnz()];
        // Rows of the 12 × 12 member matrix that are unknowns (all, or the translations).
        let idx: Vec<usize> = element_dofs(dpn).map(|(end, k)| 6 * end + k).collect();
        for (m, (_, _, kg)) in locals.iter().enumerate() {
            for i in 0..width {
                for j in 0..=i {
                    let s = self.slots[m][i * width + j];
                    if s != usize::MAX {
                        values[s] += kg[(idx[i], idx[j])];
                    }
                }
            }
        }
        let loads = model.nodal_loads();
        let mut rhs = vec![0.0; self.n_free];
        for (dofs, l) in self.dof.chunks(dpn).zip(&loads) {
            for (&d, &f) in dofs.iter().zip(l) {
                if d != usize::MAX {
                    rhs[d] = f;
                }
            }
        }
        let assembly_ms = ms(t);

        let t = Instant::now();
        let diag: Vec<f64> = (0..self.n_free)
            .map(|j| values[self.pattern.diag_slot(j)])
            .collect();
        if let Some(j) = diag.iter().position(|&d| !(d > 0.0 && d.is_finite())) {
            return Err(self.mechanism_at(&[j], 0.0, model.joints));
        }
        let mut shifted = false;
        if self.factor.factorize(&self.pattern, &values).is_err() {
            // Singular up to round-off: factor K + σD to find the motion that costs nothing.
            let mut v = values.clone();
            for (j, d) in diag.iter().enumerate() {
                v[self.pattern.diag_slot(j)] += MECHANISM_EIGENVALUE * d;
            }
            self.factor
                .factorize(&self.pattern, &v)
                .map_err(|_| self.mechanism_at(&[], f64::NAN, model.joints))?;
            shifted = true;
        }
        let factor_ms = ms(t);

        let t = Instant::now();
        let (lowest, mode) = self.lowest_mode(&values, &diag);
        if shifted || lowest < MECHANISM_EIGENVALUE {
            return Err(self.mechanism(&mode, lowest, model.joints));
        }
        let mut u = rhs.clone();
        self.factor.solve_in_place(&mut u);
        // One refinement step: Σ U = ½ Σ F·d to round-off even when K is stiff in places.
        let mut ku = vec![0.0; self.n_free];
        self.pattern.mul(&values, &u, &mut ku);
        let mut r: Vec<f64> = rhs.iter().zip(&ku).map(|(f, k)| f - k).collect();
        self.factor.solve_in_place(&mut r);
        u.iter_mut().zip(&r).for_each(|(u, d)| *u += d);
        let solve_ms = ms(t);

        let mut displacements = vec![[0.0; 6]; model.nodes.len()];
        for (dofs, d) in self.dof.chunks(dpn).zip(&mut displacements) {
            for (&i, d) in dofs.iter().zip(d.iter_mut()) {
                if i != usize::MAX {
                    *d = u[i];
                }
            }
        }
        if displacements.iter().flatten().any(|v| !v.is_finite()) {
            return Err(AnalysisError::Internal("non-finite displacements".into()));
        }
        let members: Vec<MemberResult> = locals
            .par_iter()
            .enumerate()
            .map(|(m, (frame, kl, _))| member_result(model, m, frame, kl, &displacements))
            .collect();
        let mut reactions: Vec<[f64; 6]> = loads
            .iter()
            .map(|l| std::array::from_fn(|k| -l[k]))
            .collect();
        for ((member, (frame, _, _)), result) in model.members.iter().zip(&locals).zip(&members) {
            let f = global_end_forces(frame, &result.end_forces);
            for (end, &n) in member.nodes.iter().enumerate() {
                for k in 0..6 {
                    reactions[n][k] += f[6 * end + k];
                }
            }
        }
        let strain_energy: f64 = members.iter().map(|m| m.energy.total()).sum();
        let axial: f64 = members.iter().map(|m| m.energy.axial).sum();
        let external_work = 0.5
            * loads
                .iter()
                .zip(&displacements)
                .map(|(l, d)| (0..6).map(|k| l[k] * d[k]).sum::<f64>())
                .sum::<f64>();
        Ok(FrameSolution {
            max_displacement: displacements
                .iter()
                .map(|d| DVec3::new(d[0], d[1], d[2]).length())
                .fold(0.0, f64::max),
            max_utilization: members.iter().map(|m| m.utilization).fold(0.0, f64::max),
            axial_work_ratio: if strain_energy > 0.0 {
                axial / strain_energy
            } else {
                1.0
            },
            displacements,
            members,
            loads,
            reactions,
            strain_energy,
            external_work,
            free_dofs: self.n_free,
            factor_nnz: self.factor.nnz(),
            timings: AnalysisTimings {
                assembly_ms,
                symbolic_ms: self.symbolic_ms,
                factor_ms,
                solve_ms,
                total_ms: ms(t_total),
            },
        })
    }

    /// Inverse iteration on the Jacobi-scaled stiffness (the factor is of K or K + σD):
    /// the lowest eigenvalue estimate and its mode (per free DOF, unscaled).
    fn lowest_mode(&mut self, values: &[f64], diag: &[f64]) -> (f64, Vec<f64>) {
        let n = self.n_free;
        // A fixed, irregular start vector: every mode present, runs reproducible.
        let mut x: Vec<f64> = (0..n)
            .map(|i| ((i as f64 + 1.0) * 0.618_033_988_75).fract() - 0.5)
            .collect();
        let mut kx = vec![0.0; n];
        let mut lambda = f64::INFINITY;
        // A zero-energy mode grows by ~1/λ per round: two rounds separate it from real ones.
        for _ in 0..INVERSE_ITERATIONS {
            let mut y: Vec<f64> = x.iter().zip(diag).map(|(x, d)| x * d).collect();
            self.factor.solve_in_place(&mut y);
            let norm = y
                .iter()
                .zip(diag)
                .map(|(y, d)| y * y * d)
                .sum::<f64>()
                .sqrt();
            if !(norm.is_finite() && norm > 0.0) {
                return (0.0, y);
            }
            x = y.iter().map(|y| y / norm).collect();
            self.pattern.mul(values, &x, &mut kx);
            lambda = x.iter().zip(&kx).map(|(x, k)| x * k).sum::<f64>();
        }
        (lambda, x)
    }

    /// The mechanism error naming the nodes and DOFs that move most in `mode`.
    fn mechanism(&self, mode: &[f64], lowest: f64, joints: Joints) -> AnalysisError {
        let largest = mode.iter().map(|v| v.abs()).fold(0.0, f64::max);
        let moving: Vec<usize> = (0..mode.len())
            .filter(|&i| largest > 0.0 && mode[i].abs() >= 0.3 * largest)
            .collect();
        self.mechanism_at(&moving, lowest, joints)
    }

    fn mechanism_at(&self, free: &[usize], lowest: f64, joints: Joints) -> AnalysisError {
        const NAMES: [&str; 6] = ["ux", "uy", "uz", "rx", "ry", "rz"];
        let mut by_node: std::collections::BTreeMap<usize, Vec<&str>> = Default::default();
        for (global, &d) in self.dof.iter().enumerate() {
            if d != usize::MAX && free.contains(&d) {
                by_node
                    .entry(global / self.dpn)
                    .or_default()
                    .push(NAMES[global % self.dpn]);
            }
        }
        let shown: Vec<String> = by_node
            .iter()
            .take(8)
            .map(|(n, d)| format!("vertex {n} ({})", d.join(", ")))
            .collect();
        let more = by_node.len().saturating_sub(shown.len());
        let motion = if shown.is_empty() {
            "DOFs that could not be identified".to_string()
        } else if more > 0 {
            format!("{} and {more} more vertices", shown.join(", "))
        } else {
            shown.join(", ")
        };
        AnalysisError::Mechanism {
            lowest,
            motion,
            joints_hint: match joints {
                Joints::Pinned => " (pin-jointed quads are not triangulated: try rigid joints)",
                Joints::Rigid => "",
            },
        }
    }
}

/// Analyses `model` once.
pub fn analyze(model: &FrameModel) -> Result<FrameSolution, AnalysisError> {
    FrameSolver::new(model)?.solve(model)
}

/// (end, local dof) of an element's unknowns: 6 per end for beams, 3 for bars.
fn element_dofs(dpn: usize) -> impl Iterator<Item = (usize, usize)> {
    (0..2).flat_map(move |end| (0..dpn).map(move |k| (end, k)))
}

fn member_matrices(
    model: &FrameModel,
    m: usize,
) -> Result<(LocalFrame, Mat12, Mat12), AnalysisError> {
    let member = &model.members[m];
    let [a, b] = member.nodes;
    let frame = LocalFrame::new(
        model.node(a),
        model.node(b),
        DVec3::from_array(member.local_z),
    )
    .ok_or(AnalysisError::ZeroLength { member: m, a, b })?;
    let s = Stiffness::new(&member.section.properties(), &model.material);
    let l = model.length(m);
    let kl = match model.joints {
        Joints::Rigid => beam_stiffness(&s, l),
        Joints::Pinned => bar_stiffness(&s, l),
    };
    let kg = frame.to_global(&kl);
    Ok((frame, kl, kg))
}

fn member_result(
    model: &FrameModel,
    m: usize,
    frame: &LocalFrame,
    kl: &Mat12,
    displacements: &[[f64; 6]],
) -> MemberResult {
    let member = &model.members[m];
    let [a, b] = member.nodes;
    let g = Vec12::from_fn(|i, _| displacements[[a, b][i / 6]][i % 6]);
    let d = frame.to_local(&g);
    let f = kl * d;
    let energy = energy_parts(kl, &d);
    let p = member.section.properties();
    let fy = model.material.fy;
    let (my, mz) = (f[4].abs().max(f[10].abs()), f[5].abs().max(f[11].abs()));
    let n = f[6];
    MemberResult {
        length: model.length(m),
        end_forces: std::array::from_fn(|i| f[i]),
        n,
        vy: f[7],
        vz: f[8],
        t: f[9],
        my,
        mz,
        axial_work_ratio: if energy.total() > 0.0 {
            energy.axial / energy.total()
        } else {
            1.0
        },
        utilization: n.abs() / (p.a * fy) + my / (p.wy * fy) + mz / (p.wz * fy),
        energy,
    }
}

/// Local end forces (those the nodes exert on the member) in global axes.
fn global_end_forces(frame: &LocalFrame, f: &[f64; 12]) -> [f64; 12] {
    let mut g = [0.0; 12];
    for block in 0..4 {
        let v = frame.x * f[3 * block] + frame.y * f[3 * block + 1] + frame.z * f[3 * block + 2];
        g[3 * block..3 * block + 3].copy_from_slice(&v.to_array());
    }
    g
}

/// Positive, finite inputs; nodes in range; every node on a member; some vertical support.
fn validate(model: &FrameModel) -> Result<(), AnalysisError> {
    let m = &model.material;
    if ![m.e, m.g, m.density, m.fy]
        .iter()
        .all(|v| v.is_finite() && *v > 0.0)
    {
        return Err(AnalysisError::BadMaterial);
    }
    if model.members.is_empty() {
        return Err(AnalysisError::NoMembers);
    }
    let n = model.nodes.len();
    if let Some(i) = model
        .nodes
        .iter()
        .position(|p| !p.iter().all(|c| c.is_finite()))
    {
        return Err(AnalysisError::NonFiniteNode(i));
    }
    let mut used = vec![false; n];
    for (i, member) in model.members.iter().enumerate() {
        for &node in &member.nodes {
            if node >= n {
                return Err(AnalysisError::BadNode {
                    member: i,
                    node,
                    nodes: n,
                });
            }
            used[node] = true;
        }
        let [a, b] = member.nodes;
        if model.node(a).distance(model.node(b)) <= 0.0 {
            return Err(AnalysisError::ZeroLength { member: i, a, b });
        }
        member
            .section
            .validate()
            .map_err(|message| AnalysisError::BadSection { member: i, message })?;
    }
    let unconnected: Vec<usize> = (0..n).filter(|&i| !used[i]).collect();
    if !unconnected.is_empty() {
        return Err(AnalysisError::Unconnected(unconnected));
    }
    for s in &model.supports {
        if s.node >= n {
            return Err(AnalysisError::BadLoadNode(s.node));
        }
    }
    for l in &model.loads {
        if l.node >= n {
            return Err(AnalysisError::BadLoadNode(l.node));
        }
        if !l.force.iter().chain(&l.moment).all(|v| v.is_finite()) {
            return Err(AnalysisError::NonFiniteLoad(l.node));
        }
        if model.joints == Joints::Pinned && l.moment.iter().any(|&m| m != 0.0) {
            return Err(AnalysisError::MomentOnPin(l.node));
        }
    }
    if !model
        .supports
        .iter()
        .any(|s| s.restrained.iter().any(|&r| r))
    {
        return Err(AnalysisError::NoSupports);
    }
    if !model.supports.iter().any(|s| s.restrained[2]) {
        return Err(AnalysisError::NoVerticalSupport);
    }
    Ok(())
}

fn ms(t: Instant) -> f64 {
    t.elapsed().as_secs_f64() * 1e3
}
