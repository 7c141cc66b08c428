//! The path stage (Zhou 2025 §2.1.3): the contact contour where the burr
//! growth plane cuts the adapted CAD, the tool centre point path of a
//! cylindrical rotary file along it, smoothed, with orientations.
//!
//! 1. **Contour.** The plane (part frame, fitted to the picks and the scan,
//!    turned parallel to the flash's flat faces) cuts the *nominal* CAD
//!    (Zhou 2025 §2.1.3), chained into loops ([`TriMesh::section_chains`]).
//!    Cutting the adapted mesh instead lets the deformation change the
//!    section's topology: where a face parallel to the plane lies within the
//!    displacement of it, the adapted face crosses the plane and the section
//!    chords across the part (issue 22). The loop of largest area is the
//!    deburring path; the others (holes) are listed. A plane that contains
//!    CAD faces (a flange face, a rim) is cut just above and just below them
//!    and the larger outer loop kept: the outer boundary of the coplanar
//!    region. The loop runs counter-clockwise about the plane normal and
//!    starts at its point nearest the first burr-plane pick (so an edit of
//!    a later stage's parameter, which may turn the plane slightly, keeps
//!    target 0 in place: plans compare target for target; reorder the picks
//!    to start elsewhere); it is resampled at `spacing_mm` from there.
//! 2. **Adaptation.** Each nominal contour point `x` slides along its wall
//!    (across the section, in the wall's tangent plane) to the point `x*`
//!    whose image `x* + V(x*)` lies on the plane (two Newton steps, at most
//!    `3 mm`; on a vertical wall `x* = x - V_a`), and the contact point is
//!    `x' = x* + V(x*)`, projected onto the plane. That is the adapted mesh's
//!    section point on the same wall, without its topology. Its normal is
//!    the wall's nominal normal carried by the field's gradient,
//!    `n' ∝ (I + J)^-T n`, projected into the plane, normalised and averaged
//!    over ±1 mm of contour (the CAD's facets would otherwise make it jump).
//! 3. **Tool.** The file's axis is the plane normal (the tool comes from the
//!    side the normal points to: robot +Z); the tool centre point (the tip)
//!    is `x_c = x' + r n' + (offset - h/2) a`, so the contact band of height
//!    `h` is centred `offset` above the plane. The TCP path is smoothed by a
//!    cubic smoothing spline (periodic for a closed loop) as far as
//!    `smoothing_max_dev_mm` allows. The tool frame has z along `-a` (into
//!    the part's side) and a fixed x in the plane: the rotation about the
//!    tool axis is constant along the path, and so is the orientation.

use crate::planner::algorithms::nicp::Field;
use crate::planner::algorithms::offset::{self, P2};
use crate::planner::algorithms::wall::{self, WallRefinement};
use crate::planner::core::error::{Error, Result};
use crate::planner::core::progress::{Progress, Stage};
use crate::planner::geometry::math::{plane_basis, Iso3, Plane, Point3, Vec3};
use crate::planner::geometry::mesh::{SectionChain, TriMesh};
use crate::planner::model::method::Method;
use crate::planner::model::params::PathParams;
use crate::planner::stages::deform::DeformOutput;
use crate::planner::stages::inputs::Inputs;
use crate::planner::stages::segment::SegmentOutput;
use nalgebra::{Matrix3, Rotation3, UnitQuaternion};
use serde::Serialize;

/// A closed or open section loop, in the plane (part frame).
#[derive(Debug, Clone, Serialize)]
pub struct SectionLoop {
    pub closed: bool,
    pub length_mm: f64,
    /// Enclosed area about the plane normal, mm² (0 when open).
    pub area_mm2: f64,
    #[serde(skip)]
    pub points: Vec<Point3>,
}

/// How the TCP smoothing went.
#[derive(Debug, Clone, Serialize)]
pub struct SmoothingReport {
    pub lambda: f64,
    pub max_dev_mm: f64,
    pub rms_dev_mm: f64,
}

/// A stretch of the contour the tool cannot reach: a notch or concave
/// corner tighter than the file, which the TCP path bridges.
#[derive(Debug, Clone, Serialize)]
pub struct UnreachableSpan {
    /// Arc length along the contact contour where it starts and ends, mm.
    pub from_s_mm: f64,
    pub to_s_mm: f64,
    /// Contour length the tool does not touch, mm.
    pub length_mm: f64,
    /// Distance between the two wall points the tool touches as it
    /// bridges the span, mm.
    pub width_mm: f64,
    /// How far the deepest contour point of the span lies from the tool's
    /// reach: flash and wall up to this deep stay, mm.
    pub uncut_depth_mm: f64,
    /// Targets of the raw offset taken out.
    pub targets_removed: usize,
}

