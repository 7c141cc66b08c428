//! E57 reader through the `e57` crate: the cartesian coordinates (spherical
//! ones converted) and colours of every point cloud in the file, each with its
//! pose applied, merged into one cloud with a view index per point cloud.

use super::Raw;
use crate::planner::core::error::{Error, Location, Result};
use crate::planner::geometry::cloud::PointCloud;
use crate::planner::geometry::math::Point3;
use std::path::Path;

pub(crate) fn read(path: &Path, bytes: &[u8]) -> Result<Raw> {
    let err = |e: e57::Error| Error::parse(path, Location::File, format!("E57: {e}"));
    let mut reader = e57::E57Reader::new(std::io::Cursor::new(bytes)).map_err(err)?;
    let pcs = reader.pointclouds();
    let mut cloud = PointCloud::default();
    let mut colors = Vec::new();
    let mut views = Vec::new();
    let mut all_color = true;
    let mut invalid = 0usize;
    for (vi, pc) in pcs.iter().enumerate() {
        // Refuse record counts the file cannot hold (each point is >= 1 byte).
        super::check_count(
            path,
            Location::Byte(pc.file_offset),
            "E57 points",
            pc.records,
            1,
            bytes.len() as u64,
        )?;
        let iter = reader.pointcloud_simple(pc).map_err(err)?;
        for p in iter {
            let p = p.map_err(err)?;
            let e57::CartesianCoordinate::Valid { x, y, z } = p.cartesian else {
                invalid += 1;
                continue;
            };
            super::check_finite(path, Location::File, cloud.points.len(), [x, y, z])?;
            cloud.points.push(Point3::new(x, y, z));
            views.push(vi as u32);
            match p.color {
                Some(c) => colors.push([
                    (c.red * 255.0) as u8,
                    (c.green * 255.0) as u8,
                    (c.blue * 255.0) as u8,
                ]),
                None => all_color = false,
            }
        }
    }
    if all_color && !colors.is_empty() {
        cloud.colors = Some(colors);
    }
    if pcs.len() > 1 {
        cloud.views = Some(views);
    }
    let mut notes = vec![format!("{} point cloud(s) in the file", pcs.len())];
    if invalid > 0 {
        notes.push(format!(
            "dropped {invalid} points without valid cartesian coordinates"
        ));
    }
    Ok(Raw {
        cloud,
        triangles: None,
        notes,
    })
}
