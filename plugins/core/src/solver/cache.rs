//! Per-topology caches for constraints: derived data (stencils, search trees) is built once
//! per mesh topology instead of every step, keeping `Constraint::rows` free of rebuilding work.

use crate::mesh::PolyMesh;
use std::sync::{Arc, Mutex};

/// Holds one value derived from a mesh topology; rebuilt when the topology changes.
/// Cloning gives an empty cache (the clone may be used with another mesh).
pub struct TopologyCache<T> {
    slot: Mutex<Option<(u64, Arc<T>)>>,
}

impl<T> Default for TopologyCache<T> {
    fn default() -> Self {
        Self {
            slot: Mutex::new(None),
        }
    }
}

impl<T> Clone for TopologyCache<T> {
    fn clone(&self) -> Self {
        Self::default()
    }
}

impl<T> std::fmt::Debug for TopologyCache<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("TopologyCache")
    }
}

impl<T> PartialEq for TopologyCache<T> {
    /// Caches never make two constraints differ.
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl<T> TopologyCache<T> {
    /// Stores `value` for `mesh`, replacing what was there (for values that also depend on
    /// more than the topology, recomputed by their owner when that changes).
    pub fn replace(&self, mesh: &PolyMesh, value: T) {
        let mut slot = self.slot.lock().unwrap_or_else(|p| p.into_inner());
        *slot = Some((mesh.topology_id(), Arc::new(value)));
    }

    /// The cached value for `mesh`, if there is one for its topology.
    pub fn peek(&self, mesh: &PolyMesh) -> Option<Arc<T>> {
        let slot = self.slot.lock().unwrap_or_else(|p| p.into_inner());
        match &*slot {
            Some((id, v)) if *id == mesh.topology_id() => Some(v.clone()),
            _ => None,
        }
    }

    /// The cached value for `mesh`, built with `build` if absent or stale.
    pub fn get(&self, mesh: &PolyMesh, build: impl FnOnce() -> T) -> Arc<T> {
        let mut slot = self.slot.lock().unwrap_or_else(|p| p.into_inner());
        match &*slot {
            Some((id, v)) if *id == mesh.topology_id() => v.clone(),
            _ => {
                let v = Arc::new(build());
                *slot = Some((mesh.topology_id(), v.clone()));
                v
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::primitives::quad_grid;

    #[test]
    fn rebuilds_only_for_a_new_topology() {
        let a = quad_grid(2, 2, 1.0, 1.0).mesh;
        let b = quad_grid(2, 2, 1.0, 1.0).mesh;
        assert_eq!(a, b);
        assert_ne!(a.topology_id(), b.topology_id());
        assert_eq!(a.clone().topology_id(), a.topology_id());
        let cache = TopologyCache::default();
        let mut builds = 0;
        for m in [&a, &a, &b, &b, &a] {
            cache.get(m, || {
                builds += 1;
                m.n_faces()
            });
        }
        assert_eq!(builds, 3);
    }
}
