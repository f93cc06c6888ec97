//! The user-editable part of a design (positions, supports, handles, loads, term weights,
//! solver settings): captured from and applied to the solver's world, and the unit of undo.

use bevy::prelude::{Entity, World};
use nervi_core::prelude::*;
use nervi_core::solver::{DesignSettings, TermKind, TermRegistry};
use nervi_geometry::{FixedVertices, Gliding, HandleTargets};

/// One constraint or energy on the design as the panel shows it.
#[derive(Debug, Clone, PartialEq)]
pub struct TermSetting {
    pub name: &'static str,
    pub kind: TermKind,
    /// The weight the user set (kept while the term is switched off).
    pub weight: f64,
    pub enabled: bool,
    /// The registry's one-line description (the panel's tooltip).
    pub description: &'static str,
}

#[derive(Debug, Clone, PartialEq)]
pub struct EditableState {
    pub positions: Vec<DVec3>,
    pub supports: Supports,
    pub handles: Handles,
    pub loads: Loads,
    pub terms: Vec<TermSetting>,
    pub settings: SolverSettings,
}

/// Which parts of an [`EditableState`] differ from the solver's world.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Dirty {
    pub positions: bool,
    pub supports: bool,
    pub handles: bool,
    pub loads: bool,
    pub terms: bool,
    pub settings: bool,
}

impl Dirty {
    pub const ALL: Self = Self {
        positions: true,
        supports: true,
        handles: true,
        loads: true,
        terms: true,
        settings: true,
    };

    pub fn any(&self) -> bool {
        *self != Self::default()
    }

    pub fn merge(&mut self, other: Dirty) {
        self.positions |= other.positions;
        self.supports |= other.supports;
        self.handles |= other.handles;
        self.loads |= other.loads;
        self.terms |= other.terms;
        self.settings |= other.settings;
    }
}

/// The terms present on `entity`, in registry order; settings of `previous` (switched-off
/// state, weights) are kept for terms that were already there.
pub fn capture_terms(world: &World, entity: Entity, previous: &[TermSetting]) -> Vec<TermSetting> {
    let (Some(registry), Ok(e)) = (
        world.get_resource::<TermRegistry>(),
        world.get_entity(entity),
    ) else {
        return Vec::new();
    };
    registry
        .entries()
        .iter()
        .filter_map(|entry| {
            let term = entry.get(e)?;
            if let Some(old) = previous.iter().find(|t| t.name == entry.name) {
                return Some(old.clone());
            }
            Some(TermSetting {
                name: entry.name,
                kind: entry.kind,
                weight: term.weight(),
                enabled: true,
                description: entry.description,
            })
        })
        .collect()
}

/// Reads the editable state of a design; `None` if `entity` is not a design.
pub fn capture(world: &World, entity: Entity) -> Option<EditableState> {
    let e = world.get_entity(entity).ok()?;
    let positions = e.get::<Positions>()?.0.clone();
    let n = positions.len();
    Some(EditableState {
        supports: e
            .get::<Supports>()
            .cloned()
            .unwrap_or_else(|| Supports::free(n)),
        handles: e.get::<Handles>().cloned().unwrap_or_default(),
        loads: e.get::<Loads>().cloned().unwrap_or_default(),
        terms: capture_terms(world, entity, &[]),
        settings: SolverSettings::of(world, entity),
        positions,
    })
}

