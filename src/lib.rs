//! deburr: adaptive robotic deburring planner.
pub mod planner;
