//! The headless planner. Never imports GUI crates (checked by a test).

pub mod burr;
pub mod cloud;
pub mod deform;
pub mod error;
pub mod eval;
pub mod evaluate;
pub mod export;
pub mod feed;
pub mod heights;
pub mod io;
pub mod job;
pub mod knn_grid;
pub mod math;
pub mod mesh;
pub mod params;
pub mod path;
pub mod pipeline;
pub mod prep;
pub mod register;
pub mod rng;
pub mod spatial;
pub mod synth;
pub mod tolerance;
pub mod variants;

pub use cloud::PointCloud;
pub use error::{Error, Result};
pub use math::{Aabb, Iso3, Plane, Point3, Vec3};
pub use mesh::{Polyline, TriMesh};
