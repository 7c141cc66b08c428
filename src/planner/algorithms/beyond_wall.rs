//! Flash the burr criterion misses: the end face of a short flash. Its
//! normal lies across the tool axis like the wall's, and it stands less
//! than `B_thr` off a CAD the round before deformed toward it, so
//! `B = w1*|p-q| + w2*(1 - n_p·n_q)` keeps it as part. Left in the data,
//! it pulls the template's nodes at the plane out onto the flash (T-LESS 5,
//! the trilobe: 0.4-0.6 mm off the real wall along a flank).
//!
//! The scan shows where the wall is: right beside the flash, above and
//! below it. A band point near the plane whose normal lies across the axis
//! and that stands beyond the wall seen in both windows (in the one that
//! has points, where only one does), by more than the scan's noise allows,
//! is flash. Beyond *both*: a step at the plane (one outline below it,
//! another above) and a drafted wall (the wall leaning out below and in
//! above) put a point on the wall beyond one window only.

use crate::planner::algorithms::wall::{windows, INNER_MM, WALL_COS};
use crate::planner::geometry::math::{Plane, Point3, Vec3};
use crate::planner::geometry::spatial::KdTree;
use rayon::prelude::*;

/// What the test reads of the band: the scan points, the band's indices
/// into them, their normals, the outward normal of the CAD face each is
/// matched to (zero where none) and the burr mask so far.
pub struct Band<'a> {
    pub points: &'a [Point3],
    pub band: &'a [u32],
    pub normals: &'a [Vec3],
    pub cad_normals: &'a [Vec3],
    pub burr: &'a [bool],
}

/// How far beyond the wall a point must stand, mm: a few times the scan's
/// scatter (the window's median is steadier than one point), and no less
/// than this (a wall curved along the window).
pub const MIN_MARGIN_MM: f64 = 0.3;
const MARGIN_SCATTERS: f64 = 4.0;

/// The margin for a scan of `scatter_mm`.
pub fn margin_mm(scatter_mm: f64) -> f64 {
    (MARGIN_SCATTERS * scatter_mm).max(MIN_MARGIN_MM)
}

/// The windows reach this far along the wall: a millimetre, and two
/// point spacings on a coarser scan (a window needs a few points).
pub fn along_mm(spacing_mm: f64) -> f64 {
    (2.0 * spacing_mm).max(1.0)
}

/// The band's normal turned outward (by its CAD face) and laid in the
/// plane; `None` where it has no CAD face or does not lie across the axis.
fn outward(n: &Vec3, cad: &Vec3, axis: &Vec3) -> Option<Vec3> {
    if cad.norm_squared() == 0.0 || n.norm_squared() == 0.0 || n.dot(axis).abs() >= WALL_COS {
        return None;
    }
    let n = if n.dot(cad) < 0.0 { -n } else { *n };
    (n - axis * n.dot(axis)).try_normalize(1e-9)
}

