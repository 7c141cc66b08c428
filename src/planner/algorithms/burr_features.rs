//! Burr segmentation (Zhou, Sun, Luo 2025 §2.1.2): the scan points in a band
//! around the burr growth plane, their features against the closest point of
//! the (deformed) CAD, and the criterion `B = w1*f_dist + w2*f_normal > B_thr`.

use crate::planner::core::error::Result;
use crate::planner::geometry::math::{Plane, Point3, Vec3};
use crate::planner::geometry::mesh::TriMesh;
use crate::planner::geometry::normals::{local_frames_in, Orientation};
use crate::planner::geometry::spatial::KdTree;
use parry3d_f64::query::PointQueryWithLocation;
use rayon::prelude::*;

/// Indices of the points within `half_width_mm` of the plane.
pub fn band(points: &[Point3], plane: &Plane, half_width_mm: f64) -> Vec<u32> {
    points
        .par_iter()
        .enumerate()
        .filter(|(_, p)| plane.signed_distance(p).abs() <= half_width_mm)
        .map(|(i, _)| i as u32)
        .collect()
}

/// The warning for an empty band (`None` where it has points): how far the
/// nearest scan point lies from the plane.
pub fn empty_band(
    band: &[u32],
    points: &[Point3],
    plane: &Plane,
    half_width_mm: f64,
) -> Option<String> {
    if !band.is_empty() {
        return None;
    }
    let nearest = points
        .iter()
        .map(|p| plane.signed_distance(p).abs())
        .fold(f64::INFINITY, f64::min);
    Some(format!(
        "no scan points within ±{half_width_mm} mm of the burr plane (the nearest is {nearest:.1} mm from it): no burr found; check the picked points"
    ))
}

/// The features of the band points (Zhou 2025 eq. 1-2).
#[derive(Debug, Clone, Default)]
pub struct BurrFeatures {
    /// Scan indices of the band points.
    pub band: Vec<u32>,
    /// `f_dist = |p - q|`, mm (infinite where unmatched).
    pub f_dist: Vec<f64>,
    /// `f_normal = 1 - n_p·n_q` (oriented) or `1 - |n_p·n_q|`.
    pub f_normal: Vec<f64>,
    /// A CAD point within the correspondence limit was found.
    pub matched: Vec<bool>,
    /// Whether the normals were oriented (see [`crate::planner::model::params::SegmentParams`]).
    pub oriented: bool,
    /// The outward normal of the CAD face matched (zero where unmatched):
    /// which way is out of the part at each band point.
    pub cad_normal: Vec<Vec3>,
}

impl BurrFeatures {
    /// `B = w1*f_dist + w2*f_normal` per band point (0 where unmatched).
    pub fn score(&self, w1: f64, w2: f64) -> Vec<f64> {
        (0..self.band.len())
            .map(|i| {
                if self.matched[i] {
                    w1 * self.f_dist[i] + w2 * self.f_normal[i]
                } else {
                    0.0
                }
            })
            .collect()
    }
    /// Burr points: matched band points with `B > b_thr`.
    pub fn mask(&self, w1: f64, w2: f64, b_thr: f64) -> Vec<bool> {
        self.score(w1, w2)
            .iter()
            .zip(&self.matched)
            .map(|(b, m)| *m && *b > b_thr)
            .collect()
    }
}

/// Scan normals of the band points from their `k` nearest neighbours in the
/// whole scan (`tree` indexes `points`), toward each point's sensor when
/// `sensors` (one per scan point) is given, else away from `centre`.
/// Degenerate neighbourhoods give a zero normal.
pub fn band_normals(
    points: &[Point3],
    tree: &KdTree,
    band: &[u32],
    k: usize,
    sensors: Option<&[Point3]>,
    centre: Point3,
) -> Result<Vec<Vec3>> {
    if band.len() < 3 {
        return Ok(vec![Vec3::zeros(); band.len()]);
    }
    let q: Vec<Point3> = band.iter().map(|&i| points[i as usize]).collect();
    let s: Option<Vec<Point3>> = sensors.map(|s| band.iter().map(|&i| s[i as usize]).collect());
    let orient = match &s {
        Some(s) => Orientation::TowardEach(s),
        None => Orientation::AwayFrom(centre),
    };
    Ok(local_frames_in(&q, tree, k, orient)?.normals)
}

/// Features of the band points against `cad` (its closest point within
/// `max_correspondence_mm` and that face's normal). The band points lie
/// within `half_width_mm` of `plane`, so only the faces that reach into the
/// band widened by the correspondence limit can hold such a closest point:
/// the query index is built over those alone (a tenth of a part's faces,
/// and the index build is most of the cost of a round).
#[allow(clippy::too_many_arguments)]
pub fn features(
    points: &[Point3],
    band: &[u32],
    normals: &[Vec3],
    cad: &TriMesh,
    plane: &Plane,
    half_width_mm: f64,
    max_correspondence_mm: f64,
    oriented: bool,
) -> Result<BurrFeatures> {
    let reach = half_width_mm + max_correspondence_mm;
    let dist: Vec<f64> = cad
        .vertices
        .par_iter()
        .map(|v| plane.signed_distance(v))
        .collect();
    let faces: Vec<u32> = (0..cad.triangles.len() as u32)
        .filter(|&f| {
            let t = cad.triangles[f as usize];
            let d = t.map(|v| dist.get(v as usize).copied().unwrap_or(f64::NAN));
            let (lo, hi) = (d[0].min(d[1]).min(d[2]), d[0].max(d[1]).max(d[2]));
            lo <= reach && hi >= -reach
        })
        .collect();
    if band.is_empty() || faces.is_empty() {
        return Ok(BurrFeatures {
            band: band.to_vec(),
            f_dist: vec![f64::INFINITY; band.len()],
            f_normal: vec![0.0; band.len()],
            matched: vec![false; band.len()],
            oriented,
            cad_normal: vec![Vec3::zeros(); band.len()],
        });
    }
    let near = TriMesh::new(
        cad.vertices.clone(),
        faces.iter().map(|&f| cad.triangles[f as usize]).collect(),
    );
    let cad_query = near.to_parry()?;
    let face_normals = near.face_normals();
    let per: Vec<(f64, f64, bool, Vec3)> = band
        .par_iter()
        .zip(normals)
        .with_min_len(256)
        .map(|(&i, np)| {
            let p = points[i as usize];
            match cad_query.project_local_point_and_get_location_with_max_dist(
                &p,
                false,
                max_correspondence_mm,
            ) {
                Some((proj, (tri, _))) => {
                    let nq = face_normals
                        .get(tri as usize)
                        .copied()
                        .unwrap_or_else(Vec3::z);
                    let d = np.dot(&nq);
                    let f_normal = if np.norm_squared() == 0.0 {
                        // No normal (degenerate neighbourhood): rely on distance.
                        0.0
                    } else if oriented {
                        1.0 - d
                    } else {
                        1.0 - d.abs()
                    };
                    ((proj.point - p).norm(), f_normal, true, nq)
                }
                None => (f64::INFINITY, 0.0, false, Vec3::zeros()),
            }
        })
        .collect();
    Ok(BurrFeatures {
        band: band.to_vec(),
        f_dist: per.iter().map(|x| x.0).collect(),
        f_normal: per.iter().map(|x| x.1).collect(),
        matched: per.iter().map(|x| x.2).collect(),
        oriented,
        cad_normal: per.iter().map(|x| x.3).collect(),
    })
}
