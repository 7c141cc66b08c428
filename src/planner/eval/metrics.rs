//! Scores against a generated case's ground truth: segmentation,
//! displacement, trajectory and burr height (`deburr eval` is built on
//! these, in [`crate::planner::eval::cases`]).

use crate::planner::core::error::Result;
use crate::planner::geometry::math::{iso_from_rows, Iso3, Point3, Vec3};
use crate::planner::geometry::mesh::TriMesh;
use crate::planner::geometry::spatial::KdTree;
use crate::planner::stages::deform::MethodResult;
use crate::planner::stages::heights::HeightOutput;
use crate::planner::stages::path::PathOutput;
use crate::planner::stages::segment::SegmentOutput;
use crate::planner::synth::GroundTruth;
use serde::Serialize;

/// Precision and recall of a burr segmentation against the generator's
/// flash points.
#[derive(Debug, Clone, Copy, Default, Serialize, PartialEq)]
pub struct Segmentation {
    pub true_positives: usize,
    pub predicted: usize,
    pub actual: usize,
    pub precision: f64,
    pub recall: f64,
}

/// `burr` and the truth's flash indices are scan indices (ascending or not).
pub fn segmentation(burr: &[usize], truth: &GroundTruth) -> Segmentation {
    let mut is_flash = vec![
        false;
        truth
            .scan_points
            .max(1 + burr.iter().copied().max().unwrap_or(0))
    ];
    for &i in &truth.flash_point_indices {
        if i < is_flash.len() {
            is_flash[i] = true;
        }
    }
    let tp = burr.iter().filter(|&&i| is_flash[i]).count();
    let ratio = |a: usize, b: usize| if b == 0 { 1.0 } else { a as f64 / b as f64 };
    Segmentation {
        true_positives: tp,
        predicted: burr.len(),
        actual: truth.flash_point_indices.len(),
        precision: ratio(tp, burr.len()),
        recall: ratio(tp, truth.flash_point_indices.len()),
    }
}

/// Displacement error of a method over the nominal CAD's vertices, in the
/// robot frame, where it matters: `|T_est (x + V(x)) - T_true (x + d_true)|`
/// per vertex `x` (the located pose and the displacement together; for the
/// rigid method `V = 0`). Returns (RMS, max), mm.
pub fn displacement_error(
    cad: &TriMesh,
    segment: &SegmentOutput,
    m: &MethodResult,
    truth: &GroundTruth,
) -> Result<(f64, f64)> {
    let t_true = iso_from_rows(&truth.t_robot_from_part)?;
    let t_est = segment.part.t_part_from_robot.inverse();
    let mut sq = 0.0;
    let mut max: f64 = 0.0;
    for (x, d) in cad.vertices.iter().zip(&truth.displacement_mm) {
        let real = t_true * (x + Vec3::from(*d));
        let est = t_est * (x + m.field.at(x));
        let e = (real - est).norm();
        sq += e * e;
        max = max.max(e);
    }
    Ok(((sq / cad.vertices.len().max(1) as f64).sqrt(), max))
}

/// Distance of `p` to the closed polyline `c` (vertices `c`, with a k-d
/// tree over them), mm.
fn to_closed_polyline(p: &Point3, c: &[Point3], tree: &KdTree) -> f64 {
    let n = c.len();
    let Some(nb) = tree.nearest(p) else {
        return f64::INFINITY;
    };
    let i = nb.index;
    let mut best = nb.dist;
    for j in [(i + n - 1) % n, i] {
        let (a, b) = (c[j], c[(j + 1) % n]);
        let ab = b - a;
        let l2 = ab.norm_squared();
        if l2 > 0.0 {
            let t = ((p - a).dot(&ab) / l2).clamp(0.0, 1.0);
            best = best.min((a + ab * t - p).norm());
        }
    }
    best
}

