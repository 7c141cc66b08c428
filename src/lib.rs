//! # deburr
//!
//! Adaptive robotic deburring of molded and cast parts: from the nominal CAD
//! mesh and a 3D scan of the real part to a validated ABB RAPID program.
//!
//! ## Architecture
//!
//! `ARCHITECTURE.md` in the repository has the layers, one row per module and
//! the data flow. In short:
//!
//! - [`planner`] is the headless core, in layers that import only those below
//!   (checked by `tests/layers.rs`): [`planner::core`] (errors, progress and
//!   cancel, the stage names, hashing, rng) ← [`planner::geometry`] (math and
//!   frames in names such as `T_robot_from_part`, clouds, meshes, spatial
//!   indices, voxel, outliers, normals) ← [`planner::io`] (PLY, STL, OBJ, PCD,
//!   XYZ/CSV, E57 with units; atomic writers) and [`planner::model`]
//!   (tolerance spec, method, parameters, job file) ← [`planner::algorithms`]
//!   (registration, FPFH + RANSAC, NICP / TC-NICP, view placement, variants,
//!   burr features and plane, splines) ← [`planner::stages`] (`inputs → prep →
//!   rigid → segment → deform → path → heights → feed → export`, one file
//!   each) ← [`planner::pipeline`] (runs and caches the stages) ←
//!   [`planner::eval`] and [`planner::synth`]. It never imports GUI crates.
//! - [`cli`] drives the planner headless (one file per subcommand), [`bench`]
//!   times it; `app` (feature `gui`) is the egui app and `render` (feature
//!   `gui`) its wgpu renderers, camera and layer model.

#![cfg_attr(not(test), warn(clippy::unwrap_used, clippy::expect_used))]

pub mod bench;
pub mod cli;
pub mod planner;

#[cfg(feature = "gui")]
pub mod app;
#[cfg(feature = "gui")]
pub mod render;
