//! Scene files (TOML): a mesh, supports, loads, constraints with weights, solver settings, and
//! per constraint an optional table `[name]` of its settings. The schema is documented in
//! README.md; unknown keys are errors, not silently ignored. Which constraints exist, their
//! default weights and what their tables hold come from the [`TermRegistry`] (the plugins),
//! not from this file.

use bevy_ecs::prelude::*;
use nervi_core::mesh::obj::read_obj;
use nervi_core::mesh::{MeshData, primitives};
use nervi_core::prelude::*;
use nervi_core::solver::{DesignSettings, Ordering, TermRegistry};
use nervi_equilibrium::check_inputs;
use nervi_geometry::{FixedVertices, Gliding, HandleTargets};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Loads given to a bare mesh (OBJ input, benchmarks) that asks for equilibrium: a steel
/// gridshell's members (0.5 kN/m) and glazing with maintenance load (1.5 kN/m²).
pub const DEFAULT_LOADS: (f64, f64) = (0.5, 1.5);

#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    #[error("{file}: cannot read: {source}")]
    Io {
        file: String,
        source: std::io::Error,
    },
    #[error("{file}: {message}")]
    Parse { file: String, message: String },
    #[error("{0}")]
    Mesh(#[from] nervi_core::mesh::obj::ObjError),
    #[error("{file}: {message}")]
    Invalid { file: String, message: String },
}

/// A scene file as written. Its sections are typed; any other top-level table must be the
/// settings table of a registered constraint named in `[constraints]` (checked by
/// [`Scene::from_spec`], which knows the registry).
#[derive(Debug, Clone, Deserialize, Serialize, Default)]
pub struct SceneFile {
    pub mesh: MeshSpec,
    #[serde(default)]
    pub supports: SupportSpec,
    #[serde(default)]
    pub loads: LoadSpec,
    #[serde(default)]
    pub constraints: BTreeMap<String, f64>,
    #[serde(default)]
    pub solver: SolverSpec,
    #[serde(default)]
    pub handles: Vec<HandleSpec>,
    #[serde(default, skip_serializing_if = "AnalysisSpec::is_empty")]
    pub analysis: AnalysisSpec,
    /// The frame model of `nervi analyze` (and the playground's live analysis).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frame: Option<FrameSpec>,
    /// The built gridshell of `nervi export` and the walkthrough (gap, glass, sizing, …);
    /// their flags override it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub build: Option<nervi_build::BuildSettings>,
    /// Constraint tables, e.g. `[equilibrium]`, and anything misspelt (an error later).
    #[serde(flatten)]
    pub tables: BTreeMap<String, toml::Value>,
}

impl SceneFile {
    /// Reads and parses a scene file (not yet checked against its mesh: see [`Scene::load`]).
    pub fn load(path: &Path) -> Result<Self, SceneError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| SceneError::Io {
            file: file.clone(),
            source,
        })?;
        toml::from_str(&text).map_err(|e| SceneError::Parse {
            file,
            message: e.to_string().trim().replace('\n', " "),
        })
    }

    /// Writes the scene as TOML under a comment header.
    pub fn save(&self, path: &Path, header: &str) -> Result<(), String> {
        let body = toml::to_string(self).map_err(|e| format!("scene: {e}"))?;
        let head: String = header.lines().map(|l| format!("# {l}\n")).collect();
        std::fs::write(path, format!("{head}{body}"))
            .map_err(|e| format!("{}: cannot write: {e}", path.display()))
    }
}

/// Either `file` (OBJ, relative to the scene file) or a `primitive`.
#[derive(Debug, Clone, Deserialize, Serialize, Default)]
#[serde(deny_unknown_fields)]
pub struct MeshSpec {
    pub file: Option<PathBuf>,
    /// `noisy_quad_dome` (n, span, seed) or `quad_grid` (n, span).
    pub primitive: Option<String>,
    pub n: Option<usize>,
    pub span: Option<f64>,
    pub seed: Option<u64>,
    /// Optional OBJ of the surface to stay close to (default: the input mesh).
    pub reference: Option<PathBuf>,
}

