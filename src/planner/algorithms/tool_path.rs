//! The tool's path along the contact contour (Zhou 2025 §2.1.3, the tool
//! offset and spline smoothing): the contact points offset by the file's
//! radius in the plane, the offset's local loops removed (the spans it
//! bridges listed), lifted to the contact band, smoothed as far as
//! `smoothing_max_dev_mm` allows and pushed back out to the radius.

use crate::planner::algorithms::adapt::Contact;
use crate::planner::algorithms::offset::{self, PlaneFrame, P2};
use crate::planner::algorithms::spans::{unreachable_spans, UnreachableSpan};
use crate::planner::algorithms::spline;
use crate::planner::core::error::{Error, Result};
use crate::planner::geometry::math::{Plane, Point3, Vec3};
use crate::planner::model::params::PathParams;
use serde::Serialize;

/// How the TCP smoothing went.
#[derive(Debug, Clone, Serialize)]
pub struct SmoothingReport {
    pub lambda: f64,
    pub max_dev_mm: f64,
    pub rms_dev_mm: f64,
}

/// The tool's path along the contact contour: the offset by the radius with
/// its loops removed (what it bridges listed), lifted to the contact band,
/// smoothed and pushed back out to the radius. The contact arrays are those
/// of the kept targets.
pub struct ToolPath {
    pub nominal_n: Vec<Vec3>,
    pub contact: Contact,
    pub tcp_raw: Vec<Point3>,
    pub tcp: Vec<Point3>,
    pub smoothing: SmoothingReport,
    pub unreachable: Vec<UnreachableSpan>,
    pub pushed_out: (usize, f64),
    pub contour: Vec<Point3>,
    pub contour_s_mm: Vec<f64>,
}

pub fn tool_path(
    plane: &Plane,
    nominal_n: &[Vec3],
    c: Contact,
    closed: bool,
    p: &PathParams,
) -> Result<ToolPath> {
    let a = plane.normal.into_inner();
    let lift = p.axial_offset_mm - 0.5 * p.contact_height_mm;
    let frame = PlaneFrame::new(plane);
    let contour2: Vec<P2> = c.contact.iter().map(|q| frame.uv(q)).collect();
    let raw2: Vec<P2> = c
        .contact
        .iter()
        .zip(&c.normal)
        .map(|(q, nn)| frame.uv(&(q + nn * p.tool_radius_mm)))
        .collect();
    let keep = offset::remove_loops(&raw2, closed);
    let grid = offset::SegmentGrid::new(&contour2, closed, p.tool_radius_mm.max(p.spacing_mm));
    let unreachable = unreachable_spans(&keep, &contour2, &raw2, &c.s_mm, closed, p);
    if keep.iter().filter(|k| **k).count() < 3 {
        return Err(Error::invalid(format!(
            "path: a {} mm tool reaches fewer than 3 points of the contour",
            p.tool_radius_mm
        )));
    }
    let kept = Contact {
        nominal: offset::kept(&c.nominal, &keep),
        displacement: offset::kept(&c.displacement, &keep),
        contact: offset::kept(&c.contact, &keep),
        normal: offset::kept(&c.normal, &keep),
        wall: c.wall,
        s_mm: offset::kept(&c.s_mm, &keep),
        length_mm: c.length_mm,
    };
    let tcp_raw: Vec<Point3> = kept
        .contact
        .iter()
        .zip(&kept.normal)
        .map(|(q, nn)| q + nn * p.tool_radius_mm + a * lift)
        .collect();
    let sm = spline::smooth_bounded(&tcp_raw, closed, p.smoothing_max_dev_mm);
    // Smoothing (and normal averaging at convex corners) may bring a point
    // closer than the radius to the contour: back out to the radius.
    let mut tcp2: Vec<P2> = sm.points.iter().map(|q| frame.uv(q)).collect();
    let pushed_out = offset::push_out(&mut tcp2, &grid, p.tool_radius_mm);
    let tcp: Vec<Point3> = sm
        .points
        .iter()
        .zip(&tcp2)
        .map(|(q, uv)| frame.at(*uv, plane.signed_distance(q)))
        .collect();
    Ok(ToolPath {
        nominal_n: offset::kept(nominal_n, &keep),
        contact: kept,
        tcp_raw,
        tcp,
        smoothing: SmoothingReport {
            lambda: sm.lambda,
            max_dev_mm: sm.max_dev_mm,
            rms_dev_mm: sm.rms_dev_mm,
        },
        unreachable,
        pushed_out,
        contour: c.contact,
        contour_s_mm: c.s_mm,
    })
}
