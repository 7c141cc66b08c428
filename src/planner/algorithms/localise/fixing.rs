//! Which motions of the part the scan does not fix: the point-to-plane
//! information of the CAD surface the scan sees (as a localisability-aware
//! ICP reads it), its weak directions, and how far each would move the path
//! across its walls. A part scanned only on a cylinder's wall slides along
//! the axis and turns about it unseen; a path on that wall does not depend
//! on the turn (its contact points move along the wall) but does on a
//! slide where the section changes.
//!
//! For each seen surface point `x` with normal `n`, a rigid motion (a
//! twist `v` in mm, `phi` in mm at the seen surface's RMS radius `R` about
//! its centroid `c`) moves it across its surface by
//! `J·[v; phi] = n·v + ((x - c)/R × n)·phi`. The information
//! `H = mean(J Jᵀ)` (6 x 6, unit-free) gives, for each unit motion `u`,
//! `uᵀ H u`: the mean squared distance the seen surface moves off itself.
//! A direction with less than `MIN_RELATIVE` of the strongest one's is not
//! fixed by the scan (its condition number over 100; Zhang and Singh 2016
//! read degeneracy off the same eigenvalues).

use crate::planner::geometry::math::{Point3, Vec3};
use nalgebra::{Matrix6, Vector6};

/// A weak direction's information relative to the strongest one below
/// which the scan does not fix it.
pub const MIN_RELATIVE: f64 = 0.01;

/// A motion the scan does not fix.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Unfixed {
    /// The translation part (mm per unit of the motion).
    pub translation: Vec3,
    /// The rotation part: axis times radians per unit of the motion.
    pub rotation: Vec3,
    /// About this point (the seen surface's centroid, part frame).
    pub centre: Point3,
    /// Its information relative to the strongest direction's.
    pub relative: f64,
}

impl Unfixed {
    /// How far the motion moves `x`, per unit.
    pub fn moves(&self, x: &Point3) -> Vec3 {
        self.translation + self.rotation.cross(&(x - self.centre))
    }

    /// In words: a slide along a direction, or a turn about an axis.
    pub fn describe(&self) -> String {
        let (t, r) = (self.translation.norm(), self.rotation.norm());
        let v = |a: &Vec3| {
            let a = a.normalize();
            format!("({:.2}, {:.2}, {:.2})", a.x, a.y, a.z)
        };
        if r * 1e3 < t || r < 1e-12 {
            format!("a slide along {} (part frame)", v(&self.translation))
        } else {
            // The axis passes through the point the motion leaves in place
            // (least moved): c + (ω × v) / |ω|².
            let w = self.rotation;
            let p = self.centre + w.cross(&self.translation) / w.norm_squared();
            format!(
                "a turn about the axis {} through ({:.1}, {:.1}, {:.1}) mm (part frame)",
                v(&w),
                p.x,
                p.y,
                p.z
            )
        }
    }
}

/// The weak directions of the surface `points` with `normals` (part
/// frame): empty when the scan fixes every motion.
pub fn unfixed(points: &[Point3], normals: &[Vec3]) -> Vec<Unfixed> {
    let n = points.len().min(normals.len());
    if n < 6 {
        return Vec::new();
    }
    let c = points[..n].iter().fold(Vec3::zeros(), |a, p| a + p.coords) / n as f64;
    let c = Point3::from(c);
    let r = (points[..n]
        .iter()
        .map(|p| (p - c).norm_squared())
        .sum::<f64>()
        / n as f64)
        .sqrt()
        .max(1e-9);
    let mut h = Matrix6::<f64>::zeros();
    for (x, nn) in points[..n].iter().zip(&normals[..n]) {
        let m = ((x - c) / r).cross(nn);
        let j = Vector6::new(nn.x, nn.y, nn.z, m.x, m.y, m.z);
        h += j * j.transpose();
    }
    h /= n as f64;
    let e = h.symmetric_eigen();
    let top = e.eigenvalues.max();
    if top.is_nan() || top <= 0.0 {
        return Vec::new();
    }
    (0..6)
        .filter(|&k| e.eigenvalues[k] < MIN_RELATIVE * top)
        .map(|k| {
            let u = e.eigenvectors.column(k);
            Unfixed {
                translation: Vec3::new(u[0], u[1], u[2]),
                rotation: Vec3::new(u[3], u[4], u[5]) / r,
                centre: c,
                relative: e.eigenvalues[k].max(0.0) / top,
            }
        })
        .collect()
}

