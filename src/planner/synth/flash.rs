//! The flash of a generated part: its profile along the parting line, the
//! contour oriented and its outward normals, the heights limited by the free
//! distance across notches and concave corners, and the flash's mesh.

use super::params::SynthParams;
use crate::planner::core::rng::Rng;
use crate::planner::geometry::math::{Point3, Vec3};
use crate::planner::geometry::mesh::TriMesh;

/// Smoothly varying flash reach along the contour, periodic in arc length.
pub(super) fn flash_profile(s: &[f64], total: f64, p: &SynthParams, rng: &mut Rng) -> Vec<f64> {
    use std::f64::consts::TAU;
    let ph: Vec<f64> = (0..4).map(|_| rng.range(0.0, TAU)).collect();
    let s0 = rng.range(0.0, total);
    let tr = 12.0_f64.min(total * 0.05);
    let lt = (p.tall_share * total - tr).max(0.0);
    let smooth = |a: f64, b: f64, x: f64| {
        let t = ((x - a) / (b - a)).clamp(0.0, 1.0);
        t * t * (3.0 - 2.0 * t)
    };
    s.iter()
        .map(|&si| {
            let u = si / total;
            let low =
                1.3 + 0.6 * (TAU * 3.0 * u + ph[0]).sin() + 0.35 * (TAU * 7.0 * u + ph[1]).sin();
            let tall =
                8.2 + 1.4 * (TAU * 5.0 * u + ph[2]).sin() + 0.7 * (TAU * 11.0 * u + ph[3]).sin();
            let ds = (si - s0).rem_euclid(total);
            let win = if ds <= lt {
                1.0
            } else if ds <= lt + tr {
                1.0 - smooth(lt, lt + tr, ds)
            } else if ds >= total - tr {
                smooth(total - tr, total, ds)
            } else {
                0.0
            };
            low + (tall - low) * win
        })
        .collect()
}

/// Orders a closed contour counter-clockwise about `n` and gives each point
/// its outward in-plane normal (averaged over neighbouring segments).
pub(super) fn orient_contour(mut pts: Vec<Point3>, n: &Vec3) -> (Vec<Point3>, Vec<Vec3>) {
    let m = pts.len();
    let c = pts.iter().fold(Vec3::zeros(), |a, p| a + p.coords) / m as f64;
    let area: f64 = (0..m)
        .map(|i| {
            (pts[i].coords - c)
                .cross(&(pts[(i + 1) % m].coords - c))
                .dot(n)
        })
        .sum();
    if area < 0.0 {
        pts.reverse();
    }
    let seg_n: Vec<Vec3> = (0..m)
        .map(|i| {
            let t = pts[(i + 1) % m] - pts[i];
            t.cross(n).try_normalize(1e-12).unwrap_or_else(Vec3::zeros)
        })
        .collect();
    let normals = (0..m)
        .map(|i| {
            let mut a = Vec3::zeros();
            for k in 0..4 {
                a += seg_n[(i + m - 1 - k) % m] + seg_n[(i + k) % m];
            }
            let a = a - n * n.dot(&a);
            a.try_normalize(1e-12).unwrap_or_else(|| seg_n[i])
        })
        .collect();
    (pts, normals)
}

/// Whether each contour point's burr height is ambiguous: walking out along
/// its normal (and along it turned 10° either way: a measured normal is
/// never exact) as far as its reach and 2 mm beyond, the ray meets the part
/// again or enters the fin of a contour point more than 3 mm away along the
/// contour (a notch, a concave corner: the flash there is another stretch's
/// and the height along this normal is not this point's).
pub(super) fn ambiguous_heights(
    contour: &[Point3],
    normals: &[Vec3],
    reach: &[f64],
    s: &[f64],
    total: f64,
    n: &Vec3,
) -> Vec<bool> {
    let (u, v) = crate::planner::geometry::math::plane_basis(n);
    let to = |p: &Vec3| (p.dot(&u), p.dot(&v));
    let uv: Vec<(f64, f64)> = contour.iter().map(|p| to(&p.coords)).collect();
    let m = uv.len();
    let nn: Vec<(f64, f64)> = normals.iter().map(to).collect();
    // Each fin piece as a quad (inner, outer, next outer, next inner).
    let quads: Vec<[(f64, f64); 4]> = (0..m)
        .map(|i| {
            let j = (i + 1) % m;
            let at = |k: usize, r: f64| (uv[k].0 + nn[k].0 * r, uv[k].1 + nn[k].1 * r);
            [at(i, -0.5), at(i, reach[i]), at(j, reach[j]), at(j, -0.5)]
        })
        .collect();
    let cell = 2.0;
    let key = |p: (f64, f64)| ((p.0 / cell).floor() as i64, (p.1 / cell).floor() as i64);
    let mut hash: std::collections::HashMap<(i64, i64), Vec<usize>> = Default::default();
    for (qi, q) in quads.iter().enumerate() {
        let (lo, hi) = q.iter().fold(
            ((f64::MAX, f64::MAX), (f64::MIN, f64::MIN)),
            |(lo, hi), p| {
                (
                    (lo.0.min(p.0), lo.1.min(p.1)),
                    (hi.0.max(p.0), hi.1.max(p.1)),
                )
            },
        );
        let (k0, k1) = (key(lo), key(hi));
        for a in k0.0..=k1.0 {
            for b in k0.1..=k1.1 {
                hash.entry((a, b)).or_default().push(qi);
            }
        }
    }
    let inside = |q: &[(f64, f64); 4], p: (f64, f64)| {
        let mut c = false;
        for k in 0..4 {
            let (a, b) = (q[k], q[(k + 1) % 4]);
            if (a.1 > p.1) != (b.1 > p.1) && p.0 < a.0 + (p.1 - a.1) * (b.0 - a.0) / (b.1 - a.1) {
                c = !c;
            }
        }
        c
    };
    let arc = |i: usize, k: usize| {
        let d = (s[i] - s[k]).abs();
        d.min(total - d)
    };
    (0..m)
        .map(|i| {
            let o = uv[i];
            [-10f64, 0.0, 10.0].iter().any(|deg| {
                let (c, sn) = (deg.to_radians().cos(), deg.to_radians().sin());
                let d = (nn[i].0 * c - nn[i].1 * sn, nn[i].0 * sn + nn[i].1 * c);
                // The part again within the walk?
                let walk = reach[i] + 2.0;
                if ray_to_contour(&uv, o, d) < walk {
                    return true;
                }
                let steps = (walk / 0.1).ceil() as usize;
                (1..=steps).any(|j| {
                    let t = j as f64 * 0.1;
                    let p = (o.0 + d.0 * t, o.1 + d.1 * t);
                    hash.get(&key(p)).is_some_and(|l| {
                        l.iter().any(|&qi| {
                            arc(i, qi).min(arc(i, (qi + 1) % m)) > 3.0 && inside(&quads[qi], p)
                        })
                    })
                })
            })
        })
        .collect()
}

