//! The burr grid of the heights stage (Zhou 2025 §2.1.4): the burr points
//! binned in the burr plane, closed and smoothed with the part's own
//! cross-section as solid, the contour's dilation layers, and the walk
//! outward along each contact point's normal that counts the burr layers.

use crate::planner::core::error::{Error, Result};
use crate::planner::geometry::math::{Point3, Vec3};
use crate::planner::model::params::HeightParams;

/// The burr grid in the plane: cell `(i, j)` has its centre at
/// `origin + (u0 + (i + ½) cell) u + (v0 + (j + ½) cell) v`.
#[derive(Debug, Clone)]
pub struct BurrGrid {
    pub origin: Point3,
    pub u: Vec3,
    pub v: Vec3,
    pub u0: f64,
    pub v0: f64,
    pub cell_mm: f64,
    pub nx: usize,
    pub ny: usize,
    /// Burr after closing and smoothing, row-major (`j * nx + i`).
    pub burr: Vec<bool>,
    /// The raw occupancy (a burr point fell in the cell).
    pub raw: Vec<bool>,
    /// Dilation layer of each cell: 0 on or inside the contour, `k >= 1`
    /// outside it, -1 beyond the largest height considered.
    pub layer: Vec<i32>,
}

impl BurrGrid {
    pub fn to_uv(&self, p: &Point3) -> (f64, f64) {
        plane_uv(&self.origin, &self.u, &self.v, p)
    }
    pub fn cell_of(&self, uv: (f64, f64)) -> Option<usize> {
        let i = ((uv.0 - self.u0) / self.cell_mm).floor();
        let j = ((uv.1 - self.v0) / self.cell_mm).floor();
        if i < 0.0 || j < 0.0 || i >= self.nx as f64 || j >= self.ny as f64 {
            return None;
        }
        Some(j as usize * self.nx + i as usize)
    }
    /// Centre of cell `idx` (part frame).
    pub fn center(&self, idx: usize) -> Point3 {
        let (i, j) = (idx % self.nx, idx / self.nx);
        self.origin
            + self.u * (self.u0 + (i as f64 + 0.5) * self.cell_mm)
            + self.v * (self.v0 + (j as f64 + 0.5) * self.cell_mm)
    }
}

/// 1D running max (dilate) or min (erode) of half-width `r` along rows or columns.
pub fn morph(g: &[bool], nx: usize, ny: usize, r: usize, dilate: bool, along_x: bool) -> Vec<bool> {
    let mut out = vec![false; g.len()];
    let (len, lines) = if along_x { (nx, ny) } else { (ny, nx) };
    let at = |line: usize, k: usize| {
        if along_x {
            line * nx + k
        } else {
            k * nx + line
        }
    };
    for line in 0..lines {
        // Prefix counts of set cells along the line.
        let mut pre = vec![0usize; len + 1];
        for k in 0..len {
            pre[k + 1] = pre[k] + g[at(line, k)] as usize;
        }
        for k in 0..len {
            let lo = k.saturating_sub(r);
            let hi = (k + r + 1).min(len);
            let set = pre[hi] - pre[lo];
            out[at(line, k)] = if dilate {
                set > 0
            } else {
                // Cells beyond the grid count as empty for erosion too.
                set == 2 * r + 1
            };
        }
    }
    out
}

pub fn gaussian(g: &[bool], nx: usize, ny: usize, sigma: f64) -> Vec<f64> {
    let mut f: Vec<f64> = g.iter().map(|&b| b as u8 as f64).collect();
    if sigma <= 0.0 {
        return f;
    }
    let r = (3.0 * sigma).ceil() as isize;
    let k: Vec<f64> = (-r..=r)
        .map(|i| (-(i * i) as f64 / (2.0 * sigma * sigma)).exp())
        .collect();
    let ks: f64 = k.iter().sum();
    for pass in 0..2 {
        let mut o = vec![0.0; f.len()];
        for j in 0..ny {
            for i in 0..nx {
                let mut s = 0.0;
                for (t, w) in k.iter().enumerate() {
                    let d = t as isize - r;
                    let (ii, jj) = if pass == 0 {
                        (i as isize + d, j as isize)
                    } else {
                        (i as isize, j as isize + d)
                    };
                    if ii >= 0 && jj >= 0 && (ii as usize) < nx && (jj as usize) < ny {
                        s += w * f[jj as usize * nx + ii as usize];
                    }
                }
                o[j * nx + i] = s / ks;
            }
        }
        f = o;
    }
    f
}

/// Coordinates of `q` in the plane through `origin` spanned by `u`, `v`.
pub fn plane_uv(origin: &Point3, u: &Vec3, v: &Vec3, q: &Point3) -> (f64, f64) {
    let d = q - origin;
    (d.dot(u), d.dot(v))
}

