//! The plugin API: constraints and energies contribute linearized rows to a step.
//!
//! One trait serves both: a type registered with [`NerviAppExt::add_constraint`] is an equation
//! to satisfy (rows weighted by its weight, counted for convergence); one registered with
//! [`NerviAppExt::add_energy`] is a quadratic energy ‖Kx − s‖² (rows weighted by δ·weight, not
//! counted for convergence). Registration records a type-erased accessor in [`TermRegistry`]
//! rather than adding one system per type: a single exclusive step then computes every term's
//! rows in parallel and the same code serves the interactive `Update` step and headless solves.
//!
//! The registry is the single source of truth for everything user-facing: a term's unique
//! name, one-line description, default weight, kind, scene-file table and metrics come from
//! its `Constraint` impl, and scene files, `--constraints`/`--weights`, the playground's panel
//! and `nervi constraints` read them from [`TermRegistry`]. A plugin author writes the struct,
//! the impl and a test, registers it, and touches no other crate.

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

/// Weight factor of hard rows ([`Constraint::HARD`], e.g. gliding supports) relative to
/// weight 1: they count 100² = 10⁴ times as much in the least-squares step, so they hold to
/// ~10⁻⁴ of an edge length per step. Fixed vertices need no factor: they are held.
pub const HARD_WEIGHT: f64 = 100.0;

/// A constraint or energy (see module docs). Rows must be dimensionless (divide lengths by
/// `design.length_scale`, loads by the mean vertex load, …) so that weight 1 means "as important
/// as the others" at any scale. The number of rows and their columns should depend only on
/// topology and layout; when they change, the solver redoes its symbolic analysis (slow).
pub trait Constraint: Component<Mutability = bevy_ecs::component::Mutable> + Default {
    /// Name used in scene files, metrics tables and error messages; unique in a registry.
    const NAME: &'static str;

    /// One line for listings (`nervi constraints`, the playground's tooltips).
    const DESCRIPTION: &'static str;

    /// The weight a scene or `--constraints` gives it when none is named.
    const DEFAULT_WEIGHT: f64 = 1.0;

    /// Keys of its scene-file table `[NAME]` (its settings beyond the weight), for listings.
    const SCENE_KEYS: &'static [&'static str] = &[];

    /// Keys of the metrics it reports.
    const METRICS: &'static [&'static str] = &[];

    /// A hard constraint (supports): the solver weights its rows by [`HARD_WEIGHT`] on top of
    /// the weight, which stays the user's.
    const HARD: bool = false;

    /// For energies: a regularizer (fairness) that keeps the early, large steps smooth and then
    /// fades so that it never trades away a constraint (see `EnergySchedule` in
    /// `projection.rs`). Targets the user asked for (closeness, material, curvature) keep their
    /// weight.
    const REGULARIZER: bool = false;

    /// A design with this term backtracks unless its settings say otherwise
    /// ([`SolverSettings::backtrack`](super::SolverSettings::backtrack) `None`): before ε
    /// grows after a rejected trial, half the step is tried on the same factorization. For
    /// terms whose Gauss–Newton steps often overshoot by a merit ratio of 1–3, where a
    /// rejection would cost a factorization.
    const BACKTRACK: bool = false;

    fn weight(&self) -> f64;

    fn set_weight(&mut self, weight: f64);

    /// The component a scene (or `--constraints`) asks for: `weight` from `[constraints]` and,
    /// if the scene has one, its table `[NAME]` as JSON. The default takes no table.
    fn from_scene(weight: f64, table: Option<&serde_json::Value>) -> Result<Self, String> {
        if let Some(t) = table.filter(|t| t.as_object().is_none_or(|o| !o.is_empty())) {
            return Err(format!(
                "[{}] takes no settings (got {t}); its weight goes in [constraints]",
                Self::NAME
            ));
        }
        let mut term = Self::default();
        term.set_weight(weight);
        Ok(term)
    }

    /// Further components the design needs with this term (e.g. the allowable stress of
    /// equilibrium), from its scene table; inserted after the term.
    fn spawn_extras(
        _table: Option<&serde_json::Value>,
        _entity: &mut EntityWorldMut,
    ) -> Result<(), String> {
        Ok(())
    }

    /// The scene table `[NAME]` describing this component (inverse of [`Self::from_scene`]),
    /// for writing scenes; `None` when it has no settings.
    fn scene_table(&self) -> Option<serde_json::Value> {
        None
    }

    /// Declare auxiliary variable blocks (called when the layout is built).
    fn variables(&self, _design: &DesignRef, _layout: &mut LayoutBuilder) {}

    /// What this term needs of its design beyond its own component (another term, a kind of
    /// mesh), checked before every step: an `Err` fails the step with
    /// [`super::SolveError::BadInput`] naming the term, instead of rows that mean nothing.
    fn check(&self, _design: &DesignRef, _layout: &Layout) -> Result<(), String> {
        Ok(())
    }

    /// Initial values of the auxiliary variables (positions are already set in `x`).
    fn initialize(&self, _design: &DesignRef, _layout: &Layout, _x: &mut [f64]) {}

    /// Unknowns this term holds at given values (physical units), e.g. fixed supports: the
    /// solver sets them and removes them from the step (see `held.rs`) rather than weighting
    /// rows that pull them there.
    fn held(&self, _design: &DesignRef, _layout: &Layout, _out: &mut Vec<(usize, f64)>) {}

    /// Called once at the start of every step, before any rows, with the unknowns the step
    /// linearizes at: an iteratively reweighted term (IRLS, thesis §5.5, §6.5) refreshes its
    /// weights here (interior mutability), and they stay fixed through the step's trials, so
    /// that its rows are differentiable as written and the trials' merits compare like with
    /// like. Returns true when its rows changed: the solver then recomputes the rows at this
    /// point instead of reusing those of the last accepted trial.
    fn begin_step(&self, _design: &DesignRef, _x: &Vars) -> bool {
        false
    }

    /// Linearized rows at the current unknowns.
    fn rows(&self, design: &DesignRef, x: &Vars, out: &mut Rows);

    /// Metrics in physical units at the current unknowns.
    fn metrics(&self, _design: &DesignRef, _x: &Vars, _out: &mut Metrics) {}
}

