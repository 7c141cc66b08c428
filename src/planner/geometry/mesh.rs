//! Triangle meshes (mm), their normals, area-uniform sampling, plane sections
//! and the conversion to parry3d for ray casts and closest-point queries.

use crate::planner::core::error::{Error, Result};
use crate::planner::core::rng::Rng;
use crate::planner::geometry::cloud::PointCloud;
use crate::planner::geometry::math::{Aabb, Iso3, Plane, Point3, Vec3};
use std::collections::HashMap;

#[derive(Debug, Clone, Default, PartialEq)]
pub struct TriMesh {
    pub vertices: Vec<Point3>,
    /// Counter-clockwise seen from outside (outward normals).
    pub triangles: Vec<[u32; 3]>,
}

/// A polyline; `closed` when its last point connects back to its first.
#[derive(Debug, Clone, PartialEq)]
pub struct Polyline {
    pub points: Vec<Point3>,
    pub closed: bool,
}

impl Polyline {
    pub fn length(&self) -> f64 {
        let n = self.points.len();
        let open: f64 = self.points.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
        if self.closed && n > 1 {
            open + (self.points[0] - self.points[n - 1]).norm()
        } else {
            open
        }
    }

    /// Points at (nearly) equal arc-length spacing, at most `spacing_mm` apart.
    pub fn resample(&self, spacing_mm: f64) -> Polyline {
        let n = self.points.len();
        if n < 2 || spacing_mm <= 0.0 {
            return self.clone();
        }
        let mut pts = self.points.clone();
        if self.closed {
            pts.push(self.points[0]);
        }
        Polyline {
            points: arc_length_stations(&pts, self.closed, spacing_mm)
                .into_iter()
                .map(|(j, t)| pts[j] + (pts[j + 1] - pts[j]) * t)
                .collect(),
            closed: self.closed,
        }
    }
}

/// Stations at (nearly) equal arc-length spacing, at most `spacing_mm`
/// apart, along the polyline `pts` (for a closed one, with its first point
/// repeated at the end): each as (segment `j`, parameter `t` along
/// `pts[j] -> pts[j + 1]`), so paired data can be interpolated alike.
pub fn arc_length_stations(pts: &[Point3], closed: bool, spacing_mm: f64) -> Vec<(usize, f64)> {
    if pts.len() < 2 {
        return Vec::new();
    }
    let total: f64 = pts.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
    let segs = ((total / spacing_mm).ceil() as usize).max(1);
    let step = total / segs as f64;
    let count = if closed { segs } else { segs + 1 };
    let mut out = Vec::with_capacity(count);
    let (mut j, mut acc) = (0usize, 0.0);
    for k in 0..count {
        let s = k as f64 * step;
        while j + 2 < pts.len() && acc + (pts[j + 1] - pts[j]).norm() < s {
            acc += (pts[j + 1] - pts[j]).norm();
            j += 1;
        }
        let len = (pts[j + 1] - pts[j]).norm();
        let t = if len > 0.0 {
            ((s - acc) / len).clamp(0.0, 1.0)
        } else {
            0.0
        };
        out.push((j, t));
    }
    out
}

impl TriMesh {
    pub fn new(vertices: Vec<Point3>, triangles: Vec<[u32; 3]>) -> Self {
        TriMesh {
            vertices,
            triangles,
        }
    }

    pub fn aabb(&self) -> Option<Aabb> {
        Aabb::from_points(&self.vertices)
    }

    /// Checks indices, finiteness and that there is at least one triangle.
    pub fn validate(&self) -> Result<()> {
        if self.triangles.is_empty() {
            return Err(Error::invalid("mesh has no triangles"));
        }
        let n = self.vertices.len();
        if let Some((i, t)) = self
            .triangles
            .iter()
            .enumerate()
            .find(|(_, t)| t.iter().any(|&v| v as usize >= n))
        {
            return Err(Error::invalid(format!(
                "triangle {i} indexes vertex {} but the mesh has {n} vertices",
                t.iter().max().copied().unwrap_or(0)
            )));
        }
        if let Some(i) = self
            .vertices
            .iter()
            .position(|p| !p.coords.iter().all(|v| v.is_finite()))
        {
            return Err(Error::invalid(format!(
                "vertex {i} has a non-finite coordinate"
            )));
        }
        Ok(())
    }

