//! The second, smaller tool's passes: each span of the contour the first
//! file cannot enter (a notch, a concave corner tighter than it) is cut by a
//! separate open pass of the smaller file that leaves the least flash there.
//!
//! A pass runs over the span and `overlap` on either side (where the first
//! file has cut, so the two cuts meet), on the same adapted contact contour:
//! the smaller file's offset, its loops removed ([`tool_path`]), its body
//! stepped clear of the adapted CAD ([`clearance`]) and what it cannot get to
//! dropped and bridged as for the first. What it leaves in the span (a V
//! notch's apex no round file reaches) is the pass's `residual`. Of the tools
//! listed, the one leaving the least depth is taken (of two within
//! [`TIE_MM`], the larger: stiffer and faster); none is taken where it
//! leaves no less than the first file by [`GAIN_MM`].

use crate::planner::algorithms::adapt::Contact;
use crate::planner::algorithms::spans::UnreachableSpan;
use crate::planner::algorithms::{orient, tool_path};
use crate::planner::geometry::math::{Plane, Point3, Vec3};
use crate::planner::geometry::mesh::TriMesh;
use crate::planner::model::params::{PathParams, SmallTool};
use nalgebra::UnitQuaternion;
use serde::Serialize;

/// Two tools whose residual depths differ by less than this are as good.
pub const TIE_MM: f64 = 0.05;
/// A pass is planned only where it leaves at least this much less depth
/// than the first file does.
pub const GAIN_MM: f64 = 0.1;

/// One pass of a smaller tool over a span the first cannot enter. Its
/// arrays run along the pass, part frame.
#[derive(Debug, Clone, Serialize)]
pub struct ToolPass {
    pub tool: SmallTool,
    /// The first tool's span it cuts.
    pub span: UnreachableSpan,
    /// Arc length of each target's contact point along the contour, mm.
    pub s_mm: Vec<f64>,
    pub contact: Vec<Point3>,
    pub normal: Vec<Vec3>,
    pub nominal: Vec<Point3>,
    pub displacement: Vec<Vec3>,
    pub tcp_raw: Vec<Point3>,
    pub tcp: Vec<Point3>,
    #[serde(skip)]
    pub orientation: Vec<UnitQuaternion<f64>>,
    /// What this tool leaves in the span (arc lengths of the contour).
    pub residual: Vec<UnreachableSpan>,
}

impl ToolPass {
    /// The deepest the pass leaves in its span, mm.
    pub fn residual_depth_mm(&self) -> f64 {
        self.residual
            .iter()
            .map(|u| u.uncut_depth_mm)
            .fold(0.0, f64::max)
    }
    /// Length from each target to the next (the last 0), mm.
    pub fn segment_lengths(&self) -> Vec<f64> {
        let n = self.tcp.len();
        (0..n)
            .map(|i| {
                if i + 1 < n {
                    (self.tcp[i + 1] - self.tcp[i]).norm()
                } else {
                    0.0
                }
            })
            .collect()
    }
}

/// What the passes are planned on: the plane (normal toward the tool), the
/// whole contact contour and its nominal normals, whether it closes, the
/// first tool's parameters, the adapted CAD.
pub struct Contour<'a> {
    pub plane: &'a Plane,
    pub contact: &'a Contact,
    pub nominal_n: &'a [Vec3],
    pub closed: bool,
    /// The whole contour's length (closing segment included), mm.
    pub total_mm: f64,
    pub params: &'a PathParams,
    pub mesh: &'a TriMesh,
}

/// Arc length `s` ahead of `from` along the contour (wrapping on a loop).
fn ahead(s: f64, from: f64, total: f64, closed: bool) -> f64 {
    if closed {
        (s - from).rem_euclid(total.max(1e-9))
    } else {
        s - from
    }
}

