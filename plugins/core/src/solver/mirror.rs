//! Typed variable blocks: the crate that owns a block exports a [`BlockKey`] naming it and the
//! component its values are mirrored into after every step (for example
//! `FORCE_DENSITIES_BLOCK: BlockKey<ForceDensities>`), so that other plugins and the viewer
//! read `ForceDensities` from the design instead of looking a string up in [`super::Unknowns`].

use super::layout::{Block, Layout};
use bevy_app::App;
use bevy_ecs::prelude::*;
use bevy_ecs::world::EntityWorldMut;
use std::marker::PhantomData;

/// A component that holds one variable block's values (physical units).
pub trait BlockValues: Component + Sized {
    /// The component for a block's values (`dim` values per element).
    fn from_block(values: &[f64], dim: usize) -> Self;
}

/// The name of a block whose values are mirrored into the component `T`.
pub struct BlockKey<T> {
    pub name: &'static str,
    _component: PhantomData<fn() -> T>,
}

impl<T> BlockKey<T> {
    pub const fn new(name: &'static str) -> Self {
        Self {
            name,
            _component: PhantomData,
        }
    }
}

impl<T> Clone for BlockKey<T> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<T> Copy for BlockKey<T> {}

impl<T: BlockValues> BlockKey<T> {
    /// The block's values in `layout`/`x`, if the layout has the block.
    pub fn values<'a>(&self, layout: &'a Layout, x: &'a [f64]) -> Option<(&'a Block, &'a [f64])> {
        let b = layout.block(self.name)?;
        Some((b, &x[b.range()]))
    }
}

type Writer = fn(&mut EntityWorldMut, &Block, &[f64]);
/// The id of a mirror's component, once registered.
type ComponentOf = fn(&World) -> Option<bevy_ecs::component::ComponentId>;

/// The mirrored blocks: after every step each one the layout has is written into its component.
#[derive(Resource, Default, Clone)]
pub struct BlockMirrors(Vec<(&'static str, Writer, ComponentOf)>);

impl BlockMirrors {
    pub fn add<T: BlockValues>(&mut self, key: BlockKey<T>) {
        fn write<T: BlockValues>(e: &mut EntityWorldMut, b: &Block, values: &[f64]) {
            e.insert(T::from_block(values, b.dim));
        }
        fn component<T: BlockValues>(w: &World) -> Option<bevy_ecs::component::ComponentId> {
            w.component_id::<T>()
        }
        if !self.0.iter().any(|(name, ..)| *name == key.name) {
            self.0.push((key.name, write::<T>, component::<T>));
        }
    }

    /// The components the mirrors write: the solver's own outputs, not edits of its inputs.
    pub fn components(&self, world: &World) -> Vec<bevy_ecs::component::ComponentId> {
        self.0.iter().filter_map(|(_, _, id)| id(world)).collect()
    }

    /// Writes every mirrored block of `layout` (values `x`) into `e`.
    pub fn write(&self, e: &mut EntityWorldMut, layout: &Layout, x: &[f64]) {
        for (name, write, _) in &self.0 {
            if let Some(b) = layout.block(name) {
                write(e, b, &x[b.range()]);
            }
        }
    }
}

/// `app.add_block_mirror(KEY)`: mirror a block into its component after every step.
pub trait NerviBlockExt {
    fn add_block_mirror<T: BlockValues>(&mut self, key: BlockKey<T>) -> &mut Self;
}

impl NerviBlockExt for App {
    fn add_block_mirror<T: BlockValues>(&mut self, key: BlockKey<T>) -> &mut Self {
        self.world_mut()
            .get_resource_or_init::<BlockMirrors>()
            .add(key);
        self
    }
}
