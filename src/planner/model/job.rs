//! The job file (`*.deburr.toml`): inputs, frames, picks, tolerances, method,
//! seed and every stage's parameters. Paths are relative to the job file.
//! The CLI and the GUI read and write the same file.

use crate::planner::core::error::{Error, Result};
use crate::planner::geometry::math::{iso_from_rows, Iso3, Plane, Point3};
use crate::planner::io::Units;
use crate::planner::model::method::Method;
use crate::planner::model::params::Params;
use crate::planner::model::robot::{CellSetup, RobotCell};
use crate::planner::model::tolerance::ToleranceSpec;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// A file input with its unit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InputFile {
    pub path: PathBuf,
    #[serde(default)]
    pub units: Units,
}

/// One scan (view) of the part.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScanInput {
    pub path: PathBuf,
    #[serde(default)]
    pub units: Units,
    /// Approximate pose of this view in the scanner frame (row-major 4x4,
    /// translation in mm); identity when the scan is already stitched.
    #[serde(default = "identity_rows", rename = "T_scan_from_view")]
    pub t_scan_from_view: [[f64; 4]; 4],
    /// Where the sensor was for this file (view frame, mm): normals are
    /// oriented toward it. Overrides a viewpoint stored in the file (PCD
    /// `VIEWPOINT`, deburr's PLY `comment viewpoint`); without either,
    /// normals point away from the scan's centre.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub viewpoint_mm: Option<[f64; 3]>,
}

