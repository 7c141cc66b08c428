//! Draft on a generated part's walls: a two-part mould draws them away
//! from its parting line both ways, so a molded part's wall leans in above
//! the plane and below it (issue 38's drafted housings and boss).

use crate::planner::geometry::math::Point3;

/// Draws the walls of a part over `outline` (star-shaped from `center`) in
/// from its parting plane `z = parting_z` by `draft_deg`: each vertex moved in along
/// its nearest outline point's outward normal by `tan(draft)` times its
/// height off the plane, fading to nothing 10 mm inside the outline (the
/// top and bottom faces' middles stay; a few millimetres of draft fold
/// nothing over that width).
pub fn apply_draft(
    v: &mut [Point3],
    outline: &[[f64; 2]],
    center: [f64; 2],
    parting_z: f64,
    draft_deg: f64,
) {
    const FADE_MM: f64 = 10.0;
    let t = draft_deg.to_radians().tan();
    if t == 0.0 {
        return;
    }
    let o = outline;
    for p in v.iter_mut() {
        let (q, d) = super::outline::nearest_on_outline(o, p.x, p.y);
        let w = (1.0 - d / FADE_MM).max(0.0);
        if w == 0.0 {
            continue;
        }
        // Outward: from the centre's side of the outline toward the point
        // on it (the outline is star-shaped from the centre).
        let (cx, cy) = (center[0], center[1]);
        let r = [q[0] - cx, q[1] - cy];
        let out = if d > 1e-9 {
            let m = [q[0] - p.x, q[1] - p.y];
            let sgn = if m[0] * r[0] + m[1] * r[1] >= 0.0 {
                1.0
            } else {
                -1.0
            };
            [sgn * m[0] / d, sgn * m[1] / d]
        } else {
            // On the outline: the normal of its nearest segment, outward.
            outline_normal(o, q, r)
        };
        let inset = t * (p.z - parting_z).abs() * w;
        p.x -= out[0] * inset;
        p.y -= out[1] * inset;
    }
}

/// The outward normal of the outline at its point `q` (`r`: from the
/// centre to `q`), averaged over the segments that meet there.
fn outline_normal(o: &[[f64; 2]], q: [f64; 2], r: [f64; 2]) -> [f64; 2] {
    let n = o.len();
    let mut acc = [0.0, 0.0];
    for i in 0..n {
        let (a, b) = (o[i], o[(i + 1) % n]);
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let l2 = dx * dx + dy * dy;
        if l2 == 0.0 {
            continue;
        }
        let u = (((q[0] - a[0]) * dx + (q[1] - a[1]) * dy) / l2).clamp(0.0, 1.0);
        let d2 = (a[0] + u * dx - q[0]).powi(2) + (a[1] + u * dy - q[1]).powi(2);
        if d2 < 1e-12 {
            let l = l2.sqrt();
            let mut nn = [dy / l, -dx / l];
            if nn[0] * r[0] + nn[1] * r[1] < 0.0 {
                nn = [-nn[0], -nn[1]];
            }
            acc = [acc[0] + nn[0], acc[1] + nn[1]];
        }
    }
    let l = (acc[0] * acc[0] + acc[1] * acc[1]).sqrt();
    if l > 0.0 {
        [acc[0] / l, acc[1] / l]
    } else {
        let l = (r[0] * r[0] + r[1] * r[1]).sqrt().max(1e-12);
        [r[0] / l, r[1] / l]
    }
}