/// How a planned path matches the true contact contour, in the robot frame
/// (where the tool actually goes: each planned contact point with the
/// located pose applied, against the true contour placed by the true pose).
#[derive(Debug, Clone, Serialize)]
pub struct TrajectoryError {
    pub rmse_mm: f64,
    pub max_mm: f64,
    /// The RMSE over the contact points the tool follows: not those in a
    /// span it bridges or passes off the wall (the path reports those
    /// spans uncut and follows no contour there; what they leave is the
    /// coverage's business), mm; NaN where it follows none.
    pub followed_rmse_mm: f64,
    /// Share of the true contour's points within `coverage_mm` of the
    /// planned contour (a plan that skips part of the edge scores low).
    pub coverage: f64,
    pub coverage_mm: f64,
    /// Per planned point, mm.
    #[serde(skip)]
    pub errors: Vec<f64>,
    /// Per planned point: the error's component along the true plane's
    /// normal, and along the true outward wall normal (signed, mm).
    #[serde(skip)]
    pub out_of_plane_mm: Vec<f64>,
    #[serde(skip)]
    pub in_plane_mm: Vec<f64>,
}

pub fn trajectory_error(path: &PathOutput, truth: &GroundTruth) -> TrajectoryError {
    let true_pts: Vec<Point3> = truth
        .contour_robot
        .iter()
        .map(|p| Point3::new(p[0], p[1], p[2]))
        .collect();
    let tree = KdTree::new(&true_pts);
    let n_r = Vec3::from(truth.burr_plane_normal_robot);
    let o_r = Point3::from(truth.burr_plane_point_robot);
    let t_true = iso_from_rows(&truth.t_robot_from_part).unwrap_or_else(|_| Iso3::identity());
    let planned: Vec<Point3> = (0..path.contact.len())
        .map(|i| path.contact_robot(i))
        .collect();
    let errors: Vec<f64> = planned
        .iter()
        .map(|p| to_closed_polyline(p, &true_pts, &tree))
        .collect();
    let (mut out_of_plane_mm, mut in_plane_mm) = (Vec::new(), Vec::new());
    for p in &planned {
        let off = (p - o_r).dot(&n_r);
        out_of_plane_mm.push(off);
        let q = p - n_r * off;
        let i = tree.nearest(&q).map_or(0, |nb| nb.index);
        let nn = t_true.rotation * Vec3::from(truth.contour_normal_part[i]);
        in_plane_mm.push((q - true_pts[i]).dot(&nn));
    }
    let ptree = KdTree::new(&planned);
    let coverage_mm = 0.5;
    let covered = true_pts
        .iter()
        .filter(|p| to_closed_polyline(p, &planned, &ptree) <= coverage_mm)
        .count();
    let n = errors.len().max(1) as f64;
    let followed: Vec<f64> = (errors.iter().enumerate())
        .filter(|(k, _)| path.s_mm.get(*k).is_none_or(|s| !path.uncut_at(*s)))
        .map(|(_, e)| e * e)
        .collect();
    TrajectoryError {
        rmse_mm: (errors.iter().map(|e| e * e).sum::<f64>() / n).sqrt(),
        followed_rmse_mm: if followed.is_empty() {
            f64::NAN
        } else {
            (followed.iter().sum::<f64>() / followed.len() as f64).sqrt()
        },
        max_mm: errors.iter().copied().fold(0.0, f64::max),
        coverage: covered as f64 / true_pts.len().max(1) as f64,
        coverage_mm,
        errors,
        out_of_plane_mm,
        in_plane_mm,
    }
}

/// Burr-height RMSE along the path against the truth, over the points
/// whose truth is defined (see [`GroundTruth::burr_height_ambiguous`]);
/// with the truth at each planned point (NaN where ambiguous).
pub fn burr_height_error(
    path: &PathOutput,
    h: &HeightOutput,
    truth: &GroundTruth,
) -> (f64, Vec<f64>) {
    let contour: Vec<Point3> = truth
        .contour_part
        .iter()
        .map(|p| Point3::new(p[0], p[1], p[2]))
        .collect();
    let tree = KdTree::new(&contour);
    let mut sq = (0.0, 0usize);
    let truth_at: Vec<f64> = path
        .contact
        .iter()
        .zip(&h.height_mm)
        .map(|(c, est)| {
            let i = tree.nearest(c).map_or(0, |nb| nb.index);
            if truth.burr_height_ambiguous.get(i).copied().unwrap_or(true) {
                f64::NAN
            } else {
                let t = truth.burr_height_mm[i];
                sq.0 += (est - t).powi(2);
                sq.1 += 1;
                t
            }
        })
        .collect();
    ((sq.0 / sq.1.max(1) as f64).sqrt(), truth_at)
}

