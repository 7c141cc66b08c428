//! A cloud prepared for registration: downsampled, outliers removed, with
//! local frames; and the CAD's reference cloud sampled on its faces.

use crate::planner::algorithms::registration::{Source, Target};
use crate::planner::core::error::Result;
use crate::planner::geometry::cloud::PointCloud;
use crate::planner::geometry::knn_grid::KnnGrid;
use crate::planner::geometry::normals::{local_frames, LocalFrames, Orientation};
use crate::planner::geometry::outliers::statistical_outliers;
use crate::planner::geometry::spatial::KdTree;
use crate::planner::geometry::voxel::voxel_downsample;
use nalgebra::Matrix3;

/// A preprocessed cloud, ready for registration.
#[derive(Debug, Clone)]
pub struct Prepared {
    pub cloud: PointCloud,
    pub frames: LocalFrames,
    /// Points in, after voxel downsampling, after outlier removal.
    pub counts: [usize; 3],
}

impl Prepared {
    /// The cloud as a registration target with its normals and covariances
    /// (`tree` and `grid` built on its points).
    pub fn as_target<'a>(&'a self, tree: &'a KdTree, grid: Option<&'a KnnGrid>) -> Target<'a> {
        Target {
            points: &self.cloud.points,
            tree,
            grid,
            normals: Some(&self.frames.normals),
            covariances: Some(&self.frames.covariances),
        }
    }

    /// The cloud as a registration source with its normals and covariances.
    pub fn as_source(&self) -> Source<'_> {
        Source {
            points: &self.cloud.points,
            normals: Some(&self.frames.normals),
            covariances: Some(&self.frames.covariances),
        }
    }
}

/// Voxel downsampling, outlier removal, normals and covariances.
pub fn prepare(
    cloud: &PointCloud,
    voxel_mm: f64,
    outlier_k: usize,
    outlier_std: f64,
    normal_k: usize,
    orient: Orientation<'_>,
) -> Result<Prepared> {
    let down = voxel_downsample(cloud, voxel_mm)?;
    let n_down = down.len();
    let kept = if outlier_k > 0 && down.len() > outlier_k {
        statistical_outliers(&down, outlier_k, outlier_std)?
    } else {
        (0..down.len()).collect()
    };
    let mut c = down.select(&kept);
    // Toward the sensors where every view's is known, else `orient`.
    let sensors = c.point_viewpoints();
    let orient = sensors.as_deref().map_or(orient, Orientation::TowardEach);
    let frames = local_frames(&c.points, normal_k, orient)?;
    c.normals = Some(frames.normals.clone());
    Ok(Prepared {
        counts: [cloud.len(), n_down, c.len()],
        cloud: c,
        frames,
    })
}

/// A reference cloud on a mesh: area-uniform samples at `spacing_mm` with the
/// faces' outward normals and plane covariances (exact, no PCA needed).
pub fn mesh_reference(
    mesh: &crate::planner::geometry::mesh::TriMesh,
    spacing_mm: f64,
    seed: u64,
) -> Result<Prepared> {
    let c = mesh.sample_spacing(spacing_mm, seed)?;
    let normals = c.normals_of("the CAD reference cloud")?.to_vec();
    let covariances = normals
        .iter()
        .map(|n| Matrix3::identity() - n * n.transpose() * (1.0 - 1e-3))
        .collect();
    let n = c.len();
    Ok(Prepared {
        counts: [n, n, n],
        frames: LocalFrames {
            normals,
            covariances,
            curvature: vec![0.0; n],
            rim_score: vec![0.0; n],
            degenerate: 0,
        },
        cloud: c,
    })
}
