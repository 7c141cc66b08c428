//! The generator: nominal, real part, flash, scan, truth and job of one
//! case, and writing it to a folder.

use super::flash::{
    ambiguous_heights, flash_mesh, flash_profile, limit_to_free_distance, orient_contour,
};
use super::scanner::scan;
use super::shapes;

use super::params::SynthParams;
use crate::planner::core::error::{Error, Result};
use crate::planner::core::progress::{Progress, Task};
use crate::planner::core::rng::Rng;
use crate::planner::geometry::cloud::PointCloud;
use crate::planner::geometry::math::{iso_to_rows, kabsch, Aabb, Iso3, Plane, Point3, Vec3};
use crate::planner::geometry::mesh::{Polyline, TriMesh};
use crate::planner::geometry::spatial::KdTree;
use crate::planner::io::{self, Units};
use crate::planner::model::job::{identity_rows, InputFile, Job, ScanInput};
use crate::planner::model::method::Method;
use crate::planner::model::params::Params;
use crate::planner::model::tolerance::{Dimension, ToleranceSpec};
use nalgebra::{Translation3, UnitQuaternion};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Ground truth of a generated case. Frames: `part` is the nominal CAD's
/// frame (cad.ply); `robot` is the robot base frame the scan is given in.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GroundTruth {
    pub frames: String,
    pub params: SynthParams,
    /// True pose of the part in the robot frame (row-major 4x4, mm).
    #[serde(rename = "T_robot_from_part")]
    pub t_robot_from_part: [[f64; 4]; 4],
    /// The burr growth (parting) plane of the real part: normal and a point.
    pub burr_plane_normal_part: [f64; 3],
    pub burr_plane_point_part: [f64; 3],
    pub burr_plane_normal_robot: [f64; 3],
    pub burr_plane_point_robot: [f64; 3],
    /// True contact contour (burr plane ∩ real part without flash), closed,
    /// counter-clockwise about the plane normal, 0.5 mm spacing.
    pub contour_part: Vec<[f64; 3]>,
    pub contour_robot: Vec<[f64; 3]>,
    /// Outward in-plane normal of the wall at each contour point (part frame).
    pub contour_normal_part: Vec<[f64; 3]>,
    /// How far the flash reaches outward from each contour point, in the
    /// plane, mm: the reach of the fin grown at that point.
    pub burr_height_mm: Vec<f64>,
    /// Where the fins of other stretches of the contour overlap this point's
    /// normal (a notch, a concave corner): walking out along the normal (or
    /// along it turned 10° either way) to the reach and 2 mm beyond, the ray
    /// meets the part again or enters the fin of a point more than 3 mm
    /// away along the contour. There the burr height along the normal is not
    /// the point's own fin's, and evaluations leave the point out.
    pub burr_height_ambiguous: Vec<bool>,
    /// Indices of the scan points that lie on flash (sorted).
    pub flash_point_indices: Vec<usize>,
    pub scan_points: usize,
    /// Per-view stitching error applied (row-major 4x4, robot frame).
    pub view_stitch_error: Vec<[[f64; 4]; 4]>,
    /// True displacement of each nominal vertex (cad.ply order), part frame,
    /// mm: real vertex = nominal vertex + displacement.
    pub displacement_mm: Vec<[f64; 3]>,
    /// Relative shrinkage applied along x, y, z before centring, %.
    pub scale_error_pct: [f64; 3],
    /// Largest distance of a true displacement outside the spec's admissible
    /// set, mm (0 when the real part is within tolerance).
    pub max_excess_over_spec_mm: f64,
}

/// A generated case, in memory.
pub struct SynthCase {
    pub nominal: TriMesh,
    pub spec: ToleranceSpec,
    pub real: TriMesh,
    pub flash: TriMesh,
    /// Robot frame.
    pub scan: PointCloud,
    pub truth: GroundTruth,
    pub job: Job,
}