#[derive(Debug, Clone, Deserialize, Serialize, Default)]
#[serde(deny_unknown_fields)]
pub struct SupportSpec {
    /// Applied to every boundary vertex first: "fixed", "gliding", "gliding_z_fixed", "free".
    pub boundary: Option<String>,
    /// Explicit 0-based vertex lists, applied after `boundary`.
    #[serde(default)]
    pub fixed: Vec<usize>,
    #[serde(default)]
    pub gliding: Vec<usize>,
    #[serde(default)]
    pub gliding_z_fixed: Vec<usize>,
    #[serde(default)]
    pub free: Vec<usize>,
}

#[derive(Debug, Clone, Deserialize, Serialize, Default)]
#[serde(deny_unknown_fields)]
pub struct LoadSpec {
    #[serde(default)]
    pub self_weight_kn_per_m: f64,
    #[serde(default)]
    pub area_kn_per_m2: f64,
    /// `[[vertex, kN], …]`
    #[serde(default)]
    pub point_kn: Vec<(usize, f64)>,
}

#[derive(Debug, Clone, Deserialize, Serialize, Default)]
#[serde(deny_unknown_fields)]
pub struct SolverSpec {
    pub iterations: Option<usize>,
    pub epsilon: Option<f64>,
    pub delta: Option<f64>,
    pub tolerance: Option<f64>,
    pub step_tolerance: Option<f64>,
    /// "auto" (default), "amd" or "nested_dissection".
    pub ordering: Option<String>,
    /// Solve only the non-position unknowns (e.g. force densities of a given geometry).
    pub freeze_positions: Option<bool>,
    /// Step control on (default) or off (plain Gauss–Newton, for comparison).
    pub step_control: Option<bool>,
    /// Trials per step of the step control (a rejected trial is solved again with a larger ε).
    pub max_trials: Option<usize>,
    /// Try half a rejected step before raising ε (default: as the constraints ask; the
    /// alignment does).
    pub backtrack: Option<bool>,
    /// Largest move of a vertex coordinate per step, in mean edge lengths.
    pub trust_radius: Option<f64>,
    /// RMS constraint residual below which regularizing energies (fairness) fade, in (0, 1].
    pub energy_fade_residual: Option<f64>,
    /// Fraction of their weight they fade to, in (0, 1].
    pub energy_floor: Option<f64>,
}

/// Analyses kept up to date on the design (outputs, not constraints).
#[derive(Debug, Clone, Deserialize, Serialize, Default)]
#[serde(deny_unknown_fields)]
pub struct AnalysisSpec {
    /// Ball radius (m) of the curvature shape operators (thesis eq. 4.3); unset: none.
    pub curvature_radius: Option<f64>,
}

impl AnalysisSpec {
    fn is_empty(&self) -> bool {
        self.curvature_radius.is_none()
    }
}

/// `[frame]`: sections (mm, e.g. `rhs 120x60x5`), joints, supports, self-weight and sizing
/// of the frame analysis; `nervi analyze`'s flags override them.
#[derive(Debug, Clone, Deserialize, Serialize, Default, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct FrameSpec {
    pub section: Option<String>,
    /// Section of the members on the mesh boundary (edge beams).
    pub boundary_section: Option<String>,
    /// `rigid` or `pinned`.
    pub joints: Option<String>,
    /// `pinned` or `clamped`.
    pub supports: Option<String>,
    /// `sections` or `scene`.
    pub self_weight: Option<String>,
    /// Fully stressed sizing.
    #[serde(default)]
    pub size: bool,
    /// Sections of single members, by their end vertices.
    #[serde(default)]
    pub members: Vec<FrameMemberSpec>,
}

#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct FrameMemberSpec {
    /// End vertices of each member, e.g. `[[0, 1], [1, 2]]`.
    pub members: Vec<[usize; 2]>,
    pub section: String,
}

