//! Local rigid registration: point-to-point ICP, point-to-plane and GICP
//! with robust kernels.

mod icp;

pub use icp::*;