fn p3(p: &Point3) -> [f64; 3] {
    [p.x, p.y, p.z]
}
fn v3(v: &Vec3) -> [f64; 3] {
    [v.x, v.y, v.z]
}

/// The spec of a generated part: length, width and height at ±3 % with the
/// part's end faces as datums, and a 0.5 mm profile tolerance.
pub fn part_spec(nominal: &TriMesh) -> Result<ToleranceSpec> {
    let b = nominal
        .aabb()
        .ok_or_else(|| Error::invalid("empty nominal mesh"))?;
    let dim = |name: &str, axis: usize, levels: usize| {
        let (lo, hi) = (b.min[axis], b.max[axis]);
        let w = hi - lo;
        let mut dir = [0.0; 3];
        dir[axis] = 1.0;
        Dimension {
            name: name.into(),
            direction: dir,
            extent_mm: [lo, hi],
            nominal_mm: w,
            lower_mm: -0.03 * w,
            upper_mm: 0.03 * w,
            levels,
        }
    };
    let spec = ToleranceSpec {
        dimensions: vec![dim("length", 0, 5), dim("width", 1, 5), dim("height", 2, 3)],
        profile_mm: 0.5,
    };
    spec.validate(Some(&b))?;
    Ok(spec)
}

/// The real part's deformation model: shrinkage `e` per axis about the
/// centre, varying linearly with height by `taper` (parts shrink more where
/// they are thicker), plus a smooth bow and twist of amplitude `warp`.
struct Deformation {
    center: Point3,
    half: Vec3,
    e: Vec3,
    taper: f64,
    warp: f64,
    phase: f64,
}

impl Deformation {
    fn displacement(&self, p: &Point3) -> Vec3 {
        let q = p - self.center;
        let n = Vec3::new(q.x / self.half.x, q.y / self.half.y, q.z / self.half.z);
        let k = 1.0 + self.taper * 0.5 * n.z;
        let lin = Vec3::new(self.e.x * k * q.x, self.e.y * k * q.y, self.e.z * q.z);
        let w = self.warp;
        let bow = w * (1.0 - n.x * n.x) * (0.6 + 0.4 * (self.phase + n.y).sin());
        let twist = 0.5 * w * n.x * n.y;
        let sweep = 0.3 * w * n.y * n.y;
        lin + Vec3::new(sweep, 0.2 * w * n.x * n.x, bow + twist)
    }
}

/// Per-vertex area weights (a third of each adjacent triangle's area).
fn vertex_areas(m: &TriMesh) -> Vec<f64> {
    let mut a = vec![0.0; m.vertices.len()];
    for t in &m.triangles {
        let [p, q, r] = [
            m.vertices[t[0] as usize],
            m.vertices[t[1] as usize],
            m.vertices[t[2] as usize],
        ];
        let area = 0.5 * (q - p).cross(&(r - p)).norm();
        for &v in t {
            a[v as usize] += area / 3.0;
        }
    }
    a
}

/// Refuses parameters the generator cannot honour.
fn check_params(p: &SynthParams) -> Result<()> {
    if !(p.edge_mm > 0.1
        && p.scan_spacing_mm > 0.05
        && p.views >= 1
        && p.noise_mm >= 0.0
        && p.stitch_mm >= 0.0
        && p.stitch_deg >= 0.0)
    {
        return Err(Error::invalid("synth: edge_mm > 0.1, scan_spacing_mm > 0.05, views >= 1 and non-negative noise/stitch are required"));
    }
    if !(0.0..=1.0).contains(&p.tall_share) || p.clicks < 3 {
        return Err(Error::invalid(
            "synth: tall_share must be in [0, 1] and clicks >= 3",
        ));
    }
    Ok(())
}

/// The real part: the nominal deformed and centred.
struct RealPart {
    def: Deformation,
    /// Removes the deformation's rigid best fit (applied after it).
    unfit: Iso3,
    mesh: TriMesh,
    /// Real minus nominal, per vertex.
    displacement: Vec<Vec3>,
    max_excess: f64,
}

