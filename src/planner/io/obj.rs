//! OBJ reader through `tobj` (triangulated, one index per vertex; materials
//! ignored). All models in the file are merged into one mesh.

use super::Raw;
use crate::planner::core::error::{Error, Location, Result};
use crate::planner::geometry::cloud::PointCloud;
use crate::planner::geometry::math::Point3;
use std::path::Path;

pub(crate) fn read(path: &Path, bytes: &[u8]) -> Result<Raw> {
    let opts = tobj::LoadOptions {
        triangulate: true,
        single_index: true,
        ignore_points: true,
        ignore_lines: true,
    };
    let mut reader = std::io::BufReader::new(bytes);
    let (models, _materials) =
        tobj::load_obj_buf(&mut reader, &opts, |_| Err(tobj::LoadError::OpenFileFailed))
            .map_err(|e| Error::parse(path, Location::File, format!("OBJ: {e}")))?;
    let mut cloud = PointCloud::default();
    let mut tris = Vec::new();
    for m in &models {
        let mesh = &m.mesh;
        let base = cloud.points.len();
        if mesh.positions.len() % 3 != 0 {
            return Err(Error::parse(
                path,
                Location::File,
                format!("OBJ model `{}` has a partial vertex", m.name),
            ));
        }
        for (i, c) in mesh.positions.chunks_exact(3).enumerate() {
            let p = [c[0] as f64, c[1] as f64, c[2] as f64];
            super::check_finite(path, Location::File, base + i, p)?;
            cloud.points.push(Point3::new(p[0], p[1], p[2]));
        }
        let nv = mesh.positions.len() / 3;
        if mesh.indices.len() % 3 != 0 {
            return Err(Error::parse(
                path,
                Location::File,
                format!("OBJ model `{}` has a partial face", m.name),
            ));
        }
        for (f, t) in mesh.indices.chunks_exact(3).enumerate() {
            if let Some(&bad) = t.iter().find(|&&i| i as usize >= nv) {
                return Err(Error::parse(
                    path,
                    Location::File,
                    format!(
                        "OBJ face {f} indexes vertex {bad} but model `{}` has {nv}",
                        m.name
                    ),
                ));
            }
            tris.push([t[0] + base as u32, t[1] + base as u32, t[2] + base as u32]);
        }
    }
    Ok(Raw {
        cloud,
        triangles: Some(tris),
        notes: Vec::new(),
    })
}
