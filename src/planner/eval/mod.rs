//! Evaluation against a generated part's ground truth: the metrics, the
//! `deburr eval` cases and sweeps, and their HTML report.

pub mod cases;
pub mod corpus;
pub mod metrics;
pub mod remedies;
pub mod report;
pub mod verdict;