impl FrameSpec {
    /// The analysis settings, with `overrides` (`nervi analyze`'s flags) taking precedence.
    pub fn settings(&self, overrides: &FrameSpec) -> Result<nervi_analysis::FrameAnalysis, String> {
        use nervi_analysis::{
            FrameAnalysis, FrameSettings, Joints, Section, SelfWeight, Sizing, SupportCondition,
        };
        let pick = |o: &Option<String>, s: &Option<String>| o.clone().or_else(|| s.clone());
        let mut f = FrameSettings::default();
        if let Some(s) = pick(&overrides.section, &self.section) {
            f.section = Section::parse(&s)?;
        }
        if let Some(s) = pick(&overrides.boundary_section, &self.boundary_section) {
            f.boundary_section =
                Some(Section::parse(&s).map_err(|e| format!("boundary_section: {e}"))?);
        }
        if let Some(j) = pick(&overrides.joints, &self.joints) {
            f.joints = match j.as_str() {
                "rigid" => Joints::Rigid,
                "pinned" => Joints::Pinned,
                o => return Err(format!("joints `{o}`: rigid or pinned")),
            };
        }
        if let Some(j) = pick(&overrides.supports, &self.supports) {
            f.supports = match j.as_str() {
                "pinned" => SupportCondition::Pinned,
                "clamped" => SupportCondition::Clamped,
                o => return Err(format!("supports `{o}`: pinned or clamped")),
            };
        }
        if let Some(j) = pick(&overrides.self_weight, &self.self_weight) {
            f.self_weight = match j.as_str() {
                "sections" => SelfWeight::Sections,
                "scene" => SelfWeight::Scene,
                o => return Err(format!("self_weight `{o}`: sections or scene")),
            };
        }
        for m in self.members.iter().chain(&overrides.members) {
            let section = Section::parse(&m.section)?;
            f.member_sections
                .extend(m.members.iter().map(|&ab| (ab, section)));
        }
        Ok(FrameAnalysis {
            frame: f,
            sizing: (self.size || overrides.size).then(Sizing::default),
        })
    }
}

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct HandleSpec {
    pub vertex: usize,
    pub target: [f64; 3],
}

/// A loaded scene: the mesh and everything to put on the design entity.
#[derive(Debug, Clone)]
pub struct Scene {
    pub name: String,
    pub data: MeshData,
    pub reference: Option<MeshData>,
    pub supports: Supports,
    pub loads: Loads,
    pub handles: Handles,
    pub curvature: Option<CurvatureAnalysis>,
    /// The `[frame]` table (checked when loaded: sections parse, members are edges).
    pub frame: FrameSpec,
    /// The `[build]` table (validated when loaded), or the defaults.
    pub build: nervi_build::BuildSettings,
    pub constraints: Vec<(String, f64)>,
    /// The settings table of each constraint that has one (as JSON for the registry).
    pub tables: BTreeMap<String, serde_json::Value>,
    pub settings: SolverSettings,
    /// The terms a design may have (from the plugins the scene was loaded with).
    pub registry: TermRegistry,
}

/// The registry of every plugin the `nervi` command runs ([`crate::NerviPlugins`]).
pub fn registry() -> TermRegistry {
    crate::headless_app()
        .world()
        .resource::<TermRegistry>()
        .clone()
}

fn invalid(file: &str, message: impl Into<String>) -> SceneError {
    SceneError::Invalid {
        file: file.to_string(),
        message: message.into(),
    }
}

impl Scene {
    /// Loads a scene file with the `nervi` command's plugins.
    pub fn load(path: &Path) -> Result<Self, SceneError> {
        Self::load_with(path, &registry())
    }

    /// Loads a scene file for the terms of `registry` (an app with other plugins).
    pub fn load_with(path: &Path, registry: &TermRegistry) -> Result<Self, SceneError> {
        let spec = SceneFile::load(path)?;
        let dir = path.parent().unwrap_or(Path::new("."));
        Self::from_spec(spec, dir, &path.display().to_string(), registry)
    }

