//! The headless planner. Never imports GUI crates. Layers, each importing only
//! those below it (ARCHITECTURE.md; checked by `tests/layers.rs`):
//!
//! core ← geometry ← io, model ← algorithms ← program ← stages ← pipeline ← eval, synth

pub mod algorithms;
pub mod core;
pub mod eval;
pub mod geometry;
pub mod io;
pub mod model;
pub mod pipeline;
pub mod program;
pub mod stages;
pub mod synth;

pub use self::core::{Error, Progress, Result, Stage};
pub use geometry::{Aabb, Iso3, Plane, Point3, PointCloud, Polyline, TriMesh, Vec3};
