//! A new job from the operator's own files (File → New, files dropped on the
//! window, a mesh or scan given to File → Open, `deburr --cad FILE --scan
//! FILE...`): the CAD and the scans with their units (the guess shown and
//! changeable), the scanner-to-robot transform typed or read from a file,
//! the drawing's tolerances in a table (or from a tolerances file), saved as
//! a job file the CLI runs unchanged. The burr-plane picks are then clicked
//! in the view (Ctrl+click on the scan).

use super::file_pick::{self, CLOUDS, JOBS, MESHES};
use super::new_job_fields::{file_field, tolerance_table, units_combo};
use crate::planner::geometry::math::{iso_from_rows, Aabb, Point3};
use crate::planner::io::{self, FileInfo, Units};
use crate::planner::model::job::{identity_rows, InputFile, Job, ScanInput};
use crate::planner::model::tolerance::ToleranceSpec;
use eframe::egui;
use std::path::{Path, PathBuf};

/// What a file given to the app holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FileKind {
    Job,
    /// Triangles: the CAD.
    Mesh,
    /// Points only: a scan.
    Cloud,
}

/// Whether `path` names a job file (`*.toml`, any case).
pub fn is_job_file(path: &Path) -> bool {
    path.to_string_lossy()
        .to_ascii_lowercase()
        .ends_with(".toml")
}

/// A job file by its extension; otherwise a mesh where the file has
/// triangles, a cloud where it has points only (read to tell: a PLY can be
/// either). Errors name the file.
pub fn classify(path: &Path) -> Result<FileKind, String> {
    if is_job_file(path) {
        return Ok(FileKind::Job);
    }
    let i = io::info(path, Units::Auto).map_err(|e| e.to_string())?;
    Ok(if i.triangles > 0 {
        FileKind::Mesh
    } else {
        FileKind::Cloud
    })
}

/// The New job form.
#[derive(Debug, Clone)]
pub struct NewJobForm {
    pub cad: String,
    pub cad_units: Units,
    /// The CAD as read (auto units), for the guess and the tolerance table.
    pub cad_info: Option<Result<FileInfo, String>>,
    /// One scan file per line.
    pub scans: String,
    pub scan_units: Units,
    pub scan_info: Vec<(String, Result<FileInfo, String>)>,
    /// The scanner-to-robot transform: 16 numbers, row-major (12: the top
    /// three rows); empty is the identity (scans already in the robot frame).
    pub transform: String,
    /// A file holding those numbers (text, CSV, or a TOML/JSON with only
    /// that matrix); read into `transform` by "Load".
    pub transform_file: String,
    pub tolerances: ToleranceSpec,
    /// The table was filled from this CAD at these units (refilled when
    /// either changes).
    tolerances_for: Option<(String, Units)>,
    pub tolerances_file: String,
    /// Where the job file goes (default: the projects folder, never
    /// beside the CAD: data folders may be read-only or shared).
    pub job_path: String,
    pub overwrite: bool,
    /// The folder the job file goes in by default: the last one a job was
    /// saved in, else `~/deburr-projects`.
    pub projects_dir: PathBuf,
    /// The operator agreed to put the job file among the input data.
    pub into_data_folder: bool,
    pub message: Option<String>,
}

impl Default for NewJobForm {
    fn default() -> Self {
        NewJobForm {
            cad: String::new(),
            cad_units: Units::Auto,
            cad_info: None,
            scans: String::new(),
            scan_units: Units::Auto,
            scan_info: Vec::new(),
            transform: String::new(),
            transform_file: String::new(),
            tolerances: ToleranceSpec::uniform(0.5),
            tolerances_for: None,
            tolerances_file: String::new(),
            job_path: String::new(),
            overwrite: false,
            projects_dir: file_pick::projects_dir(None),
            into_data_folder: false,
            message: None,
        }
    }
}

/// The numbers in `text` (separated by anything that is not part of one).
fn numbers(text: &str) -> Result<Vec<f64>, String> {
    text.split(|c: char| !(c.is_ascii_digit() || "+-.eE".contains(c)))
        .filter(|t| !t.is_empty() && t.chars().any(|c| c.is_ascii_digit()))
        .map(|t| {
            t.parse::<f64>()
                .map_err(|_| format!("`{t}` is not a number"))
        })
        .collect()
}