/// What the tool does to the real part (the generator's `real` mesh, flash
/// not included): the TCP path and the file's body against it.
#[derive(Debug, Clone, Copy, Default, Serialize, PartialEq)]
pub struct ToolFit {
    /// Proper self-crossings of the TCP path seen along the tool axis.
    pub tcp_crossings: usize,
    /// The deepest any target's tool body (radius, `tool_length_mm`) enters
    /// the real part, mm, and how many targets enter it more than 0.5 mm.
    pub max_penetration_mm: f64,
    pub targets_over_half_mm: usize,
    /// Median over the targets of the tool's overlap with the real wall
    /// along its contact band (radius minus the axis's distance to the
    /// wall; negative: a gap), mm.
    pub median_overlap_mm: f64,
    /// Contour length the tool cannot reach (the path's unreachable
    /// spans), mm.
    pub uncut_length_mm: f64,
    /// On the truth, not on what the path reports: the share of the true
    /// contour's points a file of the plan's radius along the true plane's
    /// normal can touch (placed on the point's true outward normal, its
    /// body overlaps the real part by at most 0.5 mm: stepped out by that,
    /// it still touches), and the share of those the plan's tool comes
    /// within 0.5 mm of (its side, along the moves).
    pub truth_reachable: f64,
    pub reachable_touched: f64,
}

/// How near the tool's side must come to a true contour point to cut it,
/// mm; a file placed on the point that overlaps the real part (a wall
/// leaning out above or below the plane) steps out by the overlap, so the
/// point is reachable where that overlap is within this too.
const TOUCH_MM: f64 = 0.5;

/// Which true contour points a file along the true plane's normal can
/// touch: measured once per case (it does not depend on the plan), read
/// by every method's [`tool_against_real`].
pub struct TruthReach {
    /// The true contour, real part frame.
    pts: Vec<Point3>,
    reach: Vec<bool>,
    /// The true plane's normal in the real part's frame: the file's axis.
    axis: Vec3,
    radius_mm: f64,
}

impl TruthReach {
    /// For a file of the path parameters' radius and contact band.
    pub fn new(
        truth: &GroundTruth,
        real: &TriMesh,
        p: &crate::planner::model::params::PathParams,
    ) -> TruthReach {
        use crate::planner::algorithms::{clearance, mesh_sampling};
        let t_true = iso_from_rows(&truth.t_robot_from_part).unwrap_or_else(|_| Iso3::identity());
        let inv = t_true.inverse();
        let axis = inv.rotation * Vec3::from(truth.burr_plane_normal_robot);
        let lift = p.axial_offset_mm - 0.5 * p.contact_height_mm;
        let r = p.tool_radius_mm;
        let mut pts: Vec<Point3> = truth
            .contour_robot
            .iter()
            .map(|q| inv * Point3::new(q[0], q[1], q[2]))
            .collect();
        if pts.len() != truth.contour_normal_part.len() {
            pts.clear();
        }
        let mut tips: Vec<Point3> = pts
            .iter()
            .zip(&truth.contour_normal_part)
            .map(|(q, n)| q + Vec3::from(*n) * r + axis * lift)
            .collect();
        let top = real
            .vertices
            .iter()
            .map(|v| axis.dot(&v.coords))
            .fold(f64::NEG_INFINITY, f64::max);
        let overlap = |tips: &[Point3]| {
            let range = clearance::body_heights(tips, &axis, f64::INFINITY, 0.0);
            let samples = mesh_sampling::sample_for_tool(
                real,
                tips,
                &axis,
                r,
                (range.0, top),
                mesh_sampling::TRUTH_SAMPLING,
            );
            let over = clearance::radial_overlap(&samples, tips, &axis, r);
            (samples, over)
        };
        let (samples, mut over) = overlap(&tips);
        // The file rides over a face of the real part under the plane, as
        // the planner's does ([`clearance::clear_body_over_floor`]).
        let raise = clearance::floor_lift(&samples, &tips, &over, &axis, r, -lift);
        if raise > 0.0 {
            tips.iter_mut().for_each(|t| *t += axis * raise);
            over = overlap(&tips).1;
        }
        TruthReach {
            reach: over.iter().map(|o| *o <= TOUCH_MM).collect(),
            pts,
            axis,
            radius_mm: r,
        }
    }