/// Per band point, whether it is flash beyond the wall (the points the mask
/// already calls burr are not tested, and are not wall).
pub fn beyond_wall(b: &Band, plane: &Plane, margin_mm: f64, along_mm: f64) -> Vec<bool> {
    let axis: Vec3 = plane.normal.into_inner();
    let out: Vec<Option<Vec3>> = b
        .normals
        .iter()
        .zip(b.cad_normals)
        .map(|(n, c)| outward(n, c, &axis))
        .collect();
    let h = |k: usize| plane.signed_distance(&b.points[b.band[k] as usize]);
    // The wall: band points off the flash's root, not burr, across the axis.
    let wall_k: Vec<usize> = (0..b.band.len())
        .filter(|&k| !b.burr[k] && out[k].is_some() && h(k).abs() >= INNER_MM)
        .collect();
    if wall_k.is_empty() {
        return vec![false; b.band.len()];
    }
    let wall: Vec<Point3> = wall_k
        .iter()
        .map(|&k| b.points[b.band[k] as usize])
        .collect();
    let wall_n: Vec<Vec3> = wall_k.iter().filter_map(|&k| out[k]).collect();
    let tree = KdTree::new(&wall);
    let across = margin_mm + 3.0;
    (0..b.band.len())
        .into_par_iter()
        .with_min_len(256)
        .map(|k| {
            let Some(n) = out[k].filter(|_| !b.burr[k]) else {
                return false;
            };
            let hk = h(k);
            if hk.abs() >= INNER_MM {
                return false;
            }
            // Measured from the point's foot on the plane, so the windows
            // lie off the flash whatever the point's height in it.
            let foot = b.points[b.band[k] as usize] - axis * hk;
            match windows(&tree, &wall, &wall_n, &foot, &n, &axis, across, along_mm) {
                (Some(u), Some(d)) => u.max(d) < -margin_mm,
                (Some(w), None) | (None, Some(w)) => w < -margin_mm,
                (None, None) => false,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A wall along x = 10 (outward +x) from z = -3 to 3, sampled every
    /// 0.25 mm, and points at the plane z = 0: a flash end face 0.8 mm out,
    /// the wall itself, and a stretch where the wall steps out by 1 mm
    /// above the plane (a ledge at the plane: a point on the lower wall is
    /// beyond the upper window only).
    /// The points, their normals, and the indices of the flash, the wall
    /// and the ledge points.
    type Scene = (Vec<Point3>, Vec<Vec3>, Vec<usize>, Vec<usize>, Vec<usize>);

    fn scene() -> Scene {
        let mut pts = Vec::new();
        for i in 0..=160 {
            let y = i as f64 * 0.25;
            for j in -12..=12 {
                let z = j as f64 * 0.25;
                if z.abs() < 1.5 {
                    continue;
                }
                // From y = 30 on, the wall above the plane is 1 mm farther
                // in (the wall below stays).
                let x = if y >= 30.0 && z > 0.0 { 9.0 } else { 10.0 };
                pts.push(Point3::new(x, y, z));
            }
        }
        let (mut flash, mut wall, mut ledge) = (Vec::new(), Vec::new(), Vec::new());
        for i in 0..40 {
            let y = 5.0 + i as f64 * 0.25;
            flash.push(pts.len());
            pts.push(Point3::new(10.8, y, 0.2 * ((i % 5) as f64 - 2.0)));
            wall.push(pts.len());
            pts.push(Point3::new(10.0, y + 10.0, -0.5));
            ledge.push(pts.len());
            pts.push(Point3::new(10.0, y + 27.0, -0.5));
        }
        let normals = vec![Vec3::x(); pts.len()];
        (pts, normals, flash, wall, ledge)
    }

    #[test]
    fn a_short_flash_end_face_is_beyond_the_wall_and_the_wall_at_a_step_is_not() {
        let (pts, normals, flash, wall, ledge) = scene();
        let band: Vec<u32> = (0..pts.len() as u32).collect();
        let burr = vec![false; band.len()];
        // The CAD's normals outward, the scan's given inward: turned out.
        let inward: Vec<Vec3> = normals.iter().map(|n| -n).collect();
        let b = Band {
            points: &pts,
            band: &band,
            normals: &inward,
            cad_normals: &normals,
            burr: &burr,
        };
        let plane = Plane::from_point_normal(&Point3::origin(), &Vec3::z()).unwrap();
        let got = beyond_wall(&b, &plane, margin_mm(0.05), along_mm(0.25));
        // Where the windows are full (not at the stretch's ends).
        let inner = |v: &[usize]| v[4..v.len() - 4].to_vec();
        assert!(inner(&flash).iter().all(|&i| got[i]), "the flash end face");
        assert!(wall.iter().all(|&i| !got[i]), "the wall at the plane");
        assert!(
            inner(&ledge).iter().all(|&i| !got[i]),
            "the wall below a step"
        );
        // The wall itself (off the plane) is never flash.
        assert_eq!(
            got.iter().filter(|g| **g).count(),
            flash.iter().filter(|&&i| got[i]).count()
        );
        // 0.8 mm out is within a 1 mm margin: kept.
        let loose = beyond_wall(&b, &plane, 1.0, along_mm(0.25));
        assert!(flash.iter().all(|&i| !loose[i]));
    }

    #[test]
    fn points_the_mask_calls_burr_are_neither_tested_nor_wall() {
        let (pts, normals, flash, _, _) = scene();
        let band: Vec<u32> = (0..pts.len() as u32).collect();
        // Every wall point above and below is burr: no wall is seen.
        let burr: Vec<bool> = pts.iter().map(|p| p.z.abs() >= 1.5).collect();
        let b = Band {
            points: &pts,
            band: &band,
            normals: &normals,
            cad_normals: &normals,
            burr: &burr,
        };
        let plane = Plane::from_point_normal(&Point3::origin(), &Vec3::z()).unwrap();
        let got = beyond_wall(&b, &plane, margin_mm(0.05), along_mm(0.25));
        assert!(flash.iter().all(|&i| !got[i]));
        assert!(got.iter().zip(&burr).all(|(g, b)| !(*g && *b)));
    }
}
