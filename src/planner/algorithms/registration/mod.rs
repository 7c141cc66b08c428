//! Local rigid registration assembled from parts, as in small_gicp:
//! correspondence search and rejection (`correspond`), robust kernels
//! (`kernel`), per-point costs and the Gauss–Newton step on SE(3) (`cost`),
//! the iteration with its termination rule (`icp`), and one result type with
//! one "is better than" rule (`result`).

mod correspond;
mod cost;
mod icp;
mod kernel;
mod result;

pub use correspond::TARGET_GRID_K;
pub use icp::{align, LocalParams, Source, Target};
pub use kernel::Kernel;
pub use result::{better_score, IterStat, RegistrationResult};