/// A 4x4 rigid transform from 16 numbers, row-major, or 12 (the last row
/// `0 0 0 1` implied); empty text is the identity.
pub fn parse_transform(text: &str) -> Result<[[f64; 4]; 4], String> {
    let v = numbers(text)?;
    if v.is_empty() {
        return Ok(identity_rows());
    }
    if v.len() != 16 && v.len() != 12 {
        return Err(format!(
            "the scanner-to-robot transform needs 16 numbers (a 4x4 matrix, row-major) or 12 (its top three rows), got {}",
            v.len()
        ));
    }
    let mut m = identity_rows();
    for (k, x) in v.iter().enumerate() {
        m[k / 4][k % 4] = *x;
    }
    iso_from_rows(&m).map_err(|e| format!("the scanner-to-robot transform: {e}"))?;
    Ok(m)
}

impl NewJobForm {
    /// An empty form whose job file goes in `projects_dir` by default.
    pub fn new(projects_dir: PathBuf) -> Self {
        NewJobForm {
            projects_dir,
            ..NewJobForm::default()
        }
    }

    /// A form with these files filled in (meshes as the CAD, the first
    /// one; clouds as scans); files that cannot be read are named in the
    /// message.
    pub fn with_files(files: &[PathBuf], projects_dir: PathBuf) -> Self {
        let mut f = NewJobForm::new(projects_dir);
        f.add_files(files);
        f
    }

    /// Adds dropped or opened files: a mesh becomes the CAD, a cloud a scan.
    pub fn add_files(&mut self, files: &[PathBuf]) {
        let mut problems = Vec::new();
        for p in files {
            match classify(p) {
                Ok(FileKind::Mesh) if self.cad.trim().is_empty() => {
                    self.cad = p.display().to_string();
                }
                Ok(FileKind::Mesh) | Ok(FileKind::Cloud) => {
                    if !self.scans.trim().is_empty() {
                        self.scans.push('\n');
                    }
                    self.scans.push_str(&p.display().to_string());
                }
                Ok(FileKind::Job) => problems.push(format!(
                    "{}: a job file (open it with File > Open)",
                    p.display()
                )),
                Err(e) => problems.push(e),
            }
        }
        self.refresh();
        self.message = (!problems.is_empty()).then(|| problems.join("\n"));
    }

    /// Reads the CAD and the scans again where their paths changed: units
    /// guesses, sizes, the tolerance table for a new CAD, the job path.
    pub fn refresh(&mut self) {
        let cad = self.cad.trim().to_string();
        if cad.is_empty() {
            self.cad_info = None;
        } else if self.tolerances_for != Some((cad.clone(), self.cad_units)) {
            let info = io::info(Path::new(&cad), Units::Auto).map_err(|e| e.to_string());
            if let Ok(i) = &info {
                self.tolerances = ToleranceSpec::general(&bbox(i, self.cad_factor(i)));
                if self.job_path.trim().is_empty() {
                    let stem = Path::new(&cad)
                        .file_stem()
                        .map_or("part".into(), |s| s.to_string_lossy());
                    self.job_path = self
                        .projects_dir
                        .join(format!("{stem}.deburr.toml"))
                        .display()
                        .to_string();
                }
            }
            self.cad_info = Some(info);
            self.tolerances_for = Some((cad, self.cad_units));
        }
        let paths = self.scan_paths();
        if paths.len() != self.scan_info.len()
            || paths.iter().zip(&self.scan_info).any(|(p, (q, _))| p != q)
        {
            self.scan_info = paths
                .into_iter()
                .map(|p| {
                    let i = io::info(Path::new(&p), Units::Auto).map_err(|e| e.to_string());
                    (p, i)
                })
                .collect();
        }
    }

    /// mm per CAD unit: the chosen one, or the guess.
    fn cad_factor(&self, i: &FileInfo) -> f64 {
        let guessed = i
            .units
            .parse::<Units>()
            .ok()
            .and_then(Units::to_mm)
            .unwrap_or(1.0);
        // `info` read the file in its guess; the extent is in mm by that guess.
        match self.cad_units.to_mm() {
            Some(f) => f / guessed,
            None => 1.0,
        }
    }

    pub fn scan_paths(&self) -> Vec<String> {
        self.scans
            .lines()
            .map(str::trim)
            .filter(|l| !l.is_empty())
            .map(String::from)
            .collect()
    }