    fn corners(&self, t: &[u32; 3]) -> [Point3; 3] {
        [
            self.vertices[t[0] as usize],
            self.vertices[t[1] as usize],
            self.vertices[t[2] as usize],
        ]
    }

    /// Area-weighted (un-normalised cross product) normal of each triangle.
    fn face_cross(&self) -> Vec<Vec3> {
        self.triangles
            .iter()
            .map(|t| {
                let [a, b, c] = self.corners(t);
                (b - a).cross(&(c - a))
            })
            .collect()
    }

    /// Unit normal of each triangle (zero for degenerate triangles).
    pub fn face_normals(&self) -> Vec<Vec3> {
        self.face_cross()
            .into_iter()
            .map(|n| n.try_normalize(0.0).unwrap_or_else(Vec3::zeros))
            .collect()
    }

    /// Area-weighted unit vertex normals.
    pub fn vertex_normals(&self) -> Vec<Vec3> {
        let mut acc = vec![Vec3::zeros(); self.vertices.len()];
        for (t, n) in self.triangles.iter().zip(self.face_cross()) {
            for &v in t {
                acc[v as usize] += n;
            }
        }
        acc.into_iter()
            .map(|n| n.try_normalize(0.0).unwrap_or_else(Vec3::zeros))
            .collect()
    }

    pub fn area(&self) -> f64 {
        self.face_cross().iter().map(|n| 0.5 * n.norm()).sum()
    }

    /// Signed volume (positive for a closed mesh with outward normals).
    pub fn volume(&self) -> f64 {
        self.triangles
            .iter()
            .map(|t| {
                let [a, b, c] = self.corners(t);
                a.coords.dot(&b.coords.cross(&c.coords)) / 6.0
            })
            .sum()
    }

    pub fn transform(&mut self, t: &Iso3) {
        for p in &mut self.vertices {
            *p = t * *p;
        }
    }

    pub fn scale(&mut self, s: f64) {
        for p in &mut self.vertices {
            p.coords *= s;
        }
    }

    /// Appends another mesh (indices shifted).
    pub fn append(&mut self, other: &TriMesh) {
        let off = self.vertices.len() as u32;
        self.vertices.extend_from_slice(&other.vertices);
        self.triangles.extend(
            other
                .triangles
                .iter()
                .map(|t| [t[0] + off, t[1] + off, t[2] + off]),
        );
    }

    /// Merges vertices that coincide to within 1e-7 of the bounding-box
    /// diagonal (STL triangle soups, whose exporters round corners slightly
    /// differently per facet) and drops triangles that become degenerate.
    pub fn weld(&mut self) {
        let eps = self
            .aabb()
            .map_or(1.0, |b| b.diagonal() * 1e-7)
            .max(f64::MIN_POSITIVE);
        let mut map: HashMap<[i64; 3], u32> = HashMap::with_capacity(self.vertices.len());
        let mut remap = Vec::with_capacity(self.vertices.len());
        let mut verts = Vec::new();
        for p in &self.vertices {
            let q = |v: f64| (v / eps).round() as i64;
            let key = [q(p.x), q(p.y), q(p.z)];
            let id = *map.entry(key).or_insert_with(|| {
                verts.push(*p);
                (verts.len() - 1) as u32
            });
            remap.push(id);
        }
        self.vertices = verts;
        self.triangles = self
            .triangles
            .iter()
            .map(|t| {
                [
                    remap[t[0] as usize],
                    remap[t[1] as usize],
                    remap[t[2] as usize],
                ]
            })
            .filter(|t| t[0] != t[1] && t[1] != t[2] && t[0] != t[2])
            .collect();
    }

