//! Material-minimizing gridshells (thesis §5.5–5.6), Step 1 of the workflow of §5.5.3: a
//! design surface z(x, y) and its Airy stress potential φ on a planar triangulation, optimized
//! so that ∫|σ₁| + |σ₂| dA (eq. 5.14, the volume of a fully stressed structure) is least
//! under the panel weight and the members' own weight, with the boundary conditions of fig.
//! 5.9, handles, and optionally stress directions conjugate on the surface (C7) and along the
//! boundary (§5.6.4).
//!
//! - [`field`]: the design, its unknowns and the least-squares derivative stencils;
//! - [`sets`]: the constraint sets C1–C8 and the target (eq. 5.17) as solver terms;
//! - [`case`]: the bundled-case format (`nervi gridshell CASE.toml`);
//! - [`fair`]: the fairness-only surface through the same boundary (the comparison of fig.
//!   5.11, and the start of the optimization).
//!
//! The remesh along the stress lines and the post-optimization (Steps 2 and 3) are the app's
//! (`nervi gridshell`), which runs them on both surfaces.

pub mod case;
pub mod fair;
pub mod field;
pub mod quadratic;
pub mod sets;

#[cfg(test)]
mod tests;

pub use case::{GridshellCase, SideSupport};
pub use field::{FieldLoads, HeightField, VertexKind};
pub use sets::*;

use bevy_ecs::prelude::*;
use glam::{DVec2, DVec3};
use nervi_core::mesh::MeshData;
use nervi_core::prelude::*;
use std::time::Instant;