/// The path stage's output. Everything in the part frame unless named.
pub struct PathOutput {
    pub params: PathParams,
    pub method: Method,
    /// The burr plane, its normal toward the tool.
    pub plane: Plane,
    /// The located part: part frame -> robot frame.
    pub t_robot_from_part: Iso3,
    pub closed: bool,
    /// Arc length of each point along the contact contour, mm.
    pub s_mm: Vec<f64>,
    /// The nominal contour point each contact point came from, and its
    /// nominal outward wall normal.
    pub nominal: Vec<Point3>,
    pub nominal_normal: Vec<Vec3>,
    /// The adapted contact points `x'` (on the plane) and outward in-plane
    /// normals `n'`.
    pub contact: Vec<Point3>,
    pub normal: Vec<Vec3>,
    /// `V(x)` at each nominal contour point.
    pub displacement: Vec<Vec3>,
    /// Tool centre points before and after smoothing.
    pub tcp_raw: Vec<Point3>,
    pub tcp: Vec<Point3>,
    /// Tool frame in the part frame (q = w + xi + yj + zk), per point.
    pub orientation: Vec<UnitQuaternion<f64>>,
    pub smoothing: SmoothingReport,
    /// The other section loops (holes, islands, open pieces).
    pub others: Vec<SectionLoop>,
    /// The whole adapted contact contour (every point, also where the tool
    /// cannot reach) and the arc length of each point, mm.
    pub contour: Vec<Point3>,
    pub contour_s_mm: Vec<f64>,
    /// Where the tool bridges the contour.
    pub unreachable: Vec<UnreachableSpan>,
    /// The contact contour's refinement on the scanned wall.
    pub wall: WallRefinement,
    /// Targets moved back out to the tool radius after smoothing (how many,
    /// largest move, mm).
    pub pushed_out: (usize, f64),
    /// Targets stepped out so the tool body clears the adapted CAD above
    /// the plane (how many, largest step, mm).
    pub body_clearance: (usize, f64),
    /// The nominal CAD's section by the same plane: its outer loop, as the
    /// path stage picks it (for the plan checks).
    pub nominal_loop: Option<SectionLoop>,
    pub length_mm: f64,
    pub warnings: Vec<String>,
    pub seconds: f64,
}

impl PathOutput {
    /// Contact point `i` in the robot frame.
    pub fn contact_robot(&self, i: usize) -> Point3 {
        self.t_robot_from_part * self.contact[i]
    }
    /// Length of the TCP path from each target to the next, mm (for a loop
    /// the last one closes it; for an open path the last is 0).
    pub fn segment_lengths(&self) -> Vec<f64> {
        let n = self.tcp.len();
        (0..n)
            .map(|i| {
                if self.closed || i + 1 < n {
                    (self.tcp[(i + 1) % n] - self.tcp[i]).norm()
                } else {
                    0.0
                }
            })
            .collect()
    }
    /// The tool's axis, pointing from the tip toward the spindle.
    pub fn axis(&self) -> Vec3 {
        self.plane.normal.into_inner()
    }
}

/// Signed area of a loop about `n` (positive when counter-clockwise).
pub fn signed_area(points: &[Point3], n: &Vec3) -> f64 {
    let m = points.len();
    if m < 3 {
        return 0.0;
    }
    let c = points.iter().fold(Vec3::zeros(), |a, p| a + p.coords) / m as f64;
    0.5 * (0..m)
        .map(|i| {
            (points[i].coords - c)
                .cross(&(points[(i + 1) % m].coords - c))
                .dot(n)
        })
        .sum::<f64>()
}

fn polyline_length(points: &[Point3], closed: bool) -> f64 {
    let open: f64 = points.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
    match (closed, points.first(), points.last()) {
        (true, Some(a), Some(b)) => open + (a - b).norm(),
        _ => open,
    }
}

/// One chain of crossings as (adapted point, nominal point, nominal normal).
struct Chain {
    closed: bool,
    adapted: Vec<Point3>,
    nominal: Vec<Point3>,
    normal: Vec<Vec3>,
}

fn chains_of(
    adapted: &TriMesh,
    nominal: &TriMesh,
    face_n: &[Vec3],
    cs: Vec<SectionChain>,
) -> Vec<Chain> {
    cs.into_iter()
        .filter(|c| c.crossings.len() >= 2)
        .map(|c| {
            let normal = c
                .crossings
                .iter()
                .map(|x| {
                    let s = [x.before, x.after]
                        .iter()
                        .flatten()
                        .fold(Vec3::zeros(), |a, t| a + face_n[*t as usize]);
                    s.try_normalize(1e-12).unwrap_or_else(Vec3::zeros)
                })
                .collect();
            Chain {
                closed: c.closed,
                adapted: c.crossings.iter().map(|x| x.on(adapted)).collect(),
                nominal: c.crossings.iter().map(|x| x.on(nominal)).collect(),
                normal,
            }
        })
        .collect()
}

/// A face parallel to the plane (within 2°) that lies within this much of
/// it is taken as on it: the plane is fitted to the scan and the part is
/// off its nominal dimensions, so which side of a face this close the
/// real parting plane lies is not known (issue 22: a ledge face 0.05 mm
/// above the plane, cut on the wrong side, gave the raised block's outline
/// 6 mm inside the flash), mm.
const COPLANAR_BAND_MM: f64 = 0.5;

/// The largest closed loop's area of a section, mm².
fn outer_area(cs: &[Chain], n: &Vec3) -> f64 {
    cs.iter()
        .filter(|c| c.closed)
        .map(|c| signed_area(&c.adapted, n).abs())
        .fold(0.0, f64::max)
}

