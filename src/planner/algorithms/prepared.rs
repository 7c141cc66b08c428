//! A cloud prepared for registration: downsampled, outliers removed, with
//! local frames; and the CAD's reference cloud sampled on its faces.

use crate::planner::algorithms::registration::{Source, Target};
use crate::planner::core::error::Result;
use crate::planner::geometry::cloud::PointCloud;
use crate::planner::geometry::knn_grid::KnnGrid;
use crate::planner::geometry::normals::{local_frames, LocalFrames, Orientation};
use crate::planner::geometry::outliers::outliers_and_spared;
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
    /// The voxel points the outlier removal took out that are no sparser
    /// than the surface around them (a wall seen at a grazing angle), with
    /// their normals and views. Not registered on (the paper's cleaning
    /// stands for the registration); read as part of the scanned surface by
    /// what looks for the part's walls (the segmentation's non-burr data,
    /// the checks on the scanned wall).
    pub spared: PointCloud,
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

/// Voxel downsampling, outlier removal (sparing the sparse surface of a
/// wall seen at a grazing angle), normals and covariances.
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
    let (kept, spared) = if outlier_k > 0 && down.len() > outlier_k {
        outliers_and_spared(&down, outlier_k, outlier_std)?
    } else {
        ((0..down.len()).collect(), Vec::new())
    };
    let mut c = down.select(&kept);
    // Toward the sensors where every view's is known, else `orient`.
    let sensors = c.point_viewpoints();
    let orient_kept = sensors.as_deref().map_or(orient, Orientation::TowardEach);
    let frames = local_frames(&c.points, normal_k, orient_kept)?;
    c.normals = Some(frames.normals.clone());
    let spared = spared_with_normals(&down, &c, &spared, voxel_mm, normal_k, orient)?;
    Ok(Prepared {
        counts: [cloud.len(), n_down, c.len()],
        cloud: c,
        frames,
        spared,
    })
}

/// The spared points of `down` with their normals, each from its
/// neighbours among the spared and the kept points (`kept`) near them; the
/// kept points' own frames are left as they are.
fn spared_with_normals(
    down: &PointCloud,
    kept: &PointCloud,
    spared: &[usize],
    voxel_mm: f64,
    normal_k: usize,
    orient: Orientation<'_>,
) -> Result<PointCloud> {
    if spared.is_empty() {
        return Ok(PointCloud::default());
    }
    let s = down.select(spared);
    let st = KdTree::new(&s.points);
    // The kept points within reach of a spared point's neighbourhood.
    let reach = 3.0 * voxel_mm.max(1e-3);
    let near: Vec<usize> = (0..kept.len())
        .filter(|&i| st.nearest_within(&kept.points[i], reach).is_some())
        .collect();
    let mut both = s.clone();
    let extra = kept.select(&near);
    both.points.extend_from_slice(&extra.points);
    both.views = match (&s.views, &extra.views) {
        (Some(a), Some(b)) => Some(a.iter().chain(b).copied().collect()),
        _ => None,
    };
    both.normals = None;
    both.colors = None;
    let sensors = both.point_viewpoints();
    let orient = sensors.as_deref().map_or(orient, Orientation::TowardEach);
    let frames = local_frames(
        &both.points,
        normal_k.min(both.len().saturating_sub(1)).max(3),
        orient,
    )?;
    let mut out = s;
    out.normals = Some(frames.normals[..out.len()].to_vec());
    Ok(out)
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
        spared: PointCloud::default(),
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
