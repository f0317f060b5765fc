//! The block registry: type name → spec and constructor.
//!
//! Built-in block crates and plugin crates register their blocks the same way, each with a
//! `pub fn register(r: &mut Registry)` that calls [`Registry::add`] once per block type.

use crate::block::{Block, BlockSpec, InitCtx, InitError};
use crate::scene::SceneFn;
use std::collections::BTreeMap;

/// Builds a boxed block from an init context.
pub type BuildFn = fn(&mut InitCtx<'_>) -> Result<Box<dyn Block>, InitError>;

/// A registered block type.
#[derive(Clone, Copy)]
pub struct Entry {
    pub spec: &'static BlockSpec,
    pub build: BuildFn,
    /// The crate that registered it (`rexy-std`, a plugin's name).
    pub origin: &'static str,
    /// What the block adds to a log's 3-D scene, if anything.
    pub scene: Option<SceneFn>,
    /// Its outputs come from outside the diagram ([`Block::external_outputs`]): a re-run plays
    /// back what the log recorded.
    pub external: bool,
}

fn build_boxed<T: Block>(ctx: &mut InitCtx<'_>) -> Result<Box<dyn Block>, InitError> {
    Ok(Box::new(T::init(ctx)?))
}

/// Type names reserved by the executive itself (inter-task hand-offs).
pub const RESERVED: &[&str] = &["Inport", "Outport"];

#[derive(Default, Clone)]
pub struct Registry {
    entries: BTreeMap<&'static str, Entry>,
}

impl Registry {
    pub fn new() -> Self {
        Self::default()
    }

    /// Registers block type `T` under its spec's name. A second registration of the same name
    /// replaces nothing and returns the name as an error.
    pub fn add<T: Block>(&mut self, origin: &'static str) -> Result<&mut Self, &'static str> {
        let spec = T::spec();
        if self.entries.contains_key(spec.name) || RESERVED.contains(&spec.name) {
            return Err(spec.name);
        }
        self.entries.insert(
            spec.name,
            Entry { spec, build: build_boxed::<T>, origin, scene: None, external: T::external_outputs() },
        );
        Ok(self)
    }

    /// Attaches a scene extension to a registered block type (false if no such type).
    pub fn add_scene(&mut self, type_name: &str, scene: SceneFn) -> bool {
        match self.entries.get_mut(type_name) {
            Some(e) => {
                e.scene = Some(scene);
                true
            }
            None => false,
        }
    }

    pub fn get(&self, name: &str) -> Option<&Entry> {
        self.entries.get(name)
    }

    pub fn entries(&self) -> impl Iterator<Item = &Entry> {
        self.entries.values()
    }

    /// The registered name closest to `name` (for "did you mean" hints).
    pub fn closest(&self, name: &str) -> Option<&'static str> {
        closest(name, self.entries.keys().copied().chain(RESERVED.iter().copied()))
    }
}

/// The candidate closest to `name`, if any is reasonably close.
pub fn closest<'a, I: IntoIterator<Item = &'a str>>(name: &str, candidates: I) -> Option<&'a str> {
    let lower = name.to_lowercase();
    candidates
        .into_iter()
        .map(|c| (strsim::jaro_winkler(&lower, &c.to_lowercase()), c))
        .filter(|(score, _)| *score > 0.7)
        .max_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, c)| c)
}
