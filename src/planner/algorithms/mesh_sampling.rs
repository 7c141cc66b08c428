//! A mesh sampled near a tool path: the points of its triangles within a
//! reach of the TCPs' footprints (across the tool axis) and within a range
//! of heights along it, at about a spacing. A flat wall sampled at spacing
//! `s` is under-measured by a tool of radius `r` by at most `s² / (8 r)`.
//! CAD exports fan flat faces into slivers; a sliver is bisected across
//! its longest edge and sampled in rows, and pieces that leave the reach or
//! the heights are dropped.

use crate::planner::geometry::math::{Point3, Vec3};
use crate::planner::geometry::mesh::TriMesh;
use crate::planner::geometry::spatial::KdTree;
use rayon::prelude::*;

/// The TCPs projected along the axis (the tree's points), for radial
/// queries.
pub(crate) struct Footprints {
    pub(crate) tree: KdTree,
    pub(crate) axis: Vec3,
}

impl Footprints {
    pub(crate) fn new(tcp: &[Point3], axis: &Vec3) -> Self {
        let flat: Vec<Point3> = tcp.iter().map(|t| t - axis * axis.dot(&t.coords)).collect();
        Footprints {
            tree: KdTree::new(&flat),
            axis: *axis,
        }
    }
}

/// Which of `points` lie within `reach` of the TCPs' footprints, measured
/// across the axis.
pub fn near_path(points: &[Point3], tcp: &[Point3], axis: &Vec3, reach: f64) -> Vec<bool> {
    if tcp.is_empty() {
        return vec![false; points.len()];
    }
    let fp = Footprints::new(tcp, axis);
    let a = fp.axis;
    points
        .par_iter()
        .map(|p| {
            let flat = p - a * a.dot(&p.coords);
            fp.tree.nearest_within(&flat, reach).is_some()
        })
        .collect()
}

/// Points on the triangles of `mesh` that come within `reach` of the TCPs'
/// footprints (measured across the axis) and overlap the heights `h_range`
/// along it (absolute, `axis · p`), at about `spacing_mm`.
pub fn sample_near_path(
    mesh: &TriMesh,
    tcp: &[Point3],
    axis: &Vec3,
    reach: f64,
    h_range: (f64, f64),
    spacing_mm: f64,
) -> Vec<Point3> {
    sample_near_path_with(mesh, tcp, axis, reach, h_range, spacing_mm, &|p, _| p)
}

/// [`sample_near_path`] with each point's triangle normal (unit, outward
/// for a consistently wound mesh; zero for a degenerate triangle).
pub fn sample_near_path_normals(
    mesh: &TriMesh,
    tcp: &[Point3],
    axis: &Vec3,
    reach: f64,
    h_range: (f64, f64),
    spacing_mm: f64,
) -> Vec<(Point3, Vec3)> {
    sample_near_path_with(mesh, tcp, axis, reach, h_range, spacing_mm, &|p, n| (p, n))
}

fn sample_near_path_with<T: Send>(
    mesh: &TriMesh,
    tcp: &[Point3],
    axis: &Vec3,
    reach: f64,
    h_range: (f64, f64),
    spacing_mm: f64,
    emit: &(dyn Fn(Point3, Vec3) -> T + Sync),
) -> Vec<T> {
    if tcp.is_empty() {
        return Vec::new();
    }
    let fp = Footprints::new(tcp, axis);
    let a = fp.axis;
    let s = spacing_mm.max(0.02);
    // Pieces are split down to no larger than the reach or the heights'
    // window (a sliver fanned across a wall is dropped where it leaves
    // them), and no smaller than 4 samples across.
    let piece = (16.0 * s).min(reach.min(h_range.1 - h_range.0).max(4.0 * s));
    // Near the path across the axis, and within the heights along it.
    let near = |c: &Point3, rad: f64| {
        let h = a.dot(&c.coords);
        let flat = c - a * h;
        h + rad >= h_range.0
            && h - rad <= h_range.1
            && fp
                .tree
                .nearest(&flat)
                .is_some_and(|nb| nb.dist < reach + rad)
    };
    mesh.triangles
        .par_iter()
        .flat_map_iter(|t| {
            let mut out = Vec::new();
            let tri = t.map(|v| mesh.vertices[v as usize]);
            let h = tri.map(|q| a.dot(&q.coords));
            let (lo, hi) = (h[0].min(h[1]).min(h[2]), h[0].max(h[1]).max(h[2]));
            if hi >= h_range.0 && lo <= h_range.1 {
                sample_triangle(tri, (s, piece), &near, &mut out, 0);
            }
            let n = (tri[1] - tri[0])
                .cross(&(tri[2] - tri[0]))
                .try_normalize(1e-12)
                .unwrap_or_else(Vec3::zeros);
            out.into_iter().map(move |p| emit(p, n))
        })
        .collect()
}