/// Every piece of the section of `adapted` (same topology as `nominal`) by
/// `plane`, with the coplanar-face rule of the module docs, widened to the
/// faces within [`COPLANAR_BAND_MM`] of the plane: where one lies that close,
/// the section just beyond the band on either side is cut too and the one
/// with the largest outer loop kept (its points then lie up to the band off
/// the plane; the adaptation slides them along the wall onto it).
fn section(adapted: &TriMesh, nominal: &TriMesh, plane: &Plane) -> Vec<Chain> {
    let exact = section_at(adapted, nominal, plane);
    let n = plane.normal.into_inner();
    let face_n = adapted.face_normals();
    let cos = 2f64.to_radians().cos();
    let near_face = adapted.triangles.iter().zip(&face_n).any(|(t, fnrm)| {
        fnrm.dot(&n).abs() >= cos
            && t.iter().all(|&v| {
                plane.signed_distance(&adapted.vertices[v as usize]).abs() <= COPLANAR_BAND_MM
            })
    });
    if !near_face {
        return exact;
    }
    let mut best = exact;
    let mut best_area = outer_area(&best, &n);
    for side in [-1.0, 1.0] {
        let origin = plane.project(&Point3::origin()) + n * (side * 1.01 * COPLANAR_BAND_MM);
        let Ok(shifted) = Plane::from_point_normal(&origin, &n) else {
            continue;
        };
        let cs = section_at(adapted, nominal, &shifted);
        let area = outer_area(&cs, &n);
        if area > best_area {
            best = cs;
            best_area = area;
        }
    }
    best
}

/// [`section`] at exactly `plane`.
fn section_at(adapted: &TriMesh, nominal: &TriMesh, plane: &Plane) -> Vec<Chain> {
    let scale = adapted.aabb().map_or(1.0, |b| b.diagonal().max(1.0));
    let eps = 1e-9 * scale;
    let side: Vec<f64> = adapted
        .vertices
        .iter()
        .map(|p| {
            let d = plane.signed_distance(p);
            if d.abs() <= eps {
                0.0
            } else {
                d
            }
        })
        .collect();
    let face_n = nominal.face_normals();
    let below = chains_of(
        adapted,
        nominal,
        &face_n,
        adapted.section_chains(&side, true),
    );
    let coplanar = adapted
        .triangles
        .iter()
        .any(|t| t.iter().all(|&v| side[v as usize] == 0.0));
    if !coplanar {
        return below;
    }
    let above = chains_of(
        adapted,
        nominal,
        &face_n,
        adapted.section_chains(&side, false),
    );
    let n = plane.normal.into_inner();
    if outer_area(&above, &n) > outer_area(&below, &n) {
        above
    } else {
        below
    }
}

/// Arc-length resampling of a chain at (nearly) `spacing_mm`, interpolating
/// the nominal points and normals with the same parameter.
/// A closed chain started at its point nearest `q` (on the adapted
/// polyline; the nominal points and normals interpolated alike).
fn start_near(c: Chain, q: &Point3) -> Chain {
    let n = c.adapted.len();
    if !c.closed || n < 3 {
        return c;
    }
    let (mut best, mut at, mut tt) = (f64::INFINITY, 0, 0.0);
    for j in 0..n {
        let (a, b) = (c.adapted[j], c.adapted[(j + 1) % n]);
        let ab = b - a;
        let t = ((q - a).dot(&ab) / ab.norm_squared().max(1e-18)).clamp(0.0, 1.0);
        let d = (a + ab * t - q).norm_squared();
        if d < best {
            (best, at, tt) = (d, j, t);
        }
    }
    let lerp3 = |v: &[Point3]| v[at] + (v[(at + 1) % n] - v[at]) * tt;
    let nn = (c.normal[at] * (1.0 - tt) + c.normal[(at + 1) % n] * tt)
        .try_normalize(1e-12)
        .unwrap_or(c.normal[at]);
    // The foot point first, then the vertices after it round to its segment's start.
    let order: Vec<usize> = (1..=n).map(|k| (at + k) % n).collect();
    let skip = usize::from(tt >= 1.0 - 1e-9);
    let mut adapted = vec![lerp3(&c.adapted)];
    let mut nominal = vec![lerp3(&c.nominal)];
    let mut normal = vec![nn];
    for &k in &order[skip..] {
        if tt <= 1e-9 && k == at {
            continue;
        }
        adapted.push(c.adapted[k]);
        nominal.push(c.nominal[k]);
        normal.push(c.normal[k]);
    }
    Chain {
        closed: true,
        adapted,
        nominal,
        normal,
    }
}

fn resample(c: &Chain, spacing_mm: f64) -> (Vec<Point3>, Vec<Vec3>) {
    let mut a = c.adapted.clone();
    let mut x = c.nominal.clone();
    let mut nn = c.normal.clone();
    if c.closed {
        a.push(a[0]);
        x.push(x[0]);
        nn.push(nn[0]);
    }
    let stations = crate::planner::geometry::mesh::arc_length_stations(&a, c.closed, spacing_mm);
    let mut px = Vec::with_capacity(stations.len());
    let mut pn = Vec::with_capacity(stations.len());
    for (j, t) in stations {
        px.push(x[j] + (x[j + 1] - x[j]) * t);
        let n = nn[j] * (1.0 - t) + nn[j + 1] * t;
        pn.push(n.try_normalize(1e-12).unwrap_or(nn[j]));
    }
    (px, pn)
}

/// The deburring path among the section's pieces: the closed loop of
/// largest area (counter-clockwise about `a`), or the longest open piece
/// when nothing closes (then `true`); and the other pieces.
fn pick_path(chains: Vec<Chain>, a: &Vec3) -> Result<(Chain, Vec<SectionLoop>, bool)> {
    let area = |c: &Chain| {
        if c.closed {
            signed_area(&c.adapted, a).abs()
        } else {
            0.0
        }
    };
    let open_only = !chains.iter().any(|c| c.closed);
    let rank = |c: &Chain| {
        if open_only {
            polyline_length(&c.adapted, false)
        } else {
            area(c)
        }
    };
    let best = (0..chains.len())
        .max_by(|&i, &j| rank(&chains[i]).total_cmp(&rank(&chains[j])))
        .ok_or_else(|| Error::invalid("the plane does not cut the mesh"))?;
    let others = chains
        .iter()
        .enumerate()
        .filter(|(i, _)| *i != best)
        .map(|(_, c)| SectionLoop {
            closed: c.closed,
            length_mm: polyline_length(&c.adapted, c.closed),
            area_mm2: area(c),
            points: c.adapted.clone(),
        })
        .collect();
    let mut chain = chains
        .into_iter()
        .nth(best)
        .ok_or_else(|| Error::invalid("no section loop"))?;
    if chain.closed && signed_area(&chain.adapted, a) < 0.0 {
        chain.adapted.reverse();
        chain.nominal.reverse();
        chain.normal.reverse();
    }
    Ok((chain, others, open_only))
}

