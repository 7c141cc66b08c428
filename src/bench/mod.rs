//! `deburr bench`: one file per benchmark. Each step: one warm-up call, then
//! the median of `reps` calls.

mod common;
mod deform;
mod placement;
mod plan;
mod register;
#[cfg(feature = "gui")]
mod render;
mod variants;
#[cfg(feature = "gui")]
mod workflow;

pub use common::Row;
pub use deform::deform;
pub use placement::{placement, PlacementRow};
pub use plan::{cover_1m, plan, PlanRow, COVER_1M_SPACING_MM};
pub use register::register;
#[cfg(feature = "gui")]
pub use render::{render, LOD_POINTS};
pub use variants::variants;
#[cfg(feature = "gui")]
pub use workflow::{workflow, WorkflowRow};
