//! The inputs stage: the job's files loaded in mm, every scan in the robot
//! frame, the burr plane fitted to the picks.

use crate::planner::core::error::{Error, Result};
use crate::planner::core::progress::{Progress, Stage};
use crate::planner::geometry::cloud::PointCloud;
use crate::planner::geometry::math::{iso_from_rows, rotation_note, Plane, Point3};
use crate::planner::geometry::mesh::TriMesh;
use crate::planner::io::{self, Loaded};
use crate::planner::model::job::Job;
use crate::planner::model::tolerance::ToleranceSpec;
use serde::Serialize;

/// What the inputs stage loaded: everything in mm, the scan in the robot frame.
#[derive(Debug, Clone)]
pub struct Inputs {
    /// Nominal CAD, part frame.
    pub cad: TriMesh,
    pub cad_file: FileSummary,
    /// All scans merged in the robot frame (view index per point).
    pub scan: PointCloud,
    pub scan_files: Vec<FileSummary>,
    /// Clicked burr-plane points, robot frame.
    pub picks: Vec<Point3>,
    /// Least-squares plane through the picks and the picks' RMS distance to
    /// it; none (RMS NaN) while fewer than 3 are picked (a new job: the
    /// files load and show, the segment stage says what is missing).
    pub burr_plane: Option<Plane>,
    pub burr_plane_rms_mm: f64,
    pub tolerances: ToleranceSpec,
    /// The cell's fixture mesh (`[cell] fixture_mesh`, robot world frame,
    /// mm) and how it was read.
    pub fixture: Option<(TriMesh, FileSummary)>,
}

/// How one input file was read.
#[derive(Debug, Clone, Serialize)]
pub struct FileSummary {
    pub path: String,
    pub format: String,
    pub units: String,
    pub units_note: String,
    pub count: usize,
    pub notes: Vec<String>,
    /// The file as it was read (size, SHA-256, modification time).
    #[serde(flatten)]
    pub pin: io::FilePin,
}

impl FileSummary {
    fn of<T>(l: &Loaded<T>, count: usize, pin: io::FilePin) -> Self {
        FileSummary {
            path: l.path.display().to_string(),
            format: l.format.name().into(),
            units: l.units.name().into(),
            units_note: l.units_note.clone(),
            count,
            notes: l.notes.clone(),
            pin,
        }
    }
}

impl Inputs {
    /// The input files that no longer look as they were read (size or
    /// modification time), by path: the app offers to reload them.
    pub fn changed_on_disk(&self) -> Vec<String> {
        std::iter::once(&self.cad_file)
            .chain(&self.scan_files)
            .filter(|f| !f.pin.looks_unchanged(std::path::Path::new(&f.path)))
            .map(|f| f.path.clone())
            .collect()
    }

    /// The same inputs with their files' modification times as they are
    /// now, where a file was touched but not changed (its content hash,
    /// the stage's key, is the same): `None` when every time still holds.
    pub fn with_times_now(&self) -> Option<Inputs> {
        let now = |f: &FileSummary| {
            std::fs::metadata(&f.path)
                .ok()
                .and_then(|m| io::modified_utc(&m))
        };
        let files = std::iter::once(&self.cad_file).chain(&self.scan_files);
        if files.into_iter().all(|f| now(f) == f.pin.modified_utc) {
            return None;
        }
        let mut i = self.clone();
        for f in std::iter::once(&mut i.cad_file).chain(&mut i.scan_files) {
            f.pin.modified_utc = now(f);
        }
        Some(i)
    }

    /// Checks that every input file is still as it was read (its SHA-256):
    /// a program is made from one known version of its inputs. A file
    /// changed while it was planned refuses the run, named.
    pub fn check_unchanged(&self) -> Result<()> {
        let files = std::iter::once(("CAD", &self.cad_file))
            .chain(self.scan_files.iter().map(|f| ("scan", f)));
        for (kind, f) in files {
            let now = io::sha256_file(std::path::Path::new(&f.path)).map(|h| h.1);
            if now.as_ref().ok() != Some(&f.pin.sha256) {
                let now = match now {
                    Ok(h) => format!("sha256 {}… now", &h[..12]),
                    Err(e) => format!("now unreadable: {e}"),
                };
                return Err(Error::invalid(format!(
                    "the {kind} {} changed while it was being planned (sha256 {}… when read, {now}): nothing was written; plan again from the file as it is",
                    f.path,
                    &f.pin.sha256[..12]
                )));
            }
        }
        Ok(())
    }
}