/// Checks the path parameters before any work.
pub fn validate(p: &PathParams) -> Result<()> {
    let bad = |m: &str| Err(Error::invalid(format!("path parameters: {m}")));
    let fin = [
        p.spacing_mm,
        p.tool_radius_mm,
        p.contact_height_mm,
        p.axial_offset_mm,
        p.smoothing_max_dev_mm,
        p.wall_refine_max_mm,
    ]
    .iter()
    .all(|v| v.is_finite());
    if !fin {
        return bad("every value must be finite");
    }
    if p.spacing_mm < 0.05 {
        return bad("spacing_mm must be at least 0.05 mm");
    }
    if p.tool_radius_mm <= 0.0 || p.contact_height_mm <= 0.0 {
        return bad("tool_radius_mm and contact_height_mm must be > 0");
    }
    if p.smoothing_max_dev_mm < 0.0 || p.wall_refine_max_mm < 0.0 {
        return bad("smoothing_max_dev_mm and wall_refine_max_mm must be >= 0");
    }
    Ok(())
}

/// What the path stage reads: the nominal CAD, the segmentation (the burr
/// plane, the located part) and the deformation (the job's method's field
/// and adapted mesh).
#[derive(Clone, Copy)]
pub struct PathInput<'a> {
    pub inputs: &'a Inputs,
    pub segment: &'a SegmentOutput,
    pub deform: &'a DeformOutput,
}

/// The contact contour refined on the scanned wall beside the flash.
fn refine_on_wall(
    seg: &SegmentOutput,
    contact: &mut [Point3],
    normal: &[Vec3],
    a: &Vec3,
    closed: bool,
    p: &PathParams,
) -> WallRefinement {
    if p.wall_refine_max_mm <= 0.0 || seg.data_points.is_empty() {
        return WallRefinement {
            of: contact.len(),
            ..Default::default()
        };
    }
    // The burr-free prepared points the template was fitted to.
    let (pts, nrm) = wall::wall_points(&seg.data_points, &seg.data_normals, a);
    let off = wall::offsets(&pts, &nrm, contact, normal, a, p.wall_refine_max_mm);
    wall::refine(contact, normal, &off, closed, p.wall_refine_max_mm)
}

