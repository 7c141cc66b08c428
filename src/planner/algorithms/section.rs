//! The section of a CAD mesh by the burr plane and its loops (Zhou 2025
//! §2.1.3): the plane cuts the *nominal* CAD, chained into loops
//! ([`TriMesh::section_chains`]); a plane that contains CAD faces, or lies
//! within [`COPLANAR_BAND_MM`] of faces parallel to it, is cut just beyond
//! them, on the faces' own plane, and the larger outer loop kept (the outer
//! boundary of the coplanar region) unless the scan's flash grows from the
//! other ([`step_outline`]). The loop of largest area is the deburring path, counter-clockwise
//! about the plane normal, started at a given point and resampled by arc
//! length; the other pieces are listed.

pub use crate::planner::algorithms::chain::{
    polyline_length, resample, signed_area, Chain, COPLANAR_BAND_MM,
};
use crate::planner::algorithms::step_outline::{self, StepChoice};
use crate::planner::core::error::{Error, Result};
use crate::planner::geometry::math::{Plane, Point3, Vec3};
use crate::planner::geometry::mesh::{SectionChain, TriMesh};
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
/// the sections just beyond the band on either side of the faces' own plane
/// are cut too and the one with the largest outer loop kept (its points
/// then lie up to the band off the plane; the adaptation slides them along
/// the wall onto it).
pub fn section(adapted: &TriMesh, nominal: &TriMesh, plane: &Plane) -> Vec<Chain> {
    section_by_flash(adapted, nominal, plane, &[]).0
}

/// [`section`], where a face lies in the plane, choosing the candidate the
/// scan's `flash` (part frame) grows from
/// ([`step_outline`](crate::planner::algorithms::step_outline)); the
/// choice, where there was one.
pub fn section_by_flash(
    adapted: &TriMesh,
    nominal: &TriMesh,
    plane: &Plane,
    flash: &[Point3],
) -> (Vec<Chain>, Option<StepChoice>) {
    let exact = section_at(adapted, nominal, plane);
    let Some((face, centroid)) = face_plane(adapted, plane) else {
        return (exact, None);
    };
    // Cut beside the face's own plane, not the fitted one shifted: the
    // fitted plane is off the CAD's face by the picks' and the pose's tilt
    // (0.2-0.3° is 0.4-0.6 mm across a 110 mm ledge), and tilted across
    // the face its sections mix the outlines on either side.
    // Where the fitted plane leaves the band about the face across the
    // part (tilted more than the band over its extent: a face near one
    // end only), the step is not at the plane everywhere: the fitted plane
    // itself is shifted, as before.
    let off_face = (exact.iter().flat_map(|c| &c.adapted))
        .map(|q| face.signed_distance(q).abs())
        .fold(0.0, f64::max);
    let on_face = off_face <= COPLANAR_BAND_MM;
    let base = if on_face { face } else { *plane };
    let m = base.normal.into_inner();
    // The plane's own side of the face stands for itself: where the exact
    // cut lies wholly on that side, it is that side's outline as the plane
    // cuts it (on a wall that rounds or leans into the face, the outline the
    // flash grows from, not the one a band away); where it meets or crosses
    // the face (tilted across it), that side is cut parallel to the face at
    // the plane's height over the face's centroid. The other side is cut
    // just beyond the band: the real face may lie anywhere within it.
    let near = on_face
        .then(|| plane_side(&exact, &face, &centroid, plane))
        .flatten();
    let mut candidates = vec![(0.0, exact)];
    for side in [-1.0, 1.0] {
        let offset = match near {
            Some(n) if n.side == side && n.wholly => continue,
            Some(n) if n.side == side => n.height_mm,
            _ => side * 1.01 * COPLANAR_BAND_MM,
        };
        if let Ok(shifted) = Plane::from_point_normal(&(base.origin() + m * offset), &m) {
            candidates.push((offset, section_at(adapted, nominal, &shifted)));
        }
    }
    // A cut that crosses the face mixes the outlines either side of it: it
    // is no candidate where a cut parallel to the face stands for its side.
    if near.is_some_and(|n| !n.wholly) && candidates.len() > 1 {
        candidates.remove(0);
    }
    let mut choice = step_outline::choose(&candidates, plane, flash);
    choice.on_face = on_face;
    let chains = candidates.swap_remove(choice.chosen).1;
    (chains, Some(choice))
}

/// A cut's points this far off a face's plane lie on one side of it, and
/// a plane this far over a face is not on it, mm.
const OFF_FACE_MM: f64 = 1e-3;

/// Where a plane lies against a face in it.
#[derive(Debug, Clone, Copy)]
struct PlaneSide {
    /// -1 below the face (along its normal), 1 above.
    side: f64,
    /// The plane's height over the face at the face's centroid, mm.
    height_mm: f64,
    /// Every point of the plane's exact cut lies on that side.
    wholly: bool,
}

