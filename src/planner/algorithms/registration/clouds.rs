//! The two point sets of a registration: the target (with its search
//! structures) and the moving source, each with the normals or
//! covariances the cost needs.

use crate::planner::geometry::knn_grid::KnnGrid;
use crate::planner::geometry::math::{Point3, Vec3};
use crate::planner::geometry::spatial::KdTree;
use nalgebra::Matrix3;

/// A point set to register against: points, their k-d tree, and the
/// normals / covariances the cost needs.
pub struct Target<'a> {
    pub points: &'a [Point3],
    pub tree: &'a KdTree,
    /// A [`KnnGrid`] of `points` for the correspondence search, where the
    /// caller aligns to this target several times and builds it once
    /// (`KnnGrid::new(points, TARGET_GRID_K)`); `None`: [`super::align`] builds
    /// its own.
    pub grid: Option<&'a KnnGrid>,
    pub normals: Option<&'a [Vec3]>,
    pub covariances: Option<&'a [Matrix3<f64>]>,
}

/// The moving point set.
pub struct Source<'a> {
    pub points: &'a [Point3],
    pub normals: Option<&'a [Vec3]>,
    pub covariances: Option<&'a [Matrix3<f64>]>,
}