/// The path stage.
pub fn run(input: &PathInput, p: &PathParams, progress: &Progress) -> Result<PathOutput> {
    let d = input.deform;
    validate(p)?;
    let t0 = std::time::Instant::now();
    progress.report(Stage::Path, 0.0, "cutting the nominal CAD with the plane");
    let m = d.chosen().ok_or_else(|| {
        Error::invalid(format!(
            "path: the deform stage has no result for the job's method {:?}",
            d.selected
        ))
    })?;
    let ps = &input.segment.part;
    let cad = &input.inputs.cad;
    let plane = input.segment.plane;
    let a = plane.normal.into_inner();
    let mut warnings = Vec::new();
    let chains = section(cad, cad, &plane);
    if chains.is_empty() {
        return Err(Error::invalid(
            "path: the burr plane does not cut the CAD (check the picked points: they must lie on the parting line)",
        ));
    }
    let (chain, others, open_only) = pick_path(chains, &a)?;
    if open_only {
        warnings.push(
            "the burr plane cuts the CAD in open pieces only (is the mesh closed?): the longest is the path".into(),
        );
    }
    let closed = chain.closed;
    let chain = match input.inputs.picks.first() {
        Some(p0) if closed => start_near(chain, &(ps.t_part_from_robot * p0)),
        _ => chain,
    };
    let (nominal, nominal_n) = resample(&chain, p.spacing_mm);
    let n = nominal.len();
    if n < 3 {
        return Err(Error::invalid(format!(
            "path: the contact contour has {n} points at {} mm spacing: too short to plan",
            p.spacing_mm
        )));
    }
    progress.check()?;
    progress.report(Stage::Path, 0.4, "adapting the contour");
    let (nominal, displacement, mut contact, carried) =
        adapt(&m.field, &plane, &nominal, &nominal_n, closed);
    let normal = outward_normals(&contact, carried, closed, &a, p.spacing_mm, &mut warnings);
    let wall = refine_on_wall(input.segment, &mut contact, &normal, &a, closed, p);
    if wall.of > 0 && wall.measured * 2 < wall.of && p.wall_refine_max_mm > 0.0 {
        warnings.push(format!(
            "the scan shows the wall beside only {} of {} contact points: the rest follow the adapted CAD alone",
            wall.measured, wall.of
        ));
    }
    let mut s_mm = Vec::with_capacity(n);
    let mut acc = 0.0;
    for i in 0..n {
        if i > 0 {
            acc += (contact[i] - contact[i - 1]).norm();
        }
        s_mm.push(acc);
    }
    let length_mm = polyline_length(&contact, closed);
    progress.check()?;
    progress.report(Stage::Path, 0.7, "tool centre points and smoothing");
    let lift = p.axial_offset_mm - 0.5 * p.contact_height_mm;
    let frame = PlaneFrame::new(&plane);
    let contour2: Vec<P2> = contact.iter().map(|c| frame.uv(c)).collect();
    let raw2: Vec<P2> = contact
        .iter()
        .zip(&normal)
        .map(|(c, nn)| frame.uv(&(c + nn * p.tool_radius_mm)))
        .collect();
    let keep = offset::remove_loops(&raw2, closed);
    let grid = offset::SegmentGrid::new(&contour2, closed, p.tool_radius_mm.max(p.spacing_mm));
    let unreachable = unreachable_spans(&keep, &contour2, &raw2, &s_mm, closed, p);
    if keep.iter().filter(|k| **k).count() < 3 {
        return Err(Error::invalid(format!(
            "path: a {} mm tool reaches fewer than 3 points of the contour",
            p.tool_radius_mm
        )));
    }
    let full_contour = contact;
    let contour_s_mm = s_mm;
    let (nominal, nominal_n, contact, normal, displacement, s_mm) = (
        offset::kept(&nominal, &keep),
        offset::kept(&nominal_n, &keep),
        offset::kept(&full_contour, &keep),
        offset::kept(&normal, &keep),
        offset::kept(&displacement, &keep),
        offset::kept(&contour_s_mm, &keep),
    );
    let n = contact.len();
    let tcp_raw: Vec<Point3> = contact
        .iter()
        .zip(&normal)
        .map(|(c, nn)| c + nn * p.tool_radius_mm + a * lift)
        .collect();
    let sm = crate::planner::algorithms::spline::smooth_bounded(
        &tcp_raw,
        closed,
        p.smoothing_max_dev_mm,
    );
    // Smoothing (and normal averaging at convex corners) may bring a point
    // closer than the radius to the contour: back out to the radius.
    let mut tcp2: Vec<P2> = sm.points.iter().map(|q| frame.uv(q)).collect();
    let pushed_out = offset::push_out(&mut tcp2, &grid, p.tool_radius_mm);
    let mut tcp: Vec<Point3> = sm
        .points
        .iter()
        .zip(&tcp2)
        .map(|(q, uv)| frame.at(*uv, plane.signed_distance(q)))
        .collect();
    // The whole body, not only the section: where the adapted wall leans
    // out above the plane, the tool steps out until its cylinder clears it.
    progress.report(Stage::Path, 0.85, "clearing the tool body");
    let body_clearance = clear_body(&m.mesh, &mut tcp, &normal, &a, p);
    if !unreachable.is_empty() {
        let worst = unreachable
            .iter()
            .map(|u| u.uncut_depth_mm)
            .fold(0.0, f64::max);
        warnings.push(format!(
            "the {:.1} mm tool cannot reach {} span(s) of the contour ({:.1} mm in all, up to {:.2} mm deep): it bridges them",
            p.tool_radius_mm,
            unreachable.len(),
            unreachable.iter().map(|u| u.length_mm).sum::<f64>(),
            worst
        ));
    }
    let nominal_loop = contour(cad, &plane, p.spacing_mm)
        .ok()
        .map(|(pts, _, closed, _)| SectionLoop {
            closed,
            length_mm: polyline_length(&pts, closed),
            area_mm2: if closed {
                signed_area(&pts, &a).abs()
            } else {
                0.0
            },
            points: pts,
        });
    let orientation = tool_orientations(&a, n);
    progress.report(Stage::Path, 1.0, "done");
    Ok(PathOutput {
        params: p.clone(),
        method: m.method,
        plane,
        t_robot_from_part: ps.t_part_from_robot.inverse(),
        closed,
        s_mm,
        nominal,
        nominal_normal: nominal_n,
        contact,
        normal,
        displacement,
        tcp_raw,
        tcp,
        orientation,
        smoothing: SmoothingReport {
            lambda: sm.lambda,
            max_dev_mm: sm.max_dev_mm,
            rms_dev_mm: sm.rms_dev_mm,
        },
        others,
        contour: full_contour,
        contour_s_mm,
        unreachable,
        pushed_out,
        wall,
        body_clearance,
        nominal_loop,
        length_mm,
        warnings,
        seconds: t0.elapsed().as_secs_f64(),
    })
}

/// Clearance the tool body keeps from the adapted CAD, mm (the export
/// gate allows 0.05 by default).
const BODY_TOLERANCE_MM: f64 = 0.02;

/// Steps each TCP out along its normal until the file's cylinder, from the
/// tip up through the part's whole height, clears the adapted mesh.
fn clear_body(
    mesh: &TriMesh,
    tcp: &mut [Point3],
    normal: &[Vec3],
    a: &Vec3,
    p: &PathParams,
) -> (usize, f64) {
    use crate::planner::algorithms::clearance;
    let top = mesh
        .vertices
        .iter()
        .map(|v| a.dot(&v.coords))
        .fold(f64::NEG_INFINITY, f64::max);
    let low = tcp
        .iter()
        .map(|q| a.dot(&q.coords))
        .fold(f64::INFINITY, f64::min);
    let samples =
        clearance::sample_near_path(mesh, tcp, a, p.tool_radius_mm + 2.0, (low, top), 0.4);
    clearance::push_clear(
        &samples,
        tcp,
        normal,
        a,
        p.tool_radius_mm,
        p.spacing_mm,
        BODY_TOLERANCE_MM,
    )
}

/// Plane coordinates: (u, v) about the plane's origin, and back.
struct PlaneFrame {
    origin: Point3,
    u: Vec3,
    v: Vec3,
    n: Vec3,
}