impl RealPart {
    /// Where a nominal point lies on the real part.
    fn of(&self, q: &Point3) -> Point3 {
        self.unfit * (q + self.def.displacement(q))
    }
}

/// Deforms the nominal by a random scale error, taper and warp, then
/// centres it: removes the area-weighted rigid best fit of the deformed part
/// to the nominal. When the requested error is within the spec's ±3 %,
/// shrinks the deformation until every point is admissible (centring can
/// push a few far corners just outside).
fn real_part(
    nominal: &TriMesh,
    spec: &ToleranceSpec,
    bb: &crate::planner::geometry::math::Aabb,
    p: &SynthParams,
    rng: &mut Rng,
) -> Result<RealPart> {
    let dmax = p.deform_pct / 100.0;
    let sign = |r: &mut Rng| if r.uniform() < 0.5 { -1.0 } else { 1.0 };
    let e = Vec3::new(
        sign(rng) * dmax * rng.range(0.55, 0.85),
        sign(rng) * dmax * rng.range(0.55, 0.85),
        dmax * rng.range(-0.8, 0.8),
    );
    let taper = rng.range(-0.25, 0.25);
    let phase = rng.range(0.0, std::f64::consts::TAU);
    let w = vertex_areas(nominal);
    let mut gain = 1.0;
    loop {
        let def = Deformation {
            center: bb.center(),
            half: bb.extent() * 0.5,
            e: e * gain,
            taper,
            warp: p.warp_mm * gain,
            phase,
        };
        let deformed: Vec<Point3> = nominal
            .vertices
            .iter()
            .map(|v| v + def.displacement(v))
            .collect();
        let unfit = kabsch(&nominal.vertices, &deformed, Some(&w))?.inverse();
        let mesh = TriMesh::new(
            deformed.iter().map(|q| unfit * q).collect(),
            nominal.triangles.clone(),
        );
        let displacement: Vec<Vec3> = mesh
            .vertices
            .iter()
            .zip(&nominal.vertices)
            .map(|(r, n)| r - n)
            .collect();
        let max_excess = nominal
            .vertices
            .iter()
            .zip(&displacement)
            .map(|(v, d)| spec.admissible(v).excess(d))
            .fold(0.0, f64::max);
        if max_excess <= 0.0 || p.deform_pct > 3.0 || gain < 0.3 {
            return Ok(RealPart {
                def,
                unfit,
                mesh,
                displacement,
                max_excess,
            });
        }
        gain *= 0.95;
    }
}

/// The real parting line: plane, resampled outer loop, its outward
/// normals, arc length of each point and the loop's length.
struct Parting {
    plane: Plane,
    contour: Vec<Point3>,
    normals: Vec<Vec3>,
    s: Vec<f64>,
    length: f64,
}

