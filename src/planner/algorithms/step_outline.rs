//! A burr plane on a step (issue 38). Where a face of the CAD parallel to
//! the plane lies within [`chain::COPLANAR_BAND_MM`] of it, the sections
//! just below and just above that face are different outlines: the ledge's
//! outer edge below its face, the raised block's foot above it. Which one
//! the mould splits at, and the flash grows from, the CAD cannot say: the
//! plane is fitted to clicks and the part is off its nominal dimensions,
//! so a face 0.05 mm above the plane and one 0.05 mm below it read alike.
//!
//! The scan can: the flash's root runs along the outline it grows from,
//! and beside the other one there is none (a flash grown from the block's
//! foot lies *on* the ledge face, inside the ledge's outer edge). Each
//! candidate's outer loop is scored by the share of its length with a
//! flash point at its root: just outside the loop across its wall, near the
//! plane. The larger outline stays the path (the outer boundary of the
//! coplanar region) unless it does not carry the flash and another does.

use crate::planner::algorithms::chain::{self, Chain};
use crate::planner::algorithms::offset::{self, PlaneFrame, P2};
use crate::planner::geometry::math::{Plane, Point3, Vec3};
use crate::planner::geometry::mesh::TriMesh;
use crate::planner::geometry::spatial::KdTree;
use serde::Serialize;

/// A flash point at most this far outside a loop point (across its wall,
/// in the plane) and this far beside it (along the loop) is at its root,
/// mm. The loop is the nominal's: the real wall lies up to the tolerance
/// off it, and the flash's first points a scan spacing beyond that.
pub const ROOT_MM: f64 = 2.0;
/// A flash point this far inside a loop point still counts (the real wall
/// inside the nominal one), mm.
pub const ROOT_INSIDE_MM: f64 = 0.5;
/// A flash point this far from the plane along its normal is near it, mm
/// (the flash is a sheet of about the band's thickness at the plane).
pub const ROOT_HEIGHT_MM: f64 = 2.0;
/// A loop carries the flash when its root runs along at least this share
/// of it: most of it.
pub const CARRIES: f64 = 0.5;

/// One candidate outline: the section at the plane (offset 0), or beside
/// the face in it, this far off the face along the plane's normal; its
/// outer loop's area and the share of that loop with flash at its root.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Candidate {
    pub offset_mm: f64,
    pub area_mm2: f64,
    pub flash_share: f64,
    /// The share of the flash near the plane that lies outside the loop.
    pub outside_share: f64,
}

impl Candidate {
    /// The flash grows from this outline: its root runs along most of it,
    /// and most of the flash lies outside it (a line of labelled points
    /// along an edge is not a flash grown from it).
    pub fn carries(&self) -> bool {
        self.flash_share >= CARRIES && self.outside_share >= CARRIES
    }
}

/// Which candidate the path follows, and why.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StepChoice {
    pub candidates: Vec<Candidate>,
    /// Index into `candidates`.
    pub chosen: usize,
    /// The flash decided it (the largest outline does not carry it and
    /// the chosen one does); otherwise the largest outline was kept.
    pub by_flash: bool,
    /// The offsets are from the face's own plane (the fitted plane within
    /// the band of it across the part), not from the fitted plane.
    pub on_face: bool,
}

impl StepChoice {
    /// What the operator reads (the path stage's warnings): the step, the
    /// outline the path follows and the flash's share along each.
    pub fn note(&self) -> Option<String> {
        let c = self.candidates.get(self.chosen)?;
        let at = |o: f64| {
            if o.abs() < 1e-9 {
                "at the plane".to_string()
            } else {
                let side = if o > 0.0 { "above" } else { "below" };
                let from = if self.on_face {
                    "the face"
                } else {
                    "the plane"
                };
                format!("{:.2} mm {side} {from}", o.abs())
            }
        };
        let others: Vec<String> = (self.candidates.iter().enumerate())
            .filter(|(k, o)| *k != self.chosen && (o.area_mm2 - c.area_mm2).abs() > 1.0)
            .map(|(_, o)| {
                format!(
                    "{} ({:.0} % at its root, {:.0} % of the flash outside it, {:.0} mm²)",
                    at(o.offset_mm),
                    100.0 * o.flash_share,
                    100.0 * o.outside_share,
                    o.area_mm2
                )
            })
            .collect();
        let why = if self.by_flash {
            "the flash's, not the largest"
        } else if c.carries() {
            "the largest, and the flash's"
        } else {
            "the largest: the scan's flash does not tell which it grows from"
        };
        Some(format!(
            "the burr plane lies within {:.1} mm of a face of the CAD parallel to it (a step): the path follows the outline {} ({:.0} % of it with flash at its root, {:.0} % of the flash outside it, {:.0} mm²), {why}; the other outline(s): {}",
            chain::COPLANAR_BAND_MM,
            at(c.offset_mm),
            100.0 * c.flash_share,
            100.0 * c.outside_share,
            c.area_mm2,
            if others.is_empty() { "the same".to_string() } else { others.join(", ") }
        ))
    }
}