    pub fn from_spec(
        spec: SceneFile,
        dir: &Path,
        file: &str,
        registry: &TermRegistry,
    ) -> Result<Self, SceneError> {
        let data = match (&spec.mesh.file, &spec.mesh.primitive) {
            (Some(f), None) => read_obj(&dir.join(f))?,
            (None, Some(p)) => primitive(p, &spec.mesh).map_err(|m| invalid(file, m))?,
            _ => {
                return Err(invalid(
                    file,
                    "[mesh] needs exactly one of `file` or `primitive`",
                ));
            }
        };
        let reference = match &spec.mesh.reference {
            Some(f) => Some(read_obj(&dir.join(f))?),
            None => None,
        };
        let n = data.positions.len();
        let mut supports = Supports::free(n);
        if let Some(b) = &spec.supports.boundary {
            let kind = parse_support(b).ok_or_else(|| {
                invalid(
                    file,
                    format!(
                        "[supports] boundary = \"{b}\": expected fixed, gliding, gliding_z_fixed or free"
                    ),
                )
            })?;
            supports = Supports::boundary(&data.mesh, kind);
        }
        for (list, kind) in [
            (&spec.supports.fixed, Support::Fixed),
            (&spec.supports.gliding, Support::Gliding { z_fixed: false }),
            (
                &spec.supports.gliding_z_fixed,
                Support::Gliding { z_fixed: true },
            ),
            (&spec.supports.free, Support::Free),
        ] {
            for &v in list {
                if v >= n {
                    return Err(invalid(
                        file,
                        format!("[supports] vertex {v} does not exist (the mesh has {n} vertices)"),
                    ));
                }
                supports.0[v] = kind;
            }
        }
        for &(v, kn) in &spec.loads.point_kn {
            if v >= n || !kn.is_finite() {
                return Err(invalid(
                    file,
                    format!("[loads] point load ({v}, {kn}) is invalid"),
                ));
            }
        }
        for (key, v) in [
            ("self_weight_kn_per_m", spec.loads.self_weight_kn_per_m),
            ("area_kn_per_m2", spec.loads.area_kn_per_m2),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(invalid(
                    file,
                    format!("[loads] {key} = {v} must be a finite number ≥ 0"),
                ));
            }
        }
        let loads = Loads {
            self_weight_kn_per_m: spec.loads.self_weight_kn_per_m,
            area_kn_per_m2: spec.loads.area_kn_per_m2,
            point_kn: spec.loads.point_kn.clone(),
        };
        let mut handles = Handles::default();
        for h in &spec.handles {
            if h.vertex >= n || !h.target.iter().all(|c| c.is_finite()) {
                return Err(invalid(
                    file,
                    format!("[[handles]] vertex {} is invalid", h.vertex),
                ));
            }
            handles.0.push((h.vertex, DVec3::from_array(h.target)));
        }
        let curvature = spec
            .analysis
            .curvature_radius
            .map(CurvatureAnalysis::new)
            .transpose()
            .map_err(|e| invalid(file, format!("[analysis] curvature_radius: {e}")))?;
        let frame = spec.frame.clone().unwrap_or_default();
        let frame_settings = frame
            .settings(&FrameSpec::default())
            .map_err(|m| invalid(file, format!("[frame] {m}")))?;
        nervi_analysis::frame_model(
            &data.mesh,
            &data.positions,
            None,
            None,
            None,
            &frame_settings.frame,
        )
        .map_err(|m| invalid(file, format!("[frame] {m}")))?;
        let build = spec.build.unwrap_or_default();
        build
            .validate()
            .map_err(|m| invalid(file, format!("[build] {m}")))?;
        let mut constraints = Vec::new();
        for (name, &w) in &spec.constraints {
            check_constraint(registry, name, w).map_err(|m| invalid(file, m))?;
            constraints.push((name.clone(), w));
        }
        let mut tables = BTreeMap::new();
        for (name, value) in &spec.tables {
            if registry.entry(name).is_none() {
                return Err(invalid(
                    file,
                    format!(
                        "unknown section [{name}] (sections: mesh, supports, loads, constraints, \
                         solver, handles, analysis, frame, build, and the table of a constraint: {})",
                        registry.names().join(", ")
                    ),
                ));
            }
            if !spec.constraints.contains_key(name) {
                return Err(invalid(
                    file,
                    format!("[{name}] is set but [constraints] has no `{name}`"),
                ));
            }
            let json = serde_json::to_value(value).map_err(|e| invalid(file, e.to_string()))?;
            tables.insert(name.clone(), json);
        }
        check_tables(registry, &constraints, &tables).map_err(|m| invalid(file, m))?;
        let settings = settings(&spec.solver).map_err(|m| invalid(file, m))?;
        let has_equilibrium = constraints.iter().any(|(c, _)| c == "equilibrium");
        if has_equilibrium {
            check_inputs(&data.mesh, &data.positions, Some(&supports), Some(&loads))
                .map_err(|e| invalid(file, e.to_string()))?;
        }
        let name = Path::new(file)
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "design".into());
        Ok(Self {
            name,
            data,
            reference,
            supports,
            loads,
            handles,
            curvature,
            frame,
            build,
            constraints,
            tables,
            settings,
            registry: registry.clone(),
        })
    }

    /// The scene's mesh at the current positions of its `design` (after a solve).
    pub fn solved_data(&self, world: &World, design: Entity) -> Result<MeshData, String> {
        let p = world
            .get::<Positions>(design)
            .ok_or("the design lost its positions")?;
        Ok(MeshData {
            mesh: self.data.mesh.clone(),
            positions: p.0.clone(),
        })
    }

    /// Whether the scene solves for equilibrium.
    pub fn has_equilibrium(&self) -> bool {
        self.constraints.iter().any(|(c, _)| c == "equilibrium")
    }

    /// A scene for a bare mesh: boundary fixed, given constraints, default settings; with
    /// `equilibrium`, the [`DEFAULT_LOADS`]. With the `nervi` command's plugins.
    pub fn from_mesh(
        name: &str,
        data: MeshData,
        constraints: Vec<(String, f64)>,
    ) -> Result<Self, String> {
        Self::from_mesh_with(name, data, constraints, &registry())
    }

    /// [`Scene::from_mesh`] for the terms of `registry`.
    pub fn from_mesh_with(
        name: &str,
        data: MeshData,
        constraints: Vec<(String, f64)>,
        registry: &TermRegistry,
    ) -> Result<Self, String> {
        for (c, w) in &constraints {
            check_constraint(registry, c, *w)?;
        }
        let supports = Supports::boundary(&data.mesh, Support::Fixed);
        let mut loads = Loads::default();
        if constraints.iter().any(|(c, _)| c == "equilibrium") {
            (loads.self_weight_kn_per_m, loads.area_kn_per_m2) = DEFAULT_LOADS;
            check_inputs(&data.mesh, &data.positions, Some(&supports), Some(&loads))
                .map_err(|e| format!("{name}: {e}"))?;
        }
        Ok(Self {
            name: name.to_string(),
            data,
            reference: None,
            supports,
            loads,
            handles: Handles::default(),
            curvature: None,
            frame: FrameSpec::default(),
            build: Default::default(),
            constraints,
            tables: BTreeMap::new(),
            settings: SolverSettings::default(),
            registry: registry.clone(),
        })
    }

    /// Spawns the design entity with all its components. The world should know at least the
    /// scene's terms (its registry); checked constraints cannot fail here.
    pub fn spawn(&self, world: &mut World) -> Entity {
        let e = spawn_design(world, &self.name, self.data.clone());
        let mut ent = world.entity_mut(e);
        ent.insert((
            self.supports.clone(),
            self.loads.clone(),
            self.handles.clone(),
            DesignSettings(self.settings.clone()),
        ));
        if let Some(r) = &self.reference {
            ent.insert(Reference(r.clone()));
        }
        if let Some(c) = self.curvature {
            ent.insert(c);
        }
        let has = |n: &str| self.constraints.iter().any(|(c, _)| c == n);
        // Supports and handles need their constraints to mean anything: add them implicitly.
        if self.supports.fixed().next().is_some() && !has("fixed") {
            ent.insert(FixedVertices::default());
        }
        let gliding = self
            .supports
            .count(|s| matches!(s, Support::Gliding { .. }))
            > 0;
        if gliding && !has("gliding") {
            ent.insert(Gliding::default());
        }
        if !self.handles.0.is_empty() && !has("handles") {
            ent.insert(HandleTargets::default());
        }
        for (name, weight) in &self.constraints {
            let entry = self
                .registry
                .entry(name)
                .expect("constraints are checked against the registry when loaded");
            entry
                .spawn(&mut ent, *weight, self.tables.get(name))
                .expect("tables are checked when the scene is loaded");
        }
        e
    }
}

