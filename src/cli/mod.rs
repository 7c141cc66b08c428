//! Headless subcommands. Each drives the planner library; none re-implements a step.
//! One file per subcommand.

mod args;
mod bench;
mod common;
mod eval;
mod info;
mod plan;
mod register;
mod remedy;
mod synth;
mod variants;

pub use args::{BenchWhat, Cli, Command, SynthArgs};
pub use bench::bench_cmd;
pub use common::demo_job;
pub use eval::eval_cmd;
pub use info::info;
pub use plan::{plan, PlanOutcome};
pub use register::register_cmd;
pub use remedy::remedy_cmd;
pub use synth::synth_cmd;
pub use variants::variants_cmd;
