//! The generated parts' outlines in their plane: polygons with treated
//! corners, resampled along their arc length, and the nearest point of one.

/// Corner treatment of a polygon vertex.
#[derive(Clone, Copy)]
pub enum Corner {
    Sharp,
    /// Arc of this radius (convex or concave).
    Fillet(f64),
    /// Straight cut this far back along both edges.
    Chamfer(f64),
}

/// Outline of a polygon with treated corners, as a dense CCW polyline.
pub fn treated_polygon(corners: &[([f64; 2], Corner)]) -> Vec<[f64; 2]> {
    let n = corners.len();
    let mut out = Vec::new();
    for i in 0..n {
        let p = corners[i].0;
        let a = corners[(i + n - 1) % n].0;
        let b = corners[(i + 1) % n].0;
        let ua = norm2([a[0] - p[0], a[1] - p[1]]);
        let ub = norm2([b[0] - p[0], b[1] - p[1]]);
        match corners[i].1 {
            Corner::Sharp => out.push(p),
            Corner::Chamfer(c) => {
                out.push([p[0] + ua[0] * c, p[1] + ua[1] * c]);
                out.push([p[0] + ub[0] * c, p[1] + ub[1] * c]);
            }
            Corner::Fillet(r) => {
                // Tangent points at distance r / tan(theta/2) from the corner.
                let cos = (ua[0] * ub[0] + ua[1] * ub[1]).clamp(-1.0, 1.0);
                let theta = cos.acos();
                let t = r / (theta / 2.0).tan();
                let pa = [p[0] + ua[0] * t, p[1] + ua[1] * t];
                let pb = [p[0] + ub[0] * t, p[1] + ub[1] * t];
                let bis = norm2([ua[0] + ub[0], ua[1] + ub[1]]);
                let dc = r / (theta / 2.0).sin();
                let c = [p[0] + bis[0] * dc, p[1] + bis[1] * dc];
                let a0 = (pa[1] - c[1]).atan2(pa[0] - c[0]);
                let mut a1 = (pb[1] - c[1]).atan2(pb[0] - c[0]);
                // Shortest arc from pa to pb.
                while a1 - a0 > std::f64::consts::PI {
                    a1 -= std::f64::consts::TAU;
                }
                while a1 - a0 < -std::f64::consts::PI {
                    a1 += std::f64::consts::TAU;
                }
                let steps = 24;
                for k in 0..=steps {
                    let ang = a0 + (a1 - a0) * k as f64 / steps as f64;
                    out.push([c[0] + r * ang.cos(), c[1] + r * ang.sin()]);
                }
            }
        }
    }
    out
}

fn norm2(v: [f64; 2]) -> [f64; 2] {
    let l = (v[0] * v[0] + v[1] * v[1]).sqrt();
    [v[0] / l, v[1] / l]
}

/// The point of a closed polyline nearest (x, y), and its distance.
pub fn nearest_on_outline(outline: &[[f64; 2]], x: f64, y: f64) -> ([f64; 2], f64) {
    let n = outline.len();
    let (mut best, mut q) = (f64::INFINITY, [x, y]);
    for i in 0..n {
        let (a, b) = (outline[i], outline[(i + 1) % n]);
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let l2 = dx * dx + dy * dy;
        let t = if l2 > 0.0 {
            (((x - a[0]) * dx + (y - a[1]) * dy) / l2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let c = [a[0] + t * dx, a[1] + t * dy];
        let d2 = (c[0] - x).powi(2) + (c[1] - y).powi(2);
        if d2 < best {
            best = d2;
            q = c;
        }
    }
    (q, best.sqrt())
}

/// Distance from (x, y) to a closed polyline.
pub fn distance_to_outline(outline: &[[f64; 2]], x: f64, y: f64) -> f64 {
    nearest_on_outline(outline, x, y).1
}

/// Resamples a closed polyline so no segment exceeds `spacing`, keeping
/// every original vertex (sharp and chamfer corners stay exact).
pub fn densify(outline: &[[f64; 2]], spacing: f64) -> Vec<[f64; 2]> {
    let n = outline.len();
    let mut out = Vec::new();
    for i in 0..n {
        let (a, b) = (outline[i], outline[(i + 1) % n]);
        let len = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
        if len < 1e-9 {
            continue;
        }
        let k = (len / spacing).ceil().max(1.0) as usize;
        for j in 0..k {
            let t = j as f64 / k as f64;
            out.push([a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t]);
        }
    }
    out
}
