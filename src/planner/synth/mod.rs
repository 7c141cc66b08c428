//! Synthetic workpieces with exact ground truth (`deburr synth`).
//!
//! From a part family and a seed this makes, deterministically:
//! the nominal CAD and its tolerance spec; the *real* part (the nominal
//! deformed by a model of its own: anisotropic shrinkage that varies with
//! height plus a smooth warp, centred so the rigid best fit of real to nominal
//! is the identity); flash along the parting contour (2 mm thick, growing
//! outward in the parting plane, about a third of the contour tall as in
//! Zhou 2025 Fig. 7); a multi-view scan by ray casting with noise and
//! per-view stitching error, in the robot frame; the ground truth; a job file.

mod draft;
mod flash;
mod generate;
mod outline;
mod params;
mod scanner;
pub mod shapes;

pub use generate::{generate, part_spec, write_case, GroundTruth, SynthCase};
pub use params::{CadPart, SynthParams};
pub use scanner::scan_from;
pub use shapes::PartKind;
