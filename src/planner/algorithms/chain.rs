//! A chain of section crossings and what is measured on it: the pieces
//! the section ([`section`](crate::planner::algorithms::section)) and the
//! step test ([`step_outline`](crate::planner::algorithms::step_outline))
//! share.

use crate::planner::geometry::math::{Point3, Vec3};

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

pub fn polyline_length(points: &[Point3], closed: bool) -> f64 {
    let open: f64 = points.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
    match (closed, points.first(), points.last()) {
        (true, Some(a), Some(b)) => open + (a - b).norm(),
        _ => open,
    }
}

/// One chain of crossings as (adapted point, nominal point, nominal normal).
pub struct Chain {
    pub closed: bool,
    pub adapted: Vec<Point3>,
    pub nominal: Vec<Point3>,
    pub normal: Vec<Vec3>,
}

/// A face parallel to the plane (within 2°) that lies within this much of
/// it is taken as on it: the plane is fitted to the scan and the part is
/// off its nominal dimensions, so which side of a face this close the
/// real parting plane lies is not known (issue 22: a ledge face 0.05 mm
/// above the plane, cut on the wrong side, gave the raised block's outline
/// 6 mm inside the flash), mm.
pub const COPLANAR_BAND_MM: f64 = 0.5;

/// Arc-length resampling of a chain at (nearly) `spacing_mm`, interpolating
/// the nominal points and normals with the same parameter.
pub fn resample(c: &Chain, spacing_mm: f64) -> (Vec<Point3>, Vec<Vec3>) {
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