/// A term's scene table `[name]` read into its settings struct (all optional: no table is
/// the struct's default), with serde's message prefixed by the table's name.
pub fn parse_scene_table<T: serde::de::DeserializeOwned + Default>(
    name: &str,
    table: Option<&serde_json::Value>,
) -> Result<T, String> {
    match table {
        None => Ok(T::default()),
        Some(t) => serde_json::from_value(t.clone()).map_err(|e| format!("[{name}] {e}")),
    }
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
    fn check(&self, design: &DesignRef, layout: &Layout) -> Result<(), String>;
    fn initialize(&self, design: &DesignRef, layout: &Layout, x: &mut [f64]);
    fn held(&self, design: &DesignRef, layout: &Layout, out: &mut Vec<(usize, f64)>);
    fn begin_step(&self, design: &DesignRef, x: &Vars) -> bool;
    fn rows(&self, design: &DesignRef, x: &Vars, out: &mut Rows);
    fn metrics(&self, design: &DesignRef, x: &Vars, out: &mut Metrics);
    /// [`Constraint::BACKTRACK`].
    fn backtracks(&self) -> bool;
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
    fn check(&self, d: &DesignRef, l: &Layout) -> Result<(), String> {
        Constraint::check(self, d, l)
    }
    fn initialize(&self, d: &DesignRef, l: &Layout, x: &mut [f64]) {
        Constraint::initialize(self, d, l, x)
    }
    fn held(&self, d: &DesignRef, l: &Layout, out: &mut Vec<(usize, f64)>) {
        Constraint::held(self, d, l, out)
    }
    fn begin_step(&self, d: &DesignRef, x: &Vars) -> bool {
        Constraint::begin_step(self, d, x)
    }
    fn rows(&self, d: &DesignRef, x: &Vars, out: &mut Rows) {
        Constraint::rows(self, d, x, out)
    }
    fn backtracks(&self) -> bool {
        T::BACKTRACK
    }
    fn metrics(&self, d: &DesignRef, x: &Vars, out: &mut Metrics) {
        Constraint::metrics(self, d, x, out)
    }
}

type Getter = for<'w> fn(EntityRef<'w>) -> Option<&'w dyn DynTerm>;
type Spawner = fn(&mut EntityWorldMut, f64, Option<&serde_json::Value>) -> Result<(), String>;
type Remover = fn(&mut EntityWorldMut);
type WeightSetter = fn(&mut EntityWorldMut, f64) -> bool;
type TableReader = for<'w> fn(EntityRef<'w>) -> Option<serde_json::Value>;

/// One registered term and everything user-facing about it (see the module docs).
#[derive(Clone, Copy)]
pub struct TermEntry {
    pub name: &'static str,
    pub kind: TermKind,
    /// [`Constraint::REGULARIZER`].
    pub regularizer: bool,
    /// [`Constraint::HARD`].
    pub hard: bool,
    pub description: &'static str,
    pub default_weight: f64,
    pub scene_keys: &'static [&'static str],
    pub metrics: &'static [&'static str],
    type_id: std::any::TypeId,
    get: Getter,
    spawn: Spawner,
    remove: Remover,
    set_weight: WeightSetter,
    table: TableReader,
}

