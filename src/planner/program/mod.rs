//! The robot program: its frame around the path ([`frame`]), the cell's
//! result for a plan ([`cell`]), the chain of poses the arm is checked on
//! and the tool's roll ([`chain`]), the arm against its cell along it
//! ([`collide`]), its predicted times ([`timing`]) and its
//! text in a controller's language ([`rapid`]: ABB RAPID). A new program
//! format is a file here that renders a [`rapid::Program`]. Imports core,
//! geometry, model and algorithms; never a stage.

pub mod cell;
pub mod chain;
pub mod collide;
pub mod frame;
pub mod passes;
pub mod rapid;
pub mod rapid_text;
pub mod timing;
