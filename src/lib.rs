//! # deburr
//!
//! Adaptive robotic deburring of molded and cast parts: from the nominal CAD
//! mesh and a 3D scan of the real part to a validated ABB RAPID program.
//!
//! ## Architecture
//!
//! - [`planner`] is the headless core. It never imports GUI crates. Data flows
//!   one way through stages (`inputs → prep → rigid → segment → deform → path →
//!   heights → feed → export`), each a pure function with its own `...Params`
//!   ([`planner::params`]) and a [`planner::pipeline::Progress`] handle for
//!   progress and cancel. [`planner::pipeline::Pipeline`] caches each stage's
//!   output by the hash of its inputs and parameters.
//! - Geometry: [`planner::cloud::PointCloud`], [`planner::mesh::TriMesh`],
//!   [`planner::math`] (f64 nalgebra, mm, frames in names such as
//!   `T_robot_from_part`), [`planner::spatial::KdTree`].
//! - Files: [`planner::io`] reads PLY, STL, OBJ, PCD, XYZ/CSV and E57 with a
//!   `units` option and writes PLY, STL, CSV and E57 atomically.
//! - [`planner::tolerance`]: the drawing's tolerance spec and each point's
//!   admissible displacement set.
//! - [`planner::burr`]: the burr plane from the picks and the segment stage
//!   (band, B criterion, rounds against the deformed template);
//!   [`planner::deform`]: NICP / TC-NICP and the displacement field `V(x)`;
//!   [`planner::eval`]: scores against a generated part's ground truth.
//! - [`planner::synth`]: generated parts with exact ground truth.
//! - [`planner::job`]: the `*.deburr.toml` job file.
//! - [`cli`] drives the planner headless; `app` (feature `gui`) is the egui app
//!   and `render` (feature `gui`) its wgpu renderers, camera and layer model.

#![cfg_attr(not(test), warn(clippy::unwrap_used, clippy::expect_used))]

pub mod bench;
pub mod cli;
pub mod planner;

#[cfg(feature = "gui")]
pub mod app;
#[cfg(feature = "gui")]
pub mod render;
