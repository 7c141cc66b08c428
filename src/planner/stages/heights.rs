//! Burr height along the path by grid dilation layers (Zhou 2025 §2.1.4);
//! the grid and its layers are in [`burr_grid`].
//!
//! The burr points of the segmentation are projected onto the burr plane
//! and binned into a 2D occupancy grid of cell size `delta`; with the part's
//! own cross-section (inside the contour) counted as solid, a morphological
//! closing (square element, half-width `closing_mm`) fills the gaps between
//! scan points and where the flash meets the wall, and a Gaussian of
//! `smooth_sigma_cells` smooths the outline (burr where the smoothed value
//! is at least one half, outside the contour). The contact
//! contour is dilated layer by layer: layer `k` holds the cells outside the
//! contour whose centre lies within `(k-1)·delta, k·delta]` of it (dilation
//! by a disk of radius `k·delta`), so layer `k` stands for burr height
//! `h_k = k·delta`. Each trajectory point walks outward along its normal
//! `n'`; its burr height is the number of consecutive burr layers it
//! crosses before the first cell that is not burr (or the part again, across
//! a notch), times `delta`. Layers are counted along the point's own normal
//! (the cell's centre at distance `((k-1)·delta, k·delta]` along it), which is the dilation
//! layer wherever its stretch of contour is the nearest one; across a notch
//! the nearest contour is the opposite wall and the dilation layers fall
//! again, so they would cap the height at half the notch's width.

use crate::planner::algorithms::burr_grid::{self, plane_uv};
use crate::planner::core::error::{Error, Result};
use crate::planner::core::progress::{Progress, Stage};
use crate::planner::geometry::math::{plane_basis, Point3};
use crate::planner::model::params::HeightParams;
use crate::planner::stages::deform::DeformOutput;
use crate::planner::stages::path::PathOutput;
use crate::planner::stages::segment::SegmentOutput;

pub use crate::planner::algorithms::burr_grid::BurrGrid;

/// The heights stage's output.
pub struct HeightOutput {
    pub params: HeightParams,
    pub grid: BurrGrid,
    /// Burr height at each path point, mm.
    pub height_mm: Vec<f64>,
    /// Where the layer walk, still in flash, met the part's own wall across a
    /// notch or came nearer another stretch of the contour: the height there
    /// is how far the flash is this wall's alone,
    /// not a measured burr height.
    pub wall_limited: Vec<bool>,
    /// The depth the feed is chosen for at each target: the height, or
    /// `max_height_mm` where it is wall-limited (the slow side), mm.
    pub feed_depth_mm: Vec<f64>,
    /// Burr points projected (those within `max_height_mm` of the contour).
    pub burr_points: usize,
    pub max_height_mm: f64,
    pub mean_height_mm: f64,
    pub warnings: Vec<String>,
    pub seconds: f64,
}

pub fn validate(p: &HeightParams) -> Result<()> {
    let bad = |m: &str| Err(Error::invalid(format!("height parameters: {m}")));
    if !(p.cell_mm.is_finite() && p.cell_mm >= 0.05) {
        return bad("cell_mm must be at least 0.05 mm");
    }
    if !(p.smooth_sigma_cells.is_finite() && p.smooth_sigma_cells >= 0.0) {
        return bad("smooth_sigma_cells must be >= 0");
    }
    if !(p.closing_mm.is_finite() && p.closing_mm >= 0.0) {
        return bad("closing_mm must be >= 0");
    }
    if !(p.max_height_mm.is_finite() && p.max_height_mm > p.cell_mm) {
        return bad("max_height_mm must exceed cell_mm");
    }
    Ok(())
}

/// What the heights stage reads: the burr points (segmentation), the views'
/// placement of the path's method (deformation) and the path.
#[derive(Clone, Copy)]
pub struct HeightInput<'a> {
    pub segment: &'a SegmentOutput,
    pub deform: &'a DeformOutput,
    pub path: &'a PathOutput,
}

/// The heights stage.
pub fn run(input: &HeightInput, p: &HeightParams, progress: &Progress) -> Result<HeightOutput> {
    let path = input.path;
    validate(p)?;
    let t0 = std::time::Instant::now();
    progress.report(Stage::Heights, 0.0, "burr grid");
    let seg = input.segment;
    let a = path.axis();
    let (u, v) = plane_basis(&a);
    let origin = path.plane.origin();
    // The whole contour, also where the tool bridges it: the layers are
    // distances to the part.
    let contour: Vec<(f64, f64)> = path
        .contour
        .iter()
        .map(|q| plane_uv(&origin, &u, &v, q))
        .collect();
    let mut grid = burr_grid::grid_around(&contour, origin, u, v, p)?;
    burr_grid::signed_layers(&mut grid, &contour, path.closed, p.max_height_mm);
    progress.check()?;
    progress.report(Stage::Heights, 0.4, "occupancy, closing, smoothing");
    let used = burr_grid::mark_occupied(&mut grid, burr_points(input));
    let smooth = burr_grid::close_and_smooth(&mut grid, p);
    progress.check()?;
    progress.report(Stage::Heights, 0.8, "layers along the path");
    let (height_mm, wall_limited) =
        burr_grid::walk_layers(&grid, &smooth, &path.contact, &path.normal, p.max_height_mm);
    let mut warnings = Vec::new();
    if seg.burr_indices.is_empty() {
        warnings.push("no burr points: every burr height is 0".into());
    }
    let limited = wall_limited.iter().filter(|w| **w).count();
    if limited > 0 {
        warnings.push(format!(
            "{limited} target(s) where the flash runs into another wall's (a notch, a concave corner): their height is not measured there, and the feed is the table's slowest"
        ));
    }
    // The largest measured height (wall-limited ones are not measurements).
    let max_height_mm = height_mm
        .iter()
        .zip(&wall_limited)
        .filter(|(_, w)| !**w)
        .map(|(h, _)| *h)
        .fold(0.0, f64::max);
    if max_height_mm >= p.max_height_mm - p.cell_mm {
        warnings.push(format!(
            "burr reaches the largest height considered ({} mm): raise max_height_mm",
            p.max_height_mm
        ));
    }
    let mean_height_mm = height_mm.iter().sum::<f64>() / height_mm.len().max(1) as f64;
    progress.report(Stage::Heights, 1.0, "done");
    Ok(HeightOutput {
        params: p.clone(),
        grid,
        feed_depth_mm: height_mm
            .iter()
            .zip(&wall_limited)
            .map(|(h, w)| if *w { p.max_height_mm } else { *h })
            .collect(),
        height_mm,
        wall_limited,
        burr_points: used,
        max_height_mm,
        mean_height_mm,
        warnings,
        seconds: t0.elapsed().as_secs_f64(),
    })
}

/// The burr points of the segmentation; where the method deformed to the
/// views placed on the tolerance model, placed with their views.
fn burr_points<'a>(input: &'a HeightInput) -> impl Iterator<Item = Point3> + 'a {
    let (seg, path) = (input.segment, input.path);
    let ps = &seg.part;
    let placement = input
        .deform
        .get(path.method)
        .and_then(|m| m.deformation.report.view_placement.as_ref())
        .zip(ps.scan.views.as_ref());
    seg.burr_indices.iter().map(move |&i| match placement {
        Some((fit, views)) => fit.correction(views[i]) * ps.scan.points[i],
        None => ps.scan.points[i],
    })
}
