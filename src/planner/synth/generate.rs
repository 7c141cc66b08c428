//! The generator: nominal, real part, flash, scan, truth and job of one
//! case, and writing it to a folder.

use super::shapes::{self, PartKind};
use crate::planner::core::error::{Error, Result};
use crate::planner::core::progress::{Progress, Task};
use crate::planner::core::rng::Rng;
use crate::planner::geometry::cloud::PointCloud;
use crate::planner::geometry::math::{iso_to_rows, kabsch, Iso3, Plane, Point3, Vec3};
use crate::planner::geometry::mesh::{Polyline, TriMesh};
use crate::planner::geometry::spatial::KdTree;
use crate::planner::io::{self, Units};
use crate::planner::model::job::{identity_rows, InputFile, Job, ScanInput};
use crate::planner::model::method::Method;
use crate::planner::model::params::Params;
use crate::planner::model::tolerance::{Dimension, ToleranceSpec};
use nalgebra::{Unit, UnitQuaternion};
use parry3d_f64::query::{Ray, RayCast};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// What to generate. Defaults are the paper's case.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SynthParams {
    pub part: PartKind,
    pub seed: u64,
    /// Target triangle edge of the CAD mesh, mm.
    pub edge_mm: f64,
    /// Largest dimensional error of the real part, % of each dimension
    /// (the spec's tolerances are ±3 %).
    pub deform_pct: f64,
    /// Amplitude of the smooth warp, mm (the spec's profile tolerance is 0.5).
    pub warp_mm: f64,
    /// Scanner noise sigma, mm.
    pub noise_mm: f64,
    /// Per-view stitching error: translation (mm) and rotation (degrees).
    pub stitch_mm: f64,
    pub stitch_deg: f64,
    /// Number of viewpoints (the last looks from nearly straight above).
    pub views: usize,
    /// Point spacing of the scan on the part, mm.
    pub scan_spacing_mm: f64,
    /// Share of the contour with tall flash (6 to 10.4 mm).
    pub tall_share: f64,
    pub flash_thickness_mm: f64,
    /// Generate flash at all (off: a clean part, for registration tests).
    pub flash: bool,
    /// Error of each clicked burr-plane point, mm (sigma).
    pub click_error_mm: f64,
    pub clicks: usize,
    /// Generate from this CAD file instead of the family (`part` then only
    /// names the case's defaults).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cad: Option<CadPart>,
    /// The scan as one stitched file, as most scanner software exports it:
    /// no view index, no viewpoints.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub merged: bool,
}

/// A CAD file to generate from: its units, where a mould would split it
/// (a point and the normal of the parting plane, in the file's frame, mm)
/// and, optionally, the drawing's tolerances (a tolerances TOML; without
/// it ±3 % on the bounding box's three dimensions and 0.5 mm profile).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CadPart {
    pub path: std::path::PathBuf,
    #[serde(default)]
    pub units: Units,
    pub plane_point_mm: [f64; 3],
    pub plane_normal: [f64; 3],
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tolerances: Option<std::path::PathBuf>,
}

impl Default for SynthParams {
    fn default() -> Self {
        SynthParams {
            part: PartKind::Cover,
            seed: 1,
            edge_mm: 1.5,
            deform_pct: 3.0,
            warp_mm: 0.2,
            noise_mm: 0.05,
            stitch_mm: 0.1,
            stitch_deg: 0.05,
            views: 5,
            scan_spacing_mm: 0.5,
            tall_share: 1.0 / 3.0,
            flash_thickness_mm: 2.0,
            flash: true,
            click_error_mm: 0.2,
            clicks: 5,
            cad: None,
            merged: false,
        }
    }
}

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

/// Smoothly varying flash reach along the contour, periodic in arc length.
fn flash_profile(s: &[f64], total: f64, p: &SynthParams, rng: &mut Rng) -> Vec<f64> {
    use std::f64::consts::TAU;
    let ph: Vec<f64> = (0..4).map(|_| rng.range(0.0, TAU)).collect();
    let s0 = rng.range(0.0, total);
    let tr = 12.0_f64.min(total * 0.05);
    let lt = (p.tall_share * total - tr).max(0.0);
    let smooth = |a: f64, b: f64, x: f64| {
        let t = ((x - a) / (b - a)).clamp(0.0, 1.0);
        t * t * (3.0 - 2.0 * t)
    };
    s.iter()
        .map(|&si| {
            let u = si / total;
            let low =
                1.3 + 0.6 * (TAU * 3.0 * u + ph[0]).sin() + 0.35 * (TAU * 7.0 * u + ph[1]).sin();
            let tall =
                8.2 + 1.4 * (TAU * 5.0 * u + ph[2]).sin() + 0.7 * (TAU * 11.0 * u + ph[3]).sin();
            let ds = (si - s0).rem_euclid(total);
            let win = if ds <= lt {
                1.0
            } else if ds <= lt + tr {
                1.0 - smooth(lt, lt + tr, ds)
            } else if ds >= total - tr {
                smooth(total - tr, total, ds)
            } else {
                0.0
            };
            low + (tall - low) * win
        })
        .collect()
}