/// Whether span `u` shares contour with `from..to` (arc lengths).
fn overlaps(u: &UnreachableSpan, from: f64, to: f64, total: f64, closed: bool) -> bool {
    let len = ahead(to, from, total, closed);
    let inside = |s: f64| (0.0..=len).contains(&ahead(s, from, total, closed));
    inside(u.from_s_mm) || inside(u.to_s_mm) || u.contains(from)
}

impl<'a> Contour<'a> {
    /// The contour to plan passes on (its length measured).
    pub fn new(
        plane: &'a Plane,
        contact: &'a Contact,
        nominal_n: &'a [Vec3],
        closed: bool,
        params: &'a PathParams,
        mesh: &'a TriMesh,
    ) -> Self {
        Contour {
            plane,
            contact,
            nominal_n,
            closed,
            total_mm: crate::planner::algorithms::section::polyline_length(
                &contact.contact,
                closed,
            ),
            params,
            mesh,
        }
    }

    /// The passes over `spans` (the first tool's), with the tools listed;
    /// what they do said in `warnings`.
    pub fn passes(&self, spans: &[UnreachableSpan], warnings: &mut Vec<String>) -> Vec<ToolPass> {
        let v = self.passes_over(spans);
        warnings.extend(warning(&v));
        v
    }

    fn passes_over(&self, spans: &[UnreachableSpan]) -> Vec<ToolPass> {
        let mut tools = self.params.tools.clone();
        tools.sort_by(|a, b| b.radius_mm.total_cmp(&a.radius_mm));
        let mut out = Vec::new();
        for span in spans {
            let mut best: Option<ToolPass> = None;
            for t in &tools {
                let Some(pass) = self.pass(t, span) else {
                    continue;
                };
                let better = best
                    .as_ref()
                    .is_none_or(|b| pass.residual_depth_mm() < b.residual_depth_mm() - TIE_MM);
                if better {
                    best = Some(pass);
                }
            }
            out.extend(best.filter(|b| b.residual_depth_mm() <= span.uncut_depth_mm - GAIN_MM));
        }
        out
    }

    /// Tool `t`'s pass over `span` and `overlap` either side; none where it
    /// keeps fewer than 2 targets.
    fn pass(&self, t: &SmallTool, span: &UnreachableSpan) -> Option<ToolPass> {
        let (c, closed, total) = (self.contact, self.closed, self.total_mm);
        let overlap = 2.0 * self.params.tool_radius_mm;
        let mut from = span.from_s_mm - overlap;
        if closed {
            from = from.rem_euclid(total.max(1e-9));
        } else {
            from = from.max(0.0);
        }
        let len = ahead(span.to_s_mm, from, total, closed) + overlap;
        let mut idx: Vec<(f64, usize)> = (0..c.s_mm.len())
            .map(|i| (ahead(c.s_mm[i], from, total, closed), i))
            .filter(|(d, _)| (0.0..=len).contains(d))
            .collect();
        idx.sort_by(|a, b| a.0.total_cmp(&b.0));
        if idx.len() < 3 {
            return None;
        }
        let pick = |v: &[Point3]| idx.iter().map(|(_, i)| v[*i]).collect::<Vec<_>>();
        let pick_v = |v: &[Vec3]| idx.iter().map(|(_, i)| v[*i]).collect::<Vec<_>>();
        let piece = Contact {
            nominal: pick(&c.nominal),
            displacement: pick_v(&c.displacement),
            contact: pick(&c.contact),
            normal: pick_v(&c.normal),
            wall: c.wall,
            // Unwrapped along the pass; back to the contour's at the end.
            s_mm: idx.iter().map(|(d, _)| from + d).collect(),
            length_mm: len,
        };
        let p = PathParams {
            tool_radius_mm: t.radius_mm,
            contact_height_mm: t.contact_height_mm,
            tools: Vec::new(),
            ..self.params.clone()
        };
        let a = self.plane.normal.into_inner();
        let mut tp =
            tool_path::tool_path(self.plane, &pick_v(self.nominal_n), piece, false, &p).ok()?;
        let (cleared, _) = tp.clear_body(self.mesh, self.plane, false, &p);
        // Fewer than 3 targets its body gets to: no pass (the blocked ones
        // stay in the path otherwise).
        if cleared.blocked.iter().filter(|b| !**b).count() < 3 || tp.tcp.len() < 2 {
            return None;
        }
        let wrap = |s: f64| {
            if closed {
                s.rem_euclid(total.max(1e-9))
            } else {
                s
            }
        };
        let residual = (tp.unreachable.iter())
            .map(|u| UnreachableSpan {
                from_s_mm: wrap(u.from_s_mm),
                to_s_mm: wrap(u.to_s_mm),
                ..u.clone()
            })
            .filter(|u| overlaps(u, span.from_s_mm, span.to_s_mm, total, closed))
            .collect();
        let n = tp.tcp.len();
        let k = tp.contact;
        Some(ToolPass {
            tool: t.clone(),
            span: span.clone(),
            s_mm: k.s_mm.iter().map(|s| wrap(*s)).collect(),
            contact: k.contact,
            normal: k.normal,
            nominal: k.nominal,
            displacement: k.displacement,
            tcp_raw: tp.tcp_raw,
            tcp: tp.tcp,
            orientation: orient::tool_orientations(&a, n),
            residual,
        })
    }
}