impl TermEntry {
    pub fn get<'w>(&self, e: EntityRef<'w>) -> Option<&'w dyn DynTerm> {
        (self.get)(e)
    }

    /// A weight this term can take: finite and ≥ 0.
    pub fn check_weight(&self, weight: f64) -> Result<(), String> {
        if weight.is_finite() && weight >= 0.0 {
            Ok(())
        } else {
            Err(format!(
                "constraint `{}`: weight {weight} must be finite and ≥ 0",
                self.name
            ))
        }
    }

    /// Inserts the term (and its extras) built from a scene's weight and table.
    pub fn spawn(
        &self,
        e: &mut EntityWorldMut,
        weight: f64,
        table: Option<&serde_json::Value>,
    ) -> Result<(), String> {
        self.check_weight(weight)?;
        (self.spawn)(e, weight, table)
    }

    pub fn remove(&self, e: &mut EntityWorldMut) {
        (self.remove)(e)
    }

    /// Sets the weight of the design's term; false if it has none.
    pub fn set_weight(&self, e: &mut EntityWorldMut, weight: f64) -> bool {
        (self.set_weight)(e, weight)
    }

    /// The design's term as a scene table, if it has settings.
    pub fn scene_table(&self, e: EntityRef) -> Option<serde_json::Value> {
        (self.table)(e)
    }

    /// Whether the kind is `hard` (a constraint) or an energy, as listings write it.
    pub fn kind_name(&self) -> &'static str {
        match (self.kind, self.regularizer) {
            (TermKind::Constraint, _) if self.hard => "hard constraint",
            (TermKind::Constraint, _) => "constraint",
            (TermKind::Energy, true) => "energy (regularizer)",
            (TermKind::Energy, false) => "energy",
        }
    }
}

/// Every registered constraint and energy type, in registration order.
#[derive(Resource, Default, Clone)]
pub struct TermRegistry {
    entries: Vec<TermEntry>,
}

impl std::fmt::Debug for TermRegistry {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_list().entries(self.names()).finish()
    }
}

impl TermRegistry {
    /// Registers `T`. A second registration of the same type is ignored (plugins may share a
    /// term); another type under a name already taken is an error naming it.
    pub fn register<T: Constraint>(&mut self, kind: TermKind) -> Result<(), String> {
        fn get<'w, T: Constraint>(e: EntityRef<'w>) -> Option<&'w dyn DynTerm> {
            e.get::<T>().map(|t| t as &dyn DynTerm)
        }
        fn spawn<T: Constraint>(
            e: &mut EntityWorldMut,
            weight: f64,
            table: Option<&serde_json::Value>,
        ) -> Result<(), String> {
            e.insert(T::from_scene(weight, table)?);
            T::spawn_extras(table, e)
        }
        fn remove<T: Constraint>(e: &mut EntityWorldMut) {
            e.remove::<T>();
        }
        fn set_weight_of<T: Constraint>(e: &mut EntityWorldMut, weight: f64) -> bool {
            match e.get_mut::<T>() {
                Some(mut t) => {
                    t.set_weight(weight);
                    true
                }
                None => false,
            }
        }
        fn table<T: Constraint>(e: EntityRef) -> Option<serde_json::Value> {
            e.get::<T>().and_then(Constraint::scene_table)
        }
        if let Some(other) = self.entries.iter().find(|e| e.name == T::NAME) {
            if other.type_id == std::any::TypeId::of::<T>() {
                return Ok(());
            }
            return Err(format!(
                "two constraints are registered as `{}`; names must be unique",
                T::NAME
            ));
        }
        self.entries.push(TermEntry {
            name: T::NAME,
            kind,
            regularizer: T::REGULARIZER,
            hard: T::HARD,
            description: T::DESCRIPTION,
            default_weight: T::DEFAULT_WEIGHT,
            scene_keys: T::SCENE_KEYS,
            metrics: T::METRICS,
            type_id: std::any::TypeId::of::<T>(),
            get: get::<T>,
            spawn: spawn::<T>,
            remove: remove::<T>,
            set_weight: set_weight_of::<T>,
            table: table::<T>,
        });
        Ok(())
    }

    pub fn entries(&self) -> &[TermEntry] {
        &self.entries
    }

    /// The entry called `name`.
    pub fn entry(&self, name: &str) -> Option<&TermEntry> {
        self.entries.iter().find(|e| e.name == name)
    }

    /// The registered names, in registration order.
    pub fn names(&self) -> Vec<&'static str> {
        self.entries.iter().map(|e| e.name).collect()
    }

    /// The entry called `name`, or an error listing the known names.
    pub fn require(&self, name: &str) -> Result<&TermEntry, String> {
        self.entry(name).ok_or_else(|| {
            format!(
                "unknown constraint `{name}` (known: {})",
                self.names().join(", ")
            )
        })
    }
}

/// Registration of terms on a bevy `App`.
pub trait NerviAppExt {
    fn add_constraint<T: Constraint>(&mut self) -> &mut Self;
    fn add_energy<T: Constraint>(&mut self) -> &mut Self;
}

/// Registration of terms on a bevy `App`. A name taken by another type panics at startup
/// with a message naming it (a plugin author's error, like a duplicate bevy plugin).
impl NerviAppExt for App {
    fn add_constraint<T: Constraint>(&mut self) -> &mut Self {
        register::<T>(self, TermKind::Constraint)
    }
    fn add_energy<T: Constraint>(&mut self) -> &mut Self {
        register::<T>(self, TermKind::Energy)
    }
}

fn register<T: Constraint>(app: &mut App, kind: TermKind) -> &mut App {
    if let Err(e) = app
        .world_mut()
        .get_resource_or_init::<TermRegistry>()
        .register::<T>(kind)
    {
        panic!("{e}");
    }
    app
}