/// The grid's bounds: the contour's box (plane coordinates) with a margin of
/// the largest height considered and three cells; every cell empty.
pub fn grid_around(
    contour: &[(f64, f64)],
    origin: Point3,
    u: Vec3,
    v: Vec3,
    p: &HeightParams,
) -> Result<BurrGrid> {
    let delta = p.cell_mm;
    let (mut lo, mut hi) = ((f64::MAX, f64::MAX), (f64::MIN, f64::MIN));
    for c in contour {
        lo = (lo.0.min(c.0), lo.1.min(c.1));
        hi = (hi.0.max(c.0), hi.1.max(c.1));
    }
    let margin = p.max_height_mm + 3.0 * delta;
    let (u0, v0) = (lo.0 - margin, lo.1 - margin);
    let nx = ((hi.0 + margin - u0) / delta).ceil() as usize;
    let ny = ((hi.1 + margin - v0) / delta).ceil() as usize;
    if nx.saturating_mul(ny) > 40_000_000 {
        return Err(Error::invalid(format!(
            "heights: a {nx} x {ny} grid at cell_mm = {delta} is too large; use larger cells"
        )));
    }
    Ok(BurrGrid {
        origin,
        u,
        v,
        u0,
        v0,
        cell_mm: delta,
        nx,
        ny,
        burr: vec![false; nx * ny],
        raw: vec![false; nx * ny],
        layer: vec![-1; nx * ny],
    })
}

/// Each cell's dilation layer: the distance of its centre to the contour,
/// signed by the side (the outward normal of the nearest segment or its
/// end's pseudo-normal); 0 on or inside, -1 beyond `max_height_mm`.
pub fn signed_layers(
    grid: &mut BurrGrid,
    contour: &[(f64, f64)],
    closed: bool,
    max_height_mm: f64,
) {
    let (nx, ny, delta, u0, v0) = (grid.nx, grid.ny, grid.cell_mm, grid.u0, grid.v0);
    let m = contour.len();
    let segs = if closed { m } else { m - 1 };
    let seg_n: Vec<(f64, f64)> = (0..segs)
        .map(|i| {
            let (a0, b0) = (contour[i], contour[(i + 1) % m]);
            let (tx, ty) = (b0.0 - a0.0, b0.1 - a0.1);
            let l = (tx * tx + ty * ty).sqrt().max(1e-12);
            (ty / l, -tx / l)
        })
        .collect();
    let vert_n: Vec<(f64, f64)> = (0..m)
        .map(|i| {
            let prev = if i == 0 {
                if closed {
                    Some(segs - 1)
                } else {
                    None
                }
            } else {
                Some(i - 1)
            };
            let next = (i < segs).then_some(i);
            let mut s = (0.0, 0.0);
            for k in [prev, next].into_iter().flatten() {
                s = (s.0 + seg_n[k].0, s.1 + seg_n[k].1);
            }
            s
        })
        .collect();
    let mut dist = vec![f64::INFINITY; nx * ny];
    let mut sign = vec![0.0f64; nx * ny];
    let reach = max_height_mm + delta;
    for k in 0..segs {
        let (a0, b0) = (contour[k], contour[(k + 1) % m]);
        let i0 = (((a0.0.min(b0.0) - reach - u0) / delta).floor().max(0.0)) as usize;
        let i1 = ((((a0.0.max(b0.0) + reach - u0) / delta).ceil()) as usize).min(nx);
        let j0 = (((a0.1.min(b0.1) - reach - v0) / delta).floor().max(0.0)) as usize;
        let j1 = ((((a0.1.max(b0.1) + reach - v0) / delta).ceil()) as usize).min(ny);
        let (tx, ty) = (b0.0 - a0.0, b0.1 - a0.1);
        let l2 = (tx * tx + ty * ty).max(1e-18);
        for j in j0..j1 {
            let cy = v0 + (j as f64 + 0.5) * delta;
            for i in i0..i1 {
                let cx = u0 + (i as f64 + 0.5) * delta;
                let t = (((cx - a0.0) * tx + (cy - a0.1) * ty) / l2).clamp(0.0, 1.0);
                let (qx, qy) = (a0.0 + t * tx, a0.1 + t * ty);
                let d = ((cx - qx).powi(2) + (cy - qy).powi(2)).sqrt();
                let idx = j * nx + i;
                if d < dist[idx] {
                    dist[idx] = d;
                    let nn = if t <= 0.0 {
                        vert_n[k]
                    } else if t >= 1.0 {
                        vert_n[(k + 1) % m]
                    } else {
                        seg_n[k]
                    };
                    sign[idx] = (cx - qx) * nn.0 + (cy - qy) * nn.1;
                }
            }
        }
    }
    for idx in 0..nx * ny {
        let d = dist[idx];
        grid.layer[idx] = if d > max_height_mm {
            -1
        } else if sign[idx] <= 0.0 || d == 0.0 {
            0
        } else {
            (d / delta).ceil().max(1.0) as i32
        };
    }
}