impl PlaneFrame {
    fn new(plane: &Plane) -> Self {
        let n = plane.normal.into_inner();
        let (u, v) = plane_basis(&n);
        PlaneFrame {
            origin: plane.origin(),
            u,
            v,
            n,
        }
    }
    fn uv(&self, q: &Point3) -> P2 {
        let d = q - self.origin;
        [d.dot(&self.u), d.dot(&self.v)]
    }
    /// The point at plane coordinates `uv`, `h` along the normal.
    fn at(&self, uv: P2, h: f64) -> Point3 {
        self.origin + self.u * uv[0] + self.v * uv[1] + self.n * h
    }
}

/// The runs of targets the loop removal took out, as spans of the contour:
/// where, how long, how wide the tool bridges, how deep the wall it does not
/// reach lies.
fn unreachable_spans(
    keep: &[bool],
    contour: &[P2],
    raw: &[P2],
    s_mm: &[f64],
    closed: bool,
    p: &PathParams,
) -> Vec<UnreachableSpan> {
    let n = keep.len();
    let Some(first_kept) = keep.iter().position(|k| *k) else {
        return Vec::new();
    };
    // The kept TCP points as a polyline, to measure how far the removed
    // contour points are from the tool's reach.
    let kept = offset::kept(raw, keep);
    let tool = offset::SegmentGrid::new(&kept, closed, 4.0 * p.tool_radius_mm);
    let total = s_mm.last().copied().unwrap_or(0.0)
        + if closed && n > 1 {
            let (a, b) = (contour[n - 1], contour[0]);
            ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
        } else {
            0.0
        };
    let mut spans = Vec::new();
    let mut k = 0;
    while k < n {
        // Walk from the first kept point, so a run never wraps around the
        // start of the walk.
        let i = (first_kept + k) % n;
        if keep[i] || (!closed && i < first_kept) {
            k += 1;
            continue;
        }
        let start = i;
        let mut len = 0;
        while len < n && !keep[(start + len) % n] {
            len += 1;
        }
        let end = (start + len - 1) % n;
        let before = (start + n - 1) % n;
        let after = (end + 1) % n;
        let far = 20.0 * p.tool_radius_mm + 50.0;
        let uncut = (0..len)
            .map(|j| {
                let c = contour[(start + j) % n];
                let d = offset::distance(&tool, c, far);
                (d - p.tool_radius_mm).max(0.0)
            })
            .fold(0.0, f64::max);
        let (ca, cb) = (contour[before], contour[after]);
        let length = if end >= start {
            s_mm[end] - s_mm[start]
        } else {
            total - s_mm[start] + s_mm[end]
        };
        spans.push(UnreachableSpan {
            from_s_mm: s_mm[start],
            to_s_mm: s_mm[end],
            length_mm: length + p.spacing_mm,
            width_mm: ((ca[0] - cb[0]).powi(2) + (ca[1] - cb[1]).powi(2)).sqrt(),
            uncut_depth_mm: uncut,
            targets_removed: len,
        });
        k += len;
    }
    spans
}

/// Largest slide along the wall to the plane (module docs, step 2), mm.
const MAX_WALL_SLIDE_MM: f64 = 3.0;

/// The nominal contour moved by the field (module docs, step 2): the nominal
/// point `x*` each contact point comes from (slid along its wall), its
/// displacement `V(x*)`, the adapted contact point (on the plane) and the
/// wall normal carried by the field's gradient (in the plane, not
/// normalised). `nominal_n` are the walls' 3D face normals.
fn adapt(
    field: &Field,
    plane: &Plane,
    nominal: &[Point3],
    nominal_n: &[Vec3],
    closed: bool,
) -> (Vec<Point3>, Vec<Vec3>, Vec<Point3>, Vec<Vec3>) {
    let a = plane.normal.into_inner();
    let n = nominal.len();
    let mut from = Vec::with_capacity(n);
    let mut displacement = Vec::with_capacity(n);
    let mut contact = Vec::with_capacity(n);
    let mut carried = Vec::with_capacity(n);
    for (i, (x0, nx)) in nominal.iter().zip(nominal_n).enumerate() {
        let (ip, inx) = if closed {
            ((i + n - 1) % n, (i + 1) % n)
        } else {
            (i.saturating_sub(1), (i + 1).min(n - 1))
        };
        // Up the wall: in the face's plane, across the section.
        let tangent = nominal[inx] - nominal[ip];
        let up = nx
            .cross(&tangent)
            .try_normalize(1e-12)
            .map(|u| if u.dot(&a) < 0.0 { -u } else { u });
        let mut x = *x0;
        let (mut v, mut j) = field.with_gradient(&x);
        if let Some(up) = up.filter(|u| u.dot(&a) > 0.1) {
            for _ in 0..2 {
                let off = plane.signed_distance(&(x + v));
                let rate = a.dot(&(up + j * up));
                if off.abs() < 1e-9 || rate < 0.1 {
                    break;
                }
                let s =
                    ((x - x0).dot(&up) - off / rate).clamp(-MAX_WALL_SLIDE_MM, MAX_WALL_SLIDE_MM);
                x = x0 + up * s;
                (v, j) = field.with_gradient(&x);
            }
        }
        from.push(x);
        displacement.push(v);
        contact.push(plane.project(&(x + v)));
        let f = Matrix3::identity() + j;
        let nn = f
            .try_inverse()
            .map(|inv| inv.transpose() * nx)
            .unwrap_or(*nx);
        carried.push(nn - a * a.dot(&nn));
    }
    (from, displacement, contact, carried)
}

