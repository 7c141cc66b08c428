//! What a job says: the drawing's tolerance spec, the planning methods, every
//! stage's parameters, the robot arms' kinematic data and the `*.deburr.toml` job file. Imports core,
//! geometry and io.

pub mod budget;
pub mod job;
pub mod method;
pub mod params;
pub mod ranges;
pub mod remedy;
pub mod robot;
pub mod tolerance;

pub use job::Job;
pub use method::Method;
pub use params::Params;
pub use tolerance::ToleranceSpec;
