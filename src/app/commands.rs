//! The app's commands: one list gives each its label, its keyboard
//! shortcut and its tooltip, and the menus, the tooltips and the keyboard
//! handler all read it.

use eframe::egui::{self, Key, KeyboardShortcut, Modifiers};

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Command {
    NewJob,
    OpenJob,
    SaveJob,
    SaveJobAs,
    Undo,
    Redo,
    Cancel,
    Export,
    Compare,
    FitView,
    FitCell,
    TogglePlots,
    AlignViews,
    AlignCad,
}

pub struct CommandInfo {
    pub command: Command,
    pub label: &'static str,
    pub shortcut: Option<KeyboardShortcut>,
    pub tip: &'static str,
}

const fn sc(m: Modifiers, k: Key) -> Option<KeyboardShortcut> {
    Some(KeyboardShortcut::new(m, k))
}

const CMD_SHIFT: Modifiers = Modifiers {
    alt: false,
    ctrl: false,
    shift: true,
    mac_cmd: false,
    command: true,
};

pub const COMMANDS: &[CommandInfo] = &[
    CommandInfo {
        command: Command::NewJob,
        label: "New job…",
        shortcut: sc(Modifiers::COMMAND, Key::N),
        tip: "a new job from your CAD mesh and scan files (or drop them on the window)",
    },
    CommandInfo {
        command: Command::OpenJob,
        label: "Open job…",
        shortcut: sc(Modifiers::COMMAND, Key::O),
        tip: "open a job file (*.deburr.toml); a mesh or scan file starts a new job with it",
    },
    CommandInfo {
        command: Command::SaveJob,
        label: "Save job",
        shortcut: sc(Modifiers::COMMAND, Key::S),
        tip: "write the job (inputs, transforms, picks, every parameter, the seed) back to its file; `deburr plan` runs it unchanged",
    },
    CommandInfo {
        command: Command::SaveJobAs,
        label: "Save job as…",
        shortcut: sc(CMD_SHIFT, Key::S),
        tip: "write the job to another file (input paths made relative to it)",
    },
    CommandInfo {
        command: Command::Undo,
        label: "Undo",
        shortcut: sc(Modifiers::COMMAND, Key::Z),
        tip: "undo the last pick or parameter edit",
    },
    CommandInfo {
        command: Command::Redo,
        label: "Redo",
        shortcut: sc(CMD_SHIFT, Key::Z),
        tip: "redo what was undone",
    },
    CommandInfo {
        command: Command::Cancel,
        label: "Cancel run",
        shortcut: sc(Modifiers::NONE, Key::Escape),
        tip: "stop the background run (the view keeps the last good result)",
    },
    CommandInfo {
        command: Command::Export,
        label: "Export program…",
        shortcut: sc(Modifiers::COMMAND, Key::E),
        tip: "preview the RAPID program and the export gate's findings; write program.mod, trajectory.csv and report.json",
    },
    CommandInfo {
        command: Command::Compare,
        label: "Compare methods",
        shortcut: sc(Modifiers::COMMAND, Key::M),
        tip: "plan with rigid, NICP, TC-NICP, variants and hybrid and show their paths and metrics together",
    },
    CommandInfo {
        command: Command::FitView,
        label: "Fit view",
        shortcut: sc(Modifiers::NONE, Key::F),
        tip: "frame the part (every visible layer but the arm)",
    },
    CommandInfo {
        command: Command::FitCell,
        label: "Fit cell",
        shortcut: sc(Modifiers::SHIFT, Key::F),
        tip: "show the arm and frame it with the part",
    },
    CommandInfo {
        command: Command::TogglePlots,
        label: "Plots",
        shortcut: sc(Modifiers::NONE, Key::P),
        tip: "show or hide the plots (burr height and feed along the path, variants, convergence, trajectory error)",
    },
    CommandInfo {
        command: Command::AlignViews,
        label: "Align views manually…",
        shortcut: sc(Modifiers::COMMAND, Key::L),
        tip: "pick 3 or more corresponding points in two views to give stitching its start",
    },
    CommandInfo {
        command: Command::AlignCad,
        label: "Align CAD to scan by point pairs…",
        shortcut: sc(CMD_SHIFT, Key::L),
        tip: "pick 3 or more points on the CAD and the same points on the scan: the pose starts from them, for a part nothing else localises",
    },
];

pub fn info(c: Command) -> &'static CommandInfo {
    COMMANDS
        .iter()
        .find(|i| i.command == c)
        .unwrap_or(&COMMANDS[0])
}

/// The tooltip with its shortcut, e.g. "undo the last edit (Ctrl+Z)".
pub fn tooltip(ctx: &egui::Context, c: Command) -> String {
    let i = info(c);
    match &i.shortcut {
        Some(s) => format!("{} ({})", i.tip, ctx.format_shortcut(s)),
        None => i.tip.to_string(),
    }
}

/// A menu entry for a command, its shortcut shown; true when clicked.
pub fn menu_item(ui: &mut egui::Ui, c: Command, enabled: bool) -> bool {
    let i = info(c);
    let mut b = egui::Button::new(i.label);
    if let Some(s) = &i.shortcut {
        b = b.shortcut_text(ui.ctx().format_shortcut(s));
    }
    let tip = tooltip(ui.ctx(), c);
    ui.add_enabled(enabled, b).on_hover_text(tip).clicked()
}

/// The commands whose shortcut was pressed this frame (consumed). Text
/// fields keep their keys: plain-key shortcuts only fire when no widget
/// has keyboard focus.
pub fn pressed(ctx: &egui::Context) -> Vec<Command> {
    let typing = ctx.memory(|m| m.focused().is_some());
    let mut out = Vec::new();
    // Shift variants first: egui matches Ctrl+S on Ctrl+Shift+S too.
    let mut order: Vec<&CommandInfo> = COMMANDS.iter().collect();
    order.sort_by_key(|i| !i.shortcut.is_some_and(|s| s.modifiers.shift));
    ctx.input_mut(|inp| {
        for i in order {
            if let Some(s) = &i.shortcut {
                if typing && s.modifiers.is_none() {
                    continue;
                }
                if inp.consume_shortcut(s) {
                    out.push(i.command);
                }
            }
        }
    });
    out
}