    /// Splits every edge longer than `max_edge` at its midpoint, round after
    /// round, until none is (or the mesh would pass `max_triangles`): a
    /// triangle with one long edge becomes two, with two three, with three
    /// four. The split is decided per edge, so neighbours stay conforming.
    /// CAD exports triangulate flat faces with a few long slivers; a
    /// deformation sampled at the vertices cannot bend those.
    pub fn refine_edges(&mut self, max_edge: f64, max_triangles: usize) -> Result<()> {
        if !(max_edge.is_finite() && max_edge > 0.0) {
            return Err(Error::invalid(format!(
                "mesh refinement: the edge limit must be > 0 (is {max_edge})"
            )));
        }
        for _ in 0..32 {
            let mut mid: HashMap<(u32, u32), u32> = HashMap::new();
            let key = |a: u32, b: u32| (a.min(b), a.max(b));
            for t in &self.triangles {
                for k in 0..3 {
                    let (a, b) = (t[k], t[(k + 1) % 3]);
                    let (pa, pb) = (self.vertices[a as usize], self.vertices[b as usize]);
                    if (pb - pa).norm() > max_edge && !mid.contains_key(&key(a, b)) {
                        self.vertices.push(nalgebra::center(&pa, &pb));
                        mid.insert(key(a, b), (self.vertices.len() - 1) as u32);
                    }
                }
            }
            if mid.is_empty() {
                return Ok(());
            }
            let mut out = Vec::with_capacity(self.triangles.len() * 2);
            for t in &self.triangles {
                let m: [Option<u32>; 3] =
                    std::array::from_fn(|k| mid.get(&key(t[k], t[(k + 1) % 3])).copied());
                match m.iter().filter(|x| x.is_some()).count() {
                    0 => out.push(*t),
                    1 => {
                        // Edge k (t[k], t[k+1]) split at m.
                        let k = m.iter().position(|x| x.is_some()).unwrap_or(0);
                        let (a, b, c) = (t[k], t[(k + 1) % 3], t[(k + 2) % 3]);
                        let x = m[k].unwrap_or(a);
                        out.push([a, x, c]);
                        out.push([x, b, c]);
                    }
                    2 => {
                        // The unsplit edge k: (a, b); split b-c at y, c-a at z.
                        let k = m.iter().position(|x| x.is_none()).unwrap_or(0);
                        let (a, b, c) = (t[k], t[(k + 1) % 3], t[(k + 2) % 3]);
                        let y = m[(k + 1) % 3].unwrap_or(b);
                        let z = m[(k + 2) % 3].unwrap_or(c);
                        out.push([z, y, c]);
                        // The quad a, b, y, z by its shorter diagonal.
                        let d_ay = (self.vertices[a as usize] - self.vertices[y as usize]).norm();
                        let d_bz = (self.vertices[b as usize] - self.vertices[z as usize]).norm();
                        if d_ay <= d_bz {
                            out.push([a, b, y]);
                            out.push([a, y, z]);
                        } else {
                            out.push([a, b, z]);
                            out.push([b, y, z]);
                        }
                    }
                    _ => {
                        let (a, b, c) = (t[0], t[1], t[2]);
                        let (x, y, z) = (m[0].unwrap_or(a), m[1].unwrap_or(b), m[2].unwrap_or(c));
                        out.extend([[a, x, z], [x, b, y], [z, y, c], [x, y, z]]);
                    }
                }
            }
            if out.len() > max_triangles {
                return Err(Error::invalid(format!(
                    "mesh refinement: splitting edges to {max_edge} mm would take the mesh past {max_triangles} triangles; use a longer edge"
                )));
            }
            self.triangles = out;
        }
        Ok(())
    }

    /// The parry3d mesh, for ray casts and closest-point queries.
    pub fn to_parry(&self) -> Result<parry3d_f64::shape::TriMesh> {
        self.validate()?;
        parry3d_f64::shape::TriMesh::new(self.vertices.clone(), self.triangles.clone())
            .map_err(|e| Error::invalid(format!("mesh cannot be indexed for queries: {e}")))
    }

