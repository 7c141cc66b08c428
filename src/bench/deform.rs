//! `deburr bench deform`: NICP and TC-NICP against the peers.

use super::common::*;
use crate::planner::algorithms::nicp::{self, Template};
use crate::planner::core::progress::Progress;
use crate::planner::geometry::math::{iso_from_rows, Point3};
use crate::planner::geometry::normals::{local_frames, Orientation};
use crate::planner::geometry::spatial::KdTree;
use crate::planner::geometry::voxel::voxel_downsample;
use crate::planner::io::{self, Units};
use crate::planner::model::params::DeformParams;
use crate::planner::model::tolerance::{Dimension, ToleranceSpec};
use anyhow::{Context, Result};
use std::path::Path;

/// `deburr bench deform`: plain NICP and TC-NICP on peers.py's non-rigid case
/// (template_5k.ply onto scan_100k voxelled at 2 mm and moved into the model
/// frame by the ground truth, leaving the 3 % x-scale), the row trimesh's
/// `nricp_amberg` fills there; and on a generated cover (a ~5k-node template
/// against its ~50k non-burr prepared scan points).
pub fn deform(data: Option<&Path>, reps: usize) -> Result<Vec<Row>> {
    let mut rows = Vec::new();
    print_header();
    if let Some(data) = data {
        for r in bench_peer_case(data, reps)? {
            print_row(&r);
            rows.push(r);
        }
    }
    for r in bench_cover(reps)? {
        print_row(&r);
        rows.push(r);
    }
    Ok(rows)
}

/// peers.py's non-rigid case: the template's vertices against the truth's
/// scaled ones, before and after.
fn bench_peer_case(data: &Path, reps: usize) -> Result<Vec<Row>> {
    let dp = DeformParams::default();
    let gt = read_truth(data)?;
    let t_ideal = iso_from_rows(&rows4(&gt["T_model_from_scan"])?)?;
    let s = rows4(&gt["S"])?;
    let scale = |p: &Point3| {
        Point3::new(
            s[0][0] * p.x + s[0][1] * p.y + s[0][2] * p.z + s[0][3],
            s[1][0] * p.x + s[1][1] * p.y + s[1][2] * p.z + s[1][3],
            s[2][0] * p.x + s[2][1] * p.y + s[2][2] * p.z + s[2][3],
        )
    };
    let tm = io::load_mesh(&data.join("template_5k.ply"), Units::Mm)?.data;
    let normals = tm.vertex_normals();
    let t = Template::new(tm.vertices.clone(), normals, dp.graph_k)?;
    let mut scan = io::load_cloud(&data.join("scan_100k.ply"), Units::Mm)?.data;
    scan.transform(&t_ideal);
    let d = voxel_downsample(&scan, 2.0)?;
    let tree = KdTree::new(&d.points);
    let centre = tm.aabb().map_or_else(Point3::origin, |b| b.center());
    let nrm = local_frames(&d.points, 20, Orientation::AwayFrom(centre))?.normals;
    let target = nicp::Target {
        points: &d.points,
        normals: &nrm,
        tree: &tree,
        uncertainty_mm: 2.0
            * crate::planner::geometry::spatial::sampling(&d.points).map_or(0.0, |s| s.noise_mm),
    };
    // TC-NICP's spec: the length along x at ±3.5 % (the data is 3 %
    // long), 0.5 mm profile.
    let b = tm.aabb().context("template_5k.ply has no vertices")?;
    let spec = ToleranceSpec {
        dimensions: vec![Dimension {
            name: "length".into(),
            direction: [1.0, 0.0, 0.0],
            extent_mm: [b.min.x, b.max.x],
            nominal_mm: b.max.x - b.min.x,
            lower_mm: -0.035 * (b.max.x - b.min.x),
            upper_mm: 0.035 * (b.max.x - b.min.x),
            levels: 5,
        }],
        profile_mm: 0.5,
    };
    let ideal: Vec<Point3> = tm.vertices.iter().map(scale).collect();
    let before: f64 = tm
        .vertices
        .iter()
        .zip(&ideal)
        .map(|(a, b)| (a - b).norm())
        .sum::<f64>()
        / ideal.len() as f64;
    let mut rows = Vec::new();
    for (label, bounds) in [("NICP", None), ("TC-NICP", Some(&spec))] {
        let (timing, outs) = timed(reps, |_| {
            nicp::register(&t, &target, &dp, bounds, None, &Progress::none())
        });
        let r = outs.into_iter().last().context("no run")??;
        let errs: Vec<f64> = tm
            .vertices
            .iter()
            .zip(&r.displacement)
            .zip(&ideal)
            .map(|((v, u), i)| (v + u - i).norm())
            .collect();
        rows.push(Row::deburr(
            format!("{label} (default schedule)"),
            "template_5k -> scan v2",
            (t.len(), Some(d.len())),
            &timing,
            Some(serde_json::json!({
                "mean_vertex_err_mm": errs.iter().sum::<f64>() / errs.len() as f64,
                "max_vertex_err_mm": errs.iter().copied().fold(0.0, f64::max),
                "mean_vertex_err_before_mm": before,
                "iterations": r.report.iterations,
                "projected_nodes": r.report.projected_nodes,
            })),
        ));
    }
    Ok(rows)
}

/// A generated cover: segmented, then the deformation alone timed, on the
/// segmentation's data and on a denser target (the non-burr scan at 0.75 mm
/// voxels, about 50k points, normals from 20 neighbours).
fn bench_cover(reps: usize) -> Result<Vec<Row>> {
    let (job, inputs, seg) = segmented_cover()?;
    let ps = &seg.part;
    let (pts, nrm) = dense_non_burr(&seg)?;
    let mut rows = Vec::new();
    let cases = [
        (
            "NICP",
            false,
            "cover template -> scan",
            &seg.data_points,
            &seg.data_normals,
        ),
        (
            "TC-NICP",
            true,
            "cover template -> scan",
            &seg.data_points,
            &seg.data_normals,
        ),
        ("TC-NICP", true, "cover template -> 50k", &pts, &nrm),
    ];
    for (label, bounded, input, points, normals) in cases {
        let (timing, outs) = timed(reps, |_| {
            nicp::deform_to(
                &ps.template,
                points,
                normals,
                &job.params.deform,
                bounded.then_some(&inputs.tolerances),
                &Progress::none(),
            )
        });
        let r = outs.into_iter().last().context("no run")??;
        rows.push(Row::deburr(
            format!("{label} (default schedule)"),
            input,
            (ps.template.len(), Some(points.len())),
            &timing,
            Some(serde_json::json!({
                "iterations": r.report.iterations,
                "projected_nodes": r.report.projected_nodes,
                "max_displacement_mm": r.report.max_displacement_mm,
            })),
        ));
    }
    Ok(rows)
}