/// Outward in-plane normals of the adapted loop: the carried wall normals,
/// oriented by the loop's geometric normals (flipped where the faces point
/// inward), averaged over about 1 mm, and replaced by the geometric normal
/// where they disagree by more than 60°.
fn outward_normals(
    contact: &[Point3],
    mut carried: Vec<Vec3>,
    closed: bool,
    a: &Vec3,
    spacing_mm: f64,
    warnings: &mut Vec<String>,
) -> Vec<Vec3> {
    let a = *a;
    let n = contact.len();
    // Geometric outward normals of the adapted loop, to orient and check.
    let geo: Vec<Vec3> = (0..n)
        .map(|i| {
            let (ip, inx) = if closed {
                ((i + n - 1) % n, (i + 1) % n)
            } else {
                (i.saturating_sub(1), (i + 1).min(n - 1))
            };
            (contact[inx] - contact[ip])
                .cross(&a)
                .try_normalize(1e-12)
                .unwrap_or_else(Vec3::zeros)
        })
        .collect();
    let agree = carried
        .iter()
        .zip(&geo)
        .filter(|(c, g)| c.dot(g) > 0.0)
        .count();
    if agree * 2 < n {
        // Faces wound inward (an inverted mesh): the wall normals point in.
        carried.iter_mut().for_each(|c| *c = -*c);
        warnings.push("the CAD's faces point inward along the contour: normals flipped".into());
    }
    let w = ((1.0 / spacing_mm).round() as usize).max(1);
    let mut normal = Vec::with_capacity(n);
    let mut replaced = 0;
    for (i, g) in geo.iter().enumerate() {
        let mut s = Vec3::zeros();
        for k in 0..=2 * w {
            let idx = i as isize + k as isize - w as isize;
            let idx = if closed {
                idx.rem_euclid(n as isize) as usize
            } else {
                idx.clamp(0, n as isize - 1) as usize
            };
            s += carried[idx]
                .try_normalize(1e-12)
                .unwrap_or_else(Vec3::zeros);
        }
        let mut nn = (s - a * a.dot(&s)).try_normalize(1e-9).unwrap_or(*g);
        if nn.dot(g) < 0.5 && g.norm() > 0.5 {
            nn = *g;
            replaced += 1;
        }
        normal.push(nn);
    }
    if replaced > 0 {
        warnings.push(format!(
            "{replaced} contour points had a wall normal more than 60° off the contour's: the contour's used"
        ));
    }
    normal
}

/// The tool frame at every target: z into the part's side (-a), x fixed in
/// the plane; quaternions without sign flips between neighbours.
fn tool_orientations(a: &Vec3, n: usize) -> Vec<UnitQuaternion<f64>> {
    let a = *a;
    let (u, _) = plane_basis(&a);
    let z = -a;
    let x = u;
    let y = z.cross(&x);
    let rot = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
    let q0 = UnitQuaternion::from_rotation_matrix(&rot);
    let mut orientation: Vec<UnitQuaternion<f64>> = Vec::with_capacity(n);
    for _ in 0..n {
        let mut q = q0;
        // Continuity: never a sign flip between neighbours.
        if let Some(prev) = orientation.last() {
            if prev.coords.dot(&q.coords) < 0.0 {
                q = UnitQuaternion::new_unchecked(-q.into_inner());
            }
        }
        orientation.push(q);
    }
    orientation
}

/// A contour: points, outward in-plane normals, closed, the other loops.
pub type Contour = (Vec<Point3>, Vec<Vec3>, bool, Vec<SectionLoop>);

