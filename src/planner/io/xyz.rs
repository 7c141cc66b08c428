//! Plain text point clouds: XYZ, CSV, ASC, TXT. One point per line,
//! `x y z [nx ny nz]` separated by spaces, tabs, commas or semicolons.
//! Lines starting with `#` or `//` are comments. A first line of names (a CSV
//! header such as `x,y,z,nx,ny,nz` or `x,y,z,r,g,b`) picks the columns;
//! without one, columns 4–6 are taken as normals when they have unit length on
//! the first line, as colours when they are integers 0–255.

use super::Raw;
use crate::planner::core::error::{Error, Location, Result};
use crate::planner::geometry::cloud::PointCloud;
use crate::planner::geometry::math::{Point3, Vec3};
use std::path::Path;

#[derive(Clone, Copy, PartialEq)]
enum Extra {
    None,
    Normals,
    Colors,
}

pub(crate) fn read(path: &Path, bytes: &[u8]) -> Result<Raw> {
    let text = std::str::from_utf8(bytes).map_err(|e| {
        Error::parse(
            path,
            Location::Byte(e.valid_up_to() as u64),
            "text point file is not UTF-8 text (binary data?)",
        )
    })?;
    let split = |l: &str| -> Vec<String> {
        l.split(|c: char| c.is_whitespace() || c == ',' || c == ';')
            .filter(|t| !t.is_empty())
            .map(str::to_string)
            .collect()
    };
    let mut cols: Option<[usize; 3]> = None;
    let mut extra_cols: Option<[usize; 3]> = None;
    let mut extra = Extra::None;
    let mut ncols = 0usize;
    let mut cloud = PointCloud::default();
    let mut normals = Vec::new();
    let mut colors = Vec::new();
    let mut first_data = true;
    for (i, line) in text.lines().enumerate() {
        let ln = i + 1;
        let l = line.trim();
        if l.is_empty() || l.starts_with('#') || l.starts_with("//") {
            continue;
        }
        let tok = split(l);
        let err = |msg: String| Error::parse(path, Location::Line(ln), msg);
        if first_data && cols.is_none() && tok.iter().any(|t| t.parse::<f64>().is_err()) {
            // A header of column names.
            let Some((xyz, e, kind, n)) = named_columns(&tok) else {
                return Err(err(format!("header `{l}` has no x, y, z columns")));
            };
            (cols, extra_cols, extra, ncols) = (Some(xyz), e, kind, n);
            continue;
        }
        let vals: Vec<f64> = tok
            .iter()
            .map(|t| {
                t.parse::<f64>()
                    .map_err(|_| err(format!("`{t}` is not a number")))
            })
            .collect::<Result<_>>()?;
        if first_data {
            first_data = false;
            if cols.is_none() {
                if vals.len() < 3 {
                    return Err(err(format!(
                        "a point needs 3 coordinates, line has {}",
                        vals.len()
                    )));
                }
                cols = Some([0, 1, 2]);
                ncols = vals.len();
                (extra_cols, extra) = guess_extra(&vals);
            }
        }
        if vals.len() != ncols {
            return Err(err(format!(
                "line has {} values, earlier lines have {ncols}",
                vals.len()
            )));
        }
        let c = cols.unwrap_or([0, 1, 2]);
        let p = [vals[c[0]], vals[c[1]], vals[c[2]]];
        super::check_finite(path, Location::Line(ln), cloud.points.len(), p)?;
        cloud.points.push(Point3::new(p[0], p[1], p[2]));
        if let Some(e) = extra_cols {
            let v = Vec3::new(vals[e[0]], vals[e[1]], vals[e[2]]);
            match extra {
                Extra::Normals => normals.push(v.try_normalize(0.0).unwrap_or_else(Vec3::zeros)),
                Extra::Colors => colors.push([
                    v.x.clamp(0.0, 255.0) as u8,
                    v.y.clamp(0.0, 255.0) as u8,
                    v.z.clamp(0.0, 255.0) as u8,
                ]),
                Extra::None => {}
            }
        }
    }
    if extra == Extra::Normals {
        cloud.normals = Some(normals);
    }
    if extra == Extra::Colors {
        cloud.colors = Some(colors);
    }
    Ok(Raw {
        cloud,
        triangles: None,
        notes: Vec::new(),
    })
}

/// A header's columns: x, y, z, the normals' or colours' columns where it
/// names them, and how many columns there are; `None` without x, y, z.
#[allow(clippy::type_complexity)]
fn named_columns(tok: &[String]) -> Option<([usize; 3], Option<[usize; 3]>, Extra, usize)> {
    let names: Vec<String> = tok
        .iter()
        .map(|t| t.trim_matches('"').to_ascii_lowercase())
        .collect();
    let f = |opts: &[&str]| names.iter().position(|n| opts.contains(&n.as_str()));
    let (Some(x), Some(y), Some(z)) = (f(&["x", "//x"]), f(&["y"]), f(&["z"])) else {
        return None;
    };
    let (extra_cols, extra) = if let (Some(a), Some(b), Some(c)) = (
        f(&["nx", "normal_x"]),
        f(&["ny", "normal_y"]),
        f(&["nz", "normal_z"]),
    ) {
        (Some([a, b, c]), Extra::Normals)
    } else if let (Some(a), Some(b), Some(c)) =
        (f(&["r", "red"]), f(&["g", "green"]), f(&["b", "blue"]))
    {
        (Some([a, b, c]), Extra::Colors)
    } else {
        (None, Extra::None)
    };
    Some(([x, y, z], extra_cols, extra, names.len()))
}

/// Without a header, columns 4-6 of the first point are its normal where
/// they have unit length, its colour where they are integers 0-255.
fn guess_extra(vals: &[f64]) -> (Option<[usize; 3]>, Extra) {
    if vals.len() < 6 {
        return (None, Extra::None);
    }
    let v = Vec3::new(vals[3], vals[4], vals[5]);
    if (v.norm() - 1.0).abs() < 0.05 {
        (Some([3, 4, 5]), Extra::Normals)
    } else if vals[3..6]
        .iter()
        .all(|c| c.fract() == 0.0 && (0.0..=255.0).contains(c))
    {
        (Some([3, 4, 5]), Extra::Colors)
    } else {
        (None, Extra::None)
    }
}
