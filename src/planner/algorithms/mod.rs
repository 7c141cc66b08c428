//! The methods, each independent of the pipeline: rigid registration (local
//! ICP / point-to-plane / GICP, FPFH + RANSAC, view stitching), non-rigid
//! ICP and TC-NICP, the views' placement on the tolerance model, tolerance
//! variants, burr features and the burr-plane fit, smoothing splines, the
//! arm's forward and inverse kinematics (OPW); the path's parts: the
//! section and its loops, the contour carried along the walls, the tool's
//! offset, its unreachable spans, its orientation and its body's clearance.
//! Imports core, geometry, io and model; never a stage or the pipeline.

pub mod adapt;
pub mod beyond_wall;
pub mod burr_features;
pub mod burr_grid;
pub mod burr_plane;
pub mod chain;
pub mod clearance;
pub mod collision;
pub mod field;
pub mod flash_plane;
pub mod global;
pub mod kinematics;
pub mod localise;
pub mod mesh_fit;
pub mod mesh_sampling;
pub mod nicp;
pub mod offset;
pub mod orient;
pub mod part_scan;
pub mod passes;
pub mod placement;
pub mod prepared;
pub mod reach;
pub mod registration;
pub mod roll;
pub mod rounds;
pub mod scan_wall;
pub mod section;
pub mod spans;
pub mod spline;
pub mod step_outline;
pub mod template;
pub mod tool_path;
pub mod variants;
pub mod views;
pub mod wall;
