//! tgrasp core: the geometry and physics every number of the dataset depends on.
//!
//! Pure computation: no threads, no globals, no printing. Units are SI (metres,
//! kilograms, seconds, radians) everywhere; frames and conventions are stated on
//! each item. See `DESIGN.md` of the project for the overall picture.

pub mod curvature;
pub mod evaluate;
pub mod grasp;
pub mod hand;
pub mod lp;
pub mod mass;
pub mod mesh;
pub mod metrics;
pub mod objects;
pub mod sample;
mod simplex;
pub mod stream;
pub mod summary;
pub mod task;
#[cfg(test)]
mod testing;
pub mod wrench;

pub use mesh::{Mesh, MeshError, TriMesh};