/// The burr plane: least squares through the nominal parting line as the
/// deformation moved it; its outer closed section of the real part.
fn parting(nominal: &TriMesh, nominal_plane: &Plane, real: &RealPart) -> Result<Parting> {
    let moved: Vec<Point3> = nominal
        .section(nominal_plane)
        .iter()
        .flat_map(|l| l.points.iter().map(|q| real.of(q)))
        .collect();
    if moved.len() < 3 {
        return Err(Error::invalid(
            "the parting plane does not cut the CAD: give a point inside the part and the mould's opening direction",
        ));
    }
    let (mut plane, _) = Plane::fit(&moved)?;
    if plane.normal.dot(&nominal_plane.normal) < 0.0 {
        plane = plane.flipped();
    }
    // The parting line: the real part cut by the plane, where that cut is
    // the nominal parting line carried by the deformation. Where it is not
    // (a face parallel to the plane within the deformation's bow of it
    // crosses the plane, and the cut chords across the part), the carried
    // line itself, projected onto the plane.
    let carried = nominal
        .section(nominal_plane)
        .into_iter()
        .filter(|s| s.closed)
        .max_by(|a, b| a.length().total_cmp(&b.length()))
        .map(|l| {
            Polyline {
                points: l
                    .points
                    .iter()
                    .map(|q| plane.project(&real.of(q)))
                    .collect(),
                closed: true,
            }
            .resample(0.5)
        })
        .ok_or_else(|| Error::invalid("the parting plane does not cut the CAD in a closed loop"))?;
    let cut = real
        .mesh
        .section(&plane)
        .into_iter()
        .filter(|s| s.closed)
        .max_by(|a, b| a.length().total_cmp(&b.length()))
        .map(|l| l.resample(0.5));
    let follows = |cut: &Polyline| {
        let tree = KdTree::new(&cut.points);
        let off = |a: &[Point3], t: &KdTree| {
            a.iter()
                .map(|p| t.nearest(p).map_or(f64::INFINITY, |nb| nb.dist))
                .fold(0.0, f64::max)
        };
        let back = KdTree::new(&carried.points);
        off(&carried.points, &tree).max(off(&cut.points, &back)) <= 1.0
    };
    let resampled = match cut {
        Some(c) if follows(&c) => c,
        _ => carried,
    };
    let (contour, normals) = orient_contour(resampled.points, &plane.normal.into_inner());
    let m = contour.len();
    let mut s = Vec::with_capacity(m);
    let mut length = 0.0;
    for i in 0..m {
        s.push(length);
        length += (contour[(i + 1) % m] - contour[i]).norm();
    }
    Ok(Parting {
        plane,
        contour,
        normals,
        s,
        length,
    })
}

/// Pose in the robot cell: on a table in front of the robot, any yaw, a
/// slight tilt from the fixture.
fn cell_pose(bb: &Aabb, rng: &mut Rng) -> Iso3 {
    // The part's box centre, not its CAD origin, goes to the work spot: a
    // CAD drawn far from its origin (42400, 6 m) is still put on the table.
    let centre = Translation3::from(-nalgebra::center(&bb.min, &bb.max).coords);
    let cell = Iso3::from_parts(
        Vec3::new(
            rng.range(650.0, 850.0),
            rng.range(-150.0, 150.0),
            rng.range(100.0, 250.0),
        )
        .into(),
        UnitQuaternion::from_euler_angles(
            rng.range(-0.03, 0.03),
            rng.range(-0.03, 0.03),
            rng.range(-std::f64::consts::PI, std::f64::consts::PI),
        ),
    );
    cell * centre
}

/// Clicks on the real parting line, evenly spaced from a random start,
/// robot frame.
fn clicks(
    contour: &[Point3],
    t_robot_from_part: &Iso3,
    p: &SynthParams,
    rng: &mut Rng,
) -> Vec<[f64; 3]> {
    let m = contour.len();
    let start = rng.below(m);
    (0..p.clicks)
        .map(|k| {
            let i = (start + k * m / p.clicks) % m;
            let q = t_robot_from_part * contour[i];
            let e = Vec3::new(rng.normal(), rng.normal(), rng.normal()) * p.click_error_mm;
            p3(&(q + e))
        })
        .collect()
}

/// The job a user would write for the case: the files, the picks, the spec,
/// every parameter at its default.
fn case_job(p: &SynthParams, picks: Vec<[f64; 3]>, spec: &ToleranceSpec) -> Job {
    Job {
        seed: p.seed,
        method: Method::Tcnicp,
        t_robot_from_scan: identity_rows(),
        burr_plane_points: picks,
        cad: InputFile {
            path: "cad.ply".into(),
            units: Units::Mm,
        },
        scans: vec![ScanInput {
            path: "scan.ply".into(),
            units: Units::Mm,
            t_scan_from_view: identity_rows(),
            viewpoint_mm: None,
        }],
        tolerances: spec.clone(),
        robot: Default::default(),
        cell: Default::default(),
        params: Params::default(),
    }
}

