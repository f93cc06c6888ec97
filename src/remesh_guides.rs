//! The remesh guides other plugins' data provide, registered with the remesh plugin:
//! `stress` (principal stress directions of a design in equilibrium, from its
//! `StressTensors`) and `alignment` (the aligned stress directions of an aligned design, from
//! its `AlignmentFrames`).

use bevy_app::{App, Plugin};
use bevy_ecs::world::EntityRef;
use nervi_core::mesh::{DVec3, PolyMesh};
use nervi_core::schema::Positions;
use nervi_remesh::{Guide, RemeshGuides};
use std::sync::Arc;

pub struct NerviRemeshGuides;

impl Plugin for NerviRemeshGuides {
    fn build(&self, app: &mut App) {
        let mut guides = app
            .world_mut()
            .remove_resource::<RemeshGuides>()
            .unwrap_or_default();
        guides.0.insert("stress".into(), Arc::new(stress_guide));
        guides
            .0
            .insert("alignment".into(), Arc::new(alignment_guide));
        app.insert_resource(guides);
    }
}

/// Principal stress directions (the plan stress estimate of eq. 4.4 lifted along z into each
/// tangent plane) with their principal values as the confidence.
pub fn stress_guide(e: EntityRef) -> Result<Guide, String> {
    let stress = e.get::<nervi_equilibrium::StressTensors>().ok_or(
        "the design has no stress estimate (it needs `equilibrium`, stepped at least once)",
    )?;
    let (mesh, p) = mesh_of(e)?;
    if stress.0.len() != mesh.n_vertices() {
        return Err("the stress estimate is older than the mesh (step the design first)".into());
    }
    let (mut directions, mut principal) = (Vec::new(), Vec::new());
    for (v, s) in stress.0.iter().enumerate() {
        let n = mesh.vertex_normal(p, v);
        let d = s.directions[0];
        let t = DVec3::new(d.x, d.y, -(n.x * d.x + n.y * d.y) / n.z);
        let ok = n.z.abs() > 1e-2 && t.is_finite();
        directions.push(if ok { t.normalize() } else { DVec3::X });
        // A vertical tangent plane has no plan stress direction: isotropic, no confidence.
        principal.push(if ok {
            [s.principal[0], s.principal[1]]
        } else {
            [0.0, 0.0]
        });
    }
    Ok(Guide::Principal {
        directions,
        principal,
    })
}

/// The stress direction at every vertex the alignment compares, weighted by the smaller of
/// the two anisotropies (where either frame is nearly isotropic its direction means little).
pub fn alignment_guide(e: EntityRef) -> Result<Guide, String> {
    let frames = e.get::<nervi_alignment::AlignmentFrames>().ok_or(
        "the design has no alignment frames (it needs `alignment`, stepped at least once)",
    )?;
    let (mesh, _) = mesh_of(e)?;
    let n = mesh.n_vertices();
    let mut directions = vec![DVec3::X; n];
    let mut weights = vec![0.0; n];
    for a in &frames.0.vertices {
        if a.vertex >= n {
            return Err("the alignment frames are older than the mesh".into());
        }
        directions[a.vertex] = a.stress_direction;
        weights[a.vertex] = a.stress_anisotropy.min(a.curvature_anisotropy);
    }
    Ok(Guide::VertexField {
        directions,
        weights,
    })
}

fn mesh_of<'w>(e: EntityRef<'w>) -> Result<(&'w PolyMesh, &'w [DVec3]), String> {
    match (e.get::<PolyMesh>(), e.get::<Positions>()) {
        (Some(m), Some(p)) => Ok((m, &p.0)),
        _ => Err("not a design".into()),
    }
}