pub fn identity_rows() -> [[f64; 4]; 4] {
    [
        [1.0, 0.0, 0.0, 0.0],
        [0.0, 1.0, 0.0, 0.0],
        [0.0, 0.0, 1.0, 0.0],
        [0.0, 0.0, 0.0, 1.0],
    ]
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Job {
    /// One seed for every random choice of the job.
    #[serde(default)]
    pub seed: u64,
    #[serde(default)]
    pub method: Method,
    /// Scanner-to-robot transform from hand-eye calibration (row-major 4x4,
    /// translation in mm).
    #[serde(default = "identity_rows", rename = "T_robot_from_scan")]
    pub t_robot_from_scan: [[f64; 4]; 4],
    /// Burr-plane feature points clicked on the parting surface, robot frame, mm.
    pub burr_plane_points: Vec<[f64; 3]>,
    /// The nominal CAD mesh.
    pub cad: InputFile,
    /// The scan(s) of the real part.
    pub scans: Vec<ScanInput>,
    pub tolerances: ToleranceSpec,
    /// The arm, its base and home ([`RobotCell`]).
    #[serde(default)]
    pub robot: RobotCell,
    /// What the arm must keep clear of ([`CellSetup`]).
    #[serde(default)]
    pub cell: CellSetup,
    #[serde(default)]
    pub params: Params,
}

/// The most burr-plane picks a job may hold.
pub const MAX_PICKS: usize = 1000;

impl Job {
    /// Reads and validates a job file. Paths in it are made absolute relative
    /// to the job file's folder.
    pub fn load(path: &Path) -> Result<Job> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let mut job: Job = toml::from_str(&text).map_err(|e| Error::Job {
            path: path.to_path_buf(),
            msg: e.to_string(),
        })?;
        let base = path.parent().unwrap_or(Path::new("."));
        job.cad.path = base.join(&job.cad.path);
        for s in &mut job.scans {
            s.path = base.join(&s.path);
        }
        if let Some(f) = &mut job.cell.fixture_mesh {
            *f = base.join(&*f);
        }
        job.validate().map_err(|e| Error::Job {
            path: path.to_path_buf(),
            msg: e.to_string(),
        })?;
        Ok(job)
    }

    /// A scan listed twice (the same file, or another file of the same
    /// content) would double its points and change every default derived
    /// from their spacing: refused, both entries named. Contents are
    /// compared by SHA-256 among files of equal size only.
    fn no_duplicate_scans(&self) -> Result<()> {
        let key = |p: &Path| p.canonicalize().unwrap_or_else(|_| p.to_path_buf());
        let sizes: Vec<Option<u64>> = self
            .scans
            .iter()
            .map(|s| std::fs::metadata(&s.path).ok().map(|m| m.len()))
            .collect();
        let mut hashes: Vec<Option<String>> = vec![None; self.scans.len()];
        for j in 0..self.scans.len() {
            for i in 0..j {
                let (a, b) = (&self.scans[i].path, &self.scans[j].path);
                let same_file = key(a) == key(b);
                let same_content = !same_file && sizes[i].is_some() && sizes[i] == sizes[j] && {
                    for k in [i, j] {
                        if hashes[k].is_none() {
                            hashes[k] = crate::planner::io::sha256_file(&self.scans[k].path)
                                .ok()
                                .map(|h| h.1);
                        }
                    }
                    hashes[i].is_some() && hashes[i] == hashes[j]
                };
                if same_file || same_content {
                    return Err(Error::invalid(format!(
                        "[[scans]] entries {} ({}) and {} ({}) are {}: a scan listed twice doubles its points; list each scan once",
                        i + 1,
                        a.display(),
                        j + 1,
                        b.display(),
                        if same_file { "the same file" } else { "files of the same content" }
                    )));
                }
            }
        }
        Ok(())
    }

    /// Checks what can be checked without loading the inputs.
    pub fn validate(&self) -> Result<()> {
        if !self.cad.path.is_file() {
            return Err(Error::invalid(format!(
                "CAD file {} does not exist",
                self.cad.path.display()
            )));
        }
        if self.scans.is_empty() {
            return Err(Error::invalid("no scans given ([[scans]] is empty)"));
        }
        for s in &self.scans {
            if !s.path.is_file() {
                return Err(Error::invalid(format!(
                    "scan file {} does not exist",
                    s.path.display()
                )));
            }
            iso_from_rows(&s.t_scan_from_view).map_err(|e| {
                Error::invalid(format!("scan {}: T_scan_from_view: {e}", s.path.display()))
            })?;
            if s.viewpoint_mm
                .is_some_and(|v| !v.iter().all(|x| x.is_finite()))
            {
                return Err(Error::invalid(format!(
                    "scan {}: viewpoint_mm must be three finite numbers",
                    s.path.display()
                )));
            }
        }
        iso_from_rows(&self.t_robot_from_scan)
            .map_err(|e| Error::invalid(format!("T_robot_from_scan: {e}")))?;
        self.no_duplicate_scans()?;
        // Picks are clicks: a few to a few dozen (10^6 took minutes to fit).
        if self.burr_plane_points.len() > MAX_PICKS {
            return Err(Error::invalid(format!(
                "burr_plane_points: {} picks; the burr plane is fitted to clicks on the parting surface, at most {MAX_PICKS} (5-20 spread round the part are plenty)",
                self.burr_plane_points.len()
            )));
        }
        // Fewer than 3 picks is a job still being set up (a new job in the
        // app): it loads, and planning it says what is missing.
        if self.burr_plane_points.len() >= 3 {
            self.burr_plane()?;
        } else if self
            .burr_plane_points
            .iter()
            .flatten()
            .any(|v| !v.is_finite())
        {
            return Err(Error::invalid(
                "burr_plane_points: a point has a non-finite coordinate",
            ));
        }
        self.tolerances.validate(None)?;
        Ok(())
    }

    /// A new job on these files: the scanner frame taken as the robot's
    /// (identity) unless given, no picks yet, every parameter at its
    /// default (what the app's File → New writes).
    pub fn from_files(
        cad: InputFile,
        scans: Vec<ScanInput>,
        t_robot_from_scan: [[f64; 4]; 4],
        tolerances: ToleranceSpec,
    ) -> Job {
        Job {
            seed: 0,
            method: Method::default(),
            t_robot_from_scan,
            burr_plane_points: Vec::new(),
            cad,
            scans,
            tolerances,
            robot: RobotCell::default(),
            cell: CellSetup::default(),
            params: Params::default(),
        }
    }

    pub fn robot_from_scan(&self) -> Result<Iso3> {
        iso_from_rows(&self.t_robot_from_scan)
    }

    pub fn picks(&self) -> Vec<Point3> {
        self.burr_plane_points
            .iter()
            .map(|p| Point3::new(p[0], p[1], p[2]))
            .collect()
    }

    /// The least-squares plane through the clicked points (robot frame). Fewer
    /// than 3 points, non-finite or collinear points are errors. (The viewer
    /// issue adds RANSAC and refinement on the scan.)
    pub fn burr_plane(&self) -> Result<(Plane, f64)> {
        let p = self.picks();
        if p.len() < 3 {
            return Err(Error::invalid(format!(
                "burr_plane_points: need at least 3 points on the parting surface, got {}",
                p.len()
            )));
        }
        if p.iter().any(|q| !q.coords.iter().all(|v| v.is_finite())) {
            return Err(Error::invalid(
                "burr_plane_points: a point has a non-finite coordinate",
            ));
        }
        let (plane, rms) =
            Plane::fit(&p).map_err(|e| Error::invalid(format!("burr_plane_points: {e}")))?;
        // A consistent side: the normal points up in the robot frame.
        Ok((
            if plane.normal.z < 0.0 {
                plane.flipped()
            } else {
                plane
            },
            rms,
        ))
    }

    /// The job as TOML text, with paths as given (write it next to the inputs).
    pub fn to_toml(&self) -> Result<String> {
        let body =
            toml::to_string(self).map_err(|e| Error::invalid(format!("cannot write job: {e}")))?;
        Ok(format!("# deburr job file: paths are relative to this file; lengths in mm, frames in names.\n{body}"))
    }

    pub fn save(&self, path: &Path) -> Result<()> {
        let text = self.to_toml()?;
        crate::planner::io::write_atomic(path, |w| w.write_all(text.as_bytes()))
    }

    /// Writes the job to `path` with its input paths relative to the new
    /// file's folder (where they can be: else absolute), so that
    /// [`Job::load`] of that file finds the same inputs. The app's "Save
    /// job" writes through this; `deburr plan` runs the file unchanged.
    pub fn save_as(&self, path: &Path) -> Result<()> {
        let dir = path.parent().unwrap_or(Path::new("."));
        let dir = absolute(dir);
        let mut j = self.clone();
        j.cad.path = relative_to(&absolute(&j.cad.path), &dir);
        for s in &mut j.scans {
            s.path = relative_to(&absolute(&s.path), &dir);
        }
        if let Some(f) = &mut j.cell.fixture_mesh {
            *f = relative_to(&absolute(f), &dir);
        }
        j.save(path)
    }
}