/// The share of `chain`'s length (resampled at 1 mm) with a point of
/// `flash` at its root ([`ROOT_MM`], [`ROOT_INSIDE_MM`], [`ROOT_HEIGHT_MM`]
/// from `plane`).
pub fn flash_share(chain: &Chain, plane: &Plane, flash: &KdTree, pts: &[Point3]) -> f64 {
    let a = plane.normal.into_inner();
    let (p, nn) = chain::resample(chain, 1.0);
    if p.is_empty() {
        return 0.0;
    }
    let reach = (ROOT_MM * ROOT_MM + ROOT_HEIGHT_MM * ROOT_HEIGHT_MM).sqrt() + 1.0;
    let hit = p
        .iter()
        .zip(&nn)
        .filter(|(q, m)| {
            let Some(m) = (*m - a * a.dot(m)).try_normalize(1e-9) else {
                return false;
            };
            let side = a.cross(&m);
            flash.radius(q, reach).iter().any(|nb| {
                let f = pts[nb.index];
                let d: Vec3 = f - *q;
                let out = d.dot(&m);
                plane.signed_distance(&f).abs() <= ROOT_HEIGHT_MM
                    && (-ROOT_INSIDE_MM..=ROOT_MM).contains(&out)
                    && d.dot(&side).abs() <= 1.0
            })
        })
        .count();
    hit as f64 / p.len() as f64
}

/// Chooses among `candidates` (each the section at an offset along the
/// plane's normal) the one the flash grows from; `flash` empty keeps the
/// largest. Returns the index and the scores.
pub fn choose(candidates: &[(f64, Vec<Chain>)], plane: &Plane, flash: &[Point3]) -> StepChoice {
    let a = plane.normal.into_inner();
    let tree = (!flash.is_empty()).then(|| KdTree::new(flash));
    let scored: Vec<Candidate> = candidates
        .iter()
        .map(|(o, cs)| {
            let outer = cs
                .iter()
                .filter(|c| c.closed)
                .max_by(|x, y| loop_area(x, &a).total_cmp(&loop_area(y, &a)));
            Candidate {
                offset_mm: *o,
                area_mm2: outer.map_or(0.0, |c| loop_area(c, &a)),
                flash_share: match (outer, &tree) {
                    (Some(c), Some(t)) => flash_share(c, plane, t, flash),
                    _ => 0.0,
                },
                outside_share: outer.map_or(0.0, |c| outside_share(&c.adapted, plane, flash)),
            }
        })
        .collect();
    // The first of the largest (the exact section wins a tie).
    let mut largest = 0;
    for (k, c) in scored.iter().enumerate() {
        if c.area_mm2 > scored[largest].area_mm2 {
            largest = k;
        }
    }
    let carrier = (0..scored.len())
        .filter(|&k| scored[k].carries())
        .max_by(|&x, &y| scored[x].flash_share.total_cmp(&scored[y].flash_share));
    let (chosen, by_flash) = match carrier {
        Some(k) if !scored[largest].carries() => (k, true),
        _ => (largest, false),
    };
    StepChoice {
        candidates: scored,
        chosen,
        by_flash,
        on_face: false,
    }
}

/// The share of the points of `flash` within [`ROOT_HEIGHT_MM`] of
/// `plane` whose projection lies outside the closed loop `pts`, or inside
/// it by at most [`ROOT_MM`] (the real wall lies up to the tolerance inside
/// the nominal one); 0 where none is near the plane.
pub fn outside_share(pts: &[Point3], plane: &Plane, flash: &[Point3]) -> f64 {
    let near: Vec<&Point3> = flash
        .iter()
        .filter(|q| plane.signed_distance(q).abs() <= ROOT_HEIGHT_MM)
        .collect();
    if near.is_empty() || pts.len() < 3 {
        return 0.0;
    }
    let l = LoopTest::new(pts, plane);
    let out = near.iter().filter(|q| !l.inside_by(q, ROOT_MM)).count();
    out as f64 / near.len() as f64
}

