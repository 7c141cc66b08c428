//! The interface between the app's components and the app. A component (a
//! panel, a dialog, the plots) owns its own state, draws itself from what
//! [`Shared`] lends it, and returns the [`Action`]s the operator asked for;
//! `DeburrApp` applies them (`routing.rs`). No component changes the job,
//! the run or the results itself.

use super::commands::Command;
use super::state::{Alignment, Document, Results, RunState, ViewState};
use crate::planner::model::job::Job;
use crate::planner::model::method::Method;
use std::path::PathBuf;

/// What a component reads while it draws: the document, the run, the
/// results and the view, all read-only.
#[derive(Clone, Copy)]
pub struct Shared<'a> {
    pub doc: &'a Document,
    pub run: &'a RunState,
    pub results: &'a Results,
    pub view: &'a ViewState,
}

/// A request of the operator's, from a menu, a button, a field or a click.
#[derive(Debug, Clone, PartialEq)]
pub enum Action {
    /// A command of the menus, buttons and shortcuts.
    Command(Command),
    /// Open this job file (the recent jobs).
    OpenJob(PathBuf),
    /// Open what the file holds: a job, or a mesh or scan for a new job.
    OpenPath(PathBuf),
    /// The job as the parameter fields left it (one edit, for undo).
    EditJob(Box<Job>),
    /// A scan file added to the job as a view remedy asks (the file
    /// scanned from the remedy's view).
    AddScan(Box<crate::planner::model::remedy::Remedy>, PathBuf),
    /// Show the tolerance variant of this rank (0-based).
    SelectVariant(usize),
    /// Show this method's deformation layers.
    ShowDeformation(Method),
    /// Mark this target of the plan in 3D (none: unmark).
    Highlight(Option<usize>),
    /// Mark this target and turn the camera to it (a finding clicked).
    LookAt(usize),
    /// A layer's (by key) visibility, colour mode, opacity or wireframe changed.
    StyleLayer(String, LayerStyle),
    /// Delete the burr-plane pick of this index.
    RemovePick(usize),
    /// Save the job to this file.
    SaveAs(PathBuf),
    /// Write the plan's files into this folder.
    Export(PathBuf),
    /// Write them although the gate refused the plan (confirmed): the
    /// program carries the failures at its top, as `--force` writes it.
    ExportForced(PathBuf),
    /// Move the moving view by the alignment's fit.
    ApplyAlignment(Alignment),
    /// The New job window wrote this job file: open it.
    OpenNewJob(PathBuf),
    /// The error dialog was dismissed.
    DismissError,
    /// The arm's layer is out of date (shown or hidden).
    UpdateArm,
    /// Read the input files again (one changed on disk) and re-run.
    ReloadInputs,
}

/// What the layer list changes of a layer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LayerStyle {
    pub visible: bool,
    pub active_mode: usize,
    pub opacity: f32,
    pub wireframe: bool,
}

impl LayerStyle {
    pub fn of(l: &crate::render::layers::Layer) -> Self {
        LayerStyle {
            visible: l.visible,
            active_mode: l.active_mode,
            opacity: l.opacity,
            wireframe: l.wireframe,
        }
    }

    pub fn apply(&self, l: &mut crate::render::layers::Layer) {
        l.visible = self.visible;
        l.active_mode = self.active_mode;
        l.opacity = self.opacity;
        l.wireframe = self.wireframe;
    }
}
