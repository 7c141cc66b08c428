//! The desktop app: a 3D viewport over the layer model; a side panel with
//! the pipeline (each stage's status and parameters), the layers, their
//! colour modes and legends, the camera and the burr-plane picks; plots
//! under the view; dialogs to export the program, save the job, compare the
//! methods and align views by hand. The job runs in a background thread
//! ([`worker`]) that keeps the pipeline's cache: an edit re-runs only the
//! stages after it, and the view keeps the last good result until the new
//! one arrives.
//!
//! Each panel and window is a component that owns its state, draws itself
//! from [`action::Shared`] and returns [`action::Action`]s; `DeburrApp`
//! keeps the document, the run and the results and routes the actions.

pub mod action;
mod align_dialog;
mod checks_ui;
pub mod commands;
mod compare_window;
mod deburr_app;
mod export_dialog;
mod file_pick;
mod file_watch;
mod job_dialogs;
mod job_files;
mod legend;
mod menu;
mod messages;
pub mod new_job;
mod new_job_fields;
pub mod panels;
pub mod params_ui;
mod pipeline_panel;
mod plan_layers;
pub mod plots;
mod robot;
mod routing;
pub mod scene;
mod side_panel;
pub mod state;
mod style;
pub mod viewport;
pub mod widgets;
pub mod worker;

pub use deburr_app::{run, DeburrApp};
pub use state::{default_config_dir, Alignment, StageState, UiSettings};
