//! The plugin API: constraints and energies contribute linearized rows to a step.
//!
//! One trait serves both: a type registered with [`NerviAppExt::add_constraint`] is an equation
//! to satisfy (rows weighted by its weight, counted for convergence); one registered with
//! [`NerviAppExt::add_energy`] is a quadratic energy ‖Kx − s‖² (rows weighted by δ·weight, not
//! counted for convergence). Registration records a type-erased accessor in [`TermRegistry`]
//! rather than adding one system per type: a single exclusive step then computes every term's
//! rows in parallel and the same code serves the interactive `Update` step and headless solves.

use super::layout::{Block, Layout, LayoutBuilder};
use super::rows::Rows;
use crate::mesh::{DVec3, PolyMesh};
use crate::schema::{Handles, Loads, Metrics, Reference, Supports};
use bevy_app::App;
use bevy_ecs::prelude::*;
use bevy_ecs::world::EntityRef;

/// What a term sees of its design while it declares variables or writes rows.
#[derive(Clone, Copy)]
pub struct DesignRef<'w> {
    pub entity: EntityRef<'w>,
    pub mesh: &'w PolyMesh,
    /// Positions when the layout was built (the initial shape of this solve).
    pub initial: &'w [DVec3],
    /// Mean edge length of `initial`: the unit that makes rows and unknowns dimensionless.
    pub length_scale: f64,
}

impl<'w> DesignRef<'w> {
    pub fn get<C: Component>(&self) -> Option<&'w C> {
        self.entity.get::<C>()
    }
    pub fn supports(&self) -> Option<&'w Supports> {
        self.get()
    }
    pub fn loads(&self) -> Option<&'w Loads> {
        self.get()
    }
    pub fn handles(&self) -> Option<&'w Handles> {
        self.get()
    }
    pub fn reference(&self) -> Option<&'w Reference> {
        self.get()
    }
}

/// The current unknowns with their layout.
#[derive(Clone, Copy)]
pub struct Vars<'a> {
    pub x: &'a [f64],
    pub layout: &'a Layout,
}

impl Vars<'_> {
    #[inline]
    pub fn position(&self, v: usize) -> DVec3 {
        self.vec3(self.layout.positions(), v)
    }

    /// Columns of the x, y, z unknowns of vertex `v`.
    #[inline]
    pub fn position_cols(&self, v: usize) -> [usize; 3] {
        cols3(self.layout.positions(), v)
    }

    #[inline]
    pub fn vec3(&self, block: &Block, i: usize) -> DVec3 {
        let c = block.col(i, 0);
        DVec3::new(self.x[c], self.x[c + 1], self.x[c + 2])
    }

    pub fn block(&self, name: &str) -> &Block {
        self.layout
            .block(name)
            .unwrap_or_else(|| panic!("block `{name}` was not declared in `variables`"))
    }

    /// All vertex positions.
    pub fn positions(&self) -> Vec<DVec3> {
        (0..self.layout.positions().count())
            .map(|v| self.position(v))
            .collect()
    }
}

/// Columns of the three components of element `i` of a 3-vector block.
#[inline]
pub fn cols3(block: &Block, i: usize) -> [usize; 3] {
    let c = block.col(i, 0);
    [c, c + 1, c + 2]
}

/// A constraint or energy (see module docs). Rows must be dimensionless (divide lengths by
/// `design.length_scale`, loads by the mean vertex load, …) so that weight 1 means "as important
/// as the others" at any scale. The number of rows and their columns should depend only on
/// topology and layout; when they change, the solver redoes its symbolic analysis (slow).
pub trait Constraint: Component {
    /// Name used in scene files, metrics tables and error messages.
    const NAME: &'static str;

    /// For energies: a regularizer (fairness) that keeps the early, large steps smooth and then
    /// fades so that it never trades away a constraint (see `EnergySchedule` in
    /// `projection.rs`). Targets the user asked for (closeness, material, curvature) keep their
    /// weight.
    const REGULARIZER: bool = false;

    fn weight(&self) -> f64;

    /// Declare auxiliary variable blocks (called when the layout is built).
    fn variables(&self, _design: &DesignRef, _layout: &mut LayoutBuilder) {}

    /// Initial values of the auxiliary variables (positions are already set in `x`).
    fn initialize(&self, _design: &DesignRef, _layout: &Layout, _x: &mut [f64]) {}