/// A point this close to a face in the plane is beside it, mm.
pub const BESIDE_STEP_MM: f64 = 1.0;

/// How many of `points` lie within [`BESIDE_STEP_MM`] of a face of `cad`
/// in `plane` (parallel to it within 2°, every vertex within
/// [`chain::COPLANAR_BAND_MM`]), and whether those faces look along the
/// plane's normal (their summed normals); None where none does.
pub fn beside_step(cad: &TriMesh, plane: &Plane, points: &[Point3]) -> Option<(usize, bool)> {
    use parry3d_f64::query::PointQuery;
    let a = plane.normal.into_inner();
    let cos = 2f64.to_radians().cos();
    let normals = cad.face_normals();
    let (mut faces, mut toward) = (Vec::new(), 0.0);
    for (t, n) in cad.triangles.iter().zip(&normals) {
        let near = t.iter().all(|&v| {
            plane.signed_distance(&cad.vertices[v as usize]).abs() <= chain::COPLANAR_BAND_MM
        });
        if near && n.dot(&a).abs() >= cos {
            faces.push(*t);
            toward += n.dot(&a);
        }
    }
    if faces.is_empty() || points.is_empty() {
        return None;
    }
    let query = TriMesh::new(cad.vertices.clone(), faces).to_parry().ok()?;
    let n = (points.iter())
        .filter(|p| query.distance_to_local_point(p, false) <= BESIDE_STEP_MM)
        .count();
    (n > 0).then_some((n, toward > 0.0))
}

/// What the gate's `burr_plane.outline` reads: of the `flash` points near
/// `plane` ([`ROOT_HEIGHT_MM`]) but for those in or beside a hole
/// (`holes`, closed loops), the share [`outside_share`] of the closed
/// contour `contour`, and how many there were. None where none is left.
pub fn flash_outside_path(
    contour: &[Point3],
    plane: &Plane,
    holes: &[&[Point3]],
    flash: &[Point3],
) -> Option<(f64, usize)> {
    let holes: Vec<LoopTest> = (holes.iter())
        .filter(|h| h.len() >= 3)
        .map(|h| LoopTest::new(h, plane))
        .collect();
    let near: Vec<Point3> = (flash.iter())
        .filter(|q| plane.signed_distance(q).abs() <= ROOT_HEIGHT_MM)
        .filter(|q| !holes.iter().any(|h| h.within(q, ROOT_MM)))
        .copied()
        .collect();
    if near.is_empty() || contour.len() < 3 {
        return None;
    }
    Some((outside_share(contour, plane, &near), near.len()))
}

/// A closed loop in its plane, for inside/outside tests of points
/// projected onto it.
pub struct LoopTest {
    frame: PlaneFrame,
    poly: Vec<P2>,
    grid: offset::SegmentGrid,
}

impl LoopTest {
    pub fn new(pts: &[Point3], plane: &Plane) -> Self {
        let frame = PlaneFrame::new(plane);
        let poly: Vec<P2> = pts.iter().map(|p| frame.uv(p)).collect();
        let grid = offset::SegmentGrid::new(&poly, true, ROOT_MM);
        LoopTest { frame, poly, grid }
    }
    /// `q` projects inside the loop by more than `margin`.
    pub fn inside_by(&self, q: &Point3, margin: f64) -> bool {
        let q = self.frame.uv(q);
        inside(&self.poly, q) && offset::distance(&self.grid, q, margin) > margin
    }
    /// `q` projects inside the loop or within `margin` outside it.
    pub fn within(&self, q: &Point3, margin: f64) -> bool {
        let q = self.frame.uv(q);
        inside(&self.poly, q) || offset::distance(&self.grid, q, margin) <= margin
    }
}

/// Even-odd test of `q` against the closed polygon `poly`.
fn inside(poly: &[P2], q: P2) -> bool {
    let mut c = false;
    let n = poly.len();
    for i in 0..n {
        let (a, b) = (poly[i], poly[(i + 1) % n]);
        if (a[1] > q[1]) != (b[1] > q[1]) {
            let x = a[0] + (q[1] - a[1]) / (b[1] - a[1]) * (b[0] - a[0]);
            if q[0] < x {
                c = !c;
            }
        }
    }
    c
}