    /// `count` points uniformly distributed over the surface (area-weighted
    /// triangle choice, uniform barycentric), with the face normals.
    pub fn sample_uniform(&self, count: usize, seed: u64) -> Result<PointCloud> {
        self.validate()?;
        let cross = self.face_cross();
        let mut cdf = Vec::with_capacity(cross.len());
        let mut acc = 0.0;
        for c in &cross {
            acc += c.norm();
            cdf.push(acc);
        }
        if acc <= 0.0 {
            return Err(Error::invalid("mesh has zero surface area"));
        }
        let mut rng = Rng::new(seed);
        let mut points = Vec::with_capacity(count);
        let mut normals = Vec::with_capacity(count);
        for _ in 0..count {
            let r = rng.uniform() * acc;
            let ti = cdf.partition_point(|&c| c <= r).min(cdf.len() - 1);
            let [a, b, c] = self.corners(&self.triangles[ti]);
            let (mut u, mut v) = (rng.uniform(), rng.uniform());
            if u + v > 1.0 {
                u = 1.0 - u;
                v = 1.0 - v;
            }
            points.push(a + (b - a) * u + (c - a) * v);
            normals.push(cross[ti].normalize());
        }
        Ok(PointCloud {
            points,
            normals: Some(normals),
            ..Default::default()
        })
    }

    /// Points sampled at a surface density of one per `spacing_mm²`.
    pub fn sample_spacing(&self, spacing_mm: f64, seed: u64) -> Result<PointCloud> {
        if spacing_mm.is_nan() || spacing_mm <= 0.0 {
            return Err(Error::invalid("sample spacing must be > 0 mm"));
        }
        let n = (self.area() / (spacing_mm * spacing_mm)).ceil() as usize;
        self.sample_uniform(n.max(1), seed)
    }

    /// The section of the mesh by a plane, as polylines chained through shared
    /// edges. Vertices exactly on the plane are treated as lying on its positive
    /// side (symbolic perturbation), so every crossing is through an edge
    /// interior and the result is well defined. Loops come out closed; a
    /// section through an open mesh boundary comes out open.
    pub fn section(&self, plane: &Plane) -> Vec<Polyline> {
        let side: Vec<f64> = self
            .vertices
            .iter()
            .map(|p| plane.signed_distance(p))
            .collect();
        self.section_chains(&side, true)
            .into_iter()
            .filter_map(|c| {
                let points: Vec<Point3> = c.crossings.iter().map(|x| x.on(self)).collect();
                (points.len() >= 2).then_some(Polyline {
                    points,
                    closed: c.closed,
                })
            })
            .collect()
    }

