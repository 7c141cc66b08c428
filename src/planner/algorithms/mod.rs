//! The methods, each independent of the pipeline: rigid registration (local
//! ICP / point-to-plane / GICP, FPFH + RANSAC, view stitching), non-rigid
//! ICP and TC-NICP, the views' placement on the tolerance model, tolerance
//! variants, burr features and the burr-plane fit, smoothing splines, the
//! arm's forward and inverse kinematics (OPW).
//! Imports core, geometry, io and model; never a stage or the pipeline.

pub mod burr_features;
pub mod burr_plane;
pub mod clearance;
pub mod global;
pub mod kinematics;
pub mod nicp;
pub mod offset;
pub mod prepared;
pub mod reach;
pub mod registration;
pub mod spline;
pub mod variants;
pub mod views;
pub mod wall;