/// Orders a closed contour counter-clockwise about `n` and gives each point
/// its outward in-plane normal (averaged over neighbouring segments).
fn orient_contour(mut pts: Vec<Point3>, n: &Vec3) -> (Vec<Point3>, Vec<Vec3>) {
    let m = pts.len();
    let c = pts.iter().fold(Vec3::zeros(), |a, p| a + p.coords) / m as f64;
    let area: f64 = (0..m)
        .map(|i| {
            (pts[i].coords - c)
                .cross(&(pts[(i + 1) % m].coords - c))
                .dot(n)
        })
        .sum();
    if area < 0.0 {
        pts.reverse();
    }
    let seg_n: Vec<Vec3> = (0..m)
        .map(|i| {
            let t = pts[(i + 1) % m] - pts[i];
            t.cross(n).try_normalize(1e-12).unwrap_or_else(Vec3::zeros)
        })
        .collect();
    let normals = (0..m)
        .map(|i| {
            let mut a = Vec3::zeros();
            for k in 0..4 {
                a += seg_n[(i + m - 1 - k) % m] + seg_n[(i + k) % m];
            }
            let a = a - n * n.dot(&a);
            a.try_normalize(1e-12).unwrap_or_else(|| seg_n[i])
        })
        .collect();
    (pts, normals)
}

/// Whether each contour point's burr height is ambiguous: walking out along
/// its normal (and along it turned 10° either way: a measured normal is
/// never exact) as far as its reach and 2 mm beyond, the ray meets the part
/// again or enters the fin of a contour point more than 3 mm away along the
/// contour (a notch, a concave corner: the flash there is another stretch's
/// and the height along this normal is not this point's).
fn ambiguous_heights(
    contour: &[Point3],
    normals: &[Vec3],
    reach: &[f64],
    s: &[f64],
    total: f64,
    n: &Vec3,
) -> Vec<bool> {
    let (u, v) = crate::planner::geometry::math::plane_basis(n);
    let to = |p: &Vec3| (p.dot(&u), p.dot(&v));
    let uv: Vec<(f64, f64)> = contour.iter().map(|p| to(&p.coords)).collect();
    let m = uv.len();
    let nn: Vec<(f64, f64)> = normals.iter().map(to).collect();
    // Each fin piece as a quad (inner, outer, next outer, next inner).
    let quads: Vec<[(f64, f64); 4]> = (0..m)
        .map(|i| {
            let j = (i + 1) % m;
            let at = |k: usize, r: f64| (uv[k].0 + nn[k].0 * r, uv[k].1 + nn[k].1 * r);
            [at(i, -0.5), at(i, reach[i]), at(j, reach[j]), at(j, -0.5)]
        })
        .collect();
    let cell = 2.0;
    let key = |p: (f64, f64)| ((p.0 / cell).floor() as i64, (p.1 / cell).floor() as i64);
    let mut hash: std::collections::HashMap<(i64, i64), Vec<usize>> = Default::default();
    for (qi, q) in quads.iter().enumerate() {
        let (lo, hi) = q.iter().fold(
            ((f64::MAX, f64::MAX), (f64::MIN, f64::MIN)),
            |(lo, hi), p| {
                (
                    (lo.0.min(p.0), lo.1.min(p.1)),
                    (hi.0.max(p.0), hi.1.max(p.1)),
                )
            },
        );
        let (k0, k1) = (key(lo), key(hi));
        for a in k0.0..=k1.0 {
            for b in k0.1..=k1.1 {
                hash.entry((a, b)).or_default().push(qi);
            }
        }
    }
    let inside = |q: &[(f64, f64); 4], p: (f64, f64)| {
        let mut c = false;
        for k in 0..4 {
            let (a, b) = (q[k], q[(k + 1) % 4]);
            if (a.1 > p.1) != (b.1 > p.1) && p.0 < a.0 + (p.1 - a.1) * (b.0 - a.0) / (b.1 - a.1) {
                c = !c;
            }
        }
        c
    };
    let arc = |i: usize, k: usize| {
        let d = (s[i] - s[k]).abs();
        d.min(total - d)
    };
    (0..m)
        .map(|i| {
            let o = uv[i];
            [-10f64, 0.0, 10.0].iter().any(|deg| {
                let (c, sn) = (deg.to_radians().cos(), deg.to_radians().sin());
                let d = (nn[i].0 * c - nn[i].1 * sn, nn[i].0 * sn + nn[i].1 * c);
                // The part again within the walk?
                let walk = reach[i] + 2.0;
                if ray_to_contour(&uv, o, d) < walk {
                    return true;
                }
                let steps = (walk / 0.1).ceil() as usize;
                (1..=steps).any(|j| {
                    let t = j as f64 * 0.1;
                    let p = (o.0 + d.0 * t, o.1 + d.1 * t);
                    hash.get(&key(p)).is_some_and(|l| {
                        l.iter().any(|&qi| {
                            arc(i, qi).min(arc(i, (qi + 1) % m)) > 3.0 && inside(&quads[qi], p)
                        })
                    })
                })
            })
        })
        .collect()
}