/// The contact contour of `mesh` (no adaptation) by `plane`: the outer
/// loop's points, counter-clockwise about the plane normal, resampled, with
/// their outward wall normals in the plane; and the other loops. The same
/// rules as the stage (coplanar faces, largest loop).
pub fn contour(mesh: &TriMesh, plane: &Plane, spacing_mm: f64) -> Result<Contour> {
    let a = plane.normal.into_inner();
    let chains = section(mesh, mesh, plane);
    if chains.is_empty() {
        return Err(Error::invalid("the plane does not cut the mesh"));
    }
    let (c, others, _) = pick_path(chains, &a)?;
    let (pts, nn) = resample(&c, spacing_mm);
    let nn = nn
        .iter()
        .map(|v| (v - a * a.dot(v)).try_normalize(1e-12).unwrap_or(*v))
        .collect();
    Ok((pts, nn, c.closed, others))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_closed_loop_starts_nearest_the_first_pick_whatever_its_first_vertex() {
        let square = [(0.0, 0.0), (40.0, 0.0), (40.0, 30.0), (0.0, 30.0)];
        let q = Point3::new(17.0, -2.0, 0.3);
        let mut firsts = Vec::new();
        for shift in 0..4 {
            let pts: Vec<Point3> = (0..4)
                .map(|k| {
                    let (x, y) = square[(k + shift) % 4];
                    Point3::new(x, y, 0.0)
                })
                .collect();
            let c = Chain {
                closed: true,
                adapted: pts.clone(),
                nominal: pts.iter().map(|p| p + Vec3::new(0.0, 0.0, 1.0)).collect(),
                normal: vec![Vec3::z(); 4],
            };
            let s = start_near(c, &q);
            assert_eq!(s.adapted.len(), 5, "the foot point added");
            assert!((s.adapted[0] - Point3::new(17.0, 0.0, 0.0)).norm() < 1e-12);
            assert!((s.nominal[0] - Point3::new(17.0, 0.0, 1.0)).norm() < 1e-12);
            // Still the same loop, same direction.
            assert_eq!(s.adapted[1], Point3::new(40.0, 0.0, 0.0));
            let (stations, _) = resample(&s, 1.0);
            firsts.push(stations[..3].to_vec());
        }
        assert!(firsts.windows(2).all(|w| w[0] == w[1]));
        // At a vertex: no doubled point.
        let pts: Vec<Point3> = square
            .iter()
            .map(|(x, y)| Point3::new(*x, *y, 0.0))
            .collect();
        let c = Chain {
            closed: true,
            adapted: pts.clone(),
            nominal: pts,
            normal: vec![Vec3::z(); 4],
        };
        let s = start_near(c, &Point3::new(41.0, 31.0, 0.0));
        assert_eq!(s.adapted.len(), 4);
        assert_eq!(s.adapted[0], Point3::new(40.0, 30.0, 0.0));
        assert_eq!(s.adapted[1], Point3::new(0.0, 30.0, 0.0));
    }

    /// A box `[0,w]x[0,d]x[0,h]` standing on a wider plate
    /// `[-f,w+f]x[-f,d+f]x[-t,0]`, closed, outward faces: a flange.
    fn flange(w: f64, d: f64, h: f64, f: f64, t: f64) -> TriMesh {
        let mut m = TriMesh::default();
        let boxm = |lo: Point3, hi: Point3| {
            let mut c = crate::planner::geometry::mesh::tests::cube(1.0);
            for v in &mut c.vertices {
                *v = Point3::new(
                    lo.x + v.x * (hi.x - lo.x),
                    lo.y + v.y * (hi.y - lo.y),
                    lo.z + v.z * (hi.z - lo.z),
                );
            }
            c
        };
        m.append(&boxm(Point3::new(0.0, 0.0, 0.0), Point3::new(w, d, h)));
        m.append(&boxm(
            Point3::new(-f, -f, -t),
            Point3::new(w + f, d + f, 0.0),
        ));
        m
    }

    #[test]
    fn contour_of_a_box_is_its_outline_ccw_with_outward_normals() {
        let m = flange(40.0, 20.0, 10.0, 5.0, 3.0);
        let pl = Plane::from_point_normal(&Point3::new(0.0, 0.0, 5.0), &Vec3::z()).unwrap();
        let (pts, nn, closed, others) = contour(&m, &pl, 1.0).unwrap();
        assert!(closed && others.is_empty());
        assert!((polyline_length(&pts, true) - 120.0).abs() < 1e-6);
        assert!(signed_area(&pts, &Vec3::z()) > 799.0);
        for (p, n) in pts.iter().zip(&nn) {
            assert!((p.z - 5.0).abs() < 1e-9);
            // Outward: the point moved along its normal leaves the box.
            let q = p + n * 0.5;
            let inside = q.x > 0.0 && q.x < 40.0 && q.y > 0.0 && q.y < 20.0;
            assert!(!inside, "{p} {n}");
        }
    }

    #[test]
    fn plane_beside_a_parallel_face_takes_the_outer_boundary() {
        // The plate's top face 0.05 mm and 0.4 mm beside the plane, either
        // side: the outer boundary (the plate, 50 x 30), never the box's
        // outline (40 x 20) on the wrong side of a face that close (issue 22).
        let m = flange(40.0, 20.0, 10.0, 5.0, 3.0);
        for dz in [0.05, -0.05, 0.4, -0.4] {
            let pl = Plane::from_point_normal(&Point3::new(0.0, 0.0, dz), &Vec3::z()).unwrap();
            let (pts, _, closed, _) = contour(&m, &pl, 1.0).unwrap();
            assert!(closed);
            assert!((polyline_length(&pts, true) - 160.0).abs() < 1e-6, "{dz}");
        }
        // Beyond the band the section is what the plane cuts.
        let pl = Plane::from_point_normal(&Point3::new(0.0, 0.0, 0.8), &Vec3::z()).unwrap();
        let (pts, _, _, _) = contour(&m, &pl, 1.0).unwrap();
        assert!((polyline_length(&pts, true) - 120.0).abs() < 1e-6);
    }

    #[test]
    fn plane_on_a_flange_face_takes_the_outer_boundary() {
        // The flange top is exactly at z = 0, with the box on it: the
        // coplanar region is the ring between the box and the plate's edge.
        let m = flange(40.0, 20.0, 10.0, 5.0, 3.0);
        for n in [Vec3::z(), -Vec3::z()] {
            let pl = Plane::from_point_normal(&Point3::origin(), &n).unwrap();
            let (pts, _, closed, _) = contour(&m, &pl, 1.0).unwrap();
            assert!(closed);
            // The plate's outline: 50 x 30.
            assert!((polyline_length(&pts, true) - 160.0).abs() < 1e-6, "{n}");
            assert!(pts.iter().all(|p| p.z.abs() < 1e-9));
        }
    }

    #[test]
    fn vertices_on_the_plane_still_give_one_closed_loop() {
        let m = flange(40.0, 20.0, 10.0, 5.0, 3.0);
        // The box's top face vertices lie at z = 10; cut through z = 10 - 0
        // exactly hits the top face (coplanar): the outline of the top.
        let pl = Plane::from_point_normal(&Point3::new(0.0, 0.0, 10.0), &Vec3::z()).unwrap();
        let (pts, _, closed, _) = contour(&m, &pl, 2.0).unwrap();
        assert!(closed);
        assert!((polyline_length(&pts, true) - 120.0).abs() < 1e-6);
    }
}