/// How far the ray from `o` along `d` runs before it meets the closed
/// polyline `uv` again (beyond 0.05 mm: not its own segment), or infinity.
pub(super) fn ray_to_contour(uv: &[(f64, f64)], o: (f64, f64), d: (f64, f64)) -> f64 {
    let m = uv.len();
    let mut best = f64::INFINITY;
    for k in 0..m {
        let (a, b) = (uv[k], uv[(k + 1) % m]);
        let e = (b.0 - a.0, b.1 - a.1);
        let den = d.0 * e.1 - d.1 * e.0;
        if den.abs() < 1e-12 {
            continue;
        }
        let w = (a.0 - o.0, a.1 - o.1);
        let t = (w.0 * e.1 - w.1 * e.0) / den;
        let sk = (w.0 * d.1 - w.1 * d.0) / den;
        if t > 0.05 && (0.0..=1.0).contains(&sk) {
            best = best.min(t);
        }
    }
    best
}

/// Limits each point's flash reach to the free distance along its outward
/// normal: the flash fills the parting gap only as far as the part's own
/// wall across a notch or concave corner (the mould is closed there). The
/// limit tapers at 45° along the contour (a reach never exceeds a
/// neighbour's by more than the distance between them), so the fin narrows
/// into a corner instead of stepping.
pub(super) fn limit_to_free_distance(
    contour: &[Point3],
    normals: &[Vec3],
    reach: &mut [f64],
    n: &Vec3,
) {
    let (u, v) = crate::planner::geometry::math::plane_basis(n);
    let to = |p: &Vec3| (p.dot(&u), p.dot(&v));
    let uv: Vec<(f64, f64)> = contour.iter().map(|p| to(&p.coords)).collect();
    let m = uv.len();
    let mut limit: Vec<f64> = uv
        .iter()
        .zip(normals)
        .map(|(o, nn)| ray_to_contour(&uv, *o, to(nn)))
        .collect();
    if m > 1 {
        let step = |i: usize, j: usize| (contour[i] - contour[j]).norm();
        // Forward and backward round the closed contour, twice for the wrap.
        for _ in 0..2 {
            for i in 0..m {
                let p = (i + m - 1) % m;
                limit[i] = limit[i].min(limit[p] + step(i, p));
            }
            for i in (0..m).rev() {
                let q = (i + 1) % m;
                limit[i] = limit[i].min(limit[q] + step(i, q));
            }
        }
    }
    for (r, l) in reach.iter_mut().zip(&limit) {
        *r = r.min(*l);
    }
}

/// A closed fin along the contour: from just inside the wall out to the
/// flash reach, `thickness` across the plane.
pub(super) fn flash_mesh(
    contour: &[Point3],
    normals: &[Vec3],
    reach: &[f64],
    plane_n: &Vec3,
    thickness: f64,
) -> TriMesh {
    let m = contour.len();
    let half = plane_n * (0.5 * thickness);
    let mut v = Vec::with_capacity(4 * m);
    for i in 0..m {
        let inner = contour[i] - normals[i] * 0.5;
        let outer = contour[i] + normals[i] * reach[i];
        v.extend_from_slice(&[inner + half, outer + half, outer - half, inner - half]);
    }
    let mut t = Vec::with_capacity(8 * m);
    for i in 0..m {
        let (a, b) = ((4 * i) as u32, (4 * ((i + 1) % m)) as u32);
        for k in 0..4u32 {
            let k1 = (k + 1) % 4;
            t.push([a + k, b + k, b + k1]);
            t.push([a + k, b + k1, a + k1]);
        }
    }
    TriMesh::new(v, t)
}