/// The side of `face` that `plane` lies on (at the face's centroid) and
/// whether its exact `cut` stays there; None where the plane passes
/// through the face's `centroid`.
fn plane_side(cut: &[Chain], face: &Plane, centroid: &Point3, plane: &Plane) -> Option<PlaneSide> {
    let m = face.normal.into_inner();
    let along = plane.normal.dot(&m);
    if along.abs() < 1e-6 {
        return None;
    }
    let height_mm = -plane.signed_distance(centroid) / along;
    if height_mm.abs() <= OFF_FACE_MM {
        return None;
    }
    let side = height_mm.signum();
    let wholly = cut
        .iter()
        .flat_map(|c| &c.adapted)
        .all(|q| side * face.signed_distance(q) > OFF_FACE_MM);
    Some(PlaneSide {
        side,
        height_mm,
        wholly,
    })
}

/// The plane of the faces of `mesh` parallel to `plane` (within 2°) with
/// every vertex within [`COPLANAR_BAND_MM`] of it: their area-weighted
/// plane (through their centroid, its normal turned to `plane`'s side) and
/// that centroid. None without such faces.
fn face_plane(mesh: &TriMesh, plane: &Plane) -> Option<(Plane, Point3)> {
    let n = plane.normal.into_inner();
    let cos = 2f64.to_radians().cos();
    let (mut c, mut m, mut area) = (Vec3::zeros(), Vec3::zeros(), 0.0);
    for t in &mesh.triangles {
        let [a, b, d] = t.map(|v| mesh.vertices[v as usize]);
        let cross = (b - a).cross(&(d - a));
        let w = 0.5 * cross.norm();
        let Some(fnrm) = cross.try_normalize(1e-12) else {
            continue;
        };
        let near = [a, b, d]
            .iter()
            .all(|q| plane.signed_distance(q).abs() <= COPLANAR_BAND_MM);
        if near && fnrm.dot(&n).abs() >= cos {
            c += (a.coords + b.coords + d.coords) * (w / 3.0);
            m += fnrm * (w * fnrm.dot(&n).signum());
            area += w;
        }
    }
    if area <= 0.0 {
        return None;
    }
    let centroid = Point3::from(c / area);
    let face = Plane::from_point_normal(&centroid, &m.try_normalize(1e-12)?).ok()?;
    Some((face, centroid))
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

/// A closed chain started at its point nearest `q` (on the adapted
/// polyline; the nominal points and normals interpolated alike).
pub fn start_near(c: Chain, q: &Point3) -> Chain {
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

/// The deburring path among the section's pieces: the closed loop of
/// largest area (counter-clockwise about `a`), or the longest open piece
/// when nothing closes (then `true`); and the other pieces.
pub fn pick_path(chains: Vec<Chain>, a: &Vec3) -> Result<(Chain, Vec<SectionLoop>, bool)> {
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

/// A contour: points, outward in-plane normals, closed, the other loops.
pub type Contour = (Vec<Point3>, Vec<Vec3>, bool, Vec<SectionLoop>);

/// The contact contour of `mesh` (no adaptation) by `plane`: the outer
/// loop's points, counter-clockwise about the plane normal, resampled, with
/// their outward wall normals in the plane; and the other loops. The same
/// rules as the stage (coplanar faces, largest loop).
pub fn contour(mesh: &TriMesh, plane: &Plane, spacing_mm: f64) -> Result<Contour> {
    contour_by_flash(mesh, plane, spacing_mm, &[])
}

/// [`contour`], a step at the plane decided by the scan's `flash` (part
/// frame, [`section_by_flash`]).
pub fn contour_by_flash(
    mesh: &TriMesh,
    plane: &Plane,
    spacing_mm: f64,
    flash: &[Point3],
) -> Result<Contour> {
    let a = plane.normal.into_inner();
    let chains = section_by_flash(mesh, mesh, plane, flash).0;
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

/// The nominal contour the path follows: the plane's section of the
/// nominal CAD, its outer loop started at `start` (the first pick, part
/// frame) and resampled; the other loops.
pub struct NominalCut {
    pub nominal: Vec<Point3>,
    pub nominal_n: Vec<Vec3>,
    pub closed: bool,
    pub others: Vec<SectionLoop>,
    /// Where a face lies in the plane: the candidate outlines and which
    /// one the flash grows from.
    pub step: Option<StepChoice>,
}

/// Why a plane cuts nothing: how far it passes the located CAD and on
/// which side, so the operator knows whether to look at the picks or at the
/// pose.
fn misses(cad: &TriMesh, plane: &Plane) -> String {
    let d: Vec<f64> = cad
        .vertices
        .iter()
        .map(|v| plane.signed_distance(v))
        .collect();
    let (lo, hi) = d
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
            (lo.min(*x), hi.max(*x))
        });
    let gap = if lo > 0.0 {
        format!(": it passes {lo:.2} mm below the located CAD (every CAD point lies above it, along the plane's normal)")
    } else if hi < 0.0 {
        format!(": it passes {:.2} mm above the located CAD (every CAD point lies below it, along the plane's normal)", -hi)
    } else {
        String::new()
    };
    format!(
        "path: the burr plane does not cut the CAD{gap}; the picked points must lie on the parting line, and the part must be located right (its pose on a near-symmetric or a wrongly located part can put the plane beside it)"
    )
}

pub fn cut_nominal(
    cad: &TriMesh,
    plane: &Plane,
    start: Option<Point3>,
    spacing_mm: f64,
    flash: &[Point3],
    warnings: &mut Vec<String>,
) -> Result<NominalCut> {
    let a = plane.normal.into_inner();
    let (chains, step) = section_by_flash(cad, cad, plane, flash);
    warnings.extend(step.as_ref().and_then(StepChoice::note));
    if chains.is_empty() {
        return Err(Error::invalid(misses(cad, plane)));
    }
    let (chain, others, open_only) = pick_path(chains, &a)?;
    if open_only {
        warnings.push(
            "the burr plane cuts the CAD in open pieces only (is the mesh closed?): the longest is the path".into(),
        );
    }
    let closed = chain.closed;
    let chain = match start {
        Some(q) if closed => start_near(chain, &q),
        _ => chain,
    };
    let (nominal, nominal_n) = resample(&chain, spacing_mm);
    let n = nominal.len();
    if n < 3 {
        return Err(Error::invalid(format!(
            "path: the contact contour has {n} points at {} mm spacing: too short to plan",
            spacing_mm
        )));
    }
    Ok(NominalCut {
        nominal,
        nominal_n,
        closed,
        others,
        step,
    })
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

    #[test]
    fn a_plane_beside_the_cad_says_how_far_and_on_which_side() {
        let m = flange(40.0, 20.0, 10.0, 5.0, 3.0);
        let mut w = Vec::new();
        // 2.5 mm under the plate's underside (z = -3), normal up.
        let pl = Plane::from_point_normal(&Point3::new(0.0, 0.0, -5.5), &Vec3::z()).unwrap();
        let e = cut_nominal(&m, &pl, None, 1.0, &[], &mut w)
            .err()
            .unwrap()
            .to_string();
        assert!(
            e.contains("does not cut the CAD: it passes 2.50 mm below"),
            "{e}"
        );
        // 1.5 mm over the box's top (z = 10).
        let pl = Plane::from_point_normal(&Point3::new(0.0, 0.0, 11.5), &Vec3::z()).unwrap();
        let e = cut_nominal(&m, &pl, None, 1.0, &[], &mut w)
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("it passes 1.50 mm above"), "{e}");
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

    /// The idler riser (a real CAD): its base plate's top face at z = 6.35
    /// with a 0.79 mm round at its edge, the riser standing on it. A plane
    /// 0.05 mm under the face cuts the round: that cut is the path, not
    /// the one a band under the face (0.3 mm farther out on average, nearer
    /// where the round meets the plate's wall). Tilted 0.3° across the face (over it at one
    /// corner), the plane's side is cut parallel to the face at the plane's
    /// height over the face's centroid.
    #[test]
    fn a_plane_under_a_rounded_face_keeps_its_own_cut() {
        let path = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("../shared/data/cad/trimesh_idler_riser.STL");
        let Ok(cad) = crate::planner::io::load_mesh(&path, crate::planner::io::Units::In) else {
            panic!("{} does not load", path.display());
        };
        let cad = cad.data;
        let z = Vec3::z();
        let flat = |h: f64| Plane::from_point_normal(&Point3::new(0.0, 0.0, h), &z).unwrap();
        let at = |h: f64| outer_area(&section_at(&cad, &cad, &flat(h)), &z);
        let (cut, choice) = section_by_flash(&cad, &cad, &flat(6.30), &[]);
        let choice = choice.expect("a face in the plane");
        assert!(
            (outer_area(&cut, &z) - at(6.30)).abs() < 1.0,
            "{} vs the cut at 6.30 {} (a band under the face: {}); {choice:?}",
            outer_area(&cut, &z),
            at(6.30),
            at(6.35 - 0.505)
        );
        assert!(
            at(6.35 - 0.505) > at(6.30) + 50.0,
            "the round widens the plate: {} {}",
            at(6.35 - 0.505),
            at(6.30)
        );
        // Tilted about the centroid of the face, 0.15 mm under it there.
        let (_, centroid) = face_plane(&cad, &flat(6.30)).unwrap();
        let t = 0.3f64.to_radians();
        let n = Vec3::new(t.sin() * 0.7, t.sin() * 0.7, 1.0).normalize();
        let tilted = Plane::from_point_normal(&(centroid - z * 0.15), &n).unwrap();
        let over = (cad.vertices.iter())
            .filter(|v| (v.z - 6.35).abs() < 1e-6)
            .any(|v| tilted.signed_distance(v) < 0.0);
        assert!(over, "the tilted plane passes over the face somewhere");
        let (cut, choice) = section_by_flash(&cad, &cad, &tilted, &[]);
        let c = choice.unwrap();
        let chosen = &c.candidates[c.chosen];
        assert!((chosen.offset_mm + 0.15).abs() < 0.01, "{c:?}");
        assert!((outer_area(&cut, &z) - at(6.20)).abs() < 2.0, "{c:?}");
    }
}
