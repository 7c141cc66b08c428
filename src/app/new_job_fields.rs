//! The New job window's fields: a path with its Browse and Load buttons,
//! the units box, and the drawing's tolerances as an editable table.

use super::file_pick;
use crate::planner::io::Units;
use crate::planner::model::tolerance::ToleranceSpec;
use eframe::egui;
use std::path::Path;

/// A labelled path field with its "Browse…" (the file is then loaded) and
/// "Load" buttons; true when one loads.
pub fn file_field(ui: &mut egui::Ui, label: &str, path: &mut String, hint: &str) -> bool {
    ui.horizontal(|ui| {
        let l = ui.label(label);
        ui.add(
            egui::TextEdit::singleline(path)
                .desired_width(300.0)
                .hint_text(hint)
                .id_salt(label),
        )
        .labelled_by(l.id);
        let mut load = false;
        if ui
            .button("Browse…")
            .on_hover_text(format!("choose the {}", label.to_lowercase()))
            .clicked()
        {
            let dir = Path::new(path.trim()).parent().map(Path::to_path_buf);
            if let Some(p) = file_pick::open_file(label, &[], dir.as_deref()) {
                *path = p.display().to_string();
                load = true;
            }
        }
        load | ui.button("Load").clicked()
    })
    .inner
}

/// The units of a file (auto: guessed from its size); true when changed.
pub fn units_combo(ui: &mut egui::Ui, id: &str, u: &mut Units) -> bool {
    let before = *u;
    egui::ComboBox::new(id, "units")
        .selected_text(u.name())
        .show_ui(ui, |ui| {
            for v in [Units::Auto, Units::Mm, Units::M, Units::In] {
                ui.selectable_value(u, v, v.name());
            }
        });
    *u != before
}

/// The tolerance spec as an editable table (mm).
pub fn tolerance_table(ui: &mut egui::Ui, t: &mut ToleranceSpec) {
    egui::Grid::new("tolerance table")
        .striped(true)
        .num_columns(5)
        .show(ui, |ui| {
            for h in [
                "dimension",
                "nominal, mm",
                "lower, mm",
                "upper, mm",
                "variant levels",
            ] {
                ui.label(egui::RichText::new(h).small());
            }
            ui.end_row();
            // Each field named for a screen reader (and kittest's check):
            // "<dimension> lower, mm" and so on.
            for d in &mut t.dimensions {
                ui.label(&d.name);
                ui.label(format!("{:.3}", d.nominal_mm));
                let name = d.name.clone();
                let named = |r: egui::Response, what: &str| {
                    let n = format!("{name} {what}");
                    r.widget_info(|| {
                        egui::WidgetInfo::labeled(egui::accesskit::Role::SpinButton, true, &n)
                    });
                };
                named(
                    ui.add(
                        egui::DragValue::new(&mut d.lower_mm)
                            .speed(0.01)
                            .max_decimals(3),
                    ),
                    "lower, mm",
                );
                named(
                    ui.add(
                        egui::DragValue::new(&mut d.upper_mm)
                            .speed(0.01)
                            .max_decimals(3),
                    ),
                    "upper, mm",
                );
                named(
                    ui.add(egui::DragValue::new(&mut d.levels).range(2..=15)),
                    "variant levels",
                );
                ui.end_row();
            }
            let l = ui.label("profile");
            ui.label("");
            ui.label("");
            ui.add(
                egui::DragValue::new(&mut t.profile_mm)
                    .speed(0.01)
                    .range(0.0..=50.0)
                    .max_decimals(3),
            )
            .labelled_by(l.id);
            ui.end_row();
        });
}