    /// Reads `transform_file` into the transform field.
    pub fn load_transform_file(&mut self) -> Result<(), String> {
        let p = self.transform_file.trim();
        if p.is_empty() {
            return Err("type the transform file's path first".into());
        }
        let text = std::fs::read_to_string(p).map_err(|e| format!("{p}: {e}"))?;
        parse_transform(&text).map_err(|e| format!("{p}: {e}"))?;
        self.transform = text;
        Ok(())
    }

    /// Reads `tolerances_file` into the table.
    pub fn load_tolerances_file(&mut self) -> Result<(), String> {
        if self.tolerances_file.trim().is_empty() {
            return Err("type the tolerances file's path first".into());
        }
        let p = PathBuf::from(self.tolerances_file.trim());
        self.tolerances = ToleranceSpec::load(&p, None).map_err(|e| e.to_string())?;
        Ok(())
    }

    /// The job and where to save it, or what is missing or wrong (naming
    /// the file).
    pub fn build(&self) -> Result<(Job, PathBuf), String> {
        let cad = self.cad.trim();
        if cad.is_empty() {
            return Err("give the CAD file (STL, PLY or OBJ mesh)".into());
        }
        match classify(Path::new(cad))? {
            FileKind::Mesh => {}
            FileKind::Cloud => {
                return Err(format!(
                    "{cad}: has no triangles: the CAD must be a mesh (is it a scan?)"
                ))
            }
            FileKind::Job => return Err(format!("{cad}: a job file, not a CAD mesh")),
        }
        let scans = self.scan_paths();
        if scans.is_empty() {
            return Err("give at least one scan file".into());
        }
        for s in &scans {
            io::info(Path::new(s), self.scan_units).map_err(|e| e.to_string())?;
        }
        let t = parse_transform(&self.transform)?;
        self.tolerances.validate(None).map_err(|e| e.to_string())?;
        let job_path = PathBuf::from(self.job_path.trim());
        if self.job_path.trim().is_empty() {
            return Err("give the job file to write (…/NAME.deburr.toml)".into());
        }
        if job_path.is_dir() {
            return Err(format!(
                "{}: is a folder; give a file name",
                job_path.display()
            ));
        }
        if job_path.exists() && !self.overwrite {
            return Err(format!(
                "{} exists: tick \"overwrite\" to replace it",
                job_path.display()
            ));
        }
        if let Some(f) = self.data_folder() {
            if !self.into_data_folder {
                return Err(format!(
                    "{} is in the folder of the input {}: choose another folder (Save as…), or tick \"into the data folder\"",
                    job_path.display(),
                    f.display()
                ));
            }
        }
        let job = Job::from_files(
            InputFile {
                path: PathBuf::from(cad),
                units: self.cad_units,
            },
            scans
                .iter()
                .map(|s| ScanInput {
                    path: PathBuf::from(s),
                    units: self.scan_units,
                    t_scan_from_view: identity_rows(),
                    viewpoint_mm: None,
                })
                .collect(),
            t,
            self.tolerances.clone(),
        );
        job.validate().map_err(|e| e.to_string())?;
        Ok((job, job_path))
    }

    /// The input whose folder the job file would go in, if any.
    fn data_folder(&self) -> Option<PathBuf> {
        let mut inputs: Vec<PathBuf> = self.scan_paths().into_iter().map(PathBuf::from).collect();
        if !self.cad.trim().is_empty() {
            inputs.insert(0, PathBuf::from(self.cad.trim()));
        }
        let dir = Path::new(self.job_path.trim()).parent()?;
        let dir = if dir.as_os_str().is_empty() {
            Path::new(".")
        } else {
            dir
        };
        file_pick::data_folder_of(dir, &inputs).cloned()
    }

