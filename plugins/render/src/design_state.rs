//! The user-editable part of a design (positions, supports, handles, loads, term weights,
//! solver settings): captured from and applied to the solver's world, and the unit of undo.

use bevy::ecs::component::Mutable;
use bevy::prelude::{Entity, Resource, World};
use nervi_core::prelude::*;
use nervi_core::solver::{DesignSettings, SolverStates, TermKind, TermRegistry};
use nervi_geometry::{FixedVertices, Gliding, HandleTargets};
use std::sync::Arc;

/// One constraint or energy on the design as the panel shows it.
#[derive(Debug, Clone, PartialEq)]
pub struct TermSetting {
    pub name: &'static str,
    pub kind: TermKind,
    /// The weight the user set (kept while the term is switched off).
    pub weight: f64,
    pub enabled: bool,
    /// Whether a [`TermControl`] can change its weight (else it is shown read-only).
    pub editable: bool,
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

type ReadWeight = dyn Fn(&World, Entity) -> Option<f64> + Send + Sync;
type WriteWeight = dyn Fn(&mut World, Entity, f64) + Send + Sync;

/// Read/write access to the weight of one constraint type. The solver's term registry only
/// exposes effective weights (fixed vertices include their hard factor), so the viewer needs
/// the component's own field.
#[derive(Clone)]
pub struct TermControl {
    pub name: &'static str,
    read: Arc<ReadWeight>,
    write: Arc<WriteWeight>,
}

impl TermControl {
    pub fn new<T: Constraint<Mutability = Mutable> + Clone>(
        weight: fn(&mut T) -> &mut f64,
    ) -> Self {
        Self {
            name: T::NAME,
            read: Arc::new(move |world, e| world.get::<T>(e).cloned().map(|mut c| *weight(&mut c))),
            write: Arc::new(move |world, e, w| {
                if let Some(mut c) = world.get_mut::<T>(e) {
                    *weight(&mut c) = w;
                }
            }),
        }
    }
}

/// Every constraint type whose weight the panel can edit.
#[derive(Resource, Clone)]
pub struct TermControls(pub Vec<TermControl>);

impl Default for TermControls {
    /// The geometric constraints of `nervi_geometry`.
    fn default() -> Self {
        use nervi_geometry::*;
        Self(vec![
            TermControl::new::<Planarity>(|c| &mut c.weight),
            TermControl::new::<Fairness>(|c| &mut c.weight),
            TermControl::new::<Closeness>(|c| &mut c.weight),
            TermControl::new::<FixedVertices>(|c| &mut c.weight),
            TermControl::new::<Gliding>(|c| &mut c.weight),
            TermControl::new::<HandleTargets>(|c| &mut c.weight),
            TermControl::new::<Circularity>(|c| &mut c.weight),
            TermControl::new::<Conical>(|c| &mut c.weight),
        ])
    }
}

impl TermControls {
    pub fn with(mut self, control: TermControl) -> Self {
        self.0.retain(|c| c.name != control.name);
        self.0.push(control);
        self
    }

    fn get(&self, name: &str) -> Option<&TermControl> {
        self.0.iter().find(|c| c.name == name)
    }
}

/// The terms present on `entity`, in registry order; settings of `previous` (switched-off
/// state, weights) are kept for terms that were already there.
pub fn capture_terms(
    world: &World,
    entity: Entity,
    controls: &TermControls,
    previous: &[TermSetting],
) -> Vec<TermSetting> {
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
            let control = controls.get(entry.name);
            let weight = control
                .and_then(|c| (c.read)(world, entity))
                .unwrap_or_else(|| term.weight());
            Some(TermSetting {
                name: entry.name,
                kind: entry.kind,
                weight,
                enabled: true,
                editable: control.is_some(),
            })
        })
        .collect()
}

/// Reads the editable state of a design; `None` if `entity` is not a design.
pub fn capture(world: &World, entity: Entity, controls: &TermControls) -> Option<EditableState> {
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
        terms: capture_terms(world, entity, controls, &[]),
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
    controls: &TermControls,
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
    if dirty.supports {
        // Fixed and gliding supports hold the shape the solver state was built from: restart
        // it so a vertex fixed now stays where it is now.
        if let Some(mut states) = world.get_resource_mut::<SolverStates>() {
            states.0.remove(&entity);
        }
    }
    let terms = capture_terms(world, entity, controls, &state.terms);
    if dirty.terms || dirty.supports || dirty.handles {
        for t in &terms {
            if let Some(c) = controls.get(t.name) {
                (c.write)(world, entity, if t.enabled { t.weight } else { 0.0 });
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
        let controls = TermControls::default();
        let mut state = capture(&world, e, &controls).unwrap();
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
        let terms = apply(&mut world, e, &state, dirty, &controls);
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
        let controls = TermControls::default();
        let mut state = capture(&world, e, &controls).unwrap();
        state.positions.pop();
        state.handles.0.push((999, DVec3::ZERO));
        apply(&mut world, e, &state, Dirty::ALL, &controls);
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