/// How far the ray from `o` along `d` runs before it meets the closed
/// polyline `uv` again (beyond 0.05 mm: not its own segment), or infinity.
fn ray_to_contour(uv: &[(f64, f64)], o: (f64, f64), d: (f64, f64)) -> f64 {
    let m = uv.len();
    let mut best = f64::INFINITY;
    for k in 0..m {
        let (a, b) = (uv[k], uv[(k + 1) % m]);
        let e = (b.0 - a.0, b.1 - a.1);
        let den = d.0 * e.1 - d.1 * e.0;
        if den.abs() < 1e-12 {
            continue;
        }
        let w = (a.0 - o.0, a.1 - o.1);
        let t = (w.0 * e.1 - w.1 * e.0) / den;
        let sk = (w.0 * d.1 - w.1 * d.0) / den;
        if t > 0.05 && (0.0..=1.0).contains(&sk) {
            best = best.min(t);
        }
    }
    best
}

/// Limits each point's flash reach to the free distance along its outward
/// normal: the flash fills the parting gap only as far as the part's own
/// wall across a notch or concave corner (the mould is closed there). The
/// limit tapers at 45° along the contour (a reach never exceeds a
/// neighbour's by more than the distance between them), so the fin narrows
/// into a corner instead of stepping.
fn limit_to_free_distance(contour: &[Point3], normals: &[Vec3], reach: &mut [f64], n: &Vec3) {
    let (u, v) = crate::planner::geometry::math::plane_basis(n);
    let to = |p: &Vec3| (p.dot(&u), p.dot(&v));
    let uv: Vec<(f64, f64)> = contour.iter().map(|p| to(&p.coords)).collect();
    let m = uv.len();
    let mut limit: Vec<f64> = uv
        .iter()
        .zip(normals)
        .map(|(o, nn)| ray_to_contour(&uv, *o, to(nn)))
        .collect();
    if m > 1 {
        let step = |i: usize, j: usize| (contour[i] - contour[j]).norm();
        // Forward and backward round the closed contour, twice for the wrap.
        for _ in 0..2 {
            for i in 0..m {
                let p = (i + m - 1) % m;
                limit[i] = limit[i].min(limit[p] + step(i, p));
            }
            for i in (0..m).rev() {
                let q = (i + 1) % m;
                limit[i] = limit[i].min(limit[q] + step(i, q));
            }
        }
    }
    for (r, l) in reach.iter_mut().zip(&limit) {
        *r = r.min(*l);
    }
}