/// Writes the `dirty` parts of `state` into the design and returns the terms as they are
/// afterwards (supports and handles may add their constraints).
pub fn apply(
    world: &mut World,
    entity: Entity,
    state: &EditableState,
    dirty: Dirty,
) -> Vec<TermSetting> {
    let Ok(mut e) = world.get_entity_mut(entity) else {
        return state.terms.clone();
    };
    let n = e.get::<PolyMesh>().map(|m| m.n_vertices()).unwrap_or(0);
    if dirty.positions && state.positions.len() == n {
        e.insert(Positions(state.positions.clone()));
    }
    if dirty.supports && state.supports.0.len() == n {
        e.insert(state.supports.clone());
        if state.supports.fixed().next().is_some() && !e.contains::<FixedVertices>() {
            e.insert(FixedVertices::default());
        }
        let gliding = state
            .supports
            .count(|s| matches!(s, Support::Gliding { .. }))
            > 0;
        if gliding && !e.contains::<Gliding>() {
            e.insert(Gliding::default());
        }
    }
    if dirty.handles {
        let handles = Handles(
            state
                .handles
                .0
                .iter()
                .copied()
                .filter(|(v, _)| *v < n)
                .collect(),
        );
        if !handles.0.is_empty() && !e.contains::<HandleTargets>() {
            e.insert(HandleTargets::default());
        }
        e.insert(handles);
    }
    if dirty.loads {
        e.insert(state.loads.clone());
    }
    if dirty.settings {
        e.insert(DesignSettings(state.settings.clone()));
    }
    let terms = capture_terms(world, entity, &state.terms);
    if (dirty.terms || dirty.supports || dirty.handles)
        && let Some(registry) = world.get_resource::<TermRegistry>().cloned()
        && let Ok(mut e) = world.get_entity_mut(entity)
    {
        for t in &terms {
            if let Some(entry) = registry.entry(t.name) {
                entry.set_weight(&mut e, if t.enabled { t.weight } else { 0.0 });
            }
        }
    }
    terms
}

/// Next support state when a boundary vertex is clicked: free → fixed → gliding → free.
pub fn next_support(s: Support) -> Support {
    match s {
        Support::Free => Support::Fixed,
        Support::Fixed => Support::Gliding { z_fixed: false },
        Support::Gliding { .. } => Support::Free,
    }
}

/// Sets (or moves) the handle of vertex `v`.
pub fn set_handle(handles: &mut Handles, v: usize, target: DVec3) {
    match handles.0.iter_mut().find(|(h, _)| *h == v) {
        Some(h) => h.1 = target,
        None => handles.0.push((v, target)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nervi_core::mesh::primitives::quad_grid;
    use nervi_geometry::Planarity;

    fn world_with_design() -> (World, Entity) {
        let mut app = bevy_app::App::new();
        app.add_plugins((
            nervi_core::NerviCorePlugin,
            nervi_geometry::NerviGeometryPlugin,
        ));
        let world = app.world_mut();
        let e = spawn_design(world, "grid", quad_grid(3, 3, 3.0, 3.0));
        world.entity_mut(e).insert(Planarity { weight: 2.0 });
        (std::mem::take(world), e)
    }

    #[test]
    fn capture_then_apply_round_trips_and_adds_support_constraints() {
        let (mut world, e) = world_with_design();
        let mut state = capture(&world, e).unwrap();
        assert_eq!(state.terms.len(), 1);
        assert_eq!(state.terms[0].weight, 2.0);
        state.supports.0[0] = Support::Fixed;
        set_handle(&mut state.handles, 5, DVec3::new(1.0, 1.0, 1.0));
        state.terms[0].enabled = false;
        let dirty = Dirty {
            supports: true,
            handles: true,
            terms: true,
            ..Dirty::default()
        };
        let terms = apply(&mut world, e, &state, dirty);
        let names: Vec<_> = terms.iter().map(|t| t.name).collect();
        assert!(
            names.contains(&"fixed") && names.contains(&"handles"),
            "{names:?}"
        );
        // Switched off: weight 0 in the world, the user's weight kept in the state.
        assert_eq!(world.get::<Planarity>(e).unwrap().weight, 0.0);
        assert_eq!(
            terms.iter().find(|t| t.name == "planarity").unwrap().weight,
            2.0
        );
        assert_eq!(
            world.get::<Handles>(e).unwrap().0,
            vec![(5, DVec3::new(1.0, 1.0, 1.0))]
        );
    }

    #[test]
    fn apply_ignores_out_of_range_edits() {
        let (mut world, e) = world_with_design();
        let mut state = capture(&world, e).unwrap();
        state.positions.pop();
        state.handles.0.push((999, DVec3::ZERO));
        apply(&mut world, e, &state, Dirty::ALL);
        assert_eq!(world.get::<Positions>(e).unwrap().0.len(), 16);
        assert!(world.get::<Handles>(e).unwrap().0.is_empty());
    }

    #[test]
    fn support_cycle_and_handle_update() {
        let mut s = Support::Free;
        for _ in 0..3 {
            s = next_support(s);
        }
        assert_eq!(s, Support::Free);
        let mut h = Handles::default();
        set_handle(&mut h, 3, DVec3::X);
        set_handle(&mut h, 3, DVec3::Y);
        assert_eq!(h.0, vec![(3, DVec3::Y)]);
    }
}
