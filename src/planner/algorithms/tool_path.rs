//! The tool's path along the contact contour (Zhou 2025 §2.1.3, the tool
//! offset and spline smoothing): the contact points offset by the file's
//! radius in the plane, the offset's local loops removed (the spans it
//! bridges listed), lifted to the contact band, smoothed as far as
//! `smoothing_max_dev_mm` allows and pushed back out to the radius.

use crate::planner::algorithms::adapt::Contact;
use crate::planner::algorithms::offset::{self, PlaneFrame, P2};
use crate::planner::algorithms::spans::{off_contact_spans, unreachable_spans, UnreachableSpan};
use crate::planner::algorithms::{clearance, spline};
use crate::planner::core::error::{Error, Result};
use crate::planner::geometry::math::{Plane, Point3, Vec3};
use crate::planner::geometry::mesh::TriMesh;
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

/// How far a straight move between two targets may cut inside the tool's
/// offset curve (round a convex corner the TCP runs on an arc of the
/// radius, and the robot moves straight from target to target), mm.
pub const CHORD_TOLERANCE_MM: f64 = 0.01;

/// The targets' arrays, kept in step.
struct Targets {
    contact: Contact,
    nominal_n: Vec<Vec3>,
    tcp_raw: Vec<Point3>,
    tcp: Vec<Point3>,
}

impl Targets {
    /// Adds targets on the moves whose middle comes closer than the radius
    /// to the contour by more than `tol_mm` (round a convex corner): each
    /// such move split so its chord stays within `tol_mm` of the arc, the
    /// new targets pushed out to the radius and their contact point, normal
    /// and displacement interpolated. Returns how many were added and the
    /// largest distance of one from its raw TCP, mm.
    fn densify_arcs(
        &mut self,
        (frame, grid, plane): (&PlaneFrame, &offset::SegmentGrid, &Plane),
        closed: bool,
        r: f64,
        tol_mm: f64,
    ) -> (usize, f64) {
        let n = self.tcp.len();
        let moves = if closed { n } else { n.saturating_sub(1) };
        let max_chord = (8.0 * r * tol_mm).sqrt();
        let mut splits = vec![0usize; n];
        for (i, split) in splits.iter_mut().enumerate().take(moves) {
            let (a, b) = (self.tcp[i], self.tcp[(i + 1) % n]);
            let mid = frame.uv(&Point3::from((a.coords + b.coords) / 2.0));
            if r - offset::distance(grid, mid, r) > tol_mm {
                *split = ((a - b).norm() / max_chord).ceil() as usize;
            }
        }
        if splits.iter().all(|k| *k <= 1) {
            return (0, 0.0);
        }
        let c = &self.contact;
        let mut out = Targets {
            contact: Contact {
                nominal: Vec::new(),
                displacement: Vec::new(),
                contact: Vec::new(),
                normal: Vec::new(),
                wall: c.wall,
                s_mm: Vec::new(),
                length_mm: c.length_mm,
            },
            nominal_n: Vec::new(),
            tcp_raw: Vec::new(),
            tcp: Vec::new(),
        };
        let (mut added, mut largest) = (0usize, 0.0f64);
        let lerp = |a: &Point3, b: &Point3, t: f64| a + (b - a) * t;
        let unit = |a: &Vec3, b: &Vec3, t: f64| (a + (b - a) * t).normalize();
        for (i, split) in splits.iter().enumerate() {
            let j = (i + 1) % n;
            let k = (*split).max(1);
            for m in 0..k {
                let t = m as f64 / k as f64;
                let o = &mut out.contact;
                o.nominal.push(lerp(&c.nominal[i], &c.nominal[j], t));
                o.displacement
                    .push(c.displacement[i] + (c.displacement[j] - c.displacement[i]) * t);
                o.contact.push(lerp(&c.contact[i], &c.contact[j], t));
                o.normal.push(unit(&c.normal[i], &c.normal[j], t));
                let ds = (c.s_mm[j] - c.s_mm[i]).max(0.0);
                o.s_mm.push(c.s_mm[i] + ds * t);
                out.nominal_n
                    .push(unit(&self.nominal_n[i], &self.nominal_n[j], t));
                // The raw TCP as for every target: r out from its contact
                // point along its normal, at the same lift.
                let lift = self.tcp_raw[i] - c.contact[i] - c.normal[i] * r;
                let (q, nn) = (o.contact[o.contact.len() - 1], o.normal[o.normal.len() - 1]);
                out.tcp_raw.push(q + nn * r + lift);
                let q = lerp(&self.tcp[i], &self.tcp[j], t);
                let mut uv = [frame.uv(&q)];
                offset::push_out(&mut uv, grid, r);
                out.tcp.push(frame.at(uv[0], plane.signed_distance(&q)));
                if m > 0 {
                    added += 1;
                    let k = out.tcp.len() - 1;
                    largest = largest.max((out.tcp[k] - out.tcp_raw[k]).norm());
                }
            }
        }
        *self = out;
        (added, largest)
    }
}