    /// Builds the job and writes it (paths relative to the job file),
    /// making its folder where it is new (the projects folder, the first
    /// time).
    pub fn create(&self) -> Result<PathBuf, String> {
        let (job, path) = self.build()?;
        if let Some(d) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(d).map_err(|e| {
                format!(
                    "{}: {}",
                    d.display(),
                    crate::planner::core::error::human_io(&e)
                )
            })?;
        }
        job.save_as(&path).map_err(|e| e.to_string())?;
        Ok(path)
    }

    /// The job file row: the path (its end shown when long), "Save as…"
    /// (a dialog in the projects folder), "overwrite", and the question
    /// when the path is among the input data. True on Enter.
    fn job_file_row(&mut self, ui: &mut egui::Ui) -> bool {
        let mut enter = false;
        ui.horizontal(|ui| {
            let l = ui.label("Job file");
            let r = ui
                .add(
                    egui::TextEdit::singleline(&mut self.job_path)
                        .desired_width(360.0)
                        .id_salt("new job path"),
                )
                .labelled_by(l.id);
            enter = r.lost_focus() && ui.input(|i| i.key_pressed(egui::Key::Enter));
            if ui
                .button("Save as…")
                .on_hover_text("choose where the job file goes (default: the projects folder)")
                .clicked()
            {
                let typed = Path::new(self.job_path.trim());
                let dir = typed
                    .parent()
                    .filter(|d| d.is_dir())
                    .unwrap_or(&self.projects_dir);
                let name = typed
                    .file_name()
                    .map_or("part.deburr.toml".into(), |n| n.to_string_lossy());
                if let Some(p) =
                    file_pick::save_file("Save the new job as", &[JOBS], Some(dir), &name)
                {
                    self.job_path = p.display().to_string();
                }
            }
            ui.checkbox(&mut self.overwrite, "overwrite");
        });
        file_pick::path_end(ui, &self.job_path, 360.0);
        if let Some(f) = self.data_folder() {
            ui.colored_label(
                super::style::MARGINAL,
                format!(
                    "This folder holds the input {}: a job file there sits among the data (which may be read-only or shared).",
                    f.display()
                ),
            );
            ui.checkbox(&mut self.into_data_folder, "into the data folder");
        }
        enter
    }

    /// The CAD's path with its Browse button; true when it changed.
    fn cad_field(&mut self, ui: &mut egui::Ui, label: egui::Id) -> bool {
        let mut changed = false;
        ui.horizontal(|ui| {
            changed |= ui
                .add(
                    egui::TextEdit::singleline(&mut self.cad)
                        .desired_width(420.0)
                        .hint_text("/path/to/part.stl")
                        .id_salt("new cad"),
                )
                .labelled_by(label)
                .lost_focus();
            if ui
                .button("Browse…")
                .on_hover_text("choose the CAD mesh")
                .clicked()
            {
                let dir = Path::new(self.cad.trim()).parent().map(Path::to_path_buf);
                if let Some(p) = file_pick::open_file("CAD mesh", &[MESHES], dir.as_deref()) {
                    self.cad = p.display().to_string();
                    changed = true;
                }
            }
        });
        changed
    }

    /// The scans' paths with their Add button; true when they changed.
    fn scans_field(&mut self, ui: &mut egui::Ui, label: egui::Id) -> bool {
        let mut changed = false;
        ui.horizontal(|ui| {
            changed |= ui
                .add(
                    egui::TextEdit::multiline(&mut self.scans)
                        .desired_width(420.0)
                        .desired_rows(2)
                        .hint_text("/path/to/scan.ply")
                        .id_salt("new scans"),
                )
                .labelled_by(label)
                .lost_focus();
            if ui
                .button("Add…")
                .on_hover_text("add scan file(s)")
                .clicked()
            {
                let dir = self
                    .scan_paths()
                    .last()
                    .or(Some(&self.cad))
                    .and_then(|p| Path::new(p.trim()).parent().map(Path::to_path_buf));
                let picked = file_pick::open_files("Scan file(s)", &[CLOUDS], dir.as_deref());
                for p in picked {
                    if !self.scans.trim().is_empty() {
                        self.scans.push('\n');
                    }
                    self.scans.push_str(&p.display().to_string());
                    changed = true;
                }
            }
        });
        changed
    }

    /// The input files (CAD, scans, the scanner-to-robot transform) with
    /// what each holds; true when a path or its units changed.
    fn files_grid(&mut self, ui: &mut egui::Ui) -> bool {
        let mut changed = false;
        egui::Grid::new("new job files")
            .num_columns(2)
            .spacing([8.0, 6.0])
            .show(ui, |ui| {
                let l = ui.label("CAD mesh");
                changed |= self.cad_field(ui, l.id);
                ui.end_row();
                ui.label("");
                ui.horizontal(|ui| {
                    file_pick::path_end(ui, &self.cad, 420.0);
                    changed |= units_combo(ui, "cad units", &mut self.cad_units);
                    match &self.cad_info {
                        Some(Ok(i)) => {
                            ui.label(format!(
                                "{} · {} triangles · {:.1} x {:.1} x {:.1} mm · {}",
                                i.format,
                                i.triangles,
                                i.extent_mm[0],
                                i.extent_mm[1],
                                i.extent_mm[2],
                                i.units_note
                            ));
                        }
                        Some(Err(e)) => {
                            ui.colored_label(egui::Color32::LIGHT_RED, e);
                        }
                        None => {}
                    }
                });
                ui.end_row();
                let l = ui.label("Scan file(s)\none per line");
                changed |= self.scans_field(ui, l.id);
                ui.end_row();
                ui.label("");
                ui.vertical(|ui| {
                    units_combo(ui, "scan units", &mut self.scan_units);
                    for (p, i) in &self.scan_info {
                        match i {
                            Ok(i) => ui.label(format!(
                                "{}: {} points · {}",
                                Path::new(p)
                                    .file_name()
                                    .map_or(p.clone(), |n| n.to_string_lossy().into()),
                                i.points,
                                i.units_note
                            )),
                            Err(e) => ui.colored_label(egui::Color32::LIGHT_RED, e),
                        };
                    }
                });
                ui.end_row();
                let l = ui.label("Scanner to robot\n4x4, row-major, mm");
                ui.vertical(|ui| {
                    ui.add(
                        egui::TextEdit::multiline(&mut self.transform)
                            .desired_width(420.0)
                            .desired_rows(4)
                            .code_editor()
                            .hint_text("empty: identity (the scan is in the robot frame)")
                            .id_salt("new transform"),
                    )
                    .labelled_by(l.id);
                    if file_field(
                        ui,
                        "Transform file",
                        &mut self.transform_file,
                        "a file with the 16 numbers",
                    ) {
                        self.message = self.load_transform_file().err();
                    }
                    if let Err(e) = parse_transform(&self.transform) {
                        ui.colored_label(egui::Color32::LIGHT_RED, e);
                    }
                });
                ui.end_row();
            });
        changed
    }

    /// The form's widgets; true when "Create" was pressed.
    pub fn ui(&mut self, ui: &mut egui::Ui) -> bool {
        let changed = self.files_grid(ui);
        ui.separator();
        ui.label(
            egui::RichText::new(
                "Tolerances (the drawing's; defaults: ISO 2768-m on the bounding box)",
            )
            .strong(),
        );
        tolerance_table(ui, &mut self.tolerances);
        if file_field(
            ui,
            "Tolerances file",
            &mut self.tolerances_file,
            "TOML, as a job's [tolerances]",
        ) {
            self.message = self.load_tolerances_file().err();
        }
        ui.separator();
        let mut create = self.job_file_row(ui);
        create |= ui
            .button("Create job")
            .on_hover_text("write the job file and open it; then Ctrl+click at least 3 points on the parting line")
            .clicked();
        if let Some(m) = &self.message {
            ui.colored_label(egui::Color32::LIGHT_RED, m);
        }
        if changed {
            self.refresh();
        }
        create
    }
}