/// The first tool's spans no pass covers, and what each pass leaves.
pub fn uncut(first: &[UnreachableSpan], passes: &[ToolPass]) -> Vec<UnreachableSpan> {
    let covered = |u: &UnreachableSpan| {
        passes
            .iter()
            .any(|p| p.span.from_s_mm == u.from_s_mm && p.span.to_s_mm == u.to_s_mm)
    };
    let mut out: Vec<UnreachableSpan> = first.iter().filter(|u| !covered(u)).cloned().collect();
    out.extend(passes.iter().flat_map(|p| p.residual.iter().cloned()));
    out.sort_by(|a, b| a.from_s_mm.total_cmp(&b.from_s_mm));
    out
}

/// The path's words on the passes planned.
pub fn warning(passes: &[ToolPass]) -> Option<String> {
    let each: Vec<String> = passes
        .iter()
        .map(|p| {
            format!(
                "s = {:.1}..{:.1} mm by {} (radius {:.2} mm, {} targets): {:.2} mm left of {:.2} mm",
                p.span.from_s_mm,
                p.span.to_s_mm,
                p.tool.name,
                p.tool.radius_mm,
                p.tcp.len(),
                p.residual_depth_mm(),
                p.span.uncut_depth_mm
            )
        })
        .collect();
    (!each.is_empty()).then(|| {
        format!(
            "{} span(s) the first tool cannot enter are cut by a smaller tool's pass, after a tool change: {}",
            each.len(),
            each.join("; ")
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn span(from: f64, to: f64) -> UnreachableSpan {
        UnreachableSpan {
            from_s_mm: from,
            to_s_mm: to,
            length_mm: 0.0,
            width_mm: 0.0,
            uncut_depth_mm: 1.0,
            targets_removed: 1,
        }
    }

    #[test]
    fn spans_overlap_across_a_loops_start() {
        // A loop of 100 mm: 95..5 runs over its start.
        assert!(overlaps(&span(98.0, 2.0), 95.0, 5.0, 100.0, true));
        assert!(overlaps(&span(3.0, 4.0), 95.0, 5.0, 100.0, true));
        assert!(!overlaps(&span(10.0, 20.0), 95.0, 5.0, 100.0, true));
        // A span that holds the whole of from..to.
        assert!(overlaps(&span(90.0, 10.0), 95.0, 5.0, 100.0, true));
        assert!(!overlaps(&span(10.0, 20.0), 30.0, 40.0, 100.0, false));
    }
}
