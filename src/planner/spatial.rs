//! k-d tree over 3D points (kiddo's immutable tree), returning indices into
//! the point slice it was built from and exact Euclidean distances in mm.
//! The tree itself stores f32 coordinates relative to the points' centre
//! (half the memory, faster queries); distances are recomputed in f64, and
//! radius queries are widened by the f32 error and then filtered exactly.

use crate::planner::math::{Point3, Vec3};
use kiddo::SquaredEuclidean;

/// Leaf buckets of 8: nearest-neighbour queries (ICP) scan less per leaf.
type Tree = kiddo::immutable::float::kdtree::ImmutableKdTree<f32, u32, 3, 8>;
use std::num::NonZero;

pub struct KdTree {
    tree: Option<Tree>,
    points: Vec<Point3>,
    origin: Vec3,
}

/// A neighbour: index into the indexed points, and distance (mm).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Neighbour {
    pub index: usize,
    pub dist: f64,
}

impl KdTree {
    pub fn new(points: &[Point3]) -> Self {
        let origin = crate::planner::math::Aabb::from_points(points)
            .map_or(Vec3::zeros(), |b| b.center().coords);
        let coords: Vec<[f32; 3]> = points
            .iter()
            .map(|p| {
                let d = p.coords - origin;
                [d.x as f32, d.y as f32, d.z as f32]
            })
            .collect();
        KdTree {
            tree: (!coords.is_empty()).then(|| Tree::new_from_slice(&coords)),
            points: points.to_vec(),
            origin,
        }
    }
    pub fn len(&self) -> usize {
        self.points.len()
    }
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }
    fn q(&self, q: &Point3) -> [f32; 3] {
        let d = q.coords - self.origin;
        [d.x as f32, d.y as f32, d.z as f32]
    }
    fn exact(&self, q: &Point3, index: u32) -> Neighbour {
        let index = index as usize;
        Neighbour {
            index,
            dist: (self.points[index] - q).norm(),
        }
    }

    pub fn nearest(&self, q: &Point3) -> Option<Neighbour> {
        let t = self.tree.as_ref()?;
        Some(self.exact(q, t.nearest_one::<SquaredEuclidean>(&self.q(q)).item))
    }

    /// The `k` nearest, closest first (fewer if the tree has fewer points).
    pub fn knn(&self, q: &Point3, k: usize) -> Vec<Neighbour> {
        let (Some(t), Some(k)) = (self.tree.as_ref(), NonZero::new(k.min(self.points.len())))
        else {
            return Vec::new();
        };
        let mut v: Vec<Neighbour> = t
            .nearest_n::<SquaredEuclidean>(&self.q(q), k)
            .into_iter()
            .map(|n| self.exact(q, n.item))
            .collect();
        v.sort_by(|a, b| a.dist.total_cmp(&b.dist).then(a.index.cmp(&b.index)));
        v
    }

    /// All points within `radius` (inclusive), closest first.
    pub fn radius(&self, q: &Point3, radius: f64) -> Vec<Neighbour> {
        let Some(t) = self.tree.as_ref() else {
            return Vec::new();
        };
        let scale = (q.coords - self.origin).norm() + radius;
        let r = radius + 1e-6 * scale + 1e-9;
        let mut v: Vec<Neighbour> = t
            .within_unsorted::<SquaredEuclidean>(&self.q(q), (r * r) as f32)
            .into_iter()
            .map(|n| self.exact(q, n.item))
            .filter(|n| n.dist <= radius)
            .collect();
        v.sort_by(|a, b| a.dist.total_cmp(&b.dist).then(a.index.cmp(&b.index)));
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::planner::rng::Rng;

    fn brute(points: &[Point3], q: &Point3) -> Vec<(usize, f64)> {
        let mut v: Vec<(usize, f64)> = points
            .iter()
            .enumerate()
            .map(|(i, p)| (i, (p - q).norm()))
            .collect();
        v.sort_by(|a, b| a.1.total_cmp(&b.1));
        v
    }

    #[test]
    fn matches_brute_force() {
        let mut r = Rng::new(11);
        // Clustered data with exact duplicates, as voxel grids and scans give.
        let mut pts: Vec<Point3> = (0..3000)
            .map(|_| {
                Point3::new(
                    r.range(-50.0, 50.0),
                    r.range(-20.0, 20.0),
                    r.range(0.0, 5.0),
                )
            })
            .collect();
        for i in 0..200 {
            pts.push(pts[i]);
        }
        let tree = KdTree::new(&pts);
        for _ in 0..200 {
            let q = Point3::new(
                r.range(-60.0, 60.0),
                r.range(-25.0, 25.0),
                r.range(-1.0, 6.0),
            );
            let b = brute(&pts, &q);
            let n = tree.nearest(&q).unwrap();
            assert!((n.dist - b[0].1).abs() < 1e-9);
            let k = tree.knn(&q, 10);
            assert_eq!(k.len(), 10);
            for (a, e) in k.iter().zip(&b) {
                assert!((a.dist - e.1).abs() < 1e-9);
            }
            let rad = tree.radius(&q, 4.0);
            let expect = b.iter().filter(|e| e.1 <= 4.0).count();
            assert_eq!(rad.len(), expect);
            assert!(rad.windows(2).all(|w| w[0].dist <= w[1].dist));
        }
    }

    #[test]
    fn empty_tree_answers_nothing() {
        let t = KdTree::new(&[]);
        assert!(t.nearest(&Point3::origin()).is_none());
        assert!(t.knn(&Point3::origin(), 3).is_empty());
        assert!(t.radius(&Point3::origin(), 1.0).is_empty());
    }
}