/// `p` made absolute against the working folder, `.` and `..` folded.
fn absolute(p: &Path) -> PathBuf {
    let p = if p.is_absolute() {
        p.to_path_buf()
    } else {
        std::env::current_dir().unwrap_or_default().join(p)
    };
    let mut out = PathBuf::new();
    for c in p.components() {
        match c {
            std::path::Component::CurDir => {}
            std::path::Component::ParentDir => {
                out.pop();
            }
            c => out.push(c),
        }
    }
    out
}

/// `p` relative to folder `base` (both absolute and folded); `p` itself when
/// they share no root.
fn relative_to(p: &Path, base: &Path) -> PathBuf {
    let (pc, bc): (Vec<_>, Vec<_>) = (p.components().collect(), base.components().collect());
    let common = pc.iter().zip(&bc).take_while(|(a, b)| a == b).count();
    if common == 0 {
        return p.to_path_buf();
    }
    let mut out = PathBuf::new();
    for _ in common..bc.len() {
        out.push("..");
    }
    for c in &pc[common..] {
        out.push(c);
    }
    out
}

#[cfg(test)]
mod save_tests {
    use super::*;

    #[test]
    fn relative_paths() {
        let r = |p: &str, b: &str| relative_to(Path::new(p), Path::new(b));
        assert_eq!(r("/a/b/cad.ply", "/a/b"), PathBuf::from("cad.ply"));
        assert_eq!(
            r("/a/b/cad.ply", "/a/c/d"),
            PathBuf::from("../../b/cad.ply")
        );
        assert_eq!(absolute(Path::new("/a/./b/../c")), PathBuf::from("/a/c"));
    }

    #[test]
    fn a_scan_listed_twice_is_refused_with_both_entries_named() {
        // Before: accepted silently (the points doubled, the spacing and
        // every default derived from it changed).
        let d = tempfile::tempdir().unwrap();
        std::fs::write(d.path().join("cad.ply"), b"x").unwrap();
        std::fs::write(d.path().join("scan.ply"), b"the scan").unwrap();
        std::fs::write(d.path().join("copy.ply"), b"the scan").unwrap();
        std::fs::write(d.path().join("other.ply"), b"another!").unwrap();
        let job = |scans: &[&str]| {
            let mut t =
                String::from("seed = 1\nburr_plane_points = []\n[cad]\npath = \"cad.ply\"\n");
            for s in scans {
                t.push_str(&format!("[[scans]]\npath = \"{s}\"\n"));
            }
            t.push_str("[tolerances]\nprofile_mm = 0.5\n");
            let p = d.path().join("j.deburr.toml");
            std::fs::write(&p, t).unwrap();
            Job::load(&p)
        };
        let e = job(&["scan.ply", "other.ply", "./scan.ply"])
            .err()
            .unwrap()
            .to_string();
        assert!(
            e.contains("entries 1") && e.contains("and 3") && e.contains("the same file"),
            "{e}"
        );
        let e = job(&["scan.ply", "copy.ply"]).err().unwrap().to_string();
        assert!(e.contains("copy.ply") && e.contains("same content"), "{e}");
        assert!(job(&["scan.ply", "other.ply"]).is_ok());
    }
}
