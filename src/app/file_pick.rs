//! Where the app's files come from and go: the native dialogs (XDG desktop
//! portal; none under `DEBURR_NO_NATIVE_DIALOGS`, the fields then take a
//! typed path), the projects folder a new job is saved in by default, the
//! rule that keeps job files out of the data folders, and path fields that
//! show a long path's end.

use eframe::egui;
use std::path::{Path, PathBuf};

/// Whether native dialogs are off (tests, a desktop with no portal).
fn native_off() -> bool {
    std::env::var_os("DEBURR_NO_NATIVE_DIALOGS").is_some()
}

/// A file to read: `filters` are (name, extensions); the dialog opens in
/// `dir`. `None` when cancelled or off.
pub fn open_file(title: &str, filters: &[(&str, &[&str])], dir: Option<&Path>) -> Option<PathBuf> {
    if native_off() {
        return None;
    }
    dialog(title, filters, dir).pick_file()
}

/// Files to read (several scans at once).
pub fn open_files(title: &str, filters: &[(&str, &[&str])], dir: Option<&Path>) -> Vec<PathBuf> {
    if native_off() {
        return Vec::new();
    }
    dialog(title, filters, dir).pick_files().unwrap_or_default()
}

/// A file to write, proposed as `name` in `dir`.
pub fn save_file(
    title: &str,
    filters: &[(&str, &[&str])],
    dir: Option<&Path>,
    name: &str,
) -> Option<PathBuf> {
    if native_off() {
        return None;
    }
    dialog(title, filters, dir).set_file_name(name).save_file()
}

/// A folder (the export folder).
pub fn folder(title: &str, dir: Option<&Path>) -> Option<PathBuf> {
    if native_off() {
        return None;
    }
    dialog(title, &[], dir).pick_folder()
}

fn dialog(title: &str, filters: &[(&str, &[&str])], dir: Option<&Path>) -> rfd::FileDialog {
    let mut d = rfd::FileDialog::new().set_title(title);
    for (name, ext) in filters {
        d = d.add_filter(*name, ext);
    }
    match dir.filter(|d| d.is_dir()) {
        Some(dir) => d.set_directory(dir),
        None => d,
    }
}

/// The mesh formats the CAD may come in, and the scans'.
pub const MESHES: (&str, &[&str]) = ("CAD mesh", &["stl", "STL", "ply", "PLY", "obj", "OBJ"]);
pub const CLOUDS: (&str, &[&str]) = (
    "scan",
    &[
        "ply", "PLY", "pcd", "PCD", "e57", "E57", "xyz", "XYZ", "csv", "asc", "txt", "pts", "stl",
        "STL", "obj", "OBJ",
    ],
);
pub const JOBS: (&str, &[&str]) = ("deburr job", &["toml"]);

/// The folder a new job is saved in by default: the last one a job was
/// saved in, else `~/deburr-projects` (made when the first job is saved).
pub fn projects_dir(last: Option<&Path>) -> PathBuf {
    if let Some(d) = last.filter(|d| d.is_dir()) {
        return d.to_path_buf();
    }
    std::env::var_os("HOME")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("."))
        .join("deburr-projects")
}

/// The input file whose folder `dir` is, or lies in: a job file written
/// there would sit among the data (which may be read-only, or shared).
pub fn data_folder_of<'a>(dir: &Path, inputs: &'a [PathBuf]) -> Option<&'a PathBuf> {
    let abs = |p: &Path| {
        std::path::absolute(p)
            .map(|a| a.canonicalize().unwrap_or(a))
            .unwrap_or_else(|_| p.to_path_buf())
    };
    let dir = abs(dir);
    inputs.iter().find(|f| {
        f.parent()
            .map(|p| {
                if p.as_os_str().is_empty() {
                    Path::new(".")
                } else {
                    p
                }
            })
            .is_some_and(|p| dir.starts_with(abs(p)))
    })
}

/// Under a path field: the path's end (its last two parts) when the field
/// is too narrow to show it, so a long path is told by its file name.
pub fn path_end(ui: &mut egui::Ui, text: &str, width: f32) {
    let font = egui::TextStyle::Body.resolve(ui.style());
    let w = ui.fonts_mut(|f| {
        f.layout_no_wrap(text.to_string(), font, egui::Color32::WHITE)
            .size()
            .x
    });
    if w <= width - 8.0 {
        return;
    }
    let parts: Vec<_> = Path::new(text.trim()).components().collect();
    let tail = PathBuf::from_iter(&parts[parts.len().saturating_sub(2)..]);
    ui.label(
        egui::RichText::new(format!("…/{}", tail.display()))
            .weak()
            .small(),
    )
    .on_hover_text(text);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_folder_of_an_input_or_below_it_is_a_data_folder() {
        let t = tempfile::tempdir().unwrap();
        let data = t.path().join("data");
        let projects = t.path().join("projects");
        std::fs::create_dir_all(data.join("jobs")).unwrap();
        std::fs::create_dir_all(&projects).unwrap();
        let inputs = vec![data.join("part.stl"), data.join("scan.ply")];
        assert_eq!(data_folder_of(&data, &inputs), Some(&inputs[0]));
        assert!(data_folder_of(&data.join("jobs"), &inputs).is_some());
        assert!(data_folder_of(&projects, &inputs).is_none());
        // The folder above the data holds the data folder, not the data.
        assert!(data_folder_of(t.path(), &inputs).is_none());
        // A folder not made yet, under the data, is still the data's.
        assert!(data_folder_of(&data.join("new"), &inputs).is_some());
    }

    #[test]
    fn the_projects_folder_is_the_last_one_used_where_it_still_exists() {
        let t = tempfile::tempdir().unwrap();
        assert_eq!(projects_dir(Some(t.path())), t.path());
        let gone = t.path().join("gone");
        assert!(projects_dir(Some(&gone)).ends_with("deburr-projects"));
        assert!(projects_dir(None).ends_with("deburr-projects"));
    }
}
