//! The plan checks, one file per family: what the export gate verifies beyond each target's
//! numbers, from the data of every stage. Each check measures one value,
//! compares it with its threshold ([`CheckParams`]) and says pass, marginal
//! (passed with less than 10 % of the threshold to spare) or fail, with the
//! targets it concerns. A failed check refuses the plan.

mod all;
pub mod check;
mod deformation;
mod fixing;
mod limits;
mod localisation;
mod path;
mod plane;
pub mod robot;
mod tool;
mod unseen;

pub use all::{evaluate, feed_bound, feed_free};
pub use check::{Check, Verdict};