    /// The share of the true contour the file can touch, and the share of
    /// that the plan's moves (`moves`, real part frame) come within
    /// [`TOUCH_MM`] of (NaN, NaN without a true contour).
    fn touched(&self, moves: &[Point3]) -> (f64, f64) {
        if self.pts.is_empty() {
            return (f64::NAN, f64::NAN);
        }
        let (a, r) = (&self.axis, self.radius_mm);
        let flat = |q: &Point3| q - a * a.dot(&q.coords);
        let tree = KdTree::new(&moves.iter().map(flat).collect::<Vec<_>>());
        let touched = (self.pts.iter().zip(&self.reach))
            .filter(|(q, ok)| {
                **ok && tree
                    .nearest(&flat(q))
                    .is_some_and(|nb| nb.dist <= r + TOUCH_MM)
            })
            .count();
        let n_reach = self.reach.iter().filter(|b| **b).count();
        let covered = if n_reach == 0 {
            1.0
        } else {
            touched as f64 / n_reach as f64
        };
        (n_reach as f64 / self.pts.len() as f64, covered)
    }
}

/// How deep a tool body along `tcp` (real part frame) enters the real
/// part at each target, along its moves; the part's samples and the moves.
fn body_depth(
    real: &TriMesh,
    tcp: &[Point3],
    axis: &Vec3,
    tool: crate::planner::algorithms::clearance::Cylinder,
    closed: bool,
    spacing_mm: f64,
) -> (Vec<f64>, Vec<Point3>, Vec<Point3>) {
    use crate::planner::algorithms::{clearance, mesh_sampling};
    // The body along the moves (a bridge is one long straight move).
    let (moves, owner) = clearance::along_moves(tcp, closed, spacing_mm);
    let range = clearance::body_heights(&moves, axis, tool.length_mm, 0.0);
    let samples = mesh_sampling::sample_for_tool(
        real,
        &moves,
        axis,
        tool.radius_mm,
        range,
        mesh_sampling::TRUTH_SAMPLING,
    );
    let (depth, _) = clearance::penetration(&samples, &moves, axis, tool, &|_| 0.0);
    (
        clearance::per_target(&depth, &owner, tcp.len()),
        samples,
        moves,
    )
}

/// A smaller tool's pass against the truth.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct PassFit {
    pub tool: String,
    pub targets: usize,
    /// Its contact points against the true contour, mm.
    pub contact_rmse_mm: f64,
    pub contact_max_mm: f64,
    /// The same in the true plane (each contact point projected onto it:
    /// the error across the wall, the plane's own error left out), mm.
    pub in_plane_max_mm: f64,
    /// The deepest its body enters the real part, mm.
    pub max_penetration_mm: f64,
    /// What it leaves in its span, by the plan's own measure, mm.
    pub residual_depth_mm: f64,
}

