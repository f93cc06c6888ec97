//! The fairness-only surface: the least thin-plate energy Σᵥ Aᵥ(z_xx² + 2z_xy² + z_yy²)
//! (the Hessians from the 2-ring stencils of C1) through the z-fixed boundary and the
//! handles. It is the "mesh B" of fig. 5.11 that the optimized structure is compared with,
//! and the start of the optimization. One sparse Cholesky solve.

use super::case::Plan;
use super::field::{HeightField, VertexKind};
use nervi_core::mesh::MeshData;
use nervi_core::solver::{Factor, Ordering, SymmetricPattern};

pub fn surface(plan: &Plan, field: &HeightField) -> Result<MeshData, String> {
    let n = plan.data.positions.len();
    let mut fixed: Vec<Option<f64>> = (0..n)
        .map(|v| (field.kind[v] == VertexKind::SupportedFixedZ).then(|| plan.data.positions[v].z))
        .collect();
    for &(v, z) in &plan.handles {
        fixed[v] = Some(z);
    }
    let mut index = vec![usize::MAX; n];
    let mut free = Vec::new();
    for v in 0..n {
        if fixed[v].is_none() {
            index[v] = free.len();
            free.push(v);
        }
    }
    let mut data = plan.data.clone();
    for (p, z) in data.positions.iter_mut().zip(&fixed) {
        if let Some(z) = z {
            p.z = *z;
        }
    }
    if free.is_empty() {
        return Ok(data);
    }
    // Rows: √Aᵥ·(Hessian component) as Σ_w c_w z_w, the mixed term twice.
    let mut rows: Vec<(f64, Vec<(usize, f64)>)> = Vec::new();
    for v in 0..n {
        let s = &field.ring2[v];
        for (k, weight) in [(2, 1.0), (3, 2.0), (4, 1.0)] {
            let mut r: Vec<(usize, f64)> = s
                .neighbours
                .iter()
                .copied()
                .zip(s.pinv[k].iter().copied())
                .collect();
            r.push((v, -s.pinv[k].iter().sum::<f64>()));
            rows.push((weight * field.area[v], r));
        }
    }
    let mut entries = Vec::new();
    for (_, r) in &rows {
        for &(a, _) in r {
            for &(b, _) in r {
                if index[a] != usize::MAX && index[b] != usize::MAX && index[a] >= index[b] {
                    entries.push((index[a], index[b]));
                }
            }
        }
    }
    let m = free.len();
    let (pattern, slots) = SymmetricPattern::from_entries(m, &entries);
    let mut values = vec![0.0; pattern.nnz()];
    let mut rhs = vec![0.0; m];
    let mut at = 0;
    for (w, r) in &rows {
        let known: f64 = r.iter().filter_map(|&(a, c)| fixed[a].map(|z| c * z)).sum();
        for &(a, ca) in r {
            if index[a] == usize::MAX {
                continue;
            }
            rhs[index[a]] -= w * ca * known;
            for &(b, cb) in r {
                if index[b] != usize::MAX && index[a] >= index[b] {
                    values[slots[at]] += w * ca * cb;
                    at += 1;
                }
            }
        }
    }
    // A plane is in the kernel where few heights are fixed: a tiny pull to z = 0 keeps the
    // system definite without bending anything.
    let diag_max = (0..m)
        .map(|j| values[pattern.diag_slot(j)])
        .fold(0.0, f64::max);
    for j in 0..m {
        values[pattern.diag_slot(j)] += 1e-10 * diag_max;
    }
    let mut factor = Factor::analyse(&pattern, Ordering::Amd, true)?;
    factor.factorize(&pattern, &values).map_err(|_| {
        "the fairness system is singular: fix the height of more vertices".to_string()
    })?;
    factor.solve_in_place(&mut rhs);
    for (j, &v) in free.iter().enumerate() {
        data.positions[v].z = rhs[j];
    }
    if let Some(v) = data.positions.iter().position(|p| !p.is_finite()) {
        return Err(format!("the fairness surface is not finite at vertex {v}"));
    }
    Ok(data)
}
