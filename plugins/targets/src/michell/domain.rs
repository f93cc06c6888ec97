//! The triangulation of the polygon the Airy potential is solved on (Step 2's "suitable
//! triangulation unrelated to the optimal truss"): constrained Delaunay refinement (spade) to
//! a target edge length, with every boundary vertex tagged with the polygon side it lies on.

use super::case::{MichellCase, MichellError};
use glam::{DVec2, DVec3};
use nervi_core::mesh::MeshData;
use nervi_core::mesh::polygon::{diameter, distance_to_segment, signed_area};
use spade::{
    AngleLimit, ConstrainedDelaunayTriangulation, Point2, RefinementParameters, Triangulation,
};

#[derive(Debug, Clone)]
pub struct Domain {
    /// The triangulation in the plane z = 0, faces counter-clockwise.
    pub data: MeshData,
    /// Per vertex: the polygon side it lies on (a corner: the side that starts there), `None`
    /// inside.
    pub side: Vec<Option<usize>>,
    /// Per vertex: the polygon vertex it is, if any.
    pub corner: Vec<Option<usize>>,
}

impl Domain {
    pub fn new(case: &MichellCase, edge: f64) -> Result<Self, MichellError> {
        Self::triangulate(&case.polygon, edge).map_err(|m| MichellError::Step {
            step: 2,
            message: m,
        })
    }

    /// The refinement of a simple polygon (counter-clockwise or not) to about `edge`.
    pub fn triangulate(poly: &[DVec2], edge: f64) -> Result<Self, String> {
        let err = |m: String| m;
        let n = poly.len();
        let mut cdt = ConstrainedDelaunayTriangulation::<Point2<f64>>::new();
        let handles = poly
            .iter()
            .map(|p| cdt.insert(Point2::new(p.x, p.y)))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| err(format!("triangulation: {e:?}")))?;
        for i in 0..n {
            if !cdt.can_add_constraint(handles[i], handles[(i + 1) % n]) {
                return Err(err(format!("side {} cannot be a constraint edge", i + 1)));
            }
            cdt.add_constraint(handles[i], handles[(i + 1) % n]);
        }
        let area = 3f64.sqrt() / 4.0 * edge * edge;
        let polygon_area = signed_area(poly);
        let budget = (20.0 * polygon_area / area) as usize + 10 * n + 1000;
        let result = cdt.refine(
            RefinementParameters::<f64>::new()
                .exclude_outer_faces(true)
                .with_max_allowed_area(area)
                .with_angle_limit(AngleLimit::from_deg(25.0))
                .with_max_additional_vertices(budget),
        );
        if !result.refinement_complete {
            return Err(err("the refinement ran out of vertices".into()));
        }
        let excluded: std::collections::HashSet<_> = result.excluded_faces.into_iter().collect();
        let positions: Vec<DVec3> = cdt
            .vertices()
            .map(|v| {
                let p = v.position();
                DVec3::new(p.x, p.y, 0.0)
            })
            .collect();
        let faces: Vec<Vec<usize>> = cdt
            .inner_faces()
            .filter(|f| !excluded.contains(&f.fix()))
            .map(|f| f.vertices().iter().map(|v| v.fix().index()).collect())
            .collect();
        // Keep only the vertices the faces use (refinement may leave none outside, but be sure).
        let mut used = vec![usize::MAX; positions.len()];
        let mut kept = Vec::new();
        let faces: Vec<Vec<usize>> = faces
            .into_iter()
            .map(|f| {
                f.into_iter()
                    .map(|v| {
                        if used[v] == usize::MAX {
                            used[v] = kept.len();
                            kept.push(positions[v]);
                        }
                        used[v]
                    })
                    .collect()
            })
            .collect();
        let data = MeshData::new(kept, &faces).map_err(|e| err(e.to_string()))?;
        let tol = 1e-9 * diameter(poly);
        let plan = |v: usize| DVec2::new(data.positions[v].x, data.positions[v].y);
        let corner: Vec<Option<usize>> = (0..data.positions.len())
            .map(|v| poly.iter().position(|p| p.distance(plan(v)) <= tol))
            .collect();
        let side: Vec<Option<usize>> = (0..data.positions.len())
            .map(|v| {
                if !data.mesh.is_boundary_vertex(v) {
                    return None;
                }
                corner[v].or_else(|| {
                    (0..n)
                        .find(|&i| distance_to_segment(plan(v), poly[i], poly[(i + 1) % n]) <= tol)
                })
            })
            .collect();
        if let Some(v) =
            (0..side.len()).find(|&v| data.mesh.is_boundary_vertex(v) && side[v].is_none())
        {
            return Err(err(format!(
                "boundary vertex {v} lies on no side of the polygon"
            )));
        }
        if corner.iter().flatten().count() != n {
            return Err(err(
                "a polygon vertex is missing from the triangulation".into()
            ));
        }
        Ok(Self { data, side, corner })
    }

    pub fn plan(&self, v: usize) -> DVec2 {
        let p = self.data.positions[v];
        DVec2::new(p.x, p.y)
    }
}