/// Each smaller tool's pass against the real part and the true contour.
pub fn passes_against_real(path: &PathOutput, truth: &GroundTruth, real: &TriMesh) -> Vec<PassFit> {
    use crate::planner::algorithms::clearance::Cylinder;
    let t_true = iso_from_rows(&truth.t_robot_from_part).unwrap_or_else(|_| Iso3::identity());
    let t = t_true.inverse() * path.t_robot_from_part;
    let axis = t.rotation * path.axis();
    let true_pts: Vec<Point3> = (truth.contour_robot.iter())
        .map(|p| Point3::new(p[0], p[1], p[2]))
        .collect();
    let tree = KdTree::new(&true_pts);
    (path.passes.iter())
        .map(|ps| {
            let tcp: Vec<Point3> = ps.tcp.iter().map(|q| t * q).collect();
            let tool = Cylinder {
                radius_mm: ps.tool.radius_mm,
                length_mm: ps.tool.length_mm,
            };
            let (depth, _, _) = body_depth(real, &tcp, &axis, tool, false, path.params.spacing_mm);
            let at: Vec<Point3> = ps
                .contact
                .iter()
                .map(|q| path.t_robot_from_part * q)
                .collect();
            let e: Vec<f64> = (at.iter())
                .map(|q| to_closed_polyline(q, &true_pts, &tree))
                .collect();
            let (n, o) = (
                Vec3::from(truth.burr_plane_normal_robot),
                Point3::from(truth.burr_plane_point_robot),
            );
            let in_plane = (at.iter())
                .map(|q| to_closed_polyline(&(q - n * (q - o).dot(&n)), &true_pts, &tree))
                .fold(0.0, f64::max);
            PassFit {
                tool: ps.tool.name.clone(),
                targets: ps.tcp.len(),
                contact_rmse_mm: (e.iter().map(|x| x * x).sum::<f64>() / e.len().max(1) as f64)
                    .sqrt(),
                contact_max_mm: e.iter().copied().fold(0.0, f64::max),
                in_plane_max_mm: in_plane,
                max_penetration_mm: depth.iter().copied().fold(0.0, f64::max),
                residual_depth_mm: ps.residual_depth_mm(),
            }
        })
        .collect()
}

/// The plan's tool against the real part.
pub fn tool_against_real(
    path: &PathOutput,
    truth: &GroundTruth,
    real: &TriMesh,
    reach: &TruthReach,
    tool_length_mm: f64,
) -> ToolFit {
    use crate::planner::algorithms::clearance::{self, Cylinder};
    let t_true = iso_from_rows(&truth.t_robot_from_part).unwrap_or_else(|_| Iso3::identity());
    // Plan's part frame -> robot -> the real part's frame.
    let t = t_true.inverse() * path.t_robot_from_part;
    let tcp: Vec<Point3> = path.tcp.iter().map(|q| t * q).collect();
    let axis = t.rotation * path.axis();
    let p = &path.params;
    let tool = Cylinder {
        radius_mm: p.tool_radius_mm,
        length_mm: tool_length_mm,
    };
    let (depth, samples, moves) = body_depth(real, &tcp, &axis, tool, path.closed, p.spacing_mm);
    let tree = KdTree::new(&samples);
    let steps = (p.contact_height_mm / 0.25).ceil().max(1.0) as usize;
    let mut overlap: Vec<f64> = tcp
        .iter()
        .map(|q| {
            let nearest = (0..=steps)
                .filter_map(|k| {
                    let h = p.contact_height_mm * k as f64 / steps as f64;
                    tree.nearest(&(q + axis * h)).map(|nb| nb.dist)
                })
                .fold(f64::INFINITY, f64::min);
            p.tool_radius_mm - nearest
        })
        .collect();
    overlap.sort_by(f64::total_cmp);
    let (truth_reachable, reachable_touched) = reach.touched(&moves);
    ToolFit {
        tcp_crossings: clearance::self_crossings(&tcp, path.closed, &axis),
        max_penetration_mm: depth.iter().copied().fold(0.0, f64::max),
        targets_over_half_mm: depth.iter().filter(|d| **d > 0.5).count(),
        median_overlap_mm: overlap.get(overlap.len() / 2).copied().unwrap_or(f64::NAN),
        uncut_length_mm: path.uncut_spans().iter().map(|u| u.length_mm).sum(),
        truth_reachable,
        reachable_touched,
    }
}
