//! The desktop app: a 3D viewport over the layer model; a side panel with
//! the pipeline (each stage's status and parameters), the layers, their
//! colour modes and legends, the camera and the burr-plane picks; plots
//! under the view; dialogs to export the program, save the job, compare the
//! methods and align views by hand. The job runs in a background thread
//! ([`worker`]) that keeps the pipeline's cache: an edit re-runs only the
//! stages after it, and the view keeps the last good result until the new
//! one arrives.

pub mod commands;
mod deburr_app;
mod dialogs;
mod legend;
mod messages;
pub mod new_job;
mod panel;
pub mod params_ui;
mod plan_layers;
mod plots;
mod robot;
pub mod scene;
pub mod state;
pub mod viewport;
pub mod worker;

pub use deburr_app::{run, DeburrApp};
pub use state::{default_config_dir, Alignment, StageState, UiSettings};
