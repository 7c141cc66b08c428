//! The nominal contour carried onto the real part (Zhou 2025 §2.1.3, the
//! adaptation): each nominal contour point slides along its wall to where
//! the displacement field puts it on the burr plane, and its wall normal is
//! carried by the field's gradient; then the contour's outward normals and
//! the contact contour refined on the scanned wall ([`contact_contour`]).

use crate::planner::algorithms::nicp::Field;
use crate::planner::algorithms::scan_wall::WallSources;
use crate::planner::algorithms::section::{polyline_length, NominalCut};
use crate::planner::algorithms::wall::{self, WallRefinement};
use crate::planner::geometry::math::{Plane, Point3, Vec3};
use crate::planner::model::params::PathParams;
use nalgebra::Matrix3;

/// Largest slide along the wall to the plane (the module docs), mm.
const MAX_WALL_SLIDE_MM: f64 = 3.0;

/// The nominal contour moved by the field: the nominal
/// point `x*` each contact point comes from (slid along its wall), its
/// displacement `V(x*)`, the adapted contact point (on the plane) and the
/// wall normal carried by the field's gradient (in the plane, not
/// normalised). `nominal_n` are the walls' 3D face normals.
pub fn adapt(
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
pub fn outward_normals(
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

/// The contact contour on the real part (`scan`: the burr-free prepared
/// points and normals the wall is refined on): the nominal points slid along their
/// walls (`nominal`), their displacement, the contact points refined on the
/// scanned wall, their outward normals and arc length.
#[derive(Clone)]
pub struct Contact {
    pub nominal: Vec<Point3>,
    pub displacement: Vec<Vec3>,
    pub contact: Vec<Point3>,
    pub normal: Vec<Vec3>,
    pub wall: WallRefinement,
    pub s_mm: Vec<f64>,
    pub length_mm: f64,
}

pub fn contact_contour(
    field: &Field,
    plane: &Plane,
    cut: &NominalCut,
    scan: &WallSources,
    p: &PathParams,
    warnings: &mut Vec<String>,
) -> Contact {
    let (a, closed) = (plane.normal.into_inner(), cut.closed);
    let (nominal, displacement, mut contact, carried) =
        adapt(field, plane, &cut.nominal, &cut.nominal_n, closed);
    let normal = outward_normals(&contact, carried, closed, &a, p.spacing_mm, warnings);
    let max = p.wall_refine_max_mm;
    let wall = if max > 0.0 && !scan.points.is_empty() {
        let off = scan.refinement_offsets(&contact, &normal, &a, max);
        wall::refine(&mut contact, &normal, &off, closed, max)
    } else {
        WallRefinement {
            of: contact.len(),
            ..Default::default()
        }
    };
    if wall.of > 0 && wall.measured * 2 < wall.of && p.wall_refine_max_mm > 0.0 {
        warnings.push(format!(
            "the scan shows the wall beside only {} of {} contact points: the rest follow the adapted CAD alone",
            wall.measured, wall.of
        ));
    }
    let mut s_mm = Vec::with_capacity(contact.len());
    let mut acc = 0.0;
    for i in 0..contact.len() {
        if i > 0 {
            acc += (contact[i] - contact[i - 1]).norm();
        }
        s_mm.push(acc);
    }
    let length_mm = polyline_length(&contact, closed);
    Contact {
        nominal,
        displacement,
        contact,
        normal,
        wall,
        s_mm,
        length_mm,
    }
}