impl ToolPath {
    /// The contact points and the TCPs in the plane's (u, v).
    fn in_plane(&self, plane: &Plane) -> (Vec<P2>, Vec<P2>) {
        let frame = PlaneFrame::new(plane);
        let uv = |v: &[Point3]| v.iter().map(|q| frame.uv(q)).collect::<Vec<P2>>();
        (uv(&self.contact.contact), uv(&self.tcp))
    }

    /// The file's whole body (tip to the part's top) stepped clear of
    /// `mesh` ([`clearance::clear_body_over_floor`]: raised over a face
    /// under the plane where one stops its end); the targets passed off
    /// their contact points listed, those it cannot get to dropped and
    /// bridged. Returns the clearing and the rise, mm.
    pub fn clear_body(
        &mut self,
        mesh: &TriMesh,
        plane: &Plane,
        closed: bool,
        p: &PathParams,
    ) -> (clearance::Cleared, f64) {
        let a = plane.normal.into_inner();
        let (cleared, lift) = clearance::clear_body_over_floor(
            mesh,
            &mut self.tcp,
            &mut self.tcp_raw,
            &self.contact.normal,
            &a,
            p.tool_radius_mm,
            closed,
            0.5 * p.contact_height_mm - p.axial_offset_mm,
        );
        // Passed off their contact points (under an overhang): listed, kept.
        self.mark_off_contact(&cleared.off_contact, plane, closed, p);
        self.drop_blocked(&cleared.blocked, plane, closed, p);
        (cleared, lift)
    }

    /// Lists the runs of targets the tool passes off their contact points
    /// (`off`, from the body clearance) as spans it does not cut.
    pub fn mark_off_contact(&mut self, off: &[bool], plane: &Plane, closed: bool, p: &PathParams) {
        if !off.iter().any(|o| *o) || off.len() != self.tcp.len() {
            return;
        }
        let (contact2, tcp2) = self.in_plane(plane);
        let spans = off_contact_spans(off, &contact2, &tcp2, &self.contact.s_mm, closed, p);
        self.unreachable.extend(spans);
        self.unreachable
            .sort_by(|a, b| a.from_s_mm.total_cmp(&b.from_s_mm));
    }