fn loop_area(c: &Chain, a: &Vec3) -> f64 {
    chain::signed_area(&c.adapted, a).abs()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::algorithms::section;
    use crate::planner::geometry::math::Vec3;
    use crate::planner::synth::shapes::{build_mesh, shape, PartKind};

    fn plane_at(z: f64) -> Plane {
        Plane::from_point_normal(&Point3::new(0.0, 0.0, z), &Vec3::z()).unwrap()
    }

    /// A sheet of flash grown out from the outline of `mesh` at `z` (4 mm
    /// out, at `sheet_z`), and the outer area of that outline.
    fn flash_from(mesh: &TriMesh, z: f64, sheet_z: f64) -> (Vec<Point3>, f64) {
        grown(mesh, z, sheet_z, 1.0)
    }

    /// The same, grown `side` (1: out, -1: in, as a hole's flash grows).
    fn grown(mesh: &TriMesh, z: f64, sheet_z: f64, side: f64) -> (Vec<Point3>, f64) {
        let cs = section::section(mesh, mesh, &plane_at(z));
        let outer = cs
            .iter()
            .filter(|c| c.closed)
            .max_by(|x, y| loop_area(x, &Vec3::z()).total_cmp(&loop_area(y, &Vec3::z())))
            .unwrap();
        let (p, n) = section::resample(outer, 0.5);
        let mut flash = Vec::new();
        for (q, m) in p.iter().zip(&n) {
            let m = Vec3::new(m.x, m.y, 0.0).normalize();
            for t in [0.5, 1.5, 2.5, 3.5] {
                let f = q + m * (side * t);
                flash.push(Point3::new(f.x, f.y, sheet_z));
            }
        }
        (flash, loop_area(outer, &Vec3::z()))
    }

    fn outer_area_of(cs: &[Chain]) -> f64 {
        cs.iter()
            .filter(|c| c.closed)
            .map(|c| loop_area(c, &Vec3::z()))
            .fold(0.0, f64::max)
    }

    /// The ledge (its face at z = 10, the raised block's foot just above
    /// it), the plane 0.05 mm above the face: the CAD alone takes the
    /// larger outline, the ledge's outer edge; a flash grown from the
    /// block's foot (lying on the face) moves the path to the foot. With a
    /// line of labelled points along the outer edge as well (what a
    /// segmentation leaves on a rounded edge) the foot is still chosen.
    #[test]
    fn a_flash_lying_on_the_step_face_moves_the_path_to_the_outline_it_grows_from() {
        let mesh = build_mesh(&shape(PartKind::Ledge), 2.0).unwrap();
        let plane = plane_at(10.05);
        let (outer_cs, _) = section_by_flash_none(&mesh, &plane);
        let (_, outer) = flash_from(&mesh, 9.0, 9.0);
        assert!(
            (outer_area_of(&outer_cs) - outer).abs() < 1.0,
            "no flash: the largest"
        );
        let (mut flash, foot) = flash_from(&mesh, 10.6, 10.3);
        assert!(
            foot < 0.7 * outer,
            "the foot {foot} inside the edge {outer}"
        );
        let (edge, _) = flash_from(&mesh, 9.0, 10.0);
        flash.extend(edge.iter().step_by(4));
        let (cs, choice) = section::section_by_flash(&mesh, &mesh, &plane, &flash);
        let choice = choice.expect("a face at the plane");
        assert!(choice.by_flash, "{choice:?}");
        assert!(
            (outer_area_of(&cs) - foot).abs() < 0.05 * foot,
            "{choice:?}"
        );
        let note = choice.note().unwrap();
        assert!(note.contains("the flash's, not the largest"), "{note}");
    }

    /// The same ledge, the plane 0.05 mm below its face and the flash grown
    /// from the outer edge: the outer outline stays, and a flash that does
    /// not say (none near the plane) keeps the largest too.
    #[test]
    fn a_flash_beyond_the_outer_edge_keeps_the_outer_outline() {
        let mesh = build_mesh(&shape(PartKind::Ledge), 2.0).unwrap();
        let plane = plane_at(9.95);
        let (flash, outer) = flash_from(&mesh, 9.0, 9.95);
        let (cs, choice) = section::section_by_flash(&mesh, &mesh, &plane, &flash);
        let choice = choice.unwrap();
        assert!(
            !choice.by_flash && choice.candidates[choice.chosen].carries(),
            "{choice:?}"
        );
        assert!((outer_area_of(&cs) - outer).abs() < 0.05 * outer);
        let far: Vec<Point3> = flash
            .iter()
            .map(|q| q + Vec3::new(0.0, 0.0, 30.0))
            .collect();
        let (cs, choice) = section::section_by_flash(&mesh, &mesh, &plane, &far);
        assert!(!choice.unwrap().by_flash);
        assert!((outer_area_of(&cs) - outer).abs() < 0.05 * outer);
    }

    fn section_by_flash_none(mesh: &TriMesh, plane: &Plane) -> (Vec<Chain>, Option<StepChoice>) {
        section::section_by_flash(mesh, mesh, plane, &[])
    }

    #[test]
    fn points_in_a_loop_and_beside_it() {
        let sq: Vec<Point3> = [[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]]
            .iter()
            .map(|p| Point3::new(p[0], p[1], 0.0))
            .collect();
        let l = LoopTest::new(&sq, &plane_at(0.0));
        assert!(l.inside_by(&Point3::new(5.0, 5.0, 0.0), 2.0));
        assert!(!l.inside_by(&Point3::new(1.0, 5.0, 0.0), 2.0));
        assert!(l.within(&Point3::new(11.0, 5.0, 0.0), 2.0));
        assert!(!l.within(&Point3::new(13.0, 5.0, 0.0), 2.0));
        let f = [Point3::new(5.0, 5.0, 0.0), Point3::new(12.0, 5.0, 0.0)];
        assert!((outside_share(&sq, &plane_at(0.0), &f) - 0.5).abs() < 1e-12);
    }

    /// The gate's reading on the ledge with the flash on its face: the
    /// ledge's outer edge as the path has nearly all of the flash inside
    /// it, the block's foot nearly none; a hole's flash is not counted.
    #[test]
    fn the_flash_inside_a_path_along_the_wrong_outline_is_read() {
        let mesh = build_mesh(&shape(PartKind::Ledge), 2.0).unwrap();
        let plane = plane_at(10.05);
        let outline = |z: f64| {
            let cs = section::section(&mesh, &mesh, &plane_at(z));
            let c = cs.into_iter().find(|c| c.closed).unwrap();
            section::resample(&c, 1.0).0
        };
        let (edge, foot) = (outline(9.0), outline(10.6));
        let (flash, _) = flash_from(&mesh, 10.6, 10.3);
        let (wrong, n) = flash_outside_path(&edge, &plane, &[], &flash).unwrap();
        assert!(wrong < 0.1 && n == flash.len(), "{wrong}");
        let (right, _) = flash_outside_path(&foot, &plane, &[], &flash).unwrap();
        assert!(right > 0.95, "{right}");
        // A flash grown into the foot's loop read as a hole's: not counted.
        let (into, _) = grown(&mesh, 10.6, 10.3, -1.0);
        assert!(flash_outside_path(&edge, &plane, &[&foot], &into).is_none());
        let mut both = into.clone();
        both.extend(flash_from(&mesh, 9.0, 10.0).0);
        let (share, n) = flash_outside_path(&edge, &plane, &[&foot], &both).unwrap();
        assert!(share > 0.95 && n < both.len(), "{share} {n}");
    }

    /// The ledge's outer edge lies beside its face (which looks along the
    /// plane's normal, toward the spindle); a plane through the plate's
    /// middle has no face beside it.
    #[test]
    fn contact_points_beside_a_face_in_the_plane_are_counted() {
        let mesh = build_mesh(&shape(PartKind::Ledge), 2.0).unwrap();
        let (edge, _) = grown(&mesh, 9.0, 9.95, 0.0);
        let (n, toward) = beside_step(&mesh, &plane_at(9.95), &edge).unwrap();
        assert!(n == edge.len() && toward, "{n} of {}", edge.len());
        assert!(beside_step(&mesh, &plane_at(5.0), &edge).is_none());
    }

    /// The outlines are cut beside the face's own plane where the fitted
    /// plane stays within the band of it across the part (tilted 0.2°, 0.2
    /// mm over the ledge's half-length), and beside the fitted plane where
    /// it leaves the band (tilted 1°: a face near one end only).
    #[test]
    fn the_face_plane_is_used_only_where_the_fitted_plane_stays_near_it() {
        let mesh = build_mesh(&shape(PartKind::Ledge), 2.0).unwrap();
        let tilted = |deg: f64| {
            let t = deg.to_radians();
            Plane::from_point_normal(
                &Point3::new(0.0, 0.0, 9.95),
                &Vec3::new(t.sin(), 0.0, t.cos()),
            )
            .unwrap()
        };
        let (_, c) = section::section_by_flash(&mesh, &mesh, &tilted(0.2), &[]);
        assert!(c.unwrap().on_face);
        let (_, c) = section::section_by_flash(&mesh, &mesh, &tilted(1.0), &[]);
        assert!(!c.unwrap().on_face);
    }
}