/// Samples triangle `t` at about `s` where it is `near` the path: large
/// triangles are split (in four, slivers in two) and the pieces far from
/// the path dropped.
fn sample_triangle(
    t: [Point3; 3],
    (s, piece): (f64, f64),
    near: &dyn Fn(&Point3, f64) -> bool,
    out: &mut Vec<Point3>,
    depth: usize,
) {
    let [p0, p1, p2] = t;
    let c = Point3::from((p0.coords + p1.coords + p2.coords) / 3.0);
    let rad = (p0 - c).norm().max((p1 - c).norm()).max((p2 - c).norm());
    if !near(&c, rad) {
        return;
    }
    let e = [(p1 - p0).norm(), (p2 - p1).norm(), (p0 - p2).norm()];
    let longest = e[0].max(e[1]).max(e[2]);
    // A sliver (CAD exports fan them over flat faces): its height across
    // the longest edge is under a quarter of that edge. Split in four, it
    // would multiply into millions of slivers; it is bisected across its
    // longest edge instead and sampled in rows along it.
    let k = (0..3).max_by(|&i, &j| e[i].total_cmp(&e[j])).unwrap_or(0);
    let (b0, b1, apex) = (t[k], t[(k + 1) % 3], t[(k + 2) % 3]);
    let area2 = (b1 - b0).cross(&(apex - b0)).norm();
    let height = area2 / longest.max(1e-12);
    let sliver = 4.0 * height < longest;
    if longest > piece && depth < 48 {
        if sliver {
            let m = Point3::from((b0.coords + b1.coords) / 2.0);
            sample_triangle([b0, m, apex], (s, piece), near, out, depth + 1);
            sample_triangle([m, b1, apex], (s, piece), near, out, depth + 1);
            return;
        }
        let (m01, m12, m20) = (
            Point3::from((p0.coords + p1.coords) / 2.0),
            Point3::from((p1.coords + p2.coords) / 2.0),
            Point3::from((p2.coords + p0.coords) / 2.0),
        );
        for q in [
            [p0, m01, m20],
            [m01, p1, m12],
            [m20, m12, p2],
            [m01, m12, m20],
        ] {
            sample_triangle(q, (s, piece), near, out, depth + 1);
        }
        return;
    }
    if sliver {
        // Rows from the longest edge to the apex, `s` apart both ways.
        let n1 = ((longest / s).ceil() as usize).max(1);
        let n2 = ((height / s).ceil() as usize).max(1);
        // Each row as long as the sliver is there, `s` apart along it (the
        // last row is the apex alone).
        for j in 0..=n2 {
            let v = j as f64 / n2 as f64;
            let (r0, r1) = (b0 + (apex - b0) * v, b1 + (apex - b1) * v);
            let m = ((n1 as f64 * (1.0 - v)).ceil() as usize).max(1);
            for i in 0..=m {
                out.push(r0 + (r1 - r0) * (i as f64 / m as f64));
            }
        }
        return;
    }
    // Barycentric grid at about `s` along the longest edge.
    let m = ((longest / s).ceil() as usize).max(1);
    for i in 0..=m {
        for j in 0..=(m - i) {
            let (u, v) = (i as f64 / m as f64, j as f64 / m as f64);
            out.push(p0 + (p1 - p0) * u + (p2 - p0) * v);
        }
    }
}

