//! Local rigid registration assembled from parts, as in small_gicp:
//! correspondence search and rejection (`correspond`), robust kernels
//! (`kernel`), per-point costs and the Gauss–Newton step on SE(3) (`cost`),
//! the iteration with its termination rule (`icp`), and one result type with
//! one "is better than" rule (`result`).

mod clouds;
mod correspond;
mod cost;
mod icp;
mod kernel;
mod local_params;
mod result;

pub use clouds::{Source, Target};
pub use correspond::TARGET_GRID_K;
pub use icp::align;
pub use kernel::Kernel;
pub use local_params::LocalParams;
pub use result::{better_score, IterStat, RegistrationResult};