fn check_constraint(registry: &TermRegistry, name: &str, weight: f64) -> Result<(), String> {
    registry.require(name)?.check_weight(weight)
}

/// Builds every term once on a scratch entity, so that a bad table is an error at load time.
fn check_tables(
    registry: &TermRegistry,
    constraints: &[(String, f64)],
    tables: &BTreeMap<String, serde_json::Value>,
) -> Result<(), String> {
    let mut world = World::new();
    let mut e = world.spawn_empty();
    for (name, weight) in constraints {
        registry
            .require(name)?
            .spawn(&mut e, *weight, tables.get(name))?;
    }
    Ok(())
}

fn parse_support(s: &str) -> Option<Support> {
    Some(match s {
        "fixed" => Support::Fixed,
        "gliding" => Support::Gliding { z_fixed: false },
        "gliding_z_fixed" => Support::Gliding { z_fixed: true },
        "free" => Support::Free,
        _ => return None,
    })
}

fn primitive(name: &str, m: &MeshSpec) -> Result<MeshData, String> {
    let n = m.n.unwrap_or(20);
    let span = m.span.unwrap_or(20.0);
    if n == 0 || n > 2000 || !(span.is_finite() && span > 0.0) {
        return Err(format!(
            "[mesh] primitive {name}: n = {n}, span = {span} out of range"
        ));
    }
    match name {
        "noisy_quad_dome" => Ok(primitives::noisy_quad_dome(n, span, m.seed.unwrap_or(1))),
        "quad_grid" => Ok(primitives::quad_grid(n, n, span, span)),
        _ => Err(format!(
            "[mesh] unknown primitive `{name}` (known: noisy_quad_dome, quad_grid)"
        )),
    }
}