/// Marks the cells `points` fall in (inside the layers considered);
/// returns how many did.
pub fn mark_occupied(grid: &mut BurrGrid, points: impl Iterator<Item = Point3>) -> usize {
    let mut used = 0;
    for q in points {
        if let Some(c) = grid.cell_of(grid.to_uv(&q)) {
            if grid.layer[c] >= 0 {
                grid.raw[c] = true;
                used += 1;
            }
        }
    }
    used
}

/// The part itself (on or inside the contour) is solid: closing the union
/// of burr and part also bridges the gap scanners leave where the flash
/// meets the wall (that corner is rarely seen); the burr is what the
/// closed, smoothed union holds outside the contour. Sets the grid's burr
/// cells; returns the smoothed union (0..1 per cell).
pub fn close_and_smooth(grid: &mut BurrGrid, p: &HeightParams) -> Vec<f64> {
    let (nx, ny) = (grid.nx, grid.ny);
    let solid: Vec<bool> = grid
        .raw
        .iter()
        .zip(&grid.layer)
        .map(|(&b, &l)| b || l == 0)
        .collect();
    let r = (p.closing_mm / grid.cell_mm).round() as usize;
    let closed_g = if r > 0 {
        let d = morph(&solid, nx, ny, r, true, true);
        let d = morph(&d, nx, ny, r, true, false);
        let e = morph(&d, nx, ny, r, false, true);
        morph(&e, nx, ny, r, false, false)
    } else {
        solid
    };
    let smooth = gaussian(&closed_g, nx, ny, p.smooth_sigma_cells);
    grid.burr = smooth
        .iter()
        .zip(&grid.layer)
        .map(|(&f, &l)| f >= 0.5 && l > 0)
        .collect();
    smooth
}

/// The burr height at each contact point. Layer k of a point counts when
/// the burr reaches its outer edge, `k delta` out along the point's own
/// normal (burr height `h_k = k delta`), read on the smoothed union of burr
/// and part (bilinear between cell centres). Binning points into cells moves
/// the burr's outline out by half a cell on average; reading at the outer
/// edge rather than the middle of the band takes that half cell back.
pub fn walk_layers(
    grid: &BurrGrid,
    smooth: &[f64],
    contact: &[Point3],
    normal: &[Vec3],
    max_height_mm: f64,
) -> (Vec<f64>, Vec<bool>) {
    let (nx, ny, delta, u0, v0) = (grid.nx, grid.ny, grid.cell_mm, grid.u0, grid.v0);
    let value = |q: &Point3| -> Option<f64> {
        let (uu, vv) = grid.to_uv(q);
        let x = (uu - u0) / delta - 0.5;
        let y = (vv - v0) / delta - 0.5;
        let (i, j) = (x.floor(), y.floor());
        if i < 0.0 || j < 0.0 || i + 1.0 >= nx as f64 || j + 1.0 >= ny as f64 {
            return None;
        }
        let (fx, fy) = (x - i, y - j);
        let (i, j) = (i as usize, j as usize);
        let at = |a: usize, b: usize| smooth[b * nx + a];
        Some(
            at(i, j) * (1.0 - fx) * (1.0 - fy)
                + at(i + 1, j) * fx * (1.0 - fy)
                + at(i, j + 1) * (1.0 - fx) * fy
                + at(i + 1, j + 1) * fx * fy,
        )
    };
    let layers = (max_height_mm / delta).floor() as usize;
    contact
        .iter()
        .zip(normal)
        .map(|(c, nn)| {
            let mut count = 0;
            let mut wall = false;
            for k in 1..=layers {
                let q = c + nn * (k as f64 * delta);
                let Some(idx) = grid.cell_of(grid.to_uv(&q)) else {
                    break;
                };
                let l = grid.layer[idx];
                // Into the part again across a notch, or nearer another
                // stretch of the contour than this point (a concave corner,
                // the far wall of a notch): the flash there may have grown
                // from that wall. Two cells of slack for the discretisation.
                if (l == 0 && k > 1) || (l > 0 && (l as usize) + 2 < k) {
                    wall = true;
                    break;
                }
                if l < 0 || value(&q).is_none_or(|f| f < 0.5) {
                    break;
                }
                count = k;
            }
            (count as f64 * delta, wall && count > 0)
        })
        .unzip()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closing_fills_gaps_and_keeps_extent() {
        let (nx, ny) = (20, 5);
        let mut g = vec![false; nx * ny];
        for i in (2..16).step_by(2) {
            g[2 * nx + i] = true;
        }
        let d = morph(&g, nx, ny, 1, true, true);
        let c = morph(&d, nx, ny, 1, false, true);
        assert!((2..15).all(|i| c[2 * nx + i]));
        assert!(!c[2 * nx + 1] && !c[2 * nx + 15]);
        let f = gaussian(&c, nx, ny, 1.0);
        assert!(f[2 * nx + 8] > 0.3 && f[2 * nx + 8] < 0.5);
    }
}