/// Generates a case in memory.
pub fn generate(p: &SynthParams, progress: &Progress) -> Result<SynthCase> {
    check_params(p)?;
    // One stream per part family, so cover and flange of one seed differ.
    let mut rng = Rng::substream(p.seed, p.part as u64 + 1);
    progress.report(Task::Synth, 0.0, "building the nominal CAD");
    let (nominal, nominal_plane, spec) = nominal_part(p)?;
    let bb = nominal.aabb().ok_or_else(|| Error::invalid("empty mesh"))?;
    let real = real_part(&nominal, &spec, &bb, p, &mut rng)?;
    progress.check()?;

    progress.report(Task::Synth, 0.15, "parting contour and flash");
    let Parting {
        plane,
        contour,
        normals,
        s,
        length,
    } = parting(&nominal, &nominal_plane, &real)?;
    let pn = plane.normal.into_inner();
    let mut reach = flash_profile(&s, length, p, &mut rng);
    limit_to_free_distance(&contour, &normals, &mut reach, &pn);
    let flash = flash_mesh(&contour, &normals, &reach, &pn, p.flash_thickness_mm);
    let t_robot_from_part = cell_pose(&bb, &mut rng);

    progress.check()?;
    let up = nominal_plane.normal.into_inner();
    let (mut scan, flash_idx, stitch) = scan(
        &real.mesh,
        &flash,
        &bb,
        &up,
        p,
        &t_robot_from_part,
        progress,
    )?;
    if scan.is_empty() {
        return Err(Error::invalid("synthetic scan saw no points"));
    }
    if p.merged {
        scan.views = None;
        scan.viewpoints.clear();
    }
    let picks = clicks(&contour, &t_robot_from_part, p, &mut rng);

    let e = real.def.e;
    let truth = GroundTruth {
        frames: "part = nominal CAD frame (cad.ply, mm); robot = robot base frame, in which scan.ply is given (mm); T_robot_from_part maps part to robot. Displacements are centred: their area-weighted rigid best fit is the identity.".into(),
        params: p.clone(),
        t_robot_from_part: iso_to_rows(&t_robot_from_part),
        burr_plane_normal_part: v3(&pn),
        burr_plane_point_part: p3(&plane.project(&contour[0])),
        burr_plane_normal_robot: v3(&(t_robot_from_part.rotation * pn)),
        burr_plane_point_robot: p3(&(t_robot_from_part * plane.project(&contour[0]))),
        contour_part: contour.iter().map(p3).collect(),
        contour_robot: contour.iter().map(|c| p3(&(t_robot_from_part * c))).collect(),
        contour_normal_part: normals.iter().map(v3).collect(),
        burr_height_ambiguous: ambiguous_heights(&contour, &normals, &reach, &s, length, &pn),
        burr_height_mm: reach,
        flash_point_indices: flash_idx,
        scan_points: scan.len(),
        view_stitch_error: stitch.iter().map(iso_to_rows).collect(),
        displacement_mm: real.displacement.iter().map(v3).collect(),
        scale_error_pct: [e.x * 100.0, e.y * 100.0, e.z * 100.0],
        max_excess_over_spec_mm: real.max_excess,
    };
    let job = case_job(p, picks, &spec);
    progress.report(Task::Synth, 1.0, "done");
    Ok(SynthCase {
        nominal,
        spec,
        real: real.mesh,
        flash,
        scan,
        truth,
        job,
    })
}

/// Most triangles a CAD file's nominal is refined to.
const REFINE_BUDGET: usize = 300_000;

