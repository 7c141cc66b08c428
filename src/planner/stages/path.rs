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

//!
//! The stage composes the parts in `algorithms/`: [`section`] (the cut and
//! its loops), [`adapt`] (the contour carried along the walls and refined on
//! the scanned wall), [`tool_path`] (the tool's offset, what it bridges, the
//! smoothing), [`clearance`] (the tool body) and [`orient`].

use crate::planner::algorithms::section::{self, polyline_length, signed_area};
use crate::planner::algorithms::step_outline::StepChoice;
use crate::planner::algorithms::wall::WallRefinement;
use crate::planner::algorithms::{adapt, orient, passes, scan_wall, spans, tool_path};
use crate::planner::core::error::{Error, Result};
use crate::planner::core::progress::{Progress, Stage};
use crate::planner::geometry::math::{Iso3, Plane, Point3, Vec3};
use crate::planner::model::method::Method;
use crate::planner::model::params::PathParams;
use crate::planner::stages::deform::DeformOutput;
use crate::planner::stages::inputs::Inputs;
use crate::planner::stages::segment::SegmentOutput;
use nalgebra::UnitQuaternion;

pub use crate::planner::algorithms::passes::ToolPass;
pub use crate::planner::algorithms::section::SectionLoop;
pub use crate::planner::algorithms::spans::UnreachableSpan;
pub use crate::planner::algorithms::tool_path::SmoothingReport;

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
    /// The smaller tools' passes over spans the first cannot enter, in
    /// the order of the contour (`params.tools`; empty: none).
    pub passes: Vec<ToolPass>,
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
    /// Where a face of the CAD lies in the plane: the candidate outlines
    /// and the one the flash grows from
    /// ([`step_outline`](crate::planner::algorithms::step_outline)).
    pub step: Option<StepChoice>,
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
    /// What no tool cuts: the first tool's spans no pass covers and what
    /// each pass leaves in its span.
    pub fn uncut_spans(&self) -> Vec<UnreachableSpan> {
        passes::uncut(&self.unreachable, &self.passes)
    }
    /// Whether arc length `s_mm` of the contour lies in a span the first
    /// tool does not cut (bridged, or passed off the wall).
    pub fn uncut_at(&self, s_mm: f64) -> bool {
        self.unreachable.iter().any(|u| u.contains(s_mm))
    }
    /// Whether the move from target `i` to target `j` (the next one) runs
    /// over a span the tool does not cut: the span lies on the contour
    /// between the two targets' contact points, or holds either of them
    /// (the tool passes off the wall there).
    pub fn bridges(&self, i: usize, j: usize) -> bool {
        let (Some(&si), Some(&sj)) = (self.s_mm.get(i), self.s_mm.get(j)) else {
            return false;
        };
        let total = self.contour_length_mm();
        // Arc length from target i's contact point, along the contour.
        let ahead = |s: f64| (s - si).rem_euclid(total.max(1e-9));
        let to_j = ahead(sj);
        self.unreachable.iter().any(|u| {
            u.contains(si)
                || u.contains(sj)
                || (ahead(u.from_s_mm) > 0.0 && ahead(u.from_s_mm) < to_j)
        })
    }
    /// The whole contact contour's length, mm (closing segment included for
    /// a loop).
    pub fn contour_length_mm(&self) -> f64 {
        let last = self.contour_s_mm.last().copied().unwrap_or(0.0);
        match (self.closed, self.contour.first(), self.contour.last()) {
            (true, Some(a), Some(b)) => last + (a - b).norm(),
            _ => last,
        }
    }
    /// The tool's axis, pointing from the tip toward the spindle.
    pub fn axis(&self) -> Vec3 {
        self.plane.normal.into_inner()
    }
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
    for (k, t) in p.tools.iter().enumerate() {
        if let Some(m) = t.problem(p.tool_radius_mm) {
            return bad(&format!("tools[{k}] ({}): {m}", t.name));
        }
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

/// The path's own parameters with the contact band raised `lift` over a
/// face under the plane, and a warning that says so.
fn raised(p: &PathParams, lift: f64, warnings: &mut Vec<String>) -> PathParams {
    let p = PathParams {
        axial_offset_mm: p.axial_offset_mm + lift,
        ..p.clone()
    };
    if lift > 0.0 {
        warnings.push(format!(
            "the file's contact band rose {lift:.2} mm (axial offset {:.2} mm): its end would have cut a face of the part under the plane; it now reaches {:.2} mm below the plane",
            p.axial_offset_mm,
            0.5 * p.contact_height_mm - p.axial_offset_mm
        ));
    }
    p
}

/// The nominal CAD's outer loop by the plane, for the plan checks.
fn nominal_loop(
    input: &PathInput,
    plane: &Plane,
    datum: &Iso3,
    flash: &[Point3],
    p: &PathParams,
) -> Option<SectionLoop> {
    let a = plane.normal.into_inner();
    section::contour_by_flash(
        &input.inputs.cad,
        &plane.transformed(&datum.inverse()),
        p.spacing_mm,
        flash,
    )
    .ok()
    .map(|(pts, _, closed, _)| (pts.iter().map(|q| datum * q).collect::<Vec<_>>(), closed))
    .map(|(pts, closed)| SectionLoop {
        closed,
        length_mm: polyline_length(&pts, closed),
        area_mm2: if closed {
            signed_area(&pts, &a).abs()
        } else {
            0.0
        },
        points: pts,
    })
}

/// The scan's burr points (the flash) moved by `t` (part frame to the
/// nominal's placement), where a step at the plane is decided by them.
fn flash_points(seg: &SegmentOutput, t: &Iso3) -> Vec<Point3> {
    seg.burr_indices
        .iter()
        .filter_map(|&k| seg.part.scan.points.get(k))
        .map(|q| t * q)
        .collect()
}

/// The scan's wall at full resolution clear of the flash, for the
/// contour's refinement where the CAD's wall bends.
fn wall_scan(seg: &SegmentOutput) -> Vec<Point3> {
    scan_wall::wall_scan(
        &seg.part.scan,
        &seg.burr_indices,
        seg.view_fit.as_deref(),
        &seg.plane,
    )
}

/// The path stage: the nominal cut, the contact contour on the real part,
/// the tool's path, its body cleared, its orientations.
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
    let plane = input.segment.plane;
    let a = plane.normal.into_inner();
    let mut warnings = Vec::new();
    let start = (input.inputs.picks.first()).map(|p0| input.segment.part.t_part_from_robot * p0);
    // The nominal is cut where the plane lies in the part's best-fit
    // placement (the deformation's rigid part: the located pose carries the
    // registration's error, a tilt that would cut the CAD elsewhere).
    let datum = m.field.rigid_part().unwrap_or_else(|_| Iso3::identity());
    let datum_plane = plane.transformed(&datum.inverse());
    let flash = flash_points(input.segment, &datum.inverse());
    let cut = section::cut_nominal(
        &input.inputs.cad,
        &datum_plane,
        start.map(|q| datum.inverse() * q),
        p.spacing_mm,
        &flash,
        &mut warnings,
    )?;
    let closed = cut.closed;
    progress.check()?;
    progress.report(Stage::Path, 0.4, "adapting the contour");
    let seg = input.segment;
    let wall_scan = wall_scan(seg);
    let sources = scan_wall::WallSources {
        cad: &input.inputs.cad,
        scan: &wall_scan,
        points: &seg.data_points,
        normals: &seg.data_normals,
    };
    let contact = adapt::contact_contour(&m.field, &plane, &cut, &sources, p, &mut warnings);
    progress.check()?;
    progress.report(Stage::Path, 0.7, "tool centre points and smoothing");
    let whole = (!p.tools.is_empty()).then(|| contact.clone());
    let mut tool = tool_path::tool_path(&plane, &cut.nominal_n, contact, closed, p)?;
    // The whole body, not only the section: where the adapted wall leans
    // out above the plane, the tool steps out until its cylinder clears it.
    progress.report(Stage::Path, 0.85, "clearing the tool body");
    let (cleared, lift) = tool.clear_body(&m.mesh, &plane, closed, p);
    let p = &raised(p, lift, &mut warnings);
    let body_clearance = (cleared.moved, cleared.max_step_mm);
    warnings.extend(spans::warning(&tool.unreachable, p.tool_radius_mm));
    if whole.is_some() {
        progress.report(Stage::Path, 0.9, "the smaller tools' passes");
    }
    let passes = (whole.as_ref())
        .map(|c| {
            let on = passes::Contour::new(&plane, c, &cut.nominal_n, closed, p, &m.mesh);
            on.passes(&tool.unreachable, &mut warnings)
        })
        .unwrap_or_default();
    let nominal_loop = nominal_loop(input, &plane, &datum, &flash, p);
    let orientation = orient::tool_orientations(&a, tool.tcp.len());
    progress.report(Stage::Path, 1.0, "done");
    let c = tool.contact;
    Ok(PathOutput {
        params: p.clone(),
        method: m.method,
        plane,
        t_robot_from_part: input.segment.part.t_part_from_robot.inverse(),
        closed,
        s_mm: c.s_mm,
        nominal: c.nominal,
        nominal_normal: tool.nominal_n,
        contact: c.contact,
        normal: c.normal,
        displacement: c.displacement,
        tcp_raw: tool.tcp_raw,
        tcp: tool.tcp,
        orientation,
        smoothing: tool.smoothing,
        others: cut.others,
        contour: tool.contour,
        contour_s_mm: tool.contour_s_mm,
        unreachable: tool.unreachable,
        passes,
        pushed_out: tool.pushed_out,
        wall: c.wall,
        body_clearance,
        nominal_loop,
        step: cut.step,
        length_mm: c.length_mm,
        warnings,
        seconds: t0.elapsed().as_secs_f64(),
    })
}