/// Weights of the sets (table 5.1's lower half). The target is an energy: its rows are
/// weighted by the solver's energy factor on top.
#[derive(Debug, Clone)]
pub struct SetWeights(pub Vec<(&'static str, f64)>);

/// One constraint set's row in the table-5.1 printout.
#[derive(Debug, Clone)]
pub struct SetReport {
    pub name: &'static str,
    pub weight: f64,
    pub rms: f64,
}

/// The optimized surface and what Step 2 needs of it.
#[derive(Debug, Clone)]
pub struct OptimalSurface {
    /// The design surface (the triangulation lifted to z).
    pub data: MeshData,
    pub supports: Vec<Support>,
    /// Per vertex: the principal stress directions on the surface (āᵢ lifted, unit) and σᵢ.
    pub directions: Vec<[DVec3; 2]>,
    pub stresses: Vec<[f64; 2]>,
    /// ∫|σ₁| + |σ₂| dA after the last step, kN·m.
    pub stress_integral: f64,
    pub sets: Vec<SetReport>,
    pub variables: usize,
    pub constraints: usize,
    pub iterations: usize,
    pub seconds: f64,
    /// Per step: every metric.
    pub per_step: Vec<Metrics>,
}

/// Inserts the height-field terms on `e` with their weights; `alignment` adds C7 and
/// `boundary_alignment` the §5.6.4 rows.
pub fn insert_terms(world: &mut World, e: Entity, case: &GridshellCase) {
    let mut ent = world.entity_mut(e);
    ent.insert((
        FitHeight { weight: 1.0 },
        FitStress { weight: 1.0 },
        StressSymmetry { weight: 1.0 },
        MetricSet { weight: 1.0 },
        EigenvalueSet { weight: 1.0 },
        EigenvectorSet { weight: 1.0 },
        FieldEquilibrium::new(1.0),
        FreeEdge { weight: 1.0 },
        FieldVolume::new(case.volume_weight),
        nervi_geometry::HandleTargets { weight: 1.0 },
    ));
    if case.alignment {
        ent.insert(StressCurvatureAlignment { weight: 1.0 });
    }
    if case.boundary_alignment {
        ent.insert(BoundaryAlignment {
            weight: case.boundary_alignment_weight,
        });
    }
}

/// The names of the sets a solve reports, in table-5.1 order.
pub const SET_NAMES: &[&str] = &[
    FitHeight::NAME,
    FitStress::NAME,
    StressSymmetry::NAME,
    MetricSet::NAME,
    EigenvalueSet::NAME,
    EigenvectorSet::NAME,
    StressCurvatureAlignment::NAME,
    FieldEquilibrium::NAME,
    FreeEdge::NAME,
    BoundaryAlignment::NAME,
];

/// Step 1: the fairness-only start, then `case.steps` guided-projection steps on the sets
/// and the target; `progress(step, metrics)` after every step.
pub fn optimize(
    case: &GridshellCase,
    plan: &case::Plan,
    start: &MeshData,
    mut progress: impl FnMut(usize, &Metrics),
) -> Result<OptimalSurface, String> {
    let t0 = Instant::now();
    let supports = plan.supports.clone();
    let field = HeightField::new(&start.mesh, &start.positions, &supports, case.loads())?;
    let mut app = crate::solver_app();
    let world = app.world_mut();
    let e = spawn_design(world, "gridshell", start.clone());
    world.entity_mut(e).insert((
        Supports(supports.clone()),
        field.clone(),
        Handles(plan.handle_targets(start)),
    ));
    insert_terms(world, e, case);
    let mut per_step = Vec::new();
    let stats = nervi_core::solver::solve(world, e, case.steps, |r, m| {
        per_step.push(m.clone());
        progress(r.iteration, m);
    })
    .map_err(|e| format!("step 1 (optimization): {e}"))?;
    let w = app.world();
    let metrics = w.get::<Metrics>(e).cloned().unwrap_or_default();
    let positions = w.get::<Positions>(e).ok_or("no positions")?.0.clone();
    let unknowns = w.get::<Unknowns>(e).ok_or("no unknowns")?;
    let block = |n: &str| {
        unknowns
            .block(n)
            .map(<[f64]>::to_vec)
            .ok_or_else(|| format!("the solve kept no `{n}`"))
    };
    let (frame, sig, grad) = (
        block(field::FRAME)?,
        block(field::STRESSES)?,
        block(field::Z_GRADIENT)?,
    );
    let n = positions.len();
    let mut directions = Vec::with_capacity(n);
    let mut stresses = Vec::with_capacity(n);
    for v in 0..n {
        let g = DVec2::new(grad[2 * v], grad[2 * v + 1]);
        let lift = |a: DVec2| DVec3::new(a.x, a.y, g.dot(a)).normalize_or_zero();
        directions.push([
            lift(DVec2::new(frame[8 * v], frame[8 * v + 1])),
            lift(DVec2::new(frame[8 * v + 2], frame[8 * v + 3])),
        ]);
        stresses.push([sig[2 * v], sig[2 * v + 1]]);
    }
    if let Some(v) = positions.iter().position(|p| !p.is_finite()) {
        return Err(format!("step 1 (optimization): vertex {v} is not finite"));
    }
    let weight_of = |name: &str| -> f64 {
        let w = world_weight(w, e, name);
        w.unwrap_or(0.0)
    };
    let sets = SET_NAMES
        .iter()
        .filter_map(|&name| {
            let rms = metrics.get(&format!("{name}_rms"))?;
            Some(SetReport {
                name,
                weight: weight_of(name),
                rms,
            })
        })
        .collect();
    Ok(OptimalSurface {
        data: MeshData {
            mesh: start.mesh.clone(),
            positions,
        },
        supports,
        directions,
        stresses,
        stress_integral: metrics.get("hf_stress_integral_knm").unwrap_or(f64::NAN),
        sets,
        variables: stats.variables,
        constraints: stats.rows,
        iterations: stats.iterations,
        seconds: t0.elapsed().as_secs_f64(),
        per_step,
    })
}

/// Calls `$m!(T1, T2, …)` with every height-field term type.
macro_rules! with_every_term {
    ($m:ident) => {
        $m!(
            FitHeight,
            FitStress,
            StressSymmetry,
            MetricSet,
            EigenvalueSet,
            EigenvectorSet,
            StressCurvatureAlignment,
            FieldEquilibrium,
            FreeEdge,
            BoundaryAlignment,
            FieldVolume
        )
    };
}
#[cfg(test)]
pub(crate) use with_every_term;

fn world_weight(w: &World, e: Entity, name: &str) -> Option<f64> {
    let ent = w.get_entity(e).ok()?;
    macro_rules! try_term {
        ($($t:ty),*) => {
            $(if name == <$t>::NAME { return ent.get::<$t>().map(|c| c.weight); })*
        };
    }
    with_every_term!(try_term);
    None
}

/// The triangulated plan, its height-field data and the fairness-only surface through its
/// boundary: what the optimization starts from and is compared with.
pub fn prepare(case: &GridshellCase) -> Result<(case::Plan, HeightField, MeshData), String> {
    let plan = case.plan()?;
    let field = HeightField::new(
        &plan.data.mesh,
        &plan.data.positions,
        &plan.supports,
        case.loads(),
    )?;
    let fair = fair::surface(&plan, &field)?;
    Ok((plan, field, fair))
}