/// A closed fin along the contour: from just inside the wall out to the
/// flash reach, `thickness` across the plane.
fn flash_mesh(
    contour: &[Point3],
    normals: &[Vec3],
    reach: &[f64],
    plane_n: &Vec3,
    thickness: f64,
) -> TriMesh {
    let m = contour.len();
    let half = plane_n * (0.5 * thickness);
    let mut v = Vec::with_capacity(4 * m);
    for i in 0..m {
        let inner = contour[i] - normals[i] * 0.5;
        let outer = contour[i] + normals[i] * reach[i];
        v.extend_from_slice(&[inner + half, outer + half, outer - half, inner - half]);
    }
    let mut t = Vec::with_capacity(8 * m);
    for i in 0..m {
        let (a, b) = ((4 * i) as u32, (4 * ((i + 1) % m)) as u32);
        for k in 0..4u32 {
            let k1 = (k + 1) % 4;
            t.push([a + k, b + k, b + k1]);
            t.push([a + k, b + k1, a + k1]);
        }
    }
    TriMesh::new(v, t)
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
fn cell_pose(rng: &mut Rng) -> Iso3 {
    Iso3::from_parts(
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
    )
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
    let t_robot_from_part = cell_pose(&mut rng);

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

/// Ray-casts each view against the real part and its flash: views from
/// 50-62° above the parting plane all round its normal `up`, the last
/// from nearly straight above.
#[allow(clippy::type_complexity)]
fn scan(
    real: &TriMesh,
    flash: &TriMesh,
    bb: &crate::planner::geometry::math::Aabb,
    up: &Vec3,
    p: &SynthParams,
    t_robot_from_part: &Iso3,
    progress: &Progress,
) -> Result<(PointCloud, Vec<usize>, Vec<Iso3>)> {
    let part_q = real.to_parry()?;
    let flash_q = flash.to_parry()?;
    let center = bb.center();
    let radius = 0.5 * bb.diagonal() + 12.0;
    let dist = 450.0;
    let step = p.scan_spacing_mm / dist;
    let half_angle = (radius / dist).asin();
    let npx = (half_angle / step).ceil() as i64;
    let mut cloud = PointCloud {
        views: Some(Vec::new()),
        ..Default::default()
    };
    let mut flash_idx = Vec::new();
    let mut stitch = Vec::new();
    let mut rng = Rng::substream(p.seed, 0x5CA7);
    let az0 = rng.range(0.0, std::f64::consts::TAU);
    // The orbit's in-plane axes: x and y about z, as the families have.
    let (e1, e2) = if *up == Vec3::z() {
        (Vec3::x(), Vec3::y())
    } else {
        crate::planner::geometry::math::plane_basis(up)
    };
    for view in 0..p.views {
        progress.check()?;
        progress.report(
            Task::Synth,
            0.2 + 0.75 * view as f64 / p.views as f64,
            &format!("scanning view {} of {}", view + 1, p.views),
        );
        let top = view + 1 == p.views && p.views > 1;
        let (el, az) = if top {
            (85f64.to_radians(), az0)
        } else {
            let n = (p.views - usize::from(p.views > 1)).max(1);
            (
                rng.range(50.0, 62.0).to_radians(),
                az0 + std::f64::consts::TAU * view as f64 / n as f64 + rng.range(-0.15, 0.15),
            )
        };
        let cam = center
            + (e1 * (el.cos() * az.cos()) + e2 * (el.cos() * az.sin()) + up * el.sin()) * dist;
        let f = (center - cam).normalize();
        let r = f.cross(up).try_normalize(1e-9).unwrap_or_else(Vec3::x);
        let u = r.cross(&f);
        let rows: Vec<Vec<(Point3, bool)>> = (-npx..=npx)
            .into_par_iter()
            .map(|i| {
                let mut out = Vec::new();
                let mut nrng = Rng::substream(p.seed ^ ((view as u64) << 40), (i + npx) as u64);
                for j in -npx..=npx {
                    let dir = (f + r * (i as f64 * step) + u * (j as f64 * step)).normalize();
                    let ray = Ray::new(cam, dir);
                    let hp = part_q.cast_local_ray_and_get_normal(&ray, 2.0 * dist, true);
                    let hf = if p.flash {
                        flash_q.cast_local_ray_and_get_normal(&ray, 2.0 * dist, true)
                    } else {
                        None
                    };
                    let (hit, is_flash) = match (hp, hf) {
                        (Some(a), Some(b)) if b.time_of_impact < a.time_of_impact => (b, true),
                        (Some(a), _) => (a, false),
                        (None, Some(b)) => (b, true),
                        (None, None) => continue,
                    };
                    // Grazing surfaces (beyond 80 degrees) return nothing.
                    if hit.normal.dot(&dir).abs() < 0.17 {
                        continue;
                    }
                    let noise = Vec3::new(nrng.normal(), nrng.normal(), nrng.normal()) * p.noise_mm;
                    out.push((cam + dir * hit.time_of_impact + noise, is_flash));
                }
                out
            })
            .collect();
        // Stitching error of this view, about the part's centre in the robot frame.
        let axis = Unit::new_normalize(Vec3::new(rng.normal(), rng.normal(), rng.normal()));
        let rot = UnitQuaternion::from_axis_angle(&axis, p.stitch_deg.to_radians());
        let tdir = Vec3::new(rng.normal(), rng.normal(), rng.normal()).normalize();
        let c_robot = t_robot_from_part * center;
        let err = Iso3::from_parts(
            (c_robot.coords - rot * c_robot.coords + tdir * p.stitch_mm).into(),
            rot,
        );
        let t = err * t_robot_from_part;
        cloud.viewpoints.push((view as u32, t * cam));
        for (q, fl) in rows.into_iter().flatten() {
            if fl {
                flash_idx.push(cloud.points.len());
            }
            cloud.points.push(t * q);
            if let Some(v) = cloud.views.as_mut() {
                v.push(view as u32);
            }
        }
        stitch.push(err);
    }
    Ok((cloud, flash_idx, stitch))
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