/// How densely a mesh is sampled near a path to measure the tool body
/// against it: footprints within the tool radius plus `reach_mm`, at
/// `spacing_mm`.
#[derive(Debug, Clone, Copy)]
pub struct MeshSampling {
    pub reach_mm: f64,
    pub spacing_mm: f64,
}

/// The planner's own measure (the path stage's body clearance and the plan
/// checks against the adapted CAD).
pub const PLAN_SAMPLING: MeshSampling = MeshSampling {
    reach_mm: 2.0,
    spacing_mm: 0.4,
};

/// The evaluation's measure against the real part: a wider reach (the plan
/// may lie farther off the real part than off its own adapted CAD).
pub const TRUTH_SAMPLING: MeshSampling = MeshSampling {
    reach_mm: 3.0,
    spacing_mm: 0.5,
};

/// [`sample_near_path`] with a [`MeshSampling`] for a tool of `radius_mm`.
pub fn sample_for_tool(
    mesh: &TriMesh,
    tcp: &[Point3],
    axis: &Vec3,
    radius_mm: f64,
    h_range: (f64, f64),
    s: MeshSampling,
) -> Vec<Point3> {
    sample_near_path(
        mesh,
        tcp,
        axis,
        radius_mm + s.reach_mm,
        h_range,
        s.spacing_mm,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A wall x = 0 (y in [-20, 20], z in [0, 40]) meshed as a fan of
    /// 40 slivers from one corner, as CAD exports mesh flat faces: sampled
    /// near a path at x = 3 for the heights 10-12 mm, every point of the
    /// wall there has a sample within the spacing, and the samples stay
    /// near those heights (pieces that leave them dropped).
    #[test]
    fn a_fan_of_slivers_is_sampled_within_the_heights_only() {
        let mut mesh = TriMesh {
            vertices: vec![Point3::new(0.0, -20.0, 0.0)],
            triangles: Vec::new(),
        };
        // The far edges: up the side y = 20, then along the top z = 40.
        for k in 0..=40 {
            let t = k as f64 * 2.0;
            let p = if t <= 40.0 {
                Point3::new(0.0, 20.0, t)
            } else {
                Point3::new(0.0, 20.0 - (t - 40.0), 40.0)
            };
            mesh.vertices.push(p);
        }
        for k in 1..=40u32 {
            mesh.triangles.push([0, k, k + 1]);
        }
        let tcp: Vec<Point3> = (-15..=15)
            .map(|y| Point3::new(3.0, y as f64, 11.0))
            .collect();
        let s = 0.4;
        let pts = sample_near_path(&mesh, &tcp, &Vec3::z(), 4.0, (10.0, 12.0), s);
        assert!(!pts.is_empty());
        let tree = KdTree::new(&pts);
        for j in -150..=150 {
            for k in 0..=20 {
                let q = Point3::new(0.0, j as f64 * 0.1, 10.0 + k as f64 * 0.1);
                let d = tree.nearest(&q).map_or(f64::INFINITY, |nb| nb.dist);
                assert!(d <= s, "{q}: nearest sample {d:.2} mm away");
            }
        }
        // Within the heights but for pieces that straddle them (at most
        // the reach, 4 mm, beyond).
        assert!(pts.iter().all(|p| p.z > 10.0 - 4.0 && p.z < 12.0 + 4.0));
        // Not the whole wall's worth: under 40 samples per mm² of the band.
        let band = 30.0 * 10.0;
        assert!((pts.len() as f64) < 40.0 * band, "{} samples", pts.len());
    }
}