/// The nominal CAD, its parting plane and tolerances: the family's shape,
/// or the CAD file with its long triangles split to `edge_mm` (at least a
/// 40th of its diagonal; doubled until it fits [`REFINE_BUDGET`]) so the
/// deformation can bend its faces: the deformation is smooth (a bow of
/// 0.2 mm over the part), so within a triangle of a 40th of the diagonal
/// the linear interpolation errs by under 0.01 mm.
fn nominal_part(p: &SynthParams) -> Result<(TriMesh, Plane, ToleranceSpec)> {
    let Some(c) = &p.cad else {
        let shape = shapes::shape(p.part);
        let nominal = shapes::build_mesh(&shape, p.edge_mm)?;
        let plane = Plane::from_point_normal(&Point3::new(0.0, 0.0, shape.parting_z), &Vec3::z())?;
        let spec = part_spec(&nominal)?;
        return Ok((nominal, plane, spec));
    };
    let mut mesh = io::load_mesh(&c.path, c.units)?.data;
    mesh.weld();
    mesh.validate()?;
    let diag = mesh.aabb().map_or(1.0, |b| b.diagonal());
    // CAD exports fan long slivers: where splitting them to the edge would
    // pass the budget, the edge doubles.
    let mut edge = p.edge_mm.max(diag / 40.0);
    mesh = loop {
        let mut m = mesh.clone();
        match m.refine_edges(edge, REFINE_BUDGET) {
            Ok(()) => break m,
            Err(_) if edge < diag / 8.0 => edge *= 2.0,
            Err(e) => return Err(Error::invalid(format!("{}: {e}", c.path.display()))),
        }
    };
    let normal = Vec3::from(c.plane_normal);
    let plane = Plane::from_point_normal(&Point3::from(c.plane_point_mm), &normal)
        .map_err(|e| Error::invalid(format!("{}: the parting plane: {e}", c.path.display())))?;
    let spec = match &c.tolerances {
        Some(t) => ToleranceSpec::load(t, mesh.aabb().as_ref())?,
        None => part_spec(&mesh)?,
    };
    Ok((mesh, plane, spec))
}

/// Writes a case: cad.ply (+ cad.stl), tolerances.toml, real.ply, flash.ply,
/// scan.ply, ground_truth.json and `<name>.deburr.toml`.
pub fn write_case(case: &SynthCase, dir: &Path, name: &str) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    io::write_mesh_ply(&dir.join("cad.ply"), &case.nominal)?;
    io::write_mesh_stl(&dir.join("cad.stl"), &case.nominal)?;
    io::write_mesh_ply(&dir.join("real.ply"), &case.real)?;
    io::write_mesh_ply(&dir.join("flash.ply"), &case.flash)?;
    io::write_cloud_ply(&dir.join("scan.ply"), &case.scan)?;
    let spec = toml::to_string(&case.spec).map_err(|e| Error::invalid(e.to_string()))?;
    io::write_atomic(&dir.join("tolerances.toml"), |w| {
        w.write_all(spec.as_bytes())
    })?;
    let gt = serde_json::to_string(&case.truth).map_err(|e| Error::invalid(e.to_string()))?;
    io::write_atomic(&dir.join("ground_truth.json"), |w| {
        w.write_all(gt.as_bytes())
    })?;
    case.job.save(&dir.join(format!("{name}.deburr.toml")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_part_drawn_far_from_its_origin_is_put_on_the_table() {
        // 42400-IDGH's box: 3.1-3.4 m, 2.1-2.3 m, 5.6-5.8 m from the CAD's
        // origin. Its centre lands where a part drawn about its origin does.
        let far = Aabb {
            min: Point3::new(3108.4, 2051.9, 5601.8),
            max: Point3::new(3414.8, 2342.8, 5751.3),
        };
        for seed in 0..20 {
            let t = cell_pose(&far, &mut Rng::new(seed));
            let c = t * nalgebra::center(&far.min, &far.max);
            assert!((640.0..860.0).contains(&c.x), "{c:?}");
            assert!(c.y.abs() < 160.0 && (90.0..260.0).contains(&c.z), "{c:?}");
        }
    }
}
