//! Torsion-free node axes (thesis §2.1.3): a unit axis aᵢ per vertex such that the two end
//! axes of every edge are coplanar with it, (vⱼ − vᵢ)·(aᵢ × aⱼ) = 0. Then a member's symmetry
//! plane can contain both its end axes, and the nodes need no twisted connections. Vertex
//! normals are not torsion free on a general quad mesh; this term finds a field near them. It
//! holds the positions: it orients the members of a finished mesh, it does not move it.

use bevy_ecs::prelude::*;
use nervi_core::mesh::{DVec3, PolyMesh};
use nervi_core::prelude::*;
use nervi_core::schema::NodeAxes;
use nervi_core::solver::{BlockKey, TopologyCache, cols3, entries, parse_scene_table};
use serde::{Deserialize, Serialize};

/// Name of the node-axis block (3 per vertex), mirrored into [`NodeAxes`].
pub const NODE_AXES: &str = "node_axes";

/// The node-axis block and its component.
pub const NODE_AXES_BLOCK: BlockKey<NodeAxes> = BlockKey::new(NODE_AXES);

/// Settings of the `[node_axes]` table.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NodeAxisSettings {
    /// Weight of aᵢ = nᵢ (the vertex normal) relative to the torsion rows. 0 by default: the
    /// damped Gauss–Newton steps start at the normals and take the smallest change that
    /// removes the torsion, which is what keeps the axes near them; a weight trades torsion
    /// for tilt (see the tests).
    pub normal_weight: f64,
}

impl Default for NodeAxisSettings {
    fn default() -> Self {
        Self { normal_weight: 0.0 }
    }
}

/// The `node_axes` constraint (see module docs).
#[derive(Component, Debug, Clone, PartialEq)]
pub struct TorsionFreeAxes {
    pub weight: f64,
    pub settings: NodeAxisSettings,
    /// Vertex normals and edge lengths of the mesh the layout was built for.
    reference: TopologyCache<Reference>,
}

#[derive(Debug, Clone, PartialEq)]
struct Reference {
    normals: Vec<DVec3>,
    inv_lengths: Vec<f64>,
}

impl Default for TorsionFreeAxes {
    fn default() -> Self {
        Self {
            weight: 1.0,
            settings: NodeAxisSettings::default(),
            reference: TopologyCache::default(),
        }
    }
}

impl TorsionFreeAxes {
    pub fn new(weight: f64, settings: NodeAxisSettings) -> Self {
        Self {
            weight,
            settings,
            reference: TopologyCache::default(),
        }
    }

    fn reference_of(design: &DesignRef) -> Reference {
        let (mesh, p) = (design.mesh, design.initial);
        Reference {
            normals: mesh.vertex_normals(p),
            inv_lengths: mesh
                .edges()
                .map(|[i, j]| 1.0 / (p[j] - p[i]).length().max(f64::MIN_POSITIVE))
                .collect(),
        }
    }

    fn reference(&self, design: &DesignRef) -> std::sync::Arc<Reference> {
        self.reference
            .get(design.mesh, || Self::reference_of(design))
    }
}

/// Torsion of every edge in degrees: the angle between its end axes seen along the edge (both
/// projected onto the plane normal to it). 0 where they are coplanar with the edge.
pub fn torsion_deg(mesh: &PolyMesh, p: &[DVec3], axes: &[DVec3]) -> Vec<f64> {
    mesh.edges()
        .map(|[i, j]| {
            let e = (p[j] - p[i]).normalize_or_zero();
            let flat = |a: DVec3| a - a.dot(e) * e;
            let (ai, aj) = (flat(axes[i]), flat(axes[j]));
            e.dot(ai.cross(aj)).atan2(ai.dot(aj)).abs().to_degrees()
        })
        .collect()
}

/// Max and mean torsion (degrees) of a field.
pub fn torsion_stats(mesh: &PolyMesh, p: &[DVec3], axes: &[DVec3]) -> (f64, f64) {
    nervi_core::mesh::max_and_mean(torsion_deg(mesh, p, axes)).unwrap_or((0.0, 0.0))
}