    /// The section as chains of edge crossings, from each vertex's signed
    /// distance `side` to the plane. Vertices with `side == 0` count as lying
    /// on the positive side when `zero_positive`, else on the negative side
    /// (the two symbolic perturbations: a plane that contains faces cuts
    /// just below or just above them). Every chain keeps, for each crossing,
    /// the edge, the parameter along it and the triangles on either side,
    /// so a mesh of the same topology (a deformed copy) gives the matching
    /// points.
    pub fn section_chains(&self, side: &[f64], zero_positive: bool) -> Vec<SectionChain> {
        let pos = |i: u32| {
            let d = side[i as usize];
            if zero_positive {
                d >= 0.0
            } else {
                d > 0.0
            }
        };
        let edge_key = |a: u32, b: u32| if a < b { (a, b) } else { (b, a) };
        // Each crossing triangle gives a directed segment between two edges,
        // oriented so loops run counter-clockwise about the plane normal.
        let mut next: HashMap<(u32, u32), ((u32, u32), u32)> = HashMap::new();
        for (ti, t) in self.triangles.iter().enumerate() {
            let mut cut = Vec::with_capacity(2);
            for k in 0..3 {
                let (a, b) = (t[k], t[(k + 1) % 3]);
                if pos(a) != pos(b) {
                    cut.push((a, b));
                }
            }
            if cut.len() != 2 {
                continue;
            }
            // Edge leaving the positive side -> edge entering it, walking the
            // triangle's CCW order, gives CCW loops seen from +normal.
            let (e0, e1) = if pos(cut[0].0) {
                (cut[0], cut[1])
            } else {
                (cut[1], cut[0])
            };
            next.insert(edge_key(e0.0, e0.1), (edge_key(e1.0, e1.1), ti as u32));
        }
        let crossing = |(a, b): (u32, u32), before: Option<u32>, after: Option<u32>| {
            let (da, db) = (side[a as usize], side[b as usize]);
            let t = if da == db { 0.0 } else { da / (da - db) };
            Crossing {
                a,
                b,
                t: t.clamp(0.0, 1.0),
                before,
                after,
            }
        };
        let mut starts: Vec<(u32, u32)> = next.keys().copied().collect();
        starts.sort_unstable();
        // Open chains start at edges that nothing points to.
        let pointed: std::collections::HashSet<(u32, u32)> = next.values().map(|v| v.0).collect();
        starts.sort_by_key(|k| pointed.contains(k));
        let mut used = std::collections::HashSet::new();
        let mut out = Vec::new();
        for s in starts {
            if used.contains(&s) {
                continue;
            }
            let mut xs: Vec<Crossing> = Vec::new();
            let mut cur = s;
            let mut closed = false;
            let mut before = None;
            loop {
                used.insert(cur);
                let step = next.get(&cur).copied();
                xs.push(crossing(cur, before, step.map(|v| v.1)));
                match step {
                    Some((n, _)) if n == s => {
                        closed = true;
                        break;
                    }
                    Some((n, t)) if !used.contains(&n) => {
                        before = Some(t);
                        cur = n;
                    }
                    Some((n, t)) => {
                        xs.push(crossing(n, Some(t), None));
                        break;
                    }
                    None => break,
                }
            }
            if closed {
                // The first crossing is also entered from the last triangle.
                let last = xs.last().and_then(|x| x.after);
                if let Some(f) = xs.first_mut() {
                    f.before = last;
                }
            }
            out.push(SectionChain {
                crossings: xs,
                closed,
            });
        }
        out
    }
}

/// Where a plane section crosses a mesh edge: the point `a + t (b - a)`,
/// between the triangle the chain comes from and the one it goes to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Crossing {
    pub a: u32,
    pub b: u32,
    pub t: f64,
    pub before: Option<u32>,
    pub after: Option<u32>,
}

impl Crossing {
    /// The crossing's point on `mesh` (this mesh or one of the same topology).
    pub fn on(&self, mesh: &TriMesh) -> Point3 {
        let (pa, pb) = (
            mesh.vertices[self.a as usize],
            mesh.vertices[self.b as usize],
        );
        pa + (pb - pa) * self.t
    }
}

/// One connected piece of a plane section.
#[derive(Debug, Clone, PartialEq)]
pub struct SectionChain {
    pub crossings: Vec<Crossing>,
    pub closed: bool,
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// An axis-aligned closed box mesh with outward normals.
    pub fn cube(size: f64) -> TriMesh {
        let s = size;
        let v: Vec<Point3> = (0..8)
            .map(|i| {
                Point3::new(
                    if i & 1 == 1 { s } else { 0.0 },
                    if i & 2 == 2 { s } else { 0.0 },
                    if i & 4 == 4 { s } else { 0.0 },
                )
            })
            .collect();
        let quads = [
            [0, 2, 3, 1],
            [4, 5, 7, 6],
            [0, 1, 5, 4],
            [2, 6, 7, 3],
            [0, 4, 6, 2],
            [1, 3, 7, 5],
        ];
        let mut t = Vec::new();
        for q in quads {
            t.push([q[0], q[1], q[2]]);
            t.push([q[0], q[2], q[3]]);
        }
        TriMesh::new(v, t)
    }

    #[test]
    fn cube_area_volume_normals() {
        let m = cube(2.0);
        assert!((m.area() - 24.0).abs() < 1e-12);
        assert!((m.volume() - 8.0).abs() < 1e-12);
        let vn = m.vertex_normals();
        let c = Point3::new(1.0, 1.0, 1.0);
        for (p, n) in m.vertices.iter().zip(&vn) {
            assert!((p - c).dot(n) > 0.0, "vertex normals point outward");
        }
    }