/// The most a unit of `u` moves any contact point across its wall, in the
/// burr plane: the contact point lies on the wall (3D normal `wall`) where
/// the plane cuts it, so a motion `d` of the part moves it across by
/// `(wall·d) / (wall·m)`, `m` the in-plane outward normal (a drafted wall
/// cut by a fixed plane moves across under a slide along the plane's
/// normal). A wall within 78° of the plane (`wall·m` under 0.2: the plane
/// on a face) counts as 78°.
pub fn path_shift(u: &Unfixed, contact: &[Point3], wall: &[Vec3], in_plane: &[Vec3]) -> f64 {
    contact
        .iter()
        .zip(wall.iter().zip(in_plane))
        .map(|(x, (n, m))| n.dot(&u.moves(x)).abs() / n.dot(m).abs().max(0.2))
        .fold(0.0, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Points and outward normals on a cylinder of radius `r` about z,
    /// `z` from 0 to `h`, with its two end discs where `ends`.
    fn cylinder(r: f64, h: f64, ends: bool) -> (Vec<Point3>, Vec<Vec3>) {
        let (mut p, mut n) = (Vec::new(), Vec::new());
        for i in 0..72 {
            let a = (i as f64 * 5.0).to_radians();
            for k in 0..=20 {
                p.push(Point3::new(r * a.cos(), r * a.sin(), h * k as f64 / 20.0));
                n.push(Vec3::new(a.cos(), a.sin(), 0.0));
            }
            if ends {
                for rr in [0.3, 0.6, 0.9] {
                    for (z, nz) in [(0.0, -1.0), (h, 1.0)] {
                        p.push(Point3::new(rr * r * a.cos(), rr * r * a.sin(), z));
                        n.push(Vec3::new(0.0, 0.0, nz));
                    }
                }
            }
        }
        (p, n)
    }

    #[test]
    fn a_cylinders_wall_leaves_the_slide_and_the_turn_about_its_axis_unfixed() {
        let (p, n) = cylinder(40.0, 60.0, false);
        let u = unfixed(&p, &n);
        assert_eq!(u.len(), 2, "{u:?}");
        // Both lie in the span of the slide along z and the turn about z.
        for w in &u {
            let off_axis = Vec3::new(w.translation.x, w.translation.y, 0.0).norm()
                + Vec3::new(w.rotation.x, w.rotation.y, 0.0).norm() * 40.0;
            assert!(off_axis < 1e-6, "{w:?}");
        }
        // A path round the wall at mid-height (normals radial): the turn
        // moves it along the wall, not across; the slide does not move it
        // across either (a cylinder's section is the same at every height).
        let contact: Vec<Point3> = (0..36)
            .map(|i| {
                let a = (i as f64 * 10.0).to_radians();
                Point3::new(40.0 * a.cos(), 40.0 * a.sin(), 30.0)
            })
            .collect();
        let normals: Vec<Vec3> = contact
            .iter()
            .map(|x| Vec3::new(x.x, x.y, 0.0).normalize())
            .collect();
        for w in &u {
            assert!(path_shift(w, &contact, &normals, &normals) < 1e-6);
        }
        // The same cut of a cone (walls drafted 5°): the slide along the
        // axis moves the cut across the wall by tan 5° per mm.
        let (a5, slide) = (
            5f64.to_radians(),
            u.iter().find(|w| w.translation.norm() > 0.5),
        );
        if let Some(w) = slide {
            let wall: Vec<Vec3> = normals
                .iter()
                .map(|m| m * a5.cos() + Vec3::z() * a5.sin())
                .collect();
            let s = path_shift(w, &contact, &wall, &normals);
            let expect = a5.tan() * w.translation.z.abs();
            assert!((s - expect).abs() < 1e-6, "{s} vs {expect}");
        }
        assert!(u[0].describe().starts_with("a "));
    }

    #[test]
    fn the_end_faces_fix_the_slide_and_a_flat_side_fixes_the_turn() {
        let (p, n) = cylinder(40.0, 60.0, true);
        let u = unfixed(&p, &n);
        assert_eq!(u.len(), 1, "the turn about z is left: {u:?}");
        assert!(u[0].translation.norm() < 1e-6 && u[0].rotation.z.abs() > 0.0);
        let w = u[0].rotation.normalize();
        assert!(w.z.abs() > 0.999, "{w:?}");
        let d = u[0].describe();
        assert!(d.starts_with("a turn about the axis"), "{d}");
        // A box seen on all sides: nothing unfixed.
        let (mut bp, mut bn) = (Vec::new(), Vec::new());
        for i in 0..=10 {
            for j in 0..=10 {
                let (a, b) = (i as f64 * 10.0 - 50.0, j as f64 * 6.0 - 30.0);
                for (q, m) in [
                    (Point3::new(50.0, a, b), Vec3::x()),
                    (Point3::new(-50.0, a, b), -Vec3::x()),
                    (Point3::new(a, 30.0, b), Vec3::y()),
                    (Point3::new(a, -30.0, b), -Vec3::y()),
                    (Point3::new(a, b, 30.0), Vec3::z()),
                    (Point3::new(a, b, -30.0), -Vec3::z()),
                ] {
                    bp.push(q);
                    bn.push(m);
                }
            }
        }
        assert!(unfixed(&bp, &bn).is_empty());
    }
}
