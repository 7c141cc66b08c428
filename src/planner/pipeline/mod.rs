//! The pipeline: runs the stages (ARCHITECTURE.md, "Data flow") and keeps
//! each one's output in a slot indexed by [`Stage`](crate::planner::Stage),
//! under a key made of the keys of the outputs the stage reads and of the
//! parameters it is given, so an edit re-runs only the stages that read
//! what changed. What each stage reads is one table ([`table`]); the CLI,
//! the app's worker and the evaluation all run jobs through
//! [`Pipeline::run`].

mod cache;
mod check;
mod outputs;
mod plan;
pub mod table;

pub use cache::{FileHashes, Pipeline, StageStatus};
pub use check::check_params;
pub use outputs::{Output, Outputs, StageOutput};
pub use plan::{plan_method, Plan};
pub use table::first_changed_stage;