    #[test]
    fn uniform_sampling_is_area_uniform_and_on_surface() {
        let m = cube(10.0);
        let c = m.sample_uniform(60000, 1).unwrap();
        let top = c
            .points
            .iter()
            .filter(|p| (p.z - 10.0).abs() < 1e-9)
            .count();
        let frac = top as f64 / c.len() as f64;
        assert!((frac - 1.0 / 6.0).abs() < 0.01, "top share {frac}");
        for (p, n) in c.points.iter().zip(c.normals.as_ref().unwrap()) {
            let on = [p.x, p.y, p.z]
                .iter()
                .any(|v| v.abs() < 1e-9 || (v - 10.0).abs() < 1e-9);
            assert!(on);
            assert!((n.norm() - 1.0).abs() < 1e-9);
        }
    }

    #[test]
    fn section_of_cube_is_one_ccw_square_even_through_vertices() {
        let m = cube(4.0);
        // Through the middle, and exactly through the top vertices (z = 4).
        for z in [2.0, 4.0] {
            let pl = Plane::from_point_normal(&Point3::new(0.0, 0.0, z), &Vec3::z()).unwrap();
            let s = m.section(&pl);
            assert_eq!(s.len(), 1, "z={z}");
            assert!(s[0].closed);
            assert!((s[0].length() - 16.0).abs() < 1e-9, "len {}", s[0].length());
            let p = &s[0].points;
            let area: f64 = (0..p.len())
                .map(|i| {
                    let (a, b) = (p[i], p[(i + 1) % p.len()]);
                    a.x * b.y - b.x * a.y
                })
                .sum::<f64>()
                * 0.5;
            assert!((area - 16.0).abs() < 1e-9, "CCW area {area}");
        }
    }

    #[test]
    fn weld_merges_soup() {
        let m = cube(1.0);
        let mut soup = TriMesh::default();
        for t in &m.triangles {
            let base = soup.vertices.len() as u32;
            for &v in t {
                soup.vertices.push(m.vertices[v as usize]);
            }
            soup.triangles.push([base, base + 1, base + 2]);
        }
        soup.weld();
        assert_eq!(soup.vertices.len(), 8);
        assert_eq!(soup.triangles.len(), 12);
    }

    #[test]
    fn resample_spacing() {
        let pl = Polyline {
            points: vec![
                Point3::new(0.0, 0.0, 0.0),
                Point3::new(10.0, 0.0, 0.0),
                Point3::new(10.0, 10.0, 0.0),
                Point3::new(0.0, 10.0, 0.0),
            ],
            closed: true,
        };
        let r = pl.resample(1.0);
        assert_eq!(r.points.len(), 40);
        assert!((r.length() - 40.0).abs() < 1e-9);
    }

    #[test]
    fn invalid_meshes_are_errors() {
        let mut m = cube(1.0);
        m.triangles.push([0, 1, 99]);
        assert!(m.validate().is_err());
        assert!(m.to_parry().is_err());
        assert!(TriMesh::default().validate().is_err());
    }

    #[test]
    fn refined_edges_are_short_and_the_mesh_stays_closed() {
        let mut m = cube(10.0);
        let (a0, v0) = (m.area(), m.volume());
        m.refine_edges(3.0, 100_000).unwrap();
        for t in &m.triangles {
            for k in 0..3 {
                let d = m.vertices[t[k] as usize] - m.vertices[t[(k + 1) % 3] as usize];
                assert!(d.norm() <= 3.0 + 1e-9, "edge {}", d.norm());
            }
        }
        assert!((m.area() - a0).abs() < 1e-6 && (m.volume() - v0).abs() < 1e-6);
        // Closed and conforming: every directed edge has its reverse.
        let mut edges = std::collections::HashSet::new();
        for t in &m.triangles {
            for k in 0..3 {
                edges.insert((t[k], t[(k + 1) % 3]));
            }
        }
        assert!(edges.iter().all(|(a, b)| edges.contains(&(*b, *a))));
        assert!(m.refine_edges(0.01, 1000).is_err());
        assert!(m.refine_edges(f64::NAN, 1000).is_err());
    }
}