impl Constraint for TorsionFreeAxes {
    const NAME: &'static str = "node_axes";
    const DESCRIPTION: &'static str = "torsion-free node axes: end axes coplanar with every edge, close to the normals; holds the mesh";
    const SCENE_KEYS: &'static [&'static str] = &["normal_weight"];
    const METRICS: &'static [&'static str] = &["torsion_max_deg", "torsion_mean_deg"];

    fn weight(&self) -> f64 {
        self.weight
    }

    fn set_weight(&mut self, weight: f64) {
        self.weight = weight;
    }

    fn from_scene(weight: f64, table: Option<&serde_json::Value>) -> Result<Self, String> {
        let settings: NodeAxisSettings = parse_scene_table(Self::NAME, table)?;
        if !(settings.normal_weight.is_finite() && settings.normal_weight >= 0.0) {
            return Err(format!(
                "[node_axes] normal_weight must be ≥ 0, got {}",
                settings.normal_weight
            ));
        }
        Ok(Self::new(weight, settings))
    }

    fn scene_table(&self) -> Option<serde_json::Value> {
        (self.settings != NodeAxisSettings::default())
            .then(|| serde_json::to_value(self.settings).expect("plain settings"))
    }

    fn variables(&self, design: &DesignRef, layout: &mut LayoutBuilder) {
        layout.add(NODE_AXES, design.mesh.n_vertices(), 3, 1.0);
        // Every layout build has a new initial shape (the cache is keyed by topology only).
        self.reference
            .replace(design.mesh, Self::reference_of(design));
    }

    fn initialize(&self, design: &DesignRef, layout: &Layout, x: &mut [f64]) {
        let b = layout.block(NODE_AXES).expect("declared");
        let start = design
            .get::<NodeAxes>()
            .map(|a| &a.0)
            .filter(|a| a.len() == design.mesh.n_vertices() && a.iter().all(|v| v.is_finite()));
        let reference = self.reference(design);
        for v in 0..design.mesh.n_vertices() {
            let a = start.map_or(reference.normals[v], |a| a[v].normalize_or_zero());
            x[b.col(v, 0)..b.col(v, 0) + 3].copy_from_slice(&a.to_array());
        }
    }

    fn held(&self, design: &DesignRef, layout: &Layout, out: &mut Vec<(usize, f64)>) {
        let b = layout.positions();
        for (v, p) in design.initial.iter().enumerate() {
            for k in 0..3 {
                out.push((b.col(v, k), p[k]));
            }
        }
    }

    fn rows(&self, design: &DesignRef, x: &Vars, out: &mut Rows) {
        let mesh = design.mesh;
        let ab = x.block(NODE_AXES);
        let reference = self.reference(design);
        let axis = |v: usize| (cols3(ab, v), x.vec3(ab, v));
        out.par_fill(mesh.n_edges(), |e, out| {
            let [i, j] = mesh.edge(e);
            let ((ci, ai), (cj, aj)) = (axis(i), axis(j));
            let s = reference.inv_lengths[e];
            let d = (x.position(j) - x.position(i)) * s;
            let c = ai.cross(aj) * s;
            let mut en = [(0, 0.0); 12];
            en[..6].copy_from_slice(&entries::difference(
                x.position_cols(j),
                x.position_cols(i),
                c,
            ));
            // d·(aᵢ × aⱼ) = aᵢ·(aⱼ × d) = aⱼ·(d × aᵢ).
            en[6..9].copy_from_slice(&entries::vec3(ci, aj.cross(d)));
            en[9..].copy_from_slice(&entries::vec3(cj, d.cross(ai)));
            out.push(&en, d.dot(ai.cross(aj)));
        });
        let w = self.settings.normal_weight.sqrt();
        out.par_fill(mesh.n_vertices(), |v, out| {
            let (c, a) = axis(v);
            out.push(&entries::vec3(c, 2.0 * a), a.length_squared() - 1.0);
            if w > 0.0 {
                let n = reference.normals[v];
                for k in 0..3 {
                    out.push(&[(c[k], w)], w * (a[k] - n[k]));
                }
            }
        });
    }

    fn metrics(&self, design: &DesignRef, x: &Vars, out: &mut Metrics) {
        let axes: Vec<DVec3> = (0..design.mesh.n_vertices())
            .map(|v| x.vec3(x.block(NODE_AXES), v).normalize_or_zero())
            .collect();
        let (max, mean) = torsion_stats(design.mesh, &x.positions(), &axes);
        out.push(
            Self::NAME,
            "torsion_max_deg",
            "max node-axis torsion",
            max,
            "°",
        );
        out.push(
            Self::NAME,
            "torsion_mean_deg",
            "mean node-axis torsion",
            mean,
            "°",
        );
    }
}