    /// Unknowns this term holds at given values (physical units), e.g. fixed supports: the
    /// solver sets them and removes them from the step (see `held.rs`) rather than weighting
    /// rows that pull them there.
    fn held(&self, _design: &DesignRef, _layout: &Layout, _out: &mut Vec<(usize, f64)>) {}

    /// Linearized rows at the current unknowns.
    fn rows(&self, design: &DesignRef, x: &Vars, out: &mut Rows);

    /// Metrics in physical units at the current unknowns.
    fn metrics(&self, _design: &DesignRef, _x: &Vars, _out: &mut Metrics) {}
}

/// Whether a term's rows are constraints or energy (see module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TermKind {
    Constraint,
    Energy,
}

/// Object-safe face of [`Constraint`].
pub trait DynTerm: Send + Sync {
    fn name(&self) -> &'static str;
    fn weight(&self) -> f64;
    fn variables(&self, design: &DesignRef, layout: &mut LayoutBuilder);
    fn initialize(&self, design: &DesignRef, layout: &Layout, x: &mut [f64]);
    fn held(&self, design: &DesignRef, layout: &Layout, out: &mut Vec<(usize, f64)>);
    fn rows(&self, design: &DesignRef, x: &Vars, out: &mut Rows);
    fn metrics(&self, design: &DesignRef, x: &Vars, out: &mut Metrics);
}

impl<T: Constraint> DynTerm for T {
    fn name(&self) -> &'static str {
        T::NAME
    }
    fn weight(&self) -> f64 {
        Constraint::weight(self)
    }
    fn variables(&self, d: &DesignRef, l: &mut LayoutBuilder) {
        Constraint::variables(self, d, l)
    }
    fn initialize(&self, d: &DesignRef, l: &Layout, x: &mut [f64]) {
        Constraint::initialize(self, d, l, x)
    }
    fn held(&self, d: &DesignRef, l: &Layout, out: &mut Vec<(usize, f64)>) {
        Constraint::held(self, d, l, out)
    }
    fn rows(&self, d: &DesignRef, x: &Vars, out: &mut Rows) {
        Constraint::rows(self, d, x, out)
    }
    fn metrics(&self, d: &DesignRef, x: &Vars, out: &mut Metrics) {
        Constraint::metrics(self, d, x, out)
    }
}

type Getter = for<'w> fn(EntityRef<'w>) -> Option<&'w dyn DynTerm>;

#[derive(Clone, Copy)]
pub struct TermEntry {
    pub name: &'static str,
    pub kind: TermKind,
    /// [`Constraint::REGULARIZER`].
    pub regularizer: bool,
    get: Getter,
}

impl TermEntry {
    pub fn get<'w>(&self, e: EntityRef<'w>) -> Option<&'w dyn DynTerm> {
        (self.get)(e)
    }
}

/// Every registered constraint and energy type, in registration order.
#[derive(Resource, Default, Clone)]
pub struct TermRegistry {
    entries: Vec<TermEntry>,
}

impl TermRegistry {
    pub fn register<T: Constraint>(&mut self, kind: TermKind) {
        if self.entries.iter().any(|e| e.name == T::NAME) {
            return;
        }
        fn get<'w, T: Constraint>(e: EntityRef<'w>) -> Option<&'w dyn DynTerm> {
            e.get::<T>().map(|t| t as &dyn DynTerm)
        }
        self.entries.push(TermEntry {
            name: T::NAME,
            kind,
            regularizer: T::REGULARIZER,
            get: get::<T>,
        });
    }

    pub fn entries(&self) -> &[TermEntry] {
        &self.entries
    }
}

/// Registration of terms on a bevy `App`.
pub trait NerviAppExt {
    fn add_constraint<T: Constraint>(&mut self) -> &mut Self;
    fn add_energy<T: Constraint>(&mut self) -> &mut Self;
}

impl NerviAppExt for App {
    fn add_constraint<T: Constraint>(&mut self) -> &mut Self {
        self.world_mut()
            .get_resource_or_init::<TermRegistry>()
            .register::<T>(TermKind::Constraint);
        self
    }
    fn add_energy<T: Constraint>(&mut self) -> &mut Self {
        self.world_mut()
            .get_resource_or_init::<TermRegistry>()
            .register::<T>(TermKind::Energy);
        self
    }
}