/// The CAD's bounding box in mm at the chosen unit.
fn bbox(i: &FileInfo, factor: f64) -> Aabb {
    let p = |v: [f64; 3]| Point3::new(v[0] * factor, v[1] * factor, v[2] * factor);
    Aabb {
        min: p(i.min_mm),
        max: p(i.max_mm),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_transform_is_typed_as_16_or_12_numbers_or_left_empty() {
        assert_eq!(parse_transform("").unwrap(), identity_rows());
        let t = parse_transform("[[1, 0, 0, 10], [0, 1, 0, -2.5], [0, 0, 1, 3e2], [0, 0, 0, 1]]")
            .unwrap();
        assert_eq!(t[0][3], 10.0);
        assert_eq!(t[1][3], -2.5);
        assert_eq!(t[2][3], 300.0);
        let t12 = parse_transform("0 -1 0 5\n1 0 0 6\n0 0 1 7").unwrap();
        assert_eq!(t12[3], [0.0, 0.0, 0.0, 1.0]);
        assert_eq!(t12[0][1], -1.0);
        let e = parse_transform("1 0 0 0 1 0").unwrap_err();
        assert!(e.contains("16 numbers") && e.contains("got 6"), "{e}");
        // A scaled matrix is not a rigid transform.
        assert!(parse_transform("2 0 0 0 0 2 0 0 0 0 2 0 0 0 0 1").is_err());
        // A TOML holding only the matrix reads too.
        let toml = "T_robot_from_scan = [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 12.5], [0.0, 0.0, 0.0, 1.0]]";
        assert_eq!(parse_transform(toml).unwrap()[2][3], 12.5);
    }
}
