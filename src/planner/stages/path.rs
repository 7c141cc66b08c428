//! The path stage (Zhou 2025 §2.1.3): the contact contour where the burr
//! growth plane cuts the adapted CAD, the tool centre point path of a
//! cylindrical rotary file along it, smoothed, with orientations.
//!
//! 1. **Contour.** The plane (part frame, fitted to the picks and the scan,
//!    turned parallel to the flash's flat faces)
//!    cuts the method's adapted mesh (the nominal CAD with every vertex moved
//!    by the method's displacement field; the same topology), chained into
//!    loops ([`TriMesh::section_chains`]). Every crossing keeps its edge and
//!    parameter, so it also names the *nominal* point `x` it came from. The
//!    loop of largest area is the deburring path; the others (holes) are
//!    listed. A plane that contains CAD faces (a flange face, a rim) is cut
//!    just above and just below them and the larger outer loop kept: the
//!    outer boundary of the coplanar region. The loop runs counter-clockwise
//!    about the plane normal and is resampled at `spacing_mm`.
//! 2. **Adaptation.** Each contact point is `x' = x + V(x)` (projected onto
//!    the plane, a second-order correction), and its normal is the wall's
//!    nominal normal carried by the field's gradient, `n' ∝ (I + J)^-T n`,
//!    projected into the plane, normalised and averaged over ±1 mm of
//!    contour (the CAD's facets would otherwise make it jump).
//! 3. **Tool.** The file's axis is the plane normal (the tool comes from the
//!    side the normal points to: robot +Z); the tool centre point (the tip)
//!    is `x_c = x' + r n' + (offset - h/2) a`, so the contact band of height
//!    `h` is centred `offset` above the plane. The TCP path is smoothed by a
//!    cubic smoothing spline (periodic for a closed loop) as far as
//!    `smoothing_max_dev_mm` allows. The tool frame has z along `-a` (into
//!    the part's side) and a fixed x in the plane: the rotation about the
//!    tool axis is constant along the path, and so is the orientation.

use crate::planner::algorithms::nicp::Field;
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

/// Every piece of the section of `adapted` (same topology as `nominal`) by
/// `plane`, with the coplanar-face rule of the module docs.
fn section(adapted: &TriMesh, nominal: &TriMesh, plane: &Plane) -> Vec<Chain> {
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
    let outer = |cs: &[Chain]| {
        cs.iter()
            .filter(|c| c.closed)
            .map(|c| signed_area(&c.adapted, &n).abs())
            .fold(0.0, f64::max)
    };
    if outer(&above) > outer(&below) {
        above
    } else {
        below
    }
}

/// Arc-length resampling of a chain at (nearly) `spacing_mm`, interpolating
/// the nominal points and normals with the same parameter.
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
    if p.smoothing_max_dev_mm < 0.0 {
        return bad("smoothing_max_dev_mm must be >= 0");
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

/// The path stage.
pub fn run(input: &PathInput, p: &PathParams, progress: &Progress) -> Result<PathOutput> {
    let d = input.deform;
    validate(p)?;
    let t0 = std::time::Instant::now();
    progress.report(Stage::Path, 0.0, "cutting the adapted CAD with the plane");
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
    let chains = section(&m.mesh, cad, &plane);
    if chains.is_empty() {
        return Err(Error::invalid(
            "path: the burr plane does not cut the adapted CAD (check the picked points: they must lie on the parting line)",
        ));
    }
    let (chain, others, open_only) = pick_path(chains, &a)?;
    if open_only {
        warnings.push(
            "the burr plane cuts the CAD in open pieces only (is the mesh closed?): the longest is the path".into(),
        );
    }
    let closed = chain.closed;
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
    let (displacement, contact, carried) = adapt(&m.field, &plane, &nominal, &nominal_n);
    let normal = outward_normals(&contact, carried, closed, &a, p.spacing_mm, &mut warnings);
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
        tcp: sm.points,
        orientation,
        smoothing: SmoothingReport {
            lambda: sm.lambda,
            max_dev_mm: sm.max_dev_mm,
            rms_dev_mm: sm.rms_dev_mm,
        },
        others,
        length_mm,
        warnings,
        seconds: t0.elapsed().as_secs_f64(),
    })
}

/// The nominal contour moved by the field: each point's displacement
/// `V(x)`, the adapted contact point (projected onto the plane) and the wall
/// normal carried by the field's gradient (in the plane, not normalised).
fn adapt(
    field: &Field,
    plane: &Plane,
    nominal: &[Point3],
    nominal_n: &[Vec3],
) -> (Vec<Vec3>, Vec<Point3>, Vec<Vec3>) {
    let a = plane.normal.into_inner();
    let n = nominal.len();
    let mut displacement = Vec::with_capacity(n);
    let mut contact = Vec::with_capacity(n);
    let mut carried = Vec::with_capacity(n);
    for (x, nx) in nominal.iter().zip(nominal_n) {
        let (v, j) = field.with_gradient(x);
        displacement.push(v);
        contact.push(plane.project(&(x + v)));
        let f = Matrix3::identity() + j;
        let nn = f
            .try_inverse()
            .map(|inv| inv.transpose() * nx)
            .unwrap_or(*nx);
        carried.push(nn - a * a.dot(&nn));
    }
    (displacement, contact, carried)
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