fn settings(s: &SolverSpec) -> Result<SolverSettings, String> {
    let mut out = SolverSettings::default();
    let positive = |name: &str, v: Option<f64>, into: &mut f64| -> Result<(), String> {
        if let Some(v) = v {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("[solver] {name} = {v} must be a positive number"));
            }
            *into = v;
        }
        Ok(())
    };
    positive("epsilon", s.epsilon, &mut out.epsilon)?;
    positive("delta", s.delta, &mut out.delta)?;
    positive("tolerance", s.tolerance, &mut out.tolerance)?;
    positive("step_tolerance", s.step_tolerance, &mut out.step_tolerance)?;
    positive("trust_radius", s.trust_radius, &mut out.trust_radius)?;
    for (name, v, into) in [
        (
            "energy_fade_residual",
            s.energy_fade_residual,
            &mut out.energy_fade_residual,
        ),
        ("energy_floor", s.energy_floor, &mut out.energy_floor),
    ] {
        if let Some(v) = v {
            if !(v > 0.0 && v <= 1.0) {
                return Err(format!("[solver] {name} = {v} must be in (0, 1]"));
            }
            *into = v;
        }
    }
    if let Some(i) = s.iterations {
        out.max_iterations = i;
    }
    if let Some(c) = s.step_control {
        out.step_control = c;
    }
    if let Some(t) = s.max_trials {
        if t == 0 {
            return Err("[solver] max_trials = 0: a step needs at least one trial".into());
        }
        out.max_trials = t;
    }
    if let Some(f) = s.freeze_positions {
        out.freeze_positions = f;
    }
    out.backtrack = s.backtrack;
    if let Some(o) = &s.ordering {
        out.ordering = parse_ordering(o)?;
    }
    Ok(out)
}

pub fn parse_ordering(s: &str) -> Result<Ordering, String> {
    match s {
        "auto" => Ok(Ordering::Auto),
        "amd" => Ok(Ordering::Amd),
        "nested_dissection" | "nd" => Ok(Ordering::NestedDissection),
        _ => Err(format!(
            "ordering `{s}`: expected auto, amd or nested_dissection"
        )),
    }
}

/// Parses `planarity,fairness` and `planarity=1,fairness=0.01` into (name, weight) pairs,
/// with the `nervi` command's plugins.
pub fn parse_constraint_list(
    list: &str,
    weights: Option<&str>,
) -> Result<Vec<(String, f64)>, String> {
    parse_constraint_list_with(&registry(), list, weights)
}

/// [`parse_constraint_list`] for the terms of `registry` (defaults from their registration).
pub fn parse_constraint_list_with(
    registry: &TermRegistry,
    list: &str,
    weights: Option<&str>,
) -> Result<Vec<(String, f64)>, String> {
    let mut w = BTreeMap::new();
    if let Some(ws) = weights {
        for item in ws.split(',').filter(|s| !s.is_empty()) {
            let (k, v) = item
                .split_once('=')
                .ok_or_else(|| format!("--weights: `{item}` is not NAME=VALUE"))?;
            let v: f64 = v
                .trim()
                .parse()
                .map_err(|_| format!("--weights: `{v}` is not a number"))?;
            w.insert(k.trim().to_string(), v);
        }
    }
    let names: Vec<String> = list
        .split(',')
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
        .collect();
    for k in w.keys() {
        if !names.contains(k) {
            return Err(format!("--weights: `{k}` is not in --constraints"));
        }
    }
    let mut out = Vec::new();
    for n in names {
        let entry = registry.require(&n)?;
        let weight = w.get(&n).copied().unwrap_or(entry.default_weight);
        check_constraint(registry, &n, weight)?;
        out.push((n, weight));
    }
    Ok(out)
}
