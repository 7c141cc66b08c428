//! The app's components, each owning its state: the menu bar, the two
//! side panels, the robot section, the plots and the windows.

use super::action::{Action, Shared};
use super::align_dialog::AlignDialog;
use super::compare_window::CompareWindow;
use super::export_dialog::ExportDialog;
use super::file_watch::FileWatch;
use super::job_dialogs::{self, OpenDialog, SaveAsDialog};
use super::menu::MenuBar;
use super::new_job::NewJobForm;
use super::pipeline_panel::PipelinePanel;
use super::plots::Plots;
use super::robot::RobotPanel;
use super::side_panel::SidePanel;
use eframe::egui;

#[derive(Default)]
pub struct Panels {
    pub menu: MenuBar,
    pub pipeline: PipelinePanel,
    pub side: SidePanel,
    pub robot: RobotPanel,
    pub plots: Plots,
    pub export: ExportDialog,
    pub save_as: SaveAsDialog,
    pub open: OpenDialog,
    pub compare: CompareWindow,
    pub align: AlignDialog,
    /// The New job window's form, while it is open.
    pub new_job: Option<NewJobForm>,
    /// The input files watched on disk.
    pub watch: FileWatch,
}

impl Panels {
    /// Another job opened: its playback, export folder and windows start
    /// afresh (a New job form being filled in stays).
    pub fn reset_for_job(&mut self) {
        self.robot = RobotPanel::default();
        self.export = ExportDialog::default();
        self.compare = CompareWindow::default();
        self.align = AlignDialog::default();
    }

    /// Every window that is open, drawn over the panels.
    pub fn windows(&mut self, ctx: &egui::Context, s: &Shared) -> Vec<Action> {
        let mut out = self.export.ui(ctx, s);
        out.extend(self.save_as.ui(ctx));
        out.extend(self.open.ui(ctx));
        out.extend(job_dialogs::new_job_window(ctx, &mut self.new_job));
        out.extend(job_dialogs::error_window(ctx, s));
        self.compare.ui(ctx, s);
        out.extend(self.align.ui(ctx, s));
        out
    }
}
