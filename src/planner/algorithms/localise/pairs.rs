//! The operator's alignment by point pairs (CloudCompare's "align by point
//! pairs"): three or more points clicked on the CAD and the same points on
//! the scan give a start the local registration refines, for a part nothing
//! else localises. The refined pose must keep the pairs: one that wanders
//! from them has found another fit than the one the operator showed.

use crate::planner::core::error::{Error, Result};
use crate::planner::geometry::math::{rigid_from_pairs, Iso3, Point3};
use crate::planner::model::params::PointPair;
use serde::Serialize;

/// How far the refined pose may take the pairs beyond the clicked fit's own
/// residual (RMS, mm): a click lands within a few millimetres of the point
/// meant, and the real part is off its CAD by its tolerances; a refinement
/// that went to another basin (a turn, a flip) moves them by tens.
pub const PAIR_DRIFT_MM: f64 = 5.0;

/// What the pairs gave and where the refinement left them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PairFit {
    pub pairs: usize,
    /// RMS residual of the pairs under their own rigid fit, mm.
    pub clicked_rms_mm: f64,
    /// RMS residual of the pairs under the refined pose, mm.
    pub refined_rms_mm: f64,
}

fn points(pairs: &[PointPair]) -> (Vec<Point3>, Vec<Point3>) {
    let p = |a: [f64; 3]| Point3::new(a[0], a[1], a[2]);
    (
        pairs.iter().map(|q| p(q.scan)).collect(),
        pairs.iter().map(|q| p(q.cad)).collect(),
    )
}

/// Checks the pairs before any work: finite, three or more, spread out.
pub fn validate(pairs: &[PointPair]) -> Result<()> {
    if pairs.is_empty() {
        return Ok(());
    }
    start(pairs).map(|_| ())
}

/// The start the pairs give: `T_part_from_robot` and the pairs' RMS under it.
pub fn start(pairs: &[PointPair]) -> Result<(Iso3, f64)> {
    let bad = |m: String| Error::invalid(format!("params.rigid.point_pairs: {m}"));
    if pairs
        .iter()
        .any(|q| q.cad.iter().chain(&q.scan).any(|v| !v.is_finite()))
    {
        return Err(bad("every coordinate must be finite".into()));
    }
    let (scan, cad) = points(pairs);
    rigid_from_pairs(&scan, &cad).map_err(|m| {
        bad(m
            .replace("fixed view", "CAD")
            .replace("moving view", "scan")
            .replace("moving one", "scan"))
    })
}

/// The pairs under the refined pose: an error where it took them more than
/// [`PAIR_DRIFT_MM`] beyond their own fit.
pub fn kept(pairs: &[PointPair], clicked_rms_mm: f64, t_part_from_robot: &Iso3) -> Result<PairFit> {
    let (scan, cad) = points(pairs);
    let ss: f64 = scan
        .iter()
        .zip(&cad)
        .map(|(s, c)| (t_part_from_robot * s - c).norm_squared())
        .sum();
    let refined_rms_mm = (ss / pairs.len() as f64).sqrt();
    if refined_rms_mm > clicked_rms_mm + PAIR_DRIFT_MM {
        return Err(Error::invalid(format!(
            "params.rigid.point_pairs: the registration from the {} pairs moved away from them (RMS {:.1} mm, {:.1} mm as clicked; at most {PAIR_DRIFT_MM} mm more): it found another fit than the one they show; check that each CAD point and its scan point are the same place on the part",
            pairs.len(),
            refined_rms_mm,
            clicked_rms_mm
        )));
    }
    Ok(PairFit {
        pairs: pairs.len(),
        clicked_rms_mm,
        refined_rms_mm,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::geometry::math::Vec3;

    fn pairs(t: &Iso3, noise: f64) -> Vec<PointPair> {
        let cad = [
            [0.0, 0.0, 0.0],
            [120.0, 0.0, 0.0],
            [0.0, 80.0, 0.0],
            [40.0, 30.0, 25.0],
        ];
        cad.iter()
            .enumerate()
            .map(|(k, c)| {
                let s = t * Point3::new(c[0], c[1], c[2]);
                let e = noise * if k % 2 == 0 { 1.0 } else { -1.0 };
                PointPair {
                    cad: *c,
                    scan: [s.x + e, s.y - e, s.z],
                }
            })
            .collect()
    }

    #[test]
    fn the_pairs_give_the_pose_and_a_wandering_refinement_is_refused() {
        let t_robot_from_part = Iso3::new(Vec3::new(600.0, -40.0, 10.0), Vec3::new(0.0, 0.2, 1.9));
        let p = pairs(&t_robot_from_part, 1.0);
        let (t, rms) = start(&p).unwrap();
        assert!(rms > 0.5 && rms < 2.0, "{rms}");
        let o = Point3::new(50.0, 20.0, 5.0);
        assert!((t.inverse() * o - t_robot_from_part * o).norm() < 2.0);
        // The true pose keeps them; a pose turned 120° about z does not.
        let fit = kept(&p, rms, &t_robot_from_part.inverse()).unwrap();
        assert!(fit.refined_rms_mm < rms + 1.0);
        let turned =
            Iso3::new(Vec3::zeros(), Vec3::new(0.0, 0.0, 2.094)) * t_robot_from_part.inverse();
        let e = kept(&p, rms, &turned).unwrap_err().to_string();
        assert!(e.contains("moved away"), "{e}");
    }

    #[test]
    fn too_few_collinear_or_nan_pairs_are_named() {
        let t = Iso3::identity();
        let p = pairs(&t, 0.0);
        assert!(start(&p[..2])
            .unwrap_err()
            .to_string()
            .contains("3 or more"));
        let line: Vec<PointPair> = (0..4)
            .map(|k| PointPair {
                cad: [k as f64 * 10.0, 0.0, 0.0],
                scan: [k as f64 * 10.0, 0.0, 0.0],
            })
            .collect();
        let e = start(&line).unwrap_err().to_string();
        assert!(e.contains("collinear") && e.contains("point_pairs"), "{e}");
        let mut nan = p.clone();
        nan[1].scan[2] = f64::NAN;
        assert!(start(&nan).unwrap_err().to_string().contains("finite"));
        assert!(validate(&[]).is_ok());
    }
}
