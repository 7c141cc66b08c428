//! The pipeline's stages, one file each, in data-flow order:
//! `inputs → prep → rigid → segment → deform → path → heights → feed →
//! export`. Each is a function of its input, its parameters and a
//! [`crate::planner::core::Progress`]; a stage imports the layers below and
//! the outputs of the stages before it, never the pipeline.

pub mod deform;
pub mod export;
pub mod feed;
pub mod heights;
pub mod inputs;
pub mod path;
pub mod prep;
pub mod rigid;
pub mod segment;
