//! The bottom layer: errors, progress and cancellation, the [`Stage`] names,
//! stable hashing and the deterministic random numbers. Imports nothing else
//! of the planner.

pub mod error;
pub mod hash;
pub mod progress;
pub mod rng;
pub mod time;

pub use error::{Error, Result};
pub use hash::Fnv;
pub use progress::{Progress, Stage, Task};
pub use rng::Rng;