    /// Takes out the targets whose tool body cannot get to the contour
    /// (`blocked`, from the body clearance: an overhang above the plane, a
    /// recess narrower than the file along the axis) and lists each run of
    /// them as a span the tool bridges, like the offset's loops.
    pub fn drop_blocked(&mut self, blocked: &[bool], plane: &Plane, closed: bool, p: &PathParams) {
        if !blocked.iter().any(|b| *b) || blocked.len() != self.tcp.len() {
            return;
        }
        let keep: Vec<bool> = blocked.iter().map(|b| !b).collect();
        if keep.iter().filter(|k| **k).count() < 3 {
            return;
        }
        let (contour2, tcp2) = self.in_plane(plane);
        let c = &self.contact;
        let spans = unreachable_spans(&keep, &contour2, &tcp2, &c.s_mm, closed, p);
        // The offset's own spans inside a blocked one are part of it.
        self.unreachable.retain(|u| {
            !spans
                .iter()
                .any(|b| b.contains(u.from_s_mm) && b.contains(u.to_s_mm))
        });
        self.unreachable.extend(spans);
        self.unreachable
            .sort_by(|a, b| a.from_s_mm.total_cmp(&b.from_s_mm));
        let k = |v: &[Vec3]| offset::kept(v, &keep);
        self.contact = Contact {
            nominal: offset::kept(&c.nominal, &keep),
            displacement: k(&c.displacement),
            contact: offset::kept(&c.contact, &keep),
            normal: k(&c.normal),
            wall: c.wall,
            s_mm: offset::kept(&c.s_mm, &keep),
            length_mm: c.length_mm,
        };
        self.nominal_n = k(&self.nominal_n);
        self.tcp_raw = offset::kept(&self.tcp_raw, &keep);
        self.tcp = offset::kept(&self.tcp, &keep);
    }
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
    let mut t = Targets {
        contact: kept,
        nominal_n: offset::kept(nominal_n, &keep),
        tcp_raw,
        tcp,
    };
    let corner = (&frame, &grid, plane);
    // The targets added round convex corners lie on the radius, each as
    // far from its raw TCP (r out from its interpolated contact point) as
    // it was moved: counted with the targets pushed out.
    let (added, moved) = t.densify_arcs(corner, closed, p.tool_radius_mm, CHORD_TOLERANCE_MM);
    let pushed_out = (pushed_out.0 + added, pushed_out.1.max(moved));
    Ok(ToolPath {
        nominal_n: t.nominal_n,
        contact: t.contact,
        tcp_raw: t.tcp_raw,
        tcp: t.tcp,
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::algorithms::wall::WallRefinement;

    /// A 20 x 20 mm square at z = 0, counter-clockwise, at 1 mm, with its
    /// outward normals (the corners' diagonal).
    fn square() -> Contact {
        let corners = [[0.0, 0.0], [20.0, 0.0], [20.0, 20.0], [0.0, 20.0]];
        let (mut contact, mut normal) = (Vec::new(), Vec::new());
        for k in 0..4 {
            let (a, b) = (corners[k], corners[(k + 1) % 4]);
            let out = Vec3::new(b[1] - a[1], a[0] - b[0], 0.0).normalize();
            let prev = normal.last().copied().unwrap_or(Vec3::new(-1.0, 0.0, 0.0));
            for i in 0..20 {
                let t = i as f64 / 20.0;
                contact.push(Point3::new(
                    a[0] + (b[0] - a[0]) * t,
                    a[1] + (b[1] - a[1]) * t,
                    0.0,
                ));
                normal.push(if i == 0 {
                    (out + prev).normalize()
                } else {
                    out
                });
            }
        }
        let n = contact.len();
        Contact {
            nominal: contact.clone(),
            displacement: vec![Vec3::zeros(); n],
            s_mm: (0..n).map(|i| i as f64).collect(),
            contact,
            normal,
            wall: WallRefinement::default(),
            length_mm: n as f64,
        }
    }

    /// Distance from `p` (z ignored) to the square's outline.
    fn to_square(p: &Point3) -> f64 {
        let dx = (p.x - 20.0).max(-p.x).max(0.0);
        let dy = (p.y - 20.0).max(-p.y).max(0.0);
        (dx * dx + dy * dy).sqrt()
    }

    #[test]
    fn straight_moves_round_a_convex_corner_stay_out_to_the_radius() {
        let plane = Plane::from_point_normal(&Point3::origin(), &Vec3::z()).unwrap();
        let c = square();
        let n_in = c.contact.len();
        let nominal_n = c.normal.clone();
        let p = PathParams::default();
        let t = tool_path(&plane, &nominal_n, c, true, &p).unwrap();
        assert!(t.tcp.len() > n_in, "no targets added round the corners");
        let n = t.tcp.len();
        assert_eq!(t.contact.contact.len(), n);
        assert_eq!(t.contact.s_mm.len(), n);
        let mut worst = f64::INFINITY;
        for i in 0..n {
            let (a, b) = (t.tcp[i], t.tcp[(i + 1) % n]);
            for k in 0..=10 {
                let q = a + (b - a) * (k as f64 / 10.0);
                worst = worst.min(to_square(&q));
            }
        }
        // Without the added targets a move across a corner's arc cuts
        // 0.2 mm inside the radius.
        assert!(
            worst > p.tool_radius_mm - CHORD_TOLERANCE_MM - 0.005,
            "a move comes {worst:.3} mm from the square"
        );
    }

    #[test]
    fn blocked_targets_go_and_their_run_is_a_bridged_span() {
        let plane = Plane::from_point_normal(&Point3::origin(), &Vec3::z()).unwrap();
        let c = square();
        let nominal_n = c.normal.clone();
        let p = PathParams::default();
        let mut t = tool_path(&plane, &nominal_n, c, true, &p).unwrap();
        let n = t.tcp.len();
        let spans_before = t.unreachable.len();
        // The targets whose contact points lie on the bottom edge's middle.
        let blocked: Vec<bool> = t
            .contact
            .contact
            .iter()
            .map(|q| q.y.abs() < 1e-9 && q.x > 5.5 && q.x < 14.5)
            .collect();
        let gone = blocked.iter().filter(|b| **b).count();
        assert!(gone >= 9);
        // A face under the plane stops all but one of them: the span is not
        // put down to it.
        t.drop_blocked(&blocked, &plane, true, &p);
        assert_eq!(t.tcp.len(), n - gone);
        assert_eq!(t.contact.normal.len(), n - gone);
        assert_eq!(t.nominal_n.len(), n - gone);
        assert_eq!(t.unreachable.len(), spans_before + 1);
        let u = t.unreachable.iter().find(|u| u.contains(10.0)).unwrap();
        assert!(u.from_s_mm > 5.0 && u.to_s_mm < 15.0, "{u:?}");
        assert_eq!(u.targets_removed, gone);
    }
}