/// Loads the job's files, converts units, puts every scan in the robot frame
/// and fits the burr plane to the picks.
pub fn run_inputs(job: &Job, progress: &Progress) -> Result<Inputs> {
    progress.report(Stage::Inputs, 0.0, "loading CAD");
    // Each file is pinned (hashed) as it is read.
    let cad_pin = io::pin(&job.cad.path)?;
    let cad = io::load_mesh(&job.cad.path, job.cad.units)?;
    let bbox = cad.data.aabb();
    job.tolerances.validate(bbox.as_ref()).map_err(|e| {
        Error::invalid(format!("tolerances vs CAD {}: {e}", job.cad.path.display()))
    })?;
    let robot_from_scan = job.robot_from_scan()?;
    let mut scan = PointCloud::default();
    let mut scan_files = Vec::new();
    for (k, s) in job.scans.iter().enumerate() {
        progress.check()?;
        progress.report(
            Stage::Inputs,
            0.2 + 0.7 * k as f64 / job.scans.len() as f64,
            &format!("loading scan {}", s.path.display()),
        );
        let scan_pin = io::pin(&s.path)?;
        // A scan too large to hold is streamed into a fine voxel grid.
        let mut l =
            match io::load_cloud_streamed(&s.path, s.units, io::STREAM_ABOVE_POINTS, progress)? {
                Some(l) => l,
                None => io::load_cloud(&s.path, s.units)?,
            };
        drop_far_points(&mut l);
        if let Some(m) = io::scale_mismatch(
            io::bulk_size(&cad.data.vertices),
            io::bulk_size(&l.data.points),
            l.units,
        ) {
            return Err(Error::invalid(format!("scan {}: {m}", s.path.display())));
        }
        if let Some(v) = s.viewpoint_mm {
            l.data.viewpoints = vec![(0, Point3::from(v))];
            l.data.views = None;
        }
        let t = robot_from_scan * iso_from_rows(&s.t_scan_from_view)?;
        // A matrix taken after re-orthonormalising is noted with its error.
        l.notes
            .extend(rotation_note("T_scan_from_view", &s.t_scan_from_view));
        if k == 0 {
            l.notes
                .extend(rotation_note("T_robot_from_scan", &job.t_robot_from_scan));
        }
        l.data.transform(&t);
        // View indices unique across files: a file's own views follow the
        // views of the files before it.
        let offset = scan
            .views
            .as_ref()
            .and_then(|v| v.iter().max())
            .map_or(0, |m| m + 1);
        if l.data.views.is_none() {
            l.data.views = Some(vec![0; l.data.len()]);
        }
        if let Some(vs) = l.data.views.as_mut() {
            vs.iter_mut().for_each(|v| *v += offset);
        }
        l.data.viewpoints.iter_mut().for_each(|(v, _)| *v += offset);
        scan_files.push(FileSummary::of(&l, l.data.len(), scan_pin));
        scan.append(&l.data);
    }
    let (burr_plane, rms) = picked_plane(job)?;
    let fixture = match &job.cell.fixture_mesh {
        Some(f) => {
            let pin = io::pin(f)?;
            let m = io::load_mesh(f, io::Units::Mm)
                .map_err(|e| Error::invalid(format!("[cell] fixture_mesh: {e}")))?;
            let summary = FileSummary::of(&m, m.data.vertices.len(), pin);
            Some((m.data, summary))
        }
        None => None,
    };
    progress.report(Stage::Inputs, 1.0, "inputs loaded");
    Ok(Inputs {
        cad_file: FileSummary::of(&cad, cad.data.vertices.len(), cad_pin),
        cad: cad.data,
        scan,
        scan_files,
        picks: job.picks(),
        burr_plane,
        burr_plane_rms_mm: rms,
        tolerances: job.tolerances.clone(),
        fixture,
    })
}

/// Leaves out the points far from the bulk of the scan (more than 10
/// times the bulk's size beyond it: a stray return at 1e30 would set every
/// scale after it), with a note naming how many and the farthest.
fn drop_far_points(l: &mut io::Loaded<PointCloud>) {
    let Some((lo, hi)) = io::bulk_box(&l.data.points) else {
        return;
    };
    let size = io::bulk_size(&l.data.points).max(1.0);
    let margin = 10.0 * size;
    let far = |p: &Point3| (0..3).any(|a| p[a] < lo[a] - margin || p[a] > hi[a] + margin);
    let keep: Vec<usize> = (0..l.data.len())
        .filter(|&i| !far(&l.data.points[i]))
        .collect();
    let n = l.data.len() - keep.len();
    if n == 0 {
        return;
    }
    let worst = l
        .data
        .points
        .iter()
        .filter(|p| far(p))
        .map(|p| p.coords.norm())
        .fold(0.0, f64::max);
    l.data = l.data.select(&keep);
    l.notes.push(format!(
        "{n} point(s) more than {margin:.0} mm beyond the bulk of the scan ({size:.0} mm across) left out as outliers (the farthest {worst:.3e} mm from the origin)"
    ));
}

/// The job's burr plane where it has 3 picks or more (an error where they
/// do not make a plane); none while fewer are picked.
pub fn picked_plane(job: &Job) -> Result<(Option<Plane>, f64)> {
    if job.burr_plane_points.len() < 3 {
        return Ok((None, f64::NAN));
    }
    let (p, rms) = job.burr_plane()?;
    Ok((Some(p), rms))
}
